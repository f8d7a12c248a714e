#!/usr/bin/python3
"""INS plausibility on the running daemon: `rhpos simulate s-curve --live` -> INS relay -> rhposd.

Well-formed $GPFPD sentences (correct checksum, every field in range) describing motions no
roadheader makes are slipped into the INS line, one of each kind, each right after a real sentence:
altitude 99 999 m, heading +180 degree, velocity 999 m/s, latitude +0.001 degree, roll +5 degree in
one sample. Checks: no sample is refused before the first injection (the live stream with its
jitter is ordinary motion); every read of the Modbus pose block that says fused valid is within 5 cm
of truth (and the poses stay valid: a spike is dropped, not a reason to withdraw validity); the
status JSON counts each refusal under its reason; the log names the field and the limit.

Each read is compared with truth at the time of the pose it holds, not at the time it was read: the
block holds the newest pose, which on a loaded host is a few hundred milliseconds old by the time
the read returns (the relay, the daemon's threads), and at this run's speed (8.5 m in about 20 s)
0.2 s is 7 cm. The pose's time comes from its sequence number (Modbus heartbeat), mapped to the
daemon's clock (CLOCK_MONOTONIC, Python's time.monotonic()) by the poses of the status JSON sampled
alongside.
"""

import argparse
import bisect
import logging
import os
import re
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "faults"))
from faults_test import (FUSED_VALID, Monitor, PtyRelay, free_ports, load_truth, status_json,  # noqa: E402
                         truth_at, write_configs)
from live import Checks, finish, stop, wait_for_path  # noqa: E402

FIRST_INJECTION_S = 16.0
INJECTION_PERIOD_S = 3.0
LIMIT_M = 0.05


def checksum(body):
    x = 0
    for b in body:
        x ^= b
    return x


def spoil_gpfpd(line, field, change):
    """`line` (a $GPFPD sentence, bytes) with field number `field` changed by `change(float) -> float`,
    written with as many decimals as it had, and its checksum recomputed."""
    text = line.rstrip(b"\r\n")
    star = text.rindex(b"*")
    fields = text[1:star].split(b",")
    old = fields[field].decode()
    decimals = len(old.split(".")[1]) if "." in old else 0
    fields[field] = (f"%.{decimals}f" % change(float(old))).encode()
    body = b",".join(fields)
    return b"$" + body + b"*%02X\r\n" % checksum(body)


# $GPFPD,GPSWeek,GPSTime,Heading,Pitch,Roll,Latitude,Longitude,Altitude,Ve,Vn,Vu,...
KINDS = [
    ("altitude 99 999 m", 8, lambda v: 99999.0, "position_step", "altitude"),
    ("heading +180 degree", 3, lambda v: (v + 180.0) % 360.0, "attitude_step", "heading"),
    ("velocity 999 m/s", 10, lambda v: 999.0, "speed", "velocity"),
    ("latitude +0.001 degree", 6, lambda v: v + 0.001, "position_step", "latitude"),
    ("roll +5 degree in one sample", 5, lambda v: v + 5.0, "attitude_step", "roll"),
]


class PoseClock(threading.Thread):
    """Samples the status JSON's pose (sequence, time on the daemon's clock) every 0.2 s."""

    def __init__(self, sock_path):
        super().__init__(daemon=True)
        self.sock_path = sock_path
        self.samples = []  # (sequence, t_s, t_read)
        self.stop = False

    def run(self):
        while not self.stop:
            time.sleep(0.2)
            j = status_json(self.sock_path)
            t_read = time.monotonic()
            if j is None or not j.get("pose") or not j["pose"].get("count"):
                continue
            p = j["pose"]
            if not self.samples or p["sequence"] > self.samples[-1][0]:
                self.samples.append((p["sequence"], p["t_s"], t_read))

    def time_of(self, sequence):
        """The daemon-clock time of pose `sequence`, interpolated between the sampled ones (None outside)."""
        seqs = [s[0] for s in self.samples]
        i = bisect.bisect_left(seqs, sequence)
        if i < len(seqs) and seqs[i] == sequence:
            return self.samples[i][1]
        if i <= 0 or i >= len(seqs):
            return None
        (s0, t0, _), (s1, t1, _) = self.samples[i - 1], self.samples[i]
        return t0 + (sequence - s0) * (t1 - t0) / (s1 - s0)


class Injector:
    """The relay's edit hook: passes every line, and after the next $GPFPD once armed adds its spoiled copy."""

    def __init__(self):
        self.lock = threading.Lock()
        self.armed = None
        self.sent = []

    def arm(self, kind):
        with self.lock:
            self.armed = kind

    def __call__(self, line):
        with self.lock:
            kind = self.armed
            if kind is None or not line.startswith(b"$GPFPD"):
                return line
            self.armed = None
        # A forger stamps a plausible device time, 1 ms after the real sentence's (a copy of its
        # time is older than nothing and is dropped as out of order before any check).
        bad = spoil_gpfpd(spoil_gpfpd(line, 2, lambda v: v + 0.001), kind[1], kind[2])
        self.sent.append((kind[0], bad))
        return line + bad


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--no-inject", action="store_true", help="the same run without injections (a baseline)")
    args = ap.parse_args()
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    check = Checks()

    work = tempfile.mkdtemp(prefix="rhpos-ins-plausibility-")
    base = free_ports(4)
    configs = write_configs(args.config, work, base, base)
    sim_pty, pty = os.path.join(work, "sim-ins.pty"), os.path.join(work, "ins.pty")
    run_dir = os.path.join(work, "run")
    last_s = FIRST_INJECTION_S + INJECTION_PERIOD_S * len(KINDS)
    duration_s = last_s + 4
    sim = subprocess.Popen([args.rhpos, "simulate", "s-curve", "--live", "--config", configs["sim"], "--pty-link",
                            sim_pty, "--duration", str(duration_s), "--out", run_dir,
                            "--set", "drive_s=%g" % (duration_s - 8), "--set", "lookalike=0"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    made = wait_for_path(sim_pty, sim)
    t0 = time.monotonic()
    if not made:
        print(sim.communicate()[0])
        sys.exit("FAIL: the simulator made no pseudo-terminal")
    relay = PtyRelay(sim_pty, pty)
    injector = Injector()
    relay.edit = injector
    relay.mode = "edit"
    relay.start()
    daemon_log = open(os.path.join(work, "rhposd.log"), "w")
    daemon = subprocess.Popen([args.rhposd, "--config", configs["daemon"]], stdout=daemon_log,
                              stderr=subprocess.STDOUT)
    monitor = Monitor(base + 3, t0)
    monitor.start()
    status_sock = os.path.join(work, "status.sock")
    pose_clock = PoseClock(status_sock)
    pose_clock.start()

    def sleep_until(t):
        while time.monotonic() - t0 < t and daemon.poll() is None and sim.poll() is None:
            time.sleep(0.05)

    sleep_until(FIRST_INJECTION_S - 0.5)
    first = next((r[0] for r in monitor.reads if r[1] & FUSED_VALID), None)
    check(first is not None, f"fused valid before the first injection (first at {first} s)")
    before = status_json(status_sock)
    check(before is not None and before["ins"]["refused"]["total"] == 0,
          "live INS stream before the injections: no sample refused (" +
          (str(before["ins"]["refused"]) if before else "no status") + ")")
    for k, kind in enumerate(KINDS):
        sleep_until(FIRST_INJECTION_S + INJECTION_PERIOD_S * k)
        if not args.no_inject:
            injector.arm(kind)
        print(f"--- injecting {kind[0]} at {time.monotonic() - t0:.1f} s", flush=True)
    sleep_until(last_s)
    after = status_json(status_sock)
    check(len(injector.sent) == len(KINDS), f"{len(injector.sent)} of {len(KINDS)} sentences injected")
    if after is not None:
        refused = after["ins"]["refused"]
        print(f"status after: ins {after['ins']}, fixes {after['fixes']}", flush=True)
        expected = {}
        for kind in KINDS:
            expected[kind[3]] = expected.get(kind[3], 0) + 1
        for reason, n in expected.items():
            check(refused[reason] >= n, f"status counts {refused[reason]} {reason} refusals (>= {n} injected)")
        check(refused["total"] >= len(KINDS), f"status counts {refused['total']} refusals in all")
    else:
        check(False, "status JSON after the injections")

    sim_out = sim.communicate()[0]
    monitor.stop = True
    pose_clock.stop = True
    relay.stop = True
    monitor.join(timeout=5)
    pose_clock.join(timeout=5)
    alive = daemon.poll() is None
    rc = stop(daemon)
    daemon_log.close()
    log_text = open(os.path.join(work, "rhposd.log")).read()
    check(alive and rc == 0, f"rhposd up to the end, exit {rc} after SIGTERM")
    # The log is rate-limited (logging.repeat_interval_s): the first refusal, the altitude, is always there.
    check(re.search(r"INS sample refused \(position_step\): altitude 99999 m stepped .* at most", log_text) is not None,
          "the log names the reason, the field, the value and the limit")

    rows = load_truth(os.path.join(run_dir, "truth.csv"))
    times = [r[0] for r in rows]
    reads = monitor.between(FIRST_INJECTION_S - 1, last_s)
    valid = [r for r in reads if r[1] & FUSED_VALID]
    lags = sorted(s[2] - s[1] for s in pose_clock.samples)
    if lags:
        print(f"pose age when read from the status JSON: median {lags[len(lags) // 2] * 1000:.0f} ms, "
              f"largest {lags[-1] * 1000:.0f} ms ({len(lags)} samples)", flush=True)

    def distance(r, t):
        p = truth_at(rows, times, t)
        return None if p is None else ((r[4] - p[0]) ** 2 + (r[5] - p[1]) ** 2 + (r[6] - p[2]) ** 2) ** 0.5

    errors, read_time_worst_m = [], 0.0
    for r in valid:
        t_pose = pose_clock.time_of(r[2])
        e = distance(r, t_pose - t0) if t_pose is not None else None
        if e is not None:
            errors.append((e, r))
        e_read = distance(r, r[0])
        if e_read is not None:
            read_time_worst_m = max(read_time_worst_m, e_read)
    print(f"largest distance from truth at the read's time instead of the pose's: {read_time_worst_m * 100:.1f} cm "
          "(not checked: the pose is older than the read)", flush=True)
    check(len(errors) >= len(valid) * 0.9, f"{len(errors)} of {len(valid)} valid reads placed in time by their sequence")
    worst = max(errors, key=lambda e: e[0]) if errors else (float("inf"), None)
    for e, r in errors:
        if e > LIMIT_M / 2:
            print(f"  read at {r[0]:.2f} s: status 0x{r[1]:02x}, {e * 100:.1f} cm from truth, std {r[3] * 100:.2f} cm, "
                  f"fix age {r[7]:.2f} s", flush=True)
    if errors:
        sigmas = max(e / max(r[3], 1e-6) for e, r in errors)
        print(f"largest distance of a valid read in its largest axis std: {sigmas:.2f}", flush=True)
    check(errors and worst[0] <= LIMIT_M,
          f"{len(errors)} fused-valid reads during the injections, all within {worst[0] * 100:.1f} cm of truth "
          f"(limit {LIMIT_M * 100:.0f} cm; largest std {max((e[1][3] for e in errors), default=0) * 100:.2f} cm)")
    # Where validity was withdrawn, and why (status bits), for a failure's diagnosis.
    spans, span = [], []
    for r in reads + [None]:
        if r is not None and not (r[1] & FUSED_VALID):
            span.append(r)
        elif span:
            spans.append(span)
            span = []
    for s in spans:
        print(f"  not valid from {s[0][0]:.2f} s to {s[-1][0]:.2f} s (status 0x{s[0][1]:02x} .. 0x{s[-1][1]:02x}, "
              f"largest std {max(r[3] for r in s) * 100:.2f} cm, fix age up to {max(r[7] for r in s):.2f} s)",
              flush=True)
    share = len(valid) / len(reads) if reads else 0
    check(share >= 0.8, f"fused valid in {share * 100:.0f} % of {len(reads)} reads: a spike is dropped, the pose "
          "stays valid")

    finish(check, work, sim_out, log_text)


if __name__ == "__main__":
    main()
