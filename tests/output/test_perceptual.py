"""FLIP between rendered views of a bake and of its reference (gi.output.perceptual): the
views' cameras by their closed form, the wrapper's zero and order, one exposure for both
renders (the reference's), so that only the lightmaps can differ, and a reference made as the
mean of bakes."""

import json
import shutil

import numpy as np
import pytest

from gi.output.folder import BakeFolder
from gi.output.perceptual import FlipJudge, flip, mean_bake, views
from gi.probes.grid import ProbeSet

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


def test_a_mean_reference_holds_the_mean_of_what_gi_view_reads(bakes, tmp_path):
    # two bakes of one scene, each given probes of its own (builtin:cornell has none)
    folders, coeffs = [], []
    rng = np.random.default_rng(7)
    for d in (4, 64):
        shutil.copytree(bakes / f"d{d}", tmp_path / f"d{d}")
        coeffs.append(rng.normal(size=(3, 9, 3)))
        BakeFolder(tmp_path / f"d{d}").write_probes(ProbeSet(
            np.eye(3), coeffs[-1], np.zeros(3, bool), ["a", "b", "c"], 2))
        folders.append(BakeFolder(tmp_path / f"d{d}"))
    mean = BakeFolder(mean_bake([f.path for f in folders], tmp_path / "mean"))
    for name in ("lightmap", "direct"):
        want = (folders[0].image(name).astype(np.float64) + folders[1].image(name)) / 2
        # float32 EXRs: the float32 sum rounds once (2^-24 relative), halving is exact
        assert np.allclose(mean.image(name), want, rtol=2.0 ** -23, atol=0)
    assert np.array_equal(mean.image("albedo"), folders[0].image("albedo"))
    assert np.allclose(mean.probes().coeffs, (coeffs[0] + coeffs[1]) / 2, rtol=1e-15, atol=0)
