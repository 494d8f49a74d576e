"""Ray casting on the device: the BVH's build (kernels/bvh.cl) and traversal (kernels/trace.cl).

The device splits the nodes of one level of a binary binned-SAH tree a launch; the host
numbers the children and collapses the tree into 8-wide nodes. `trace` casts one ray per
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
from gi.trace.cutout import Cutouts, no_cutouts

ELEM_BYTES = 32  # a triangle's box and index while the tree is built: kernels/bvh.cl
WIDE_BYTES = 256  # allowed for the traversal buffer a triangle: twice what the city and room take
WIDTH = 8  # children per traversal node: kernels/trace.cl's WideNode
WIDE_WORDS = 8 * WIDTH  # 6 float8 (the children's boxes, SoA) + uint8 children + block + pad
LEAF_BIT = np.uint32(0x80000000)
BLOCK_BIT = np.uint32(0x40000000)  # a slot holding a block of triangles (kernels/trace.cl)
BLOCK_VECTORS = 10  # a block: 9 vectors of corners and one of triangle indices
EMPTY = np.uint32(0xFFFFFFFF)
# a binary node as the host assembles it: the boxes of both children, their indices
# (LEAF_BIT | triangle for a leaf) and where its triangles lie in sah_binary's permutation
_NODE = np.dtype([("lo_l", "<f4", 3), ("hi_l", "<f4", 3), ("lo_r", "<f4", 3),
                  ("hi_r", "<f4", 3), ("left", "<u4"), ("right", "<u4"), ("range", "<u4", 2)])


@dataclass
class BVH:
    nodes: cl.Buffer
    tris: cl.Buffer  # the triangles in the caller's order, 3 float4 corners each
    count: int
    seconds: float  # build time
    cutouts: Cutouts  # which triangles have holes (gi.trace.cutout), on the host
    cut_buffers: tuple  # and on the device, as kernels/cutout.cl's CUTOUT_PARAMS take them

    def kernel_args(self):
        """The traversal's arguments of every kernel that traces: the tree, the triangles,
        their count, and the cut-outs (kernels/cutout.cl)."""
        return (self.nodes, self.tris, np.int32(self.count), *self.cut_buffers,
                np.int32(self.cutouts.count))


@dataclass
class BVHArrays:
    """A built BVH on the host, to ship to another process or machine."""

    nodes: np.ndarray  # the raw traversal buffer (bytes as uint8)
    tris: np.ndarray  # (n, 3, 4) float32 triangle corners
    count: int
    cutouts: Cutouts


def _cut_buffers(rt: Runtime, c: Cutouts) -> tuple:
    return tuple(to_device(rt, np.ascontiguousarray(a)) for a in
                 (c.tri_texture, c.tri_uv, c.texels, c.info, c.cutoff))


def bvh_to_host(rt: Runtime, bvh: BVH) -> BVHArrays:
    nodes = np.empty(bvh.nodes.size, np.uint8)
    tris = np.empty((bvh.count, 3, 4), np.float32)
    cl.enqueue_copy(rt.queue, nodes, bvh.nodes)
    cl.enqueue_copy(rt.queue, tris, bvh.tris)
    return BVHArrays(nodes, tris, bvh.count, bvh.cutouts)


def bvh_to_device(rt: Runtime, arrays: BVHArrays) -> BVH:
    """The same tree on this runtime's device (no rebuild: traversal is bit-identical)."""
    return BVH(to_device(rt, arrays.nodes), to_device(rt, arrays.tris), arrays.count, 0.0,
               arrays.cutouts, _cut_buffers(rt, arrays.cutouts))


def build_bvh(rt: Runtime, triangles: np.ndarray, cutouts: Cutouts | None = None) -> BVH:
    """BVH over (F, 3, 3) world-space triangles: a binned-SAH binary tree built on the device
    (kernels/bvh.cl), collapsed into 8-wide nodes on the host; `cutouts`: the triangles'
    holes (gi.trace.cutout; default none)."""
    t0 = time.perf_counter()
    tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    n = len(tris)
    if n == 0:
        raise GiError("nothing to trace: the scene has no static triangles")
    if not np.all(np.isfinite(tris)):
        raise GiError("triangle corners must be finite to build the ray-casting BVH")
    check_allocation(rt, n * (ELEM_BYTES + WIDE_BYTES + 48), "the triangle count")
    corners = tris.astype(np.float32)
    padded = np.zeros((n, 3, 4), np.float32)
    padded[..., :3] = corners
    if n == 1:
        # unused: one triangle is tested alone
        nodes = to_device(rt, np.zeros(WIDE_WORDS, np.float32))
    else:
        nodes = to_device(rt, collapse_wide(*sah_binary(rt, corners), corners))
    cutouts = cutouts if cutouts is not None else no_cutouts(n)
    bvh = BVH(nodes, to_device(rt, padded), n, 0.0, cutouts, _cut_buffers(rt, cutouts))
    rt.queue.finish()
    bvh.seconds = time.perf_counter() - t0
    return bvh


def sah_binary(rt: Runtime, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The binary binned-SAH tree over (n >= 2, 3, 3) float32 triangles, one triangle a leaf,
    as `_NODE` records (node 0 the root), and the triangles in the order the build left them:
    node i's are perm[range[i, 0]:range[i, 1]]. The device splits every node of a level at
    once (kernels/bvh.cl's sah_split); the host numbers the inner children: nodes in level
    order."""
    n = len(corners)
    elems = np.zeros((n, 8), np.float32)
    elems[:, :3] = corners.min(axis=1)
    elems[:, 3] = np.arange(n, dtype=np.uint32).view(np.float32)
    elems[:, 4:7] = corners.max(axis=1)
    prg = get_program(rt, "bvh.cl")
    q = rt.queue
    elem_buf = to_device(rt, elems, writable=True)  # sah_split partitions it in place
    binary = np.zeros(n - 1, _NODE)
    segs = np.array([[0, n]], np.uint32)  # (begin, end) of this level's nodes
    ids = np.array([0], np.int64)
    next_id = 1
    while len(segs):
        m = len(segs)
        box_buf, split_buf = device_buffer(rt, 48 * m), device_buffer(rt, 16 * m)
        prg.sah_split(q, *spread(m), elem_buf, to_device(rt, segs), np.uint32(m), box_buf,
                      split_buf)
        box = np.empty((m, 4, 3), np.float32)
        split = np.empty((m, 4), np.uint32)
        cl.enqueue_copy(q, box, box_buf)
        cl.enqueue_copy(q, split, split_buf)
        node = binary[ids]
        node["range"] = segs
        node["lo_l"], node["hi_l"], node["lo_r"], node["hi_r"] = box.transpose(1, 0, 2)
        sides = (np.stack([segs[:, 0], split[:, 0]], 1), np.stack([split[:, 0], segs[:, 1]], 1))
        next_segs, next_ids = [], []
        for field, side, tri in (("left", sides[0], split[:, 1]),
                                 ("right", sides[1], split[:, 2])):
            inner = side[:, 1] - side[:, 0] > 1
            child = LEAF_BIT | tri
            new = next_id + np.arange(int(inner.sum()))
            child[inner] = new
            next_id += len(new)
            node[field] = child
            next_segs.append(side[inner])
            next_ids.append(new)
        binary[ids] = node
        segs = np.ascontiguousarray(np.concatenate(next_segs), np.uint32)
        ids = np.concatenate(next_ids)
    cl.enqueue_copy(q, elems, elem_buf)
    return binary, elems[:, 3].view(np.uint32).copy()


def _surface_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = np.maximum(hi - lo, 0)
    return d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0]


def collapse_wide(binary: np.ndarray, perm: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """WIDTH-wide nodes from a binary tree, and their triangles packed for a WIDTH-wide test:
    the float32 words of the traversal buffer (kernels/trace.cl's WideNode and blocks).

    Each wide node starts from its binary node's two children and opens the inner one of
    largest surface area, in place of it its two children, while a slot is free (the greedy
    collapse embree and pbrt-v4 use for wide BVHs). What is left in the slots: single
    triangles, tested together from the node's own block (lane = slot); subtrees of at most
    WIDTH triangles, each a block slot (BLOCK_BIT | the block's offset) that the traversal
    queues like a node and tests whole, as embree's leaves are (as wide nodes of their own
    they left the nodes 2.9 triangles full on the city); and bigger subtrees, the next
    level's wide nodes. A block
    is BLOCK_VECTORS vectors of WIDTH: corner k, axis a at vector 3k + a, a lane a triangle,
    then the lanes' triangle indices (LEAF_BIT | t, or EMPTY), after all nodes; a node's
    `block` word is its own block's offset in vectors (EMPTY: none). `binary`, `perm`: as
    sah_binary returns them; `corners` (n, 3, 3). Vectorised per level."""
    fields = (("left", "lo_l", "hi_l"), ("right", "lo_r", "hi_r"))
    size = (binary["range"][:, 1] - binary["range"][:, 0]).astype(np.int64)
    nodes_out, blocks_out = [], []  # blocks: (tri indices (k, WIDTH), EMPTY where none)
    frontier = np.array([0], np.int64)  # binary node ids that become wide nodes
    first_index, block_count = 0, 0
    W = WIDTH
    lanes = np.arange(W)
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
        inner = (child != EMPTY) & ((child & LEAF_BIT) == 0)
        small = inner.copy()
        small[inner] = size[child[inner].astype(np.int64)] <= W
        big = inner & ~small
        child_out = child.copy()
        # the big subtrees, numbered in order: the next level's nodes
        next_frontier = child[big].astype(np.int64)
        base = first_index + m
        child_out[big] = (base + np.arange(len(next_frontier))).astype(np.uint32)
        # the small ones: a block each, its triangles the subtree's
        rng = binary["range"][child[small].astype(np.int64)].astype(np.int64)
        at = rng[:, :1] + lanes[None]
        tris = np.where(at < rng[:, 1:], LEAF_BIT | perm[np.minimum(at, len(perm) - 1)], EMPTY)
        child_out[small] = BLOCK_BIT | (block_count + np.arange(len(tris))).astype(np.uint32)
        blocks_out.append(tris.astype(np.uint32))
        block_count += len(tris)
        # the single triangles: the node's own block, lane = slot
        leaf = (child != EMPTY) & ((child & LEAF_BIT) != 0)
        has = leaf.any(axis=1)
        own = np.where(leaf[has], child[has], EMPTY).astype(np.uint32)
        level = np.zeros((m, WIDE_WORDS), np.float32)
        for k, arr in enumerate((lo[..., 0], lo[..., 1], lo[..., 2], hi[..., 0], hi[..., 1],
                                 hi[..., 2])):
            level[:, k * W:(k + 1) * W] = arr
        words = level.view(np.uint32)
        words[:, 6 * W:7 * W] = child_out
        words[:, 7 * W] = EMPTY
        words[has, 7 * W] = block_count + np.arange(len(own))  # block number, for now
        blocks_out.append(own)
        block_count += len(own)
        nodes_out.append(level)
        first_index = base
        frontier = next_frontier
    nodes = np.concatenate(nodes_out)
    ids = np.concatenate(blocks_out)  # (blocks, WIDTH), in block-number order
    words = nodes.view(np.uint32)
    # block numbers to offsets in vectors of WIDTH floats: a node is 8 of them, a block 10
    start = len(nodes) * 8
    has = words[:, 7 * W] != EMPTY
    words[has, 7 * W] = start + words[has, 7 * W] * BLOCK_VECTORS
    slots = words[:, 6 * W:7 * W]
    blk = (slots != EMPTY) & ((slots & LEAF_BIT) == 0) & ((slots & BLOCK_BIT) != 0)
    slots[blk] = BLOCK_BIT | (start + (slots[blk] & ~BLOCK_BIT) * BLOCK_VECTORS)
    if start + len(ids) * BLOCK_VECTORS >= int(BLOCK_BIT):
        raise GiError("the scene is too large for one ray-casting BVH (2^30 vectors)")
    live = ids != EMPTY
    block = np.zeros((len(ids), W, 3, 3), np.float32)  # lane, corner, axis
    block[live] = corners[(ids[live] & ~LEAF_BIT).astype(np.int64)]
    out = np.zeros((len(ids), BLOCK_VECTORS, W), np.float32)
    out[:, :9] = block.transpose(0, 2, 3, 1).reshape(-1, 9, W)  # corner, axis, lane
    out[:, 9] = ids.view(np.float32)
    return np.ascontiguousarray(np.concatenate([nodes.ravel(), out.ravel()]))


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
    t = np.where(tri >= 0, t, np.inf).astype(np.float32)
    return Hits(t, tri, uv)
