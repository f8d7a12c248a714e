#!/usr/bin/python3
"""A Modbus TCP client built on pymodbus (Debian python3-pymodbus), driven by modbus_peers_test.

It decodes the rhpos register map with pymodbus's own BinaryPayloadDecoder, so the word and byte
order of the server are checked by a third-party implementation, and prints one JSON object.

  modbus_peer.py read PORT UNIT abcd|cdab        every field of the read block, holding and input
  modbus_peer.py clients PORT UNIT N READS ORDER  N clients connected at once, each reading READS times
  modbus_peer.py write PORT UNIT ADDRESS VALUE..  a write; prints the exception code or null
  modbus_peer.py raw PORT UNIT FC ADDRESS COUNT   a read; prints the exception code or the registers
  modbus_peer.py csv PORT UNIT FC FIRST COUNT CSV  a read decoded by the documented map (the CSV): every
                                                  row in the range by name, in its unit
"""
import json
import sys
import threading

from pymodbus.client import ModbusTcpClient
from pymodbus.constants import Endian
from pymodbus.payload import BinaryPayloadDecoder

READ_COUNT = 66


def decoder(regs, order):
    return BinaryPayloadDecoder.fromRegisters(
        regs, byteorder=Endian.Big, wordorder=Endian.Big if order == "abcd" else Endian.Little)


def decode_block(regs, order):
    d = decoder(regs, order)
    out = {}
    out["x_mm"], out["y_mm"], out["z_mm"] = d.decode_32bit_int(), d.decode_32bit_int(), d.decode_32bit_int()
    out["yaw_cdeg"], out["pitch_cdeg"], out["roll_cdeg"] = (d.decode_16bit_int() for _ in range(3))
    out["vx_mmps"], out["vy_mmps"], out["vz_mmps"] = (d.decode_16bit_int() for _ in range(3))
    out["std_x_mm"], out["std_y_mm"], out["std_z_mm"] = (d.decode_16bit_uint() for _ in range(3))
    out["status"] = d.decode_16bit_uint()
    out["fix_age_ms"] = d.decode_32bit_uint()
    out["heartbeat"] = d.decode_32bit_uint()
    out["target_id"] = d.decode_16bit_uint()
    d = decoder(regs[32:], order)
    for name in ("x_m", "y_m", "z_m", "yaw_deg", "pitch_deg", "roll_deg", "vx_mps", "vy_mps", "vz_mps",
                 "std_x_m", "std_y_m", "std_z_m", "fix_age_s"):
        out[name] = d.decode_32bit_float()
    d = decoder(regs[60:], order)
    out["test_float"] = d.decode_32bit_float()
    out["test_int32"] = d.decode_32bit_int()
    out["map_version"] = regs[64]
    out["word_order"] = regs[65]
    return out


def connect(port):
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=5, retries=0)
    if not c.connect():
        raise RuntimeError("cannot connect to 127.0.0.1:%d" % port)
    return c


def cmd_read(port, unit, order):
    c = connect(port)
    h = c.read_holding_registers(0, READ_COUNT, slave=unit)
    i = c.read_input_registers(0, READ_COUNT, slave=unit)
    c.close()
    if h.isError() or i.isError():
        return {"error": str(h if h.isError() else i)}
    return {"holding": decode_block(h.registers, order), "input": decode_block(i.registers, order)}


def cmd_clients(port, unit, n, reads, order):
    clients = [connect(port) for _ in range(n)]  # all connected before anyone reads
    ok, failures, lock = [0], [], threading.Lock()
    barrier = threading.Barrier(n)

    def work(c):
        barrier.wait()
        for _ in range(reads):
            r = c.read_holding_registers(0, READ_COUNT, slave=unit)
            if r.isError():
                with lock:
                    failures.append(str(r))
                continue
            b = decode_block(r.registers, order)
            # The server's pose source makes x_mm = heartbeat, y_mm = 2 heartbeat: one pose per read.
            good = (abs(b["test_float"] - 123.456) < 1e-4 and b["x_mm"] == b["heartbeat"]
                    and b["y_mm"] == 2 * b["heartbeat"])
            with lock:
                if good:
                    ok[0] += 1
                else:
                    failures.append(json.dumps(b))

    threads = [threading.Thread(target=work, args=(c,)) for c in clients]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for c in clients:
        c.close()
    return {"ok": ok[0], "failed": len(failures), "failures": failures[:3]}


def cmd_write(port, unit, address, values):
    c = connect(port)
    if len(values) == 1:
        r = c.write_register(address, values[0], slave=unit)
    else:
        r = c.write_registers(address, values, slave=unit)
    c.close()
    return {"exception": r.exception_code if r.isError() else None}


def cmd_raw(port, unit, fc, address, count):
    c = connect(port)
    r = (c.read_holding_registers if fc == 3 else c.read_input_registers)(address, count, slave=unit)
    c.close()
    if r.isError():
        return {"exception": getattr(r, "exception_code", -1)}
    return {"exception": None, "registers": r.registers}


def cmd_csv(port, unit, fc, first, count, path):
    import csv

    c = connect(port)
    r = (c.read_holding_registers if fc == 3 else c.read_input_registers)(first, count, slave=unit)
    c.close()
    if r.isError():
        return {"exception": getattr(r, "exception_code", -1)}
    out = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            a, n = int(row["address"]), int(row["registers"])
            if a < first or a + n > first + count:
                continue
            d = decoder(r.registers[a - first:a - first + n], "abcd")
            kind = row["type"]
            raw = {"int16": d.decode_16bit_int, "uint16": d.decode_16bit_uint, "int32": d.decode_32bit_int,
                   "uint32": d.decode_32bit_uint, "float32": d.decode_32bit_float}[kind]()
            out[row["name"]] = {"raw": raw, "value": raw * float(row["scale"]) if kind != "float32" else raw}
    return out


def main(argv):
    cmd, port, unit = argv[1], int(argv[2]), int(argv[3])
    if cmd == "read":
        out = cmd_read(port, unit, argv[4])
    elif cmd == "clients":
        out = cmd_clients(port, unit, int(argv[4]), int(argv[5]), argv[6])
    elif cmd == "write":
        out = cmd_write(port, unit, int(argv[4]), [int(v) for v in argv[5:]])
    elif cmd == "csv":
        out = cmd_csv(port, unit, int(argv[4]), int(argv[5]), int(argv[6]), argv[7])
    elif cmd == "raw":
        out = cmd_raw(port, unit, int(argv[4]), int(argv[5]), int(argv[6]))
    else:
        print(__doc__, file=sys.stderr)
        return 2
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
