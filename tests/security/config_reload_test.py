#!/usr/bin/python3
"""Configuration reloads on the running daemon, as a trust boundary (docs/faults.md, Security).

Start-up, without sensors: the configuration is a FIFO, so rhposd is caught while it reads the
file; a SIGHUP sent then must not kill it (it is read as a reload once the daemon runs). That reload
reads the FIFO again on its own thread and waits there: the daemon serves Modbus and `rhpos status`
meanwhile, and three more SIGHUPs are coalesced into one more read.

Live, `rhpos simulate s-curve --live` -> rhposd, with a Modbus client reading every 0.1 s and a
systemd notify socket of this test's own (WATCHDOG_USEC set, so the daemon sends WATCHDOG=1):
  - the first half of the file, then SIGHUP: refused (the missing sections named), the running
    configuration kept: Modbus on the same port, `rhpos status` on the same socket, the heartbeat
    going, the refusal in the log and in the status (reload.refused, reload.last);
  - a key given twice, a key without a value: each refused, named in the log;
  - 10^6 and 400 000 list entries: refused by the size and by the list bound;
  - a 100 MiB file: refused by its size, the watchdog never held back;
  - another Modbus port without allow_reload_of_endpoints: refused, Modbus stays where it was;
    the same file with allow_reload_of_endpoints: true moves it.
"""

import argparse
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "faults"))
from faults_test import Monitor, free_ports, status_json, write_configs  # noqa: E402
from live import write_rig  # noqa: E402
from live import Checks, stop  # noqa: E402

WATCHDOG_USEC = 2000000   # the daemon sends WATCHDOG=1 every quarter of this
WATCHDOG_SEC_S = 5.0      # WatchdogSec of the unit: a longer silence and systemd kills the daemon
BIG_BYTES = 100 << 20
_children = []


class NotifyListener(threading.Thread):
    """The systemd side of sd_notify: a datagram socket; keeps (time, message) of each datagram."""

    def __init__(self, path):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.settimeout(0.2)
        self.messages = []
        self.stop = False

    def run(self):
        while not self.stop:
            try:
                data = self.sock.recv(65536)
            except socket.timeout:
                continue
            except OSError:
                return
            self.messages.append((time.monotonic(), data.decode(errors="replace")))
        self.sock.close()

    def watchdog_times(self):
        return [t for t, m in self.messages if "WATCHDOG=1" in m.split("\n")]


def listening(port):
    with socket.socket() as s:
        s.settimeout(1)
        return s.connect_ex(("127.0.0.1", port)) == 0


def wait_for(predicate, timeout_s=15.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def status_answers(rhpos, sock_path):
    r = subprocess.run([rhpos, "status", "--socket", sock_path], capture_output=True, text=True, timeout=10)
    return r.returncode == 0 and "pkt/s" in r.stdout


def sighup_blocked(pid):
    """SIGHUP (bit 0) blocked or ignored in the process's signal masks: it can no longer kill it."""
    try:
        with open(f"/proc/{pid}/status") as f:
            masks = dict(line.split(":", 1) for line in f if line.startswith(("SigBlk", "SigIgn")))
    except OSError:
        return False
    return any(int(v.strip(), 16) & 1 for v in masks.values())


def feed_fifo(path, text, timeout_s=15.0):
    """Writes `text` into the FIFO once its reader has it open; False when nobody opened it."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:  # ENXIO: no reader yet
            time.sleep(0.02)
            continue
        os.set_blocking(fd, True)
        os.write(fd, text.encode())
        os.close(fd)
        return True
    return False


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    args = ap.parse_args()
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    check = Checks()

    work = tempfile.mkdtemp(prefix="rhpos-security-")
    logs = []
    try:
        # ---- start-up: SIGHUP while the configuration is being read ----
        start = os.path.join(work, "start")
        os.mkdir(start)
        base0 = free_ports(4)
        text0 = open(write_configs(args.config, start, base0, base0)["daemon"]).read()
        fifo = os.path.join(start, "rhposd.yaml")
        os.mkfifo(fifo)
        log0_path = os.path.join(start, "rhposd.log")
        logs.append(log0_path)
        with open(log0_path, "w") as log0:
            d0 = subprocess.Popen([args.rhposd, "--config", fifo], stdout=log0, stderr=subprocess.STDOUT)
        _children.append(d0)

        def log0_count(pattern):
            return len(re.findall(pattern, open(log0_path).read()))

        # rhposd blocks SIGHUP first thing, then waits in open() for the FIFO's writer.
        check(wait_for(lambda: sighup_blocked(d0.pid)), "at start-up, SIGHUP is blocked before the file is read")
        d0.send_signal(signal.SIGHUP)
        time.sleep(0.2)
        check(d0.poll() is None, "a SIGHUP while the configuration is being read does not end rhposd")
        check(feed_fifo(fifo, text0), "rhposd read its configuration after that SIGHUP")
        sock0 = os.path.join(start, "status.sock")
        check(wait_for(lambda: listening(base0 + 3)) and wait_for(lambda: status_answers(args.rhpos, sock0)),
              "it starts: Modbus served, `rhpos status` answers")
        # The early SIGHUP is now a reload, reading the FIFO on its own thread (no writer yet).
        check(wait_for(lambda: log0_count(r"SIGHUP: reading") == 1), "the early SIGHUP became a reload")
        for _ in range(3):
            d0.send_signal(signal.SIGHUP)
            time.sleep(0.1)
        time.sleep(1.0)
        check(d0.poll() is None and listening(base0 + 3) and status_answers(args.rhpos, sock0),
              "while a reload waits for its file, Modbus and `rhpos status` are served")
        check(log0_count(r"SIGHUP while .* is being read") == 1, "three SIGHUPs during that read are coalesced")
        check(feed_fifo(fifo, text0), "the waiting reload reads its file")
        check(wait_for(lambda: log0_count(r"reading .* again") == 1) and feed_fifo(fifo, text0),
              "the coalesced SIGHUPs read the file once more")
        check(wait_for(lambda: log0_count(r"configuration unchanged") == 1) and log0_count(r"SIGHUP: reading") == 2,
              "and that one read is applied (unchanged): two reads for five SIGHUPs")
        rc = stop(d0)
        check(rc == 0, f"start-up daemon: exit {rc} after SIGTERM")

        # ---- live: the simulator and rhposd, reloads refused ----
        base = free_ports(4)
        configs = write_configs(args.config, work, base, base)
        pty = os.path.join(work, "ins.pty")
        sim = subprocess.Popen([args.rhpos, "simulate", "s-curve", "--live", "--config", configs["sim"],
                                "--pty-link", pty, "--duration", "90", "--set", "lookalike=0"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _children.append(sim)
        check(wait_for(lambda: os.path.lexists(pty), 30), "the simulator made its pseudo-terminal")
        t0 = time.monotonic()
        notify = NotifyListener(os.path.join(work, "notify.sock"))
        notify.start()
        env = dict(os.environ, NOTIFY_SOCKET=os.path.join(work, "notify.sock"), WATCHDOG_USEC=str(WATCHDOG_USEC))
        env.pop("WATCHDOG_PID", None)
        log_path = os.path.join(work, "rhposd.log")
        logs.append(log_path)
        with open(log_path, "w") as log:
            daemon = subprocess.Popen([args.rhposd, "--config", configs["daemon"]], stdout=log,
                                      stderr=subprocess.STDOUT, env=env)
        _children.append(daemon)
        monitor = Monitor(base + 3, t0)
        monitor.start()
        sock = os.path.join(work, "status.sock")
        good = open(configs["daemon"]).read()

        def log_count(pattern):
            return len(re.findall(pattern, open(log_path).read()))

        def beating(seconds, what):
            t_a = time.monotonic() - t0
            time.sleep(seconds)
            beats = [r[2] for r in monitor.between(t_a, t_a + seconds)]
            check(daemon.poll() is None and len(beats) >= 2 and beats[-1] > beats[0],
                  f"{what}: rhposd publishes on port {base + 3}, heartbeat "
                  f"{beats[0] if beats else '-'} -> {beats[-1] if beats else '-'}")

        check(wait_for(lambda: monitor.reads and status_answers(args.rhpos, sock), 30), "rhposd runs live")
        beating(2, "before the reloads")

        # A file caught half written.
        refused = log_count(r"reload refused")
        open(configs["daemon"], "w").write(good[:len(good) // 2])
        daemon.send_signal(signal.SIGHUP)
        check(wait_for(lambda: log_count(r"reload refused") > refused), "half a file: the reload is refused")
        check(log_count(r"section\(s\) [a-z, ]*status missing") >= 1, "the refusal names the missing sections")
        st = status_json(sock)
        check(st is not None and st["reload"]["refused"] == 1 and st["reload"]["last"].startswith("refused: "),
              f"the status counts it: {st and st['reload']}")
        check(listening(base + 3) and status_answers(args.rhpos, sock),
              "the running configuration is kept: Modbus on the same port, `rhpos status` on the same socket")
        beating(2, "after the half file")
        open(configs["daemon"], "w").write(good)

        # A key given twice (the first used to win), a key without a value (it used to read as its
        # default: `writes_enabled:` was true), and long lists: 10^6 entries (2 MB: refused by the
        # size) and 400 000 within 1 MiB (refused by the list bound while parsing, before any node
        # tree is built).
        def long_list(n):
            return re.sub(r"\n  reference_point_m:\n(  - [^\n]*\n)+", "\n  reference_point_m: [" + "0," * n + "0]\n",
                          good, count=1)

        for name, text, pattern in (
                ("a duplicate key", re.sub(r"(\n  mode: full[^\n]*)", r"\1\n  mode: paper", good, count=1),
                 r"key 'mode' a second time"),
                ("a key without a value", re.sub(r"(\n\s+writes_enabled:) false", r"\1", good, count=1),
                 r"writes_enabled: found the key without a value"),
                ("10^6 list entries", long_list(1000000), r"expected at most 1048576 bytes"),
                ("400 000 list entries", long_list(400000), r"a list of more than 256 entries")):
            refused = log_count(r"reload refused")
            check(text != good, f"{name}: the test made its file")
            open(configs["daemon"], "w").write(text)
            daemon.send_signal(signal.SIGHUP)
            check(wait_for(lambda: log_count(r"reload refused") > refused) and log_count(pattern) >= 1,
                  f"{name}: the reload is refused, the log names it")
            check(listening(base + 3) and status_answers(args.rhpos, sock), f"{name}: the running configuration is kept")
            open(configs["daemon"], "w").write(good)

        # 100 MiB.
        with open(configs["daemon"], "w") as f:
            f.write(good)
            line = "# " + "x" * 1021 + "\n"
            f.write(line * (BIG_BYTES // len(line) + 1))
        refused = log_count(r"reload refused")
        t_hup = time.monotonic()
        daemon.send_signal(signal.SIGHUP)
        got = wait_for(lambda: log_count(r"reload refused") > refused)
        took_ms = (time.monotonic() - t_hup) * 1000
        check(got and log_count(r"found a file of \d+ bytes \(100 MiB\), expected at most 1048576 bytes") >= 1,
              f"a 100 MiB file is refused by its size (seen in the log {took_ms:.0f} ms after the SIGHUP)")
        open(configs["daemon"], "w").write(good)
        beating(3, "after the 100 MiB file")
        dogs = [t for t in notify.watchdog_times() if t >= t_hup - 1]
        gaps = [b - a for a, b in zip(dogs, dogs[1:])] + ([time.monotonic() - dogs[-1]] if dogs else [])
        check(len(dogs) >= 4 and max(gaps) < WATCHDOG_SEC_S,
              f"the watchdog kept going: {len(dogs)} WATCHDOG=1 since the SIGHUP, longest gap "
              f"{max(gaps) if gaps else float('nan'):.2f} s (WatchdogSec {WATCHDOG_SEC_S:.0f} s)")
        st = status_json(sock)
        check(st is not None and st["reload"]["refused"] == 6, f"counted: {st and st['reload']}")

        # Another Modbus port: an endpoint.
        new_port = free_ports(1)
        moved = open(write_rig(configs["daemon"], os.path.join(work, "moved.yaml"),
                               {"outputs.modbus.port": new_port})).read()
        refused = log_count(r"reload refused")
        open(configs["daemon"], "w").write(moved)
        daemon.send_signal(signal.SIGHUP)
        check(wait_for(lambda: log_count(r"reload refused") > refused) and
              log_count(rf"outputs\.modbus\.port: {base + 3} -> {new_port}.*allow_reload_of_endpoints: true") >= 1,
              "another Modbus port without allow_reload_of_endpoints: refused, naming the change")
        time.sleep(0.5)
        check(listening(base + 3) and not listening(new_port), "Modbus stays on its port")
        beating(2, "after the refused port change")
        st = status_json(sock)
        check(st is not None and st["reload"]["refused"] == 7 and "outputs.modbus.port" in st["reload"]["last"],
              f"counted, with the reason: {st and st['reload']['last'][:100]}")
        monitor.stop = True
        monitor.join(timeout=5)
        open(configs["daemon"], "w").write(moved.replace("allow_reload_of_endpoints: false",
                                                         "allow_reload_of_endpoints: true"))
        daemon.send_signal(signal.SIGHUP)
        check(wait_for(lambda: listening(new_port)) and not listening(base + 3),
              "with allow_reload_of_endpoints: true the same change is applied")
        st = status_json(sock)
        check(st is not None and st["reload"]["accepted"] == 1 and st["reload"]["refused"] == 7,
              f"and counted as accepted: {st and st['reload']}")

        alive = daemon.poll() is None
        rc = stop(daemon)
        check(alive and rc == 0, f"rhposd up to the end, exit {rc} after SIGTERM")
        notify.stop = True
        sim.terminate()
    finally:
        for p in _children:  # nothing is left running when a check raises
            if p.poll() is None:
                p.kill()
                p.wait()
        if check.failures:
            for path in logs:
                if os.path.exists(path):
                    print(f"--- {os.path.basename(os.path.dirname(path))}/{os.path.basename(path)} (tail) ---")
                    print(open(path).read()[-4000:])
        subprocess.run(["rm", "-rf", work])
    sys.exit(1 if check.failures else 0)


if __name__ == "__main__":
    main()
