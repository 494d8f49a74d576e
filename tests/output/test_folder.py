"""A bake folder is whole: written into a hidden sibling and swapped in complete, one bake at
a time; readers refuse damaged or foreign files with one line."""

import os
import shutil

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.output.folder import BakeFolder, writing_bake

from gi_cli import run_gi


def _fake_bake(folder: BakeFolder, value: float, probes: bool) -> None:
    folder.write_image("lightmap", np.full((4, 4, 3), value, np.float32))
    folder.write_report({"value": value})
    if probes:
        folder.file("probes.json").write_text("{}")


def test_a_failed_bake_leaves_the_old_folder_as_it_was(tmp_path):
    out = tmp_path / "bake"
    with writing_bake(out) as f:
        _fake_bake(f, 1.0, probes=True)
    (out / ".gi-cache").mkdir()
    (out / ".gi-cache" / "atlas-1.npz").write_bytes(b"x")
    (out / "notes.txt").write_text("mine")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    with pytest.raises(RuntimeError), writing_bake(out) as f:
        f.write_image("lightmap", np.zeros((8, 8, 3), np.float32))
        raise RuntimeError("killed half-way")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert [p.name for p in tmp_path.iterdir()] != [] and not list(tmp_path.glob(".bake.new-*"))
    # a complete bake replaces it whole: the old probes.json (a file bakes own) does not stay
    # beside the new lightmap; the cache and the user's own file move over
    with writing_bake(out) as f:
        _fake_bake(f, 2.0, probes=False)
    names = {p.name for p in out.iterdir()}
    assert names == {"lightmap.exr", "report.json", ".gi-cache", "notes.txt"}
    assert BakeFolder(out).report() == {"value": 2.0}
    assert (out / ".gi-cache" / "atlas-1.npz").read_bytes() == b"x"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".bake.") and p.is_dir()]


def test_one_bake_at_a_time(tmp_path):
    out = tmp_path / "bake"
    with writing_bake(out) as f:
        _fake_bake(f, 1.0, probes=False)
        with pytest.raises(GiError, match="another gi-bake is writing"), writing_bake(out):
            pass
    with writing_bake(out):  # released once the first is done
        pass
    # and nothing is left beside the folder: no lock file, no staging folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bake"]


def test_a_lock_its_holder_removed_is_not_taken(tmp_path, monkeypatch):
    # a writer that opened the lock file just before its holder removed it must not think it
    # holds the new one: the path's file is checked after the lock is taken
    import gi.output.staging as folder

    out = tmp_path / "bake"
    real_open = folder.os.open

    def open_then_lose(path, *args):
        fd = real_open(path, *args)
        folder.os.unlink(path)  # the holder's removal, between this open and its lock
        return fd

    monkeypatch.setattr(folder.os, "open", open_then_lose)
    with pytest.raises(GiError, match="another gi-bake is writing"), writing_bake(out):
        pass


def test_batch_folder_names_never_collide():
    from gi.cli.bake import folder_names

    # the third would have been "a-2" beside the second's "a-2" before
    assert folder_names(["a.glb", "a.obj", "a-2.glb"]) == ["a", "a-3", "a-2"]
    assert folder_names(["x", "x", "x"]) == ["x", "x-2", "x-3"]
    names = folder_names(["a-2.glb", "a.glb", "a.obj", "a-3.ply", "builtin:a"])
    assert len(set(names)) == 5


@pytest.mark.parametrize("where", ["file", "/dev/null", "/proc", "read-only", "foreign"])
def test_outputs_only_where_a_bake_can_go(tmp_path, where):
    if where == "file":
        target = tmp_path / "a-file"
        target.write_text("x")
    elif where == "read-only":
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        target = ro / "bake"
    elif where == "foreign":
        target = tmp_path / "home"
        target.mkdir()
        (target / "thesis.tex").write_text("years of work")
    else:
        target = where
    with pytest.raises(GiError) as err, writing_bake(target):
        pass
    assert "\n" not in str(err.value)
    if where == "foreign":
        assert (target / "thesis.tex").read_text() == "years of work"


@pytest.fixture(scope="module")
def small_bake(tmp_path_factory):
    out = tmp_path_factory.mktemp("small") / "bake"
    r = run_gi("bake", "builtin:cornell", "-o", out, "--resolution", 32, "--directions", 4,
               "--bounces", 0, "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def test_sample_refuses_bad_points_and_damaged_folders(tmp_path, small_bake):
    out = tmp_path / "bake"
    shutil.copytree(small_bake, out)
    cases = {"garbage.csv": bytes(range(256)) * 4, "far.csv": b"1e200,0,0\n",
             "ok.csv": b"x,y,z\n0.2,0.0,0.2\n"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    r = run_gi("sample", out, "--points", tmp_path / "ok.csv")
    assert r.returncode == 0 and r.stdout.splitlines()[0] == "x,y,z,E_r,E_g,E_b", r.stderr
    assert len(r.stdout.splitlines()) == 2
    for name in ("garbage.csv", "far.csv"):
        r = run_gi("sample", out, "--points", tmp_path / name)
        assert r.returncode == 1 and r.stderr.count("\n") == 1, (name, r.stderr)
    texels = (out / "texels.npz").read_bytes()
    for damaged in (texels[: len(texels) // 2], b"PK\x03\x04" + b"\0" * 64):
        (out / "texels.npz").write_bytes(damaged)
        r = run_gi("sample", out, "--points", tmp_path / "ok.csv")
        assert r.returncode == 1 and "damaged bake folder" in r.stderr, r.stderr
    np.savez(out / "texels.npz", texel=np.arange(3), position=np.zeros((2, 3)), width=1,
             height=1, triangle=np.zeros(3, int), tri_uv=np.zeros((1, 3, 2)),
             tri_pos=np.zeros((1, 3, 3)))
    r = run_gi("sample", out, "--points", tmp_path / "ok.csv")
    assert r.returncode == 1 and "damaged bake folder" in r.stderr, r.stderr


def test_sample_says_when_a_point_is_off_every_surface(tmp_path, small_bake):
    out = small_bake
    # floor, above, away; the warning names the first far point by its line in the file
    (tmp_path / "p.csv").write_text("x,y,z\n0.2,0.0,0.2\n\n0.3,3.0,0.3\n40,0,0\n")
    r = run_gi("sample", out, "--points", tmp_path / "p.csv")
    assert r.returncode == 0 and len(r.stdout.splitlines()) == 4, r.stderr
    assert "2 of 3 points lie off every baked surface" in r.stderr and "line 4," in r.stderr
