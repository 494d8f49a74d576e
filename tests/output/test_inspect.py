"""gi-bake inspect: what it colours by, and that it draws off-screen."""

import numpy as np
import pytest

from gi.output.inspect import (InspectedBake, Scale, colour_image, probe_irradiance, quantity,
                               value_scale)

from gi_cli import run_gi


def _folder(lum: np.ndarray, err: np.ndarray) -> InspectedBake:
    h, w = lum.shape
    return InspectedBake(np.zeros((1, 3, 3)), np.zeros((1, 3, 2)), w, h, np.arange(h * w),
                         np.repeat(lum[..., None], 3, axis=2), err, np.zeros((h, w)),
                         np.zeros(3), np.ones(3))


def test_quantities_are_the_bakes_numbers():
    lum = np.array([[1.0, 4.0], [0.5, 2.0]])
    err = np.array([[0.1, 0.2], [0.0, 0.05]])
    b = _folder(lum, err)
    assert np.allclose(quantity(b, "irradiance"), lum)  # grey E: luminance = E
    assert np.allclose(quantity(b, "error"), err)
    assert np.allclose(quantity(b, "variance"), (err * lum) ** 2)  # sigma = (sigma / E) E


def test_rejected_marks_the_leak_guards_texels():
    b = _folder(np.ones((2, 3)), np.zeros((2, 3)))
    b.rejected = np.array([False, True, False, False, False, True])
    assert quantity(b, "rejected").tolist() == [[0, 1, 0], [0, 0, 1]]
    assert value_scale(quantity(b, "rejected"), b.texel, "rejected") == Scale(0.0, 1.0, False)


def test_scales_map_their_ends_to_the_colour_maps_ends():
    lin = Scale(0.0, 2.0, False)
    assert np.allclose(lin.unit(np.array([-1.0, 0.0, 1.0, 2.0, 3.0])), [0, 0, 0.5, 1, 1])
    log = Scale(0.01, 100.0, True)
    assert np.allclose(log.unit(np.array([0.0, 0.01, 1.0, 100.0])), [0, 0, 0.5, 1])
    v = np.concatenate([np.full(995, 1.0), np.full(5, 1e6)])  # hot texels set no range
    assert value_scale(v, np.arange(1000), "error").hi == 1.0


def test_chart_colours_tell_neighbouring_charts_apart():
    ids = np.array([[0, 1, 2, 3], [4, 5, 6, -1]], float)
    rgb = colour_image(ids, "charts", Scale(0, 1, False)).reshape(-1, 3)
    assert len({tuple(c) for c in rgb[:7]}) == 7


def test_probe_sphere_of_a_uniform_sky_is_pi_L():
    # L_00 = sqrt(4 pi) L for constant radiance L; E(n) = pi L at every normal (eq. 8)
    coeffs = np.zeros((9, 3))
    coeffs[0] = np.sqrt(4 * np.pi) * 0.7
    n = np.random.default_rng(1).normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.allclose(probe_irradiance(coeffs, 2, n), np.pi * 0.7, rtol=1e-12)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    out = tmp_path_factory.mktemp("inspect") / "room"
    r = run_gi("bake", "builtin:room", "--resolution", "96", "--directions", "8", "-o", str(out),
            "--quiet")
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("show", ["irradiance", "error", "variance", "charts", "probes",
                                  "rejected"])
def test_inspect_renders_off_screen(baked, tmp_path, show):
    from PIL import Image

    png = tmp_path / f"{show}.png"
    r = run_gi("inspect", str(baked), "--show", show, "--screenshot", str(png), "--size", "320,240")
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (240, 320, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # a coloured scene, not a blank


def test_inspect_bad_input_is_one_line(tmp_path, baked):
    for args in (["inspect", str(tmp_path), "--screenshot", str(tmp_path / "a.png")],
                 ["inspect", str(baked), "--screenshot", str(tmp_path / "a.jpg")]):
        r = run_gi(*args)
        assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    (baked / "probes.json").rename(baked / "probes.moved")
    try:
        r = run_gi("inspect", str(baked), "--show", "probes", "--screenshot", str(tmp_path / "p.png"))
        assert r.returncode != 0 and "no probes.json" in r.stderr
    finally:
        (baked / "probes.moved").rename(baked / "probes.json")
