"""The same seed and settings give the same bake, bit for bit, on whatever device runs the
test: the same bake twice in one process, and every output file of `gi-bake bake` on
builtin:cornell, builtin:room and a glTF scene from two processes (the Dask path is held to
the single-process bake in tests/bake/test_distributed.py).

As a second check where the device matches, the files must also equal the digests recorded in
tests/data/bake_digests.json, one set per device (the Xeon's re-recorded when shadow edges
came to be filtered over the texel and the sun got its disc, issue 30: every report.json and
scene.toml gained `shadow_samples`, and the room's and the glTF case's lights their soft
edges; the AMD EPYC's set, which could not be re-recorded here, was dropped then, and later
recorded there again). When the auto lattice went from 64 to 128 cells (issue 30), only
report.json changed (the plan's words say the new rule), and only the EPYC could re-record:
the Xeon's report.json digests are dropped (bake_digests.json's `dropped`: files a device
writes but has no digest of) and its other files still checked. When the gather came to draw
lit-surface samples (issue 30, gi.bake.lit), the room's outputs changed and every report.json
gained two keys: the EPYC re-recorded, the Xeon's room set was dropped (its cornell and glTF
files other than report.json are unchanged, and still checked). When the lit samples came to
aim through the sky's openings too (gi.bake.openings), the room's outputs changed again and
every report.json gained a key, on a machine whose PoCL could not compile (an AMD Zen 5 that
PoCL 3.0's LLVM 14 does not know): the EPYC's room set and report.json digests were dropped as
the Xeon's had been, and that machine's Intel CPU runtime, on which its tests ran, recorded a
set of its own. When the default area-light samples went from one per direction to one per
four (issue 30), the cornell case was given `--light-samples 32` to keep its bake: only its
report.json and scene.toml changed (they name the setting), re-recorded on that Intel runtime;
the PoCL sets no longer check them (scene.toml joins their `dropped`). When report.json came
to count the sky survey's rays (`trace.sky_survey_rays`), only report.json changed, re-recorded
there. When the keys came to hash gi's own code (gi.bake.cache.code_digest), so that every commit
changes them, the digests left report.json's and probes.json's keys out: that Intel runtime's
set was re-recorded (the PoCL sets check neither file). Add a device with `python
tests/bake_digests.py --record`, and re-record only for a change that is meant to alter
results. float32 kernels compiled for another device may round
differently, so elsewhere only the first checks hold."""

import json

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.scene.builtin import load_builtin

import bake_digests
from gi_cli import own_stage_cache, run_gi_all


@pytest.fixture(scope="module")
def recorded():
    return json.loads(bake_digests.DATA.read_text())


def test_the_same_bake_twice_in_one_process_is_the_same(rt):
    # the room: a sun with shadows, a sky, bounces, the sparse gather and the leak guard;
    # the second bake finds every kernel and table already built
    settings = BakeSettings(resolution=64, directions=32, bounces=2)
    first, second = (bake(rt, load_builtin("builtin:room"), settings) for _ in range(2))
    for field in ("irradiance", "std_error", "no_bounce"):
        assert np.array_equal(getattr(first, field), getattr(second, field)), field
    assert first.bounces_run == second.bounces_run


@pytest.mark.parametrize("case", sorted(bake_digests.CASES))
def test_two_processes_bake_the_same_files_as_recorded(case, recorded, tmp_path):
    spec, flags = bake_digests.CASES[case]
    if spec == "gltf":
        spec = str(bake_digests.gltf_scene(tmp_path / "scene.gltf"))
    outs = [tmp_path / f"out-{k}" for k in (1, 2)]
    # each with an empty user-level stage cache: what a bake cast, not what a cache held
    runs = run_gi_all([["bake", spec, "-o", out, "--quiet", *flags] for out in outs],
                      envs=[own_stage_cache(tmp_path / f"cache-{k}") for k in (1, 2)])
    assert all(r.returncode == 0 for r in runs), [r.stderr for r in runs]
    got, again = (bake_digests.folder_digests(out) for out in outs)
    assert got == again, [name for name in got if got[name] != again.get(name)]

    device = bake_digests.device_label()
    want = recorded["devices"].get(device, {}).get(case)
    if want is None:
        return  # nothing recorded on this device: the two processes' agreement is the check
    gone = sorted(set(want) - set(got))
    assert not gone, f"{case}: output files no longer written: {gone}"
    new = sorted(set(got) - set(want) - set(recorded.get("dropped", {}).get(device, [])))
    assert not new, f"{case}: output files not recorded: {new}"
    changed = [name for name in want if got[name] != want[name]]
    assert not changed, f"{case}: outputs differ from the recorded bake: {changed}"
