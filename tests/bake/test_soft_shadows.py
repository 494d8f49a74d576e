"""Shadow edges filtered over the texel and a sun with a size (issue 30, kernels/direct.cl).

Each oracle is computed here in float64, independently of the kernel's sampling: the part of
a texel's square (mapped affinely onto its triangle) that a straight hard shadow leaves lit,
by clipping the square with the shadow's half-plane (shapely); and the visible fraction of a
disc sun behind a straight edge, from the closed-form area of a spherical cap cut by a great
circle, averaged over the texel's footprint.

Tolerance: the kernel's estimate of a fraction f from N rays, stratified over the footprint
and the disc, has a variance at most the binomial f(1 - f)/N (stratifying only lowers it).
Each texel must lie within 4.5 sigma of that (a chance of 7e-6 a texel, under 1e-2 over the
~1,000 texels on an edge), plus 1/N for the fraction's own granularity; their mean error
within 4.5 sigma / sqrt(count), which would catch a bias of a few parts in a thousand.
"""

import sys
from math import cos, pi, radians, sin, tan
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from gi.bake import BakeSettings, bake
from gi.bake.footprint import texel_centres, triangle_frames
from gi.bake.lit import square_areas
from gi.core.color import LUMINANCE
from gi.scene.model import Environment, Light, Material, Mesh, Scene
from gi.trace.shadow_map import lookup_points

sys.path.insert(0, str(Path(__file__).parent))
from test_lit import skylight_scene  # noqa: E402

SUN = 2.0  # lux
N = 1024  # shadow rays a texel on an edge


def quad(corners, normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, faces, normals) of a quad's two triangles."""
    corners = np.asarray(corners, float)
    return corners, np.array([[0, 1, 2], [0, 2, 3]]), np.tile(normal, (4, 1))


def edge_scene(height: float, angle: float, diameter: float) -> Scene:
    """A black 2 m floor under a sun straight down, and a blocker at `height` covering the
    half-plane m . (x, z) < 0, m at `angle` from +x (the edge runs across the texel grid)."""
    m = np.array([cos(angle), sin(angle)])
    t = np.array([-m[1], m[0]])
    # the edge, then 1.6 m into the shadow: past the floor's corners (1.41 m) and a penumbra
    ends = [1.6 * t, -1.6 * t, -1.6 * t - 1.6 * m, 1.6 * t - 1.6 * m]
    blocker = [[p[0], height, p[1]] for p in ends]
    floor_p, floor_f, floor_n = quad([[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1.0]], [0, 1, 0])
    block_p, block_f, block_n = quad(blocker, [0, -1, 0])
    if np.cross(np.subtract(blocker[1], blocker[0]), np.subtract(blocker[2], blocker[0]))[1] > 0:
        block_f = block_f[:, ::-1]  # wound to face the floor
    black = Material("black", np.zeros(3), np.zeros(3))
    sun = Light("directional", np.ones(3), SUN, np.zeros(3), np.array([0, -1.0, 0]),
                angular_diameter=diameter)
    return Scene("edge", [Mesh("floor", floor_p, floor_f, floor_n, 0),
                          Mesh("blocker", block_p, block_f, block_n, 0)], [black], [sun])


def floor_texels(r, index: bool = False):
    """The floor's texels whose whole square lies inside their triangle: (E, the map (origin,
    Jx, Jy) of each square onto the floor), and with `index` their sample indices."""
    layout = r.atlas.layout
    tri = r.atlas.triangle.ravel()[r.samples.texel]
    frames = triangle_frames(layout.uv, r.tri_pos).astype(np.float64)[tri]
    centre = texel_centres(r.samples.texel, layout.width).astype(np.float64)

    def bary(q):  # (T, 2) atlas points -> (T, 3) barycentrics on each texel's triangle
        d = q - frames[:, 0:2]
        l1 = frames[:, 2] * d[:, 0] + frames[:, 3] * d[:, 1]
        l2 = frames[:, 4] * d[:, 0] + frames[:, 5] * d[:, 1]
        return np.stack([1 - l1 - l2, l1, l2], axis=1)

    def point(q):
        b = bary(q)
        return frames[:, 6:9] + b[:, 1:2] * frames[:, 9:12] + b[:, 2:3] * frames[:, 12:15]

    offsets = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
    inside = np.all([bary(centre + o).min(axis=1) >= 1e-3 for o in offsets], axis=0)
    keep = (layout.mesh_ids[tri] == 0) & inside & (frames[:, 15] == 0)
    origin = point(centre)
    jx, jy = point(centre + [1.0, 0.0]) - origin, point(centre + [0.0, 1.0]) - origin
    out = r.irradiance[keep, 0].astype(np.float64), origin[keep], jx[keep], jy[keep]
    return (*out, np.nonzero(keep)[0]) if index else out


def lit_part_of_square(s0: np.ndarray, sx: np.ndarray, sy: np.ndarray) -> np.ndarray:
    """The area of the unit square [-1/2, 1/2]^2 where s0 + sx u + sy v >= 0, by shapely's
    polygon intersection with that half-plane (a rectangle of it that holds the square's
    part: from the line's point nearest the square, 2 + twice that distance each way)."""
    square = box(-0.5, -0.5, 0.5, 0.5)
    out = np.empty(len(s0))
    for k, (a, b, c) in enumerate(zip(s0, sx, sy)):
        n = np.array([b, c]) / np.hypot(b, c)
        q0, t = -a * n / np.hypot(b, c), np.array([-n[1], n[0]])
        r = 2 + 2 * np.linalg.norm(q0)
        out[k] = square.intersection(Polygon([q0 + r * t, q0 - r * t, q0 - r * t + r * n,
                                              q0 + r * t + r * n])).area
    return out


def disc_visible(s: np.ndarray, d: float, alpha: float) -> np.ndarray:
    """The visible fraction of a disc sun of angular radius alpha straight overhead, at
    signed distance s (lit side > 0) from below a straight edge at height d: the cap beyond
    the great circle through the edge, at beta = atan(s / d) from the cap's centre, has the
    area 2 [acos(sin b / sin a) - cos a acos(tan b / tan a)] of the cap's 2 pi (1 - cos a)."""
    beta = np.clip(np.arctan2(np.abs(s), d), 0.0, alpha)
    cut = 2 * (np.arccos(np.clip(np.sin(beta) / sin(alpha), -1, 1))
               - cos(alpha) * np.arccos(np.clip(np.tan(beta) / tan(alpha), -1, 1)))
    far = cut / (2 * pi * (1 - cos(alpha)))  # the smaller part, on the far side of the edge
    return np.where(s >= 0, 1 - far, far)


def check_fractions(got: np.ndarray, want: np.ndarray, n: int, extra: float = 0.0) -> None:
    """Each texel within 4.5 sigma + 1/n (+ `extra`, a bound on an estimator's bias) of
    `want`, and their mean within 4.5 sigma / sqrt(count) (+ extra)."""
    sigma = np.sqrt(np.maximum(want * (1 - want), 1.0 / n) / n)
    edge = (want > 0) & (want < 1)
    assert edge.sum() > 100, "the edge crosses too few texels to test"
    worst = np.max(np.abs(got - want)[edge] - 4.5 * sigma[edge] - 1.0 / n - extra)
    assert worst <= 0, f"a texel {worst:.3g} past its bound"
    mean = np.mean((got - want)[edge])
    assert abs(mean) <= 4.5 * np.sqrt(np.mean(sigma[edge] ** 2) / edge.sum()) + extra, mean


@pytest.fixture(scope="module")
def hard_edge(request):
    rt = request.getfixturevalue("rt")
    return bake(rt, edge_scene(0.5, radians(30), 0.0),
                BakeSettings(resolution=256, directions=4, bounces=0, shadow_samples=N))


def test_a_hard_shadow_edge_is_box_filtered_over_the_texel(hard_edge):
    # a hard sun straight down: each texel takes the lit part of its square, as a box filter
    e, origin, jx, jy = floor_texels(hard_edge)
    m = np.array([cos(radians(30)), 0.0, sin(radians(30))])
    want = lit_part_of_square(origin @ m, jx @ m, jy @ m)
    check_fractions(e / SUN, want, N)
    # texels wholly on one side: their four probes agree, so exactly lit or exactly dark
    whole = (want == 0) | (want == 1)
    assert np.allclose(e[whole], SUN * want[whole], rtol=1e-6, atol=0)


@pytest.mark.parametrize("resolution", [16, 24])
def test_a_skylight_smaller_than_a_texel_passes_its_power(rt, resolution):
    # a black unit box under a hard sun straight down, open through a 0.2 m hole in its
    # ceiling (tests/bake/test_lit.py's), atlases so coarse that a floor texel is 0.5 or 0.2 m:
    # the box filter passes the hole's power, so the floor's area-weighted mean E is
    # SUN x 0.04 exactly. Its sampling error is at most sqrt(sum A_i^2 / (4 N)) SUN over the
    # floor's area 1 (f (1 - f) <= 1/4 a texel): 4.5 of it is 88% of the answer at 16 (four
    # texels), 35% at 24. The four corner probes alone agreed against the texel: at 16 each
    # floor texel's corners lie on the walls' edges, where a ray up grazes them, and at the
    # hole's centre (all lit: 25x the power); at 24 on the hole's rim (all dark: none)
    scene = skylight_scene()
    scene.environment = Environment()
    scene.lights = [Light("directional", np.ones(3), SUN, np.zeros(3), np.array([0, -1.0, 0]),
                          angular_diameter=0.0)]
    r = bake(rt, scene, BakeSettings(resolution=resolution, directions=4, bounces=0,
                                     indirect_spacing=1, shadow_samples=N))
    floor = r.atlas.layout.mesh_ids[r.atlas.triangle.ravel()[r.samples.texel]] == 0
    area = (square_areas(r.atlas, r.samples, r.tri_pos)
            * r.atlas.coverage.ravel()[r.samples.texel])[floor]
    assert abs(area.sum() - 1.0) < 1e-4  # the floor, whole
    mean = (r.no_bounce[floor] @ LUMINANCE * area).sum() / SUN
    bound = 4.5 * np.sqrt((area ** 2).sum() / (4 * N))
    assert abs(mean - 0.04) <= bound + 1 / N, (mean, bound)


def test_one_shadow_ray_gives_the_hard_step_of_before(rt):
    # shadow_samples = 1: one ray from the sample point, lit or not (the stepped edge)
    r = bake(rt, edge_scene(0.5, radians(30), 0.0),
             BakeSettings(resolution=64, directions=4, bounces=0, shadow_samples=1))
    e, *_ = floor_texels(r)
    assert np.all((e == 0) | np.isclose(e, SUN, rtol=1e-6, atol=0))


def test_the_report_counts_the_shadow_rays_cast(rt, hard_edge):
    # report.json's rays.direct is what the kernel cast, not what a plan expects. One ray a
    # texel: every floor texel casts one (the sun is straight above it), the blocker's
    # none (the sun is behind its face, toward the floor): the floor's texel count exactly,
    # where counting every texel would add the blocker's
    r = bake(rt, edge_scene(0.5, radians(30), 0.0),
             BakeSettings(resolution=64, directions=4, bounces=0, shadow_samples=1))
    floor = r.atlas.layout.mesh_ids[r.atlas.triangle.ravel()[r.samples.texel]] == 0
    assert 0 < floor.sum() < len(floor)
    assert r.rays["direct"] == floor.sum()
    # N rays a texel near the edge: five probes at every floor texel, and N more at each
    # texel the edge crosses whose square lies inside its triangle (every footprint point on
    # it); at most N + 1 more at any other
    floor = hard_edge.atlas.layout.mesh_ids[
        hard_edge.atlas.triangle.ravel()[hard_edge.samples.texel]] == 0
    e, *_ = floor_texels(hard_edge)
    crossed = ((e > 0) & (e < SUN)).sum()
    low = 5 * floor.sum() + N * crossed
    assert low <= hard_edge.rays["direct"] <= low + (N + 1) * (floor.sum() - len(e))


@pytest.mark.parametrize("shadows,diameter_deg", [("rays", 8.0), ("rays", 0.53), ("map", 8.0)])
def test_a_disc_sun_casts_the_closed_form_penumbra(rt, shadows, diameter_deg):
    # the penumbra behind a straight edge at d is 2 d tan(a) = d tan(diameter) wide (to
    # O(a^2)), and follows the cap-cut profile; 0.53 degrees (the default sun) at d = 1 m is
    # 9 mm wide, under a texel, where the test is the box filter of a ramp.
    # --shadows map filters as the rays do (kernels/direct.cl's map_fraction): N taps over
    # the footprint (moved as the texel's lookup point was, gi.trace.shadow_map) and the disc,
    # each testing the map where its ray crosses the blockers' depth, so the rays' sampling
    # bound holds, plus two biases of the map's own: a tap reads the pixel it falls in, at
    # most 1/sqrt(2) pixel p from its point, which shifts the profile by at most its steepest
    # slope, 2 / (pi R) for the disc of radius R = d tan(a) it is cut from, times that; and
    # its taps spread over a plane disc of radius R, not the cap, O(a^2). Texels whose taps
    # reach past the floor are left out: a tap that sees no surface there has no say (it
    # would let a sun behind a wall in at a scene's silhouette), so the rim reads darker
    d, alpha = 1.0, radians(diameter_deg) / 2
    r = bake(rt, edge_scene(d, radians(30), radians(diameter_deg)),
             BakeSettings(resolution=256, directions=4, bounces=0, shadow_samples=N,
                          shadows=shadows))
    e, origin, jx, jy, texel = floor_texels(r, index=True)
    extra = 0.0
    if shadows == "map":
        tri = r.atlas.triangle.ravel()[r.samples.texel[texel]]
        at = lookup_points(r.shadow_maps, r.tri_pos[tri],
                           r.atlas.bary.reshape(-1, 3)[r.samples.texel[texel]])
        origin = origin + (at - r.samples.position[texel])
        pixel = float(r.shadow_maps.frames[0, 12])
        extra = 2 / (pi * d * tan(alpha)) * pixel / 2 ** 0.5 + alpha ** 2
        rim = d * tan(alpha) + 0.5 * (np.linalg.norm(jx, axis=1) + np.linalg.norm(jy, axis=1)) \
            + pixel
        keep = (np.abs(origin[:, [0, 2]]).max(axis=1) < 1 - rim)
        e, origin, jx, jy = e[keep], origin[keep], jx[keep], jy[keep]
    m = np.array([cos(radians(30)), 0.0, sin(radians(30))])
    k = 16  # the profile averaged over each texel's square, k x k points
    u = (np.arange(k) + 0.5) / k - 0.5
    s = (origin @ m)[:, None, None] + (jx @ m)[:, None, None] * u[None, :, None] + \
        (jy @ m)[:, None, None] * u[None, None, :]
    want = disc_visible(s, d, alpha).mean(axis=(1, 2))
    check_fractions(e / SUN, want, N, extra)
    # outside the penumbra by more than a texel (and, for the map, a pixel) exactly lit or
    # dark: the rays' probes agree, the map's taps all fall on one side
    reach = np.abs(origin @ m) - np.hypot(jx @ m, jy @ m)
    far = reach > d * tan(alpha) * 1.001 + (pixel if shadows == "map" else 0.0)
    assert far.sum() > 1000
    assert np.allclose(e[far], SUN * (origin @ m > 0)[far], rtol=1e-6, atol=0)


def test_an_unblocked_disc_sun_gives_i_cos_theta_exactly(rt):
    # a 10 degree sun at 40 degrees elevation over an open plane: nothing to block it, so the
    # probes agree and E = I cos(theta) at the sample point, as a hard sun's
    floor_p, floor_f, floor_n = quad([[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1.0]],
                                     [0, 1, 0])
    el = radians(40)
    travel = -np.array([cos(el), sin(el), 0.0])
    scene = Scene("open", [Mesh("floor", floor_p, floor_f, floor_n, 0)],
                  [Material("black", np.zeros(3), np.zeros(3))],
                  [Light("directional", np.ones(3), SUN, np.zeros(3), travel,
                         angular_diameter=radians(10))])
    r = bake(rt, scene, BakeSettings(resolution=32, directions=4, bounces=0))
    assert np.allclose(r.irradiance[:, 0], SUN * sin(el), rtol=2e-6, atol=0)


def test_triangle_frames_map_the_atlas_onto_the_surface():
    rng = np.random.default_rng(3)
    uv = rng.uniform(0, 64, (50, 3, 2))
    pos = rng.normal(size=(50, 3, 3))
    rows = triangle_frames(uv, pos).astype(np.float64)
    for k in range(3):  # each corner's UV maps to that corner, by the row's own arithmetic
        d = uv[:, k] - rows[:, 0:2]
        l1 = rows[:, 2] * d[:, 0] + rows[:, 3] * d[:, 1]
        l2 = rows[:, 4] * d[:, 0] + rows[:, 5] * d[:, 1]
        p = rows[:, 6:9] + l1[:, None] * rows[:, 9:12] + l2[:, None] * rows[:, 12:15]
        assert np.allclose(p, pos[:, k], atol=1e-4)
    flat = triangle_frames(np.array([[[0, 0], [1, 1], [2, 2.0]]]), pos[:1])
    assert flat[0, 15] == 1 and np.all(flat[0, 2:6] == 0)
    assert np.array_equal(texel_centres(np.array([0, 5, 7]), 4), [[0.5, 0.5], [1.5, 1.5],
                                                                  [3.5, 1.5]])


def test_the_visible_fraction_oracle_against_monte_carlo():
    # the cap-cut closed form against directions drawn uniformly in the cap (float64)
    rng = np.random.default_rng(5)
    alpha, d = radians(6), 1.0
    u, phi = rng.random(400_000), rng.random(400_000) * 2 * pi
    ct = 1 - u * (1 - cos(alpha))
    st = np.sqrt(1 - ct * ct)
    w = np.stack([st * np.cos(phi), ct, st * np.sin(phi)], axis=1)  # about +y, the zenith
    for s in (-0.08, -0.03, 0.0, 0.02, 0.05, 0.2):
        # the blocker at height d covers x < 0: a ray from (s, 0, 0) hits it where s + d wx/wy < 0
        mc = np.mean(s + d * w[:, 0] / w[:, 1] >= 0)
        assert abs(mc - disc_visible(np.array([s]), d, alpha)[0]) < 4.5 * 0.5 / np.sqrt(len(u))
