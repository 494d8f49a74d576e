"""gi-view (headless EGL): the SH sphere shows E(n) = sum L_lm A_lm(n) at each pixel's normal."""

import json
import subprocess
import sys

import numpy as np
import pytest

from gi.core.runtime import get_runtime
from gi.envmap.layout import Layout
from gi.envmap.load import sky
from gi.envmap.preview import tonemap
from gi.sh.environment import compute_sh, write_sh_outputs
from gi.sh.irradiance import irradiance_f64

from gi_cli import run_view


@pytest.fixture(scope="module")
def sh_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sh")
    env = sky(Layout("equirect", 64), sun_radiance=2e3, sun_cos_radius=0.99,
              sun_direction=(0.5, 0.6, 0.6))
    rt = get_runtime()
    write_sh_outputs(rt, compute_sh(rt, env, 2, "none"), folder, alm_size=64)
    return folder


def _sphere_normals(camera, w, h):
    """Normal at each pixel's ray-unit-sphere hit (float64), and which pixels hit well inside."""
    origin, d = camera.rays(w, h)
    b = d @ origin
    disc = b * b - (origin @ origin - 1.0)
    hit = disc > 0
    t = -b - np.sqrt(np.maximum(disc, 0))
    n = origin + t[..., None] * d
    # away from the silhouette, where a pixel covers both sphere and background
    inner = hit & (-(d * n).sum(-1) > 0.2)
    return n, inner


def _screenshot(folder, out, size, camera: str | None = None):
    """gi-view --screenshot in a child process (Mesa's LLVM and PoCL's must not share one)."""
    cmd = [sys.executable, "-c", "import gi_entry; gi_entry.view()", str(folder),
           "--screenshot", str(out), "--size", f"{size[0]},{size[1]}"]
    if camera:
        cmd += ["--camera", camera]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_sphere_pixels_are_the_tone_mapped_irradiance(sh_folder, tmp_path):
    from PIL import Image

    from gi.viewer.camera import Camera
    from gi.viewer.sh_sphere import load_sh_scene

    w, h = 160, 120
    cam = Camera((0.4, 0.8, 2.8), (0, 0, 0), (0, 1, 0))
    r = _screenshot(sh_folder, tmp_path / "s.png", (w, h), "0.4,0.8,2.8,0,0,0,0,1,0")
    assert r.returncode == 0, r.stderr
    image = np.asarray(Image.open(tmp_path / "s.png").convert("RGB"))
    n, inner = _sphere_normals(cam, w, h)
    scene = load_sh_scene(sh_folder)
    e = irradiance_f64(scene.coeffs, 2, n[inner])
    expected = tonemap(e / np.pi, scene.default_exposure)
    # within 1/255 after tone mapping (the bound); A_lm is bilinear on a 64^2 map.
    assert np.abs(image[inner].astype(int) - expected.astype(int)).max() <= 1
    assert expected.std() > 10  # the test image is not flat: the sun side is brighter
    assert np.all(image[~hit_with_margin(cam, w, h)] == 0)  # background stays black


def hit_with_margin(camera, w, h):
    """Pixels whose centre ray passes within 0.05 of the sphere (the rest must be background)."""
    origin, d = camera.rays(w, h)
    b = d @ origin
    return b * b - (origin @ origin - 1.0) > -0.1


def test_gi_view_screenshot_cli(sh_folder, tmp_path):
    out = tmp_path / "shot.png"
    r = _screenshot(sh_folder, out, (64, 48))
    assert r.returncode == 0, r.stderr
    from PIL import Image

    assert Image.open(out).size == (64, 48)


def test_folder_without_outputs_is_one_line(tmp_path):
    r = run_view(str(tmp_path), "--screenshot", str(tmp_path / "x.png"), timeout=120)
    assert r.returncode == 1
    assert len(r.stderr.strip().splitlines()) == 1 and "no lightmap.exr" in r.stderr


def test_broken_sh_json_is_one_line(sh_folder, tmp_path):
    import shutil

    shutil.copy(sh_folder / "alm_rgba.exr", tmp_path)
    (tmp_path / "sh.json").write_text(json.dumps({"lmax": 2, "coefficients": [[1, 2]]}))
    from gi.core.errors import GiError
    from gi.viewer.sh_sphere import load_sh_scene

    with pytest.raises(GiError, match="sh.json"):
        load_sh_scene(tmp_path)


def _hand_made_bake(folder, irradiance=2.0, albedo=0.6, exposure=1.5):
    """A bake folder written by hand: one 2 x 2 m plane facing +Y with a constant lightmap."""
    from gi.core.fileio import write_exr, write_json_atomic

    folder.mkdir(parents=True, exist_ok=True)
    tri_pos = np.array([[[-1, 0, -1], [1, 0, 1], [1, 0, -1]],
                        [[-1, 0, -1], [-1, 0, 1], [1, 0, 1]]], np.float32)
    tri_uv = np.array([[[0, 0], [8, 8], [8, 0]], [[0, 0], [0, 8], [8, 8]]], np.float32)
    np.savez(folder / "texels.npz", tri_pos=tri_pos, tri_uv=tri_uv, width=8, height=8,
             texel=np.arange(64), position=np.zeros((64, 3), np.float32),
             triangle=np.zeros(64, np.int32))
    full = np.full((8, 8, 3), irradiance, np.float32)
    for name, img in (("lightmap", full), ("direct", full * 0.5),
                      ("albedo", np.full((8, 8, 3), albedo, np.float32)),
                      ("emission", np.zeros((8, 8, 3), np.float32)),
                      ("chart", np.zeros((8, 8, 1), np.float32))):
        write_exr(folder / f"{name}.exr", img)
    write_json_atomic(folder / "report.json", {"camera": {"eye": [0, 2, 0.01], "target":
                                                          [0, 0, 0], "exposure": exposure}})
    return folder


@pytest.mark.parametrize("mode,factor", [("full", 1.0), ("direct", 0.5), ("lightmap", None)])
def test_constant_lightmap_gives_the_expected_pixels(tmp_path, mode, factor):
    from PIL import Image

    folder = _hand_made_bake(tmp_path / "plane")
    r = _screenshot(folder, tmp_path / "p.png", (64, 48)) if mode == "full" else \
        run_view(str(folder), "--screenshot", str(tmp_path / "p.png"), "--size", "64,48", "--mode",
                 mode, timeout=120)
    assert r.returncode == 0, r.stderr
    image = np.asarray(Image.open(tmp_path / "p.png").convert("RGB")).astype(int)
    radiance = 2.0 / np.pi * (0.6 * factor if factor is not None else 1.0)
    expected = tonemap(np.full((1, 3), radiance), 1.5)[0].astype(int)
    centre = image[16:32, 24:40].reshape(-1, 3)  # the plane fills the middle of the view
    assert np.abs(centre - expected).max() <= 1


def test_the_early_started_preview_renders_when_told_and_leaves_when_not(sh_folder, tmp_path):
    # gi-bake starts gi-view before the bake ends (gi.output.preview): told, it renders the
    # same image as a plain screenshot; cancelled (the bake failed), it exits writing nothing
    from gi.output.preview import PreviewRender

    plain, early, never = tmp_path / "plain.png", tmp_path / "early.png", tmp_path / "no.png"
    assert run_view(sh_folder, "--screenshot", plain).returncode == 0
    render = PreviewRender(sh_folder, early)
    render.render()
    assert early.read_bytes() == plain.read_bytes()
    cancelled = PreviewRender(sh_folder, never)
    cancelled.cancel()
    assert cancelled.proc.returncode == 0 and not never.exists()


def test_what_the_preview_is_told_to_draw_is_all_gi_view_reads(tmp_path):
    # gi-bake tells its preview to draw once gi.output.folder.VIEWED and the texels, report,
    # probes and dynamic meshes are written, before the rest: a folder of those alone must
    # draw the same picture as the whole bake
    import shutil

    from gi.output.folder import DYNAMIC, PROBES, REPORT, TEXELS, VIEWED
    from gi_cli import run_gi

    whole, part = tmp_path / "whole", tmp_path / "part"
    r = run_gi("bake", "builtin:room", "--resolution", "48", "--directions", "8", "--bounces",
               "1", "-o", whole, "--no-preview", "--quiet")
    assert r.returncode == 0, r.stderr
    part.mkdir()
    for name in [f"{v}.exr" for v in VIEWED] + [TEXELS, REPORT, PROBES, DYNAMIC]:
        if (whole / name).exists():
            shutil.copy(whole / name, part / name)
    assert (part / PROBES).exists() and len(list(part.iterdir())) < len(list(whole.iterdir()))
    shots = [tmp_path / f"{f.name}.png" for f in (whole, part)]
    for folder, png in zip((whole, part), shots):
        r = run_view(folder, "--screenshot", png, "--size", "96,72")
        assert r.returncode == 0, r.stderr
    assert shots[0].read_bytes() == shots[1].read_bytes()
