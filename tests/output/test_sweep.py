"""Sweeps (what accuracy costs in time) and calibrated error estimates."""

import json
import subprocess
import sys

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.bake.plan import make_plan
from gi.core.errors import GiError
from gi.output.sweep import analytic_reference, converged_settings, errors, pareto, parse_vary
from gi.scene.builtin import load_builtin

from gi_cli import run_gi


def test_parse_vary():
    assert parse_vary(["directions=16,64", "bounces=0,auto"]) == {
        "directions": [16, 64], "bounces": [0, "auto"]}
    for bad in ("samples=1", "directions=", "directions=a"):
        with pytest.raises(GiError, match="vary"):
            parse_vary([bad])
    assert parse_vary(["visibility=rays,peel", "shadow-map-resolution=512"]) == {
        "visibility": ["rays", "peel"], "shadow_map_resolution": [512]}


def test_sweep_of_the_shadow_method(tmp_path):
    """A 50 klx sun above and behind the Cornell box (whose one opening faces the other way):
    both shadow methods must keep every bit of it out (a lone plane would not do: nothing
    shadows it, so the planner traces no shadow and both rows would be the same unshadowed
    bake). The reference is the box without the sun."""
    ref = tmp_path / "ref"
    r = run_gi("bake", "builtin:cornell", "--resolution", "32", "--directions", "256",
               "--bounces", "1", "-o", str(ref), "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    scene = tmp_path / "sunny.toml"
    scene.write_text('scene = "builtin:cornell"\n[sun]\ndirection = [0.05, -1, -0.05]\n'
                     'irradiance = 50000\n')
    out = tmp_path / "sweep"
    r = run_gi("sweep", scene, "--resolution", "32", "--vary", "shadows=rays,map",
               "--directions", "64", "--bounces", "1", "--reference", str(ref), "-o", str(out),
               "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    rows = json.loads((out / "sweep.json").read_text())["rows"]
    assert [row["shadows"] for row in rows] == ["rays", "map"]
    # the Cornell light is ~10 lx on the floor: a leak of the sun's 50,000 would be a factor
    # 1000; what remains is the 64-direction bake's noise against the reference (a few %)
    assert rows[0]["rel_mean"] < 0.1, rows
    # the map row really used the map (one shadow ray per texel fewer: the sun's) and keeps
    # the sun out as well (it did not at the box's silhouette before empty map pixels were
    # left out of the filter: tests/trace/test_shadow_map.py)
    assert rows[0]["rays"] > rows[1]["rays"] and rows[1]["rel_mean"] < 0.1, rows
    bad = run_gi("sweep", "builtin:cornell", "--vary", "shadows=rays,stencil", "-o",
                 str(tmp_path / "x"), timeout=300)
    assert bad.returncode != 0 and "stencil" in bad.stderr


def test_the_reference_converges_in_every_sampled_dimension():
    # a reference bake with a bake's own shadow rays a texel carries a sun edge's sampling
    # error as large as the bakes it judges; it takes 4x theirs (or the directions), and one
    # ray (a point-sampled hard edge, another quantity) stays one
    base = BakeSettings(light_samples=16)
    strong = converged_settings(base, 4096)
    assert (strong.directions, strong.light_samples, strong.shadow_samples) == (4096, 4096, 4096)
    assert converged_settings(BakeSettings(shadow_samples=1024), 64).shadow_samples == 4096
    assert converged_settings(BakeSettings(shadow_samples=1), 4096).shadow_samples == 1


def test_pareto_front():
    rows = [{"seconds": 1, "rel_mean": 0.5}, {"seconds": 2, "rel_mean": 0.1},
            {"seconds": 3, "rel_mean": 0.2}, {"seconds": 4, "rel_mean": 0.01}]
    assert pareto(rows) == [0, 1, 3]


@pytest.mark.parametrize("spec,settings", [
    # the paper's eq. 11 estimator under a uniform sky: pure Monte Carlo noise, no bias
    ("builtin:plane-sky?light=sky", dict(directions=32, estimator="uniform")),
    # area-light sampling in the integrating sphere, direct light only
    ("builtin:sphere-interior?albedo=0.5&subdivisions=2", dict(directions=16, light_samples=16)),
])
def test_error_estimates_are_calibrated(rt, spec, settings):
    # the true error lies inside the reported 95% interval for at least 90% of texels
    scene = load_builtin(spec)
    s = BakeSettings(resolution=64, bounces=0, **settings)
    r = bake(rt, scene, s, plan=make_plan(scene, s, all_effects=True))
    exact = analytic_reference(spec)(r.samples.position.astype(float))
    if "sphere" in spec:  # bounces = 0: light has bounced once, L = Le (1 + rho)
        exact = np.full(len(exact), np.pi * 1.0)
    err = errors(r.irradiance, exact, r.std_error)
    assert err["inside_95"] >= 0.9
    assert np.all(r.std_error > 0)  # a real estimate, not a zero that hides the noise


def test_sweep_command(tmp_path):
    out = tmp_path / "sweep"
    r = run_gi("sweep", "builtin:plane-sky?light=point&intensity=50&height=1", "--resolution",
               "32", "--vary", "directions=4,8", "--vary", "bounces=0,1", "-o", str(out),
               "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "sweep.json").read_text())
    assert data["reference"] == "analytic" and len(data["rows"]) == 4
    for row in data["rows"]:
        assert row["rel_max"] < 1e-3  # a point light over a plane is exact but for the offset
        assert "flip_mean" not in row  # a closed form is no bake to render
    assert (out / "sweep.csv").is_file() and (out / "pareto.png").stat().st_size > 1000
    assert "rel_mean" in r.stdout



def test_sweep_lmax_matches_the_truncated_closed_form(rt):
    # A gradient sky L = h (1 - mu) + z mu over the upper hemisphere, seen by an up-facing
    # plane: E = pi (h + 2 z) / 3. Its SH irradiance at lmax 0 is pi x the sphere mean,
    # pi (h + z) / 4; lmax 1 adds A_1 L_10 Y_10(up) = pi (h / 6 + z / 3); A_l = 0 for odd
    # l > 1, so lmax 3 equals lmax 2. The projection's quadrature error is ~1e-5.
    from gi.output.sweep import sweep

    spec = "builtin:plane-sky?zenith=2&horizon=0.5"
    h, z = 0.5, 2.0
    exact = np.pi * (h + 2 * z) / 3
    rows, ref = sweep(rt, spec, lambda: load_builtin(spec), BakeSettings(resolution=16),
                      {"lmax": [0, 1, 2, 3, 8]})
    assert ref == "analytic"
    rel = [r["rel_mean"] for r in rows]
    assert rel[0] == pytest.approx(1 - np.pi * (h + z) / 4 / exact, abs=1e-4)
    assert rel[1] == pytest.approx(1 - np.pi * ((h + z) / 4 + h / 6 + z / 3) / exact, abs=1e-4)
    assert rel[2] == pytest.approx(rel[3], abs=1e-6) and rel[4] < rel[2] < rel[1]
    assert all(r["rays"] == 0 for r in rows)  # unoccluded: integrated through its SH, no rays


def test_sweep_lmax_refused_where_it_changes_nothing(rt):
    from gi.output.sweep import sweep

    spec = "builtin:cornell"
    with pytest.raises(GiError, match="lmax changes nothing"):
        sweep(rt, spec, lambda: load_builtin(spec), BakeSettings(resolution=16), {"lmax": [1]})


def test_sweep_against_an_earlier_bake(tmp_path):
    spec = "builtin:plane-sky?light=point&intensity=50&height=1"
    ref = tmp_path / "ref"
    args = [sys.executable, "-m", "gi"]
    r = subprocess.run(args + ["bake", spec, "--resolution", "16", "-o", str(ref), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "sweep"
    r = subprocess.run(args + ["sweep", spec, "--resolution", "16", "--vary", "directions=2",
                               "--reference", str(ref), "-o", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    row = json.loads((out / "sweep.json").read_text())["rows"][0]
    assert row["rel_max"] < 1e-4  # the same deterministic bake, read back from lightmap.exr
    assert row["flip_mean"] == 0.0  # and its views, rendered the same, are the same
    r = subprocess.run(args + ["sweep", spec, "--resolution", "32", "--vary", "directions=2",
                               "--reference", str(ref), "-o", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "another atlas" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
