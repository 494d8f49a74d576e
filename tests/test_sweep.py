"""Sweeps (what accuracy costs in time) and calibrated error estimates."""

import json
import subprocess
import sys

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.builtin_scenes import load_builtin
from gi.errors import GiError
from gi.plan import make_plan
from gi.sweep import analytic_reference, errors, pareto, parse_vary


def test_parse_vary():
    assert parse_vary(["directions=16,64", "bounces=0,auto"]) == {
        "directions": [16, 64], "bounces": [0, "auto"]}
    for bad in ("samples=1", "directions=", "directions=a"):
        with pytest.raises(GiError, match="--vary"):
            parse_vary([bad])


def test_pareto_front():
    rows = [{"seconds": 1, "rel_mean": 0.5}, {"seconds": 2, "rel_mean": 0.1},
            {"seconds": 3, "rel_mean": 0.2}, {"seconds": 4, "rel_mean": 0.01}]
    assert pareto(rows) == [0, 1, 3]


@pytest.mark.parametrize("spec,settings", [
    # the paper's eq. 11 estimator under a uniform sky: pure Monte Carlo noise, no bias
    ("builtin:plane-sky?light=sky", dict(directions=32, estimator="uniform")),
    # area-light sampling in the integrating sphere, direct light only
    ("builtin:sphere-interior?albedo=0.5", dict(directions=16, light_samples=16)),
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
    r = subprocess.run([sys.executable, "-m", "gi", "sweep",
                        "builtin:plane-sky?light=point&intensity=50&height=1", "--resolution",
                        "32", "--vary", "directions=4,8", "--vary", "bounces=0,1", "-o",
                        str(out), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "sweep.json").read_text())
    assert data["reference"] == "analytic" and len(data["rows"]) == 4
    for row in data["rows"]:
        assert row["rel_max"] < 1e-3  # a point light over a plane is exact but for the offset
    assert (out / "sweep.csv").is_file() and (out / "pareto.png").stat().st_size > 1000
    assert "rel_mean" in r.stdout

