#!/usr/bin/python3
"""Fault tests on the running daemon: `rhpos simulate s-curve --live` -> fault injectors -> rhposd.

The simulator's UDP packets go through a forwarder in this process (it can silence a unit, send
every packet ten times, shift the device time stamps) and its INS sentences through a pseudo-terminal
relay (it can go silent, mix in garbage, or unplug: the pty the daemon reads disappears and comes
back). Occlusion of the target and a look-alike sphere are scenario parameters of the simulator.
One simulator run carries a timetable of faults; for each fault a Modbus client reading the pose
block every 0.1 s checks that rhposd stays up, keeps publishing (the heartbeat advances), reports
the expected status bits while the fault lasts, and is back to fused valid once it ends.
"""

import argparse
import bisect
import json
import os
import random
import re
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import tty
import logging

from pymodbus.client import ModbusTcpClient
from pymodbus.exceptions import ModbusException

from live import RegisterMap, rig_value, write_rig

REGISTERS = RegisterMap()
FUSED_VALID, FIX_FRESH, INS_OK, DEGRADED, DEAD_RECKONING, LIDAR_ONLY, INITIALISING = (1 << k for k in range(7))
PACKET_BYTES, DEVICE_TIME_OFFSET = 1206, 1200
HOUR_US = 3600 * 1000000
READ_PERIOD_S = 0.1
FIRST_FAULT_S = 14.0     # the filter has its first fix well before this
SLOT_S = 17.0            # one fault and its recovery
FAULT_S = 5.0            # how long a fault lasts (occlusion: OCCLUSION_S)
OCCLUSION_S = 30.0
STALL_LIMIT_S = 2.0      # the heartbeat must not stand still longer than this (loaded machine)


def free_ports(count):
    """`count` consecutive free UDP+TCP ports in a random range, so parallel runs do not meet."""
    for _ in range(100):
        base = random.randrange(20000, 60000, 10)
        try:
            for k in range(count):
                for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
                    s = socket.socket(socket.AF_INET, kind)
                    s.bind(("127.0.0.1", base + k))
                    s.close()
            return base
        except OSError:
            continue
    raise RuntimeError("no free port range found")


def write_configs(rig_path, work, sim_base, daemon_base):
    """The simulator's copy sends to sim_base+k; the daemon's listens on daemon_base+k (the forwarder between)."""
    paths = {}
    for who, base, device in (("sim", sim_base, "sim-ins.pty"), ("daemon", daemon_base, "ins.pty")):
        changes = {f"lidar.units[{k}].port": base + k for k in range(len(rig_value(rig_path, "lidar.units")))}
        changes.update({
            "ins.device": f"{work}/{device}",
            "outputs.modbus.port": daemon_base + 3,
            "outputs.can.interface": "",
            "status.socket_path": f"{work}/status.sock",
            "status.log_period_s": 5.0,
            "realtime.lidar.priority": 30,
            "realtime.ins.priority": 30,
            "realtime.perception.priority": 20,
        })
        paths[who] = write_rig(rig_path, os.path.join(work, f"{who}.yaml"), changes)
    return paths


class UdpForwarder(threading.Thread):
    """Simulator ports -> daemon ports, per unit: pass, drop, flood (each packet 10 times), time shift."""

    def __init__(self, sim_base, daemon_base, units=3):
        super().__init__(daemon=True)
        self.rx = []
        for k in range(units):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
            s.bind(("127.0.0.1", sim_base + k))
            self.rx.append(s)
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.dest = [("127.0.0.1", daemon_base + k) for k in range(units)]
        self.drop = [False] * units
        self.copies = 1
        self.time_shift_us = 0
        self.forwarded = 0
        self.stop = False

    def run(self):
        while not self.stop:
            ready, _, _ = select.select(self.rx, [], [], 0.2)
            for s in ready:
                k = self.rx.index(s)
                data = s.recv(2048)
                if self.drop[k]:
                    continue
                if self.time_shift_us and len(data) == PACKET_BYTES:
                    stamp, = struct.unpack_from("<I", data, DEVICE_TIME_OFFSET)
                    data = bytearray(data)
                    struct.pack_into("<I", data, DEVICE_TIME_OFFSET, (stamp + self.time_shift_us) % HOUR_US)
                    data = bytes(data)
                for _ in range(self.copies):
                    try:
                        self.tx.sendto(data, self.dest[k])
                    except OSError:
                        pass  # the daemon's receive buffer is full: the flood is meant to overrun it
                self.forwarded += 1


class PtyRelay(threading.Thread):
    """Reads the simulator's INS pty and writes into a pty of its own whose link the daemon opens.

    Modes: pass, silent (sentences swallowed), garbage_mixed (random bytes between sentences),
    garbage_only (random bytes instead of the sentences), edit (each whole line, newline included,
    through `self.edit`, which returns the bytes to send in its place), unplugged (the pty is closed
    and its link removed; plug() makes a new one).
    """

    def __init__(self, sim_link, link):
        super().__init__(daemon=True)
        self.src = os.open(sim_link, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.src)
        self.link = link
        self.mode = "pass"
        self.lock = threading.Lock()
        self.master = self.slave = None
        self.rng = random.Random(7)
        self.pending = b""
        self.edit = lambda line: line
        self.stop = False
        self.plug()

    def plug(self):
        with self.lock:
            self.master, self.slave = os.openpty()
            tty.setraw(self.slave)
            os.set_blocking(self.master, False)
            tmp = self.link + ".new"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(os.ttyname(self.slave), tmp)
            os.replace(tmp, self.link)

    def unplug(self):
        with self.lock:
            os.unlink(self.link)
            os.close(self.master)
            os.close(self.slave)
            self.master = self.slave = None

    def garbage(self, n):
        return bytes(self.rng.randrange(256) for _ in range(n))

    def write(self, data):
        with self.lock:
            if self.master is None:
                return
            try:
                os.write(self.master, data)
            except (BlockingIOError, OSError):
                pass  # nobody reads (the daemon between reopens): the line loses it, as a real one would

    def run(self):
        while not self.stop:
            ready, _, _ = select.select([self.src], [], [], 0.2)
            if not ready:
                continue
            try:
                data = os.read(self.src, 4096)
            except OSError:
                return  # the simulator ended
            mode = self.mode
            if mode not in ("garbage_mixed", "edit") and self.pending:
                self.write(self.pending)
                self.pending = b""
            if mode == "pass":
                self.write(data)
            elif mode == "garbage_mixed":
                # Noise on the line between sentences: every sentence itself arrives whole.
                lines = (self.pending + data).split(b"\n")
                self.pending = lines.pop()
                self.write(b"".join(self.garbage(40) + line + b"\n" for line in lines))
            elif mode == "edit":
                lines = (self.pending + data).split(b"\n")
                self.pending = lines.pop()
                self.write(b"".join(self.edit(line + b"\n") for line in lines))
            elif mode == "garbage_only":
                self.write(self.garbage(len(data)))


class Monitor(threading.Thread):
    """Reads the Modbus read block every READ_PERIOD_S: (t, status, heartbeat, std_m, x, y, z, fix_age_s)."""

    def __init__(self, port, t0):
        super().__init__(daemon=True)
        self.port, self.t0 = port, t0
        self.reads = []
        self.stop = False

    def run(self):
        client = ModbusTcpClient("127.0.0.1", port=self.port, timeout=1)
        m = REGISTERS
        while not self.stop:
            time.sleep(READ_PERIOD_S)
            try:
                r = m.read(client)
            except ModbusException:
                client.close()
                continue
            if r is None:
                continue
            std = max(m.value(r, "std_x_m"), m.value(r, "std_y_m"), m.value(r, "std_z_m"))
            self.reads.append((time.monotonic() - self.t0, int(m.value(r, "status")) & 0xFF, m.value(r, "heartbeat"),
                               std, m.value(r, "x_m"), m.value(r, "y_m"), m.value(r, "z_m"), m.value(r, "fix_age_s")))
        client.close()

    def between(self, t_a, t_b):
        return [r for r in self.reads if t_a <= r[0] < t_b]


def status_json(sock_path):
    try:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(2)
        s.connect(sock_path)
        s.sendall(b"json\n")
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            buf += chunk
        s.close()
        return json.loads(buf)
    except (OSError, ValueError):
        return None


def many_modbus_clients(port, count):
    """`count` TCP connections at once, each sends one read of the block; returns (answered, closed, hung).

    They come from 25 addresses (127.0.2.1-25; loopback takes any 127/8 source bound before connect),
    as many hosts would: one address alone gets only outputs.modbus.max_clients_per_address slots."""
    conns = []
    for k in range(count):
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.settimeout(5)
        try:
            s.bind((f"127.0.2.{k % 25 + 1}", 0))
            s.connect(("127.0.0.1", port))
            conns.append(s)
        except OSError:
            s.close()
    request = struct.pack(">HHHBBHH", 1, 0, 6, 1, 3, 0, 66)
    for s in conns:
        try:
            s.sendall(request)
        except OSError:
            pass
    answered = closed = hung = 0
    for s in conns:
        try:
            reply = s.recv(512)
            if len(reply) >= 9 and reply[7] == 3:
                answered += 1
            else:
                closed += 1
        except socket.timeout:
            hung += 1
        except OSError:
            closed += 1
    for s in conns:
        s.close()
    return answered, closed, hung, len(conns)


def load_truth(path):
    rows = []
    with open(path) as f:
        next(f)
        for line in f:
            t, x, y, z = (float(v) for v in line.split(",")[:4])
            rows.append((t, x, y, z))
    t0 = rows[0][0]
    return [(t - t0, x, y, z) for t, x, y, z in rows]


def truth_at(rows, times, t):
    i = bisect.bisect_left(times, t)
    if i <= 0 or i >= len(rows):
        return None
    (t0, *a), (t1, *b) = rows[i - 1], rows[i]
    w = (t - t0) / (t1 - t0)
    return [a[k] + w * (b[k] - a[k]) for k in range(3)]


# Each fault: (name, how it starts, how it ends, check while it lasts, check after it ends).
GROUPS = {
    "lidar": ["one_unit", "all_units", "time_jump", "flood", "lookalike"],
    "ins_io": ["ins_garbage", "modbus_100", "sighup_bad"],
    # The INS away (silent, garbage only, unplugged: LiDAR-only fallback) and a 30 s occlusion.
    # LiDAR-only holds the INS's last attitude: as the machine turns on the S, the position drifts by
    # centimetres a second (15-20 cm after 5 s measured) and the published std grows with it.
    "ins_loss": ["ins_stop", "ins_garbage_only", "serial_unplug", "occlusion"],
}
# Faults that need simulator parameters for their slot.
SCENARIO_FAULTS = {"occlusion", "lookalike"}
FORWARDER_FAULTS = {"one_unit", "one_unit0", "one_unit1", "one_unit2", "all_units", "time_jump", "flood"}
RELAY_FAULTS = {"ins_stop", "ins_garbage", "ins_garbage_only", "serial_unplug"}


def fault_length(name):
    return OCCLUSION_S if name == "occlusion" else FAULT_S


def slot_length(name):
    return SLOT_S + fault_length(name) - FAULT_S


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--faults", default="lidar", help="a group (" + ", ".join(GROUPS) + ") or a comma list")
    args = ap.parse_args()
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    faults = GROUPS.get(args.faults) or args.faults.split(",")
    failures = []

    def check(ok, message):
        print(("ok:   " if ok else "FAIL: ") + message, flush=True)
        if not ok:
            failures.append(message)

    work = tempfile.mkdtemp(prefix="rhpos-faults-")
    # The forwarder and the relay cost CPU on a loaded machine: each runs only when a fault needs it.
    need_forwarder = any(f in FORWARDER_FAULTS for f in faults)
    need_relay = any(f in RELAY_FAULTS for f in faults)
    daemon_base = free_ports(4)
    sim_base = daemon_base
    while need_forwarder and abs(daemon_base - sim_base) < 10:
        sim_base = free_ports(3)
    configs = write_configs(args.config, work, sim_base, daemon_base)
    pty = os.path.join(work, "ins.pty")
    sim_pty = os.path.join(work, "sim-ins.pty") if need_relay else pty
    run_dir = os.path.join(work, "run")
    slots, t = {}, FIRST_FAULT_S
    for name in faults:
        slots[name] = t
        t += slot_length(name)
    duration_s = t + 2
    # The S drive stretched over the whole timetable: the machine is moving during every fault.
    sets = ["drive_s=%g" % max(30.0, duration_s - 10)]
    if "occlusion" in slots:
        sets += ["occlusion_start_s=%g" % slots["occlusion"], "occlusion_end_s=%g" % (slots["occlusion"] + OCCLUSION_S)]
    if "lookalike" in slots:
        # A sphere of the target's size 0.7 m beside it, at its height: the look-alike a gate must refuse.
        sets += ["lookalike_start_s=%g" % slots["lookalike"], "lookalike_end_s=%g" % (slots["lookalike"] + FAULT_S),
                 "lookalike_radius_m=0.15", "lookalike_x_m=-1.2", "lookalike_y_m=0", "lookalike_z_m=0"]
    else:
        sets += ["lookalike=0"]

    forwarder = UdpForwarder(sim_base, daemon_base) if need_forwarder else None
    if forwarder:
        forwarder.start()
    sim_cmd = [args.rhpos, "simulate", "s-curve", "--live", "--config", configs["sim"], "--pty-link", sim_pty,
               "--duration", str(duration_s), "--out", run_dir]
    for s in sets:
        sim_cmd += ["--set", s]
    sim = subprocess.Popen(sim_cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 30
    while not os.path.lexists(sim_pty) and time.monotonic() < deadline and sim.poll() is None:
        time.sleep(0.002)
    t0 = time.monotonic()  # simulator time 0
    if not os.path.lexists(sim_pty):
        print(sim.communicate()[0])
        sys.exit("FAIL: the simulator made no pseudo-terminal")
    relay = PtyRelay(sim_pty, pty) if need_relay else None
    if relay:
        relay.start()

    daemon_log = open(os.path.join(work, "rhposd.log"), "w")
    daemon = subprocess.Popen([args.rhposd, "--config", configs["daemon"]], stdout=daemon_log,
                              stderr=subprocess.STDOUT)
    monitor = Monitor(daemon_base + 3, t0)
    monitor.start()
    status_sock = os.path.join(work, "status.sock")

    def now():
        return time.monotonic() - t0

    def sleep_until(t):
        while now() < t and daemon.poll() is None and sim.poll() is None:
            time.sleep(0.05)

    def publishing(t_a, t_b, what):
        """The daemon is up and its heartbeat advanced over [t_a, t_b] without a long stall."""
        reads = monitor.between(t_a, t_b)
        beats = [r[2] for r in reads]
        stamps = [r[0] for r in reads]
        gaps = [b - a for a, b in zip(stamps, stamps[1:])] + [t_b - stamps[-1] if stamps else t_b - t_a]
        stalls, last_change = 0.0, stamps[0] if stamps else t_a
        for i in range(1, len(reads)):
            if beats[i] != beats[i - 1]:
                last_change = stamps[i]
            stalls = max(stalls, stamps[i] - last_change)
        check(daemon.poll() is None and len(reads) >= (t_b - t_a) / READ_PERIOD_S / 4 and
              beats == sorted(beats) and beats[-1] > beats[0] and stalls <= STALL_LIMIT_S,
              f"{what}: rhposd up, {len(reads)} Modbus reads, heartbeat {beats[0] if beats else '-'} -> "
              f"{beats[-1] if beats else '-'}, longest stand-still {stalls:.1f} s, longest read gap "
              f"{max(gaps):.1f} s")

    def recovered(t_end, t_limit, what):
        """Fused valid with a fresh fix, INS ok, nothing degraded, in three reads in a row before t_limit."""
        sleep_until(t_limit)
        reads = monitor.between(t_end, t_limit)
        good = FUSED_VALID | FIX_FRESH | INS_OK
        run, at = 0, None
        for r in reads:
            run = run + 1 if (r[1] & good) == good and not (r[1] & (DEGRADED | DEAD_RECKONING | LIDAR_ONLY)) else 0
            if run == 3:
                at = r[0]
                break
        check(at is not None, f"{what}: recovered to fused valid " +
              (f"{at - t_end:.1f} s after the fault ended" if at is not None else
               f"NOT within {t_limit - t_end:.0f} s (last status 0x{reads[-1][1]:02x})" if reads else "(no reads)"))

    def statuses(t_a, t_b):
        return [r[1] for r in monitor.between(t_a, t_b)]

    def share(t_a, t_b, predicate):
        s = statuses(t_a, t_b)
        return (sum(1 for x in s if predicate(x)) / len(s)) if s else 0.0, len(s)

    # Before the first fault: the daemon runs fused valid.
    sleep_until(FIRST_FAULT_S - 0.5)
    first = next((r[0] for r in monitor.reads if r[1] & FUSED_VALID), None)
    check(first is not None, f"fused valid before the first fault (first at {first} s)")
    publishing(FIRST_FAULT_S - 6, FIRST_FAULT_S - 0.5, "before the faults")

    truth_checks = []  # (t_a, t_b, limit_m, what[, status]): reads with that status bit against truth.csv
    for name in faults:
        t_a = slots[name]
        t_b = t_a + fault_length(name)
        t_limit = t_a + slot_length(name) - 0.5
        sleep_until(t_a)
        before = status_json(status_sock)
        print(f"--- {name}: {t_a:.0f} s .. {t_b:.0f} s", flush=True)
        if name.startswith("one_unit"):
            unit = int(name[-1]) if name[-1].isdigit() else 1
            forwarder.drop[unit] = True
            sleep_until(t_b)
            st = status_json(status_sock)
            forwarder.drop[unit] = False
            f, n = share(t_a + 1.5, t_b, lambda s: (s & (FUSED_VALID | FIX_FRESH)) == (FUSED_VALID | FIX_FRESH))
            check(f >= 0.8, f"one unit silent: fused valid with fresh fixes in {f * 100:.0f} % of {n} reads")
            check(st is not None and all(u["quiet"] == (k == unit) for k, u in enumerate(st["units"])),
                  "one unit silent: the status reports that unit quiet, the others not")
            check(st is not None and before is not None and st["fixes"]["count"] > before["fixes"]["count"] + 5,
                  f"one unit silent: fixes go on ({before and before['fixes']['count']} -> "
                  f"{st and st['fixes']['count']})")
            truth_checks.append((t_a, t_b, 0.10, "one unit silent"))
        elif name in ("all_units", "occlusion"):
            if name == "all_units":
                forwarder.drop = [True] * 3
            sleep_until(t_b)
            st = status_json(status_sock)
            if name == "all_units":
                forwarder.drop = [False] * 3
            what = "all units silent" if name == "all_units" else "target occluded"
            dr = [r for r in monitor.between(t_a + 2.0, t_b) if r[1] & DEAD_RECKONING]
            f, n = share(t_a + 2.0, t_b, lambda s: s & DEAD_RECKONING and s & DEGRADED and not s & FUSED_VALID)
            check(f >= 0.9, f"{what}: dead reckoning, degraded, not fused valid in {f * 100:.0f} % of {n} reads")
            check(len(dr) >= 2 and dr[-1][3] > dr[0][3],
                  f"{what}: the standard deviation grows ({dr[0][3] if dr else '-'} -> {dr[-1][3] if dr else '-'} m)")
            if name == "all_units":
                check(st is not None and all(u["quiet"] for u in st["units"]), "all units silent: all reported quiet")
            else:
                truth_checks.append((t_b, t_limit, 0.10, "after the occlusion"))
        elif name == "time_jump":
            before = status_json(status_sock)
            forwarder.time_shift_us = 7 * 1000000  # every unit's device clock 7 s ahead, then back
            sleep_until(t_a + FAULT_S / 2)
            forwarder.time_shift_us = -2 * 1000000 + HOUR_US  # and 2 s behind
            sleep_until(t_b)
            forwarder.time_shift_us = 0
            time.sleep(0.3)
            jumped = status_json(status_sock)
            # One datagram larger than any unit sends, from the unit's own source: an error of that unit.
            for dest in forwarder.dest:
                forwarder.tx.sendto(bytes(3000), dest)
            time.sleep(0.3)
            after = status_json(status_sock)
            if before and jumped and after:
                e0, e1, e2 = ([u["errors"] for u in s["units"]] for s in (before, jumped, after))
                check(all(b >= a + 2 for a, b in zip(e0, e1)),
                      f"device clock jumps: counted as errors of every unit in the status ({e0} -> {e1})")
                check(all(c >= b + 1 for b, c in zip(e1, e2)),
                      f"an oversize datagram: counted as an error of every unit in the status ({e1} -> {e2})")
            else:
                check(False, "time jump: the status socket answered")
        elif name == "flood":
            sent_before = forwarder.forwarded
            forwarder.copies = 10
            sleep_until(t_b)
            forwarder.copies = 1
            st = status_json(status_sock)
            print(f"flood: {forwarder.forwarded - sent_before} packets forwarded 10 times; status after: "
                  f"{st and st['units']}", flush=True)
        elif name == "lookalike":
            sleep_until(t_b)
            # Never a wrong fix: every read is fused valid (checked against truth below) or flagged.
            f, n = share(t_a, t_b, lambda s: s & FUSED_VALID)
            g, _ = share(t_a, t_b, lambda s: s & FUSED_VALID or s & DEAD_RECKONING)
            check(n > 0 and g == 1.0, f"look-alike in view: fused valid in {f * 100:.0f} % of {n} reads, "
                  f"the others flagged dead reckoning ({g * 100:.0f} % either)")
            truth_checks.append((t_a, t_b + 2, 0.10, "look-alike in view"))
        elif name == "ins_stop":
            relay.mode = "silent"
            sleep_until(t_b)
            relay.mode = "pass"
            f, n = share(t_a + 1.5, t_b, lambda s: not s & FUSED_VALID and not s & INS_OK and s & LIDAR_ONLY)
            check(f >= 0.9, f"INS silent: not fused valid, INS not ok, LiDAR only in {f * 100:.0f} % of {n} reads")
            truth_checks.append((t_a + 1.5, t_b, 0.25, "INS silent", LIDAR_ONLY))
        elif name == "ins_garbage":
            relay.mode = "garbage_mixed"
            sleep_until(t_b)
            relay.mode = "pass"
            st = status_json(status_sock)
            check(st is not None and before is not None and st["ins"]["errors"] > before["ins"]["errors"] + 20,
                  f"INS garbage: counted as INS errors ({before and before['ins']['errors']} -> "
                  f"{st and st['ins']['errors']})")
            f, n = share(t_a + 0.5, t_b, lambda s: s & FUSED_VALID)
            check(f >= 0.8, f"INS garbage between good sentences: fused valid in {f * 100:.0f} % of {n} reads")
        elif name == "ins_garbage_only":
            relay.mode = "garbage_only"
            sleep_until(t_b)
            relay.mode = "pass"
            f, n = share(t_a + 1.5, t_b, lambda s: not s & FUSED_VALID and not s & INS_OK and s & LIDAR_ONLY)
            check(f >= 0.9, f"INS garbage only: not fused valid, INS not ok, LiDAR only in {f * 100:.0f} % of {n} reads")
            truth_checks.append((t_a + 1.5, t_b, 0.25, "INS garbage only", LIDAR_ONLY))
        elif name == "serial_unplug":
            relay.unplug()
            sleep_until(t_b)
            relay.plug()
            f, n = share(t_a + 1.5, t_b, lambda s: not s & FUSED_VALID and not s & INS_OK and s & LIDAR_ONLY)
            check(f >= 0.9, f"serial device unplugged: not fused valid, INS not ok, LiDAR only in {f * 100:.0f} % "
                  f"of {n} reads")
            truth_checks.append((t_a + 1.5, t_b, 0.25, "serial device unplugged", LIDAR_ONLY))
        elif name == "modbus_100":
            answered, closed, hung, connected = many_modbus_clients(daemon_base + 3, 100)
            st = status_json(status_sock)
            check(connected == 100 and hung == 0 and answered >= 16,
                  f"100 Modbus connections at once: {connected} connected, {answered} answered, {closed} closed "
                  f"at once (beyond max_clients), {hung} left hanging")
            sleep_until(t_b)
            answered, closed, hung, connected = many_modbus_clients(daemon_base + 3, 5)
            check(answered == 5, f"after them: 5 new clients, {answered} answered")
        elif name == "sighup_bad":
            good = open(configs["daemon"]).read()
            with open(configs["daemon"], "w") as fcfg:
                fcfg.write(good.replace("fix_timeout_s: 1.0", "fix_timeout_s: -3", 1) + "\nnot: [valid yaml\n")
            daemon.send_signal(signal.SIGHUP)
            sleep_until(t_a + 2)
            with open(configs["daemon"], "w") as fcfg:
                fcfg.write(good)
            sleep_until(t_b)
            f, n = share(t_a, t_b, lambda s: s & FUSED_VALID)
            check(f >= 0.9, f"bad configuration on SIGHUP: fused valid on the old one in {f * 100:.0f} % of {n} reads")
            log = open(os.path.join(work, "rhposd.log")).read()
            check(re.search(r"reload.*(refus|reject|kept|keep)", log, re.I) is not None,
                  "bad configuration on SIGHUP: the refusal is logged")
        publishing(t_a, t_b, f"{name} during the fault")
        recovered(t_b, t_limit, name)
        publishing(t_b, t_limit, f"{name} after the fault")

    sim_out = sim.communicate()[0]
    monitor.stop = True
    for part in (relay, forwarder):
        if part:
            part.stop = True
    monitor.join(timeout=5)
    alive = daemon.poll() is None
    daemon.send_signal(signal.SIGTERM)
    try:
        rc = daemon.wait(timeout=10)
    except subprocess.TimeoutExpired:
        daemon.kill()
        rc = None
    daemon_log.close()
    log_text = open(os.path.join(work, "rhposd.log")).read()
    check(alive and rc == 0 and "stopped cleanly" in log_text, f"rhposd up to the end, exit {rc} after SIGTERM")

    truth_path = os.path.join(run_dir, "truth.csv")
    if truth_checks and os.path.exists(truth_path):
        rows = load_truth(truth_path)
        times = [r[0] for r in rows]
        for t_a, t_b, limit_m, what, *bit in truth_checks:
            bit = bit[0] if bit else FUSED_VALID
            kind = "LiDAR-only" if bit == LIDAR_ONLY else "fused-valid"
            errors = []
            for r in monitor.between(t_a, t_b):
                if r[1] & bit:
                    p = truth_at(rows, times, r[0])
                    if p is not None:
                        errors.append(((r[4] - p[0]) ** 2 + (r[5] - p[1]) ** 2 + (r[6] - p[2]) ** 2) ** 0.5)
            worst = max(errors) if errors else float("inf")
            check(worst <= limit_m and (errors or what.startswith("look-alike")), f"{what}: {len(errors)} {kind} poses within "
                  f"{worst * 100:.1f} cm of truth (limit {limit_m * 100:.0f} cm)")

    if failures:
        print("--- simulator ---\n" + sim_out[-2000:])
        print("--- rhposd log (tail) ---\n" + log_text[-6000:])
        print(f"work folder kept: {work}")
        sys.exit(1)
    print("--- rhposd log (tail) ---\n" + log_text[-1500:])
    subprocess.run(["rm", "-rf", work])


if __name__ == "__main__":
    main()
