"""Simulate only the effects a scene calls for: the bake's plan, decided from the scene itself.

Rules (each pass says whether it runs and why, in one line):
- no lights of a kind, no pass for that kind (directional, point/spot, area lights);
- shadow rays only where geometry can come between a light and a surface. Decided by the
  geometry: when every static vertex lies on or behind every static triangle's plane (a single
  convex object, a plane), no surface can hide another, so shadows are skipped;
- indirect bounces only where some surface with albedo > 0 can see another (the same test,
  and albedo); the gather's rays also where an emitter can be seen, since they share the
  emitters with the light samples by multiple importance sampling (gi.bake.mis);
- the environment with nothing occluding needs no rays: a constant one is analytic (E = πL),
  any other is integrated through its SH irradiance at the smallest lmax whose truncation
  error is under `SH_TOLERANCE` of the mean (chosen from its content);
- probes only for dynamic meshes or requested positions; lightmaps only for static meshes.
`all_effects` turns every rule off (the reference the proof tests compare against).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gi.bake.lit import MIN_CONCENTRATION, lit_samples_per_texel
from gi.scene.model import Scene
from gi.sh.unoccluded import SH_TOLERANCE, environment_lmax

CONVEX_CHECK_MAX_TRIANGLES = 20_000  # past this the geometry is assumed to occlude


@dataclass
class PlannedPass:
    name: str
    runs: bool
    why: str


@dataclass
class Plan:
    passes: list[PlannedPass] = field(default_factory=list)
    shadows: bool = True
    leak_guard: bool = True  # probe for texels whose sample point is inside geometry
    gather: bool = True  # trace the gather rays (indirect light, occluded environment)
    bounces: int | str = 3
    area_lights: bool = True
    environment: str = "sampled"  # "none" | "sampled" | "analytic" | "sh"
    env_lmax: int | None = None
    probes: bool = False
    # the gather's lattice spacing in texels, or auto: by the atlas's size (gi.bake.sparse)
    indirect_spacing: int | str = 1
    directional: str = "none"  # gi.sh.lightmap's modes: the passes keep irradiance vectors

    def add(self, name: str, runs: bool, why: str) -> None:
        self.passes.append(PlannedPass(name, runs, why))

    def lines(self) -> list[str]:
        return [f"{'run ' if p.runs else 'skip'} {p.name:22s} {p.why}" for p in self.passes]

    def to_json(self) -> list[dict]:
        return [{"pass": p.name, "runs": p.runs, "why": p.why} for p in self.passes]


def nothing_occludes(scene: Scene) -> bool | None:
    """True when no static surface can hide or see another: every static vertex is on or
    behind every static triangle's plane (within 1e-6 of the scene's size). None when the
    scene is too large to check (then it is treated as occluding)."""
    meshes = scene.static_meshes
    faces = sum(m.triangle_count for m in meshes)
    if faces > CONVEX_CHECK_MAX_TRIANGLES:
        return None
    verts = np.concatenate([m.positions for m in meshes])
    tris = np.concatenate([m.positions[m.faces] for m in meshes])
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    length = np.linalg.norm(n, axis=1)
    keep = length > 0
    n = n[keep] / length[keep, None]
    p0 = tris[keep, 0]
    eps = 1e-6 * max(scene.size, 1e-30)
    offset = np.einsum("fk,fk->f", p0, n)
    start, block = 0, 8
    while start < len(n):  # vertices in front of a face's plane can be seen
        d = verts @ n[start:start + block].T - offset[start:start + block]
        if np.any(d > eps):
            return False
        start += block
        block = min(2 * block, 512)  # a scene that occludes mostly says so in its first faces
    return True


def _count(n: int, noun: str) -> str:
    plural = noun + ("es" if noun.endswith("sh") else "s")
    return f"{n} {noun if n == 1 else plural}"


def _kinds(scene: Scene) -> dict[str, int]:
    kinds = {"directional": 0, "point": 0, "spot": 0}
    for light in scene.lights:
        kinds[light.kind] += 1
    return kinds


def make_plan(scene: Scene, settings, all_effects: bool = False) -> Plan:
    plan = Plan(bounces=settings.bounces)
    kinds = _kinds(scene)
    emitters = any(scene.materials[m.material].emits for m in scene.static_meshes)
    plan.add("atlas", True, f"{len(scene.static_meshes)} static meshes get lightmaps")
    if all_effects:
        plan.add("directional lights", True, "--all-effects")
        plan.add("point and spot lights", True, "--all-effects")
        plan.add("area lights", True, "--all-effects")
        plan.add("shadow rays", True, "--all-effects")
        plan.leak_guard = bool(settings.leak_guard)
        plan.add("leak guard", plan.leak_guard, "--all-effects" if plan.leak_guard
                 else "off (--no-leak-guard)")
        plan.add("environment", True, "--all-effects: sampled by the gather")
        plan.add("gather trace", True, "--all-effects")
        plan.add("bounces", True, f"--all-effects: {settings.bounces}")
        _plan_spacing(plan, settings)
        _plan_directional(plan, settings)
        plan.probes = bool(scene.dynamic_meshes) or len(scene.probes) > 0
        plan.add("probes", plan.probes, "--all-effects: wherever the scene has any")
        return plan

    plan.add("directional lights", kinds["directional"] > 0,
             _count(kinds["directional"], "directional light") if kinds["directional"]
             else "the scene has no directional light")
    point_spot = kinds["point"] + kinds["spot"]
    plan.add("point and spot lights", point_spot > 0,
             f"{_count(kinds['point'], 'point light')}, {_count(kinds['spot'], 'spot light')}"
             if point_spot
             else "the scene has no point or spot light")
    plan.area_lights = emitters
    plan.add("area lights", emitters, "emissive static surfaces are sampled by power"
             if emitters else "no static surface emits")

    open_scene = nothing_occludes(scene)
    has_direct = bool(scene.lights) or emitters
    plan.shadows = open_scene is not True
    plan.add("shadow rays", plan.shadows and has_direct,
             "no light to shadow" if not has_direct else
             "every surface lies behind every other's plane: nothing can cast a shadow"
             if open_scene else "geometry may stand between lights and surfaces"
             if open_scene is False else "too many triangles to prove nothing occludes")

    plan.leak_guard = bool(settings.leak_guard) and plan.shadows
    plan.add("leak guard", plan.leak_guard,
             "off (--no-leak-guard)" if not settings.leak_guard else
             "every surface lies behind every other's plane: no sample can be inside geometry"
             if not plan.shadows else "probe texels for sample points inside geometry")

    env = scene.environment
    if env.is_black:
        plan.environment = "none"
        plan.add("environment", False, "the environment is black")
    elif open_scene and env.kind == "constant":
        plan.environment = "analytic"
        plan.add("environment", True, "uniform and unoccluded: E = pi L, no rays")
    elif open_scene:
        plan.environment = "sh"
        chosen = settings.env_lmax
        plan.env_lmax = environment_lmax(env) if chosen is None else chosen
        plan.add("environment", True, f"unoccluded: integrated through its SH at lmax "
                 f"{plan.env_lmax} " + (f"(error < {SH_TOLERANCE:g} of the mean)"
                                        if chosen is None else "(--env-lmax)") + ", no rays")
    else:
        plan.add("environment", True, "sampled by the gather rays (geometry can hide it)")
    if settings.directional != "none" and plan.environment in ("analytic", "sh"):
        # an environment integrated without rays has no direction per texel to keep
        plan.environment, plan.env_lmax = "sampled", None
        plan.passes[-1] = PlannedPass("environment", True, "sampled by the gather rays: a "
                                      "directional lightmap keeps the direction of its light")

    reflective = any(scene.materials[m.material].diffuse.max() > 0 and
                     (scene.materials[m.material].albedo_texture is None or
                      scene.materials[m.material].albedo_texture.max() > 0)
                     for m in scene.static_meshes)
    bounce = reflective and not open_scene
    plan.bounces = settings.bounces if bounce else 0
    # emitters other surfaces can see: the gather's rays share them with the light samples
    # (gi.bake.mis), which alone are poor near large emitters
    seen_emitters = emitters and not open_scene
    plan.gather = plan.environment == "sampled" or bounce or seen_emitters
    plan.add("gather trace", plan.gather,
             "rays record what each texel sees, once" if bounce or plan.environment == "sampled"
             else "rays share the emitters with the light samples (MIS)" if plan.gather
             else "no texel sees another surface and the environment needs no rays")
    plan.add("bounces", bounce,
             f"{settings.bounces} over the gather record" if bounce else
             "every albedo is 0: nothing reflects" if not reflective else
             "no surface sees another (a single convex object or a plane)")
    _plan_spacing(plan, settings)
    _plan_lit(plan, settings, len(scene.lights), not scene.environment.is_black)
    _plan_directional(plan, settings)
    plan.probes = bool(scene.dynamic_meshes) or len(scene.probes) > 0
    plan.add("probes", plan.probes,
             f"{_count(len(scene.dynamic_meshes), 'dynamic mesh')}, "
             f"{_count(len(scene.probes), 'requested position')}" if plan.probes
             else "no dynamic mesh and no requested probe")
    return plan


def _plan_spacing(plan: Plan, settings) -> None:
    """The gather's lattice (gi.bake.sparse) where rays gather, refined by Ward's rule wherever
    the geometry says indirect light may change faster."""
    chosen = settings.indirect_spacing
    if not plan.gather:
        return
    if settings.visibility != "rays":
        plan.add("sparse gather", False, "depth separation gathers every texel")
        return
    plan.indirect_spacing = chosen
    plan.add("sparse gather", chosen != 1,
             "every texel (--indirect-spacing 1)" if chosen == 1 else
             (f"every {chosen}th texel" if chosen != "auto" else
              "one texel in (atlas side / 128)^2, at most 8 x 8,") +
             " where indirect light is smooth, denser near contacts and creases (Ward's "
             "radius), interpolated within charts")


def _plan_lit(plan: Plan, settings, lights: int, sky: bool) -> None:
    """Lit-surface samples (gi.bake.lit) where rays gather; whether the direct light's power
    is concentrated enough to call for them is known only after the direct pass."""
    if not plan.gather:
        return
    count = lit_samples_per_texel(settings, plan, lights, sky)
    plan.add("lit-surface samples", count > 0,
             f"{count} a texel aimed at the directly lit surfaces and the sky's openings by "
             f"power, each where its power is concentrated (>= {MIN_CONCENTRATION:g}: decided "
             "after the direct light and a survey of the sky)"
             if count else "depth separation casts no rays" if settings.visibility != "rays"
             else "--lit-samples 0" if settings.lit_samples == 0
             else "no direct light to light a surface and no sky")


# what a directional lightmap costs, measured by scripts/bench_directional.py
# (docs/bench-directional.md) on builtin:room and builtin:cornell at their defaults
DIRECTIONAL_COST = {
    "sh": "12 numbers a texel beside E's 3; measured 1.1-1.2x the time and 1.3x the memory",
    "monosh": "6 numbers a texel; measured 1.1-1.2x the time and 1.3x the memory"}


def _plan_directional(plan: Plan, settings) -> None:
    """A line only where it is asked for: a flat bake's plan (and report) stay as they were."""
    mode = settings.directional
    plan.directional = mode
    if mode != "none":
        plan.add("directional", True,
                 f"L1 SH of the incident light per texel ({mode}: {DIRECTIONAL_COST[mode]}, "
                 "from the same rays; lightmap_sh.exr)")
