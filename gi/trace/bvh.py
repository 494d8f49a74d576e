"""Ray casting on the device (kernels/trace.cl): LBVH build and traversal.

The host computes the Morton codes of the triangle centroids and sorts them (numpy); the
device builds the tree (Karras 2012) and its boxes in parallel. `trace` casts one ray per
work-item and returns hits in the caller's triangle numbering.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.core.errors import GiError
from gi.core.runtime import (Runtime, check_allocation, device_buffer, get_program, spread,
                             to_device)

NODE_BYTES = 64  # 12 floats (two child boxes) + 2 child indices + 2 pad: kernels/trace.cl
NODE4_BYTES = 128  # 6 float4 (four child boxes, SoA) + uint4 children + pad
LEAF_BIT = np.uint32(0x80000000)
EMPTY = np.uint32(0xFFFFFFFF)
_NODE = np.dtype([("lo_l", "<f4", 3), ("hi_l", "<f4", 3), ("lo_r", "<f4", 3),
                  ("hi_r", "<f4", 3), ("left", "<u4"), ("right", "<u4"), ("pad", "<u4", 2)])


@dataclass
class BVH:
    nodes: cl.Buffer
    tris: cl.Buffer  # sorted triangles, 3 float4 corners each
    order: np.ndarray  # order[sorted index] = the caller's triangle index
    count: int
    seconds: float  # build time

    def kernel_args(self):
        return self.nodes, self.tris, np.int32(self.count)


@dataclass
class BVHArrays:
    """A built BVH on the host, to ship to another process or machine."""

    nodes: np.ndarray  # raw BVH4 nodes (bytes as uint8)
    tris: np.ndarray  # (n, 3, 4) float32 sorted triangle corners
    order: np.ndarray
    count: int


def bvh_to_host(rt: Runtime, bvh: BVH) -> BVHArrays:
    nodes = np.empty(bvh.nodes.size, np.uint8)
    tris = np.empty((bvh.count, 3, 4), np.float32)
    cl.enqueue_copy(rt.queue, nodes, bvh.nodes)
    cl.enqueue_copy(rt.queue, tris, bvh.tris)
    return BVHArrays(nodes, tris, np.asarray(bvh.order), bvh.count)


def bvh_to_device(rt: Runtime, arrays: BVHArrays) -> BVH:
    """The same tree on this runtime's device (no rebuild: traversal is bit-identical)."""
    return BVH(to_device(rt, arrays.nodes), to_device(rt, arrays.tris), arrays.order,
               arrays.count, 0.0)


def _expand_bits(v: np.ndarray) -> np.ndarray:
    """Spread the low 10 bits of v so that two zero bits follow each (Morton interleave)."""
    v = v.astype(np.uint32)
    v = (v * np.uint32(0x00010001)) & np.uint32(0xFF0000FF)
    v = (v * np.uint32(0x00000101)) & np.uint32(0x0F00F00F)
    v = (v * np.uint32(0x00000011)) & np.uint32(0xC30C30C3)
    v = (v * np.uint32(0x00000005)) & np.uint32(0x49249249)
    return v


def morton_codes(centroids: np.ndarray) -> np.ndarray:
    lo, hi = centroids.min(axis=0), centroids.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.clip(((centroids - lo) / span * 1023.0).astype(np.int64), 0, 1023)
    return (_expand_bits(q[:, 0]) << np.uint32(2)) | (_expand_bits(q[:, 1]) << np.uint32(1)) \
        | _expand_bits(q[:, 2])


SAH_MAX_TRIANGLES = 12_000  # up to here a binned-SAH tree on the host; past it the LBVH


def build_bvh(rt: Runtime, triangles: np.ndarray) -> BVH:
    """BVH over (F, 3, 3) world-space triangles: binned SAH for small scenes (a better tree,
    ~0.5 s for 5k triangles in numpy), the device LBVH for large ones (1 M in ~1 s)."""
    t0 = time.perf_counter()
    tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    n = len(tris)
    if n == 0:
        raise GiError("nothing to trace: the scene has no static triangles")
    if not np.all(np.isfinite(tris)):
        raise GiError("triangle corners must be finite to build the ray-casting BVH")
    check_allocation(rt, max(n - 1, 1) * NODE_BYTES + n * 48, "the triangle count")
    if 1 < n <= SAH_MAX_TRIANGLES:
        left, right, box = sah_binary(tris)
        binary = np.zeros(n - 1, _NODE)
        binary["lo_l"], binary["hi_l"] = box[:, 0], box[:, 1]
        binary["lo_r"], binary["hi_r"] = box[:, 2], box[:, 3]
        binary["left"], binary["right"] = left, right
        corners = np.zeros((n, 3, 4), np.float32)
        corners[..., :3] = tris
        nodes = to_device(rt, collapse_to_bvh4(binary))
        rt.queue.finish()
        return BVH(nodes, to_device(rt, corners), np.arange(n), n, time.perf_counter() - t0)
    codes = morton_codes(tris.mean(axis=1))
    order = np.argsort(codes, kind="stable")
    codes = np.ascontiguousarray(codes[order], np.uint32)
    sorted_tris = np.zeros((n, 3, 4), np.float32)
    sorted_tris[..., :3] = tris[order]
    prg = get_program(rt, "trace.cl")
    q = rt.queue
    nodes = device_buffer(rt, max(n - 1, 1) * NODE_BYTES)
    tri_buf = to_device(rt, sorted_tris)
    if n > 1:
        parent = device_buffer(rt, 4 * (2 * n - 1))
        visits = device_buffer(rt, 4 * (n - 1))
        cl.enqueue_fill_buffer(q, visits, np.int32(0), 0, 4 * (n - 1))
        code_buf = to_device(rt, codes)
        prg.bvh_internal(q, (n - 1,), None, code_buf, np.int32(n), nodes, parent)
        prg.bvh_bounds(q, (n,), None, tri_buf, np.int32(n), nodes, parent, visits)
        binary = np.empty(n - 1, _NODE)
        cl.enqueue_copy(q, binary, nodes)
        nodes = to_device(rt, collapse_to_bvh4(binary))
    q.finish()
    return BVH(nodes, tri_buf, order, n, time.perf_counter() - t0)


def sah_binary(tris: np.ndarray, bins: int = 16):
    """A binary tree by binned SAH (16 bins on the longest centroid axis), one triangle a
    leaf: (left, right, boxes (n-1, 4, 3): lo_l, hi_l, lo_r, hi_r) as bvh_internal makes."""
    n = len(tris)
    lo_t, hi_t = tris.min(axis=1), tris.max(axis=1)
    cent = (lo_t + hi_t) / 2
    nodes_left = np.zeros(n - 1, np.uint32); nodes_right = np.zeros(n - 1, np.uint32)
    box = np.zeros((n - 1, 4, 3), np.float32)  # lo_l, hi_l, lo_r, hi_r
    LEAF = np.uint32(0x80000000)
    next_id = [1]
    stack = [(0, np.arange(n))]
    def bounds(idx):
        return lo_t[idx].min(axis=0), hi_t[idx].max(axis=0)
    def area(lo, hi):
        d = np.maximum(hi - lo, 0)
        return d[..., 0]*d[..., 1] + d[..., 1]*d[..., 2] + d[..., 2]*d[..., 0]
    while stack:
        node, idx = stack.pop()
        c = cent[idx]
        clo, chi = c.min(axis=0), c.max(axis=0)
        axis = int(np.argmax(chi - clo))
        span = chi[axis] - clo[axis]
        split = None
        if span > 0 and len(idx) > 2:
            b = np.minimum(((c[:, axis] - clo[axis]) / span * bins).astype(int), bins - 1)
            cnt = np.bincount(b, minlength=bins)
            blo = np.full((bins, 3), np.inf); bhi = np.full((bins, 3), -np.inf)
            np.minimum.at(blo, b, lo_t[idx]); np.maximum.at(bhi, b, hi_t[idx])
            llo = np.minimum.accumulate(blo, axis=0); lhi = np.maximum.accumulate(bhi, axis=0)
            rlo = np.minimum.accumulate(blo[::-1], axis=0)[::-1]; rhi = np.maximum.accumulate(bhi[::-1], axis=0)[::-1]
            lc = np.cumsum(cnt); rc = len(idx) - lc
            cost = area(llo[:-1], lhi[:-1]) * lc[:-1] + area(rlo[1:], rhi[1:]) * rc[:-1]
            cost[(lc[:-1] == 0) | (rc[:-1] == 0)] = np.inf
            k = int(np.argmin(cost))
            if np.isfinite(cost[k]):
                mask = b <= k
                split = (idx[mask], idx[~mask])
        if split is None:  # equal centroids or two triangles: halve in index order
            order = idx[np.argsort(c[:, axis], kind="stable")]
            h = len(order) // 2
            split = (order[:h], order[h:])
        children = []
        for side, sub in enumerate(split):
            lo, hi = bounds(sub)
            box[node, 2 * side], box[node, 2 * side + 1] = lo, hi
            if len(sub) == 1:
                children.append(LEAF | np.uint32(sub[0]))
            else:
                cid = next_id[0]; next_id[0] += 1
                children.append(np.uint32(cid))
                stack.append((cid, sub))
        nodes_left[node], nodes_right[node] = children
    return nodes_left, nodes_right, box

def collapse_to_bvh4(binary: np.ndarray) -> np.ndarray:
    """4-wide nodes from the binary LBVH: each takes the children of its binary node's
    children (a leaf child stays as it is). Breadth first, vectorised per level."""
    is_leaf = lambda c: (c & LEAF_BIT) != 0  # noqa: E731
    out_nodes = []
    frontier = np.array([0], np.int64)  # binary node ids that become BVH4 nodes
    first_index = 0
    while len(frontier):
        m = len(frontier)
        child = np.full((m, 4), EMPTY, np.uint32)
        lo = np.full((m, 4, 3), np.inf, np.float32)
        hi = np.full((m, 4, 3), -np.inf, np.float32)
        node = binary[frontier]
        for side, (c, l, h) in enumerate((("left", "lo_l", "hi_l"), ("right", "lo_r", "hi_r"))):
            ref = node[c]
            leaf = is_leaf(ref)
            slot = 2 * side
            # a leaf child keeps its own box in slot 2*side
            child[leaf, slot] = ref[leaf]
            lo[leaf, slot], hi[leaf, slot] = node[l][leaf], node[h][leaf]
            # an inner child gives its two children to slots 2*side and 2*side + 1
            inner = ~leaf
            sub = binary[ref[inner].astype(np.int64)]
            for k, (cc, ll, hh) in enumerate((("left", "lo_l", "hi_l"),
                                              ("right", "lo_r", "hi_r"))):
                child[inner, slot + k] = sub[cc]
                lo[inner, slot + k], hi[inner, slot + k] = sub[ll], sub[hh]
        # number the inner children in order: they are the next level's nodes
        inner_slots = (child != EMPTY) & ((child & LEAF_BIT) == 0)
        next_frontier = child[inner_slots].astype(np.int64)
        base = first_index + m
        numbers = base + np.arange(len(next_frontier))
        child_out = child.copy()
        child_out[inner_slots] = numbers.astype(np.uint32)
        level = np.zeros((m, 32), np.float32)
        level[:, 0:4], level[:, 4:8], level[:, 8:12] = lo[:, :, 0], lo[:, :, 1], lo[:, :, 2]
        level[:, 12:16], level[:, 16:20], level[:, 20:24] = hi[:, :, 0], hi[:, :, 1], hi[:, :, 2]
        level.view(np.uint32)[:, 24:28] = child_out
        out_nodes.append(level)
        first_index = base
        frontier = next_frontier
    return np.ascontiguousarray(np.concatenate(out_nodes))


@dataclass
class Hits:
    t: np.ndarray  # (R,) distance, inf for a miss
    triangle: np.ndarray  # (R,) the caller's triangle index, -1 for a miss
    uv: np.ndarray  # (R, 2) barycentrics of corners 1 and 2


def trace(rt: Runtime, bvh: BVH, origins: np.ndarray, directions: np.ndarray,
          t_min: float = 0.0, t_max: float = -1.0, any_hit: bool = False) -> Hits:
    org = np.ascontiguousarray(origins, np.float32).reshape(-1, 3)
    dirs = np.ascontiguousarray(directions, np.float32).reshape(-1, 3)
    count = len(org)
    t = np.empty(count, np.float32)
    tri = np.empty(count, np.int32)
    uv = np.empty((count, 2), np.float32)
    if count == 0:
        return Hits(t, tri, uv)
    prg = get_program(rt, "trace.cl")
    bufs = [device_buffer(rt, a.nbytes) for a in (t, tri, uv)]
    prg.trace_rays(rt.queue, *spread(count), *bvh.kernel_args(), to_device(rt, org),
                   to_device(rt, dirs), np.uint32(count), np.float32(t_min), np.float32(t_max),
                   np.int32(any_hit), *bufs)
    for a, b in zip((t, tri, uv), bufs):
        cl.enqueue_copy(rt.queue, a, b)
    hit = tri >= 0
    tri[hit] = bvh.order[tri[hit]]
    t = np.where(hit, t, np.inf).astype(np.float32)
    return Hits(t, tri, uv)
