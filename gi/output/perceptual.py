"""A bake judged as a user judges it: fixed views of it and of a reference bake rendered by
gi-view's headless renderer with the same camera, exposure and tone curve, and NVIDIA's FLIP
between them (Andersson et al. 2020, the `flip-evaluator` package; 0: indistinguishable,
1: as different as can be). The mean relative error counts a blotch as it counts white noise;
FLIP weighs what the eye sees (issue 30).

The views: the bake's preview camera turned about the vertical through its eye by each of
VIEW_PANS (a pan stays inside a room that the preview camera is in). The exposure: the
reference's, for both renders.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.output.folder import BakeFolder
from gi.output.preview import view_command

VIEW_PANS = (-30.0, 30.0)  # degrees about the vertical through the preview camera's eye
VIEW_SIZE = (480, 360)
PPD = 67.0  # FLIP's default: pixels per degree, a 0.7 m wide 4K display seen from 0.7 m
RENDER_TIMEOUT_S = 300


def views(eye: np.ndarray, target: np.ndarray, pans=VIEW_PANS) -> list[tuple[np.ndarray, ...]]:
    """(eye, target) of each pan: the look direction turned by `pans` degrees about +Y."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    d = target - eye
    out = []
    for deg in pans:
        a = np.radians(deg)
        c, s = np.cos(a), np.sin(a)
        turned = np.array([c * d[0] + s * d[2], d[1], -s * d[0] + c * d[2]])
        out.append((eye, eye + turned))
    return out


def render(folder: Path, png: Path, eye, target, exposure: float,
           size: tuple[int, int] = VIEW_SIZE) -> Path:
    """gi-view of `folder` from (eye, target) at `exposure`, into `png`, in a child process
    (its OpenGL's LLVM and PoCL's would clash in this one: gi.output.preview)."""
    camera = ",".join(f"{v:.9g}" for v in (*eye, *target, 0.0, 1.0, 0.0))
    cmd = view_command(folder, png, size, "--camera", camera, "--exposure", f"{exposure:.9g}")
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=RENDER_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise GiError(f"gi-view did not render {folder} in {RENDER_TIMEOUT_S} s") from None
    if r.returncode != 0:
        lines = r.stderr.strip().splitlines()
        raise GiError(f"gi-view could not render {folder}: "
                      f"{lines[-1] if lines else r.returncode}")
    return png


def mean_bake(folders: list[Path], out: Path) -> Path:
    """A reference bake in `out` whose lighting is the mean of `folders`' (bakes of one scene
    and settings, seeds apart): what gi-view reads of it (the lightmaps, the probes) is the
    mean, an estimate with all their samples; the rest is the first folder's."""
    first, *rest = [BakeFolder(f).require() for f in folders]
    shutil.copytree(first.path, out)
    mean = BakeFolder(out)
    for name in ("lightmap", "direct"):
        mean.write_image(name, np.mean([f.image(name) for f in (first, *rest)], axis=0))
    if first.has_probes():
        probes = first.probes()
        coeffs = np.mean([probes.coeffs, *(f.probes().coeffs for f in rest)], axis=0)
        mean.write_probes(dataclasses.replace(probes, coeffs=coeffs))
    return out


def flip(reference: np.ndarray, test: np.ndarray) -> float:
    """Mean LDR FLIP between two (H, W, 3) uint8 sRGB renders."""
    return _evaluate(reference, test, magma=False)[1]


def flip_map(reference: np.ndarray, test: np.ndarray) -> tuple[np.ndarray, float]:
    """FLIP's error map of two renders, coloured by its magma scale ((H, W, 3) in 0..1; black:
    the same), and the mean."""
    return _evaluate(reference, test, magma=True)


def _evaluate(reference: np.ndarray, test: np.ndarray, magma: bool) -> tuple[np.ndarray, float]:
    import flip_evaluator

    error, mean, _ = flip_evaluator.evaluate(reference.astype(np.float32) / 255.0,
                                             test.astype(np.float32) / 255.0, "LDR",
                                             applyMagma=magma, parameters={"ppd": PPD})
    return np.asarray(error), float(mean)


class FlipJudge:
    """FLIP against one reference bake folder: its views rendered once (into `work`), each
    bake judged against them with the same cameras and the reference's exposure."""

    def __init__(self, reference: Path, work: Path):
        eye, target, self.exposure = BakeFolder(reference).require().camera()
        self.views = views(eye, target)
        self.work = Path(work)
        self.work.mkdir(parents=True, exist_ok=True)
        self.reference = self._render(reference, "reference")

    def _render(self, folder: Path, name: str) -> list[np.ndarray]:
        from PIL import Image

        pngs = [self.work / f"{name}-{k}.png" for k in range(len(self.views))]
        with ThreadPoolExecutor(2) as pool:  # each render is a process of its own
            list(pool.map(lambda k: render(folder, pngs[k], *self.views[k], self.exposure),
                          range(len(pngs))))
        return [np.asarray(Image.open(p).convert("RGB")) for p in pngs]

    def judge(self, folder: Path, name: str) -> dict:
        """{"flip_mean", "flip_views"} of the bake in `folder` (its renders kept as NAME-k)."""
        scores = [flip(ref, test) for ref, test in zip(self.reference,
                                                       self._render(folder, name))]
        return {"flip_mean": float(np.mean(scores)),
                "flip_views": [round(s, 5) for s in scores]}


def view_flip(bake: Path, reference: Path, work: Path) -> dict:
    """FLIP between `bake` and `reference` (bake folders of one scene) over the views of the
    reference's camera: {"flip_mean", "flip_views"}; the renders are left in `work`."""
    return FlipJudge(reference, work).judge(bake, "bake")
