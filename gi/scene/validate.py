"""The one check of a scene's numbers, where a scene enters (gi.scene.file.load_scene and
gi.bake.pipeline.bake): every value the bake multiplies must be finite and in its physical
range, so nothing non-finite or negative can reach an output.

The rules follow the glTF 2.0 specification and its validator where they overlap: a base colour
is in 0..1 (a diffuse surface cannot reflect more than it receives: with albedo above 1 the
bounces diverge), emission and light intensities are finite and not negative, a spot's cone
angles satisfy 0 <= inner < outer <= pi/2, a sun's disc is at most 20 degrees across, a light
has a direction (a node with zero scale has
none). Magnitudes are capped where float32 sums would overflow.
"""

from __future__ import annotations

import numpy as np

from gi.core.errors import GiError
from gi.core.limits import MAX_COORDINATE, MAX_INTENSITY, MAX_RADIANCE, MAX_TRIANGLES
from gi.scene.model import MAX_ANGULAR_DIAMETER_DEG, Environment, Light, Material, Scene


def check_scene(scene: Scene) -> Scene:
    """`scene` unchanged, or a GiError naming the first value that cannot be baked."""
    if scene.triangle_count > MAX_TRIANGLES:
        raise GiError(f"{scene.triangle_count:,} triangles: gi bakes at most {MAX_TRIANGLES:,}")
    for m in scene.materials:
        _check_material(m)
    for mesh in scene.meshes:
        if not np.isfinite(mesh.positions).all():
            raise GiError(f"mesh {mesh.name!r}: vertex positions must be finite")
        far = float(np.abs(mesh.positions).max(initial=0.0))
        if far > MAX_COORDINATE:
            raise GiError(f"mesh {mesh.name!r}: a vertex lies {far:.3g} m from the origin; "
                          f"gi works within {MAX_COORDINATE:.0e} m (float32)")
    for light in scene.lights:
        _check_light(light)
    _check_environment(scene.environment)
    if scene.camera is not None and not np.isfinite(np.asarray(scene.camera, float)).all():
        raise GiError("the camera's eye and target must be finite")
    if not np.isfinite(np.asarray(scene.probes, float)).all():
        raise GiError("probe positions must be finite")
    return scene


def check_bakeable(scene: Scene) -> None:
    """Refuse a scene that would bake nothing, only black, or values that are not finite."""
    check_scene(scene)
    if not scene.static_meshes:
        raise GiError("the scene has no static meshes to bake (all are dynamic)")
    static_emission = any(scene.materials[m.material].emits for m in scene.static_meshes)
    if not (scene.lights or static_emission or not scene.environment.is_black):
        raise GiError("the scene has no light: no lamps, no emissive surfaces and a black "
                      "environment would bake a black lightmap; add a light or a sky (the "
                      "flags --sun and --sky, or a scene file's [sun] and [environment])")


def _finite_range(value, what: str, lo: float, hi: float) -> None:
    v = np.asarray(value, float)
    if v.size and not np.isfinite(v).all():
        raise GiError(f"{what} must be finite, not {_show(v)}")
    if v.size and (v.min() < lo or v.max() > hi):
        raise GiError(f"{what} {_show(v)} is outside {lo:g}..{hi:g}")


def _show(v: np.ndarray) -> str:
    flat = v.ravel()
    if flat.size <= 4:
        return "[" + ", ".join(f"{x:g}" for x in flat) + "]" if flat.size > 1 else f"{flat[0]:g}"
    bad = flat[~np.isfinite(flat)]
    return f"{bad[0]:g} (a texel)" if bad.size else f"{flat.min():g}..{flat.max():g} (texels)"


def _check_material(m: Material) -> None:
    what = f"material {m.name!r}:"
    if np.asarray(m.albedo).shape != (3,) or np.asarray(m.emission).shape != (3,):
        raise GiError(f"{what} base colour and emission need three components")
    _finite_range(m.albedo, f"{what} base colour (albedo)", 0.0, 1.0)
    _finite_range(m.emission, f"{what} emission (radiance)", 0.0, MAX_RADIANCE)
    _finite_range(np.asarray([m.metallic], float), f"{what} metallic", 0.0, 1.0)
    _finite_range(np.asarray([m.alpha, m.alpha_cutoff], float), f"{what} alpha", 0.0, 1.0)
    if m.albedo_texture is not None:
        _finite_range(m.albedo_texture, f"{what} base colour texture", 0.0, 1.0)
    if m.emission_texture is not None:
        peak = np.asarray(m.emission_texture, float) * np.max(m.emission)
        _finite_range(peak, f"{what} emission texture x factor", 0.0, MAX_RADIANCE)


def _check_light(light: Light) -> None:
    what = f"light {light.name or light.kind!r}:"
    if np.asarray(light.color).shape != (3,):
        raise GiError(f"{what} colour needs three components")
    _finite_range(light.color, f"{what} colour", 0.0, MAX_INTENSITY)
    _finite_range(light.intensity, f"{what} intensity", 0.0, MAX_INTENSITY)
    _finite_range(np.asarray(light.color) * light.intensity, f"{what} colour x intensity",
                  0.0, MAX_INTENSITY)
    if light.kind != "directional":
        _finite_range(light.position, f"{what} position", -MAX_COORDINATE, MAX_COORDINATE)
    d = np.asarray(light.direction, float)
    if light.kind != "point" and not (np.isfinite(d).all() and np.linalg.norm(d) > 1e-12):
        raise GiError(f"{what} it has no direction (a node with zero or non-finite scale?)")
    if light.range is not None:
        _finite_range(light.range, f"{what} range", 1e-30, np.inf)
    if light.kind == "directional":
        _finite_range(light.angular_diameter, f"{what} angular diameter (radians)", 0.0,
                      np.radians(MAX_ANGULAR_DIAMETER_DEG))
    if light.kind == "spot":
        _finite_range([light.inner_cone, light.outer_cone], f"{what} cone angles", 0.0,
                      np.pi / 2)
        if not light.inner_cone < light.outer_cone:
            raise GiError(f"{what} the inner cone angle must be below the outer "
                          f"({light.inner_cone:g} >= {light.outer_cone:g})")


def _check_environment(env: Environment) -> None:
    _finite_range(env.intensity, "environment intensity", 0.0, MAX_RADIANCE)
    for name in ("color", "zenith", "horizon", "ground"):
        _finite_range(np.asarray(getattr(env, name), float) * env.intensity,
                      f"environment {name}", 0.0, MAX_RADIANCE)
    # a map's texels are checked where it is read (gi.envmap.load, environment_params), not
    # read here a second time
