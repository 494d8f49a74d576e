"""The leak guard: texels whose sample point is inside a wall are rejected, filled from their
neighbours and never landed on, so no light crosses a wall thinner than a texel."""

import numpy as np

from gi.bake import BakeSettings, bake
from gi.bake.leak_guard import BACKFACE_LIMIT, backface_fraction
from gi.scene.builtin import load_builtin

SETTINGS = dict(resolution=64, directions=256, bounces=2)


def dark_room(r):
    return r.samples.position[:, 0] > 2 + 0.01 + 1e-6  # beyond the 2 cm wall at x = 2


def test_no_light_crosses_a_thin_wall(rt):
    scene = "builtin:two-rooms?wall=0.02&double_sided=1"
    # Without the guard the floor texels whose sample is inside the wall see the lit face
    # of the (double-sided) wall from behind, and dark-room rays landing on the rest of
    # their footprint carry that light over: the scene shows the leak.
    off = bake(rt, load_builtin(scene), BakeSettings(**SETTINGS, leak_guard=False))
    assert off.irradiance[dark_room(off)].max() > 1e-3 * off.irradiance.max()
    on = bake(rt, load_builtin(scene), BakeSettings(**SETTINGS))
    assert on.rejected.any()
    # every rejected texel is one whose sample point is inside the wall
    x = on.samples.position[on.rejected, 0]
    assert np.all(np.abs(x - 2) <= 0.01 + 1e-6)
    # No path leads from the lamp into the dark room: every texel there is exactly 0
    # (a leak through one 1/64 texel would be ~1e-2 of the lit room's E, far above float error).
    assert np.all(on.irradiance[dark_room(on)] == 0)
    # and the lit room keeps its light (rejection only replaces texels inside the wall)
    lit = on.samples.position[:, 0] < 2 - 0.01 - 1e-6
    assert np.allclose(on.irradiance[lit].mean(), off.irradiance[lit].mean(), rtol=0.02)
    assert np.all(np.isfinite(on.irradiance))


def test_open_and_closed_surfaces_are_never_rejected(rt):
    for spec in ("builtin:sphere-interior?subdivisions=2", "builtin:furnace", "builtin:plane-sky"):
        r = bake(rt, load_builtin(spec), BakeSettings(resolution=32, directions=16, bounces=1))
        assert r.rejected is None or not r.rejected.any(), spec
    # a texel inside a closed box sees backs all around; one in front of it sees none
    r = bake(rt, load_builtin("builtin:two-rooms?wall=0.02"), BakeSettings(resolution=32,
                                                                           directions=4))
    from gi.bake.samples import ray_offset

    frac = backface_fraction(rt, r.bvh, r.samples, ray_offset(r.scene, r.samples))
    floor_inside = ((np.abs(r.samples.position[:, 0] - 2) < 0.01 - 1e-6)
                    & (r.samples.position[:, 1] < 1e-6) & (r.samples.geo_normal[:, 1] > 0.5))
    assert floor_inside.any()
    assert np.all(frac[floor_inside] > BACKFACE_LIMIT)
    walls = np.abs(r.samples.position[:, 0] - 1) < 0.9  # the lit room's shell, well inside it
    assert np.all(frac[walls] == 0)
