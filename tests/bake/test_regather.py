"""Texels the sparse gather's blend cannot serve, gathered at themselves (gi.bake.regather)."""

import numpy as np

from gi.bake import BakeSettings, bake
from gi.bake.regather import RATIO, Z, disagreeing
from gi.bake.sparse import interpolation
from gi.core.color import LUMINANCE
from gi.scene.builtin import load_builtin


def _strip(width: int):
    """A 1 x `width` strip of texels on one plane (0.1 m apart), blended at spacing 4."""
    texel = np.arange(width)
    pos = np.stack([texel * 0.1, np.zeros(width), np.zeros(width)], axis=1)
    normal = np.tile([0.0, 0.0, 1.0], (width, 1))
    return interpolation((1, width), texel, np.zeros(width, np.int64), pos, normal,
                         np.full(width, 1e9), 4)


def test_a_cell_is_flagged_only_where_its_corners_differ_by_the_ratio_beyond_their_noise():
    it = _strip(9)  # points at x = 0, 4, 8: two cells, three blended texels each
    assert it.points.tolist() == [0, 4, 8]
    grey = np.ones(3) / LUMINANCE.sum()  # luminance 1 a unit
    step = RATIO * 1.5
    # the first cell a step of 1.5 x RATIO, the second 0.9 x RATIO, noise far below both
    part = np.stack([1.0 * grey, step * grey, 0.9 * RATIO * step * grey])
    var = np.full(3, 1e-6)
    assert disagreeing(it, part, var).tolist() == [1, 2, 3]
    # the same step, but within Z of its noise: a dark corner's noise is no step
    gap = step - 1.0
    var_noisy = np.full(3, (gap / Z) ** 2 / 2 * 1.01)
    assert disagreeing(it, part, var_noisy).tolist() == []
    var_clear = np.full(3, (gap / Z) ** 2 / 2 * 0.99)
    assert disagreeing(it, part, var_clear).tolist() == [1, 2, 3]
    # a rejected texel (the leak guard's) stays as the fill makes it
    rejected = np.zeros(9, bool)
    rejected[2] = True
    assert disagreeing(it, part, var, rejected).tolist() == [1, 3]


def test_texels_a_blend_cannot_serve_are_gathered_at_themselves(rt):
    """builtin:room at 512² (the gather's lattice at spacing 4): where a cell's corners
    disagree (the mouth of the gap behind the sofa, among others), the texels' own gathers
    lie nearer an independent bake that gathers every texel than the blend they replace."""
    common = dict(resolution=512, bounces=1)
    sparse = bake(rt, load_builtin("builtin:room"), BakeSettings(directions=128, **common))
    dense = bake(rt, load_builtin("builtin:room"),
                 BakeSettings(indirect_spacing=1, directions=256, seed=5, **common))
    t = sparse.regathered
    it = sparse.interpolation
    assert t is not None and len(t) > 20 and not np.isin(t, it.points).any()
    # the blend, made again from the points' values as the bake shrank them, is the bake's
    # E wherever it did not gather again (the leak guard's rejected texels are filled)
    blend = sparse.lights + it.expand((sparse.irradiance - sparse.lights)[it.points])
    kept = np.ones(len(blend), bool)
    kept[t] = False
    if sparse.rejected is not None:
        kept &= ~sparse.rejected
    assert np.allclose(blend[kept], sparse.irradiance[kept], rtol=1e-4, atol=1e-3)

    def squared_error(e):  # against the dense bake, over the regathered texels
        return float(np.sum(((e[t] - dense.irradiance[t]) @ LUMINANCE) ** 2))

    assert squared_error(sparse.irradiance) < squared_error(blend)
