#!/usr/bin/python3
"""rhposd and its signals, as an operator meets them: SIGHUP with a broken file keeps the running
configuration and logs every error; SIGHUP with a changed log level applies it without a restart;
SIGHUP with another Modbus port (and allow_reload_of_endpoints: true) restarts the pipeline on it; SIGINT stops cleanly with exit 0.
No sensors are needed: the units stay quiet and the INS device is retried in the background."""

import argparse
import os
import random
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time


def wait_for(predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def listening(port):
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="rhpos-signals-")
    base = random.randrange(20000, 60000, 10)
    text = open(args.config).read()
    for k, port in enumerate((2368, 3368, 4368)):
        text = re.sub(rf"^(\s+port:) {port}\b", rf"\g<1> {base + k}", text, count=1, flags=re.M)
    text = re.sub(r"^(\s+device:) /dev/ttyUSB0", rf"\g<1> {work}/no-ins", text, count=1, flags=re.M)
    text = re.sub(r"(# TCP listen address\n\s+port:) 502\b", rf"\g<1> {base + 3}", text, count=1)
    text = re.sub(r"^(\s+interface:) can0", r'\g<1> ""', text, count=1, flags=re.M)
    text = re.sub(r"^(\s+socket_path:) \S+", rf"\g<1> {work}/status.sock", text, count=1, flags=re.M)
    config = os.path.join(work, "rhposd.yaml")
    open(config, "w").write(text)
    log_path = os.path.join(work, "rhposd.log")
    log = open(log_path, "w")
    daemon = subprocess.Popen([args.rhposd, "--config", config], stdout=log, stderr=subprocess.STDOUT)
    _children.append(daemon)
    failures = []

    def check(ok, message):
        print(("ok:   " if ok else "FAIL: ") + message)
        if not ok:
            failures.append(message)

    def log_has(pattern):
        return re.search(pattern, open(log_path).read()) is not None

    def status_ok():
        r = subprocess.run([args.rhpos, "status", "--socket", os.path.join(work, "status.sock")],
                           capture_output=True, text=True)
        return r.returncode == 0 and "pkt/s" in r.stdout

    check(wait_for(lambda: listening(base + 3)), "rhposd serves Modbus")
    check(wait_for(status_ok), "rhpos status answers")

    open(config, "w").write(text.replace("  radius_m: 0.15", "  radius_m: oops"))
    daemon.send_signal(signal.SIGHUP)
    check(wait_for(lambda: log_has(r"reload refused, keeping the running configuration")),
          "a broken file is refused")
    check(log_has(r"target\.radius_m: found 'oops'"), "the refusal names the field and what was found")
    check(daemon.poll() is None and listening(base + 3) and status_ok(), "the daemon runs on, unchanged")

    open(config, "w").write(text.replace("  level: info ", "  level: debug "))
    daemon.send_signal(signal.SIGHUP)
    check(wait_for(lambda: log_has(r"logging/status only, no restart")), "a log-level change applies without a restart")

    moved = re.sub(r"(# TCP listen address\n\s+port:) \d+", rf"\g<1> {base + 4}", text, count=1)
    # A reload may move an endpoint only when the new file says so (tests/security covers the refusal).
    moved = moved.replace("allow_reload_of_endpoints: false", "allow_reload_of_endpoints: true")
    open(config, "w").write(moved)
    daemon.send_signal(signal.SIGHUP)
    check(wait_for(lambda: log_has(r"pipeline restarted with the new configuration")), "a port change restarts the pipeline")
    check(wait_for(lambda: listening(base + 4)) and not listening(base + 3), "Modbus moved to the new port")

    t = time.monotonic()
    daemon.send_signal(signal.SIGINT)
    try:
        rc = daemon.wait(timeout=5)
    except subprocess.TimeoutExpired:
        daemon.kill()
        rc = None
    check(rc == 0, f"SIGINT: exit {rc} after {(time.monotonic() - t) * 1000:.0f} ms")
    check(log_has(r"stopped cleanly"), "a clean stop is logged")
    check(not os.path.exists(os.path.join(work, "status.sock")), "the status socket is removed")
    if failures:
        print(open(log_path).read()[-5000:])
        sys.exit(1)
    subprocess.run(["rm", "-rf", work])


_children = []

if __name__ == "__main__":
    try:
        main()
    finally:
        for p in _children:  # nothing is left running when a check raises
            if p.poll() is None:
                p.kill()
