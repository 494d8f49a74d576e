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
WIDTH = 8  # children per traversal node: kernels/trace.cl's WideNode
WIDE_WORDS = 8 * WIDTH  # 6 float8 (the children's boxes, SoA) + uint8 children + block + pad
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

    nodes: np.ndarray  # the raw traversal buffer (bytes as uint8)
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
        nodes = to_device(rt, collapse_wide(binary, tris.astype(np.float32)))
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
        nodes = to_device(rt, collapse_wide(binary, sorted_tris[..., :3]))
    q.finish()
    return BVH(nodes, tri_buf, order, n, time.perf_counter() - t0)


def _surface_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = np.maximum(hi - lo, 0)
    return d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0]


def _best_split(lo_t: np.ndarray, hi_t: np.ndarray, c: np.ndarray, bins: int):
    """(cost, axis, bin of each triangle, last bin on the left) of the cheapest binned-SAH
    split over the three axes (pbrt-v4's BVHAggregate bins one axis; all three find better
    splits of long thin rooms); cost inf where no split separates the centroids."""
    clo, chi = c.min(axis=0), c.max(axis=0)
    best = (np.inf, 0, None, 0)
    n = len(c)
    for axis in range(3):
        span = chi[axis] - clo[axis]
        if span <= 0:
            continue
        b = np.minimum(((c[:, axis] - clo[axis]) / span * bins).astype(int), bins - 1)
        cnt = np.bincount(b, minlength=bins)
        blo = np.full((bins, 3), np.inf)
        bhi = np.full((bins, 3), -np.inf)
        np.minimum.at(blo, b, lo_t)
        np.maximum.at(bhi, b, hi_t)
        llo, lhi = np.minimum.accumulate(blo, axis=0), np.maximum.accumulate(bhi, axis=0)
        rlo = np.minimum.accumulate(blo[::-1], axis=0)[::-1]
        rhi = np.maximum.accumulate(bhi[::-1], axis=0)[::-1]
        lc = np.cumsum(cnt)
        rc = n - lc
        cost = _surface_area(llo[:-1], lhi[:-1]) * lc[:-1] + \
            _surface_area(rlo[1:], rhi[1:]) * rc[:-1]
        cost[(lc[:-1] == 0) | (rc[:-1] == 0)] = np.inf
        k = int(np.argmin(cost))
        if cost[k] < best[0]:
            best = (float(cost[k]), axis, b, k)
    return best


def sah_binary(tris: np.ndarray, bins: int = 16):
    """A binary tree by binned SAH (`bins` bins on each axis, the cheapest split), one
    triangle a leaf: (left, right, boxes (n-1, 4, 3): lo_l, hi_l, lo_r, hi_r) as bvh_internal
    makes."""
    n = len(tris)
    lo_t, hi_t = tris.min(axis=1), tris.max(axis=1)
    cent = (lo_t + hi_t) / 2
    nodes_left = np.zeros(n - 1, np.uint32)
    nodes_right = np.zeros(n - 1, np.uint32)
    box = np.zeros((n - 1, 4, 3), np.float32)  # lo_l, hi_l, lo_r, hi_r
    next_id = 1
    stack = [(0, np.arange(n))]
    while stack:
        node, idx = stack.pop()
        c = cent[idx]
        split = None
        if len(idx) > 2:
            cost, axis, b, k = _best_split(lo_t[idx], hi_t[idx], c, bins)
            if np.isfinite(cost):
                mask = b <= k
                split = (idx[mask], idx[~mask])
        if split is None:  # equal centroids or two triangles: halve in index order
            axis = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
            order = idx[np.argsort(c[:, axis], kind="stable")]
            h = len(order) // 2
            split = (order[:h], order[h:])
        children = []
        for side, sub in enumerate(split):
            box[node, 2 * side] = lo_t[sub].min(axis=0)
            box[node, 2 * side + 1] = hi_t[sub].max(axis=0)
            if len(sub) == 1:
                children.append(LEAF_BIT | np.uint32(sub[0]))
            else:
                children.append(np.uint32(next_id))
                stack.append((next_id, sub))
                next_id += 1
        nodes_left[node], nodes_right[node] = children
    return nodes_left, nodes_right, box


def collapse_wide(binary: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """WIDTH-wide nodes from a binary tree, and their leaves' triangles packed for a WIDTH-wide
    test: the float32 words of the traversal buffer (kernels/trace.cl's WideNode).

    Each wide node starts from its binary node's two children and opens the inner one of
    largest surface area, in place of it its two children, while a slot is free (the greedy
    collapse embree and pbrt-v4 use for wide BVHs: the nodes are full and the tree shallow).
    A node with leaf children gets a block of their corners, 9 vectors of WIDTH (corner k,
    axis a: word WIDTH (3k + a) + slot), after all nodes; its `block` word is the block's
    offset in vectors (EMPTY: none). `corners` (n, 3, 3): the triangles as the tree numbers
    them. Vectorised per level."""
    fields = (("left", "lo_l", "hi_l"), ("right", "lo_r", "hi_r"))
    nodes_out, blocks_out = [], []
    frontier = np.array([0], np.int64)  # binary node ids that become wide nodes
    first_index, block_count = 0, 0
    W = WIDTH
    while len(frontier):
        m = len(frontier)
        child = np.full((m, W), EMPTY, np.uint32)
        lo = np.full((m, W, 3), np.inf, np.float32)
        hi = np.full((m, W, 3), -np.inf, np.float32)
        node = binary[frontier]
        for slot, (c, lk, hk) in enumerate(fields):
            child[:, slot], lo[:, slot], hi[:, slot] = node[c], node[lk], node[hk]
        rows = np.arange(m)
        for free in range(2, W):  # open the largest inner child into slot `free`
            inner = (child != EMPTY) & ((child & LEAF_BIT) == 0)
            if not inner.any():
                break
            area = np.where(inner, _surface_area(lo, hi), -1.0)
            pick = np.argmax(area, axis=1)
            go = inner[rows, pick]
            r, q = rows[go], pick[go]
            sub = binary[child[r, q].astype(np.int64)]
            child[r, q], lo[r, q], hi[r, q] = sub["left"], sub["lo_l"], sub["hi_l"]
            child[r, free], lo[r, free], hi[r, free] = sub["right"], sub["lo_r"], sub["hi_r"]
        # number the inner children in order: they are the next level's nodes
        inner_slots = (child != EMPTY) & ((child & LEAF_BIT) == 0)
        next_frontier = child[inner_slots].astype(np.int64)
        base = first_index + m
        child_out = child.copy()
        child_out[inner_slots] = (base + np.arange(len(next_frontier))).astype(np.uint32)
        level = np.zeros((m, WIDE_WORDS), np.float32)
        for k, arr in enumerate((lo[..., 0], lo[..., 1], lo[..., 2], hi[..., 0], hi[..., 1],
                                 hi[..., 2])):
            level[:, k * W:(k + 1) * W] = arr
        words = level.view(np.uint32)
        words[:, 6 * W:7 * W] = child_out
        leaf_slots = (child != EMPTY) & ((child & LEAF_BIT) != 0)
        has = leaf_slots.any(axis=1)
        words[:, 7 * W] = EMPTY
        words[has, 7 * W] = block_count + np.arange(int(has.sum()))  # block number, for now
        block = np.zeros((int(has.sum()), W, 3, 3), np.float32)  # slot, corner, axis
        tri = (child[has] & ~LEAF_BIT).astype(np.int64)
        block[leaf_slots[has]] = corners[tri[leaf_slots[has]]]
        blocks_out.append(block.transpose(0, 2, 3, 1).reshape(-1, 9 * W))  # corner, axis, slot
        block_count += int(has.sum())
        nodes_out.append(level)
        first_index = base
        frontier = next_frontier
    nodes = np.concatenate(nodes_out)
    words = nodes.view(np.uint32)
    has = words[:, 7 * W] != EMPTY
    # in vectors of WIDTH floats: a node is 8 of them, a block 9
    words[has, 7 * W] = len(nodes) * 8 + words[has, 7 * W] * 9
    return np.ascontiguousarray(np.concatenate([nodes.ravel(), *[b.ravel() for b in blocks_out]]))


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
