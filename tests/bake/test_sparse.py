"""The sparse gather (gi.bake.sparse): gather points chosen by the geometry, blended edge-aware."""

from dataclasses import replace

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.bake.calibrate import Z_NORMAL
from gi.bake.estimate import estimate
from gi.bake.plan import make_plan
from gi.bake.lattice import cell_corners, point_levels
from gi.bake.smoothing import SMOOTH_TAPS, point_smoothing
from gi.bake.sparse import interpolation, lattice_spacing
from gi.bake.surplus import level_surplus
from gi.core.color import LUMINANCE
from gi.core.errors import SettingError
from gi.output.sweep import analytic_reference
from gi.scene.builtin import load_builtin
from gi.scene.model import Environment, Material, Mesh, Scene


def _plane(w: int, h: int, chart_split: int | None = None, radius: float = 1e9):
    """Every texel of a w x h atlas on the plane z = 0 (texel = 0.1 m), normal +z; charts
    split at column `chart_split`."""
    yy, xx = np.mgrid[0:h, 0:w]
    texel = (yy * w + xx).ravel()
    pos = np.stack([xx.ravel() * 0.1, yy.ravel() * 0.1, np.zeros(w * h)], axis=1)
    normal = np.tile([0.0, 0.0, 1.0], (w * h, 1))
    chart = np.zeros(w * h, np.int64) if chart_split is None else (xx.ravel() >= chart_split)
    return texel, chart.astype(np.int64), pos, normal, np.full(w * h, radius)


def test_a_linear_field_is_blended_exactly_and_weights_sum_to_one():
    texel, chart, pos, normal, radius = _plane(33, 17)
    it = interpolation((17, 33), texel, chart, pos, normal, radius, 8)
    assert np.allclose(it.weight.sum(axis=1), 1.0, atol=1e-12)
    assert len(it.points) == 5 * 3  # the 8-lattice: x 0..32, y 0, 8, 16
    f = 2.0 + 3.0 * pos[:, 0] - 1.5 * pos[:, 1]
    assert np.allclose(it.expand(f[it.points]), f, atol=1e-12)  # bilinear: exact on a plane
    gathered = np.isin(np.arange(len(f)), it.points)
    assert np.all(it.level[gathered] == 1) and np.all(it.level[~gathered] == 8)


def test_no_texel_blends_a_point_of_another_chart():
    texel, chart, pos, normal, radius = _plane(32, 16, chart_split=13)
    it = interpolation((16, 32), texel, chart, pos, normal, radius, 8)
    used = it.corner >= 0
    corner_chart = chart[it.points[np.maximum(it.corner, 0)]]
    assert np.all(corner_chart[used] == np.repeat(chart[:, None], 4, axis=1)[used])
    # a plane on each chart, a step between them: the second chart's first columns have no
    # lattice point of their own chart to their left, so their cells shrink toward their
    # border, to spacing 2, and blend their own plane exactly, as bilinear does inside a
    # chart, but for the texels beside a border (x = 13, and the atlas's last column and
    # row, whose 2-cells' far corners lie outside it), which may take their inner neighbours
    # alone: one texel of flat extrapolation, at most 3.0 x 0.1 + 1.5 x 0.1 off.
    # (Renormalising at spacing 8 extrapolated x = 13..15 from x = 16: 0.9 off.)
    f = np.where(chart == 1, 5.0, 1.0) + 3.0 * pos[:, 0] - 1.5 * pos[:, 1]
    got = it.expand(f[it.points])
    x, y = texel % 32, texel // 32
    edge = (x == 13) | (x == 31) | (y == 15)
    assert np.allclose(got[~edge], f[~edge], atol=1e-12)
    assert np.all(np.abs(got[edge] - f[edge]) <= (3.0 + 1.5) * 0.1 + 1e-12)


def test_a_short_harmonic_distance_makes_texels_gather_themselves():
    texel, chart, pos, normal, radius = _plane(33, 33)  # the 8-lattice's last corners inside
    near = pos[:, 0] < 0.5  # a wall stands at x = 0: what these texels see is close
    radius = np.where(near, pos[:, 0] + 0.05, 1e9)
    it = interpolation((33, 33), texel, chart, pos, normal, radius, 8)
    # Ward's test: a point stands in only within WARD_A x R, which near the wall is below a
    # texel; so every texel there is a gather point
    assert np.all(it.level[near & (pos[:, 0] < 0.3)] == 1)
    assert np.all(np.isin(np.nonzero(near & (pos[:, 0] < 0.3))[0], it.points))
    assert np.mean(it.level[~near] == 8) > 0.5  # and far from it the lattice is sparse


def _smoothing(w, h, spacing, chart_split=None, radius=1e9):
    texel, chart, pos, normal, rad = _plane(w, h, chart_split, radius)
    it = interpolation((h, w), texel, chart, pos, normal, rad, spacing)
    smooth, pool = point_smoothing(it.points, (h, w), texel, chart, pos, normal, rad, spacing)
    return it, smooth, pool, pos, chart


def test_the_points_smoothing_keeps_constants_planes_and_charts():
    # rows sum to 1 (a constant stays), and a plane stays a plane at every point: inside,
    # where a point's neighbours are all there, the filter is the binomial itself; at the
    # lattice's edges and corners, where they lie on one side (the binomial's mean moved the
    # plane there by up to 2.0 here, 1.4 beside the chart border below), the local linear fit
    # holds it too
    it, smooth, pool, pos, chart = _smoothing(65, 65, 8)
    for m in (smooth, pool):
        assert np.allclose(np.asarray(m.sum(axis=1)).ravel(), 1.0)
    assert pool.min() >= 0.0
    f = 2.0 + 3.0 * pos[:, 0] - 1.5 * pos[:, 1]
    g = f[it.points]
    taps, reach = len(SMOOTH_TAPS), len(SMOOTH_TAPS) // 2
    inner = np.asarray((pool > 0).sum(axis=1)).ravel() == taps * taps
    assert inner.sum() == (9 - 2 * reach) ** 2  # the 9 x 9 lattice's points `reach` inside
    assert abs(smooth[inner] - pool[inner]).max() <= 1e-12
    assert np.abs(smooth @ g - g).max() <= 1e-9 * np.abs(g).max()
    # a point smooths with points of its own chart only, and there too a plane stays
    it, smooth, pool, pos, chart = _smoothing(32, 16, 8, chart_split=13)
    rows, cols = smooth.nonzero()
    assert np.all(chart[it.points[rows]] == chart[it.points[cols]])
    g = (2.0 + 3.0 * pos[:, 0] - 1.5 * pos[:, 1])[it.points]
    assert np.abs(smooth @ g - g).max() <= 1e-9 * np.abs(g).max()


def test_the_points_smoothing_never_reaches_across_a_contact():
    # a wall at x = 0 (what the texels near it see is close: a short harmonic distance):
    # Ward's test keeps every pair there apart, so their gathers are used as they are
    texel, chart, pos, normal, _ = _plane(32, 32)
    radius = np.where(pos[:, 0] < 0.5, pos[:, 0] + 0.05, 1e9)
    it = interpolation((32, 32), texel, chart, pos, normal, radius, 8)
    smooth, _ = point_smoothing(it.points, (32, 32), texel, chart, pos, normal, radius, 8)
    near = pos[it.points, 0] < 0.3
    rows, cols = smooth.nonzero()
    assert np.all((rows == cols) | ~near[rows])  # a point by the wall: itself alone


def test_the_blend_is_continuous_where_two_spacings_meet():
    # a wall along x = 0 refines the lattice toward it (8, 4, 2, gathered). Hierarchical
    # interpolation: a texel whose cell holds a complete cell of a finer spacing, and no
    # finer point inside that, takes that cell's bilinear blend, which is what the texels
    # interpolated at the finer spacing take (so nothing steps at the border); a texel
    # whose cell holds no finer point blends its own corners as before
    w = h = 64
    texel, chart, pos, normal, _ = _plane(w, h)
    radius = np.where(pos[:, 0] < 3.0, pos[:, 0] * 1.5 + 0.05, 1e9)
    it = interpolation((h, w), texel, chart, pos, normal, radius, 8)
    g = np.random.default_rng(3).normal(size=len(it.points))
    corners_alone = it.expand(g)
    e = replace(it, surplus=level_surplus(it.points, it.level, (h, w), texel, chart, pos,
                                          normal, radius, 8)).expand(g)
    value = np.full(h * w, np.nan)  # a gather point's G at its atlas texel
    value[texel[it.points]] = g
    lattice = np.zeros(h * w, np.int64)
    lattice[texel[it.points]] = point_levels(texel[it.points] % w, texel[it.points] // w, 8)
    x, y = texel % w, texel // w
    checked = {"finer": 0, "none": 0}
    for t in np.nonzero(it.level >= 4)[0]:
        s = int(it.level[t])
        new = [(L, *cell_corners(x[t:t + 1], y[t:t + 1], L)) for L in (s // 2, s // 4)
               if L >= 2]
        has_new = [((lattice[np.minimum(cy, h - 1) * w + np.minimum(cx, w - 1)] == L)
                    & (cx < w) & (cy < h) & (bw > 0)).any() for L, cx, cy, bw in new]
        if not any(has_new):
            assert abs(e[t] - corners_alone[t]) < 1e-12
            checked["none"] += 1
            continue
        L, cx, cy, bw = new[0]
        at = (np.minimum(cy, h - 1) * w + np.minimum(cx, w - 1))[0]
        if has_new[0] and not any(has_new[1:]) and ((cx < w) & (cy < h)).all() \
                and np.isfinite(value[at]).all() \
                and (radius[at] > 1e8).all() and radius[t] > 1e8:
            assert abs(e[t] - (bw[0] * value[at]).sum()) < 1e-9
            checked["finer"] += 1
    assert checked["finer"] >= 10 and checked["none"] >= 100  # not vacuous (18 and 1,875)
    # and it steps less where the spacings meet than the corners alone did
    lev = it.level.reshape(h, w)
    border = (lev[:, 1:] != lev[:, :-1]) & (lev[:, 1:] > 1) & (lev[:, :-1] > 1)
    step = lambda v: np.abs(np.diff(v.reshape(h, w), axis=1))[border].mean()  # noqa: E731
    assert step(e) < step(corners_alone)


def test_auto_spacing_follows_the_atlas_side():
    assert [lattice_spacing("auto", n, n) for n in (96, 256, 512, 1024, 2048)] == [1, 2, 4, 8, 8]
    assert lattice_spacing(2, 512, 512) == 2
    with pytest.raises(SettingError, match="indirect_spacing"):
        BakeSettings(indirect_spacing=3).check()


def test_a_sparse_gather_matches_the_closed_form_within_its_error(rt):
    # the integrating sphere: E is the same everywhere, so any blend of it is exact and what is
    # left is noise, which the (interpolated) error estimate must cover
    spec = "builtin:sphere-interior?albedo=0.5"
    r = bake(rt, load_builtin(spec), BakeSettings(resolution=128, directions=64,
                                                  indirect_spacing=4))
    assert r.interpolation is not None and len(r.interpolation.points) < len(r.irradiance) / 4
    exact = analytic_reference(spec)(r.samples.position.astype(float))
    diff = r.irradiance @ LUMINANCE - exact
    assert np.mean(np.abs(diff) <= Z_NORMAL * r.std_error) >= 0.9
    # unbiased: the texels' mean error within 4 standard errors of a mean (texels blend shared
    # points, so the mean's error is that of the points' own mean: G of them, not T)
    g = len(r.interpolation.points)
    assert abs(diff.mean()) <= 4 * np.sqrt(np.mean(r.std_error ** 2) * 16 / g)


def test_a_sparse_cornell_box_agrees_with_every_texel_gathered(rt):
    scene = load_builtin("builtin:cornell")
    dense = bake(rt, scene, BakeSettings(resolution=256, directions=128, indirect_spacing=1))
    sparse = bake(rt, scene, BakeSettings(resolution=256, directions=128, seed=2,
                                          indirect_spacing=4))
    assert sparse.rays["gather"] < 0.5 * dense.rays["gather"]
    assert sparse.interpolation is not None and sparse.interpolation.level.max() == 4
    a, b = dense.irradiance @ LUMINANCE, sparse.irradiance @ LUMINANCE
    # two independent estimates, each with its own error estimate (the sparse one's includes
    # its blend's bias): their difference within z sqrt(s1^2 + s2^2) at most texels
    sigma = np.sqrt(dense.std_error ** 2 + sparse.std_error ** 2)
    assert np.mean(np.abs(a - b) <= Z_NORMAL * sigma) >= 0.9


def _lattice_plane(first: int, last: int, side: int) -> Scene:
    """A 1 m floor under a constant sky, its lightmap UVs (TEXCOORD_1) the texels
    first..last of a side x side atlas in both directions, borders on texel edges."""
    a, b = first / side, (last + 1) / side
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 0, 1.0], [0.0, 0, 1.0]])
    uv1 = np.array([[a, a], [b, a], [b, b], [a, b]])
    mesh = Mesh("floor", pos, np.array([[0, 2, 1], [0, 3, 2]]), np.tile([0.0, 1, 0], (4, 1)), 0,
                uv1=uv1)
    sky = Environment("constant", color=np.ones(3))
    return Scene("lattice", [mesh], [Material("grey", np.full(3, 0.5), np.zeros(3))],
                 environment=sky)


def test_the_bake_and_its_estimate_gather_at_a_hand_counted_lattice(rt):
    # Texels 8..56 of a 64^2 atlas on one flat chart under an open sky (every survey ray
    # misses: Ward's radius is infinite, so every corner may stand in) at spacing 4: every
    # texel's cell has its corners on the chart (56 = 8 + 12 x 4), so the gather points are
    # the lattice's alone, x and y in 8, 12, ..., 56: 13 x 13 = 169 of the 49^2 texels.
    # (The plan would light the floor without a gather; every effect is asked for.)
    scene = _lattice_plane(8, 56, 64)
    settings = BakeSettings(resolution=64, directions=8, indirect_spacing=4)
    plan = make_plan(scene, settings, all_effects=True)
    r = bake(rt, scene, settings, plan=plan)
    assert len(r.samples.texel) == 49 * 49
    assert len(r.interpolation.points) == 13 * 13
    assert r.rays["gather"] == 13 * 13 * 8
    est = estimate(rt, scene, settings, plan)
    assert est["texels"] == 49 * 49 and est["gathered"] == 13 * 13


def test_shrinkage_takes_noise_away_and_leaves_a_gradient_alone():
    it, smooth, pool, pos, chart = _smoothing(33, 33, 8)
    it.smooth, it.pool = smooth, pool
    g_pts = len(it.points)
    rng = np.random.default_rng(3)
    # noise about a constant, 400 draws: the shrunk blend's squared error, measured, against
    # what shrink reports of it (its variance plus its bias estimate), as the bake sums them.
    # The shrinkage depends on the draw, so the reported variance alone runs a little under
    # (the measured one is ~1.2x it); with the bias term the report must cover the error: at
    # each texel within 4 sigma of 400 draws' mean square (4 sqrt(2 / 399)), and on the mean
    var = np.full(g_pts, 0.04)
    err, told = [], []
    for _ in range(400):
        g = np.tile(1.0 + rng.normal(0, 0.2, (g_pts, 1)), (1, 3))
        change, v, bias2 = it.shrink(g, var)
        err.append((it.expand(g.astype(np.float32)) + change)[:, 0] - 1.0)
        told.append(v + bias2)
    mse, told = np.mean(np.square(err), axis=0), np.mean(told, axis=0)
    assert np.all(mse <= (1 + 4 * np.sqrt(2 / 399)) * told) and mse.mean() <= told.mean()
    assert mse.mean() < 0.6 * it.expand_variance(var).mean()  # the noise it took away
    # a steep plane with next to no noise: nothing to gain, so no point moves
    f = 100.0 * pos[:, 0]
    g = np.tile(f[it.points][:, None], (1, 3))
    change, v, bias2 = it.shrink(g, np.full(g_pts, 1e-12))
    assert np.abs(change).max() <= 1e-6 * np.abs(f).max()


def test_a_cap_keeps_texels_on_finer_lattices_only_where_it_says():
    # a 17 x 17 atlas on one flat chart, every corner standing in (Ward's radius infinite):
    # at spacing 4 the 5 x 5 lattice; capped at 2 where x < 8, those texels blend on the
    # 2-lattice, whose points there are x in {0, 2, 4, 6, 8} by 9 rows, the rest the 4-lattice's
    # x in {12, 16} by 5 rows: 45 + 10 points, counted by hand
    side = 17
    y, x = np.divmod(np.arange(side * side), side)
    count = side * side
    args = ((side, side), np.arange(count), np.zeros(count, np.int64),
            np.stack([x, np.zeros(count), y], axis=1).astype(np.float32),
            np.tile(np.float32([0, 1, 0]), (count, 1)), np.full(count, np.inf, np.float32), 4)
    free = interpolation(*args)
    assert len(free.points) == 25 and free.level.max() == 4
    capped = interpolation(*args, cap=np.where(x < 8, 2, 4))
    assert len(capped.points) == 45 + 10
    assert capped.level[x < 8].max() == 2 and capped.level[(x > 8) & (x % 4 != 0)].min() == 4
