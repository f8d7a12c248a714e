#!/usr/bin/env python3
"""Writes the fuzz seed corpus (tests/fuzz/corpus/) from the real captures in tests/data/real,
the project's configuration files and a simulated run (when RUN_DIR is given).

usage: tests/fuzz/make_corpus.py REAL_DATA_DIR (tests/data/real) [RUN_DIR]
The checked-in corpus was made with RUN_DIR from
  rhpos simulate s-curve --out RUN_DIR --seed 7 --duration 2
"""
import os
import struct
import sys

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(os.path.dirname(here))
out = os.path.join(here, "corpus")


def pcap_frames(path):
    with open(path, "rb") as f:
        data = f.read()
    magic = struct.unpack_from("<I", data, 0)[0]
    endian = "<" if magic in (0xA1B2C3D4, 0xA1B23C4D) else ">"
    at = 24
    while at + 16 <= len(data):
        _, _, incl, _ = struct.unpack_from(endian + "IIII", data, at)
        yield data[at:at + 16 + incl]
        at += 16 + incl


def udp_payload(frame):
    eth = frame[16:]
    ihl = (eth[14] & 0x0F) * 4
    udp = eth[14 + ihl:]
    return udp[8:]


def write(kind, name, blob):
    d = os.path.join(out, kind)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(blob)


def lidar_seed(payloads, head=b"\x00\x00"):
    blob = bytearray(head)
    for p in payloads:
        blob += struct.pack("<H", len(p)) + p
    return bytes(blob)


def main():
    real = sys.argv[1]
    run = sys.argv[2] if len(sys.argv) > 2 else None

    for name in ("velodyne_vlp16.pcap", "velodyne_hdl32.pcap"):
        frames = list(pcap_frames(os.path.join(real, name)))
        with open(os.path.join(real, name), "rb") as f:
            header = f.read(24)
        write("pcap", name.replace(".pcap", "-first6.pcap"), header + b"".join(frames[:6]))
        write("pcap", name.replace(".pcap", "-cut.pcap"), (header + b"".join(frames[:3]))[:-100])
        payloads = [udp_payload(fr) for fr in frames[:8]]
        write("lidar_packet", name.replace(".pcap", "-8.bin"), lidar_seed(payloads, b"\x01\x00"))
        write("lidar_packet", name.replace(".pcap", "-dual.bin"), lidar_seed(payloads[:3], b"\x00\x02"))

    for name in ("oxts_rst39.nmea.log", "hemisphere_hemi.nmea.log"):
        with open(os.path.join(real, name), "rb") as f:
            lines = f.read().splitlines(keepends=True)
        write("ins_sentence", name + ".head", b"\x04" + b"".join(lines[:40]))
        write("ins_sentence", name + ".mid", b"\x10" + b"".join(lines[len(lines) // 2:len(lines) // 2 + 20]))

    for name in ("ebz200s-paper-rig.yaml",):
        with open(os.path.join(root, "config", name), "rb") as f:
            write("config", name, f.read())
    bad = os.path.join(root, "tests", "config", "bad")
    for name in sorted(os.listdir(bad)):
        with open(os.path.join(bad, name), "rb") as f:
            write("config", "bad-" + name, f.read())

    # Modbus TCP requests: MBAP (transaction, protocol 0, length, unit) + PDU.
    def mbap(tid, unit, pdu):
        return struct.pack(">HHHB", tid, 0, len(pdu) + 1, unit) + pdu
    write("modbus_request", "read-holding", mbap(1, 1, struct.pack(">BHH", 3, 0, 40)))
    write("modbus_request", "read-input", mbap(2, 1, struct.pack(">BHH", 4, 0, 20)))
    write("modbus_request", "write-single", mbap(3, 1, struct.pack(">BHH", 6, 100, 1)))
    write("modbus_request", "write-multiple", mbap(4, 1, struct.pack(">BHHBHH", 16, 100, 2, 4, 1, 0)))
    write("modbus_request", "bad-function", mbap(5, 1, struct.pack(">BHH", 0x2B, 0, 1)))
    write("modbus_request", "two-requests", mbap(6, 1, struct.pack(">BHH", 3, 0, 2)) + mbap(7, 1, struct.pack(">BHH", 3, 10, 4)))
    write("modbus_request", "half-frame", mbap(8, 1, struct.pack(">BHH", 3, 0, 2))[:9])

    if run:
        frames = list(pcap_frames(os.path.join(run, "lidar.pcap")))
        with open(os.path.join(run, "lidar.pcap"), "rb") as f:
            header = f.read(24)
        write("pcap", "simulated-first8.pcap", header + b"".join(frames[:8]))
        write("lidar_packet", "simulated-10.bin", lidar_seed([udp_payload(fr) for fr in frames[:10]]))
        with open(os.path.join(run, "ins.log"), "rb") as f:
            lines = f.read().splitlines(keepends=True)
        sentences = [l.split(b" ", 1)[1] if b" " in l else l for l in lines[:60]]
        write("ins_sentence", "simulated-gpfpd-gtimu", b"\x00" + b"\r\n".join(s.rstrip() for s in sentences) + b"\r\n")
        with open(os.path.join(run, "config.yaml"), "rb") as f:
            write("config", "simulated-config.yaml", f.read())


if __name__ == "__main__":
    main()
