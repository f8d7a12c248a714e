#!/usr/bin/python3
"""End to end: `rhpos simulate s-curve --live` -> rhposd -> a pymodbus client.

The simulator sends the three units' UDP packets to 127.0.0.1 and writes the INS sentences into a
pseudo-terminal in real time; rhposd runs against them exactly as against hardware. During the run a
pymodbus client reads the pose registers every 0.2 s and `rhpos status --json` is asked once. Checks:
every fused-valid pose read matches truth.csv within 5 cm (3-D), the pose is valid throughout once
the filter has its first fix, the Modbus heartbeat advances, the CAN frames reach the test sink (a
pcap), and SIGTERM stops the daemon cleanly (exit 0). The controller's commands on the running
daemon: select a target, re-initialise, a target not surveyed (refused, 03), a write from an address
not in outputs.modbus.writers (refused, 02), back to automatic. The daemon's black box records the
run; `rhpos replay` of its folder must give what the outputs carried (outputs.csv against
outputs.csv) and apply the three accepted commands from its commands.csv.
"""

import argparse
import bisect
import json
import os
import random
import re
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import logging

from pymodbus.client import ModbusTcpClient
from pymodbus.exceptions import ModbusException

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "faults"))
from live import RegisterMap, write_rig  # noqa: E402

REGISTERS = RegisterMap()
GUIDANCE = RegisterMap(block=(200, 300))
BOOM_FIRST = REGISTERS.address("boom_slew_cdeg")
# The boom the controller reports during the run (slew, lift in degree, stroke in m), and the boom
# and design written into the configuration: a straight design axis along the s-curve's tunnel.
BOOM_READING = (12.5, 8.0, 0.3)
BOOM = {"enabled": True, "slew_pivot_m": [0.0, 2.6, 0.2], "lift_pivot_m": [0.0, 0.5, 0.1], "arm_length_m": 4.2,
        "stroke_max_m": 0.6, "head_radius_m": 0.5, "slew_limit_deg": 40, "lift_min_deg": -25, "lift_max_deg": 40,
        "angle_sigma_deg": 0.05, "stroke_sigma_m": 0.002, "max_age_s": 0.5}
DESIGN = {"enabled": True, "start_x_m": 0.0, "start_y_m": -40.0, "start_bearing_deg": 0.0, "start_chainage_m": 1000.0,
          "advance_m": 1.0, "horizontal": [{"type": "line", "length_m": 200.0}],
          "vertical": [{"chainage_m": 1000.0, "elevation_m": -3.15}, {"chainage_m": 1200.0, "elevation_m": -3.15}],
          "cross_section": {"shape": "rectangle", "width_m": 5.0, "height_m": 3.6, "floor_m": 0.0}}
SELECT, REINIT = REGISTERS.address("select_target"), REGISTERS.address("reinitialise")

DURATION_S = 20
READ_PERIOD_S = 0.2
TOLERANCE_M = 0.05
STATUS_FUSED_VALID = 1


def free_port_base():
    """Four consecutive free ports (three units, Modbus) in a random range, so parallel runs do not meet."""
    for _ in range(50):
        base = random.randrange(20000, 60000, 10)
        try:
            for k in range(4):
                for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
                    s = socket.socket(socket.AF_INET, kind)
                    s.bind(("127.0.0.1", base + k))
                    s.close()
            return base
        except OSError:
            continue
    raise RuntimeError("no free port range found")


def write_config(rig_path, work, base):
    changes = {f"lidar.units[{k}].port": base + k for k in range(3)}
    changes.update({
        "ins.device": f"{work}/ins.pty",
        "outputs.modbus.port": base + 3,
        "outputs.can.interface": "",
        "outputs.can.pcap_path": f"{work}/can.pcap",
        "status.socket_path": f"{work}/status.sock",
        "status.log_period_s": 5.0,
        # The controller's commands (registers 100, 101) are written during the run, from the one
        # address allowed to write.
        "outputs.modbus.writes_enabled": True,
        "outputs.modbus.writers": ["127.0.0.1"],
        # SCHED_FIFO for the input threads (granted to root, or under systemd with LimitRTPRIO; else
        # logged and ignored): the INS is stamped at read time, so a reader starved by a busy machine
        # would shift the INS against the LiDAR, whose stamps come from the kernel.
        "realtime.lidar.priority": 30,
        "realtime.ins.priority": 30,
        "realtime.perception.priority": 20,
        # The black box records the run: replayed afterwards, it must show what the outputs carried.
        "recording.enabled": True,
        "recording.directory": f"{work}/blackbox",
        "recording.segment_s": 3600,
        "recording.min_free_mib": 0,
    })
    path = write_rig(rig_path, os.path.join(work, "rig.yaml"), changes)
    import yaml  # Debian python3-yaml

    with open(path) as f:
        cfg = yaml.safe_load(f)
    cfg["design"], cfg["boom"] = DESIGN, BOOM
    with open(path, "w") as f:
        yaml.safe_dump(cfg, f, sort_keys=False)
    return path


def rotation_T_B(yaw_deg, pitch_deg, roll_deg):
    """R_T_B of frames.md's eq. 2: R_B_T = Ry(roll) Rx(pitch) Rz(yaw) (passive), transposed."""
    import math

    g, a, b = (math.radians(v) for v in (yaw_deg, pitch_deg, roll_deg))
    rz = [[math.cos(g), math.sin(g), 0], [-math.sin(g), math.cos(g), 0], [0, 0, 1]]
    rx = [[1, 0, 0], [0, math.cos(a), math.sin(a)], [0, -math.sin(a), math.cos(a)]]
    ry = [[math.cos(b), 0, -math.sin(b)], [0, 1, 0], [math.sin(b), 0, math.cos(b)]]
    mul = lambda p, q: [[sum(p[i][k] * q[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    r_b_t = mul(ry, mul(rx, rz))
    return [[r_b_t[j][i] for j in range(3)] for i in range(3)]


def head_centre_T(ref_T, ypr_deg, ref_B):
    """The head's centre in T for BOOM_READING on BOOM (fusion/guidance/boom.cpp, in Python)."""
    import math

    slew, lift, stroke = math.radians(BOOM_READING[0]), math.radians(BOOM_READING[1]), BOOM_READING[2]
    reach = [BOOM["lift_pivot_m"][0], BOOM["lift_pivot_m"][1] + (BOOM["arm_length_m"] + stroke) * math.cos(lift),
             BOOM["lift_pivot_m"][2] + (BOOM["arm_length_m"] + stroke) * math.sin(lift)]
    cs, ss = math.cos(slew), math.sin(slew)
    head_B = [BOOM["slew_pivot_m"][0] + cs * reach[0] + ss * reach[1],
              BOOM["slew_pivot_m"][1] - ss * reach[0] + cs * reach[1], BOOM["slew_pivot_m"][2] + reach[2]]
    r = rotation_T_B(*ypr_deg)
    d = [head_B[i] - ref_B[i] for i in range(3)]
    return [ref_T[i] + sum(r[i][k] * d[k] for k in range(3)) for i in range(3)]


def read_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
        return [dict(zip(header, line.strip().split(","))) for line in f if line.strip()]


def compare_outputs(live_rows, replay_rows):
    """The live and replayed outputs.csv, pose by pose: for each INS sample time t the last pose that
    went out describing it (after any fix applied at it). Returns (matched, same status, max 3-D
    difference m, max difference of the valid poses' std m)."""
    def last_by_t(rows):
        # INS sample times 10 ms apart, stamped through the device clock: equal to 0.1 ms (the
        # recording keeps receive times to the microsecond).
        out = {}
        for r in rows:
            out[round(float(r["t"]), 4)] = r
        return out
    live, rep = last_by_t(live_rows), last_by_t(replay_rows)
    common = sorted(set(live) & set(rep))
    same_status, max_d, max_std = 0, 0.0, 0.0
    for t in common:
        a, b = live[t], rep[t]
        d = sum((float(a[k]) - float(b[k])) ** 2 for k in ("x", "y", "z")) ** 0.5
        max_d = max(max_d, d)
        if a["status"] == b["status"]:
            same_status += 1
        if int(a["status"]) & STATUS_FUSED_VALID and int(b["status"]) & STATUS_FUSED_VALID:
            max_std = max(max_std, max(abs(float(a[k]) - float(b[k])) for k in ("std_x", "std_y", "std_z")))
    return len(common), same_status, max_d, max_std


def load_truth(path):
    rows = []
    with open(path) as f:
        next(f)
        for line in f:
            t, x, y, z = (float(v) for v in line.split(",")[:4])
            rows.append((t, x, y, z))
    return rows


def truth_at(rows, times, t):
    i = bisect.bisect_left(times, t)
    if i <= 0 or i >= len(rows):
        return None
    (t0, *a), (t1, *b) = rows[i - 1], rows[i]
    w = (t - t0) / (t1 - t0)
    return [a[k] + w * (b[k] - a[k]) for k in range(3)]


def decode_with_dbc(pcap, node_modules):
    """Every frame of a CAN pcap decoded with docs/rhpos.dbc: tshark reads the frames, candied
    (tests/outputs/can_dbc_decode.js) decodes them; [] when either is missing or fails."""
    if not node_modules or not os.path.isdir(os.path.join(node_modules, "candied")):
        return []
    fields = subprocess.run(["tshark", "-r", pcap, "-T", "fields", "-e", "can.id", "-e", "can.len", "-e", "data.data"],
                            capture_output=True, text=True)
    if fields.returncode != 0:
        return []
    js = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "outputs", "can_dbc_decode.js")
    dbc = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "rhpos.dbc")
    out = subprocess.run(["node", js, dbc, node_modules], input=fields.stdout, capture_output=True, text=True)
    return json.loads(out.stdout) if out.returncode == 0 else []


def count_can_frames(path):
    """Frames and their ids in a LINKTYPE_CAN_SOCKETCAN pcap."""
    data = open(path, "rb").read()
    magic, = struct.unpack("<I", data[:4])
    assert magic == 0xA1B2C3D4, f"{path}: not a little-endian microsecond pcap"
    link, = struct.unpack("<I", data[20:24])
    assert link == 227, f"{path}: link type {link}, expected 227 (CAN_SOCKETCAN)"
    off, ids = 24, []
    while off + 16 <= len(data):
        incl, = struct.unpack("<I", data[off + 8:off + 12])
        frame = data[off + 16:off + 16 + incl]
        if len(frame) < incl:
            break
        ids.append(struct.unpack(">I", frame[:4])[0] & 0x1FFFFFFF)
        off += 16 + incl
    return ids


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rhposd", required=True)
    ap.add_argument("--rhpos", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--node-modules", default="", help="where npm's candied is (the CAN frames decoded by the DBC)")
    args = ap.parse_args()
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)  # refused connects before rhposd listens
    failures = []

    def check(ok, message):
        print(("ok:   " if ok else "FAIL: ") + message)
        if not ok:
            failures.append(message)

    work = tempfile.mkdtemp(prefix="rhpos-e2e-")
    base = free_port_base()
    config = write_config(args.config, work, base)
    run_dir = os.path.join(work, "run")
    pty = os.path.join(work, "ins.pty")

    sim = subprocess.Popen([args.rhpos, "simulate", "s-curve", "--live", "--config", config, "--pty-link", pty,
                            "--duration", str(DURATION_S), "--out", run_dir],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _children.append(sim)
    # The simulator's clock starts when the pty exists: truth time t0 <-> this monotonic time.
    deadline = time.monotonic() + 20
    while not os.path.lexists(pty) and time.monotonic() < deadline and sim.poll() is None:
        time.sleep(0.002)
    start_mono = time.monotonic()
    if not os.path.lexists(pty):
        print(sim.communicate()[0])
        sys.exit("FAIL: the simulator made no pseudo-terminal")

    daemon_log = open(os.path.join(work, "rhposd.log"), "w")
    daemon = subprocess.Popen([args.rhposd, "--config", config], stdout=daemon_log, stderr=subprocess.STDOUT)
    _children.append(daemon)

    client = ModbusTcpClient("127.0.0.1", port=base + 3, timeout=1)
    reads, status_json, status_after, status_final = [], None, None, None
    boom_writes, guidance_reads = [], []
    commands = {}  # what -> (time written, exception code or 0)
    while sim.poll() is None:
        time.sleep(READ_PERIOD_S)
        if daemon.poll() is not None:
            break
        try:
            r = REGISTERS.read(client)
        except ModbusException:
            continue  # not listening yet, or a reconnect
        t_read = time.monotonic()
        if r is None:
            continue
        reads.append((t_read, REGISTERS.value(r, "x_m"), REGISTERS.value(r, "y_m"), REGISTERS.value(r, "z_m"),
                      int(REGISTERS.value(r, "status")), REGISTERS.value(r, "heartbeat"),
                      REGISTERS.value(r, "test_float")))
        # The cutting controller reports the boom (110..112, one write) and reads the guidance block.
        try:
            raw = [round(BOOM_READING[0] * 100) & 0xFFFF, round(BOOM_READING[1] * 100) & 0xFFFF,
                   round(BOOM_READING[2] * 1000)]
            w = client.write_registers(BOOM_FIRST, raw, slave=1)
            boom_writes.append(0 if w is None or not w.isError() else getattr(w, "exception_code", -1))
            g = client.read_input_registers(GUIDANCE.first, GUIDANCE.count, slave=1)
            if g is not None and not g.isError():
                guidance_reads.append((time.monotonic(), {name: GUIDANCE.value(g.registers, name) for name in (
                    "guidance_status", "chainage_mm", "lateral_offset_mm", "vertical_offset_mm", "head_x_mm",
                    "head_y_mm", "head_z_mm", "head_profile_distance_mm", "std_head_lateral_mm", "boom_age_ms")}))
        except ModbusException:
            pass
        if status_json is None and t_read - start_mono > DURATION_S / 2:
            out = subprocess.run([args.rhpos, "status", "--json", "--socket", os.path.join(work, "status.sock")],
                                 capture_output=True, text=True)
            status_json = json.loads(out.stdout) if out.returncode == 0 else {"error": out.stderr}
        # The controller selects target 1 at 12 s and re-initialises the filter at 13 s; at 14 s it
        # writes a target that is not surveyed (refused: exception 03), at 15 s a client from another
        # address (not in outputs.modbus.writers) tries a write (refused: exception 02), and at 16.5 s
        # the controller returns the choice to automatic (0).
        for key, reg, value, at_s, source in (("select", SELECT, 1, 12.0, None), ("reinit", REINIT, 1, 13.0, None),
                                              ("bad_value", SELECT, 9, 14.0, None),
                                              ("bad_writer", SELECT, 1, 15.0, "127.0.0.2"),
                                              ("automatic", SELECT, 0, 16.5, None)):
            if key in commands or t_read - start_mono <= at_s:
                continue
            try:
                peer = client if source is None else ModbusTcpClient("127.0.0.1", port=base + 3, timeout=1,
                                                                      source_address=(source, 0))
                w = peer.write_register(reg, value, slave=1)
                if peer is not client:
                    peer.close()
                if w is not None:
                    commands[key] = (t_read - start_mono, getattr(w, "exception_code", 0) if w.isError() else 0)
            except ModbusException:
                pass
        if status_after is None and "reinit" in commands and t_read - start_mono > commands["reinit"][0] + 2.5:
            out = subprocess.run([args.rhpos, "status", "--json", "--socket", os.path.join(work, "status.sock")],
                                 capture_output=True, text=True)
            status_after = json.loads(out.stdout) if out.returncode == 0 else {"error": out.stderr}
        if status_final is None and "automatic" in commands and t_read - start_mono > commands["automatic"][0] + 0.5:
            out = subprocess.run([args.rhpos, "status", "--json", "--socket", os.path.join(work, "status.sock")],
                                 capture_output=True, text=True)
            status_final = json.loads(out.stdout) if out.returncode == 0 else {"error": out.stderr}
    client.close()
    sim_out = sim.communicate()[0]

    t_term = time.monotonic()
    daemon.send_signal(signal.SIGTERM)
    try:
        rc = daemon.wait(timeout=5)
    except subprocess.TimeoutExpired:
        daemon.kill()
        rc = None
    stop_s = time.monotonic() - t_term
    daemon_log.close()
    log_text = open(os.path.join(work, "rhposd.log")).read()

    check(rc == 0, f"rhposd exited with {rc} after SIGTERM ({stop_s * 1000:.0f} ms)")
    print(f"stop after SIGTERM: {stop_s * 1000:.0f} ms")
    check("stopped cleanly" in log_text, "rhposd logged a clean stop")
    check(len(reads) >= DURATION_S / READ_PERIOD_S / 2, f"{len(reads)} Modbus reads during the run")
    check(all(abs(r[6] - 123.456) < 1e-3 for r in reads), "the test float register reads 123.456 (word order)")
    beats = [r[5] for r in reads]
    check(beats == sorted(beats) and beats and beats[-1] > beats[0], "the Modbus heartbeat advances")

    truth = load_truth(os.path.join(run_dir, "truth.csv"))
    rows = [(t - truth[0][0], x, y, z) for t, x, y, z in truth]  # time since the simulator's start
    times = [row[0] for row in rows]
    valid = [r for r in reads if r[4] & STATUS_FUSED_VALID]
    first_valid = valid[0][0] - start_mono if valid else None
    check(first_valid is not None and first_valid < 10, f"first fused-valid pose {first_valid} s after the start")
    after = [r for r in reads if valid and r[0] >= valid[0][0]]
    share = len(valid) / len(after) if after else 0
    check(share >= 0.9, f"fused-valid throughout: {share * 100:.0f} % of {len(after)} reads after the first")
    errors = []
    for t_read, x, y, z, *_ in valid:
        p = truth_at(rows, times, t_read - start_mono)
        if p is not None:
            errors.append(((x - p[0]) ** 2 + (y - p[1]) ** 2 + (z - p[2]) ** 2) ** 0.5)
    worst = max(errors) if errors else float("inf")
    mean = sum(errors) / len(errors) if errors else float("inf")
    check(len(errors) > 0 and worst <= TOLERANCE_M,
          f"Modbus pose vs truth.csv: {len(errors)} reads, mean {mean * 100:.1f} cm, max {worst * 100:.1f} cm "
          f"(limit {TOLERANCE_M * 100:.0f} cm)")

    # Guidance (docs/guidance.md): the registers of the straight design and the boom the controller
    # wrote, against the truth at the read's time. The design's axis starts 40 m behind the target
    # at chainage 1000 on the floor (z -3.15), so chainage = 1040 + y, lateral = x, vertical = z + 3.15.
    check(boom_writes and all(c == 0 for c in boom_writes), f"{len(boom_writes)} boom writes taken (110..112)")
    full_truth = []
    with open(os.path.join(run_dir, "truth.csv")) as f:
        next(f)
        for line in f:
            full_truth.append([float(v) for v in line.split(",")[:7]])
    full_times = [row[0] - full_truth[0][0] for row in full_truth]
    ref_B = [0.0, -4.8, -0.9]
    g_valid = [(t, g) for t, g in guidance_reads if int(g["guidance_status"]) & 0x5 == 0x5]
    after_first = [(t, g) for t, g in guidance_reads if g_valid and t >= g_valid[0][0]]
    check(after_first and len(g_valid) >= 0.9 * len(after_first),
          f"guidance and head valid in {len(g_valid)} of {len(after_first)} guidance reads after the first")
    point_err, head_err = [], []
    for t, g in g_valid:
        i = bisect.bisect_left(full_times, t - start_mono)
        if i <= 0 or i >= len(full_truth):
            continue
        tr = full_truth[i]
        point_err.append(max(abs(g["chainage_mm"] - (1040 + tr[2])), abs(g["lateral_offset_mm"] - tr[1]),
                             abs(g["vertical_offset_mm"] - (tr[3] + 3.15))))
        h = head_centre_T(tr[1:4], tr[4:7], ref_B)
        head_err.append(max(abs(g["head_x_mm"] - h[0]), abs(g["head_y_mm"] - h[1]), abs(g["head_z_mm"] - h[2])))
    check(point_err and max(point_err) <= TOLERANCE_M,
          f"guidance registers vs truth: chainage, lateral, vertical within {max(point_err, default=0) * 100:.1f} cm "
          f"over {len(point_err)} reads (limit {TOLERANCE_M * 100:.0f} cm)")
    check(head_err and max(head_err) <= TOLERANCE_M,
          f"head centre registers vs the truth's head: within {max(head_err, default=0) * 100:.1f} cm over "
          f"{len(head_err)} reads (limit {TOLERANCE_M * 100:.0f} cm)")

    ids = count_can_frames(os.path.join(work, "can.pcap"))
    check(all(0x307 + k in ids for k in range(5)), "the five CAN guidance frames (0x307..0x30B) in the test sink")
    # The live capture decoded with docs/rhpos.dbc (tshark's SocketCAN dissector, npm's candied):
    # on the straight design, each cycle's chainage is 1040 m + its PosY and its lateral offset its PosX.
    decoded = decode_with_dbc(os.path.join(work, "can.pcap"), args.node_modules)
    cycles, cycle = [], {}
    for f in decoded:
        if f["name"] == "RHPOS_Position" and cycle:
            cycles.append(cycle)
            cycle = {}
        if f["name"]:
            cycle[f["name"]] = f["signals"]
    paired = [c for c in cycles if "RHPOS_Position" in c and "RHPOS_Guidance" in c and "RHPOS_GuidanceStatus" in c
              and c["RHPOS_GuidanceStatus"].get("GuidanceValid") == 1]
    worst = max((max(abs(c["RHPOS_Guidance"]["Chainage"] - 1040 - c["RHPOS_Position"]["PosY"]),
                     abs(c["RHPOS_Guidance"]["LateralOffset"] - c["RHPOS_Position"]["PosX"])) for c in paired),
                default=float("inf"))
    check(len(paired) >= 0.5 * len(cycles) > 0 and worst <= 0.005,
          f"the CAN guidance frames through the DBC: {len(paired)} of {len(cycles)} cycles guidance-valid, chainage "
          f"and lateral offset within {worst * 1000:.1f} mm of the pose frame's")
    check(len(ids) > 50 * 7 * DURATION_S * 0.3, f"{len(ids)} CAN frames in the test sink")
    check(ids and min(ids) >= 0x300 and max(ids) <= 0x30F, "CAN ids from the configured base 0x300")

    check(status_json is not None and len(status_json.get("units", [])) == 3 and
          all(u["packets"] > 0 for u in status_json["units"]), f"rhpos status --json: {status_json}")

    codes = {k: v[1] for k, v in commands.items()}
    check(codes == {"select": 0, "reinit": 0, "bad_value": 3, "bad_writer": 2, "automatic": 0},
          f"the controller's writes accepted, the bad value refused (03), the other writer refused (02): {codes}")
    ctl = (status_after or {}).get("controller", {})
    check(ctl.get("selected_target") == 1 and ctl.get("reinitialisations") == 1,
          f"the commands acted on: status controller {ctl}")
    ctl = (status_final or {}).get("controller", {})
    check(ctl.get("selected_target") == 0 and ctl.get("reinitialisations") == 1,
          f"back to automatic: status controller {ctl}")
    check(re.search(r"target 1 selected by the controller", log_text) is not None and
          re.search(r"controller re-initialised the filter", log_text) is not None and
          re.search(r"returned the target choice to automatic", log_text) is not None,
          "the commands are logged where they act")
    if "reinit" in commands:
        back = [r for r in reads if r[0] - start_mono > commands["reinit"][0] + 1.0 and r[4] & STATUS_FUSED_VALID]
        check(bool(back), f"fused valid again after the re-initialisation ({len(back)} valid reads after it)")

    # The black box: one run folder with every input, the two commands and every published pose;
    # `rhpos replay` of it gives what the outputs carried.
    box = os.path.join(work, "blackbox")
    folders = sorted(d for d in os.listdir(box) if d.startswith("rhposd-")) if os.path.isdir(box) else []
    check(len(folders) == 1, f"the black box wrote one run folder: {folders}")
    rec = (status_json or {}).get("recording", {})
    check(rec.get("enabled") is True and rec.get("folder") and rec.get("dropped") == 0 and rec.get("datagrams", 0) > 0,
          f"rhpos status --json shows the black box recording, nothing dropped: {rec}")
    if folders:
        folder = os.path.join(box, folders[0])
        files = sorted(os.listdir(folder))
        check(files == sorted(["lidar.pcap", "ins.log", "commands.csv", "outputs.csv", "boom.csv", "config.yaml",
                               "manifest.yaml"]),
              f"the run folder's files: {files}")
        manifest = open(os.path.join(folder, "manifest.yaml")).read()
        check("complete: true" in manifest, "the manifest says the folder is complete (SIGTERM closed it)")
        cmds = read_csv(os.path.join(folder, "commands.csv"))
        check([(c["command"], c["value"]) for c in cmds] == [("select_target", "1"), ("reinitialise", "1"),
                                                             ("select_target", "0")],
              f"commands.csv holds the controller's three accepted commands: {cmds}")
        replay_dir = os.path.join(work, "replay")
        out = subprocess.run([args.rhpos, "replay", folder, "--out", replay_dir, "--quiet"], capture_output=True,
                             text=True)
        check(out.returncode == 0, f"rhpos replay of the black box folder: {out.stderr.strip()[-500:]}")
        summary = json.load(open(os.path.join(replay_dir, "summary.json"))) if out.returncode == 0 else {}
        check(summary.get("commands") == 3, f"replay applied the three commands: {summary.get('commands')}")
        live_rows = read_csv(os.path.join(folder, "outputs.csv"))
        replay_rows = read_csv(os.path.join(replay_dir, "outputs.csv")) if out.returncode == 0 else []
        matched, same, max_d, max_std = compare_outputs(live_rows, replay_rows)
        share = matched / max(1, len({round(float(r["t"]), 4) for r in live_rows}))
        print(f"replay against the live outputs: {len(live_rows)} live rows, {len(replay_rows)} replayed, "
              f"{matched} pose times in both ({share * 100:.1f} %), status equal in {same} "
              f"({same / max(1, matched) * 100:.2f} %), largest position difference {max_d * 1000:.2f} mm, "
              f"largest std difference of valid poses {max_std * 1000:.2f} mm")
        check(share >= 0.99, f"replay describes the same pose times as the live outputs ({share * 100:.1f} %)")
        # Measured on a quiet machine: every status equal, positions within 0.03 mm. The margin is for
        # a loaded one, where a fix reaches the live filter after its perception latency (replay's at
        # once) and the delayed-fix step re-runs other INS samples: 2.6 mm seen under a parallel
        # sanitizer build, within the poses' std (2-6 mm). A command applied at another input than
        # replay applies it (a re-initialisation's first fix a frame apart) moves poses 12-29 mm.
        check(same >= 0.99 * matched and max_d <= 0.005,
              f"replay equals the live outputs: status in {same}/{matched}, positions within {max_d * 1000:.2f} mm")
        # The boom readings guidance took are in boom.csv: the replay's guidance places the head too.
        booms = read_csv(os.path.join(folder, "boom.csv"))
        check(len(booms) >= 0.8 * len(boom_writes) and all(abs(float(b["slew_deg"]) - BOOM_READING[0]) < 1e-3
                                                           for b in booms),
              f"boom.csv holds the boom readings taken: {len(booms)} of {len(boom_writes)} writes")
        g_rows = read_csv(os.path.join(replay_dir, "guidance.csv")) if out.returncode == 0 else []
        head_rows = [r for r in g_rows if int(r["status"]) & 0x4]
        check(len(head_rows) >= 0.8 * len(g_rows) > 0,
              f"the replay's guidance.csv has the head valid in {len(head_rows)} of {len(g_rows)} rows")

    if failures:
        print("--- simulator ---\n" + sim_out[-3000:])
        print("--- rhposd log (tail) ---\n" + log_text[-6000:])
        print(f"work folder kept: {work}")
        sys.exit(1)
    print("--- rhposd log (tail) ---\n" + log_text[-1500:])
    subprocess.run(["rm", "-rf", work])


_children = []


def _stop_children():
    for p in _children:
        if p.poll() is None:
            p.kill()


if __name__ == "__main__":
    try:
        main()
    finally:
        _stop_children()  # nothing is left running when a check raises
