"""The stage cache (gi.bake.cache.StageCache): an entry written on a thread beside the bake is
what a later get reads, a folder that cannot be written leaves the bake uncached, quietly,
either way, and the user-level cache (shared_cache) serves the atlas to another folder within
its budget."""

import os
import sys
from pathlib import Path

import numpy as np

from gi.bake import BakeSettings, cache
from gi.bake.cache import StageCache
from gi.bake.plan import make_plan
from gi.output.folder import BakeFolder
from gi.scene.builtin import load_builtin

sys.path.insert(0, str(Path(__file__).parent.parent))
from gi_cli import run_gi  # noqa: E402


def test_an_entry_written_beside_the_bake_is_read_back(tmp_path):
    cache = StageCache(tmp_path / ".gi-cache")
    arrays = {"record": np.arange(1 << 20, dtype=np.uint32),
              "geom": np.linspace(0, 1, 1 << 20, dtype=np.float32)}
    cache.put("record", "k1", arrays, beside=True)
    got = cache.get("record", "k1")  # waits for the writer
    assert got is not None and set(got) == set(arrays)
    assert all(np.array_equal(got[k], arrays[k]) for k in arrays)
    cache.put("record", "k2", {"record": np.zeros(3, np.uint32)}, beside=True)
    cache.settle()
    assert cache.get("record", "k1") is None  # one entry per stage
    assert np.array_equal(cache.get("record", "k2")["record"], np.zeros(3, np.uint32))
    assert not [p for p in (tmp_path / ".gi-cache").iterdir() if p.name.startswith(".")]


def test_an_unwritable_folder_leaves_the_bake_uncached(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    cache = StageCache(blocker / ".gi-cache")
    for beside in (False, True):
        cache.put("record", "k", {"record": np.zeros(3, np.uint32)}, beside=beside)
        cache.settle()
        assert cache.get("record", "k") is None


def test_the_shared_cache_serves_another_folder_and_drops_the_least_recently_used(tmp_path):
    entry = {"uv": np.zeros(1000, np.float32)}  # 4,000 bytes of arrays
    shared = StageCache(tmp_path / "shared", budget=10_000)
    first = StageCache(tmp_path / "a" / ".gi-cache", shared)
    first.put("atlas", "k1", entry)
    first.put("record", "r1", {"record": np.zeros(3, np.uint32)})
    other = StageCache(tmp_path / "b" / ".gi-cache", shared)
    assert other.get("atlas", "k1") is not None  # from the shared cache
    assert other.get("record", "r1") is None  # records stay in their own folder
    shared.put("atlas", "k2", entry)
    os.utime(shared._path("atlas", "k2"), (1, 1))  # k2 the least recently used now
    assert other.get("atlas", "k1") is not None
    shared.put("atlas", "k3", entry)  # three entries do not fit: the oldest goes
    assert shared.get("atlas", "k2") is None
    assert shared.get("atlas", "k1") is not None and shared.get("atlas", "k3") is not None
    shared.put("atlas", "big", {"uv": np.zeros(10_000, np.float32)})  # above the whole budget
    assert shared.get("atlas", "big") is None and shared.get("atlas", "k3") is not None


def test_a_bake_into_a_new_folder_takes_the_atlas_from_the_shared_cache(tmp_path):
    # the tests' GI_CACHE_DIR (conftest.py) holds the shared cache: the first bake may find
    # the atlas there already, the second must, and bakes the same
    import json

    runs = []
    for name in ("one", "two"):
        out = tmp_path / name
        r = run_gi("bake", "builtin:cornell", "-o", str(out), "--resolution", "32",
                   "--directions", "8", "--bounces", "1", "--no-preview")
        assert r.returncode == 0, r.stderr
        runs.append(out)
    report = json.loads((runs[1] / "report.json").read_text())
    assert "atlas" in report["reused"]
    for image in ("lightmap.exr", "chart.exr"):
        a, b = (BakeFolder(out).image(image.removesuffix(".exr")) for out in runs)
        assert np.array_equal(a, b)


def test_a_cache_that_cannot_be_changed_still_serves(tmp_path, monkeypatch):
    # a read-only cache (another user's, a mounted image): no entry can be removed, no read
    # recorded; a get serves what it can read and a damaged entry is recomputed, never raised
    shared = StageCache(tmp_path / "shared", budget=1 << 20)
    shared.put("atlas", "k", {"uv": np.arange(10, dtype=np.float32)})
    (tmp_path / "shared" / "atlas-damaged.npz").write_bytes(b"not a zip")

    def refuse(*args, **kwargs):
        raise PermissionError("read-only")

    monkeypatch.setattr(Path, "unlink", refuse)
    monkeypatch.setattr(os, "utime", refuse)
    assert np.array_equal(shared.get("atlas", "k")["uv"], np.arange(10))
    assert shared.get("atlas", "damaged") is None
    shared.put("atlas", "k2", {"uv": np.zeros(3, np.float32)})  # prunes nothing, quietly
    assert shared.get("atlas", "k2") is not None


def test_keys_change_with_the_code(monkeypatch):
    # a bake folder or a user-level entry made by another gi's code (an upgrade) is not this
    # one's: the atlas key (which every stage key derives from) and the scene key (the bake's
    # and the probes') both take gi.bake.cache.code_digest
    scene, settings = load_builtin("builtin:cornell"), BakeSettings(resolution=64)
    plan = make_plan(scene, settings)
    keys = (cache.atlas_key(scene, settings), cache.scene_key(scene, settings),
            cache.bake_key(scene, settings, plan))
    assert len(cache.code_digest()) == 64
    monkeypatch.setattr(cache, "code_digest", lambda: "another gi")
    other = (cache.atlas_key(scene, settings), cache.scene_key(scene, settings),
             cache.bake_key(scene, settings, plan))
    assert all(a != b for a, b in zip(keys, other))
