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


# The rig configuration and the Modbus register map, read from the files the product ships, so a
# test never repeats an offset or a line of YAML.
SOURCE_DIR = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
REGISTERS_CSV = os.path.join(SOURCE_DIR, "docs", "modbus-registers.csv")


def _set_path(node, path, value):
    """Sets `a.b[2].c` in nested dicts and lists; the key must exist (a typo fails the test)."""
    parts = []
    for part in path.split("."):
        name, *indices = part.replace("]", "").split("[")
        parts.append(name)
        parts.extend(int(i) for i in indices)
    for key in parts[:-1]:
        node = node[key]
    if isinstance(node, dict) and parts[-1] not in node:
        raise KeyError(f"the rig configuration has no key {path!r}")
    node[parts[-1]] = value


def write_rig(rig_path, out_path, changes):
    """A copy of the rig configuration with `changes` ({"lidar.units[0].port": 23680, ...}) applied."""
    import yaml  # Debian python3-yaml

    with open(rig_path) as f:
        rig = yaml.safe_load(f)
    for path, value in changes.items():
        _set_path(rig, path, value)
    with open(out_path, "w") as f:
        yaml.safe_dump(rig, f, sort_keys=False)
    return out_path


def rig_value(rig_path, path):
    import yaml

    with open(rig_path) as f:
        node = yaml.safe_load(f)
    for part in path.split("."):
        name, *indices = part.replace("]", "").split("[")
        node = node[name]
        for i in indices:
            node = node[int(i)]
    return node


class RegisterMap:
    """docs/modbus-registers.csv: each register by name, decoded by its type (word order ABCD)."""

    def __init__(self, path=REGISTERS_CSV, block=(0, 100)):
        """`block`: the address range [first, end) of the read block: the pose's (0..65) or the
        guidance's (200..244), each read on its own."""
        import csv

        with open(path) as f:
            self.rows = {r["name"]: r for r in csv.DictReader(f)}
        read = [r for r in self.rows.values() if r["access"] == "read" and block[0] <= int(r["address"]) < block[1]]
        self.first = min(int(r["address"]) for r in read)
        self.count = max(int(r["address"]) + int(r["registers"]) for r in read) - self.first

    def address(self, name):
        return int(self.rows[name]["address"])

    def value(self, regs, name):
        """The register `name` from a block read at self.first, in its unit (scale applied)."""
        import struct

        r = self.rows[name]
        i = int(r["address"]) - self.first
        words = regs[i:i + int(r["registers"])]
        kind = r["type"]
        raw = struct.pack(">" + "H" * len(words), *words)
        v = struct.unpack({"float32": ">f", "int32": ">i", "uint32": ">I", "int16": ">h", "uint16": ">H"}[kind], raw)[0]
        return v * float(r["scale"]) if kind != "float32" else v

    def read(self, client, unit=1):
        """The whole read block, or None when the read failed."""
        rr = client.read_holding_registers(self.first, self.count, slave=unit)
        if rr is None or rr.isError():
            return None
        return rr.registers
