"""--denoise: OIDN's lightmap filter chart by chart lowers the error against a converged bake
and never carries one chart's light into another."""

import json

import numpy as np

from gi.bake import BakeSettings, bake
from gi.bake.denoise import denoise_lightmap
from gi.scene.builtin import load_builtin

from gi_cli import run_gi


def test_denoising_lowers_the_error_against_a_converged_bake(rt):
    scene = load_builtin("builtin:cornell")
    base = dict(resolution=96, bounces=3)
    ref = bake(rt, scene, BakeSettings(**base, directions=2048, light_samples=256))
    truth = ref.image(ref.irradiance)
    # the gather's directions alone (no lit-surface samples, which take a third of its error
    # here): the input this test was made for, as noisy as 16 directions leave it
    noisy = bake(rt, scene, BakeSettings(**base, directions=16, light_samples=4,
                                         lit_samples=0))
    m = noisy.atlas.mask
    chart = noisy.atlas.layout.chart[np.maximum(noisy.atlas.triangle, 0)]
    raw = noisy.image(noisy.irradiance, dilated=True)
    clean = denoise_lightmap(raw, m, chart, noisy.settings.padding + 1)

    def error(img):
        return np.abs(img - truth)[m].mean() / truth[m].mean()

    # the reference's own error (2048 directions) is ~10x below the noisy bake's (16), so
    # a halving is the filter's doing, not the reference's noise
    assert error(clean) < 0.5 * error(raw), (error(raw), error(clean))
    assert np.all(np.isfinite(clean)) and clean.min() >= 0


def test_no_chart_bleeds_into_another(rt):
    # two charts side by side: a noisy one around 1 and a flat one at 50
    rng = np.random.default_rng(3)
    h, w = 32, 64
    mask = np.zeros((h, w), bool)
    mask[4:28, 4:30] = mask[4:28, 31:60] = True
    chart = np.zeros((h, w), int)
    chart[:, 31:] = 1
    img = np.zeros((h, w, 3), np.float32)
    img[:, :31] = rng.gamma(4.0, 0.25, (h, 31, 1))
    img[:, 31:] = 50.0
    out = denoise_lightmap(img * mask[..., None], mask, chart, 2)
    a = mask & (chart == 0)
    # one texel from the bright chart, the dim one is no brighter than in its middle
    assert out[a].mean() < 1.2
    assert out[4:28, 29].mean() < 1.5 * out[4:28, 10:20].mean()
    assert np.allclose(out[mask & (chart == 1)], 50.0, rtol=0.02)


def test_denoise_from_the_cli(tmp_path):
    out = tmp_path / "bake"
    r = run_gi("bake", "builtin:cornell", "-o", str(out), "--resolution", "48", "--directions",
               "16", "--bounces", "1", "--denoise", "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    methods = json.loads((out / "report.json").read_text())["methods"]
    assert methods["denoise"]["ran"] and methods["leak_guard"] is not None
