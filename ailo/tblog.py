"""TensorBoard event files, written without TensorBoard or TensorFlow installed.

Every run folder gets ``events.out.tfevents.ailo``: one event per row of ``curve.csv``, its step
the row's ``env_steps``, one scalar per numeric column under the column's own name. It is
rewritten (atomically) whenever ``curve.csv`` is, so the two always hold the same values, and
``tensorboard --logdir runs`` shows every run as SB3 and CleanRL users expect.

The format is TensorFlow's: TFRecord framing (length, masked CRC-32C of the length, the payload,
masked CRC-32C of the payload) around ``Event`` protocol buffers whose ``Summary`` holds
``simple_value`` scalars; :func:`read_scalars` parses it back.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

EVENTS_NAME = "events.out.tfevents.ailo"


def _crc32c_table() -> list[int]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
    c = 0xFFFFFFFF
    for b in data:
        c = _TABLE[(c ^ b) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def _masked(data: bytes) -> int:
    c = crc32c(data)
    return (((c >> 15) | (c << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def _varint(n: int) -> bytes:
    out = bytearray()
    n &= (1 << 64) - 1
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _field_bytes(number: int, payload: bytes) -> bytes:
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _event(wall_time: float, step: int, summary: bytes | None = None, file_version: str | None = None) -> bytes:
    out = _varint(1 << 3 | 1) + struct.pack("<d", wall_time) + _varint(2 << 3 | 0) + _varint(int(step))
    if file_version is not None:
        out += _field_bytes(3, file_version.encode())
    if summary is not None:
        out += _field_bytes(5, summary)
    return out


def _summary(scalars: dict[str, float]) -> bytes:
    out = b""
    for tag, value in scalars.items():
        val = _field_bytes(1, tag.encode()) + _varint(2 << 3 | 5) + struct.pack("<f", float(value))
        out += _field_bytes(1, val)
    return out


def _record(data: bytes) -> bytes:
    header = struct.pack("<Q", len(data))
    return header + struct.pack("<I", _masked(header)) + data + struct.pack("<I", _masked(data))


def _number(v) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)):
        return float(v) if math.isfinite(float(v)) else None
    return None


def events_bytes(rows: list[dict], start_time: float) -> bytes:
    """The event file of ``rows`` (curve.csv's rows): one event per row, step = its ``env_steps``."""
    out = _record(_event(start_time, 0, file_version="brain.Event:2"))
    for row in rows:
        scalars = {k: x for k, v in row.items() if (x := _number(v)) is not None}
        wall = start_time + float(row.get("wall_time", 0.0) or 0.0)
        out += _record(_event(wall, int(row.get("env_steps", 0)), summary=_summary(scalars)))
    return out


def write_events(folder: str | Path, rows: list[dict], start_time: float) -> Path:
    from ailo.checkpoint import atomic_write

    path = Path(folder) / EVENTS_NAME
    with atomic_write(path) as tmp:
        tmp.write_bytes(events_bytes(rows, start_time))
    return path


def _read_varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = n = 0
    while True:
        b = buf[i]
        i += 1
        n |= (b & 0x7F) << shift
        if not b & 0x80:
            return n, i
        shift += 7


def _fields(buf: bytes):
    i = 0
    while i < len(buf):
        key, i = _read_varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            v, i = _read_varint(buf, i)
        elif wire == 1:
            v, i = buf[i:i + 8], i + 8
        elif wire == 5:
            v, i = buf[i:i + 4], i + 4
        elif wire == 2:
            n, i = _read_varint(buf, i)
            v, i = buf[i:i + n], i + n
        else:
            raise ValueError(f"unsupported protobuf wire type {wire}")
        yield number, v


def read_scalars(path: str | Path) -> dict[str, list[tuple[int, float]]]:
    """``{tag: [(step, value), ...]}`` of an event file, every record's checksums verified."""
    data = Path(path).read_bytes()
    out: dict[str, list[tuple[int, float]]] = {}
    i = 0
    while i < len(data):
        header = data[i:i + 8]
        (n,) = struct.unpack("<Q", header)
        if struct.unpack("<I", data[i + 8:i + 12])[0] != _masked(header):
            raise ValueError("event file: bad length checksum")
        payload = data[i + 12:i + 12 + n]
        if struct.unpack("<I", data[i + 12 + n:i + 16 + n])[0] != _masked(payload):
            raise ValueError("event file: bad payload checksum")
        i += 16 + n
        step, summary = 0, None
        for number, v in _fields(payload):
            if number == 2:
                step = v
            elif number == 5:
                summary = v
        if summary is None:
            continue
        for number, value in _fields(summary):
            if number != 1:
                continue
            tag, simple = None, None
            for k, v in _fields(value):
                if k == 1:
                    tag = v.decode()
                elif k == 2:
                    (simple,) = struct.unpack("<f", v)
            if tag is not None and simple is not None:
                out.setdefault(tag, []).append((int(step), float(simple)))
    return out


__all__ = ["EVENTS_NAME", "crc32c", "events_bytes", "read_scalars", "write_events"]
