"""An independent ground truth: Mitsuba 3's path tracer measures irradiance at points of a gi
scene (benchmark extra: `pip install mitsuba`; the `scalar_rgb` variant needs nothing else).

The gi scene goes over as it is baked: the static meshes (one-sided diffuse, `twosided` where
the material is double-sided; gi's back faces are black as Mitsuba's are), area emitters of
radiance Le on the front side, directional and point lights, and the environment as an equirect
`envmap` (constant, gradient or map, through gi's own radiance function so both see the same
sky), lights without area added in closed form (delta_lights). Each point gets an
`irradiancemeter` on a small square facing the surface normal, a
tenth of a millimetre above it, with a `null` BSDF so that it shadows nothing. The path tracer
runs unbiased (no depth limit, `max_depth` -1; Russian roulette only) in independent batches:
their spread gives the reference's own standard error.

Batches, not one long render: a meter sums all of a render's samples into one float32 pixel,
which reads low once the sum is long. Measured on builtin:cornell's two front floor points
(Mitsuba 3.9.1 scalar_rgb, irradiance, luminance), against 64 renders of 2^18 samples averaged
in float64 (0.051703 +- 0.00003, 0.4979 +- 0.0010): two renders of 2^24 read 0.4% and 2.9% low
(5 and 8 standard errors); 32 renders of 2^19, bench_accuracy.py's batch, read 0.0% and +0.1%
(0 and 0.4 standard errors): clear of it.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gi.envmap.environment import environment_radiance
from gi.output.sample import closest_barycentric
from gi.scene.model import Scene

LIFT = 1e-4  # metres between the surface and its meter


@dataclass
class Meter:
    """A measuring point on a surface: where, which way it faces, how big its square is."""

    label: str
    position: np.ndarray  # (3,) on the surface
    normal: np.ndarray  # (3,) unit, the surface's front
    half_size: float  # metres, half the square's side


def on_surface(scene: Scene, label: str, point, half_size: float = 2e-3) -> Meter:
    """The meter at the surface point of the static meshes nearest to `point`."""
    tris, normals = [], []
    for m in scene.static_meshes:
        p = m.positions[m.faces]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        flip = np.einsum("ij,ij->i", n, m.normals[m.faces].sum(axis=1)) < 0
        n[flip] *= -1  # the front is where the shading normals point
        tris.append(p)
        normals.append(n)
    tris, normals = np.concatenate(tris), np.concatenate(normals)
    q = np.asarray(point, float)
    w = closest_barycentric(np.repeat(q[None], len(tris), axis=0), tris)
    foot = np.einsum("nk,nkc->nc", w, tris)
    best = int(np.argmin(np.linalg.norm(foot - q, axis=1)))
    return Meter(label, foot[best], normals[best], half_size)


def _write_ply(path: Path, positions: np.ndarray, faces: np.ndarray,
               normals: np.ndarray) -> None:
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(positions)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    verts = np.concatenate([positions, normals], axis=1).astype("<f4")
    tri = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    tri["n"], tri["i"] = 3, faces
    path.write_bytes(head.encode() + verts.tobytes() + tri.tobytes())


def _rgb(v) -> dict:
    return {"type": "rgb", "value": [float(c) for c in v]}


def _envmap(scene: Scene, height: int = 512) -> np.ndarray:
    """The environment as Mitsuba's equirect: row 0 is +Y, u = atan2(x, -z) / 2 pi."""
    v, u = np.meshgrid((np.arange(height) + 0.5) / height,
                       (np.arange(2 * height) + 0.5) / (2 * height), indexing="ij")
    theta, phi = v * np.pi, u * 2 * np.pi
    d = np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)],
                 axis=-1)
    return environment_radiance(scene.environment, d.reshape(-1, 3)).reshape(
        height, 2 * height, 3)


def scene_dict(scene: Scene, meters: list[Meter], spp: int, seed: int, folder: Path) -> dict:
    """Mitsuba's scene description of `scene`, with one irradiance meter per point."""
    import mitsuba as mi

    d: dict = {"type": "scene", "integrator": {"type": "path", "max_depth": -1}}
    for k, m in enumerate(scene.static_meshes):
        mat = scene.materials[m.material]
        ply = folder / f"mesh{k}.ply"
        _write_ply(ply, m.positions, m.faces, m.normals)
        bsdf = {"type": "diffuse", "reflectance": _rgb(mat.albedo)}
        if mat.albedo_texture is not None or mat.emission_texture is not None:
            raise SystemExit(f"{scene.name}: textured materials are not exported to Mitsuba")
        if mat.double_sided:
            bsdf = {"type": "twosided", "bsdf": bsdf}
        shape = {"type": "ply", "filename": str(ply), "bsdf": bsdf, "face_normals": False}
        if mat.emits:
            shape["emitter"] = {"type": "area", "radiance": _rgb(mat.emission)}
        d[f"mesh{k}"] = shape
    for k, light in enumerate(scene.lights):
        power = light.color * light.intensity
        if light.kind == "directional":
            d[f"light{k}"] = {"type": "directional", "direction": light.direction.tolist(),
                              "irradiance": _rgb(power)}
        elif light.kind == "point":
            d[f"light{k}"] = {"type": "point", "position": light.position.tolist(),
                              "intensity": _rgb(power)}
        else:
            raise SystemExit(f"{scene.name}: a {light.kind} light is not exported to Mitsuba")
    if not scene.environment.is_black:
        d["environment"] = {"type": "envmap", "bitmap": mi.Bitmap(_envmap(scene)
                                                                  .astype(np.float32))}
    for k, meter in enumerate(meters):
        origin = meter.position + LIFT * meter.normal
        up = [0, 1, 0] if abs(meter.normal[1]) < 0.9 else [1, 0, 0]
        to_world = (mi.ScalarTransform4f().look_at(origin=origin.tolist(),
                                                   target=(origin + meter.normal).tolist(),
                                                   up=up)
                    @ mi.ScalarTransform4f().scale([meter.half_size, meter.half_size, 1]))
        d[f"meter{k}"] = {
            "type": "rectangle", "to_world": to_world, "bsdf": {"type": "null"},
            f"sensor{k}": {"type": "irradiancemeter",
                       "film": {"type": "hdrfilm", "width": 1, "height": 1,
                                "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                       "sampler": {"type": "independent", "sample_count": spp,
                                   "seed": seed * 1009 + k}},  # unique: not merged
        }
    return d


def irradiance(scene: Scene, meters: list[Meter], spp: int = 1 << 18,
               batches: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) irradiance at each meter and (n, 3) its standard error, from `batches`
    independent renders of `spp` samples each."""
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for b in range(batches):
            ms = mi.load_dict(scene_dict(scene, meters, spp, seed=1 + b, folder=Path(tmp)))
            # the scene lists its sensors in no promised order: find each by its name
            sensors = {s.id(): s for s in ms.sensors()}
            runs.append([np.array(mi.render(ms, sensor=sensors[f"sensor{k}"],
                                            seed=(1 + b) * 1009 + k)).reshape(-1)[:3]
                         for k in range(len(meters))])
    runs = np.array(runs, float)  # (batches, n, 3)
    return (runs.mean(axis=0) + delta_lights(scene, meters),
            runs.std(axis=0, ddof=1) / np.sqrt(batches))


def delta_lights(scene: Scene, meters: list[Meter]) -> np.ndarray:
    """(n, 3) the direct irradiance of the directional and point lights at each meter.

    An irradiance meter's paths start on the meter and only find what they hit: a light with
    no area is never hit, so its direct light is missing from the render (the light it sends
    off other surfaces is in it). It is added here in closed form, E = I cos / d^2 (or I cos
    for a directional light), with the shadow ray Mitsuba traces in the scene without the
    meters."""
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    out = np.zeros((len(meters), 3))
    if not any(light.kind in ("directional", "point") for light in scene.lights):
        return out
    with tempfile.TemporaryDirectory() as tmp:
        d = scene_dict(scene, [], 1, 0, Path(tmp))
        d.pop("environment", None)
        for key in [k for k in d if k.startswith("light")]:
            d.pop(key)
        blockers = mi.load_dict(d)
        for k, m in enumerate(meters):
            origin = m.position + LIFT * m.normal
            for light in scene.lights:
                if light.kind == "directional":
                    w, dist, falloff = -light.direction, np.inf, 1.0
                elif light.kind == "point":
                    w = light.position - origin
                    dist = float(np.linalg.norm(w))
                    w, falloff = w / dist, 1.0 / dist**2
                else:
                    continue
                cos = float(w @ m.normal)
                if cos <= 0:
                    continue
                ray = mi.Ray3f(mi.ScalarPoint3f(*origin), mi.ScalarVector3f(*w))
                ray.maxt = float(dist * (1 - 1e-6)) if np.isfinite(dist) else 1e30
                if not blockers.ray_test(ray):
                    out[k] += light.color * light.intensity * cos * falloff
    return out

