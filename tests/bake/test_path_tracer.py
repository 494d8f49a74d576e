"""gi against an independent path tracer: Mitsuba 3's irradiance meters on the Cornell box
(tests/data/mitsuba_cornell.json, made by scripts/bench_accuracy.py with 2M samples a point,
each with its standard error). gi's baked irradiance at those points, floors, walls, box tops,
the ceiling and points 5 mm from contacts, must lie within four combined standard errors: its
own calibrated estimate (error.exr) and the reference's. That tests the traced path, MIS, the
bounces and the error estimate against a truth gi did not make."""

import json
from pathlib import Path

import numpy as np

from gi.bake import BakeSettings, bake
from gi.core.color import LUMINANCE
from gi.output.folder import BakeFolder
from gi.output.sample import sample_image
from gi.output.write import write_bake_outputs
from gi.scene.file import load_scene

REFERENCE = Path(__file__).parents[1] / "data" / "mitsuba_cornell.json"
Z = 4.0  # four standard errors: 16 points all inside holds with 99.9% for a true estimate


def test_cornell_agrees_with_mitsuba_within_the_stated_error(rt, tmp_path):
    ref = json.loads(REFERENCE.read_text())
    pts = np.array([p["position"] for p in ref["points"]])
    e_ref = np.array([p["E"] for p in ref["points"]]) @ LUMINANCE
    se_ref = np.array([p["stderr"] for p in ref["points"]]) @ LUMINANCE
    scene = load_scene(ref["scene"])
    result = bake(rt, scene, BakeSettings(directions=64))
    write_bake_outputs(rt, result, tmp_path / "bake")
    folder = BakeFolder(tmp_path / "bake")
    e = sample_image(folder, pts, "lightmap")[0] @ LUMINANCE
    rel_se = sample_image(folder, pts, "error")[0][:, 0]  # gi's relative standard error
    allowed = Z * np.sqrt((rel_se * e) ** 2 + se_ref ** 2)
    off = np.abs(e - e_ref)
    labels = [p["label"] for p in ref["points"]]
    bad = [f"{lab}: gi {a:.4g}, Mitsuba {b:.4g} (allowed {c:.2g})"
           for lab, a, b, c, d in zip(labels, e, e_ref, allowed, off > allowed) if d]
    assert not bad, bad
    assert np.all(rel_se > 0)  # a zero estimate would make the check vacuous
