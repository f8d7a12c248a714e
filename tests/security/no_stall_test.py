#!/usr/bin/python3
"""No stall from outside: rhposd against `rhpos simulate s-curve --live`, with peers that try to stall it.

The daemon runs as under systemd with the watchdog on: NOTIFY_SOCKET is a datagram socket this test
listens on and WATCHDOG_USEC is set, so every WATCHDOG=1 it sends is counted. The controller is the
pymodbus client from 127.0.0.1, listed in outputs.modbus.readers. Phases:
  idle flood   64 idle TCP connections from 127.0.1.1-64 (loopback takes any 127/8 source bound
               before connect): a fresh controller connection is still served, the watchdog goes on
  trickle      a status client sending one byte every 190 ms for the rest of the run: `rhpos status`
               from another client still answers
  write flood  tens of thousands of Modbus writes: the daemon's log grows by a bounded number of bytes
  reload       SIGHUP with a changed Modbus setting restarts the pipeline: the heartbeat goes on
  stop         SIGTERM with the trickling client connected: rhposd exits cleanly before systemd would kill it (TimeoutStopSec)
Run: no_stall_test.py --rhposd build/daemon/rhposd --rhpos build/tools/rhpos --config config/ebz200s-paper-rig.yaml
"""

import argparse
import logging
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "faults"))
from faults_test import Monitor, free_ports, status_json, write_configs  # noqa: E402
from live import Checks, write_rig  # noqa: E402

from pymodbus.client import ModbusTcpClient  # noqa: E402
from pymodbus.exceptions import ModbusException  # noqa: E402

WATCHDOG_USEC = 2000000        # rhposd sends WATCHDOG=1 every quarter of this
IDLE_CLIENTS = 64
IDLE_PHASE_S = 6.0             # below the 10 s idle timeout, so the idle clients hold their slots
WRITES = 30000
PIPELINED = 4                  # writes sent before their replies are read (the server drops a deeper queue)
LOG_BYTES_PER_S_LIMIT = 4096   # the flood without rate limits wrote about 9 MB/s
STOP_LIMIT_S = 4.0             # before the unit's TimeoutStopSec (5 s) would kill it; the bug took 7.3 s


class NotifyListener(threading.Thread):
    """Stands in for systemd's notify socket: keeps (monotonic time, message) of every datagram."""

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
            for line in data.decode(errors="replace").split("\n"):
                self.messages.append((time.monotonic(), line))

    def watchdogs(self, t_a, t_b):
        return [t for t, m in self.messages if m == "WATCHDOG=1" and t_a <= t < t_b]


class Trickler(threading.Thread):
    """A local status client sending "json\\n" one byte every 190 ms, reconnecting when answered."""

    def __init__(self, path):
        super().__init__(daemon=True)
        self.path = path
        self.answers = 0
        self.connected = False
        self.stop = False

    def run(self):
        while not self.stop:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                s.connect(self.path)
            except OSError:
                time.sleep(0.2)
                continue
            self.connected = True
            for byte in b"json\n" * 20:
                if self.stop:
                    break
                try:
                    s.send(bytes([byte]))
                except OSError:
                    break
                s.settimeout(0.19)
                try:
                    if s.recv(65536):
                        self.answers += 1
                        break
                except socket.timeout:
                    pass
                except OSError:
                    break
            self.connected = False
            s.close()


def idle_clients(port, count):
    conns = []
    for k in range(1, count + 1):
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.bind((f"127.0.1.{k}", 0))
        try:
            s.connect(("127.0.0.1", port))
        except OSError:
            s.close()
            continue
        conns.append(s)
    return conns


def fresh_controller_read(port):
    """A new pymodbus connection from 127.0.0.1 reading the map version: True when it is served."""
    client = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    try:
        if not client.connect():
            return False
        rr = client.read_holding_registers(64, 1, slave=1)
        return rr is not None and not rr.isError() and rr.registers == [1]
    except ModbusException:
        return False
    finally:
        client.close()


def write_flood(port, count):
    """`count` write-single requests (select target 0: automatic), PIPELINED at a time; returns the echoes."""
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    echoed = 0
    tid = 0
    buf = b""
    try:
        for _ in range(count // PIPELINED):
            batch = b""
            for _ in range(PIPELINED):
                tid = (tid + 1) & 0xFFFF
                batch += struct.pack(">HHHBBHH", tid, 0, 6, 1, 6, 100, 0)
            s.sendall(batch)
            while len(buf) < 12 * PIPELINED:
                chunk = s.recv(4096)
                if not chunk:
                    return echoed
                buf += chunk
            for k in range(PIPELINED):
                if buf[12 * k + 7] == 6:
                    echoed += 1
            buf = buf[12 * PIPELINED:]
    except OSError:
        pass
    finally:
        s.close()
    return echoed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    args = ap.parse_args()
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    check = Checks()

    work = tempfile.mkdtemp(prefix="rhpos-nostall-")
    base = free_ports(4)
    configs = write_configs(args.config, work, base, base)
    # Writes are off by default; the flood below must be accepted writes, the heaviest to log.
    write_rig(configs["daemon"], configs["daemon"],
              {"outputs.modbus.readers": ["127.0.0.1"], "outputs.modbus.writes_enabled": True})
    port = base + 3
    sock = os.path.join(work, "status.sock")
    notify = NotifyListener(os.path.join(work, "notify.sock"))
    notify.start()
    env = dict(os.environ, NOTIFY_SOCKET=os.path.join(work, "notify.sock"), WATCHDOG_USEC=str(WATCHDOG_USEC))
    env.pop("WATCHDOG_PID", None)
    log_path = os.path.join(work, "rhposd.log")
    daemon_log = open(log_path, "wb")
    daemon = subprocess.Popen([args.rhposd, "--config", configs["daemon"]], stdout=daemon_log,
                              stderr=subprocess.STDOUT, env=env)
    deadline = time.monotonic() + 30
    while status_json(sock) is None and time.monotonic() < deadline and daemon.poll() is None:
        time.sleep(0.1)
    pty = os.path.join(work, "ins.pty")
    sim = subprocess.Popen([args.rhpos, "simulate", "s-curve", "--live", "--config", configs["sim"], "--pty-link",
                            pty, "--duration", "75", "--set", "lookalike=0"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    t0 = time.monotonic()
    monitor = Monitor(port, t0)
    monitor.start()
    trickler = None
    try:
        time.sleep(8.0)  # the filter gets going; the start's own messages are logged

        # Idle flood.
        t_a = time.monotonic()
        conns = idle_clients(port, IDLE_CLIENTS)
        time.sleep(1.0)
        fresh = [fresh_controller_read(port) for _ in range(3)]
        time.sleep(IDLE_PHASE_S - 1.0)
        t_b = time.monotonic()
        st = status_json(sock)
        reads = [r for r in monitor.reads if t_a - t0 <= r[0] < t_b - t0]
        dogs = notify.watchdogs(t_a, t_b)
        gaps = [b - a for a, b in zip([t_a] + dogs, dogs + [t_b])]
        check(len(conns) == IDLE_CLIENTS, f"{len(conns)} idle connections opened from 127.0.1.1-{IDLE_CLIENTS}")
        check(all(fresh), f"a fresh controller connection (pymodbus, 127.0.0.1 in readers) served while they "
              f"hold the slots: {sum(fresh)} of {len(fresh)}")
        check(len(reads) >= 0.5 * (t_b - t_a) / 0.1 and len({r[2] for r in reads}) > 1,
              f"the monitoring controller read {len(reads)} times in {t_b - t_a:.1f} s, heartbeat advancing")
        check(len(dogs) >= 4 and max(gaps) < WATCHDOG_USEC * 1e-6,
              f"watchdog kept going: {len(dogs)} WATCHDOG=1 in {t_b - t_a:.1f} s, longest gap {max(gaps):.2f} s "
              f"(limit {WATCHDOG_USEC * 1e-6:.0f} s)")
        check(st is not None and st["modbus"]["refused"] >= IDLE_CLIENTS - 32 and st["modbus"]["evicted"] >= 1,
              f"refusals and evictions counted: {st and st['modbus']}")
        for c in conns:
            c.close()

        # Trickle.
        trickler = Trickler(sock)
        trickler.start()
        time.sleep(1.0)
        answers = []
        for _ in range(3):
            r = subprocess.run([args.rhpos, "status", "--socket", sock], capture_output=True, text=True, timeout=10)
            answers.append(r.returncode == 0 and "pkt/s" in r.stdout)
        check(all(answers), f"`rhpos status` answers beside a client trickling a byte every 190 ms: "
              f"{sum(answers)} of {len(answers)}")

        # Write flood: log bytes per second while it lasts.
        size_a, t_a = os.path.getsize(log_path), time.monotonic()
        echoed = write_flood(port, WRITES)
        time.sleep(0.5)
        size_b, t_b = os.path.getsize(log_path), time.monotonic()
        rate = (size_b - size_a) / (t_b - t_a)
        check(echoed >= 0.99 * WRITES, f"{echoed} of {WRITES} Modbus writes accepted in {t_b - t_a:.1f} s")
        check(rate <= LOG_BYTES_PER_S_LIMIT, f"log grew by {size_b - size_a} bytes during the write flood, "
              f"{rate:.0f} B/s (limit {LOG_BYTES_PER_S_LIMIT} B/s)")

        # Reload that restarts the pipeline: the heartbeat continues.
        before = max(r[2] for r in monitor.reads)
        write_rig(configs["daemon"], configs["daemon"], {"outputs.modbus.max_clients_per_address": 5})
        t_r = time.monotonic()
        daemon.send_signal(signal.SIGHUP)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and b"pipeline restarted" not in open(log_path, "rb").read():
            time.sleep(0.1)
        # The controller's reads go on (on a loaded machine its client may take a moment to be
        # served again): up to 5 s for reads after the reload, then the last half second of them.
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and sum(1 for r in monitor.reads if r[0] >= t_r - t0 + 0.3) < 5:
            time.sleep(0.1)
        after = [r[2] for r in monitor.reads if r[0] > time.monotonic() - t0 - 0.5]
        first_after = min((r[2] for r in monitor.reads if r[0] >= t_r - t0 + 0.3), default=None)
        check(b"pipeline restarted" in open(log_path, "rb").read(), "SIGHUP restarted the pipeline")
        check(first_after is not None and first_after > before and after and min(after) > before,
              f"heartbeat {before} before the reload, {first_after} after: it goes on")

        # Stop with the trickling client connected.
        deadline = time.monotonic() + 2
        while not trickler.connected and time.monotonic() < deadline:
            time.sleep(0.01)
        alive = daemon.poll() is None
        t_s = time.monotonic()
        daemon.send_signal(signal.SIGTERM)
        try:
            rc = daemon.wait(timeout=STOP_LIMIT_S)
        except subprocess.TimeoutExpired:
            rc = None
        stop_s = time.monotonic() - t_s
        check(alive and trickler.connected is not None and rc == 0,
              f"SIGTERM with a trickling status client connected: exit {rc} after {stop_s:.2f} s "
              f"(limit {STOP_LIMIT_S:.0f} s)")
    finally:
        if trickler:
            trickler.stop = True
        monitor.stop = True
        notify.stop = True
        if daemon.poll() is None:
            daemon.kill()
            daemon.wait()
        sim.kill()
        sim.communicate()
        daemon_log.close()
    log_text = open(log_path, "rb").read().decode(errors="replace")
    # The summary comes once the flood's interval (logging.repeat_interval_s) is over.
    check(re.search(r"Modbus commands: \d+ more suppressed", log_text) is not None,
          "the held-back messages of the write flood are summarised (\"N more suppressed\")")
    check("watchdog withheld" not in log_text, "no \"watchdog withheld\" in the whole run, its start included")
    check("stopped cleanly" in log_text, "rhposd logged its clean stop")
    if check.failures:
        print(f"work folder kept: {work} (log: {log_path})", flush=True)
        sys.exit(f"{len(check.failures)} check(s) failed")
    shutil.rmtree(work, ignore_errors=True)  # nothing left behind by a passing run


if __name__ == "__main__":
    main()
