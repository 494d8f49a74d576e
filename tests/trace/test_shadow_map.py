"""--shadows map (paper §6.2) against ray-traced shadows: where they differ and why.

The map stores one depth per pixel of size s (in the light's image plane). A texel's lookup can
only go wrong where its (2 pcf + 1)^2 taps straddle a caster's silhouette (aliasing), where the
caster lies within the bias of the receiver (peter-panning), or where the bias is too small for
the receiver to pass its own depth test (acne). The bounds below are those three statements.
"""

from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from gi.bake import BakeSettings, bake
from gi.trace.shadow_map import INSET_PIXELS
from gi.core.errors import GiError
from gi.scene.builtin import _box_quads, _flat_mesh, _grid, load_builtin
from gi.scene.model import Light, Material, Scene
from gi.trace.ortho import bounding_sphere, tangent_frame

SUN = np.array([0.3, -1.0, 0.2]) / np.linalg.norm([0.3, -1.0, 0.2])
# one shadow ray a texel: the map looks each texel up at one point (its PCF), and the rays
# it is held to are one shadow ray from that point too (with more, both filter the texel's
# footprint and the sun's disc: below, and tests/bake/test_soft_shadows.py)
BASE = dict(resolution=256, directions=4, bounces=0, shadow_samples=1)


def scene(*casters):
    floor = _flat_mesh("floor", _grid([-2, 0, -2], [4, 0, 0], [0, 0, 4], 1, 1), 0,
                       facing=[0, 1, 0])
    return Scene("shadow", [floor, *casters], [Material("white", np.full(3, 0.5), np.zeros(3))],
                 [Light("directional", np.ones(3), 1.0, np.zeros(3), SUN, "sun")])


def floating_square():
    return _flat_mesh("square", [np.array([[-.5, 1, -.5], [.5, 1, -.5], [.5, 1, .5],
                                           [-.5, 1, .5]])], 0, facing=[0, 2, 0])


def standing_box():
    return _flat_mesh("box", _box_quads([1, 0, 1], [1.6, 0.6, 1.6]), 0,
                      outward_from=[1.3, 0.3, 1.3])


def pixel_size(result, res):
    from gi.atlas.raster import triangle_arrays

    tri, _, _ = triangle_arrays(result.scene, result.atlas.layout)
    return 2 * bounding_sphere(tri)[1] / res


def project(points):
    t, b = tangent_frame(SUN)
    return np.c_[points @ t, points @ b]


def test_difference_shrinks_with_resolution_and_stays_on_the_silhouette(rt):
    sc = scene(floating_square())
    rays = bake(rt, sc, BakeSettings(**BASE))
    on_floor = np.abs(rays.samples.position[:, 1]) < 1e-6
    square = rays.scene.meshes[1].positions
    outline = Polygon(project(square)).exterior
    means = []
    for res in (128, 256, 512, 1024, 2048):
        m = bake(rt, sc, BakeSettings(**BASE, shadows="map", shadow_map_resolution=res))
        diff = np.abs(m.no_bounce[:, 0] - rays.no_bounce[:, 0])
        means.append(diff.mean())
        # aliasing: a tap reads the caster only if its pixel centre (within (pcf + 1/2) s on
        # each axis, so (pcf + 1/2) sqrt 2 s) is on the far side of the silhouette, seen from
        # the lookup point, which lies within INSET_PIXELS s of the sample (lookup_points)
        reach = ((1 + 0.5) * np.sqrt(2) + INSET_PIXELS) * pixel_size(m, res)
        p2 = project(m.samples.position[on_floor & (diff > 1e-3)])
        far = [outline.distance(Point(p)) for p in p2]
        assert max(far, default=0) <= reach, (res, max(far), reach)
    assert all(b < a for a, b in zip(means, means[1:])), means
    assert means[-1] < means[0] / 4  # ~1/res: 16x the resolution, a 16th of the band


def test_bias_trades_acne_for_peter_panning(rt):
    sc = scene(standing_box())
    rays = bake(rt, sc, BakeSettings(**BASE))
    lit = rays.no_bounce[:, 0] > 0.5 * rays.no_bounce[:, 0].max()
    res = 256

    def mapped(bias, pcf=0):
        r = bake(rt, sc, BakeSettings(**BASE, shadows="map", shadow_map_resolution=res,
                                      shadow_bias=bias, shadow_pcf=pcf))
        return r.no_bounce[:, 0], pixel_size(r, res)

    e0, s = mapped(0.0)
    # acne: with no bias a lit surface fails its own depth test at about half its texels
    # (its depth and the map's differ by rounding only)
    acne = lit & (e0 < 0.5 * rays.no_bounce[:, 0].max())
    assert acne.sum() > 0.2 * lit.sum()
    e_small, _ = mapped(0.5)
    assert (lit & (e_small < 0.5 * rays.no_bounce[:, 0].max())).sum() < 0.02 * acne.sum()

    # peter-panning: a large bias lights the floor next to the box's base, but only where
    # the box is within reach of the bias along the light (plus the box's own depth slope
    # over the half pixel between a sample and its pixel centre)
    from gi.trace.bvh import trace

    def panned(e):
        return ~lit & (e > 0.5 * rays.no_bounce[:, 0].max())

    e_big, _ = mapped(8.0)
    assert panned(e_big).sum() > 3 * panned(e_small).sum()
    new = panned(e_big) & ~panned(e_small)  # what the larger bias lit (not edge aliasing)
    p = rays.samples.position[new].astype(np.float64)
    hit = trace(rt, rays.bvh, p + 1e-5 * rays.samples.geo_normal[new],
                np.repeat(-SUN[None], len(p), axis=0).astype(np.float32))
    normals = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    cos = np.abs(normals @ SUN)
    slope = np.sqrt(1 - cos ** 2) / cos  # tan of each box face against the image plane
    assert np.all(hit.t <= (8.0 + np.sqrt(0.5) * slope.max()) * s), (hit.t.max() / s)


def test_settings_are_checked(rt):
    for bad in (dict(shadows="stencil"), dict(shadow_map_resolution=4),
                dict(shadow_bias=-1.0), dict(shadow_pcf=20)):
        with pytest.raises(GiError):
            BakeSettings(**bad).check()


def test_point_lights_keep_their_rays_and_no_light_no_map(rt):
    sc = scene(floating_square())
    sc.lights.append(Light("point", np.ones(3), 5.0, np.array([0.0, 2.0, 0.0]),
                           np.array([0.0, -1.0, 0.0]), "lamp"))
    rays = bake(rt, sc, BakeSettings(**BASE))
    m = bake(rt, sc, BakeSettings(**BASE, shadows="map", shadow_map_resolution=2048))
    assert m.shadow_maps.index.tolist() == [0, -1]
    assert m.rays["direct"] == len(m.samples.texel)  # the lamp's rays only
    lamp_only = rays.no_bounce[:, 0] - m.no_bounce[:, 0]  # differences are the sun's edges only
    assert np.mean(np.abs(lamp_only)) < 0.01 * rays.no_bounce[:, 0].mean()


@pytest.mark.parametrize("samples", [1, 64])
def test_the_room_map_converges_to_its_rays(rt, samples):
    # The room's sun enters by a window through walls that meet at corners: texels whose
    # sample point lies on a corner line used to read the other wall's own depth and stay lit
    # at any resolution (the map's error stalled at 0.4 of the mean). Looked up inside their
    # triangle, the map's error falls as its pixels shrink, towards the rays' (0). With more
    # than one sample the map's taps spread over each texel's footprint and the sun's disc as
    # the rays do (kernels/direct.cl's map_fraction), so what is left between them is the
    # map's pixel again: a point lookup against rays that filter the texel read 0.091, 0.092
    # and 0.104 of the mean here (0.088, 0.053, 0.026 filtered)
    base = dict(resolution=96, directions=16, bounces=0, shadow_samples=samples)
    rays = bake(rt, load_builtin("builtin:room"), BakeSettings(**base)).no_bounce[:, 0]
    errors = []
    for res in (256, 1024, 4096):
        m = bake(rt, load_builtin("builtin:room"),
                 BakeSettings(**base, shadows="map", shadow_map_resolution=res))
        errors.append(np.abs(m.no_bounce[:, 0] - rays).mean() / rays.mean())
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < errors[0] / 2, errors


def test_a_sun_behind_the_cornell_box_stays_out_of_the_map(rt):
    """A 50 klx sun grazing down behind the back wall: where the red wall meets it, on the
    scene's silhouette as the sun sees it, one PCF tap of nine fell on an empty map pixel
    and counted as lit (5.5 klx in ~0.5% of the texels); empty pixels now do not count."""
    from gi.scene.file import load_scene

    scene = load_scene("builtin:cornell")
    scene.lights.append(Light("directional", np.ones(3), 50000.0, np.zeros(3),
                              np.array([0.05, -1, -0.05]) / np.linalg.norm([0.05, -1, -0.05])))
    s = BakeSettings(resolution=128, directions=4, bounces=0, light_samples=4)
    rays = bake(rt, scene, s).no_bounce
    mapped = bake(rt, scene, replace(s, shadows="map")).no_bounce
    assert rays.max() < 100  # the Cornell light alone: the sun is kept out
    assert mapped.max() < 100
