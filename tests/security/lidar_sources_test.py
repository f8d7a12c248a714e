#!/usr/bin/python3
"""LiDAR sources on the running daemon: `rhpos simulate s-curve --live` -> forwarder -> rhposd.

The simulator's packets reach the daemon through a forwarder in this process (from 127.0.0.1, the
units' configured source). While the machine drives the S:
- a spoofer on 127.0.0.2 sends every packet of one unit again, its device clock 0.2 s ahead and its
  azimuths turned by 5 degree (the sphere seen some 25 cm aside): the daemon must drop and count
  them (foreign_packets), and every fused-valid pose read over Modbus stays with the truth;
- the same spoofed copies from the unit's own address (a forged source): the daemon must raise a
  sender conflict for that unit, withdraw fused validity while it lasts and for the hold-off after,
  and come back to fused valid;
- a second socket trying to bind a unit's port (with SO_REUSEADDR and SO_REUSEPORT, as a thief
  would) must fail while the unit keeps being received.

Every pose the daemon published fused valid while a spoofer sent (its black box's outputs.csv: the
pose, its time and its std, exactly as the outputs carried them) lies within its own std of the
truth at the pose's time: at most 4 std per axis, plus 5 mm for placing the truth in time. Believed,
the spoofer would move the pose 20 cm, some 40 std.
"""

import csv
import glob

import argparse
import errno
import logging
import os
import select
import socket
import struct
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "faults"))
from faults_test import (DEVICE_TIME_OFFSET, FUSED_VALID, FIX_FRESH, HOUR_US, INS_OK, PACKET_BYTES, Monitor,  # noqa: E402
                         UdpForwarder, free_ports, load_truth, status_json, truth_at, write_configs)
from live import Checks, finish, stop, wait_for_path, write_rig  # noqa: E402

SPOOFED_UNIT = 1
SPOOF_CLOCK_AHEAD_US = 200000
SPOOF_TURN_CDEG = 500
FOREIGN = (14.0, 24.0)       # the spoofer on 127.0.0.2
FORGED = (28.0, 33.0)        # the spoofer on the unit's own address
HOLD_OFF_S = 5.0             # drivers/lidar/decoder.hpp kConflictHoldOffS
RECOVERY_LIMIT_S = 12.0      # fused valid again this long after the hold-off ended (loaded machine)
DURATION_S = FORGED[1] + HOLD_OFF_S + RECOVERY_LIMIT_S + 3
# A read is taken up to READ_PERIOD_S after the pose it shows was published: at the S's speed that
# and the 5 cm validity limit bound how far a valid pose may be from the truth at the read's time.
TRUTH_LIMIT_M = 0.10
SPOOF_SHIFT_M = 0.20         # what the spoofer would move the pose by (at least), were it believed
VALID_STD_LIMIT = 4.0        # a published valid pose: within this many of its std of truth, per axis ...
TRUTH_TIME_ALLOWANCE_M = 0.005  # ... plus this, for the truth placed in time by the simulator's start


def spoofed(data):
    """The packet from a second clock: device time 0.2 s ahead, every block turned by 5 degree."""
    if len(data) != PACKET_BYTES:
        return data
    out = bytearray(data)
    stamp, = struct.unpack_from("<I", out, DEVICE_TIME_OFFSET)
    struct.pack_into("<I", out, DEVICE_TIME_OFFSET, (stamp + SPOOF_CLOCK_AHEAD_US) % HOUR_US)
    for b in range(12):
        az, = struct.unpack_from("<H", out, b * 100 + 2)
        struct.pack_into("<H", out, b * 100 + 2, (az + SPOOF_TURN_CDEG) % 36000)
    return bytes(out)


class SpoofingForwarder(UdpForwarder):
    """The faults test's forwarder, and a spoofer sending a copy of one unit's packets from `spoof_from`."""

    def __init__(self, sim_base, daemon_base):
        super().__init__(sim_base, daemon_base)
        self.spoof_from = None
        self.spoofer = {}
        self.spoofed = 0

    def spoof(self, address):
        if address and address not in self.spoofer:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((address, 0))
            self.spoofer[address] = s
        self.spoof_from = address

    def run(self):
        while not self.stop:
            ready, _, _ = select.select(self.rx, [], [], 0.2)
            for s in ready:
                k = self.rx.index(s)
                data = s.recv(2048)
                try:
                    self.tx.sendto(data, self.dest[k])
                    if self.spoof_from and k == SPOOFED_UNIT:
                        self.spoofer[self.spoof_from].sendto(spoofed(data), self.dest[k])
                        self.spoofed += 1
                except OSError:
                    pass
                self.forwarded += 1


def try_bind(address, port):
    """errno of binding a UDP socket to address:port with SO_REUSEADDR and SO_REUSEPORT (0: bound)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    try:
        s.bind((address, port))
        return 0
    except OSError as e:
        return e.errno
    finally:
        s.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    args = ap.parse_args()
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    check = Checks()

    work = tempfile.mkdtemp(prefix="rhpos-sources-")
    daemon_base = free_ports(4)
    sim_base = daemon_base
    while abs(daemon_base - sim_base) < 10:
        sim_base = free_ports(3)
    configs = write_configs(args.config, work, sim_base, daemon_base)
    blackbox = os.path.join(work, "blackbox")
    write_rig(configs["daemon"], configs["daemon"], {"recording.enabled": True, "recording.directory": blackbox})
    pty = os.path.join(work, "ins.pty")
    run_dir = os.path.join(work, "run")
    forwarder = SpoofingForwarder(sim_base, daemon_base)
    forwarder.start()
    sim = subprocess.Popen([args.rhpos, "simulate", "s-curve", "--live", "--config", configs["sim"], "--pty-link", pty,
                            "--duration", str(DURATION_S), "--out", run_dir, "--set", "drive_s=%g" % (DURATION_S - 5),
                            "--set", "lookalike=0"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    made = wait_for_path(pty, sim, 30)
    t0 = time.monotonic()
    if not made:
        print(sim.communicate()[0])
        sys.exit("FAIL: the simulator made no pseudo-terminal")
    daemon_log = open(os.path.join(work, "rhposd.log"), "w")
    daemon = subprocess.Popen([args.rhposd, "--config", configs["daemon"]], stdout=daemon_log, stderr=subprocess.STDOUT)
    monitor = Monitor(daemon_base + 3, t0)
    monitor.start()
    status_sock = os.path.join(work, "status.sock")

    def now():
        return time.monotonic() - t0

    def sleep_until(t):
        while now() < t and daemon.poll() is None and sim.poll() is None:
            time.sleep(0.05)

    sleep_until(FOREIGN[0] - 0.5)
    first = next((r[0] for r in monitor.reads if r[1] & FUSED_VALID), None)
    check(first is not None, f"fused valid before the spoofer starts (first at {first} s)")

    # 1. A foreign sender on 127.0.0.2.
    print(f"--- foreign sender 127.0.0.2: {FOREIGN[0]:.0f} s .. {FOREIGN[1]:.0f} s", flush=True)
    before = status_json(status_sock)
    forwarder.spoof("127.0.0.2")
    sleep_until(FOREIGN[1])
    during = status_json(status_sock)
    forwarder.spoof(None)
    sent = forwarder.spoofed
    unit = during["units"][SPOOFED_UNIT] if during else None
    others = [u for k, u in enumerate(during["units"]) if k != SPOOFED_UNIT] if during else []
    check(unit is not None and before is not None and
          unit["foreign_packets"] - before["units"][SPOOFED_UNIT]["foreign_packets"] >= 0.9 * sent,
          f"foreign sender: {unit['foreign_packets'] if unit else '-'} foreign packets counted of {sent} sent")
    check(unit is not None and (unit["last_foreign_sender"] or "").startswith("127.0.0.2:"),
          f"foreign sender: the status names it ({unit['last_foreign_sender'] if unit else '-'})")
    check(all(u["foreign_packets"] == 0 for u in others), "foreign sender: the other units counted none")
    check(unit is not None and not unit["quiet"] and not unit["sender_conflict"] and
          unit["packets"] > before["units"][SPOOFED_UNIT]["packets"] + 5000,
          "foreign sender: the unit's own packets keep coming, no conflict, not quiet")
    reads = monitor.between(FOREIGN[0] + 1, FOREIGN[1])
    valid = [r for r in reads if r[1] & FUSED_VALID]
    check(len(valid) >= 0.8 * len(reads) > 0,
          f"foreign sender: fused valid in {len(valid)} of {len(reads)} reads")

    # 2. The same copies from the unit's own address: two device clocks on one port.
    sleep_until(FORGED[0])
    print(f"--- forged source 127.0.0.1: {FORGED[0]:.0f} s .. {FORGED[1]:.0f} s", flush=True)
    conflicts_before = status_json(status_sock)
    forwarder.spoof("127.0.0.1")
    sleep_until(FORGED[1])
    during = status_json(status_sock)
    forwarder.spoof(None)
    unit = during["units"][SPOOFED_UNIT] if during else None
    check(unit is not None and unit["sender_conflict"] and
          unit["sender_conflicts"] == conflicts_before["units"][SPOOFED_UNIT]["sender_conflicts"] + 1,
          f"forged source: sender conflict raised for unit {SPOOFED_UNIT} "
          f"({unit['sender_conflicts'] if unit else '-'} in all)")
    check(during is not None and all(not u["sender_conflict"] for k, u in enumerate(during["units"]) if k != SPOOFED_UNIT),
          "forged source: no conflict on the other units")
    withdrawn = monitor.between(FORGED[0] + 0.5, FORGED[1] + HOLD_OFF_S - 0.5)
    check(withdrawn and all(not (r[1] & FUSED_VALID) for r in withdrawn),
          f"forged source: fused validity withdrawn during the conflict and its hold-off "
          f"({sum(1 for r in withdrawn if r[1] & FUSED_VALID)} valid of {len(withdrawn)} reads)")
    t_end = FORGED[1] + HOLD_OFF_S
    sleep_until(t_end + RECOVERY_LIMIT_S)
    good = FUSED_VALID | FIX_FRESH | INS_OK
    back = next((r[0] for r in monitor.between(t_end, t_end + RECOVERY_LIMIT_S) if (r[1] & good) == good), None)
    check(back is not None, f"forged source: fused valid again {back - t_end:.1f} s after the hold-off" if back
          else f"forged source: NOT fused valid within {RECOVERY_LIMIT_S:.0f} s after the hold-off")
    after = status_json(status_sock)
    check(after is not None and not after["units"][SPOOFED_UNIT]["sender_conflict"],
          "forged source: the conflict is over in the status")

    # 3. A stolen port: nobody else can bind a unit's port, reuse options or not.
    for k in range(3):
        for address in ("127.0.0.1", "0.0.0.0"):
            e = try_bind(address, daemon_base + k)
            check(e == errno.EADDRINUSE, f"stolen port: binding {address}:{daemon_base + k} fails "
                  f"({errno.errorcode.get(e, 'bound') if e else 'BOUND'})")
    p0 = status_json(status_sock)
    time.sleep(1.0)
    p1 = status_json(status_sock)
    check(p0 is not None and p1 is not None and
          all(b["packets"] > a["packets"] + 300 and not b["quiet"] for a, b in zip(p0["units"], p1["units"])),
          "stolen port: every unit still received (" +
          (", ".join(str(b["packets"] - a["packets"]) for a, b in zip(p0["units"], p1["units"])) if p1 else "-") +
          " packets in 1 s)")

    sleep_until(DURATION_S - 1)
    forwarder.stop = True
    monitor.stop = True
    monitor.join(timeout=5)
    alive = daemon.poll() is None
    rc = stop(daemon, 10)
    daemon_log.close()
    sim_out = sim.communicate(timeout=30)[0]
    log_text = open(os.path.join(work, "rhposd.log")).read()
    check(alive and rc == 0 and "stopped cleanly" in log_text, f"rhposd up to the end, exit {rc} after SIGTERM")
    check("datagram from 127.0.0.2:" in log_text, "the log names the foreign sender")
    check("SENDER CONFLICT" in log_text, "the log reports the sender conflict")

    # Every fused-valid pose, spoofer or not, is where the machine is: the spoofer moved nothing.
    # A read shows a pose published up to READ_PERIOD_S earlier, so each has some error against the
    # truth at the read's time even without a spoofer: the spoofer's effect is the difference from
    # the reads before it, which must stay within the published std.
    truth_path = os.path.join(run_dir, "truth.csv")
    rows = load_truth(truth_path) if os.path.exists(truth_path) else []
    times = [r[0] for r in rows]

    def valid_errors(t_a, t_b):
        errors, stds = [], []
        for r in monitor.between(t_a, t_b):
            if r[1] & FUSED_VALID:
                p = truth_at(rows, times, r[0])
                if p is not None:
                    errors.append(((r[4] - p[0]) ** 2 + (r[5] - p[1]) ** 2 + (r[6] - p[2]) ** 2) ** 0.5)
                    stds.append(r[3])
        return sorted(errors), stds

    base, _ = valid_errors(FOREIGN[0] - 6, FOREIGN[0])
    base_median = base[len(base) // 2] if base else float("inf")
    check(len(base) > 20, f"before the spoofer: {len(base)} fused-valid poses, median {base_median * 100:.1f} cm, "
          f"worst {base[-1] * 100 if base else 0:.1f} cm from truth")
    for t_a, t_b, what in ((FOREIGN[0], FOREIGN[1] + 2, "foreign sender"), (FORGED[0], t_end + RECOVERY_LIMIT_S, "forged source")):
        errors, stds = valid_errors(t_a, t_b)
        worst = errors[-1] if errors else float("inf")
        median = errors[len(errors) // 2] if errors else float("inf")
        std = max(stds) if stds else 0.0
        check(errors and worst <= TRUTH_LIMIT_M and worst < SPOOF_SHIFT_M and median <= base_median + std,
              f"{what}: {len(errors)} fused-valid poses, median {median * 100:.1f} cm (before: {base_median * 100:.1f} cm; "
              f"published std up to {std * 100:.1f} cm), worst {worst * 100:.1f} cm from truth (limit {TRUTH_LIMIT_M * 100:.0f} cm)")

    # What the outputs carried (the black box), against truth at each pose's own time.
    outputs = sorted(glob.glob(os.path.join(blackbox, "*", "outputs.csv")))
    check(len(outputs) == 1, f"the black box wrote one run folder: {outputs}")
    published = []
    for path in outputs:
        with open(path) as f:
            published += list(csv.DictReader(f))
    for t_a, t_b, what in ((FOREIGN[0], FOREIGN[1] + 2, "foreign sender"), (FORGED[0], t_end + RECOVERY_LIMIT_S, "forged source")):
        n, worst, worst_row = 0, 0.0, None
        for row in published:
            t_out = float(row["t_out"]) - t0
            if not (t_a <= t_out <= t_b) or not int(row["status"]) & FUSED_VALID:
                continue
            p = truth_at(rows, times, float(row["t"]) - t0)
            if p is None:
                continue
            n += 1
            for axis, truth in zip("xyz", p):
                err = abs(float(row[axis]) - truth)
                sigmas = max(0.0, err - TRUTH_TIME_ALLOWANCE_M) / max(float(row["std_" + axis]), 1e-6)
                if sigmas > worst:
                    worst, worst_row = sigmas, (axis, err, float(row["std_" + axis]), t_out)
        detail = (f"worst {worst_row[0]} {worst_row[1] * 100:.2f} cm with std {worst_row[2] * 100:.2f} cm at "
                  f"{worst_row[3]:.2f} s" if worst_row else "")
        check(n > 20 and worst <= VALID_STD_LIMIT,
              f"{what}: {n} poses published fused valid, each within its std of truth: largest "
              f"{worst:.2f} std beyond {TRUTH_TIME_ALLOWANCE_M * 1000:.0f} mm (limit {VALID_STD_LIMIT:.0f}); {detail}")

    finish(check, work, sim_out, log_text)


if __name__ == "__main__":
    main()
