#!/usr/bin/python3
"""Soak: rhposd against `rhpos simulate s-curve --live` at full rate for MINUTES.

Every SAMPLE_S the daemon's resident set (/proc/PID/status VmRSS), its status counters and the
kernel's drop counters of its UDP sockets (/proc/net/udp) are sampled; Modbus is read every 0.1 s.
Checks: the resident set after the warm-up grows by no more than RSS_GROWTH_LIMIT_KIB; no counter
ever goes backwards; the heartbeat advances between every two samples; every packet the simulator
sent is either counted by the daemon or counted as dropped (by the kernel or the daemon); the daemon
stops cleanly. The s-curve is stretched (drive_s) over the soak so the machine moves throughout.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
import logging

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from faults_test import Monitor, free_ports, status_json, write_configs  # noqa: E402
from live import Checks, finish, stop, wait_for_path  # noqa: E402

SAMPLE_S = 5.0
WARMUP_S = 20.0
RSS_GROWTH_LIMIT_KIB = 4096


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return None


def udp_drops(ports):
    """Kernel drops of the UDP sockets bound to `ports` (last column of /proc/net/udp)."""
    total = 0
    with open("/proc/net/udp") as f:
        next(f)
        for line in f:
            fields = line.split()
            port = int(fields[1].split(":")[1], 16)
            if port in ports:
                total += int(fields[-1])
    return total


def counters(st):
    """The counters that must never go backwards, by name."""
    c = {"pose.count": st["pose"]["count"], "pose.sequence": st["pose"]["sequence"],
         "ins.samples": st["ins"]["samples"], "ins.errors": st["ins"]["errors"], "ins.dropped": st["ins"]["dropped"],
         "fixes.count": st["fixes"]["count"], "fixes.rejected": st["fixes"]["rejected"],
         "modbus.requests": st["modbus"]["requests"], "modbus.errors": st["modbus"]["errors"],
         "can.frames": st["can"]["frames"], "can.errors": st["can"]["errors"]}
    for u in st["units"]:
        for key in ("packets", "errors", "revolutions", "revolutions_dropped"):
            c[f"{u['name']}.{key}"] = u[key]
    return c


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--minutes", type=float, default=1.25)
    args = ap.parse_args()
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    check = Checks()

    duration_s = args.minutes * 60
    work = tempfile.mkdtemp(prefix="rhpos-soak-")
    base = free_ports(4)
    configs = write_configs(args.config, work, base, base)
    pty = os.path.join(work, "ins.pty")
    # The daemon first (it retries the INS device until the simulator makes it), so that every packet
    # the simulator sends finds the daemon's sockets bound.
    daemon_log = open(os.path.join(work, "rhposd.log"), "w")
    daemon = subprocess.Popen([args.rhposd, "--config", configs["daemon"]], stdout=daemon_log,
                              stderr=subprocess.STDOUT)
    sock = os.path.join(work, "status.sock")
    deadline = time.monotonic() + 30
    while status_json(sock) is None and time.monotonic() < deadline and daemon.poll() is None:
        time.sleep(0.1)
    sim = subprocess.Popen([args.rhpos, "simulate", "s-curve", "--live", "--config", configs["sim"], "--pty-link",
                            pty, "--duration", "%g" % duration_s, "--set", "drive_s=%g" % max(30, duration_s - 10),
                            "--set", "lookalike=0"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    made = wait_for_path(pty, sim, 30)
    t0 = time.monotonic()
    if not made:
        print(sim.communicate()[0])
        sys.exit("FAIL: the simulator made no pseudo-terminal")
    monitor = Monitor(base + 3, t0)
    monitor.start()
    ports = {base, base + 1, base + 2}

    samples = []  # (t_s, rss_kib, counters, udp_drops)
    while sim.poll() is None and daemon.poll() is None:
        time.sleep(SAMPLE_S)
        st = status_json(sock)
        rss = rss_kib(daemon.pid) if daemon.poll() is None else None
        if st is not None and rss is not None:
            samples.append((time.monotonic() - t0, rss, counters(st), udp_drops(ports)))
            print(f"{samples[-1][0]:7.1f} s  RSS {rss} KiB  poses {st['pose']['count']}  fixes {st['fixes']['count']}"
                  f"  packets {sum(u['packets'] for u in st['units'])}  kernel drops {samples[-1][3]}", flush=True)
    sim_out = sim.communicate()[0]
    time.sleep(1.0)  # the daemon drains its sockets
    final = status_json(sock)
    final_drops = udp_drops(ports)
    monitor.stop = True
    monitor.join(timeout=5)
    alive = daemon.poll() is None
    rc = stop(daemon, 10)
    daemon_log.close()
    log_text = open(os.path.join(work, "rhposd.log")).read()

    check(alive and rc == 0 and "stopped cleanly" in log_text, f"rhposd up for the whole soak, exit {rc} after SIGTERM")
    later = [s for s in samples if s[0] >= WARMUP_S]
    check(len(later) >= 3, f"{len(later)} samples after the {WARMUP_S:.0f} s warm-up")
    if later:
        growth = max(s[1] for s in later) - later[0][1]
        check(growth <= RSS_GROWTH_LIMIT_KIB, f"RSS {later[0][1]} KiB after the warm-up, at most {growth} KiB more "
              f"later, end {later[-1][1]} KiB (limit +{RSS_GROWTH_LIMIT_KIB} KiB)")
    backwards = [(k, a[2][k], b[2][k]) for a, b in zip(samples, samples[1:]) for k in a[2] if b[2][k] < a[2][k]]
    check(not backwards, f"no counter goes backwards {backwards[:5]}")
    stalled = [(a[0], b[0]) for a, b in zip(samples, samples[1:]) if b[2]["pose.sequence"] <= a[2]["pose.sequence"]]
    check(not stalled, f"the pose sequence advances between every two samples {stalled[:5]}")
    beats = [r[2] for r in monitor.reads]
    check(beats and beats == sorted(beats) and beats[-1] > beats[0], f"the Modbus heartbeat advances "
          f"({len(beats)} reads, {beats[0] if beats else '-'} -> {beats[-1] if beats else '-'})")

    # Every packet the simulator sent is counted by the daemon or dropped where it is counted.
    sent = {m.group(1): int(m.group(2)) for m in re.finditer(r"unit (\w+)\s+port \d+: (\d+) packets", sim_out)}
    if final is not None and sent:
        got = {u["name"]: u["packets"] for u in final["units"]}
        total_sent, total_got = sum(sent.values()), sum(got.get(k, 0) for k in sent)
        unaccounted = total_sent - total_got - final_drops
        check(unaccounted == 0 or (unaccounted < 0 and total_got <= total_sent),
              f"packets: {total_sent} sent, {total_got} counted by rhposd, {final_drops} dropped by the kernel "
              f"(counted in /proc/net/udp), {unaccounted} unaccounted")
        revs = sum(u["revolutions"] for u in final["units"])
        dropped = sum(u["revolutions_dropped"] for u in final["units"])
        print(f"revolutions {revs}, dropped {dropped}; INS samples {final['ins']['samples']}, errors "
              f"{final['ins']['errors']}, dropped {final['ins']['dropped']}; fixes {final['fixes']['count']}, rejected "
              f"{final['fixes']['rejected']}; poses {final['pose']['count']}; allocations on the data path "
              f"{final['data_path_allocations']}")
        check(final["data_path_allocations"] == 0, f"{final['data_path_allocations']} allocations on the data path")
    else:
        check(False, "the simulator's packet counts and the daemon's final status were read")
    m = re.search(r"(\d+) sentences not taken by the pty", sim_out)
    if m:
        print(f"INS sentences not taken by the pty (simulator side): {m.group(1)}")

    finish(check, work, sim_out, log_text)


if __name__ == "__main__":
    main()
