"""Bakes on a local Dask cluster equal the single-process bake, also when a worker dies."""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.bake.distributed import dask_client, dask_passes, units
from gi.scene.builtin import load_builtin

from gi_cli import run_gi
from passes_contract import check_passes, sphere_job

# the sparse gather asked for (auto gathers a 128² atlas whole): its points go to the cluster too
SETTINGS = BakeSettings(resolution=128, directions=64, bounces=3, light_samples=8,
                        indirect_spacing=2)


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as c:
        yield c


@pytest.fixture(scope="module")
def single(rt):
    return bake(rt, load_builtin("builtin:cornell"), SETTINGS)


def test_units_cover_the_range_once():
    assert units(10, 4) == [(0, 4), (4, 4), (8, 2)]
    assert units(3, 8) == [(0, 3)]


def test_distributed_bake_equals_the_single_process_bake(rt, client, single):
    # every texel's random numbers hash its global index and units are joined in texel order,
    # so on the same device kind the result is the same bit for bit (==, no tolerance)
    r = bake(rt, load_builtin("builtin:cornell"), SETTINGS,
             passes=dask_passes(client, tile_texels=1000, batch_directions=16))
    assert r.interpolation is not None  # the sparse gather's points, on the cluster
    assert np.array_equal(r.interpolation.points, single.interpolation.points)
    assert np.array_equal(r.irradiance, single.irradiance)
    assert np.array_equal(r.std_error, single.std_error)
    assert np.array_equal(r.no_bounce, single.no_bounce)
    assert r.bounces_run == single.bounces_run


def test_shadow_maps_and_the_leak_guard_travel_with_the_job(rt, client):
    # the room has a sun (a shadow map here), texels the guard rejects, and its sun patch
    # draws lit-surface samples (sent to the workers with the record; two direction batches,
    # the samples with the first)
    spec, settings = "builtin:room", BakeSettings(resolution=128, directions=16, bounces=1,
                                                   shadows="map", shadow_map_resolution=512)
    one = bake(rt, load_builtin(spec), settings)
    r = bake(rt, load_builtin(spec), settings,
             passes=dask_passes(client, tile_texels=4000, batch_directions=8))
    assert one.shadow_maps is not None and one.rejected is not None and one.rejected.any()
    assert one.lit is not None and r.lit is not None and one.job.lit_samples == 4
    assert np.array_equal(r.irradiance, one.irradiance)


def test_a_worker_killed_mid_bake_loses_nothing(rt, client, single):
    pids = client.run(os.getpid)  # worker address -> pid
    victim = sorted(pids.values())[0]
    result, errors = {}, []

    def run():
        try:
            result["r"] = bake(rt, load_builtin("builtin:cornell"), SETTINGS,
                               passes=dask_passes(client, tile_texels=200, batch_directions=8))
        except Exception as err:  # noqa: BLE001 - reported by the assertion below
            errors.append(err)

    thread = threading.Thread(target=run)
    thread.start()
    # kill the worker once some trace units have finished (their records are on it)
    deadline = time.time() + 60
    while time.time() < deadline:
        held = client.has_what()
        if sum(1 for keys in held.values() for k in keys if "-trace-" in str(k)) >= 4:
            break
        time.sleep(0.01)
    os.kill(victim, signal.SIGKILL)
    thread.join(timeout=300)
    assert not errors, errors
    r = result["r"]
    assert victim not in client.run(os.getpid).values()  # it really died (the nanny restarts)
    assert np.array_equal(r.irradiance, single.irradiance)
    assert np.array_equal(r.std_error, single.std_error)


def test_batch_bakes_each_scene_and_a_broken_one_fails_alone(tmp_path):
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\nf 1 2 3\n")
    # a scene file's [bake] target_error cannot run on the cluster: refused, not run locally
    adaptive = tmp_path / "adaptive.toml"
    adaptive.write_text('scene = "builtin:cornell"\n[bake]\ntarget_error = 0.3\n')
    out = tmp_path / "batch"
    r = run_gi("batch", "--no-preview", "builtin:cornell", str(broken), str(adaptive),
               "builtin:plane-sky?light=point", "--workers", "1", "--resolution", "32",
               "--directions", "8", "-o", str(out), "--quiet", timeout=600)
    assert r.returncode == 1
    assert "baked 2 of 4 scenes" in r.stderr and "failed: " + str(broken) in r.stderr
    assert "target_error/time_budget run on one device for now" in r.stderr
    assert not (out / "adaptive").exists()
    for name in ("cornell", "plane-sky_light_point"):
        report = json.loads((out / name / "report.json").read_text())
        assert (out / name / "lightmap.exr").is_file() and report["bake_key"]
    assert json.loads((out / "cornell" / "report.json").read_text())["rays"] > 0
    assert not (out / "broken").exists()


def test_a_scene_files_target_does_not_leak_into_the_next_scene_of_a_batch(tmp_path):
    adaptive = tmp_path / "adaptive.toml"
    adaptive.write_text('scene = "builtin:plane-sky?light=sun"\n[bake]\ntarget_error = 0.5\n')
    out = tmp_path / "batch"
    r = run_gi("batch", "--no-preview", str(adaptive), "builtin:plane-sky?light=point",
               "--resolution", "16", "--directions", "8", "-o", str(out), "--quiet",
               timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "adaptive" / "report.json").read_text())["adaptive"]
    assert json.loads((out / "plane-sky_light_point" / "report.json").read_text())[
        "adaptive"] is None


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    r = run_gi("bake", "builtin:cornell", "--cluster", "tcp://127.0.0.1:9", "-o",
               str(tmp_path / "x"), "--quiet", "--connect-timeout", "2", timeout=120)
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "cannot reach the Dask scheduler" in r.stderr


@pytest.mark.parametrize("directional", ["none", "sh"])
def test_dask_passes_keep_the_contract(rt, client, directional):
    job, geo, atlas, settings, _ = sphere_job(rt, directional=directional)
    make = dask_passes(client, visibility=settings.visibility)
    check_passes(make(rt, job, geo.bvh, geo.samples), atlas.mask.size, exact=True)
