"""FLIP between rendered views of a bake and of its reference (gi.output.perceptual): the
views' cameras by their closed form, the wrapper's zero and order, and one exposure for both
renders (the reference's), so that only the lightmaps can differ."""

import json
import shutil

import numpy as np
import pytest

from gi.output.perceptual import FlipJudge, flip, views

from gi_cli import run_gi


def test_the_views_pan_about_the_vertical_through_the_eye():
    eye, target = np.array([1.0, 1.5, 2.0]), np.array([1.0, 0.5, -1.0])
    for (e, t), deg in zip(views(eye, target, (-30.0, 90.0)), (-30.0, 90.0)):
        assert np.array_equal(e, eye)
        d0, d1 = target - eye, t - eye
        assert d1[1] == d0[1] and np.isclose(np.hypot(d1[0], d1[2]), np.hypot(d0[0], d0[2]))
        # the horizontal direction turned by deg about +Y (x towards -z for a positive turn)
        a = np.radians(deg)
        assert np.allclose(d1[[0, 2]], [np.cos(a) * d0[0] + np.sin(a) * d0[2],
                                        -np.sin(a) * d0[0] + np.cos(a) * d0[2]])


def test_flip_is_zero_for_the_same_image_and_grows_with_the_difference():
    rng = np.random.default_rng(0)
    img = np.clip(rng.normal(128, 30, (64, 64, 3)), 0, 255).astype(np.uint8)
    assert flip(img, img) == 0.0
    scores = [flip(img, np.clip(img + rng.normal(0, s, img.shape), 0, 255).astype(np.uint8))
              for s in (2, 8, 32)]
    assert 0 < scores[0] < scores[1] < scores[2] < 1


@pytest.fixture(scope="module")
def bakes(tmp_path_factory):
    root = tmp_path_factory.mktemp("flip")
    for d in (4, 64):
        r = run_gi("bake", "builtin:cornell", "--resolution", "32", "--directions", str(d),
                   "--bounces", "1", "--no-preview", "--quiet", "-o", root / f"d{d}",
                   timeout=300)
        assert r.returncode == 0, r.stderr
    return root


def test_the_reference_exposure_renders_both(bakes, tmp_path):
    # the same bake with another exposure in its report: rendered at the reference's, the
    # views are the same pixels, FLIP 0; a noisier bake scores above 0
    judge = FlipJudge(bakes / "d64", tmp_path / "renders")
    twin = tmp_path / "twin"
    shutil.copytree(bakes / "d64", twin)
    report = json.loads((twin / "report.json").read_text())
    report["camera"]["exposure"] *= 4
    (twin / "report.json").write_text(json.dumps(report))
    assert judge.judge(twin, "twin")["flip_mean"] == 0.0
    noisy = judge.judge(bakes / "d4", "d4")
    assert noisy["flip_mean"] > 0 and len(noisy["flip_views"]) == 2
