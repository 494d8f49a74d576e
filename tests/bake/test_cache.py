"""The stage cache (gi.bake.cache.StageCache): an entry written on a thread beside the bake is
what a later get reads, and a folder that cannot be written leaves the bake uncached, quietly,
either way."""

import numpy as np

from gi.bake.cache import StageCache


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
