"""The GI bake (paper §6), top to bottom, as the list of its stages:

    scene -> plan -> atlas (gi.atlas) -> geometry: samples, BVH (gi.trace)
          -> hemisphere survey (the leak guard, Ward's distances) -> shadow maps -> job
          -> the sparse gather's points (gi.bake.sparse), beside them direct light
             (gi.bake.lights, gi.bake.direct) -> the work checked (gi.bake.work)
          -> gather record, made once (gi.bake.gather or gi.bake.peel)
          -> bounces over the record (gi.bake.bounces) -> calibration (gi.bake.calibrate)
          -> post-process: the final images (gi.bake.post) -> BakeResult

A lightmap texel holds the irradiance E it receives (linear RGB); a diffuse surface sends out
Le + rho E / pi. Each stage is a function of plain inputs; the traced passes run behind the
`Passes` interface (gi.bake.passes), on this device by default or wherever `passes` says.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from gi.atlas.raster import Atlas, apply_textures, build_atlases, triangle_arrays
from gi.atlas.uv import AtlasLayout
from gi.bake.bounces import atlas_field, propagated_variance, run_bounces, variance_radiosity
from gi.bake.calibrate import UNCALIBRATED, calibration_stage, pool_variance, standard_error
from gi.bake.cache import StageCache, atlas_key, openings_key, record_key, survey_key
from gi.bake.direct import emitters, pack_lights
from gi.bake.footprint import job_footprints
from gi.bake.lights import lights_stage
from gi.bake.leak_guard import SURVEY_RAYS, fill_rejected, landing_mask
from gi.bake.lit import LitSurfaces, lit_samples_per_texel, lit_surfaces
from gi.bake.mis import MIS, emitter_atlases, weighs_emitters
from gi.bake.passes import (BakeJob, DevicePasses, Passes, PassesFactory, PeelPasses, Progress,
                            gather_rays, light_samples_per_texel)
from gi.bake.peel import global_directions
from gi.bake.plan import Plan, make_plan
from gi.bake.post import post_stage
from gi.bake.result import BakeResult
from gi.bake.record import Record
from gi.bake.regather import regather
from gi.bake.samples import Samples, ray_offset, texel_samples
from gi.bake.settings import BakeSettings
from gi.bake.sparse import (InterpolatedPasses, Interpolation, atlas_interpolation,
                            atlas_interpolation_bias, lattice_spacing, shrink_last)
from gi.bake.surveys import openings_stage, survey_stage, surveys
from gi.bake.work import check_work, work_rays
from gi.core.beside import beside
from gi.core.runtime import Runtime
from gi.envmap.environment import environment_params
from gi.scene.model import Scene
from gi.scene.validate import check_bakeable
from gi.trace.bvh import BVH, BVHArrays, build_bvh, bvh_to_device, bvh_to_host
from gi.trace.cutout import scene_cutouts
from gi.trace.shadow_map import ShadowMaps, lookup_points, shadow_maps


# --- the stages ---------------------------------------------------------------------------


def atlas_materials(scene: Scene, atlas: Atlas) -> None:
    """Fill the atlas's albedo and emission from the scene's materials (textures included)."""
    mask = atlas.mask
    tri = atlas.triangle[mask]
    mat = np.array([m.material for m in scene.meshes])[atlas.layout.mesh_ids[tri]]
    albedo = np.array([m.diffuse for m in scene.materials], np.float32)
    emission = np.array([m.emission for m in scene.materials], np.float32)
    atlas.albedo[mask] = albedo[mat]
    atlas.emission[mask] = emission[mat]
    apply_textures(scene, atlas)


def atlas_stage(rt: Runtime, scene: Scene, settings: BakeSettings,
                cache: StageCache | None) -> tuple[Atlas, str, bool]:
    """(the atlas, its cache key, whether it came from the cache)."""
    key = atlas_key(scene, settings)
    hit = cache.get("atlas", key) if cache else None
    if hit is not None:
        layout = AtlasLayout(int(hit["width"]), int(hit["height"]), hit["mesh_ids"],
                             hit["face_ids"], hit["uv"], hit["chart"], str(hit["method"]),
                             pages=int(hit["pages"]) if "pages" in hit else 1)
        atlas = Atlas(layout, hit["triangle"], hit["bary"], hit["position"], hit["normal"],
                      np.zeros_like(hit["position"]), np.zeros_like(hit["position"]),
                      hit["coverage"])
        atlas_materials(scene, atlas)  # albedos are not in the key: always from the scene
        return atlas, key, True
    atlas = build_atlases(rt, scene, settings.uv_settings())[0]
    if cache:
        lay = atlas.layout
        cache.put("atlas", key, dict(
            width=lay.width, height=lay.height, mesh_ids=lay.mesh_ids, face_ids=lay.face_ids,
            uv=lay.uv, chart=lay.chart, method=lay.method, pages=lay.pages,
            triangle=atlas.triangle,
            bary=atlas.bary, position=atlas.position, normal=atlas.normal,
            coverage=atlas.coverage))
    return atlas, key, False


@dataclass
class Geometry:
    """What the traced stages read of the static scene."""

    tri_pos: np.ndarray  # (F, 3, 3) triangles in layout order
    tri_normal: np.ndarray  # (F, 3, 3) their corners' shading normals
    tri_mat: np.ndarray  # (F,) material index
    two_sided: np.ndarray  # (F,) uint8
    samples: Samples
    bvh: BVH
    eps: float  # the ray offset


def geometry_stage(rt: Runtime, scene: Scene, atlas: Atlas, tree: dict | None = None
                   ) -> Geometry:
    """The static scene as the traced stages read it; `tree`: its BVH as the stage cache keeps
    it (bvh_entry), uploaded instead of built."""
    tri_pos, tri_normal, tri_mat = triangle_arrays(scene, atlas.layout)
    samples = texel_samples(rt, atlas, tri_pos)
    cutouts = scene_cutouts(scene, atlas.layout.mesh_ids, atlas.layout.face_ids)
    bvh = build_bvh(rt, tri_pos, cutouts) if tree is None else bvh_to_device(
        rt, BVHArrays(tree["nodes"], tree["tris"], len(tree["tris"]), cutouts))
    two_sided = np.array([m.double_sided for m in scene.materials], np.uint8)[tri_mat]
    return Geometry(tri_pos, tri_normal, tri_mat, two_sided, samples, bvh,
                    ray_offset(scene, samples))


def bvh_entry(rt: Runtime, bvh: BVH) -> dict:
    """A BVH as the stage cache keeps it (the cut-outs are the scene's, read anew)."""
    arrays = bvh_to_host(rt, bvh)
    return dict(nodes=arrays.nodes, tris=arrays.tris)


def gather_spacing(plan: Plan, atlas: Atlas) -> int:
    """The sparse gather's lattice spacing (gi.bake.sparse; 1: every texel gathers)."""
    return lattice_spacing(plan.indirect_spacing, atlas.layout.width, atlas.layout.height) \
        if plan.gather else 1


def sparse_stage(rt: Runtime, make: PassesFactory, run: Passes, job: BakeJob, atlas: Atlas,
                 geo: Geometry, harmonic: np.ndarray, spacing: int
                 ) -> tuple[InterpolatedPasses, Interpolation]:
    """Passes gathering at the interpolation's points only, and it (gi.bake.sparse)."""
    interp = atlas_interpolation(atlas, geo.samples, harmonic, spacing)
    return InterpolatedPasses(run, make(rt, job.subset(interp.points), geo.bvh, None),
                              interp), interp


def make_job(rt: Runtime, scene: Scene, settings: BakeSettings, plan: Plan, atlas: Atlas,
             geo: Geometry, maps: ShadowMaps | None, rejected: np.ndarray | None) -> BakeJob:
    lights = pack_lights(scene)
    em = emitters(scene, geo.tri_pos, geo.tri_mat)
    shape = (atlas.layout.height, atlas.layout.width)
    light_samples = light_samples_per_texel(settings.light_samples, settings.directions,
                                            len(em.rows), plan.area_lights)
    # emitters seen by both strategies (gi.bake.mis)
    mis = MIS(light_samples, settings.directions, settings.estimator) \
        if weighs_emitters(plan.gather, plan.area_lights, settings.visibility, len(em.rows)) \
        else None
    emission, emit_pdf = emitter_atlases(atlas, em, settings.padding) if mis else (None, None)
    lit = lit_samples_per_texel(settings, plan, len(lights), not scene.environment.is_black)
    points = None
    if maps is not None:
        tri = atlas.triangle.ravel()[geo.samples.texel]
        points = lookup_points(maps, geo.tri_pos[tri],
                               atlas.bary.reshape(-1, 3)[geo.samples.texel])
    return BakeJob(geo.samples.position, geo.samples.normal, geo.samples.geo_normal,
                   atlas.layout.uv.astype(np.float32), atlas.layout.width, atlas.layout.height,
                   geo.two_sided, geo.eps, lights, em, light_samples,
                   plan.shadows, settings.directions, settings.estimator, settings.seed,
                   environment_params(scene.environment), maps,
                   global_directions(settings.directions, settings.seed)
                   if settings.visibility == "peel" else None,
                   landing_mask(shape, geo.samples.texel, rejected), mis, emission, emit_pdf,
                   shadow_points=points, shadow_samples=settings.shadow_samples,
                   directional=plan.directional != "none",
                   lit_samples=lit, winner=atlas.triangle.ravel().astype(np.int32) if lit
                   else None,
                   **job_footprints(atlas, geo.samples.texel, geo.tri_pos,
                                    settings.shadow_samples > 1 and plan.shadows and
                                    len(lights) > 0))


def record_stage(passes: Passes, cache: StageCache | None, key: str,
                 progress: Progress | None, lit: LitSurfaces | None) -> tuple[Record, bool]:
    """The gather record (with lit-surface samples of `lit`): from the stage cache when its
    key matches (and these passes can use it), else made and kept. (record, whether it came
    from the cache)"""
    hit = cache.get("record", key) if cache else None
    if hit is not None:
        record = passes.record_from_host(hit, lit)
        if record is not None:
            return record, True
    record = passes.record(progress, lit)
    host = passes.record_to_host(record) if cache else None
    if host is not None:
        cache.put("record", key, host, beside=True)  # settled once the bounces are done
    return record, False


def device_passes(settings: BakeSettings, geo: Geometry) -> PassesFactory:
    """This device's passes: rays, or depth separation for `visibility = "peel"`."""
    if settings.visibility == "peel":
        peel = settings.peel_settings()
        return lambda rt, job, bvh, samples: PeelPasses(rt, job, bvh, samples, geo.tri_pos,
                                                        peel)
    return DevicePasses


@contextmanager
def timed(timings: dict[str, float], name: str, progress: Progress | None = None,
          what: str | None = None):
    """Time a stage into timings[name]; with `progress`, announce it as the one-unit pass
    `what` (its start and its end: a stage with no parts to count still shows it runs)."""
    if progress and what:
        progress(what, 0, 1)
    t = time.perf_counter()
    yield
    timings[name] = time.perf_counter() - t
    if progress and what:
        progress(what, 1, 1)


# --- the bake -----------------------------------------------------------------------------


def bake(rt: Runtime, scene: Scene, settings: BakeSettings, *, plan: Plan | None = None,
         cache: StageCache | None = None, progress: Progress | None = None,
         passes: PassesFactory | None = None, calibrated: bool = True,
         post: bool = True) -> BakeResult:
    """Bake by `plan` (make_plan of the scene by default: only the effects it has). With a
    StageCache the atlas, the surveys (gi.bake.surveys) and the gather record are reused when
    their inputs are unchanged (BakeResult.reused says which). `passes` makes the traced
    passes (gi.bake.distributed: on a Dask cluster); by default this device's. `calibrated`:
    run the pilot that calibrates the error estimates (gi.bake.calibrate; gi.bake.adaptive
    runs its own at the end). `post`: make the final images (gi.bake.post; likewise)."""
    settings.check()
    check_bakeable(scene)
    plan = plan or make_plan(scene, settings)
    timings: dict[str, float] = {}
    reused: list[str] = []

    with timed(timings, "atlas_s", progress, "atlas"):
        atlas, akey, hit = atlas_stage(rt, scene, settings, cache)
    reused += ["atlas"] if hit else []
    with timed(timings, "bvh_s"):  # the tree over the atlas's triangles: the atlas's key
        tree = cache.get("bvh", akey) if cache else None
        geo = geometry_stage(rt, scene, atlas, tree)
        if cache and tree is None:
            cache.put("bvh", akey, bvh_entry(rt, geo.bvh))
    reused += ["bvh"] if tree is not None else []
    rejected, harmonic, surveyed = None, None, 0
    skey = survey_key(scene, akey, settings.seed, SURVEY_RAYS)
    spacing = gather_spacing(plan, atlas)
    if surveys(plan, spacing):
        with timed(timings, "leak_guard_s", progress, "leak guard" if plan.leak_guard
                   else "survey"):
            rejected, harmonic, surveyed = survey_stage(rt, geo, settings.seed,
                                                        plan.leak_guard, cache, skey)
        reused += ["survey"] if not surveyed else []
    maps = None
    if settings.shadows == "map" and plan.shadows:
        with timed(timings, "shadow_map_s", progress, "shadow map"):
            maps = shadow_maps(rt, geo.tri_pos, pack_lights(scene),
                               settings.shadow_map_settings())
    job = make_job(rt, scene, settings, plan, atlas, geo, maps, rejected)
    make = passes or device_passes(settings, geo)
    run = make(rt, job, geo.bvh, geo.samples)

    def direct(full: Passes) -> tuple:
        with timed(timings, "direct_s", progress, "direct"):
            e, var, vec, cast = lights_stage(full, scene, plan, geo.samples.normal)
            return e, pool_variance(var, geo.samples.texel, atlas.mask), vec, cast

    interp = None
    # this device's direct light reads neither the sparse gather's points nor their blend: it
    # runs while the host finds them (10 s of a 2048² atlas), where no count of the points
    # could refuse the bake (check_work at every texel passes)
    direct_beside = beside(direct, run) if spacing > 1 and passes is None and work_rays(
        job, settings, plan, None, surveyed) <= settings.max_rays else None
    if spacing > 1:  # the sparse gather
        with timed(timings, "sparse_s"):
            run, interp = sparse_stage(rt, make, run, job, atlas, geo, harmonic, spacing)
    check_work(job, settings, plan, None if interp is None else len(interp.points), surveyed)
    e_direct, var_direct, vec_direct, cast = direct_beside() if direct_beside else direct(run)
    count = len(geo.samples.texel)
    rays = {"direct": cast, "leak_guard": surveyed}

    field = atlas_field(atlas, geo.samples, settings.padding, rejected)

    def fill(e: np.ndarray) -> np.ndarray:  # what the lightmap shows at rejected texels
        return e if field.fill is None else fill_rejected(
            atlas.mask, geo.samples.texel, e.reshape(len(e), -1), rejected, field.fill
        ).reshape(e.shape)

    common = dict(scene=scene, atlas=atlas, samples=geo.samples, settings=settings, plan=plan,
                  job=job, bvh=geo.bvh, two_sided=geo.two_sided, tri_pos=geo.tri_pos,
                  tri_normal=geo.tri_normal, var_lights=var_direct, timings=timings, rays=rays,
                  reused=reused, shadow_maps=maps, rejected=rejected, interpolation=interp)
    if not plan.gather:
        timings["trace_s"] = timings["bounces_s"] = 0.0
        rays["gather"] = 0
        e = fill(e_direct)
        no_gather = np.zeros_like(var_direct)
        with timed(timings, "calibrate_s"):
            cal = calibration_stage(rt, make, job, geo.bvh, scene, plan, None, var_direct,
                                    no_gather, rejected) if calibrated else UNCALIBRATED
        result = BakeResult(**common, irradiance=e, no_bounce=e.copy(), lights=e,
                            irradiance_vector=None if vec_direct is None else fill(vec_direct),
                            std_error=standard_error(cal, var_direct, no_gather),
                            var_gather=no_gather, bounces_run=0, converged=None,
                            calibration=cal)
        return with_lightmaps(result, timings) if post else result

    expect = getattr(progress, "expect", None)
    if expect and rays["leak_guard"] > 0 and settings.visibility == "rays":
        # the plan's time for the trace: its rays at the rate the leak guard's rays just ran
        rate = rays["leak_guard"] / timings["leak_guard_s"]
        gathered = len(interp.points) if interp is not None else count
        expect("trace", gather_rays(gathered, settings.directions, True) / rate)
    with timed(timings, "trace_s"):
        rkey = record_key(scene, settings, akey, None if interp is None else interp.points)
        sky, rays["sky_survey"], sky_hit = openings_stage(
            rt, geo, scene.environment, settings.seed, rejected, cache,
            openings_key(skey, scene.environment, rejected is not None)) if job.lit_samples \
            else (None, 0, False)
        reused += ["openings"] if sky_hit else []
        lit = lit_surfaces(atlas, geo.samples, e_direct, geo.tri_pos, geo.two_sided, rejected,
                           sky) if job.lit_samples else None
        record, hit = record_stage(run, cache, rkey, progress, lit)
    reused += ["record"] if hit else []
    rays["gather"] = record.rays
    with timed(timings, "bounces_s"):
        b = run_bounces(run, record, field, geo.samples, e_direct, plan.bounces,
                        settings.max_bounces, settings.tolerance, progress)
        vector = None if vec_direct is None else fill(vec_direct + b.last.vector)
        # the texels whose cells' corners disagree, gathered at themselves (gi.bake.regather)
        found = regather(rt, make, job, geo.bvh, interp, b, e_direct, lit, rejected)
        rays["gather"] += found.rays if found is not None else 0
    with timed(timings, "calibrate_s"):
        # the pilot replicates gathers where the bake gathered, not where it interpolated
        skip = rejected if interp is None else np.isin(
            np.arange(count), interp.points, invert=True) | (
            rejected if rejected is not None else False)
        cal = calibration_stage(rt, make, job, geo.bvh, scene, plan, b.radiosity, var_direct,
                                pool_variance(b.var_gather, geo.samples.texel, atlas.mask),
                                skip, lit) if calibrated else UNCALIBRATED
        # then the points shrunk toward their neighbours by their calibrated noise
        shrunk_bias = shrink_last(interp, b, cal.gather) if interp else 0.0
        if found is not None:  # in place of their blend, before the fill reads them
            found.into(b, vector, vec_direct)
        e, no_bounce = fill(b.irradiance), fill(b.no_bounce)
        b.var_gather = pool_variance(b.var_gather, geo.samples.texel, atlas.mask)
        var_b = propagated_variance(run, record, variance_radiosity(
            field, geo.samples, standard_error(cal, var_direct, b.var_gather) ** 2),
            settings.directions) if b.count else 0.0
        if b.last.at_points is not None:
            bias = atlas_interpolation_bias(interp, atlas, geo.samples, harmonic,
                                            *b.last.at_points) + shrunk_bias
            if found is not None:
                bias[found.texels] = 0.0  # gathered at themselves, not blended
            var_b = var_b + bias
    run.release(record)
    if cache:
        cache.settle()
    result = BakeResult(**common, irradiance=e, no_bounce=no_bounce, lights=e_direct,
                        irradiance_vector=vector, var_bounces=var_b, calibration=cal,
                        std_error=standard_error(cal, var_direct, b.var_gather, var_b),
                        var_gather=b.var_gather, bounces_run=b.count, converged=b.converged,
                        peel_overflow=record.overflow, lit=lit,
                        regathered=None if found is None else found.texels)
    return with_lightmaps(result, timings) if post else result


def with_lightmaps(result: BakeResult, timings: dict[str, float]) -> BakeResult:
    """`result` with its final images (gi.bake.post), their time in timings["post_s"]."""
    with timed(timings, "post_s"):
        result.lightmaps = post_stage(result.atlas, result.samples, result.settings,
                                      result.irradiance, result.no_bounce, result.std_error,
                                      result.radiance, result.tri_pos, result.tri_normal,
                                      result.scene.size, result.irradiance_vector)
    return result
