"""The CLI's flags and the library's settings: one table maps them.

`BAKE_FLAGS` lists every `gi-bake bake` flag with the BakeSettings field it sets; the flags are
made from it, and `bake_settings` reads them back into BakeSettings (a flag given on the
command line, else the scene file's `[bake]` value, else the field's default). `FLAGS` maps every
qualified setting name the library puts in its errors (`BakeSettings.directions`) to its flag,
so a CLI user reads `--directions 0: ...` where a Python user reads
`BakeSettings.directions = 0: ...`.
"""

from __future__ import annotations

import argparse
import re
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from gi.atlas.uv import UVSettings
from gi.bake.distributed import CONNECT_TIMEOUT_S
from gi.bake.settings import BakeSettings
from gi.core.errors import GiError, SettingError
from gi.scene.model import DAYLIGHT_SKY, MAX_ANGULAR_DIAMETER_DEG, Scene


@dataclass(frozen=True)
class Flag:
    field: str  # the BakeSettings field
    flag: str
    help: str
    type: type | None = None
    choices: tuple[str, ...] | None = None
    negate: bool = False  # a --no-X switch that sets the boolean field to False
    switch: bool = False  # a --X switch that sets the boolean field to True


BAKE_FLAGS = (
    Flag("directions", "--directions", "gather rays per texel", int),
    Flag("bounces", "--bounces", "indirect bounces, or auto"),
    Flag("estimator", "--estimator", "gather sampling: cosine-weighted, or uniform as the "
         "paper's eq. 11", choices=("cosine", "uniform")),
    Flag("light_samples", "--light-samples", "area-light samples per texel (default: one per "
         "4 --directions)", int),
    Flag("lit_samples", "--lit-samples", "points of the directly lit surfaces each texel "
         "draws by power for its gather (0: none; default: one per 4 --directions)", int),
    Flag("indirect_spacing", "--indirect-spacing", "gather every N-th texel where indirect "
         "light is smooth and interpolate between (a power of two; 1: every texel; default: "
         "auto, the planner's)"),
    Flag("seed", "--seed", "random seed (same seed, same bake)", int),
    Flag("env_lmax", "--env-lmax", "SH band limit of an unoccluded environment (default: the "
         "planner's)", int),
    Flag("shadows", "--shadows", "directional lights' shadows: ray-traced, or a depth-buffer "
         "shadow map (paper §6.2)", choices=("rays", "map")),
    Flag("shadow_samples", "--shadow-samples", "shadow rays (or shadow-map taps) per light "
         "over each texel and a sun's disc where its first 5 probes (the footprint's corners "
         "and its sample point) disagree (1: one ray or lookup, a hard stepped edge)", int),
    Flag("shadow_map_resolution", "--shadow-map-resolution", "shadow map pixels per side", int),
    Flag("shadow_bias", "--shadow-bias", "shadow map depth bias in map pixels", float),
    Flag("shadow_pcf", "--shadow-pcf", "percentage-closer filter radius in map pixels "
         "(1: 3x3 taps; with --shadow-samples > 1, the least spread of its taps about each "
         "point of the texel)", int),
    Flag("visibility", "--visibility", "what the gather sees: ray casting, or depth separation "
         "along global directions (paper §6.3)", choices=("rays", "peel")),
    Flag("peel_resolution", "--peel-resolution", "pixels per side of each direction's "
         "projection", int),
    Flag("peel_layers", "--peel-layers", "depth layers kept per pixel", int),
    Flag("leak_guard", "--no-leak-guard", "keep texels whose sample point is inside geometry "
         "(default: reject them and fill them from their neighbours)", negate=True),
    Flag("stitch", "--no-stitch", "leave UV seams as baked (default: stitch smooth seams)",
         negate=True),
    Flag("denoise", "--denoise", "Open Image Denoise's lightmap filter, chart by chart",
         switch=True),
    Flag("directional", "--directional", "keep the light's direction per texel as L1 SH "
         "(lightmap_sh.exr), so normal maps are lit: 4 coefficients a colour, or monosh: RGB "
         "L0 and one luminance L1", choices=("none", "sh", "monosh")),
    Flag("max_rays", "--max-rays", "refuse a bake that would cast more rays than this (the "
         "message gives the count)", int),
)
ATLAS_FLAGS = (
    Flag("texel_density", "--texel-density", "texels per metre", float),
    Flag("resolution", "--resolution", "atlas side in texels when no density is given", int),
    Flag("padding", "--padding", "texels between charts (>= 2)", int),
)

# qualified setting names in library errors -> the flag that sets them
FLAGS = {
    **{f"BakeSettings.{f.field}": f.flag for f in BAKE_FLAGS + ATLAS_FLAGS},
    **{f"UVSettings.{f.field}": f.flag for f in ATLAS_FLAGS},
    "UVSettings.per_object": "--atlas",
    "PeelSettings.resolution": "--peel-resolution", "PeelSettings.layers": "--peel-layers",
    "ShadowMapSettings.resolution": "--shadow-map-resolution",
    "ShadowMapSettings.bias": "--shadow-bias", "ShadowMapSettings.pcf": "--shadow-pcf",
    "target_error": "--target-error", "time_budget": "--time-budget", "workers": "--workers",
    "connect_timeout": "--connect-timeout",
    "show": "--show", "screenshot": "--screenshot", "size": "--size", "reference": "--reference",
    "vary": "--vary", "lmax": "--lmax", "alm_size": "--alm-size",
}
_QUALIFIED = re.compile(r"\b(" + "|".join(re.escape(k) for k in
                                          sorted(FLAGS, key=len, reverse=True)
                                          if "." in k) + r")\b( = )?")


def in_flags(err: GiError) -> str:
    """The message of a library error as a CLI user should read it: flags, not fields."""
    if isinstance(err, SettingError) and err.field in FLAGS:
        return f"{FLAGS[err.field]} {err.value}: {err.requirement}"
    return _QUALIFIED.sub(lambda m: FLAGS[m[1]] + (" " if m[2] else ""), str(err))


def _defaults_help(f: Flag, default) -> str:
    if f.negate or f.switch:
        return f.help
    return f"{f.help} (default: {default})" if default is not None else f.help


def add_scene_access(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-outside-files", action="store_true",
                   help="let a scene file read files outside its folder (absolute paths, "
                        "'..'); refused by default")


def allow_outside(args: argparse.Namespace) -> bool:
    return bool(getattr(args, "allow_outside_files", False))


def add_atlas_options(p: argparse.ArgumentParser, scene: bool = True,
                      per_object: bool = True) -> None:
    if scene:
        p.add_argument("scene", help="a .gltf/.glb/.obj/.ply, a .toml scene file or "
                       "builtin:NAME")
    add_scene_access(p)
    defaults = UVSettings()
    for f in ATLAS_FLAGS:
        p.add_argument(f.flag, type=f.type, default=None,
                       help=_defaults_help(f, getattr(defaults, f.field)))
    if per_object:  # `gi-bake atlas` only: a bake's one lightmap has one shared atlas
        p.add_argument("--atlas", choices=["shared", "per-object"], default=None,
                       help="one atlas for all static meshes, or one each (default: shared)")


def add_bake_options(p: argparse.ArgumentParser, scene: bool = True) -> None:
    add_atlas_options(p, scene, per_object=False)
    defaults = BakeSettings()
    for f in BAKE_FLAGS:
        if f.negate or f.switch:
            p.add_argument(f.flag, dest=f.field, action="store_const",
                           const=not f.negate, default=None, help=f.help)
        else:
            p.add_argument(f.flag, dest=f.field, type=f.type, choices=f.choices, default=None,
                           help=_defaults_help(f, getattr(defaults, f.field)))
    if scene:  # a batch's scenes bring their own light
        p.add_argument("--sky", default=None, metavar="FILE.hdr|R,G,B|gradient",
                       help="light the scene with this sky, as a scene file's [environment]: "
                            "an .hdr/.exr map, a constant radiance R,G,B, or a clear day's "
                            "gradient (replaces the scene file's)")
        p.add_argument("--sun", default=None, metavar="ELEVATION,AZIMUTH,LUX[,DIAMETER]",
                       help="add a sun, as a scene file's [sun]: degrees above the horizon, "
                            "degrees from +Z towards +X, irradiance in lux, and its disc's "
                            "angular diameter in degrees (default 0.53; 0: a hard sun) "
                            "(replaces the scene file's [sun])")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--log", choices=("text", "json"), default="text",
                   help="progress as bars on a terminal, lines in a log (each quarter of a "
                        "pass and every 10 s), or as JSON lines (pass, done, total, "
                        "elapsed_s, rate_per_s, eta_s) for scripts")
    p.add_argument("--all-effects", action="store_true",
                   help="simulate every effect, even those the plan proves absent")
    p.add_argument("--no-preview", dest="preview", action="store_false",
                   help="preview.png shows the radiance atlas instead of a view rendered by "
                        "gi-view (saves its start-up: a few seconds a bake)")


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--cluster", default=None, metavar="ADDRESS",
                       help="run the work units on the Dask scheduler at ADDRESS "
                            "(e.g. tcp://host:8786)")
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="run the work units on a local Dask cluster of N processes")
    p.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT_S, metavar="S",
                   help="seconds to wait for the --cluster scheduler")


def uv_settings(args: argparse.Namespace, scene: Scene) -> UVSettings:
    """The atlas flags, else the scene file's [bake] values, else UVSettings' defaults; a
    --resolution on the command line wins over a density from the scene file."""
    cfg, defaults = scene.settings, UVSettings()
    if args.resolution is not None and args.texel_density is not None:
        raise GiError("--resolution and --texel-density: give one, not both (a density sets "
                      "the atlas's size)")
    density = args.texel_density if args.texel_density is not None else cfg.get("texel_density")
    if args.resolution is not None:
        density = None  # the flag wins over the scene file's density
    resolution = next(v for v in (args.resolution, cfg.get("resolution"), defaults.resolution)
                      if v is not None)
    padding = next(v for v in (args.padding, cfg.get("padding"), defaults.padding)
                   if v is not None)
    per_object = (getattr(args, "atlas", None) or cfg.get("atlas", "shared")) == "per-object"
    return UVSettings(density, int(resolution), int(padding), per_object).check()


def bake_settings(args: argparse.Namespace, scene: Scene) -> BakeSettings:
    """BakeSettings from the flags (BAKE_FLAGS), else the scene file's [bake], else defaults."""
    cfg, defaults = scene.settings, BakeSettings()
    uv = uv_settings(args, scene)
    if uv.per_object:  # one lightmap, one atlas: per-object atlases are `gi-bake atlas`'s
        raise GiError("--atlas per-object: a bake writes one lightmap from one shared atlas; "
                      "per-object atlases are for `gi-bake atlas`")
    values = {}
    for f in BAKE_FLAGS:
        given = getattr(args, f.field, None)
        values[f.field] = given if given is not None else cfg.get(f.field,
                                                                   getattr(defaults, f.field))
    for name in ("bounces", "indirect_spacing"):  # a number or auto
        value = values[name]
        if isinstance(value, str) and value != "auto":
            try:
                values[name] = int(value)
            except ValueError:
                raise SettingError(f"BakeSettings.{name}", value,
                                   "a whole number or auto") from None
    known = {f.name for f in fields(BakeSettings)}
    return BakeSettings(texel_density=uv.texel_density, resolution=uv.resolution,
                        padding=uv.padding, **{k: v for k, v in values.items() if k in known}
                        ).check()


def lighting(args: argparse.Namespace) -> dict:
    """--sky and --sun as the scene file's [environment] and [sun] tables (load_scene's
    `lighting`)."""
    out = {}
    sky, sun = getattr(args, "sky", None), getattr(args, "sun", None)
    if sky is not None:
        out["environment"] = _sky_table(sky)
    if sun is not None:
        values = _numbers(sun, 3) or _numbers(sun, 4)
        if values is None or not -90 <= values[0] <= 90 or values[2] < 0 or (
                len(values) == 4 and not 0 <= values[3] <= MAX_ANGULAR_DIAMETER_DEG):
            raise SettingError("--sun", sun, "ELEVATION,AZIMUTH,LUX[,DIAMETER]: an elevation "
                               "in -90..90 degrees, an azimuth in degrees, lux >= 0, a disc "
                               f"of 0..{MAX_ANGULAR_DIAMETER_DEG:g} degrees")
        out["sun"] = {"elevation": values[0], "azimuth": values[1], "irradiance": values[2],
                      **({"angular_diameter": values[3]} if len(values) == 4 else {})}
    return out


def _sky_table(sky: str) -> dict:
    if sky == "gradient":
        return {k: list(v) for k, v in DAYLIGHT_SKY.items()}
    rgb = _numbers(sky, 3)
    if rgb is not None:
        if min(rgb) < 0:
            raise SettingError("--sky", sky, "a radiance R,G,B of numbers >= 0")
        return {"constant": rgb}
    path = Path(sky)
    if path.suffix.lower() not in (".hdr", ".exr") or not path.is_file():
        raise SettingError("--sky", sky, "an .hdr/.exr file that exists, R,G,B or gradient")
    return {"map": str(path.resolve())}


def _numbers(text: str, n: int) -> list[float] | None:
    """n finite numbers written a,b,c; None if the text is not that."""
    parts = text.split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        return None
    return values if len(values) == n and all(np.isfinite(values)) else None
