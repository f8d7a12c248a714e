"""What every live test of the running daemon does the same way: checks that print and collect,
waiting for the simulator's pseudo-terminal, stopping a process with SIGTERM, and the ending (logs
on failure with the work folder kept, the folder removed on success)."""

import os
import shutil
import signal
import subprocess
import sys
import time


class Checks:
    """check(ok, message): prints "ok:" or "FAIL:" and keeps the failures."""

    def __init__(self):
        self.failures = []

    def __call__(self, ok, message):
        print(("ok:   " if ok else "FAIL: ") + message, flush=True)
        if not ok:
            self.failures.append(message)
        return ok


def wait_for_path(path, proc, timeout_s=30.0):
    """True once `path` exists (a link counts); False after `timeout_s` or when `proc` ended."""
    deadline = time.monotonic() + timeout_s
    while not os.path.lexists(path) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.002)
    return os.path.lexists(path)


def stop(proc, timeout_s=10.0):
    """SIGTERM, then SIGKILL after `timeout_s`; the exit code, or None when it had to be killed."""
    proc.send_signal(signal.SIGTERM)
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None


def finish(checks, work, sim_out="", log_text=""):
    """Failures: the simulator's and rhposd's tails, the work folder kept, exit 1. Else the folder goes."""
    if checks.failures:
        if sim_out:
            print("--- simulator ---\n" + sim_out[-2000:])
        if log_text:
            print("--- rhposd log (tail) ---\n" + log_text[-6000:])
        print(f"work folder kept: {work}")
        sys.exit(1)
    if log_text:
        print("--- rhposd log (tail) ---\n" + log_text[-1500:])
    shutil.rmtree(work, ignore_errors=True)
