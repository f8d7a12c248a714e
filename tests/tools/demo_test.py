#!/usr/bin/python3
"""tools/demo as README's quick start runs it, for a short run: the daemon live on the simulated
roadheader, its pose on two lines of at most 80 columns that name the frame, the published point and
how to stop, a working mbpoll line, a clean stop, and no temporary folder left behind."""

import argparse
import glob
import os
import re
import subprocess
import sys

ESCAPES = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--source", required=True)
    ap.add_argument("--build", required=True)
    args = ap.parse_args()
    before = set(glob.glob("/tmp/rhpos-demo.*"))
    env = dict(os.environ, DEMO_DURATION_S="12", RHPOS_BUILD_DIR=args.build)
    r = subprocess.run([os.path.join(args.source, "tools", "demo")], env=env, capture_output=True, text=True,
                       timeout=240)
    failures = []

    def check(ok, what):
        print(("ok:   " if ok else "FAIL: ") + what, flush=True)
        if not ok:
            failures.append(what)

    check(r.returncode == 0, f"tools/demo exits 0 (exit {r.returncode})")
    # The screen as a terminal shows it: every refresh rewrites the two lines in place.
    lines = [ESCAPES.sub("", part) for line in r.stdout.split("\n") for part in line.split("\r")]
    lines = [l for l in lines if l.strip()]
    # What the demo itself prints, from its first line on (not the build's output before it).
    first = next((i for i, l in enumerate(lines) if l.startswith("simulator: ")), 0)
    lines = lines[first:]
    wide = [l for l in lines if len(l) > 80]
    check(not wide, f"every line fits 80 columns ({len(lines)} lines; widest {max(map(len, lines), default=0)})")
    text = "\n".join(lines)
    check("tunnel frame T:" in text and "X right, Y along the tunnel, Z up" in text, "names the frame and its axes")
    check(re.search(r"published point \[[-0-9., ]+\] m \(body frame\)", text) is not None, "names the published point")
    check(any(l.startswith("simulator: ") for l in lines), "says what runs")
    check("Ctrl-C stops" in text, "says how to stop")
    check("mbpoll -a 1 -r 33 -c 6 -t 4:float -B -1 -p 1502 127.0.0.1" in text, "prints the mbpoll line, with -B")
    poses = [l for l in lines if re.search(r"\bx +-?\d+\.\d{3} +y +-?\d+\.\d{3} +z +-?\d+\.\d{3} m +yaw", l)]
    check(any("fused" in l for l in poses), f"the fused pose is shown ({len(poses)} pose lines)")
    seconds = [l for l in lines if re.search(r"pitch +-?\d+\.\d\d +roll +-?\d+\.\d\d +std x", l)]
    check(bool(seconds), "its second line shows pitch, roll and the std")
    # Before rhposd has measured a rate it shows "--", never a 0 the simulator is not sending.
    zero = [l for l in seconds if re.search(r"INS +0 Hz|fix +0\.0/s", l)]
    check(not zero, f"no rate shown as 0 while the simulator sends ({zero[:2]})")
    check("rhposd stopped: stopped cleanly" in text, "rhposd stops cleanly at the end")
    left = set(glob.glob("/tmp/rhpos-demo.*")) - before
    check(not left, f"no temporary folder left behind ({sorted(left)})")
    if failures:
        print("--- stdout ---\n" + r.stdout[-3000:] + "\n--- stderr ---\n" + r.stderr[-3000:])
        sys.exit(1)


if __name__ == "__main__":
    main()
