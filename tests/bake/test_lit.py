"""Lit-surface samples (gi.bake.lit, kernels/gather.cl's lit_trace): the gather also aims at the
directly lit surfaces, by power, weighted against its directions by MIS.

Oracles, independent of the kernels:
- a closed box with the same radiosity B everywhere: every texel sees E = pi B exactly, whatever
  the lit samples' distribution, so the two strategies' weights must sum to one. The mean over
  texels and seeds must lie within 4 of its standard errors (from the bake's own variances)
  of pi B: a bias of 0.1% (targets at a texel's sample point instead of over its footprint, as
  first built) is 14 of them;
- a small lit tile beside a black wall: the wall's E is one bounce off the tile,
  E(p) = B integral cos_x cos_y / r^2 dA over the tile, by 64 x 64 Gauss-Legendre in float64.
"""

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyopencl as cl

from gi.bake import BakeSettings, bake
from gi.bake import openings
from gi.bake.cache import StageCache
from gi.bake.lit import concentration, lit_surfaces
from gi.bake.passes import DevicePasses
from gi.core.color import LUMINANCE
from gi.scene.model import Environment, Light, Material, Mesh, Scene
from gi.trace.bvh import trace

sys.path.insert(0, str(Path(__file__).parent))
from test_accuracy import glowing_box  # noqa: E402

SUN = 1000.0  # lux, straight down
TILE = (-0.1, 0.1, 0.3, 0.5)  # x0, x1, z0, z1 of the lit tile at y = 0
RHO = 0.8  # the tile's albedo


def quad(corners, normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    corners = np.asarray(corners, float)
    return corners, np.array([[0, 1, 2], [0, 2, 3]]), np.tile(normal, (4, 1))


def tile_scene() -> Scene:
    """A white tile in the sun beside a black wall (z = 0, facing +z): the sun grazes the
    wall, so all its light is the tile's one bounce."""
    x0, x1, z0, z1 = TILE
    tile = quad([[x0, 0, z0], [x0, 0, z1], [x1, 0, z1], [x1, 0, z0]], [0, 1, 0])
    wall = quad([[-1, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 1, 0]], [0, 0, 1])
    mats = [Material("white", np.full(3, RHO), np.zeros(3)),
            Material("black", np.zeros(3), np.zeros(3))]
    sun = Light("directional", np.ones(3), SUN, np.zeros(3), np.array([0, -1.0, 0]),
                angular_diameter=0.0)
    return Scene("tile", [Mesh("tile", *tile, 0), Mesh("wall", *wall, 1)], mats, [sun])


def wall_irradiance(p: np.ndarray) -> np.ndarray:
    """E at wall points p (n, 3) from the tile, B = rho SUN / pi: cos_x = z / r (the wall's
    normal +z), cos_y = p_y / r (the tile's +y)."""
    x0, x1, z0, z1 = TILE
    g, w = np.polynomial.legendre.leggauss(64)
    x = (x0 + x1) / 2 + (x1 - x0) / 2 * g
    z = (z0 + z1) / 2 + (z1 - z0) / 2 * g
    weight = np.outer(w, w) * (x1 - x0) * (z1 - z0) / 4
    dx = x[None, :, None] - p[:, 0, None, None]
    dy = -p[:, 1, None, None]
    dz = z[None, None, :] - p[:, 2, None, None]
    r2 = dx * dx + dy * dy + dz * dz
    f = dz * (-dy) / (r2 * r2)  # cos_x cos_y / r^2
    return RHO * SUN / np.pi * (f * weight[None]).sum(axis=(1, 2))


def test_weights_sum_to_one_in_a_closed_box(rt):
    # the box lit on one wall only, so that the lit samples aim there, and B the same
    # everywhere, so that E = pi B at every texel for any distribution the samples follow
    r = bake(rt, glowing_box(), BakeSettings(resolution=64, indirect_spacing=1, bounces=0,
                                             lit_samples=0), calibrated=False)
    s = r.samples
    one_wall = np.where((np.abs(s.position[:, 0] - 1.0) < 1e-6)[:, None], 1.0, 0.0)
    lit = lit_surfaces(r.atlas, s, np.repeat(one_wall, 3, axis=1).astype(np.float32),
                       r.tri_pos, r.two_sided, r.rejected)
    assert lit is not None and lit.concentration > 4
    b = np.ones((r.atlas.layout.height * r.atlas.layout.width, 3), np.float32)
    zero = np.zeros((len(s.texel), 3), np.float32)
    means, variances = [], []
    for seed in range(1, 9):
        job = replace(r.job, lit_samples=32, mis=None, seed=seed,
                      winner=r.atlas.triangle.ravel().astype(np.int32))
        passes = DevicePasses(rt, job, r.bvh, s)
        record = passes.record(lit=lit)
        g = passes.bounce(record, b, zero, sources=False)
        if seed == 1:  # both strategies really weighed: lit samples seen, and directions
            # landing where they could have drawn the point (d^2 / cos kept for the weight)
            seen = np.empty(len(s.texel) * 32, np.uint32)
            cl.enqueue_copy(rt.queue, seen, record.lit_index)
            geom = np.empty(len(s.texel) * job.directions, np.float32)
            cl.enqueue_copy(rt.queue, geom, record.geom)
            assert (seen != 0xFFFFFFFE).mean() > 0.3 and (geom > 0).mean() > 0.9
        passes.release(record)
        means.append(g.irradiance[:, 0].mean() / np.pi - 1)
        variances.append(g.variance.sum() / len(s.texel) ** 2 / np.pi ** 2)
    sigma = np.sqrt(np.sum(variances)) / len(means)
    assert abs(np.mean(means)) <= 4 * sigma + 1e-5, (np.mean(means), sigma)


def test_the_wall_sees_the_tile_as_the_integral_says(rt):
    scene = tile_scene()
    base = BakeSettings(resolution=96, directions=64, bounces=1, indirect_spacing=1)
    errors = {}
    for lit_samples in (0, None):
        r = bake(rt, scene, replace(base, lit_samples=lit_samples))
        wall = r.atlas.layout.mesh_ids[r.atlas.triangle.ravel()[r.samples.texel]] == 1
        exact = wall_irradiance(r.samples.position[wall].astype(np.float64))
        e = r.irradiance[wall] @ LUMINANCE
        seen = exact > 0.05 * exact.max()  # not the grazing bottom rows
        rel = np.abs(e - exact)[seen] / exact[seen]
        errors[lit_samples] = rel.mean()
        if lit_samples is None:
            assert r.lit is not None and r.lit.concentration > 10
            assert r.job.lit_samples == 16
            # the calibrated 95% interval holds the truth (gi.bake.calibrate's promise)
            inside = np.abs(e - exact)[seen] <= r.calibration.z95 * r.std_error[wall][seen]
            assert inside.mean() >= 0.9, inside.mean()
        else:
            assert r.lit is None
    # a 0.2 m tile seen from a wall 0.3-1 m away fills a few % of the hemisphere: 64
    # directions find it a few times, 16 lit samples every time
    assert errors[None] < 0.5 * errors[0], errors


def test_even_light_draws_no_lit_samples(rt):
    # a closed glowing box sends the same power per area everywhere: concentration ~1
    r = bake(rt, glowing_box(), BakeSettings(resolution=32, directions=16))
    assert r.lit is None and r.rays["gather"] == len(r.interpolation.points
                                                      if r.interpolation is not None
                                                      else r.samples.texel) * 16


def test_concentration_is_the_inverse_lit_fraction():
    area = np.ones(10)
    assert concentration(np.ones(10), area) == 1.0
    assert concentration(np.r_[np.ones(2), np.zeros(8)], area) == 5.0
    assert concentration(np.zeros(10), area) == 0.0


HOLE = (0.4, 0.6)  # x and z of the square skylight in the ceiling of the unit box


def facing(corners, normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """quad() wound counter-clockwise about `normal`."""
    c = np.asarray(corners, float)
    if np.dot(np.cross(c[1] - c[0], c[2] - c[0]), normal) < 0:
        c = c[::-1]
    return quad(c, normal)


def skylight_scene() -> Scene:
    """A black unit box, open to a constant sky L = 1 through a square hole in its ceiling:
    the floor sees the sky through the hole alone, and nothing reflects."""
    a, b = HOLE
    sides = [facing([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]], [0, 1, 0])]
    for k in range(3):  # the walls x = 0, 1 and z = 0, 1
        for at in (0.0, 1.0):
            if k == 1:
                continue
            n = np.zeros(3)
            n[k] = 1.0 if at == 0 else -1.0
            other = 2 - k
            c = np.zeros((4, 3))
            c[:, k] = at
            c[:, 1] = [0, 1, 1, 0]
            c[:, other] = [0, 0, 1, 1]
            sides.append(facing(c, n))
    for x0, x1, z0, z1 in ((0, 1, 0, a), (0, 1, b, 1), (0, a, a, b), (b, 1, a, b)):
        sides.append(facing([[x0, 1, z0], [x1, 1, z0], [x1, 1, z1], [x0, 1, z1]], [0, -1, 0]))
    black = Material("black", np.zeros(3), np.zeros(3))
    return Scene("skylight", [Mesh(f"side{i}", *q, 0) for i, q in enumerate(sides)], [black],
                 environment=Environment("constant", color=np.ones(3)))


def floor_irradiance(p: np.ndarray) -> np.ndarray:
    """E at floor points p (n, 3) from the sky through the hole: L integral cos_x cos_y / r^2
    over the hole, cos_x = cos_y = (1 - p_y) / r."""
    a, b = HOLE
    g, w = np.polynomial.legendre.leggauss(64)
    x = z = (a + b) / 2 + (b - a) / 2 * g
    weight = np.outer(w, w) * (b - a) ** 2 / 4
    dx = x[None, :, None] - p[:, 0, None, None]
    dy = 1.0 - p[:, 1, None, None]
    dz = z[None, None, :] - p[:, 2, None, None]
    r2 = dx * dx + dy * dy + dz * dz
    return (dy * dy / (r2 * r2) * weight[None]).sum(axis=(1, 2))


def test_the_floor_sees_the_sky_through_the_skylight_as_the_integral_says(rt):
    # the hole fills ~1.3% of the floor's cosine-weighted hemisphere: 64 directions find it
    # less than once a texel, a relative error of about 1 / sqrt(64 x 0.013) = 1.1. The lit
    # samples aim through its cells (gi.bake.openings), and about f = 0.6 of them see the sky
    # (the rest fall on the rim's cells): sqrt((1 - f) / (16 f)) = 0.2, a fifth of it
    base = BakeSettings(resolution=64, directions=64, bounces=1, indirect_spacing=1)
    errors = {}
    for lit_samples in (0, None):
        r = bake(rt, skylight_scene(), replace(base, lit_samples=lit_samples))
        floor = r.atlas.layout.mesh_ids[r.atlas.triangle.ravel()[r.samples.texel]] == 0
        exact = floor_irradiance(r.samples.position[floor].astype(np.float64))
        e = r.irradiance[floor] @ LUMINANCE
        errors[lit_samples] = (np.abs(e - exact) / exact).mean()
        if lit_samples is None:
            # no lit surface (all black), the sky through a few cells of the box's top
            assert r.lit is not None and r.lit.texels == 0 and r.lit.sky_concentration > 50
            inside = np.abs(e - exact) <= r.calibration.z95 * r.std_error[floor]
            assert inside.mean() >= 0.9, inside.mean()
    assert errors[None] < 0.25 * errors[0], errors


def test_the_sky_survey_rays_are_counted(rt, monkeypatch):
    # report.json's rays are every ray the bake cast: the survey's, counted where they are
    # traced, must be what the bake says it cast
    traced = []

    def counting(rt_, bvh, org, d):
        traced.append(len(org))
        return trace(rt_, bvh, org, d)

    monkeypatch.setattr(openings, "trace", counting)
    r = bake(rt, skylight_scene(), BakeSettings(resolution=64, directions=64, bounces=1))
    assert traced and r.rays["sky_survey"] == sum(traced)


def test_the_sky_openings_come_from_the_stage_cache_as_they_were(rt, tmp_path):
    # the openings depend on the geometry, the seed and the sky, not on the lights
    # (gi.bake.surveys): a second bake reads them back and bakes the same, casting none
    cache = StageCache(tmp_path / "cache")
    settings = BakeSettings(resolution=32, directions=32, bounces=1)
    first, again = (bake(rt, skylight_scene(), settings, cache=cache) for _ in range(2))
    assert "openings" not in first.reused and "openings" in again.reused
    assert again.rays["sky_survey"] == 0 < first.rays["sky_survey"]
    assert again.lit is not None and again.lit.sky_concentration == first.lit.sky_concentration
    np.testing.assert_array_equal(again.irradiance, first.irradiance)
