#!/usr/bin/env python
"""Make docs/bench-accuracy.md: gi's baked irradiance at points against an independent path
tracer's (Mitsuba 3, scripts/mitsuba_reference.py), on the Cornell box (the published data in
metres, Le = (17, 12, 4)) and builtin:room (sun, gradient sky, a window), at points on floors,
walls, box tops and ceilings, some a few millimetres from a contact.

gi bakes each scene at its defaults and more finely (BAKES) through the CLI a user runs
(`gi-bake bake`, then `gi-bake sample` at the points); the table gives each point's relative
error (of the luminance; the worst channel beside it) and each bake's time. Mitsuba's answers
are kept in tests/data/mitsuba_<scene>.json with their standard errors (made once, then reused:
--rerender makes them again).

    .venv/bin/pip install mitsuba
    .venv/bin/python scripts/bench_accuracy.py --write docs/bench-accuracy.md
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import command_line, publish  # noqa: E402
from mitsuba_reference import Meter, irradiance, on_surface  # noqa: E402

from gi.core.color import LUMINANCE  # noqa: E402
from gi.core.fileio import write_text_atomic  # noqa: E402
from gi.output.folder import BakeFolder  # noqa: E402
from gi.scene.file import load_scene  # noqa: E402

MM = 1e-3

# (label, a point on or near the surface in metres); each goes to the nearest static surface.
# Near-contact points sit 5 mm from the wall or box face that meets the floor there.
POINTS = {
    "builtin:cornell": [
        ("floor, front left", (0.15, 0, 0.03)),
        ("floor, front right", (0.45, 0, 0.12)),
        ("floor, between the boxes", (0.20, 0, 0.40)),
        ("floor, back right corner", (0.52, 0, 0.52)),
        ("floor, 5 mm from the tall box", None),  # made below from the box's face
        ("floor, 5 mm from the short box", None),
        ("floor, 5 mm from the red wall", (0.5465, 0, 0.30)),
        ("short box top", (0.186, 0.165, 0.168)),
        ("tall box top", (0.368, 0.330, 0.351)),
        ("tall box, front face", None),
        ("back wall", (0.278, 0.30, 0.5592)),
        ("back wall, 5 mm above the floor", (0.12, 0.005, 0.5592)),
        ("red wall", (0.554, 0.30, 0.28)),
        ("green wall", (0.0, 0.30, 0.28)),
        ("ceiling, beside the light", (0.45, 0.5488, 0.45)),
        ("ceiling, corner", (0.03, 0.5488, 0.53)),
    ],
    "builtin:room": [
        ("floor, in the sun", (2.0, 0, 1.5)),
        ("floor, shade, back right", (5.0, 0, 4.0)),
        ("floor, under the table", (3.0, 0, 2.5)),
        ("floor, 5 mm from the left wall", (0.005, 0, 2.5)),
        ("table top", (2.6, 0.75, 2.6)),
        ("sofa seat", (2.0, 0.45, 4.3)),
        ("back wall", (3.0, 1.5, 5.0)),
        ("left wall", (0.0, 1.4, 2.5)),
        ("right wall, above the shelf", (6.0, 2.3, 2.0)),
        ("window wall, beside the window", (1.0, 1.5, 0.0)),
        ("window sill", (3.0, 0.9, -0.1)),
        ("ceiling", (3.0, 2.8, 2.5)),
    ],
}


# The bakes of each scene: defaults, and the one that should be within 2% everywhere. On the
# room, --target-error 0.02 (a 95% interval of 2% at every texel) ran over 17 minutes here
# without finishing, so the table shows fixed 1024- and 4096-direction bakes beside the defaults.
BAKES = {
    "builtin:cornell": [[], ["--target-error", "0.02"]],
    "builtin:room": [[], ["--directions", "1024"], ["--directions", "4096"]],
}


NOTES = [
    "## Reading the tables", "",
    "- The defaults gather sparsely (docs/bake.md, step 4; bench-bake.md has the time it saves",
    "  in one run: 2.3-3.4x at 512^2). Their error is higher where the blend or the noise",
    "  shows: Cornell within 5% at every point (4.9% worst, the dark front of the floor), the",
    "  room not (7.9%, the floor 5 mm from the left wall, a gathered texel whose noise gi",
    "  estimates at 6.2%); every texel gathered, the previous session's run had 2.8% and 4.7%.",
    "  `--target-error 0.02` gathers every texel and is within 2% on Cornell; on the room (2% at",
    "  95% in *every* texel) it did not finish in 17 minutes, so the room has fixed 1024- and",
    "  4096-direction bakes, sparse too: at 1024 every point is within 1.5%, at 4096 within",
    "  1.1% (every texel gathered: 3.0% and 1.3%). The errors follow gi's own standard errors",
    "  (the parentheses) at every direction count.",
    "- Sunlit floor points agree to 0.2%: the sun's direct light dominates there and both sides",
    "  compute it exactly (Mitsuba's meters cannot hit a light without area, so its direct term",
    "  is added in closed form with Mitsuba's own shadow rays). The window sill is 0.9% low at",
    "  every direction count: the sparse gather's blend over the sill's narrow chart, where the",
    "  sky seen through the window changes fast (every texel gathered: 0.0%, measured apart);",
    "  gi's estimate (the parentheses) covers it.",
    "- Points 5 mm from a contact agree as well as open ones at 1024 and 4096 directions: no",
    "  bias from the texel's sample position, the leak guard, the sparse gather's blend or",
    "  `gi-bake sample`'s interpolation shows at this resolution.",
    "",
]


def _beside_face(a, b, apex_y: float, gap: float) -> tuple[float, float, float]:
    """The point `gap` metres out from the middle of a box's vertical face (floor edge a-b in
    mm, the box's centre on the other side), at height apex_y."""
    a, b = np.array(a, float) * MM, np.array(b, float) * MM
    mid = (a + b) / 2
    n = np.array([-(b - a)[1], (b - a)[0]])
    n /= np.linalg.norm(n)
    return (mid[0] + gap * n[0], apex_y, mid[1] + gap * n[1])


def meters(spec: str) -> list[Meter]:
    scene = load_scene(spec)
    extra = {  # the Cornell blocks' front faces (edges from the published data, outward = +n)
        "floor, 5 mm from the tall box": _beside_face((423, 247), (265, 296), 0.0, 5 * MM),
        "floor, 5 mm from the short box": _beside_face((290, 114), (130, 65), 0.0, 5 * MM),
        "tall box, front face": _beside_face((423, 247), (265, 296), 0.165, 0.0),
    }
    out = []
    for label, point in POINTS[spec]:
        out.append(on_surface(scene, label, extra.get(label, point),
                              half_size=1 * MM if "5 mm" in label else 2 * MM))
    return out


def reference(spec: str, spp: int, batches: int, rerender: bool) -> dict:
    path = ROOT / "tests" / "data" / f"mitsuba_{spec.split(':')[-1]}.json"
    ms = meters(spec)
    if path.is_file() and not rerender:
        ref = json.loads(path.read_text())
        if [m["label"] for m in ref["points"]] == [m.label for m in ms]:
            return ref
    t = time.perf_counter()
    e, se = irradiance(load_scene(spec), ms, spp=spp, batches=batches)
    import mitsuba

    ref = {"scene": spec, "renderer": f"Mitsuba {mitsuba.__version__} scalar_rgb, path, "
           f"max_depth -1, {batches} x {spp} samples per meter; lights without area "
           "in closed form with Mitsuba's shadow rays",
           "seconds": round(time.perf_counter() - t, 1),
           "points": [{"label": m.label, "position": m.position.tolist(),
                       "normal": m.normal.tolist(), "half_size": m.half_size,
                       "E": e[k].tolist(), "stderr": se[k].tolist()}
                      for k, m in enumerate(ms)]}
    write_text_atomic(path, json.dumps(ref, indent=1) + "\n")
    return ref


def gi_bake(spec: str, flags: list[str], points: np.ndarray, tmp: Path) -> tuple[float, np.ndarray,
                                                                               dict]:
    """(seconds, (n, 3) irradiance at the points, report.json) of one `gi-bake bake`."""
    out = tmp / (spec.split(":")[-1] + "".join(f.strip("-") for f in flags))
    exe = str(Path(sys.executable).parent / "gi-bake")
    shutil.rmtree(out, ignore_errors=True)  # a bake from scratch, not "up to date"
    t = time.perf_counter()
    subprocess.run([exe, "bake", spec, "-o", str(out), "--quiet", *flags], check=True)
    seconds = time.perf_counter() - t
    csv = tmp / "points.csv"
    csv.write_text("".join(f"{float(x)!r},{float(y)!r},{float(z)!r}\n" for x, y, z in points))
    run = subprocess.run([exe, "sample", str(out), "--points", str(csv)], capture_output=True,
                         text=True)
    if run.returncode:
        raise SystemExit(f"gi-bake sample: {run.stderr.strip()}")
    rows = run.stdout.split()
    e = np.array([[float(v) for v in r.split(",")[3:6]] for r in rows if r[0].isdigit()
                  or r[0] == "-"])
    return seconds, e, BakeFolder(out).report()


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="*", default=list(POINTS))
    ap.add_argument("--spp", type=int, default=1 << 19, help="Mitsuba samples per meter a batch")
    ap.add_argument("--batches", type=int, default=4)
    ap.add_argument("--rerender", action="store_true", help="render the references again")
    ap.add_argument("--write", help="also write the table to this file")
    ap.add_argument("--keep", help="keep the bake folders in this folder (default: removed)")
    args = ap.parse_args(argv)
    lines = ["# gi against a path tracer: irradiance at points", "",
             "Made by `" + command_line("bench_accuracy.py", argv) + "` on this machine "
             "(PoCL on the CPU). Reference: Mitsuba 3's path tracer (scripts/mitsuba_"
             "reference.py), an irradiance meter (a 4 mm square, 2 mm near contacts) a tenth "
             "of a millimetre above each point; its relative standard error in the table. "
             "Error: gi's luminance against Mitsuba's, signed; the worst channel's magnitude "
             "in brackets.", ""]
    for spec in args.scenes:
        ref = reference(spec, args.spp, args.batches, args.rerender)
        pts = np.array([p["position"] for p in ref["points"]])
        e_ref = np.array([p["E"] for p in ref["points"]])
        se_ref = np.array([p["stderr"] for p in ref["points"]])
        lum_ref = e_ref @ LUMINANCE
        results = []
        with tempfile.TemporaryDirectory() as tmp:
            for flags in BAKES[spec]:
                name = " ".join(flags) or "defaults"
                seconds, e, report = gi_bake(spec, flags, pts, Path(args.keep or tmp))
                rel = (e @ LUMINANCE - lum_ref) / lum_ref
                worst = np.abs(e - e_ref).max(axis=1) / np.maximum(e_ref.max(axis=1), 1e-300)
                results.append((name, seconds, rel, worst, report))
        lines += [f"## {spec}", "", f"Reference: {ref['renderer']} ({ref['seconds']} s).", "",
                  "| point | Mitsuba E (lum.) | ± | " +
                  " | ".join(f"gi {n}" for n, *_ in results) + " |",
                  "|---|---|---|" + "---|" * len(results)]
        for k, p in enumerate(ref["points"]):
            cells = [f"{r[2][k]:+.1%} ({r[3][k]:.1%})" for r in results]
            lines.append(f"| {p['label']} | {lum_ref[k]:.4g} | "
                         f"{(se_ref[k] @ LUMINANCE) / lum_ref[k]:.2%} | " + " | ".join(cells)
                         + " |")
        lines += ["", "| bake | time | mean abs error | max abs error | gi's own standard "
                  "error, mean over texels (report.json) |", "|---|---|---|---|---|"]
        for name, seconds, rel, _, report in results:
            est = report["error"]["relative_standard_error_mean"]
            lines.append(f"| {name} | {seconds:.1f} s | {np.abs(rel).mean():.2%} | "
                         f"{np.abs(rel).max():.2%} | {est:.2%} |")
        lines.append("")
    lines += NOTES
    publish("\n".join(lines), args.write)


if __name__ == "__main__":
    main(sys.argv[1:])
