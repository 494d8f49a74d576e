"""Seam stitching: where one smooth surface crosses a UV seam (within a mesh or between two
objects that touch) the lightmap's two sides agree after stitching; creases are left alone."""

import numpy as np

from gi.atlas.seams import find_seams, seam_jump, stitch
from gi.bake import BakeSettings, bake
from gi.scene.builtin import _flat_mesh, _grid, _sphere, load_builtin
from gi.scene.model import Light, Material, Scene

WHITE = Material("white", np.full(3, 0.5), np.zeros(3))


def sunlit_sphere():
    sun = Light("directional", np.ones(3), 1.0, np.zeros(3), np.array([0.3, -1.0, 0.5]), "sun")
    return Scene("sphere", [_sphere("ball", 1.0, 3, 0, inward=False)], [WHITE], [sun])


def split_floor():
    """One 4 m floor modelled as two objects that touch along x = 0, a lamp above the join."""
    left = _flat_mesh("left", _grid([-2, 0, -2], [2, 0, 0], [0, 0, 4], 1, 1), 0, facing=[0, 1, 0])
    right = _flat_mesh("right", _grid([0, 0, -2], [2, 0, 0], [0, 0, 4], 1, 1), 0,
                       facing=[0, 1, 0])
    lamp = Light("point", np.ones(3), 4.0, np.array([0.0, 1.0, 0.3]), np.array([0, -1.0, 0]),
                 "lamp")
    return Scene("split", [left, right], [WHITE], [lamp])


def jumps(rt, scene, settings):
    r = bake(rt, scene, settings)
    seams = find_seams(r.tri_pos, r.tri_normal, r.atlas.layout, r.scene.size)
    raw = r.image(r.irradiance, dilated=True)
    return r, seams, raw, seam_jump(raw, seams), seam_jump(stitch(raw, seams), seams)


def test_a_sphere_shows_no_seam(rt):
    r, seams, raw, before, after = jumps(rt, sunlit_sphere(),
                                         BakeSettings(resolution=64, directions=4, bounces=0))
    assert seams.smooth.sum() > 20  # xatlas cuts the sphere into charts
    s = seams.smooth
    scale = r.irradiance.mean()
    # before: the two sides' texel centres sit at different points of a varying E, up to a
    # texel apart, so bilinear lookups along the edge disagree by ~|grad E| x texel
    assert before[s].mean() > 1e-3 * scale
    # after: the least squares weighs agreement 16 x 2 points per texel against each texel's
    # value; the jump left is under a tenth on average, and the worst seam after a quarter of
    # the worst before (a seam that had none may get a little where its texels are shared
    # with a neighbouring seam's taps)
    assert after[s].mean() < 0.1 * before[s].mean()
    assert after[s].max() < 0.25 * before[s].max()


def test_two_objects_that_touch_are_stitched(rt):
    r, seams, raw, before, after = jumps(rt, split_floor(),
                                         BakeSettings(resolution=64, directions=4, bounces=0))
    mesh = r.atlas.layout.mesh_ids
    across = mesh[seams.tri_a] != mesh[seams.tri_b]
    assert across.any() and np.all(seams.smooth[across])
    assert before[across].mean() > 1e-3 * r.irradiance.mean()
    assert after[across].mean() < 0.1 * before[across].mean()


def test_creases_are_left_alone(rt):
    r = bake(rt, load_builtin("builtin:cornell"), BakeSettings(resolution=64, directions=4,
                                                                bounces=0))
    seams = find_seams(r.tri_pos, r.tri_normal, r.atlas.layout, r.scene.size)
    # the box's walls meet at right angles: E jumps there for real
    assert len(seams) > 0 and not seams.smooth.any()
    raw = r.image(r.irradiance, dilated=True)
    assert np.array_equal(stitch(raw, seams), raw)


def test_the_bake_outputs_are_stitched_and_report_it(rt):
    r = bake(rt, sunlit_sphere(), BakeSettings(resolution=64, directions=4, bounces=0))
    info = r.lightmaps.info
    assert info["seams"]["smooth"] > 0
    assert info["seams"]["jump_after"] < 0.1 * info["seams"]["jump_before"]
    # the stitched lightmap changes only texels under the seams' bilinear taps
    raw = r.image(r.irradiance, dilated=True)
    changed = np.any(r.lightmaps.lightmap != raw, axis=2)
    assert 0 < changed.mean() < 0.5
    off = bake(rt, sunlit_sphere(), BakeSettings(resolution=64, directions=4, bounces=0,
                                                 stitch=False))
    assert "seams" not in off.lightmaps.info and np.array_equal(off.lightmaps.lightmap, raw)


def test_a_large_seam_system_solved_by_cg_is_the_direct_solution(rt, monkeypatch):
    # past DIRECT_SOLVE_TEXELS stitch solves its system by CG (SuperLU's fill-in took 320 s on
    # bench_atlas.py's city); the same system both ways: CG stops at 1e-10 of |b| (relative
    # residual), and a's eigenvalues are >= 1, so x is within 1e-10 |x0| of a^-1 x0 per channel
    import gi.atlas.seams as seams_module

    r, seams, raw, _, _ = jumps(rt, sunlit_sphere(),
                                BakeSettings(resolution=64, directions=4, bounces=0))
    direct = stitch(raw, seams).astype(np.float64)
    monkeypatch.setattr(seams_module, "DIRECT_SOLVE_TEXELS", 0)
    iterative = stitch(raw, seams).astype(np.float64)
    # both end in float32: the two may round to neighbouring floats
    scale = np.abs(raw).max()
    assert np.max(np.abs(iterative - direct)) <= 1e-10 * scale * np.sqrt(raw.size) + \
        np.finfo(np.float32).eps * scale
