#!/usr/bin/env python3
"""A reference PODA ground station, written from docs/protocol.md alone.

It reads the frame layouts and the bit tables from the document itself
(the tables under "The generated reference"), so it decodes every field of
every frame, bit for bit, with nothing else: COBS, CRC-16/CCITT-FALSE and
the little-endian packed layouts are all it needs.

    python3 docs/ground_station.py PORT              # print every frame
    python3 docs/ground_station.py PORT --exercise   # try every command

Output: one JSON object per line. A received frame is
{"dir": "rx", "type": "tick", ...every field...}; a sent command is
{"dir": "tx", "type": "reset", ...}; a block that is not a frame is
{"dir": "rx", "type": "corrupt", "reason": ...}; a step of --exercise that
did not see what the document promises is {"error": ...} (exit status 1).

Needs Python 3 and pyserial (python3 -m pip install pyserial).
"""

import argparse
import json
import math
import os
import re
import struct
import sys
import time

try:
    import serial  # pyserial
except ImportError:
    sys.exit("ground_station.py needs pyserial: python3 -m pip install pyserial")

C_TYPES = {
    "uint8_t": "B",
    "int8_t": "b",
    "uint16_t": "H",
    "int16_t": "h",
    "uint32_t": "I",
    "int32_t": "i",
    "float": "f",
}


def snake(name):
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def load_protocol(path):
    """The layouts and bit tables of docs/protocol.md."""
    layouts = {}  # type byte -> (name, size, [(field, fmt, count)])
    tables = {}  # "status::" etc. -> {value: name}
    section, kind = None, None
    with open(path, encoding="utf-8") as f:
        for line in f:
            m = re.match(r"^### (\w+) \(type 0x([0-9A-Fa-f]{2}), (\d+) bytes?\)", line)
            if m:
                name, ty, size = m.group(1), int(m.group(2), 16), int(m.group(3))
                section, kind = (ty, name, size), "layout"
                layouts[ty] = (name, size, [])
                continue
            if line.startswith("### "):
                words = line[4:].split()
                section = words[0] if words else None
                kind = "table" if section and (section.endswith("::") or section == "reset_cause") else None
                continue
            if kind == "layout":
                m = re.match(r"^\| (\d+) \| `(\w+)` \| `(\w+)(?:\[(\d+)\])?` \|", line)
                if m:
                    field, ctype, count = m.group(2), m.group(3), int(m.group(4) or 1)
                    layouts[section[0]][2].append((field, C_TYPES[ctype], count))
            elif kind == "table":
                # | NAME | 0xVV | meaning |, or for dev:: | bit | 0xVV | device | address |
                m = re.match(r"^\| (\w+) \| 0x([0-9A-Fa-f]{2}) \| (\S*)", line)
                if m:
                    name = m.group(3) if section == "dev::" else m.group(1)
                    tables.setdefault(section, {})[int(m.group(2), 16)] = name
    # "SetConfig ... The body is the Config layout above, field for field."
    config = next(v for v in layouts.values() if v[0] == "Config")
    for ty, (name, size, fields) in list(layouts.items()):
        if name == "SetConfig":
            layouts[ty] = (name, size, config[2])
    for ty, (name, size, fields) in layouts.items():
        got = sum(struct.calcsize("<" + fmt) * n for _, fmt, n in fields)
        if got != size:
            sys.exit(f"{path}: {name} fields add up to {got} bytes, the heading says {size}")
    return layouts, tables


def crc16(data):
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final XOR."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def cobs_encode(data):
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += b"\xff" + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)


def cobs_decode(data):
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        if code == 0 or i + code > len(data):
            raise ValueError(f"bad COBS code at byte {i}")
        out += data[i + 1 : i + code]
        i += code
        if code != 0xFF and i < len(data):
            out.append(0)
    return bytes(out)


class Station:
    def __init__(self, port, doc):
        self.layouts, self.tables = load_protocol(doc)
        self.by_name = {name: (ty, size, fields) for ty, (name, size, fields) in self.layouts.items()}
        self.port = serial.Serial(port, baudrate=1000000, timeout=0.5)
        self.buf = bytearray()
        self.synced = False  # mid-stream: drop the bytes before the first zero

    def decode(self, block):
        raw = cobs_decode(block)
        if len(raw) < 3:
            raise ValueError(f"{len(raw)} bytes after COBS, at least 3 needed")
        crc = raw[-2] | raw[-1] << 8
        if crc16(raw[:-2]) != crc:
            raise ValueError("CRC mismatch")
        ty, body = raw[0], raw[1:-2]
        if ty not in self.layouts:
            raise ValueError(f"unknown type 0x{ty:02X}")
        name, size, fields = self.layouts[ty]
        if len(body) != size:
            raise ValueError(f"{name} body is {len(body)} bytes, the layout has {size}")
        frame, at = {"dir": "rx", "type": snake(name)}, 0
        for field, fmt, n in fields:
            vals = struct.unpack_from(f"<{n}{fmt}", body, at)
            at += struct.calcsize(f"<{n}{fmt}")
            vals = [None if isinstance(v, float) and not math.isfinite(v) else v for v in vals]
            frame[field] = vals if n > 1 else vals[0]
        return frame

    def names(self, table, value):
        return [n for v, n in sorted(self.tables.get(table, {}).items()) if value & v]

    def read_frame(self, idle_s=10.0):
        """The next frame (or corrupt block), or None after idle_s without a byte."""
        last = time.monotonic()
        while True:
            z = self.buf.find(0)
            if z >= 0:
                block, self.buf = bytes(self.buf[:z]), self.buf[z + 1 :]
                if not self.synced:
                    self.synced = True
                    continue
                if not block:
                    continue  # idle fill
                try:
                    frame = self.decode(block)
                except (ValueError, struct.error) as e:
                    frame = {"dir": "rx", "type": "corrupt", "reason": str(e), "len": len(block)}
                if frame["type"] == "tick":
                    frame["status_names"] = self.names("status::", frame["status"])
                    frame["est_names"] = self.names("est::", frame["est_flags"])
                    frame["health_names"] = self.names("dev::", frame["health"])
                elif frame["type"] == "hello":
                    frame["reset_cause_names"] = self.names("reset_cause", frame["reset_cause"])
                    frame["present_names"] = self.names("dev::", frame["present"])
                emit(frame)
                return frame
            chunk = self.port.read(4096)
            if chunk:
                self.buf += chunk
                last = time.monotonic()
            elif time.monotonic() - last > idle_s:
                return None

    def send(self, name, values=None, raw_body=None, note=None):
        ty, size, fields = self.by_name[name]
        if raw_body is None:
            raw_body = b"".join(
                struct.pack(f"<{n}{fmt}", *(values[f] if n > 1 else [values[f]])) for f, fmt, n in fields
            )
        raw = bytes([ty]) + raw_body
        raw += struct.pack("<H", crc16(raw))
        self.port.write(b"\x00" + cobs_encode(raw) + b"\x00")
        self.port.flush()
        line = {"dir": "tx", "type": snake(name)}
        if values is not None:
            line.update(values)
        if note:
            line["note"] = note
        emit(line)

    def send_garbage(self):
        """A well-delimited block whose CRC is wrong: the firmware must reject it."""
        raw = bytes([self.by_name["Reset"][0], 0xA5, 0x12, 0x34])
        self.port.write(b"\x00" + cobs_encode(raw) + b"\x00")
        self.port.flush()
        emit({"dir": "tx", "type": "corrupt", "note": "a Reset with a wrong CRC"})

    def wait_for(self, what, pred, max_frames=60):
        for _ in range(max_frames):
            f = self.read_frame()
            if f is None:
                fail(f"the board went quiet while waiting for {what}")
            if pred(f):
                return f
        fail(f"no {what} within {max_frames} frames")


def emit(obj):
    print(json.dumps(obj), flush=True)


def fail(msg):
    emit({"error": msg})
    sys.exit(1)


def exercise(st):
    """Every command, and the answer docs/protocol.md says it gets. The
    firmware handles commands in order, so an answer to one command shows
    that every command sent before it has been handled."""
    is_tick = lambda f: f["type"] == "tick"
    bound = 400  # frames: generous, the pty buffers a good many ticks ahead
    # A late client of a virtual board sees ticks, not necessarily a hello.
    first = st.wait_for("a tick", is_tick, bound)
    st.wait_for("a second tick", lambda f: is_tick(f) and f["seq"] > first["seq"], bound)
    # GetConfig with hello = 1 (joining the running board): its hello again,
    # next_seq its next tick, its config from that tick, then that tick; the
    # board goes on, not reset.
    st.send("GetConfig", {"hello": 1})
    again = st.wait_for("the hello sent again", lambda f: f["type"] == "hello", bound)
    if again["next_seq"] == 0:
        fail("the hello sent again says next_seq 0, a boot's")
    config = st.wait_for("the config after the hello sent again", lambda f: f["type"] in ("config", "tick"), bound)
    if config["type"] != "config" or config["effective_seq"] != again["next_seq"]:
        fail(f"after the hello sent again: {config}")
    tick = st.wait_for("the tick after it", is_tick, bound)
    if tick["seq"] != again["next_seq"]:
        fail(f"the tick after the hello sent again is {tick['seq']}, not its next_seq {again['next_seq']}")
    # Reset with the magic: hello (WDRF), config (effective_seq 0), ticks from seq 0.
    st.send("Reset", {"magic": 0xA5})
    st.wait_for("the hello after Reset", lambda f: f["type"] == "hello", bound)
    config = st.wait_for("the config after the hello", lambda f: f["type"] in ("config", "tick"), bound)
    if config["type"] != "config":
        fail("a tick came before the config frame after the hello")
    st.wait_for("the first tick after Reset", is_tick, bound)
    # A Reset with the wrong magic, then SetConfig: the Config frame that
    # answers SetConfig shows that the Reset was handled, and ignored.
    st.send("Reset", {"magic": 0x5A}, note="wrong magic")
    values = {k: v for k, v in config.items() if k not in ("dir", "type")}
    values["landing_m"] = struct.unpack("<f", struct.pack("<f", config["landing_m"] + 0.25))[0]
    st.send("SetConfig", values)
    st.wait_for("the config frame answering SetConfig", lambda f: f["type"] == "config", bound)
    st.wait_for("the tick after the config frame", is_tick, bound)
    # A malformed frame sets CMD_REJECTED in a following tick.
    st.send_garbage()
    st.wait_for("a tick with status CMD_REJECTED", lambda f: is_tick(f) and "CMD_REJECTED" in f["status_names"], bound)
    # After another reset, X comes from EEPROM (SetConfig stored it).
    st.send("Reset", {"magic": 0xA5})
    st.wait_for("the second hello after Reset", lambda f: f["type"] == "hello", bound)
    st.wait_for("the config after the second hello", lambda f: f["type"] == "config", bound)
    st.wait_for("a tick after the second Reset", is_tick, bound)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("port", help="serial port (a board's /dev/ttyACM0, or the pty hil sim --pty printed)")
    ap.add_argument(
        "--doc",
        default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "protocol.md"),
        help="the protocol document to read the layouts from (default: protocol.md beside this script)",
    )
    ap.add_argument("--exercise", action="store_true", help="send every command and check the documented answers")
    ap.add_argument("--frames", type=int, default=0, help="stop after this many frames (default: never)")
    args = ap.parse_args()
    try:
        st = Station(args.port, args.doc)
    except (OSError, serial.SerialException) as e:
        sys.exit(f"ground_station.py: {e}")
    if args.exercise:
        exercise(st)
        emit({"done": True})
        return
    n = 0
    while args.frames == 0 or n < args.frames:
        if st.read_frame() is None:
            sys.exit(f"ground_station.py: no bytes from {args.port} for 10 s")
        n += 1


if __name__ == "__main__":
    main()
