"""--visibility peel (paper §6.3): depth layers along global directions give the gather record
that rays give, and both backends converge to the same Cornell box."""

import numpy as np
import pyopencl as cl
import pytest

from gi.atlas.raster import triangle_arrays
from gi.bake import BakeSettings, bake
from gi.bake.peel import PeelSettings, global_directions, peel_record
from gi.core.color import LUMINANCE as LUM
from gi.core.errors import GiError
from gi.scene.builtin import load_builtin
from gi.trace.bvh import trace

from gi_cli import run_gi



def traced_landing(rt, r, directions, eps):
    """(T, N) what a ray along +-d_j (the texel's side) lands on, as gather.cl records it."""
    s, layout = r.samples, r.atlas.layout
    out = np.empty((len(s.texel), len(directions)), np.uint32)
    tri, _, _ = triangle_arrays(r.scene, layout)
    face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    for j, d in enumerate(directions):
        w = np.where((s.geo_normal @ d >= 0)[:, None], d, -d).astype(np.float32)
        h = trace(rt, r.bvh, (s.position + s.geo_normal * eps).astype(np.float32), w)
        col = np.full(len(w), 0xFFFFFFFF, np.uint32)
        hit = h.triangle >= 0
        t = h.triangle[hit]
        bary = np.c_[1 - h.uv[hit].sum(axis=1), h.uv[hit]]
        st = np.einsum("ij,ijk->ik", bary, layout.uv[t])
        x = np.clip(np.floor(st[:, 0]), 0, layout.width - 1)
        y = np.clip(np.floor(st[:, 1]), 0, layout.height - 1)
        front = (np.einsum("ij,ij->i", face[t], w[hit]) < 0) | r.two_sided[t].astype(bool)
        col[hit] = np.where(front, y * layout.width + x, 0xFFFFFFFE).astype(np.uint32)
        col[np.einsum("ij,ij->i", s.normal, w) <= 0] = 0xFFFFFFFE
        out[:, j] = col
    return out


def test_layers_land_where_rays_land(rt):
    r = bake(rt, load_builtin("builtin:cornell"), BakeSettings(resolution=64, directions=4,
                                                                bounces=0))
    tri, _, _ = triangle_arrays(r.scene, r.atlas.layout)
    eps = 1e-5 * r.scene.size
    dirs = global_directions(32, 7)
    rays = traced_landing(rt, r, dirs, eps)
    wrong = []
    for res in (128, 512, 2048):
        p = peel_record(rt, tri, r.samples, r.atlas.layout, r.two_sided, eps, dirs,
                        PeelSettings(res))
        rec = np.empty_like(rays)
        cl.enqueue_copy(rt.queue, rec, p.record)
        assert p.overflow == 0
        wrong.append(np.mean(rec != rays))
    # Rasterised conservatively, every triangle whose projection holds a texel is among the
    # layers of its pixel, so with no layer dropped the layers find exactly what rays find;
    # what differs is a landing texel within float rounding of a texel's or triangle's edge.
    assert max(wrong) < 1e-3, wrong


def test_both_backends_converge_on_the_cornell_box(rt):
    scene = load_builtin("builtin:cornell")
    base = dict(resolution=64, bounces=3, light_samples=64)
    ref = bake(rt, scene, BakeSettings(**base, directions=4096))
    ind_ref = (ref.irradiance - ref.no_bounce) @ LUM
    errors = {}
    for vis in ("rays", "peel"):
        for n in (64, 256, 1024):
            r = bake(rt, scene, BakeSettings(**base, directions=n, visibility=vis,
                                             peel_resolution=256))
            ind = (r.irradiance - r.no_bounce) @ LUM
            errors[vis, n] = np.abs(ind - ind_ref).mean() / ind_ref.mean()
            # unbiased: the mean over the box within 3 standard errors of the per-texel
            # estimate (peel's texels share their directions, so their errors add up, not
            # average out: the mean's error is bounded by the texels' mean standard error)
            se = np.sqrt(r.std_error ** 2 + ref.std_error ** 2).mean()
            assert abs((ind - ind_ref).mean()) <= 3 * se, (vis, n)
    for vis in ("rays", "peel"):  # the Monte Carlo error shrinks as 1/sqrt(N): 4x rays, ~1/2
        assert errors[vis, 1024] < 0.75 * errors[vis, 256] < 0.75 ** 2 * errors[vis, 64]
    assert errors["peel", 1024] < 0.02 and errors["rays", 1024] < 0.02, errors


def test_peel_settings_and_refusals(rt):
    for bad in (dict(visibility="voxels"), dict(peel_resolution=8), dict(peel_layers=0)):
        with pytest.raises(GiError):
            BakeSettings(**bad).check()
    from gi.bake.adaptive import bake_to_target

    with pytest.raises(GiError, match="BakeSettings.visibility"):
        bake_to_target(rt, load_builtin("builtin:cornell"),
                       BakeSettings(resolution=32, visibility="peel"), 0.1)


def test_too_few_layers_are_counted(rt):
    r = bake(rt, load_builtin("builtin:cornell"),
             BakeSettings(resolution=32, directions=16, bounces=1, visibility="peel",
                          peel_resolution=64, peel_layers=1))
    assert r.peel_overflow > 0
    assert np.all(np.isfinite(r.irradiance))


def test_the_paper_methods_from_the_cli(tmp_path):
    import json

    out = tmp_path / "bake"
    r = run_gi("bake", "builtin:room", "-o", str(out), "--resolution", "128", "--directions", "16",
               "--bounces", "1", "--shadows", "map", "--shadow-map-resolution", "512",
               "--visibility", "peel", "--peel-resolution", "128", "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    rep = json.loads((out / "report.json").read_text())
    assert rep["methods"]["shadows"] == "map" and rep["methods"]["visibility"] == "peel"
    assert rep["methods"]["peel"]["resolution"] == 128
    assert rep["passes"]["trace"]["rays"] == 0  # depth layers, no gather rays
    bad = run_gi("bake", "builtin:room", "-o", str(tmp_path / "x"), "--peel-resolution", "3",
                 "--visibility", "peel", timeout=300)
    assert bad.returncode != 0 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
