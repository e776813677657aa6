"""Our own binary FBX encoder (version 7400, 32-bit record offsets), written from the format's public
descriptions; no Autodesk SDK and no third-party exporter code.

File layout:
- header: ``b"Kaydara FBX Binary  \\x00"`` (21 bytes), ``b"\\x1a\\x00"``, uint32 version (27 bytes);
- top-level node records, then a null record (13 zero bytes for 7.x < 7500);
- footer: 16-byte footer id, 4 zero bytes, zero padding to a 16-byte boundary (16 if already
  aligned), uint32 version, 120 zero bytes, 16-byte closing magic.

A node record: uint32 EndOffset (absolute offset of the byte after the record), uint32 NumProperties,
uint32 PropertyListLen, uint8 NameLen, name, properties, nested records, and a null record closing the
nested list when there is one. Each property is a one-byte type code then its value:
``Y`` int16, ``C`` bool (1 byte), ``I`` int32, ``F`` float32, ``D`` float64, ``L`` int64,
``S`` string / ``R`` raw bytes (uint32 length + bytes), arrays ``f d l i b`` (uint32 count,
uint32 encoding 0 raw | 1 zlib, uint32 byte length, data). Everything is little-endian.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

HEADER_MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
VERSION = 7400
ZLIB_LEVEL = 1  # fast; level 6 takes ~2x as long for ~1% smaller files (measured, 300 frames)
NULL_RECORD = b"\x00" * 13  # 3 x uint32 + uint8 for versions below 7500
# Footer constants seen in every SDK-written file; readers (and the SDK) expect them verbatim.
FOOTER_ID = bytes.fromhex("fabcab09d0c8d466b176fb831cf7267e")
FOOTER_MAGIC = bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")

_SCALARS = {"Y": "<h", "C": "<?", "I": "<i", "F": "<f", "D": "<d", "L": "<q"}
_ARRAYS: dict[str, np.dtype] = {"f": np.dtype("<f4"), "d": np.dtype("<f8"), "l": np.dtype("<i8"), "i": np.dtype("<i4"),
           "b": np.dtype("u1")}


@dataclass
class Prop:
    """One typed property value (``code`` is the FBX type code)."""

    code: str
    value: Any


def I(v: int) -> Prop:  # noqa: E743 - the FBX type letter
    return Prop("I", int(v))


def L(v: int) -> Prop:
    return Prop("L", int(v))


def D(v: float) -> Prop:
    return Prop("D", float(v))


def F(v: float) -> Prop:
    return Prop("F", float(v))


def C(v: bool) -> Prop:
    return Prop("C", bool(v))


def Y(v: int) -> Prop:
    return Prop("Y", int(v))


def S(v: str | bytes) -> Prop:
    return Prop("S", v.encode("utf-8") if isinstance(v, str) else bytes(v))


def R(v: bytes) -> Prop:
    return Prop("R", bytes(v))


def arr(code: str, values) -> Prop:
    """An array property: ``f`` float32, ``d`` float64, ``i`` int32, ``l`` int64, ``b`` bool."""
    if code not in _ARRAYS:
        raise ValueError(f"unknown FBX array type {code!r}")
    a = np.asarray(values).reshape(-1)
    if code == "b":
        a = a.astype(bool)
    return Prop(code, np.ascontiguousarray(a, dtype=_ARRAYS[code]))


@dataclass
class Node:
    """A node record. ``children=None``: no nested list; ``[]``: an empty nested list (``{}``)."""

    name: str
    props: list[Prop] = field(default_factory=list)
    children: list[Node] | None = None

    def add(self, name: str, *props: Prop, children: list[Node] | None = None) -> Node:
        """Append a child node and return it (``children`` is created on first use)."""
        n = Node(name, list(props), children)
        if self.children is None:
            self.children = []
        self.children.append(n)
        return n


def _encode_prop(p: Prop, compress: bool, min_compress: int) -> bytes:
    if p.code in _SCALARS:
        return p.code.encode() + struct.pack(_SCALARS[p.code], p.value)
    if p.code in ("S", "R"):
        return p.code.encode() + struct.pack("<I", len(p.value)) + p.value
    if p.code in _ARRAYS:
        raw = p.value.tobytes()
        enc = 0
        if compress and len(raw) >= min_compress:
            z = zlib.compress(raw, ZLIB_LEVEL)
            if len(z) < len(raw):
                raw, enc = z, 1
        return p.code.encode() + struct.pack("<III", p.value.size, enc, len(raw)) + raw
    raise ValueError(f"unknown FBX property type {p.code!r}")


class _Writer:
    def __init__(self, compress: bool, min_compress: int):
        self.buf = bytearray()
        self.compress = compress
        self.min_compress = min_compress

    def node(self, n: Node) -> None:
        name = n.name.encode("utf-8")
        if len(name) > 255:
            raise ValueError(f"FBX node name too long: {n.name[:40]}...")
        props = b"".join(_encode_prop(p, self.compress, self.min_compress) for p in n.props)
        start = len(self.buf)
        self.buf += struct.pack("<IIIB", 0, len(n.props), len(props), len(name))
        self.buf += name
        self.buf += props
        if n.children is not None:
            for c in n.children:
                self.node(c)
            self.buf += NULL_RECORD
        end = len(self.buf)
        if end > 0xFFFFFFFF:
            raise ValueError("FBX 7.4 files are limited to 4 GiB (32-bit offsets)")
        struct.pack_into("<I", self.buf, start, end)


def encode(nodes: list[Node], compress: bool = True, min_compress: int = 128) -> bytes:
    """The complete file: header, ``nodes``, the closing null record and the footer."""
    w = _Writer(compress, min_compress)
    w.buf += HEADER_MAGIC + struct.pack("<I", VERSION)
    for n in nodes:
        w.node(n)
    w.buf += NULL_RECORD
    w.buf += FOOTER_ID
    w.buf += b"\x00" * 4
    pad = (-len(w.buf)) % 16
    w.buf += b"\x00" * (pad or 16)
    w.buf += struct.pack("<I", VERSION) + b"\x00" * 120 + FOOTER_MAGIC
    return bytes(w.buf)


# ------------------------------------------------------------------------------------ decoding
def decode(data: bytes) -> list[Node]:
    """Parse our own output back into nodes (for tests and debugging; not a general FBX reader)."""
    if not data.startswith(HEADER_MAGIC):
        raise ValueError("not a binary FBX file")
    (version,) = struct.unpack_from("<I", data, 23)
    if version >= 7500:
        raise ValueError("only FBX < 7.5 (32-bit offsets) is decoded here")
    pos = 27
    out: list[Node] = []
    while True:
        n, pos = _decode_node(data, pos)
        if n is None:
            return out
        out.append(n)


def _decode_node(data: bytes, pos: int) -> tuple[Node | None, int]:
    end, nprops, plen, nlen = struct.unpack_from("<IIIB", data, pos)
    if end == 0:
        return None, pos + 13
    p = pos + 13
    name = data[p:p + nlen].decode("utf-8")
    p += nlen
    props: list[Prop] = []
    for _ in range(nprops):
        code = chr(data[p])
        p += 1
        if code in _SCALARS:
            fmt = _SCALARS[code]
            (v,) = struct.unpack_from(fmt, data, p)
            p += struct.calcsize(fmt)
            props.append(Prop(code, v))
        elif code in ("S", "R"):
            (ln,) = struct.unpack_from("<I", data, p)
            props.append(Prop(code, bytes(data[p + 4:p + 4 + ln])))
            p += 4 + ln
        elif code in _ARRAYS:
            count, enc, ln = struct.unpack_from("<III", data, p)
            raw = data[p + 12:p + 12 + ln]
            if enc == 1:
                raw = zlib.decompress(raw)
            props.append(Prop(code, np.frombuffer(raw, dtype=_ARRAYS[code], count=count).copy()))
            p += 12 + ln
        else:
            raise ValueError(f"bad FBX property type {code!r} at offset {p - 1}")
    children = None
    if p < end:
        children = []
        while True:
            c, p = _decode_node(data, p)
            if c is None:
                break
            children.append(c)
    if p != end:
        raise ValueError(f"FBX record '{name}' ends at {p}, header says {end}")
    return Node(name, props, children), end
