"""Cut-outs (gi.trace.cutout, kernels/cutout.cl): alphaMode MASK and BLEND let light through
their holes in every ray a bake casts. Oracles: the grille's own texture, looked up by hand at
each floor texel's vertical line (MASK), and the binomial law of independent rays (BLEND)."""

import base64
import io

import numpy as np
from PIL import Image

from gi.bake import BakeSettings, bake
from gi.bake.cache import StageCache
from gi.scene.io import load_scene_file

from gltf_builder import GltfBuilder, quad

SUN = 1000.0  # lux, straight down
SIDE = 4.0  # the floor and the grille above it, metres
REPEAT = 5  # the grille's checker texture repeats 5 times across it
CHECKER = np.array([[0, 255], [255, 0]], np.uint8)  # alpha: holes on one diagonal


def _grille_scene(path, alpha_material: dict, texture: bool) -> None:
    g = GltfBuilder()
    if texture:
        rgba = np.zeros((2, 2, 4), np.uint8)
        rgba[..., 3] = CHECKER
        out = io.BytesIO()
        Image.fromarray(rgba, "RGBA").save(out, format="PNG")
        g.tree["images"] = [{"uri": "data:image/png;base64,"
                             + base64.b64encode(out.getvalue()).decode()}]
        g.tree["samplers"] = [{"magFilter": 9728, "minFilter": 9728}]
        g.tree["textures"] = [{"source": 0, "sampler": 0}]
        alpha_material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    floor = g.material(name="floor", pbrMetallicRoughness={"baseColorFactor": [0.5] * 3 + [1]})
    # black, so that nothing bounces between the grille and the floor: the floor's E is the
    # sun's through the holes alone
    grille = g.material(name="grille", **alpha_material)
    pos, faces, normals, uv = quad(SIDE)
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=floor)]))
    # facing down, its front to the floor: the leak guard counts a surface seen from behind
    # (two-sided or not) as a sign of being inside geometry
    above = [[p[0], 1.0, p[2]] for p in pos]
    down = [f[::-1] for f in faces]
    g.node(name="grille", mesh=g.mesh([g.primitive(above, down, [[0, -1, 0]] * 4,
                                                   (np.asarray(uv) * REPEAT).tolist(),
                                                   material=grille)]))
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "directional", "intensity": SUN}]}}
    c = np.cos(np.pi / 4)  # -Z turned to -Y: a rotation of -90 degrees about X
    g.node(name="sun", rotation=[-c, 0, 0, c], extensions={"KHR_lights_punctual": {"light": 0}})
    path.write_text(g.gltf())


def _floor(rt, path):
    # one shadow ray from each texel's sample point (shadow_samples=1): the oracles are the
    # texture and the alpha there (tests/bake/test_soft_shadows.py holds the texel's filter)
    r = bake(rt, load_scene_file(path), BakeSettings(resolution=64, directions=16, bounces=1,
                                                     shadow_samples=1))
    on_floor = r.samples.position[:, 1] < 0.5
    return r.irradiance[on_floor][:, 0], r.samples.position[on_floor]


def test_a_masked_grille_lets_the_sun_through_its_holes_only(rt, tmp_path):
    path = tmp_path / "mask.gltf"
    _grille_scene(path, {"alphaMode": "MASK", "alphaCutoff": 0.5, "pbrMetallicRoughness": {
        "baseColorFactor": [0, 0, 0, 1]}}, texture=True)
    e, pos = _floor(rt, path)
    # the grille's texture coordinates at each floor texel's vertical line (quad(): u runs
    # with x, v with z, over [0, REPEAT]), looked up nearest with wrap-around
    u = (pos[:, 0] + SIDE / 2) / SIDE * REPEAT
    v = (pos[:, 2] + SIDE / 2) / SIDE * REPEAT
    fu, fv = u - np.floor(u), v - np.floor(v)
    hole = CHECKER[(fv * 2).astype(int), (fu * 2).astype(int)] < 128
    # ties on a texel's border (float32 positions, 1e-4 of a texel) go either way
    clear = (np.minimum(np.abs(fu * 2 - np.round(fu * 2)), np.abs(fv * 2 - np.round(fv * 2)))
             > 1e-4)
    np.testing.assert_allclose(e[clear], np.where(hole, SUN, 0.0)[clear], rtol=1e-5, atol=1e-3)
    assert 0.4 < hole.mean() < 0.6  # the checker's half


def test_a_blended_grille_lets_one_minus_alpha_through(rt, tmp_path):
    alpha = 0.3
    path = tmp_path / "blend.gltf"
    _grille_scene(path, {"alphaMode": "BLEND", "pbrMetallicRoughness": {
        "baseColorFactor": [0, 0, 0, alpha]}}, texture=False)
    e, _ = _floor(rt, path)
    through = e / SUN
    # each texel's one shadow ray passes or not: E is 0 or the sun's
    assert np.all(np.isclose(through, 0, atol=1e-5) | np.isclose(through, 1, rtol=1e-5))
    # independent rays (a hash of each): the share through is binomial, 1 - alpha on average
    sigma = np.sqrt(alpha * (1 - alpha) / len(through))
    assert abs(through.mean() - (1 - alpha)) < 5 * sigma


def test_an_opaque_grille_stays_solid(rt, tmp_path):
    path = tmp_path / "opaque.gltf"
    _grille_scene(path, {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}},
                  texture=True)
    e, _ = _floor(rt, path)
    assert np.all(e < 1e-3 * SUN)


def test_a_changed_cut_out_is_traced_again(rt, tmp_path):
    # the stage cache's record and survey keys hash the cut-outs (gi.bake.cache): a grille
    # made opaque, the same geometry, must not reuse the rays that went through its holes
    cache = StageCache(tmp_path / "cache")
    settings = BakeSettings(resolution=32, directions=16, bounces=1, shadow_samples=1)
    reused = []
    for name, material in (("mask", {"alphaMode": "MASK", "alphaCutoff": 0.5}), ("opaque", {}),
                           ("again", {})):
        path = tmp_path / f"{name}.gltf"
        _grille_scene(path, {**material, "pbrMetallicRoughness": {
            "baseColorFactor": [0, 0, 0, 1]}}, texture=True)
        reused.append(bake(rt, load_scene_file(path), settings, cache=cache).reused)
    assert "record" not in reused[1] and "survey" not in reused[1], reused
    assert "record" in reused[2] and "survey" in reused[2], reused  # unchanged: reused
