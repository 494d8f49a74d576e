"""Ray casting: the device BVH against brute force in float64, watertightness, axis rays."""

import numpy as np
import pytest
import trimesh

from gi.trace.bvh import (BLOCK_BIT, BLOCK_VECTORS, EMPTY, LEAF_BIT, WIDE_WORDS, WIDTH,
                          build_bvh, collapse_wide, sah_binary, trace)


def brute_force(tris, org, dirs):
    """Closest hit t (inf for none) of every ray against every triangle, float64 Moller-Trumbore."""
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    best = np.full(len(org), np.inf)
    for o_chunk in range(0, len(org), 256):
        o = org[o_chunk:o_chunk + 256, None, :]
        d = dirs[o_chunk:o_chunk + 256, None, :]
        p = np.cross(d, e2[None])
        det = np.einsum("rtk,tk->rt", p, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o - v0[None]
            u = np.einsum("rtk,rtk->rt", s, p) * inv
            q = np.cross(s, e1[None])
            v = np.einsum("rtk,rtk->rt", d, q) * inv
            t = np.einsum("tk,rtk->rt", e2, q) * inv
            ok = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        best[o_chunk:o_chunk + 256] = np.where(ok, t, np.inf).min(axis=1)
    return best


def test_bvh_matches_brute_force(rt):
    rng = np.random.default_rng(0)
    mesh = trimesh.creation.icosphere(subdivisions=2)
    boxes = [trimesh.creation.box(extents=rng.uniform(0.1, 0.5, 3)).apply_translation(
        rng.uniform(-2, 2, 3)) for _ in range(20)]
    tris = np.concatenate([np.asarray(m.vertices)[np.asarray(m.faces)] for m in [mesh, *boxes]])
    bvh = build_bvh(rt, tris)
    org = rng.uniform(-3, 3, (3000, 3))
    dirs = rng.normal(size=(3000, 3))
    # a third of the rays run exactly along an axis (zero direction components)
    axis = np.eye(3)[rng.integers(0, 3, 1000)] * rng.choice([-1, 1], (1000, 1))
    dirs[:1000] = axis
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    got = trace(rt, bvh, org, dirs)
    ref = brute_force(tris, org, dirs)
    hit = np.isfinite(ref)
    # the same rays hit; grazing edge cases may differ in which of two equal triangles wins,
    # not in whether something is hit (allow 0.1% for float32 vs float64 at silhouettes)
    assert np.mean(np.isfinite(got.t) == hit) > 0.999
    both = hit & np.isfinite(got.t)
    assert np.abs(got.t[both] - ref[both]).max() < 1e-4 * 6


def test_watertight_through_edges_and_vertices(rt):
    # rays from the centre of a closed mesh straight at its vertices and edge midpoints, where
    # a non-watertight test lets rays slip between neighbouring triangles
    mesh = trimesh.creation.icosphere(subdivisions=3)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    targets = np.concatenate([v, (v[f[:, 0]] + v[f[:, 1]]) / 2, (v[f[:, 1]] + v[f[:, 2]]) / 2])
    bvh = build_bvh(rt, v[f])
    h = trace(rt, bvh, np.zeros_like(targets), targets)
    assert np.all(h.triangle >= 0)


def test_any_hit_and_t_max(rt):
    tri = np.array([[[-1, -1, 1], [1, -1, 1], [0, 1, 1.0]]])
    bvh = build_bvh(rt, tri)
    o = np.zeros((2, 3))
    d = np.array([[0, 0, 1.0], [0, 0, 1.0]])
    assert trace(rt, bvh, o, d, any_hit=True).triangle.tolist() == [0, 0]
    assert trace(rt, bvh, o, d, t_max=0.5).triangle.tolist() == [-1, -1]


def _leaves(binary, child, leaf_bit=0x80000000):
    """The triangles under a binary child reference (a node index or LEAF_BIT | triangle)."""
    out, stack = [], [child]
    while stack:
        c = stack.pop()
        if c & leaf_bit:
            out.append(c & ~leaf_bit)
        else:
            stack += [int(binary[c]["left"]), int(binary[c]["right"])]
    return out


def _half_area(lo, hi):
    d = np.maximum(hi - lo, 0)
    return d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0]


def test_sah_tree_holds_every_triangle_once_in_exact_boxes(rt):
    # random boxes, and 30 copies of one triangle (centroids that coincide: the halving path)
    rng = np.random.default_rng(4)
    boxes = [trimesh.creation.box(extents=rng.uniform(0.1, 0.6, 3)).apply_translation(
        rng.uniform(-2, 2, 3)) for _ in range(40)]
    same = np.repeat([[[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]], 30, axis=0)
    tris = np.concatenate([*[np.asarray(m.vertices)[np.asarray(m.faces)] for m in boxes],
                           same]).astype(np.float32)
    binary, perm = sah_binary(rt, tris)
    assert sorted(_leaves(binary, 0)) == list(range(len(tris)))
    # each node's triangles lie together in the build's order (collapse_wide's blocks)
    for i, rec in enumerate(binary):
        begin, end = rec["range"]
        assert sorted(perm[begin:end]) == sorted(_leaves(binary, i)), i
    lo, hi = tris.min(axis=1), tris.max(axis=1)
    for i, rec in enumerate(binary):
        for side, key in ((0, "left"), (1, "right")):
            under = _leaves(binary, int(rec[key]))
            assert np.array_equal(rec[("lo_l", "lo_r")[side]], lo[under].min(axis=0)), i
            assert np.array_equal(rec[("hi_l", "hi_r")[side]], hi[under].max(axis=0)), i


def test_sah_root_split_is_the_cheapest_of_the_binned_candidates(rt):
    # the device's root split against every candidate of the same 16 bins on each axis,
    # evaluated here in float64 (bins found with the kernel's float32 operations)
    rng = np.random.default_rng(7)
    mesh = trimesh.creation.icosphere(subdivisions=2)
    parts = [np.asarray(mesh.vertices)[np.asarray(mesh.faces)] * rng.uniform(0.2, 1.0)
             + rng.uniform(-4, 4, 3) for _ in range(6)]
    tris = np.concatenate(parts).astype(np.float32)
    binary, _ = sah_binary(rt, tris)
    lo, hi = tris.min(axis=1), tris.max(axis=1)
    c = (lo + hi) * np.float32(0.5)
    clo, span = c.min(axis=0), c.max(axis=0) - c.min(axis=0)
    scale = np.float32(16) / span
    costs = []
    for a in range(3):
        b = np.minimum(((c[:, a] - clo[a]) * scale[a]).astype(np.int64), 15)
        for k in range(15):
            left = b <= k
            if left.all() or not left.any():
                continue
            costs.append(_half_area(lo[left].min(0).astype(float), hi[left].max(0)) * left.sum()
                         + _half_area(lo[~left].min(0).astype(float), hi[~left].max(0))
                         * (~left).sum())
    root = binary[0]
    n_left = len(_leaves(binary, int(root["left"])))
    got = (_half_area(root["lo_l"].astype(float), root["hi_l"]) * n_left
           + _half_area(root["lo_r"].astype(float), root["hi_r"]) * (len(tris) - n_left))
    assert got == pytest.approx(min(costs), rel=1e-6)


def test_wide_collapse_places_every_triangle_once_in_a_block_inside_its_box(rt):
    # walk the traversal buffer from the root: single-triangle slots read the node's own
    # block at their lane, block slots a block of their own; every triangle is reached once,
    # with its own corners, inside the box of the slot that leads to it
    rng = np.random.default_rng(5)
    boxes = [trimesh.creation.box(extents=rng.uniform(0.1, 0.6, 3)).apply_translation(
        rng.uniform(-2, 2, 3)) for _ in range(60)]
    tris = np.concatenate([np.asarray(m.vertices)[np.asarray(m.faces)]
                           for m in boxes]).astype(np.float32)
    binary, perm = sah_binary(rt, tris)
    buf = collapse_wide(binary, perm, tris)
    words = buf.view(np.uint32)

    def block(offset):  # (WIDTH, 3, 3) corners and (WIDTH,) indices of the block at `offset`
        v = buf[offset * WIDTH:(offset + BLOCK_VECTORS) * WIDTH].reshape(BLOCK_VECTORS, WIDTH)
        return v[:9].reshape(3, 3, WIDTH).transpose(2, 0, 1), v[9].view(np.uint32)

    seen, kinds, stack = [], set(), [0]
    while stack:
        base = stack.pop() * WIDE_WORDS
        lo = buf[base:base + 3 * WIDTH].reshape(3, WIDTH).T
        hi = buf[base + 3 * WIDTH:base + 6 * WIDTH].reshape(3, WIDTH).T
        node = words[base:base + WIDE_WORDS]
        for q, c in enumerate(node[6 * WIDTH:7 * WIDTH]):
            if c == EMPTY:
                continue
            if c & LEAF_BIT:
                corners, ids = block(int(node[7 * WIDTH]))
                got = [(corners[q], int(ids[q]))]
                kinds.add("single")
            elif c & BLOCK_BIT:
                corners, ids = block(int(c & ~BLOCK_BIT))
                got = [(corners[k], int(i)) for k, i in enumerate(ids) if i != EMPTY]
                kinds.add("block")
            else:
                stack.append(int(c))
                continue
            for corner, i in got:
                t = i & ~int(LEAF_BIT)
                assert np.array_equal(corner, tris[t])
                assert np.all(corner >= lo[q]) and np.all(corner <= hi[q])
                seen.append(t)
    assert sorted(seen) == list(range(len(tris)))
    assert kinds == {"single", "block"}  # both kinds of slot were exercised
