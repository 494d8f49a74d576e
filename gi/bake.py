"""The GI bake (paper §6), top to bottom:

    scene -> atlas (gi.atlas) -> BVH (gi.trace) -> direct light (gi.direct)
          -> gather record, traced once (gi.gather) -> bounces over the record -> lightmap

A lightmap texel holds the irradiance E it receives (linear RGB); a diffuse surface sends out
Le + rho E / pi. `bounces` counts indirect bounces: 0 is direct light only (the sun, lamps,
area lights and the environment), each more one more gather over the record. `auto` bounces
until the last one added less than `tolerance` of the energy, then adds the geometric tail
that the last two bounces imply (exact for an integrating sphere).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .atlas import Atlas, build_atlases, triangle_arrays
from .atlas_uv import DEFAULT_RESOLUTION, UVSettings
from .dilate import dilate
from .direct import emitters, pack_lights
from .errors import GiError
from .gather import ESTIMATORS, environment_params
from .leak_guard import (BACKFACE_LIMIT, PROBE_RAYS, backface_fraction, fill_rejected,
                         landing_mask)
from .runtime import Runtime, to_device
from .peel import PeelSettings, global_directions, peel_record
from .scene import Scene
from .shadow_map import ShadowMapSettings, shadow_maps
from .trace import build_bvh

SHADOW_METHODS = ("rays", "map")
VISIBILITY_METHODS = ("rays", "peel")
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class BakeSettings:
    texel_density: float | None = None
    resolution: int = DEFAULT_RESOLUTION
    padding: int = 2
    directions: int = 256
    bounces: int | str = 3  # or "auto"
    estimator: str = "cosine"  # or "uniform", the paper's eq. 11
    light_samples: int = 16  # area-light samples per texel
    seed: int = 1
    tolerance: float = 1e-3  # for auto bounces
    max_bounces: int = 1000  # auto: albedo 0.99 needs ~230 to meet 1e-3
    env_lmax: int | None = None  # SH band limit of an unoccluded environment (None: the plan's)
    shadows: str = "rays"  # or "map": directional lights through a depth-buffer shadow map
    shadow_map_resolution: int = 2048
    shadow_bias: float = 0.5  # map pixels
    shadow_pcf: int = 1  # filter radius in map pixels
    visibility: str = "rays"  # or "peel": the gather by depth separation (paper §6.3)
    peel_resolution: int = 256
    peel_layers: int = 64
    leak_guard: bool = True  # reject texels whose sample point is inside geometry
    stitch: bool = True  # make the lightmap agree across smooth UV seams (gi.seams)
    denoise: bool = False  # OIDN's lightmap filter, chart by chart (gi.denoise)

    def check(self) -> "BakeSettings":
        if self.directions < 1:
            raise GiError(f"--directions {self.directions}: at least 1 gather direction")
        if self.directions > 65536:
            raise GiError(f"--directions {self.directions} is absurd: use at most 65536")
        if self.bounces != "auto" and (not isinstance(self.bounces, int) or self.bounces < 0):
            raise GiError(f"--bounces {self.bounces!r}: a whole number >= 0 or auto")
        if self.estimator not in ESTIMATORS:
            raise GiError(f"--estimator {self.estimator!r}: use cosine or uniform")
        if self.light_samples < 0:
            raise GiError("--light-samples must be >= 0")
        if not 0 < self.tolerance < 1:
            raise GiError("--tolerance must be in (0, 1)")
        if self.env_lmax is not None and not 0 <= self.env_lmax <= 8:
            raise GiError(f"--env-lmax {self.env_lmax}: the SH band limit is 0..8")
        if self.shadows not in SHADOW_METHODS:
            raise GiError(f"--shadows {self.shadows!r}: use rays or map")
        self.shadow_map_settings().check()
        if self.visibility not in VISIBILITY_METHODS:
            raise GiError(f"--visibility {self.visibility!r}: use rays or peel")
        self.peel_settings().check()
        self.uv_settings()
        return self

    def peel_settings(self) -> PeelSettings:
        return PeelSettings(self.peel_resolution, self.peel_layers)

    def shadow_map_settings(self) -> ShadowMapSettings:
        return ShadowMapSettings(self.shadow_map_resolution, self.shadow_bias, self.shadow_pcf)

    def uv_settings(self) -> UVSettings:
        return UVSettings(self.texel_density, self.resolution, self.padding).check()


@dataclass
class Samples:
    """The filled texels of the atlas, compacted: what the kernels work on."""

    texel: np.ndarray  # (T,) flat atlas index
    position: np.ndarray  # (T, 3) float32
    normal: np.ndarray  # (T, 3) unit shading normal
    geo_normal: np.ndarray  # (T, 3) the face normal, turned to the shading normal's side
    albedo: np.ndarray  # (T, 3)
    emission: np.ndarray  # (T, 3)
    position_buf: object = None
    normal_buf: object = None
    geo_normal_buf: object = None


def texel_samples(rt: Runtime, atlas: Atlas, pos: np.ndarray) -> Samples:
    """The atlas's filled texels; `pos` (F, 3, 3): the layout's triangle corners."""
    mask = atlas.mask.ravel()
    texel = np.nonzero(mask)[0]
    tri = atlas.triangle.ravel()[texel]
    face = np.cross(pos[tri, 1] - pos[tri, 0], pos[tri, 2] - pos[tri, 0])
    face /= np.maximum(np.linalg.norm(face, axis=1, keepdims=True), 1e-30)
    shade = atlas.normal.reshape(-1, 3)[texel].astype(np.float64)
    # a texel's rays leave on the side its shading normal faces
    face = np.where((np.einsum("ij,ij->i", face, shade) < 0)[:, None], -face, face)
    s = Samples(texel, atlas.position.reshape(-1, 3)[texel].copy(), shade.astype(np.float32),
                face.astype(np.float32), atlas.albedo.reshape(-1, 3)[texel].copy(),
                atlas.emission.reshape(-1, 3)[texel].copy())
    return upload_samples(rt, s)


def upload_samples(rt: Runtime, s: Samples) -> Samples:
    s.position_buf = to_device(rt, s.position)
    s.normal_buf = to_device(rt, s.normal)
    s.geo_normal_buf = to_device(rt, s.geo_normal)
    return s


def subset_samples(rt: Runtime, s: Samples, index: np.ndarray) -> Samples:
    """The samples at `index` (into s), on the device."""
    return upload_samples(rt, Samples(s.texel[index], s.position[index], s.normal[index],
                                      s.geo_normal[index], s.albedo[index], s.emission[index]))


def ray_offset(scene: Scene, samples: Samples) -> float:
    """Self-intersection offset: 1e-5 of the scene's size, and never under 64 float32 ulps of
    the largest coordinate, so 1 mm and 10 km scenes bake alike."""
    extent = float(np.abs(samples.position).max()) if len(samples.position) else 1.0
    return max(1e-5 * scene.size, 64 * np.finfo(np.float32).eps * extent)


def has_light(scene: Scene) -> bool:
    static_emission = any(scene.materials[m.material].emits for m in scene.static_meshes)
    return bool(scene.lights) or static_emission or not scene.environment.is_black


@dataclass
class BakeResult:
    """Everything the bake made; `bvh` and `two_sided` let probes be captured afterwards."""

    scene: Scene
    atlas: Atlas
    samples: Samples
    settings: BakeSettings
    irradiance: np.ndarray  # (T, 3) E at each texel sample
    direct: np.ndarray  # (T, 3) the direct part (bounces = 0)
    std_error: np.ndarray  # (T,) standard error of E's luminance
    bounces_run: int
    converged: bool | None  # auto bounces: whether the tolerance was met
    timings: dict = field(default_factory=dict)
    rays: dict = field(default_factory=dict)
    bvh: object = None
    two_sided: np.ndarray | None = None  # (F,) per layout triangle
    plan: object = None  # the gi.plan.Plan it ran
    reused: list = field(default_factory=list)  # stages taken from the stage cache
    # E = lights + gather: the lights' part (lamps, area lights, an analytic environment) and
    # the variances of each part's mean, which gi.adaptive refines separately
    lights: np.ndarray | None = None  # (T, 3)
    var_lights: np.ndarray | None = None  # (T,)
    var_gather: np.ndarray | None = None  # (T,)
    adaptive: dict | None = None  # what gi.adaptive did, for the report
    shadow_maps: object = None  # gi.shadow_map.ShadowMaps of --shadows map
    peel_overflow: int = 0  # --visibility peel: depth layers dropped (raise --peel-layers)
    rejected: np.ndarray | None = None  # (T,) texels the leak guard rejected (gi.leak_guard)

    def image(self, values: np.ndarray, dilate_rt: Runtime | None = None) -> np.ndarray:
        """(H, W, C) atlas image of per-texel values, gutters dilated when a runtime is given."""
        h, w = self.atlas.layout.height, self.atlas.layout.width
        out = np.zeros((h * w,) + values.shape[1:], np.float32)
        out[self.samples.texel] = values
        out = out.reshape((h, w) + values.shape[1:])
        if dilate_rt is not None:
            img = out if out.ndim == 3 else out[..., None]
            img, _ = dilate(dilate_rt, img, self.atlas.mask, self.settings.padding + 1)
            out = img if out.ndim == 3 else img[..., 0]
        return out

    @property
    def radiance(self) -> np.ndarray:
        """(T, 3) outgoing radiance Le + rho E / pi."""
        return self.samples.emission + self.samples.albedo * self.irradiance / np.pi


def radiosity(rt: Runtime, atlas: Atlas, samples: Samples, e: np.ndarray,
              padding: int, rejected: np.ndarray | None = None) -> np.ndarray:
    """(H*W, 3) B = rho E / pi over the atlas, gutters dilated so bilinear-free lookups of
    rays landing near a chart's edge still find a value; texels the leak guard `rejected`
    take their valid neighbours' B."""
    h, w = atlas.layout.height, atlas.layout.width
    b = np.zeros((h * w, 3), np.float32)
    b[samples.texel] = samples.albedo * e / np.pi
    if rejected is not None:
        b[samples.texel] = fill_rejected(rt, (h, w), atlas.mask, samples.texel,
                                         b[samples.texel], rejected)
    b, _ = dilate(rt, b.reshape(h, w, 3), atlas.mask, padding + 1)
    return b.reshape(-1, 3)


def unoccluded_environment(scene: Scene, plan, normals: np.ndarray) -> np.ndarray | float:
    """E from an environment nothing occludes, without rays (the plan's analytic/sh rules);
    0 when the gather samples the environment instead."""
    from .plan import environment_irradiance

    env = scene.environment
    if plan.environment == "analytic":  # uniform, unoccluded: E = pi L
        return np.pi * np.asarray(env.color, np.float32) * env.intensity
    if plan.environment == "sh":
        return environment_irradiance(env, plan.env_lmax, normals).astype(np.float32)
    return 0.0


def _cached_atlas(rt: Runtime, scene: Scene, settings: BakeSettings, cache, reused: list):
    """The atlas from the stage cache when its key matches, else built (and kept)."""
    from .atlas_uv import AtlasLayout
    from .stage_cache import atlas_key

    key = atlas_key(scene, settings)
    hit = cache.get("atlas", key) if cache else None
    if hit is not None:
        layout = AtlasLayout(int(hit["width"]), int(hit["height"]), hit["mesh_ids"],
                             hit["face_ids"], hit["uv"], hit["chart"], str(hit["method"]))
        atlas = Atlas(layout, hit["triangle"], hit["bary"], hit["position"], hit["normal"],
                      np.zeros_like(hit["position"]), np.zeros_like(hit["position"]),
                      hit["coverage"])
        atlas_materials(scene, atlas)  # albedos are not in the key: always from the scene
        reused.append("atlas")
        return atlas, key
    atlas = build_atlases(rt, scene, settings.uv_settings())[0]
    if cache:
        lay = atlas.layout
        cache.put("atlas", key, dict(
            width=lay.width, height=lay.height, mesh_ids=lay.mesh_ids, face_ids=lay.face_ids,
            uv=lay.uv, chart=lay.chart, method=lay.method, triangle=atlas.triangle,
            bary=atlas.bary, position=atlas.position, normal=atlas.normal,
            coverage=atlas.coverage))
    return atlas, key


def atlas_materials(scene: Scene, atlas: Atlas) -> None:
    """Fill the atlas's albedo and emission from the scene's materials (textures included)."""
    from .atlas import apply_textures

    mask = atlas.mask
    tri = atlas.triangle[mask]
    mat = np.array([m.material for m in scene.meshes])[atlas.layout.mesh_ids[tri]]
    albedo = np.array([m.albedo for m in scene.materials], np.float32)
    emission = np.array([m.emission for m in scene.materials], np.float32)
    atlas.albedo[mask] = albedo[mat]
    atlas.emission[mask] = emission[mat]
    apply_textures(scene, atlas)


def bake(rt: Runtime, scene: Scene, settings: BakeSettings, progress=None,
         plan=None, cache=None, executor=None) -> BakeResult:
    """Bake by `plan` (gi.plan.make_plan of the scene by default: only the effects it has).
    With a gi.stage_cache.StageCache, the atlas and the gather record are reused when their
    inputs are unchanged (BakeResult.reused says which). `executor(rt, job, bvh)` runs the
    traced passes elsewhere (gi.distributed: on a Dask cluster); by default this device."""
    from .passes import BakeJob, DevicePasses
    from .plan import make_plan
    from .stage_cache import record_key

    settings.check()
    if settings.visibility == "peel" and executor is not None:
        raise GiError("--visibility peel runs on one device: drop --cluster/--workers")
    if not scene.static_meshes:
        raise GiError("the scene has no static meshes to bake (all are dynamic)")
    if not has_light(scene):
        raise GiError("the scene has no light: no lamps, no emissive surfaces and a black "
                      "environment would bake a black lightmap; add a light or a sky")
    plan = plan or make_plan(scene, settings)
    timings: dict[str, float] = {}
    reused: list[str] = []
    t = time.perf_counter()
    atlas, akey = _cached_atlas(rt, scene, settings, cache, reused)
    timings["atlas_s"] = time.perf_counter() - t

    t = time.perf_counter()
    tri_pos, _, tri_mat = triangle_arrays(scene, atlas.layout)
    samples = texel_samples(rt, atlas, tri_pos)
    bvh = build_bvh(rt, tri_pos)
    eps = ray_offset(scene, samples)
    timings["bvh_s"] = time.perf_counter() - t

    rejected = None
    if plan.leak_guard:
        t = time.perf_counter()
        rejected = backface_fraction(rt, bvh, samples, eps, seed=settings.seed) > BACKFACE_LIMIT
        timings["leak_guard_s"] = time.perf_counter() - t
    shape = (atlas.layout.height, atlas.layout.width)

    lights = pack_lights(scene)
    maps = None
    if settings.shadows == "map" and plan.shadows:
        t = time.perf_counter()
        maps = shadow_maps(rt, tri_pos, lights, settings.shadow_map_settings())
        timings["shadow_map_s"] = time.perf_counter() - t

    em = emitters(scene, tri_pos, tri_mat)
    light_samples = settings.light_samples if len(em.rows) and plan.area_lights else 0
    two_sided = np.array([m.double_sided for m in scene.materials], np.uint8)[tri_mat]
    job = BakeJob(samples.position, samples.normal, samples.geo_normal,
                  atlas.layout.uv.astype(np.float32), atlas.layout.width, atlas.layout.height,
                  two_sided, eps, lights, em, light_samples, plan.shadows,
                  settings.directions, settings.estimator, settings.seed,
                  environment_params(scene.environment), maps,
                  global_directions(settings.directions, settings.seed)
                  if settings.visibility == "peel" else None,
                  landing_mask(shape, samples.texel, rejected))
    passes = DevicePasses(rt, job, bvh, samples) if executor is None else executor(rt, job, bvh)

    t = time.perf_counter()
    e_direct, var_direct = passes.direct()
    e_direct = e_direct + unoccluded_environment(scene, plan, samples.normal)
    timings["direct_s"] = time.perf_counter() - t
    count = len(samples.texel)
    mapped = int((maps.index >= 0).sum()) if maps is not None else 0
    rays = {"direct": count * (len(scene.lights) - mapped + light_samples) if plan.shadows else 0,
            "leak_guard": count * PROBE_RAYS if rejected is not None else 0}
    if not plan.gather:
        timings["trace_s"] = timings["bounces_s"] = 0.0
        rays["gather"] = 0
        if rejected is not None:
            e_direct = fill_rejected(rt, shape, atlas.mask, samples.texel, e_direct, rejected)
        return BakeResult(scene, atlas, samples, settings, e_direct, e_direct.copy(),
                          np.sqrt(np.maximum(var_direct, 0)), 0, None, timings, rays, bvh,
                          two_sided, plan, reused, e_direct, var_direct,
                          np.zeros_like(var_direct), shadow_maps=maps, rejected=rejected)

    t = time.perf_counter()
    peel_overflow = 0
    rkey = record_key(scene, settings, akey)
    hit = cache.get("record", rkey) if cache and executor is None else None
    if hit is not None:
        record = passes.record_from_host(hit["record"])
        reused.append("record")
        rays["gather"] = 0
    elif job.global_directions is not None:  # depth separation instead of rays
        peeled = peel_record(rt, tri_pos, samples, atlas.layout, two_sided, eps,
                             job.global_directions, settings.peel_settings(),
                             job.landing_valid,
                             progress and (lambda a, b: progress("peel", a, b)))
        record, rays["gather"], peel_overflow = peeled.record, 0, peeled.overflow
        if cache:
            cache.put("record", rkey, {"record": passes.record_to_host(record)})
    else:
        record = passes.trace(progress and (lambda a, b: progress("trace", a, b)))
        rays["gather"] = count * settings.directions
        if cache and executor is None:
            cache.put("record", rkey, {"record": passes.record_to_host(record)})
    timings["trace_s"] = time.perf_counter() - t

    t = time.perf_counter()
    zero = np.zeros((atlas.layout.height * atlas.layout.width, 3), np.float32)

    def gather(e_prev):
        b = zero if e_prev is None else radiosity(rt, atlas, samples, e_prev, settings.padding,
                                                  rejected)
        return passes.bounce(record, b, e_direct)

    e, var_gather = gather(None)  # bounces = 0: direct light and the environment
    direct_total = e.copy()
    auto = plan.bounces == "auto"
    limit = settings.max_bounces if auto else plan.bounces
    run, converged, prev_step = 0, None, None
    while run < limit:
        e_next, var_gather = gather(e)
        increment = e_next - e
        step = float(np.abs(increment).sum(axis=0) @ LUMINANCE)
        total = float(np.abs(e_next).sum(axis=0) @ LUMINANCE)
        e, run = e_next, run + 1
        if progress:
            progress("bounce", run, limit if not auto else run)
        if auto:
            if total == 0 or step <= settings.tolerance * total:
                converged = True
                if prev_step and 0 < step < prev_step:  # the geometric tail still to come
                    r = step / prev_step
                    e = e + increment * (r / (1 - r))
                break
            prev_step = step
    if auto and converged is None:
        converged = False
    if rejected is not None:  # what the lightmap shows at rejected texels: their neighbours
        e = fill_rejected(rt, shape, atlas.mask, samples.texel, e, rejected)
        direct_total = fill_rejected(rt, shape, atlas.mask, samples.texel, direct_total, rejected)
    timings["bounces_s"] = time.perf_counter() - t
    std = np.sqrt(np.maximum(var_direct + var_gather, 0.0))
    return BakeResult(scene, atlas, samples, settings, e, direct_total, std, run, converged,
                      timings, rays, bvh, two_sided, plan, reused, e_direct, var_direct,
                      var_gather, shadow_maps=maps, peel_overflow=peel_overflow,
                      rejected=rejected)
