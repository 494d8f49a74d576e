"""EXT_meshopt_compression's decoder: a compressed buffer view's bytes back as the view holds
them (the extension's Appendix A, bitstream version 0, and Appendix B, filters;
https://github.com/KhronosGroup/glTF/tree/main/extensions/2.0/Vendor/EXT_meshopt_compression).

Three modes: ATTRIBUTES (byte-wise zigzag deltas between consecutive elements, deinterleaved in
blocks and groups of 16), TRIANGLES (an edge FIFO and a vertex FIFO), INDICES (varint deltas
from two baselines); then the OCTAHEDRAL, QUATERNION or EXPONENTIAL filter. The attribute
deltas are summed with numpy; the triangle and index codes are read one at a time, as their
bitstream is sequential. Every fault is a GiError naming the view and what is wrong.
"""

from __future__ import annotations

import numpy as np

from gi.core.errors import GiError

ATTRIBUTE_HEADER, TRIANGLE_HEADER, INDEX_HEADER = 0xA0, 0xE1, 0xD1
GROUP = 16  # elements a delta group holds
TAIL = 32  # the attribute stream's tail: its baseline element, padded to at least this
MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
FILTERS = ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL")


def decode_view(ext: dict, data: bytes, where: str) -> bytes:
    """The byteStride * count bytes that a view's EXT_meshopt_compression object `ext`
    decodes to, from `data`, its compressed bytes."""
    mode, filt = ext.get("mode"), ext.get("filter", "NONE")
    stride, count = ext.get("byteStride"), ext.get("count")
    where = f"{where} (EXT_meshopt_compression)"
    if mode not in MODES:
        raise GiError(f"{where}: mode {mode!r} is not one of {', '.join(MODES)}")
    if filt not in FILTERS:
        raise GiError(f"{where}: filter {filt!r} is not one of {', '.join(FILTERS)}")
    if not isinstance(count, int) or count < 0 or not isinstance(stride, int) or stride < 1:
        raise GiError(f"{where}: count {count!r} and byteStride {stride!r} must be counts")
    if mode == "ATTRIBUTES":
        if stride % 4 or stride > 256:
            raise GiError(f"{where}: byteStride {stride} is not a multiple of 4 up to 256")
        out = _attributes(np.frombuffer(data, np.uint8), count, stride, where)
        return _filtered(out, filt, stride, where).tobytes()
    if stride not in (2, 4) or filt != "NONE":
        raise GiError(f"{where}: {mode} takes byteStride 2 or 4 and no filter")
    if mode == "TRIANGLES":
        if count % 3:
            raise GiError(f"{where}: TRIANGLES of {count} indices, not a multiple of 3")
        index = _triangles(data, count, where)
    else:
        index = _indices(data, count, where)
    dtype = np.uint16 if stride == 2 else np.uint32
    if stride == 2 and index.size and index.max() > 0xFFFF:
        raise GiError(f"{where}: index {index.max()} does not fit byteStride 2")
    return index.astype(np.dtype(dtype).newbyteorder("<")).tobytes()


def _short(where: str) -> GiError:
    return GiError(f"{where}: the compressed data ends early")


# Mode 0: attributes ------------------------------------------------------------------------

def _attributes(data: np.ndarray, count: int, stride: int, where: str) -> np.ndarray:
    """(count, stride) uint8 elements: each block's deltas, per byte of the element, prefix
    summed (mod 256) from the element before it, the first from the tail's baseline."""
    tail = max(stride, TAIL)
    if len(data) < 1 + tail or data[0] != ATTRIBUTE_HEADER:
        version = f" (header 0x{data[0]:02x}: a later codec version)" if len(data) and \
            data[0] & 0xF0 == 0xA0 else ""
        raise GiError(f"{where}: not a version 0 attribute stream{version}")
    end = len(data) - tail
    last = data[len(data) - stride:].copy()
    block = min((8192 // stride) & ~15, 256)
    out = np.empty((count, stride), np.uint8)
    pos = 1
    for first in range(0, count, block):
        n = min(block, count - first)
        groups = -(-n // GROUP)
        deltas = np.empty((groups * GROUP, stride), np.uint8)
        for byte in range(stride):
            deltas[:, byte], pos = _data_block(data, pos, end, groups, where)
        zig = (deltas >> 1) ^ (0 - (deltas & 1)).astype(np.uint8)  # zigzag back to signed
        values = np.cumsum(np.vstack([last[None], zig[:n]]), axis=0, dtype=np.uint8)[1:]
        out[first:first + n] = values
        last = values[-1]
    if pos != end:
        raise GiError(f"{where}: {end - pos} bytes left over before the tail")
    return out


def _data_block(data: np.ndarray, pos: int, end: int, groups: int, where: str):
    """One byte position's deltas for `groups` groups: 2 header bits a group (least
    significant first), then each group's bytes. Returns (deltas, the position after)."""
    header_bytes = -(-groups // 4)
    if pos + header_bytes > end:
        raise _short(where)
    header = data[pos:pos + header_bytes]
    pos += header_bytes
    out = np.zeros(groups * GROUP, np.uint8)
    for g in range(groups):
        mode = (int(header[g // 4]) >> (2 * (g % 4))) & 3
        if mode == 0:
            continue
        if mode == 3:
            if pos + GROUP > end:
                raise _short(where)
            out[g * GROUP:(g + 1) * GROUP] = data[pos:pos + GROUP]
            pos += GROUP
            continue
        bits = mode  # 1: 2-bit deltas, 2: 4-bit deltas, most significant first in each byte
        width = 2 * bits
        packed = GROUP * width // 8
        if pos + packed > end:
            raise _short(where)
        shifts = np.arange(8 - width, -1, -width)
        small = ((data[pos:pos + packed, None] >> shifts) & ((1 << width) - 1)).ravel()
        pos += packed
        sentinel = small == (1 << width) - 1  # the delta follows as a whole byte
        k = int(sentinel.sum())
        if pos + k > end:
            raise _short(where)
        small = small.astype(np.uint8)
        small[sentinel] = data[pos:pos + k]
        pos += k
        out[g * GROUP:(g + 1) * GROUP] = small
    return out, pos


# Mode 1: triangles -------------------------------------------------------------------------

class _Reader:
    """The `data` section of a triangle stream: single bytes and varint-7 (LEB128) values."""

    def __init__(self, data: bytes, pos: int, end: int, where: str):
        self.data, self.pos, self.end, self.where = data, pos, end, where

    def byte(self) -> int:
        if self.pos >= self.end:
            raise _short(self.where)
        self.pos += 1
        return self.data[self.pos - 1]

    def varint(self) -> int:
        value = shift = 0
        while True:
            b = self.byte()
            value |= (b & 0x7F) << shift
            if b < 0x80 or shift > 28:
                return value & 0xFFFFFFFF
            shift += 7


def _zigzag32(v: int) -> int:
    return (v >> 1) ^ -(v & 1)


def _triangles(data: bytes, count: int, where: str) -> np.ndarray:
    """The triangle list's indices (Appendix A, mode 1)."""
    triangles = count // 3
    if len(data) < 1 + triangles + 16 or data[0] != TRIANGLE_HEADER:
        raise GiError(f"{where}: not a version 1 triangle stream")
    codes = data[1:1 + triangles]
    aux = data[len(data) - 16:]
    read = _Reader(data, 1 + triangles, len(data) - 16, where)
    edges = [(0, 0)] * 16
    verts = [0] * 16
    e_top = v_top = 0  # how many pushed: the newest is at top - 1
    nxt = last = 0
    out = np.empty(count, np.int64)

    def index() -> int:
        nonlocal last
        last = (last + _zigzag32(read.varint())) & 0xFFFFFFFF
        return last

    for t, code in enumerate(codes):
        hi, lo = code >> 4, code & 15
        if hi < 15:
            a, b = edges[(e_top - 1 - hi) & 15]
            if lo == 0:
                c, nxt = nxt, nxt + 1
            elif lo < 13:
                c = verts[(v_top - 1 - lo) & 15]
            elif lo < 15:
                c = last = (last - 1 if lo == 13 else last + 1) & 0xFFFFFFFF
            else:
                c = index()
            edges[e_top & 15], edges[(e_top + 1) & 15] = (c, b), (a, c)
            e_top += 2
            if lo == 0 or lo >= 13:
                verts[v_top & 15] = c
                v_top += 1
        else:
            if lo < 14:
                zw, explicit = aux[lo], False
            else:
                zw, explicit = read.byte(), lo == 15
                if zw == 0:
                    nxt = 0
            z, w = zw >> 4, zw & 15
            if explicit:
                a = index()
            else:
                a, nxt = nxt, nxt + 1
            corners = []
            for f in (z, w):
                if f == 0:
                    corners.append(nxt)
                    nxt += 1
                elif f < 15 or lo < 14:
                    corners.append(verts[(v_top - f) & 15])
                else:
                    corners.append(index())
            b, c = corners
            edges[e_top & 15], edges[(e_top + 1) & 15], edges[(e_top + 2) & 15] = \
                (b, a), (c, b), (a, c)
            e_top += 3
            for v, push in ((a, True), (b, z == 0 or (z == 15 and lo >= 14)),
                            (c, w == 0 or (w == 15 and lo >= 14))):
                if push:
                    verts[v_top & 15] = v
                    v_top += 1
        out[3 * t:3 * t + 3] = a, b, c
    if read.pos != read.end:
        raise GiError(f"{where}: {read.end - read.pos} bytes left over in the triangle data")
    return out


# Mode 2: indices ---------------------------------------------------------------------------

def _indices(data: bytes, count: int, where: str) -> np.ndarray:
    """Indices as varint deltas from one of two baselines (Appendix A, mode 2)."""
    if len(data) < 1 + 4 or data[0] != INDEX_HEADER:
        raise GiError(f"{where}: not a version 1 index stream")
    read = _Reader(data, 1, len(data) - 4, where)
    baseline = [0, 0]
    out = np.empty(count, np.int64)
    for i in range(count):
        v = read.varint()
        b = v & 1
        delta = (v >> 2) ^ -((v >> 1) & 1)
        baseline[b] = (baseline[b] + delta) & 0xFFFFFFFF
        out[i] = baseline[b]
    if read.pos != read.end:
        raise GiError(f"{where}: {read.end - read.pos} bytes left over in the index data")
    return out


# Appendix B: filters -----------------------------------------------------------------------

def _filtered(raw: np.ndarray, filt: str, stride: int, where: str) -> np.ndarray:
    """(count, stride) bytes after the filter, in the layout the accessors read."""
    if filt == "NONE":
        return raw
    if filt == "EXPONENTIAL":  # 2^e * m: e the top 8 bits, m the low 24, both signed
        v = raw.copy().view("<i4")
        e, m = v >> 24, (v << 8) >> 8
        return np.ldexp(m.astype(np.float64), e).astype("<f4").view(np.uint8)
    if filt == "OCTAHEDRAL":
        if stride not in (4, 8):
            raise GiError(f"{where}: OCTAHEDRAL takes byteStride 4 or 8, not {stride}")
        kind, top = ("<i1", 127.0) if stride == 4 else ("<i2", 32767.0)
        v = raw.copy().view(kind).astype(np.float32)
        one = np.where(v[:, 2] == 0, 1.0, v[:, 2]).astype(np.float32)
        x, y = v[:, 0] / one, v[:, 1] / one
        z = np.float32(1.0) - np.abs(x) - np.abs(y)
        t = np.minimum(z, np.float32(0.0))  # the fold of the lower hemisphere
        x, y = x - np.copysign(t, x), y - np.copysign(t, y)
        length = np.sqrt(x * x + y * y + z * z)
        out = raw.copy().view(kind)
        for k, c in enumerate((x, y, z)):
            out[:, k] = np.round(c / length * top)
        return out.view(np.uint8)
    if stride != 8:
        raise GiError(f"{where}: QUATERNION takes byteStride 8, not {stride}")
    v = raw.copy().view("<i2").astype(np.int32)
    one = (v[:, 3] | 3).astype(np.float32)
    xyz = v[:, :3].astype(np.float32) / one[:, None] * np.float32(1 / np.sqrt(2))
    w = np.sqrt(np.maximum(0.0, 1.0 - np.sum(xyz * xyz, axis=1)))
    top = v[:, 3] & 3  # a cyclic rotation of the components
    out = np.empty((len(v), 4), "<i2")
    rows = np.arange(len(v))
    for k in range(3):
        out[rows, (top + 1 + k) % 4] = np.round(xyz[:, k] * 32767.0)
    out[rows, top % 4] = np.round(w * 32767.0)
    return out.view(np.uint8)
