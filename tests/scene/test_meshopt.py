"""EXT_meshopt_compression's decoder (gi.scene.meshopt) on streams built by hand from the
extension's own examples and rules; files written by meshoptimizer's packer are decoded in
tests/scene/test_corpus.py against their uncompressed twins."""

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.scene.meshopt import decode_view

# Appendix A's example: one group of 16 deltas in the 4-bit sentinel encoding
SPEC_GROUP = bytes([0x17, 0x5F, 0xF0, 0xBC, 0x77, 0xA9, 0x21, 0x00, 0x34, 0xB5])
SPEC_DELTAS = [-1, -4, -3, 26, -91, 0, -6, 6, -4, -4, 5, -5, 1, -1, 0, 0]


def _attributes(baseline: bytes, groups: list[bytes]) -> bytes:
    """A one-block attribute stream of 16 elements: per byte, a header (one group) and its
    group; then the tail, the baseline element padded before to 32 bytes."""
    return bytes([0xA0]) + b"".join(groups) + bytes(32 - len(baseline)) + baseline


def test_the_specs_4_bit_example_decodes_to_its_deltas_summed_on_the_baseline():
    zero = bytes([0x00])  # header bits 0: all 16 deltas 0
    stream = _attributes(bytes([100, 7, 8, 9]), [bytes([0x02]) + SPEC_GROUP, zero, zero, zero])
    out = np.frombuffer(decode_view({"mode": "ATTRIBUTES", "byteStride": 4, "count": 16},
                                    stream, "v"), np.uint8).reshape(16, 4)
    np.testing.assert_array_equal(out[:, 0], (100 + np.cumsum(SPEC_DELTAS)) % 256)
    np.testing.assert_array_equal(out[:, 1:], np.tile([7, 8, 9], (16, 1)))


def test_2_bit_and_whole_byte_groups():
    # 2-bit deltas, most significant first: 0,1,2,3(sentinel) ... the sentinel's byte follows
    small = [0, 1, 2, 3] * 4  # zigzag codes; each 3 is a sentinel with an explicit byte
    packed = bytes(small[i] << 6 | small[i + 1] << 4 | small[i + 2] << 2 | small[i + 3]
                   for i in range(0, 16, 4))
    explicit = bytes([0x10] * 4)  # zigzag 16 -> +8
    whole = bytes(range(16))  # header bits 3: 16 zigzag bytes
    stream = _attributes(bytes(4), [bytes([0x01]) + packed + explicit, bytes([0x03]) + whole,
                                    bytes([0x00]), bytes([0x00])])
    out = np.frombuffer(decode_view({"mode": "ATTRIBUTES", "byteStride": 4, "count": 16},
                                    stream, "v"), np.uint8).reshape(16, 4)
    zig = {0: 0, 1: -1, 2: 1, 3: 8}  # 3 stands for its explicit byte, 16 -> +8
    np.testing.assert_array_equal(out[:, 0], np.cumsum([zig[s] for s in small]) % 256)
    dezig = [(v >> 1) ^ -(v & 1) for v in range(16)]
    np.testing.assert_array_equal(out[:, 1], np.cumsum(dezig) % 256)


def test_the_triangle_codes_read_edges_and_vertices_from_their_fifos():
    # 0xfe with extra byte 0x00: next restarts at 0, a = b = c = next: (0, 1, 2); it pushes
    # the edges (1, 0), (2, 1), (0, 2). Then 0x10: edge 1 back, (2, 1), and c = next: (2, 1, 3)
    stream = bytes([0xE1, 0xFE, 0x10, 0x00]) + bytes(16)
    out = np.frombuffer(decode_view({"mode": "TRIANGLES", "byteStride": 2, "count": 6},
                                    stream, "v"), "<u2")
    np.testing.assert_array_equal(out, [0, 1, 2, 2, 1, 3])


def test_the_index_codes_keep_two_baselines_and_read_varints():
    # (zigzag(delta) << 1 | baseline): 0, +1, +1, 0, -1, +2 on baseline 0; +10 on baseline 1;
    # +1 on baseline 0; +290 on baseline 1 (1161: the two-byte varint 0x89 0x09)
    stream = bytes([0xD1, 0x00, 0x04, 0x04, 0x00, 0x02, 0x08, 0x29, 0x04, 0x89, 0x09]) + bytes(4)
    out = np.frombuffer(decode_view({"mode": "INDICES", "byteStride": 4, "count": 9},
                                    stream, "v"), "<u4")
    np.testing.assert_array_equal(out, [0, 1, 2, 2, 1, 3, 10, 4, 300])


def _filter(values: np.ndarray, stride: int, filt: str) -> np.ndarray:
    """The filter applied to 16 `values` (stride bytes each), encoded as whole-byte zigzag
    deltas (header bits 3) from a baseline equal to the first element."""
    raw = np.ascontiguousarray(values).view(np.uint8).reshape(-1, stride)
    first = raw[0].tobytes()
    deltas = np.diff(np.vstack([raw[:1], raw]).astype(np.int16), axis=0).astype(np.int8)
    zig = ((deltas.astype(np.int16) << 1) ^ (deltas.astype(np.int16) >> 7)).astype(np.uint8)
    groups = b"".join(bytes([0x03]) + zig[:, b].tobytes() for b in range(stride))
    stream = bytes([0xA0]) + groups + bytes(max(32, stride) - stride) + first
    return np.frombuffer(decode_view({"mode": "ATTRIBUTES", "byteStride": stride, "count":
                                      len(values), "filter": filt}, stream, "v"), np.uint8)


def test_the_exponential_filter_is_two_to_the_e_times_m():
    e = np.array([-3, 2, 0, -100, 100] + [0] * 11)
    m = np.array([5, -7, 8388607, 1, -1] + [0] * 11)
    packed = ((e.astype(np.int64) << 24) | (m & 0xFFFFFF)).astype("<u4").view("<i4")
    out = _filter(packed.reshape(-1, 1), 4, "EXPONENTIAL").view("<f4")
    np.testing.assert_array_equal(out, (np.ldexp(m.astype(float), e)).astype(np.float32))


def test_the_octahedral_filter_unfolds_the_lower_hemisphere():
    # (x, y, one, w): the middle is +Z, a corner -Z, an edge midpoint +X; w passes through
    v = np.array([[0, 0, 127, 9], [127, 127, 127, -5], [127, 0, 127, 1], [-127, 0, 127, 0]] +
                 [[0, 0, 127, 0]] * 12, np.int8)
    out = _filter(v, 4, "OCTAHEDRAL").view(np.int8).reshape(-1, 4)
    np.testing.assert_array_equal(out[:4], [[0, 0, 127, 9], [0, 0, -127, -5], [127, 0, 0, 1],
                                            [-127, 0, 0, 0]])


def test_the_quaternion_filter_restores_the_dropped_component():
    # q = (0.1, -0.3, 0.2, w) with w the largest (index 3), the others scaled by sqrt(2) into
    # K = 12 bits (one = 2047, its low two bits the index): each comes back within the
    # rounding of K bits, 32767 * 0.5 / 2047 / sqrt(2), plus half a unit of the output
    q = np.array([0.1, -0.3, 0.2, 0.0])
    q[3] = np.sqrt(1 - np.sum(q[:3] ** 2))
    one = 2047
    enc = np.zeros((16, 4), "<i2")
    enc[:, :3] = np.round(q[:3] * np.sqrt(2) * one)
    enc[:, 3] = (one & ~3) | 3
    out = _filter(enc, 8, "QUATERNION").view("<i2").reshape(-1, 4).astype(float)
    step = 32767 * 0.5 / one / np.sqrt(2)
    assert np.abs(out[:, :3] - q[:3] * 32767).max() <= step + 0.5
    # w = sqrt(1 - |xyz|^2): its error is |xyz| . d(xyz) / w at most
    assert np.abs(out[:, 3] - q[3] * 32767).max() <= np.abs(q[:3]).sum() * step / q[3] + 0.5


@pytest.mark.parametrize("ext, data, says", [
    ({"mode": "ATTRIBUTES", "byteStride": 4, "count": 16}, bytes([0xA1]) + bytes(40),
     "a later codec version"),
    ({"mode": "ATTRIBUTES", "byteStride": 4, "count": 16}, bytes([0xA0, 0x03]) + bytes(32),
     "ends early"),
    ({"mode": "ATTRIBUTES", "byteStride": 6, "count": 16}, bytes(40), "multiple of 4"),
    ({"mode": "TRIANGLES", "byteStride": 2, "count": 6}, bytes([0xE1, 0xFE, 0x10]) + bytes(16),
     "ends early"),
    ({"mode": "TRIANGLES", "byteStride": 2, "count": 4}, bytes(20), "not a multiple of 3"),
    ({"mode": "INDICES", "byteStride": 4, "count": 3}, bytes([0xD1, 0x00]) + bytes(4),
     "ends early"),
    ({"mode": "STRIPS", "byteStride": 4, "count": 3}, bytes(8), "mode 'STRIPS' is not one of"),
    ({"mode": "ATTRIBUTES", "byteStride": 4, "count": 1, "filter": "HALF"}, bytes(40),
     "filter 'HALF'"),
])
def test_a_broken_stream_is_refused_in_one_line(ext, data, says):
    with pytest.raises(GiError, match=says):
        decode_view(ext, data, "bufferView 3")
