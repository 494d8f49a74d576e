"""The same seed and settings give the same bake, bit for bit: every output file of `gi-bake
bake` on builtin:cornell, builtin:room and a glTF scene matches the digests recorded in
tests/data/bake_digests.json, one set per device (the AMD EPYC's made before gi's code moved
into subpackages, the Xeon's before the Passes interface and the post stage were drawn; the
glTF case's on the Xeon since gi reads glTF itself: the meshes come in the file's node order,
where trimesh's graph gave them in another, and the EPYC's glTF case is left to be re-recorded
there; add a device with `python tests/bake_digests.py --record`, and re-record only for a
change that is meant to alter results)."""

import json

import pytest

import bake_digests


@pytest.fixture(scope="module")
def recorded():
    return json.loads(bake_digests.DATA.read_text())


@pytest.mark.parametrize("case", sorted(bake_digests.CASES))
def test_bake_outputs_match_the_recorded_digests(case, recorded, tmp_path):
    device = bake_digests.device_label()
    if device not in recorded["devices"]:
        # float32 kernels compiled for another device may round differently
        pytest.skip(f"no digests recorded on {device!r}: python tests/bake_digests.py --record")
    want = recorded["devices"][device].get(case)
    if want is None:
        pytest.skip(f"{case} is not recorded on {device!r}: python tests/bake_digests.py "
                    "--record")
    got = bake_digests.folder_digests(bake_digests.bake_case(case, tmp_path))
    assert sorted(got) == sorted(want), "the set of output files changed"
    changed = [name for name in want if got[name] != want[name]]
    assert not changed, f"{case}: outputs differ from the recorded bake: {changed}"
