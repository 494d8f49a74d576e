"""`BakeFolder`: the one reader and writer of a bake's output folder (`gi-bake bake -o DIR`).

Every file name and format of a bake folder is known here and nowhere else; `gi-bake sample`,
`inspect`, `sweep`, the viewer and the CLI read through it (docs/bake.md lists the files):

    lightmap.exr   E, irradiance (linear RGB, W/m^2 for glTF's photometric units as radiometry)
    lightmap_sh.exr  its L1 SH per texel, where the bake is directional (gi.sh.lightmap)
    direct.exr     E with no bounce        radiance.exr  Le + rho E / pi
    error.exr      relative standard error of E's luminance
    albedo.exr, emission.exr, chart.exr    the atlas, for the viewer's modes
    alm_rgba.exr   the A_lm table (paper eq. 9) for SH-lit objects
    baked.glb, baked_unlit.glb             the scene with its lightmap
    texels.npz     the texel samples and the layout's triangles (for sample, inspect, the viewer)
    dynamic.npz    the dynamic meshes, lit by the probes in the viewer
    probes.json, probes_threejs.json       SH probes (when the scene has dynamic meshes or asks)
    scene.toml     the scene file that makes this bake again (gi.output.recipe)
    report.json    what ran, how long it took, its error estimate; preview.png

Each file is written atomically (gi.core.fileio), and the folder as a whole through
`writing_bake`: a new bake fills a hidden sibling folder and replaces the old one only when
complete, one bake at a time.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import (read_image, read_image_channels, read_named_channels,
                            write_bytes_atomic, write_exr, write_json_atomic, write_png)
from gi.output.staging import writing_folder
from gi.probes.grid import ProbeSet, probes_from_json, probes_to_json, probes_to_threejs
from gi.sh.lightmap import MONOSH_CHANNELS, SH_CHANNELS, coefficient_groups, from_mono

IMAGES = ("lightmap", "direct", "radiance", "error", "albedo", "emission", "chart", "alm_rgba")
# the images gi-view reads of a bake folder (viewer/bake_view.load_bake), beside TEXELS,
# REPORT's camera, PROBES and DYNAMIC: written first, so the preview draws while the rest is
VIEWED = ("lightmap", "direct", "albedo", "emission", "chart", "alm_rgba")
BAKED_GLB, UNLIT_GLB = "baked.glb", "baked_unlit.glb"
GLBS = (BAKED_GLB, UNLIT_GLB)
TEXELS, REPORT, PREVIEW = "texels.npz", "report.json", "preview.png"
DYNAMIC, RECIPE = "dynamic.npz", "scene.toml"
SH_IMAGE = "lightmap_sh.exr"  # a directional bake's L1 SH (gi.sh.lightmap's channels)
PROBES, PROBES_THREEJS = "probes.json", "probes_threejs.json"
CACHE = ".gi-cache"  # the stage cache (gi.bake.cache) of a bake or sweep folder
SUMMARY = (f"{IMAGES[0]}.exr", BAKED_GLB, REPORT, PREVIEW)  # what to open first
# the files every complete bake has (probes only where the scene has any)
OUTPUTS = tuple(f"{name}.exr" for name in IMAGES[:4]) + GLBS + (TEXELS, REPORT, PREVIEW)


# what each image holds, in its EXR header (docs/conventions.md has the units)
QUANTITIES = {
    "lightmap": "irradiance E, linear RGB (W/m^2; lux for photometric lights)",
    "direct": "irradiance E of the direct light alone (no bounce), linear RGB",
    "radiance": "outgoing radiance Le + albedo E / pi, linear RGB",
    "error": "relative standard error of E's luminance (1 sigma, calibrated)",
    "albedo": "diffuse albedo, linear RGB", "emission": "emitted radiance Le, linear RGB",
    "chart": "chart index per texel (-1: no texel)",
    "alm_rgba": "A_lm table over normals (paper eq. 9), RGBA-packed",
}
# what a bake writes, beside OUTPUTS: the rest of a bake folder's own files
OWNED = set(OUTPUTS) | {f"{n}.exr" for n in IMAGES} | {DYNAMIC, PROBES, PROBES_THREEJS, RECIPE,
                                                       SH_IMAGE}


def npz_fast(file, **arrays: np.ndarray) -> None:
    """np.savez_compressed at zlib's fastest level: the same arrays for np.load, in a third
    of the time (texels.npz of a 512^2 bake: 0.19 s at numpy's level 6), a little larger."""
    with zipfile.ZipFile(file, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for name, a in arrays.items():
            with z.open(f"{name}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(a), allow_pickle=False)


def sh_pixels(sh: np.ndarray, mode: str) -> tuple[np.ndarray, tuple[str, ...]]:
    """lightmap_sh.exr's pixels (H, W, 12 or 6), its coefficient groups side by side, and
    their channel names, for L1 SH (H, W, 4, 3)."""
    pixels = np.concatenate([v for _, v in coefficient_groups(sh, mode)], axis=-1)
    return pixels, MONOSH_CHANNELS if mode == "monosh" else SH_CHANNELS


def cache_dir(folder: str | Path) -> Path:
    """The stage cache's folder inside an output folder (a bake's, or a sweep's)."""
    return Path(folder) / CACHE


@dataclass
class Texels:
    """texels.npz: the bake's texel samples and the layout they came from."""

    texel: np.ndarray  # (T,) flat atlas index of each sample
    position: np.ndarray  # (T, 3) the sample points
    width: int
    height: int
    triangle: np.ndarray  # (T,) layout triangle of each sample
    tri_uv: np.ndarray  # (F, 3, 2) lightmap UVs in texels
    tri_pos: np.ndarray  # (F, 3, 3) layout triangles
    rejected: np.ndarray  # (T,) bool: texels the leak guard rejected
    pages: int = 1  # atlas pages, stacked: page k is rows k*height/pages.. (gi.atlas.uv)


@dataclass
class DynamicMesh:
    """A dynamic mesh as unindexed triangles, for the viewer to light with the probes."""

    name: str
    positions: np.ndarray  # (3F, 3)
    normals: np.ndarray  # (3F, 3)
    albedo: np.ndarray  # (3,)
    emission: np.ndarray  # (3,)


class BakeFolder:
    """A bake's output folder: `path` and its files, read and written by name."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"BakeFolder({str(self.path)!r})"

    def file(self, name: str) -> Path:
        return self.path / name

    # --- reading ----------------------------------------------------------------------------

    def looks_like_bake(self) -> bool:
        """Whether the folder holds (parts of) a bake, complete or not."""
        return self.file(f"{IMAGES[0]}.exr").is_file() or self.file(TEXELS).is_file()

    def require(self) -> "BakeFolder":
        """This folder, or a one-line error when it holds no bake."""
        if not self.file(TEXELS).is_file():
            raise GiError(f"{self.path}: not a gi-bake output folder (no texels.npz): give a "
                          "folder written by `gi-bake bake`")
        return self

    def _damaged(self, err: Exception) -> GiError:
        return GiError(f"{self.path}: a damaged bake folder ({type(err).__name__}: {err}); "
                       "bake it again")

    def is_current(self, key: str) -> bool:
        """Whether the folder holds a complete bake made from exactly the inputs of `key`."""
        try:
            report = json.loads(self.file(REPORT).read_text())
        except (OSError, ValueError):
            return False
        return report.get("bake_key") == key and all(self.file(f).is_file() for f in OUTPUTS)

    def texels(self) -> Texels:
        self.require()
        try:
            with np.load(self.file(TEXELS)) as z:
                texel = z["texel"]
                t = Texels(texel, z["position"], int(z["width"]), int(z["height"]),
                           z["triangle"], z["tri_uv"], z["tri_pos"],
                           z["rejected"] if "rejected" in z.files
                           else np.zeros(len(texel), bool),
                           int(z["pages"]) if "pages" in z.files else 1)
            n, f = len(t.texel), len(t.tri_pos)
            if not (t.position.shape == (n, 3) and t.triangle.shape == (n,)
                    and t.rejected.shape == (n,) and t.tri_uv.shape == (f, 3, 2)
                    and t.tri_pos.shape == (f, 3, 3) and n > 0
                    and 0 <= t.texel.min() and t.texel.max() < t.width * t.height
                    and 0 <= t.triangle.min() and t.triangle.max() < f
                    and 1 <= t.pages and t.height % t.pages == 0
                    and np.isfinite(t.position).all() and np.isfinite(t.tri_pos).all()):
                raise ValueError("texels.npz does not hold a consistent bake")
            return t
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
            raise self._damaged(err) from None

    def image(self, name: str) -> np.ndarray:
        """Pixels of one of IMAGES: (H, W, 3) for lightmap, direct, radiance, albedo and
        emission, (H, W) for error and chart, (H, W, 4) for alm_rgba."""
        if name not in IMAGES:
            raise ValueError(f"not a bake image: {name}")
        path = self.file(f"{name}.exr")
        if not path.is_file():
            raise GiError(f"{self.path}: no {path.name}: give a folder written by `gi-bake bake`")
        if name in ("error", "chart"):
            return read_image_channels(path, 1)[..., 0]
        if name == "alm_rgba":
            return read_image_channels(path, 4)
        return read_image(path)

    def has_sh(self) -> bool:
        return self.file(SH_IMAGE).is_file()

    def sh(self) -> tuple[np.ndarray, str]:
        """(the directional lightmap's L1 SH (H, W, 4, 3), its mode: sh or monosh)."""
        path = self.file(SH_IMAGE)
        if not path.is_file():
            raise GiError(f"{self.path}: no {SH_IMAGE}: bake with --directional sh or monosh")
        pixels, mono = read_named_channels(path, SH_CHANNELS, MONOSH_CHANNELS)
        if mono:
            return from_mono(pixels), "monosh"
        return pixels.reshape(pixels.shape[:2] + (4, 3)), "sh"

    def report(self) -> dict:
        try:
            return json.loads(self.file(REPORT).read_text())
        except (OSError, ValueError) as err:
            raise self._damaged(err) from None

    def camera(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(eye, target, exposure) the bake's preview was taken with."""
        cam = self.report().get("camera", {})
        return (np.asarray(cam.get("eye", (0, 0, 3)), float),
                np.asarray(cam.get("target", (0, 0, 0)), float), float(cam.get("exposure", 1.0)))

    def has_probes(self) -> bool:
        return self.file(PROBES).is_file()

    def has_image(self, name: str) -> bool:
        return name in IMAGES and self.file(f"{name}.exr").is_file()

    def baked_glb(self) -> Path:
        """baked.glb's path, or a one-line error where the bake has none."""
        path = self.file(BAKED_GLB)
        if not path.is_file():
            raise GiError(f"{self.path}: no {BAKED_GLB} in the bake: bake it again")
        return path

    def probes_file(self) -> Path | None:
        """probes.json's path (None: the bake has no probes)."""
        return self.file(PROBES) if self.has_probes() else None

    def preview_file(self) -> Path:
        return self.file(PREVIEW)

    def cache_dir(self) -> Path:
        return cache_dir(self.path)

    def probes(self) -> ProbeSet | None:
        """The bake's probes, None where it has none."""
        if not self.has_probes():
            return None
        try:
            return probes_from_json(json.loads(self.file(PROBES).read_text()))
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise GiError(f"{self.path}: probes.json is broken ({err}): bake it again") from None

    def earlier_probes(self) -> ProbeSet | None:
        """The probes of the bake this folder held before, for reuse; None if unreadable."""
        try:
            return self.probes()
        except GiError:
            return None

    def dynamic_meshes(self) -> list[DynamicMesh]:
        if not self.file(DYNAMIC).is_file():
            return []
        try:
            with np.load(self.file(DYNAMIC)) as z:
                return [DynamicMesh(str(z[f"name_{i}"]), z[f"positions_{i}"],
                                    z[f"normals_{i}"], z[f"albedo_{i}"], z[f"emission_{i}"])
                        for i in range(int(z["count"]))]
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
            raise self._damaged(err) from None

    # --- writing ----------------------------------------------------------------------------

    def write_image(self, name: str, pixels: np.ndarray,
                    metadata: dict[str, str] | None = None) -> Path:
        """One of IMAGES, its header saying what it holds (QUANTITIES) and `metadata`."""
        if name not in IMAGES:
            raise ValueError(f"not a bake image: {name}")
        write_exr(self.file(f"{name}.exr"), pixels,
                  metadata={"gi:quantity": QUANTITIES[name], **(metadata or {})})
        return self.file(f"{name}.exr")

    def write_sh(self, sh: np.ndarray, mode: str, metadata: dict[str, str] | None = None
                 ) -> Path:
        """lightmap_sh.exr: L1 SH (H, W, 4, 3) as `mode` (sh: 12 channels, monosh: 6), in half
        floats where every value fits them."""
        pixels, names = sh_pixels(sh, mode)
        path = self.file(SH_IMAGE)
        write_exr(path, pixels, list(names), half=True,
                  metadata={"gi:quantity": f"L1 SH of the incident radiance ({mode}; "
                            "docs/conventions.md)", "gi:directional": mode, **(metadata or {})})
        return path

    def write_recipe(self, text: str) -> Path:
        """scene.toml: the scene file that makes this bake again (gi.output.recipe)."""
        path = self.file(RECIPE)
        write_bytes_atomic(path, text.encode())
        return path

    def write_baked_glb(self, data: bytes) -> Path:
        """baked.glb: the scene with its lightmap (it names probes.json by `PROBES`)."""
        write_bytes_atomic(self.file(BAKED_GLB), data)
        return self.file(BAKED_GLB)

    def write_unlit_glb(self, data: bytes) -> Path:
        """baked_unlit.glb: the scene with its radiance as unlit textures."""
        write_bytes_atomic(self.file(UNLIT_GLB), data)
        return self.file(UNLIT_GLB)

    def write_texels(self, t: Texels) -> Path:
        buf = io.BytesIO()
        pages = {"pages": t.pages} if t.pages > 1 else {}  # a one-page folder as before pages
        npz_fast(buf, texel=t.texel, position=t.position, width=t.width, height=t.height,
                 triangle=t.triangle, tri_uv=t.tri_uv, tri_pos=t.tri_pos, rejected=t.rejected,
                 **pages)
        write_bytes_atomic(self.file(TEXELS), buf.getvalue())
        return self.file(TEXELS)

    def write_dynamic_meshes(self, meshes: list[DynamicMesh]) -> Path:
        arrays = {"count": np.array(len(meshes))}
        for i, m in enumerate(meshes):
            arrays[f"positions_{i}"] = np.asarray(m.positions, np.float32)
            arrays[f"normals_{i}"] = np.asarray(m.normals, np.float32)
            arrays[f"albedo_{i}"] = np.asarray(m.albedo, np.float32)
            arrays[f"emission_{i}"] = np.asarray(m.emission, np.float32)
            arrays[f"name_{i}"] = np.array(m.name)
        buf = io.BytesIO()
        npz_fast(buf, **arrays)
        write_bytes_atomic(self.file(DYNAMIC), buf.getvalue())
        return self.file(DYNAMIC)

    def write_probes(self, probes: ProbeSet) -> list[Path]:
        """probes.json (gi's convention) and probes_threejs.json (three.js LightProbes)."""
        paths = [self.file(PROBES), self.file(PROBES_THREEJS)]
        write_json_atomic(paths[0], probes_to_json(probes))
        write_json_atomic(paths[1], probes_to_threejs(probes))
        return paths

    def write_report(self, report: dict) -> Path:
        write_json_atomic(self.file(REPORT), report)
        return self.file(REPORT)

    def write_preview(self, rgb8: np.ndarray) -> Path:
        write_png(self.file(PREVIEW), rgb8)
        return self.file(PREVIEW)


@contextmanager
def writing_bake(out: str | Path) -> Iterator[BakeFolder]:
    """The one way a bake folder is written: whole, and one bake at a time.

    The new bake fills a hidden sibling folder; only when every file is in it does it replace
    `out` (two renames: a reader finds the old bake, the new one or, for an instant, none, never
    new EXRs beside old texels). Files of the old folder that the new bake does not write (its
    .gi-cache, a screenshot) move over. A lock beside `out` refuses a second bake into it while
    one runs. An interrupted bake leaves the old folder as it was."""
    with writing_folder(out, {REPORT, TEXELS}, OWNED, "bake") as staging:
        yield BakeFolder(staging)
