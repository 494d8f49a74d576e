"""Blender Cycles beside gi on the same atlas, for scripts/bench_bake.py: each renderer judged
against its own converged bake, by mean texel error and by FLIP between gi-view renders
(gi.output.perceptual, issue 30), and the time each takes.

Cycles bakes through scripts/cycles_bake.py (run by `blender`; CPU, every thread, no
denoiser). Its lightmap goes through gi's own post-process (dilation, seam stitching) and
gi-view, as gi's does, so the renders differ only in the per-texel E.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion

from gi.bake import BakeResult
from gi.bake.pipeline import with_lightmaps
from gi.core.color import LUMINANCE
from gi.output.folder import BakeFolder
from gi.output.perceptual import FlipJudge
from gi.output.write import write_bake_outputs

SCRIPT = Path(__file__).with_name("cycles_bake.py")


def cycles_bake(blender: str, glb: str, size: tuple[int, int], spp: int,
                out: Path) -> tuple[np.ndarray, float, str]:
    """(E (H, W, 3) over the atlas, seconds of the bake alone, Blender's version)."""
    h, w = size
    subprocess.run([blender, "-b", "--factory-startup", "--python", str(SCRIPT), "--", glb,
                    str(w), str(spp), str(out)], check=True, capture_output=True)
    px = np.fromfile(out, np.float32).reshape(h, w, 4)[::-1, :, :3]
    about = json.loads(Path(str(out) + ".json").read_text())
    # the DIFFUSE pass without colour is E / pi on a Lambert surface
    return np.pi * px, about["seconds"], about["blender"]


def with_irradiance(rt, reference: BakeResult, image: np.ndarray) -> BakeResult:
    """`reference` with its per-texel E read from an atlas image, and its final images made
    anew by gi's post-process."""
    s = reference.samples
    e = image.reshape(-1, 3)[s.texel].astype(np.float64)
    other = dataclasses.replace(reference, irradiance=e, no_bounce=e, lightmaps=None,
                                irradiance_vector=None)
    return with_lightmaps(other, {})


def cycles_baseline(rt, reference: BakeResult, fast: BakeResult, fast_seconds: float,
                    samples=(1, 4, 16, 64, 256), reference_samples: int = 512) -> dict | None:
    """Cycles at `samples` per texel and a `reference_samples` bake that stands for its
    converged answer, beside gi's `fast` bake (`fast_seconds`) and converged `reference`;
    None where no `blender` is installed. Mean texel error over the same texels (gi's, two
    texels in from chart borders, emitters and rejected texels left out); the time Cycles
    would take for gi's error follows from its nearest point by error ~ 1/sqrt(samples).
    FLIP: the views of gi.output.perceptual, each renderer's against its own reference."""
    blender = shutil.which("blender")
    if blender is None:
        return None
    size = (reference.atlas.layout.height, reference.atlas.layout.width)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_bake_outputs(rt, reference, tmp / "gi-reference", preview=False)
        write_bake_outputs(rt, fast, tmp / "gi-fast", preview=False)
        glb = str(BakeFolder(tmp / "gi-reference").baked_glb())
        ref_img, ref_seconds, version = cycles_bake(blender, glb, size, reference_samples,
                                                    tmp / "cycles-ref.f32")
        runs = [(spp, *cycles_bake(blender, glb, size, spp, tmp / f"cycles{spp}.f32")[:2])
                for spp in samples]
        for name, img in [("cycles-reference", ref_img), *((f"cycles{spp}", img)
                                                          for spp, img, _ in runs)]:
            write_bake_outputs(rt, with_irradiance(rt, reference, img), tmp / name,
                               preview=False)
        gi_judge = FlipJudge(tmp / "gi-reference", tmp / "flip-gi")
        cycles_judge = FlipJudge(tmp / "cycles-reference", tmp / "flip-cycles")
        gi_flip = gi_judge.judge(tmp / "gi-fast", "fast")["flip_mean"]
        references_flip = gi_judge.judge(tmp / "cycles-reference", "cycles")["flip_mean"]
        flips = {spp: cycles_judge.judge(tmp / f"cycles{spp}", f"s{spp}")["flip_mean"]
                 for spp in samples}
    s = reference.samples
    ref_c = (ref_img @ LUMINANCE).ravel()[s.texel]
    inner = binary_erosion(reference.atlas.mask, iterations=2).ravel()[s.texel]
    keep = inner & (s.emission.max(axis=1) == 0) & (ref_c > 0)
    if reference.rejected is not None:
        keep &= ~reference.rejected
    e_ref = reference.irradiance @ LUMINANCE
    keep &= e_ref > 1e-2 * e_ref.mean()

    def error(e: np.ndarray, truth: np.ndarray) -> float:
        return float(np.mean(np.abs(e - truth) / truth))

    # the reference's own noise is in each error: with both ~ 1/sqrt(samples), Cycles' own
    # is measured / sqrt(1 + spp / reference_samples) (in Cycles' favour: gi's is left whole)
    rows = []
    for spp, img, sec in runs:
        err = error((img @ LUMINANCE).ravel()[s.texel][keep], ref_c[keep])
        rows.append(dict(samples=spp, seconds=sec, error=err, flip=flips[spp],
                         own=err / np.sqrt(1 + spp / reference_samples)))
    gi_error = error((fast.irradiance @ LUMINANCE)[keep], e_ref[keep])
    near = min(rows, key=lambda r: abs(np.log(r["own"] / gi_error)))
    return dict(rows=rows, version=version, reference_samples=reference_samples,
                reference_seconds=ref_seconds, gi_error=gi_error, gi_seconds=fast_seconds,
                gi_flip=gi_flip, references_flip=references_flip,
                cycles_at_gi_error=near["seconds"] * (near["own"] / gi_error) ** 2,
                agreement=float(np.median(ref_c[keep] / e_ref[keep])),
                texels=int(keep.sum()))


def flip_at_time(rows: list[dict], seconds: float) -> str:
    """Cycles' FLIP at `seconds`, in words: interpolated in log-log between the two bakes
    around it, or its fastest bake's where every bake took longer."""
    rows = sorted(rows, key=lambda r: r["seconds"])
    if seconds <= rows[0]["seconds"]:
        r = rows[0]
        return (f"; Cycles' fastest bake ({r['samples']} samples, {r['seconds']:.1f} s, "
                f"{r['seconds'] / seconds:.1f}× gi's time) {r['flip']:.3f}")
    for a, b in zip(rows, rows[1:]):
        if a["seconds"] <= seconds <= b["seconds"]:
            w = np.log(seconds / a["seconds"]) / np.log(b["seconds"] / a["seconds"])
            f = np.exp((1 - w) * np.log(a["flip"]) + w * np.log(b["flip"]))
            return (f"; Cycles in that time {f:.3f} (log-log between its {a['samples']} and "
                    f"{b['samples']} samples)")
    return f"; every Cycles bake here was faster than gi's ({rows[-1]['seconds']:.1f} s)"


def cycles_lines(c: dict) -> list[str]:
    """bench-bake.md's Cycles paragraph and table."""
    rows = c["rows"]
    beaten = [r for r in rows if r["flip"] <= c["gi_flip"]]
    lines = ["", f"Blender {c['version']} Cycles on the same atlas (`scripts/cycles_bake.py`: "
             "DIFFUSE pass, direct + indirect, CPU, every thread, no denoiser, Lambert surfaces, "
             "one-sided emitters), each renderer against its own converged bake (Cycles "
             f"{c['reference_samples']} samples, {c['reference_seconds']:.0f} s; gi as above): "
             f"mean texel error over the same {c['texels']} texels, and mean FLIP between "
             "gi-view renders of two views (gi.output.perceptual; Cycles' lightmap through gi's "
             "own dilation and seam stitching). Seconds: the bake alone, Blender's start and "
             "glTF import left out, as gi's are. The two converged answers agree to a median "
             f"ratio of {c['agreement']:.3f} (Cycles / gi), FLIP {c['references_flip']:.3f} "
             "between their renders.", "",
             "| Cycles samples | seconds | mean texel error | less the reference's noise | "
             "FLIP |", "|---|---|---|---|---|"]
    lines += [f"| {r['samples']} | {r['seconds']:.1f} | {100 * r['error']:.2f}% | "
              f"{100 * r['own']:.2f}% | {r['flip']:.3f} |" for r in rows]
    lines += ["", f"gi at {100 * c['gi_error']:.2f}% (its reference's noise left in) in "
              f"{c['gi_seconds']:.2f} s; Cycles would take {c['cycles_at_gi_error']:.1f} s for "
              "that error (its nearest point, error ~ 1/sqrt(samples)): **gi / Cycles = "
              f"{c['gi_seconds'] / c['cycles_at_gi_error']:.3f}** (target <= 0.1).", "",
              "By FLIP at equal time: gi's " + f"{c['gi_flip']:.3f} in {c['gi_seconds']:.2f} s"
              + flip_at_time(rows, c["gi_seconds"]) + (
                  f"; Cycles first reaches gi's FLIP at {min(r['samples'] for r in beaten)} "
                  f"samples ({min(r['seconds'] for r in beaten):.1f} s)." if beaten else
                  "; no Cycles bake here reaches gi's FLIP.")]
    return lines
