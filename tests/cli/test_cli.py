"""`gi-bake sh`, `devices` and `demo` end to end, including bad input."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from gi.core.fileio import read_image, write_exr
from gi.envmap.layout import Layout, image_to_texels, texels_to_image
from gi.envmap.load import sky
from gi.sh.project import project_f64

from gi_cli import run_entry, run_gi, run_gi_all

REPO = Path(__file__).resolve().parents[2]


def _write_hdr(path, pixels):
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), oiio.ImageSpec(w, h, c, oiio.FLOAT))
    assert out.write_image(np.ascontiguousarray(pixels, np.float32))
    out.close()


@pytest.fixture(scope="module")
def equirect_exr(tmp_path_factory):
    layout = Layout("equirect", 64)
    env = sky(layout, sun_radiance=1e5, sun_cos_radius=0.995)
    path = tmp_path_factory.mktemp("env") / "sky.exr"
    write_exr(path, texels_to_image(env.texels, layout))
    return path, layout, env.texels


def test_sh_writes_every_output(equirect_exr, tmp_path):
    path, layout, texels = equirect_exr
    r = run_gi("sh", path, "--lmax", 3, "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    for name in ("sh.json", "ylm_dw.exr", "alm.exr", "alm_rgba.exr", "preview.png"):
        assert (tmp_path / name).is_file()
    data = json.loads((tmp_path / "sh.json").read_text())
    assert data["lmax"] == 3 and "k = l(l+1)+m" in data["convention"]
    got = np.array(data["coefficients"])
    ref = project_f64(texels, layout, 3)
    assert got.shape == (16, 3)
    assert np.abs(got - ref).max() < 1e-5 * np.abs(ref).max()
    for name in ("ylm_dw.exr", "alm.exr", "alm_rgba.exr"):
        import OpenImageIO as oiio

        pixels = oiio.ImageBuf(str(tmp_path / name)).get_pixels(oiio.FLOAT)
        assert np.all(np.isfinite(pixels))
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_sh_preview_is_exposed_as_the_bake_preview(tmp_path):
    """A constant grey sky L = 5: E/pi = 5 on the irradiance half; the bake's rule (mean
    luminance to 0.8, Reinhard, sRGB) makes that 0.8 / 1.8 -> sRGB 0.6975 -> 178 of 255, and
    sh.json carries Filament's pre-scaled form: sh_0 = 0.282095 L_00."""
    from PIL import Image

    path = tmp_path / "grey.exr"
    write_exr(path, np.full((32, 64, 3), 5.0, np.float32))
    r = run_gi("sh", path, "-o", tmp_path / "sh")
    assert r.returncode == 0, r.stderr
    png = np.asarray(Image.open(tmp_path / "sh" / "preview.png").convert("RGB")).astype(int)
    right = png[:, png.shape[1] // 2 + 8:]
    assert np.abs(right - 178).max() <= 1
    data = json.loads((tmp_path / "sh" / "sh.json").read_text())
    from gi.sh.irradiance import filament_prescaled

    l00 = np.array(data["coefficients"][0])
    np.testing.assert_allclose(data["filament_prescaled"][0], 0.282095 * l00, rtol=1e-5)
    np.testing.assert_allclose(data["filament_prescaled"],
                               filament_prescaled(np.array(data["coefficients"])), rtol=1e-12)


def test_json_flag_prints_only_json(equirect_exr, tmp_path):
    path, _, _ = equirect_exr
    r = run_gi("sh", path, "--json", "--window", "auto", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["window"].startswith("auto") and len(data["coefficients"]) == 9
    assert not list(tmp_path.iterdir())  # --json alone writes no files


@pytest.mark.parametrize("kind,shape", [("cube", (6 * 16, 16)), ("paraboloid", (32, 16))])
def test_other_layouts_are_detected(tmp_path, kind, shape):
    layout = Layout(kind, 16)
    texels = sky(layout).texels
    path = tmp_path / "env.exr"
    write_exr(path, texels_to_image(texels, layout))
    assert read_image(path).shape[:2] == shape
    r = run_gi("sh", path, "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["layout"] == {"kind": kind, "n": 16}
    assert np.allclose(data["coefficients"], project_f64(texels, layout, 2), atol=1e-5)


def test_hdr_input(tmp_path):
    layout = Layout("equirect", 32)
    texels = sky(layout).texels
    path = tmp_path / "sky.hdr"
    _write_hdr(path, texels_to_image(texels, layout))
    r = run_gi("sh", path, "--json")
    assert r.returncode == 0, r.stderr
    stored = image_to_texels(read_image(path), "equirect")  # RGBE-quantised as written
    ref = project_f64(stored, layout, 2)
    assert np.abs(np.array(json.loads(r.stdout)["coefficients"]) - ref).max() < 1e-5


def test_bad_texels_are_repaired_with_a_warning(tmp_path):
    layout = Layout("equirect", 16)
    image = texels_to_image(sky(layout).texels.copy(), layout)
    image[0, 0] = np.nan
    image[1, 1] = np.inf
    image[2, 2, 1] = -5
    path = tmp_path / "bad.exr"
    write_exr(path, image, finite=False)  # bad input on purpose
    r = run_gi("sh", path, "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert "3 texels were NaN, Inf or negative" in r.stderr
    coeffs = np.array(json.loads((tmp_path / "out" / "sh.json").read_text())["coefficients"])
    assert np.all(np.isfinite(coeffs))


def _one_line_error(r, *words):
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gi-bake: error:"), r.stderr
    for w in words:
        assert w in lines[0]


def test_missing_file(tmp_path):
    _one_line_error(run_gi("sh", tmp_path / "nope.exr"), "no such file")


def test_corrupt_file(tmp_path):
    path = tmp_path / "broken.exr"
    path.write_bytes(b"v/1\x01" + os.urandom(300))
    _one_line_error(run_gi("sh", path), "cannot read image")


def test_truncated_file(equirect_exr, tmp_path):
    data = equirect_exr[0].read_bytes()
    path = tmp_path / "cut.exr"
    path.write_bytes(data[: len(data) // 2])
    _one_line_error(run_gi("sh", path), "cut.exr")


def test_unsupported_type(tmp_path):
    path = tmp_path / "env.png"
    path.write_bytes(b"\x89PNG")
    _one_line_error(run_gi("sh", path), "unsupported image type")


def test_shape_that_fits_no_layout(tmp_path):
    path = tmp_path / "odd.exr"
    write_exr(path, np.ones((30, 50, 3), np.float32))
    _one_line_error(run_gi("sh", path), "fits no layout")


def test_lmax_out_of_range(equirect_exr):
    _one_line_error(run_gi("sh", equirect_exr[0], "--lmax", 9), "lmax 9")


def test_devices_lists_the_chosen_one():
    r = run_gi("devices")
    assert r.returncode == 0 and "using " in r.stdout and "* 0:" in r.stdout


def test_demo_runs(tmp_path):
    # the README's main job, at a tenth of its default work (the default bake is exercised by
    # tests/bake/test_path_tracer.py and tests/output/test_determinism.py)
    r = run_gi("demo", "-o", tmp_path / "demo", "--resolution", "128", "--directions", "32")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "demo" / "preview.png").is_file()
    assert str((tmp_path / "demo").resolve()) in r.stderr


def test_pygobject_clash_is_one_line(tmp_path):
    fake = tmp_path / "gi"
    fake.mkdir()
    (fake / "__init__.py").write_text("# PyGObject stand-in\n")
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{REPO}")
    r = run_entry("devices", env=env, cwd=tmp_path, timeout=60)
    assert r.returncode != 0
    assert len(r.stderr.strip().splitlines()) == 1 and "PyGObject" in r.stderr


def test_device_option_before_or_after_the_subcommand():
    for args in (["--device", "0", "devices"], ["devices", "--device", "0"]):
        r = run_gi(*args)
        assert r.returncode == 0 and "using " in r.stdout
    r = run_gi("devices", "--device", "no-such-device")
    assert r.returncode == 1 and "no OpenCL device matches" in r.stderr


def test_progress_off_a_terminal_and_as_json_lines(tmp_path):
    """Off a terminal each pass says one line when it ends; --log json gives scripts one JSON
    object a line with the pass, done/total, elapsed and ETA, and the warnings and notes as
    JSON too: every line of stderr parses."""
    (tmp_path / "floor.obj").write_text("mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 1\n"
                                        "v 0 0 1\nf 1 3 2\nf 1 4 3\n")  # a warning
    (tmp_path / "warm.toml").write_text('scene = "floor.obj"\n[sun]\nelevation = 60\n')
    base = ["--resolution", 48, "--directions", 8, "--bounces", 2]
    text, js, warned = run_gi_all([
        ["bake", "builtin:cornell", *base, "-o", tmp_path / "a"],
        ["bake", "builtin:cornell", *base, "--log", "json"],
        ["bake", tmp_path / "warm.toml", *base, "-o", tmp_path / "c", "--log", "json"]],
        cwd=tmp_path)
    assert warned.returncode == 0, warned.stderr
    warnings = [json.loads(line).get("warning", "") for line in warned.stderr.splitlines()]
    assert any("missing material library" in w for w in warnings), warned.stderr
    assert text.returncode == 0 and js.returncode == 0, (text.stderr, js.stderr)
    passes = [line.split(":")[0] for line in text.stderr.splitlines() if " in " in line
              and "/" in line and not line.startswith("baked")]
    assert passes[:5] == ["atlas", "leak guard", "direct", "trace", "bounce"], text.stderr
    lines = [json.loads(line) for line in js.stderr.splitlines()]  # all of them JSON
    assert any(e.get("info", "").startswith("no -o given") for e in lines)
    events = [e for e in lines if "pass" in e]
    assert {e["pass"] for e in events} >= {"trace", "bounce"}
    last = [e for e in events if e["pass"] == "trace"][-1]
    fields = {"pass", "done", "total", "elapsed_s", "rate_per_s", "eta_s"}  # what scripts read
    assert set(last) == fields and last["done"] == last["total"] > 0


def test_nothing_lands_in_the_current_folder_unannounced(tmp_path):
    """A bake without -o writes SCENE-bake and says so; `sh` without -o writes nothing."""
    layout = Layout("equirect", 8)
    write_exr(tmp_path / "sky.exr", texels_to_image(sky(layout).texels, layout))
    bake, sh = run_gi_all([["bake", "builtin:cornell", "--resolution", 32, "--directions", 4,
                            "--bounces", 0, "--quiet"], ["sh", tmp_path / "sky.exr"]],
                          cwd=tmp_path)
    assert bake.returncode == 0 and sh.returncode == 0, (bake.stderr, sh.stderr)
    assert f"no -o given: writing into {tmp_path / 'cornell-bake'}" in bake.stderr
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == [
        "cornell-bake", "sky.exr"]
    assert "nothing written" in sh.stderr


def test_eta_moves_from_the_plan_to_the_measured_rate(monkeypatch):
    """ETA = w * measured + (1 - w) * (planned - elapsed), w the fraction done."""
    from gi.cli import console

    now = [100.0]
    monkeypatch.setattr(console.time, "perf_counter", lambda: now[0])
    p = console.Console(quiet=False, log="json")
    p.expect("trace", 10.0)
    p.current, p.started, p.done, p.total = "trace", 100.0, 0, 100
    now[0] = 101.0
    assert p.eta() == pytest.approx(9.0)  # nothing done: the plan, less the second gone
    p.done = 50
    now[0] = 102.0  # half done in 2 s: the rate says 2 s more, the plan 8
    assert p.eta() == pytest.approx(0.5 * 2.0 + 0.5 * 8.0)
    p.done = 100
    assert p.eta() == pytest.approx(0.0)
    p.current = "bounce"  # no plan: the rate alone
    p.done, p.total = 1, 4
    assert p.eta() == pytest.approx(2.0 * 3)


def test_a_warning_is_said_once(capsys):
    from gi.cli import console

    say = console.Console(quiet=False)
    for _ in range(3):
        say.warn("mesh 'q': 4 normals are zero")
    say.warn("another")
    assert capsys.readouterr().err.splitlines() == [
        "gi-bake: warning: mesh 'q': 4 normals are zero", "gi-bake: warning: another"]
