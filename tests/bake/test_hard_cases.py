"""Hard cases that must stay numerically stable (issue 10; docs/hard-cases.md lists them).
Cases already covered elsewhere are named in that page; these are the rest."""

from math import pi

import numpy as np

from gi.bake import BakeSettings, bake
from gi.bake.plan import make_plan
from gi.envmap.layout import Layout, directions, solid_angles
from gi.scene.builtin import load_builtin
from gi.scene.model import Environment, Light, Material, Mesh, Scene
from gi.sh.basis import basis_f64, eval_basis
from gi.sh.irradiance import irradiance, irradiance_f64
from gi.sh.project import project, project_f64
from gi.sh.window import window_weights


def test_all_zero_environment(rt):
    layout = Layout("paraboloid", 64)
    c = project(rt, np.zeros((layout.texel_count, 3), np.float32), layout, 8)
    assert np.all(c == 0)
    w, name = window_weights("auto", 8, c)
    assert name == "auto: none" and np.all(np.isfinite(w))
    assert np.all(irradiance(rt, c, 8, np.eye(3)) == 0)


def test_axis_grazing_and_rim_normals(rt):
    # normals exactly on the axes, on the paraboloid rim (z = 0) and nearly so
    rim = np.stack([np.cos(np.linspace(0, 2 * pi, 64)), np.sin(np.linspace(0, 2 * pi, 64)),
                    np.zeros(64)], 1)
    normals = np.concatenate([np.eye(3), -np.eye(3), rim, rim + [0, 0, 1e-7], rim - [0, 0, 1e-7]])
    c = np.random.default_rng(1).normal(size=(81, 3))
    got = irradiance(rt, c, 8, normals)
    # float32 sum of 81 terms each below sqrt(17/4pi) |c_k| |Ahat_l|: 1e-5 of sum |c| |Ahat|
    assert np.all(np.isfinite(got))
    assert np.abs(got - irradiance_f64(c, 8, normals)).max() < 1e-5 * np.abs(c).sum() * pi
    y = eval_basis(rt, normals, 8)
    assert np.abs(y - basis_f64(normals, 8)).max() < 1e-5


def test_two_by_1024_squared_reduction(rt):
    layout = Layout("paraboloid", 1024)
    rng = np.random.default_rng(3)
    texels = rng.random((layout.texel_count, 3)).astype(np.float32)
    got = project(rt, texels, layout, 2, "onthefly")
    ref = project_f64(texels, layout, 2)
    scale = np.abs(basis_f64(directions(layout), 2)).T @ (
        texels.astype(float) * solid_angles(layout)[:, None])
    assert np.all(np.abs(got - ref) <= 1e-5 * scale)


def _box(lo, hi, inward: bool, material: int, name: str) -> Mesh:
    from gi.scene.builtin import _box_quads, _flat_mesh

    centre = (np.asarray(lo) + np.asarray(hi)) / 2
    quads = _box_quads(lo, hi)
    return _flat_mesh(name, quads, material, facing=centre if inward else None,
                      outward_from=None if inward else centre)


def test_light_inside_a_closed_box_does_not_escape(rt):
    grey = Material("grey", np.full(3, 0.5), np.zeros(3))
    floor = Mesh("floor", np.array([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3.0]]),
                 np.array([[0, 2, 1], [0, 3, 2]]), np.tile([0, 1.0, 0], (4, 1)), 0)
    # a closed box above the floor, its walls seen from outside and inside (two meshes). It
    # floats: a floor running under a wall would leak through the texels that straddle the
    # wall, which is the leak guard's case (docs/hard-cases.md), not the tracer's
    outer = _box((-0.5, 0.2, -0.5), (0.5, 1.2, 0.5), False, 0, "box outside")
    inner = _box((-0.5, 0.2, -0.5), (0.5, 1.2, 0.5), True, 0, "box inside")
    lamp = Light("point", np.ones(3), 100.0, np.array([0.0, 0.7, 0.0]), np.array([0, -1.0, 0]))
    scene = Scene("boxed", [floor, outer, inner], [grey], [lamp])
    r = bake(rt, scene, BakeSettings(resolution=128, directions=64, bounces=3))
    tri = r.atlas.triangle.ravel()[r.samples.texel]
    mesh = r.atlas.layout.mesh_ids[tri]
    outside = mesh != 2
    assert np.all(r.irradiance[outside] == 0)  # not a photon through the walls
    assert np.all(np.isfinite(r.irradiance)) and r.irradiance[mesh == 2].max() > 0


def test_texels_on_a_shadow_edge(rt):
    # a sun straight down and a blocker whose edge runs through texel centres: a texel the edge
    # crosses takes a fraction of the light (tests/bake/test_soft_shadows.py says which),
    # never NaN, below 0 or above I; one ray a texel (shadow_samples = 1, a hard sun) leaves
    # each wholly lit or wholly shadowed, by the side its sample point is on
    grey = Material("grey", np.full(3, 0.5), np.zeros(3))
    plane = Mesh("plane", np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1.0]]),
                 np.array([[0, 2, 1], [0, 3, 2]]), np.tile([0, 1.0, 0], (4, 1)), 0)
    blocker = Mesh("blocker", np.array([[-2, 0.5, -2], [0, 0.5, -2], [0, 0.5, 2], [-2, 0.5, 2.0]]),
                   np.array([[0, 1, 2], [0, 2, 3]]), np.tile([0, -1.0, 0], (4, 1)), 0)
    for shadow_samples, diameter in ((32, np.radians(0.53)), (1, 0.0)):
        sun = Light("directional", np.ones(3), 2.0, np.zeros(3), np.array([0, -1.0, 0]),
                    angular_diameter=diameter)
        r = bake(rt, Scene("edge", [plane, blocker], [grey], [sun]),
                 BakeSettings(resolution=64, directions=8, bounces=0,
                              shadow_samples=shadow_samples))
        tri = r.atlas.triangle.ravel()[r.samples.texel]
        on_plane = r.atlas.layout.mesh_ids[tri] == 0
        e = r.irradiance[on_plane, 0]
        assert np.all(np.isfinite(e)) and np.all((e >= 0) & (e <= 2.0 * (1 + 1e-6)))
        x = r.samples.position[on_plane, 0]
        # past a texel's diagonal (its side: the plane's 4 m^2 over its texels) and the
        # penumbra (0.5 m x tan of the disc's radius), wholly lit or dark
        far = 1e-3 + (np.sqrt(2 * 4.0 / on_plane.sum()) + 0.5 * np.tan(diameter / 2)
                      if shadow_samples > 1 else 0.0)
        assert np.all(e[x < -far] == 0) and np.all(np.abs(e[x > far] - 2.0) < 1e-5)
        if shadow_samples == 1:
            assert np.all((np.abs(e - 2.0) < 1e-5) | (e == 0))


def test_coplanar_overlapping_faces_and_t_junctions(rt):
    grey = Material("grey", np.full(3, 0.7), np.zeros(3))
    up = np.tile([0, 1.0, 0], (4, 1))
    a = Mesh("a", np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1.0]]),
             np.array([[0, 2, 1], [0, 3, 2]]), up, 0)
    b = Mesh("b", np.array([[0, 0, -1], [2, 0, -1], [2, 0, 1], [0, 0, 1.0]]),  # overlaps a
             np.array([[0, 2, 1], [0, 3, 2]]), up, 0)
    # a T-junction: c's edge ends in the middle of d's edge
    c = Mesh("c", np.array([[-1, 0, 1], [0, 0, 1], [0, 0, 2], [-1, 0, 2.0]]),
             np.array([[0, 2, 1], [0, 3, 2]]), up, 0)
    sky = Environment("gradient", zenith=np.ones(3), horizon=np.ones(3))
    scene = Scene("coplanar", [a, b, c], [grey], environment=sky)
    settings = BakeSettings(resolution=96, directions=32, bounces=2)
    # traced, not the planner's SH shortcut for an unoccluded sky: the point is that no gather
    # ray from one face hits its coplanar twin
    r = bake(rt, scene, settings, plan=make_plan(scene, settings, all_effects=True))
    assert r.plan.environment == "sampled" and r.rays["gather"] > 0
    assert np.all(np.isfinite(r.irradiance))
    # flat ground under a sky: E = pi L; each cosine-sampled ray that sees the sky adds
    # exactly pi L / N, so one ray caught by a twin face would take 1/32 off
    assert np.abs(r.irradiance / pi - 1).max() < 1e-4


def test_albedo_099_in_a_closed_room_converges(rt):
    rho = 0.99
    r = bake(rt, load_builtin(f"builtin:sphere-interior?albedo={rho}&emission=1&subdivisions=2"),
             BakeSettings(resolution=48, directions=32, bounces="auto", light_samples=32))
    assert r.converged and np.all(np.isfinite(r.irradiance))
    # L = Le / (1 - rho) = 100: the geometric tail after the stopping bounce is exact for a
    # sphere; what is left is the area-light noise, amplified by 1/(1 - rho) in the mean
    assert abs(r.radiance.mean() / (1 / (1 - rho)) - 1) < 0.02


def test_a_million_triangles_trace(rt):
    import trimesh

    from gi.trace.bvh import build_bvh, trace

    ico = trimesh.creation.icosphere(subdivisions=8)  # 1.3 M triangles
    tris = np.asarray(ico.vertices)[np.asarray(ico.faces)]
    bvh = build_bvh(rt, tris)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    h = trace(rt, bvh, np.zeros_like(d), d)
    # from the centre every ray hits the unit sphere's inside at t within its faceting
    assert np.all(h.triangle >= 0)
    cos_half = np.cos(np.radians(0.2))  # subdivision 8 facets span ~0.1 degree
    assert np.all((h.t > cos_half - 1e-3) & (h.t <= 1.0 + 1e-5))


def test_hdr_sun_in_a_bake(rt):
    # a plane-sky with a 1e6 x sky sun disc in its environment map: no NaN, energy finite
    import os
    import tempfile

    from gi.core.fileio import write_exr
    from gi.envmap.layout import texels_to_image
    from gi.envmap.load import sky

    layout = Layout("equirect", 64)
    env = sky(layout, sun_radiance=1e6, sun_cos_radius=0.999)
    path = os.path.join(tempfile.mkdtemp(), "sun.exr")
    write_exr(path, texels_to_image(env.texels, layout))
    scene = load_builtin("builtin:plane-sky?light=sky")
    scene.environment = Environment("map", map_path=path)
    settings = BakeSettings(resolution=48, directions=64, bounces=0)
    # through the traced gather (the planner would integrate an unoccluded map through SH)
    r = bake(rt, scene, settings, plan=make_plan(scene, settings, all_effects=True))
    assert r.plan.environment == "sampled" and r.rays["gather"] > 0
    assert np.all(np.isfinite(r.irradiance)) and np.all(r.irradiance >= 0)
    assert np.all(np.isfinite(r.std_error))
