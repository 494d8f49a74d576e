"""Incremental bakes: unchanged scenes are not baked again; a changed light reuses the atlas
and the gather record; changed geometry recomputes from the atlas on."""

import json

from gi_cli import run_gi


def _bake(scene_file, out):
    r = run_gi("bake", str(scene_file), "-o", str(out), "--resolution", "64", "--directions", "16",
               "--bounces", "1", "--light-samples", "4", "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stderr, json.loads((out / "report.json").read_text())


def _scene(tmp_path, sun=1000.0, scale=1.0):
    path = tmp_path / "scene.toml"
    # the sun comes in through the box's open front (azimuth 180: travelling towards +z)
    path.write_text(f'scene = "builtin:cornell"\n[sun]\nelevation = 30\nazimuth = 180\n'
                    f'irradiance = {sun}\n')
    if scale != 1.0:  # geometry edit: a scene file cannot scale, so use another built-in
        path.write_text(f'scene = "builtin:furnace"\n[sun]\nelevation = 60\nirradiance = {sun}\n')
    return path


def test_unchanged_scene_does_nothing(tmp_path):
    out = tmp_path / "bake"
    _bake(_scene(tmp_path), out)
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()}
    err, _ = _bake(_scene(tmp_path), out)
    assert "up to date" in err and "nothing to do" in err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()} == stamps


def test_changed_light_reuses_atlas_and_record(tmp_path):
    out = tmp_path / "bake"
    _, first = _bake(_scene(tmp_path, sun=1000.0), out)
    assert first["reused"] == [] and first["passes"]["trace"]["rays"] > 0
    from gi.core.fileio import read_image

    lightmap = read_image(out / "lightmap.exr")
    err, second = _bake(_scene(tmp_path, sun=3000.0), out)
    assert second["reused"] == ["atlas", "record"] and "reused from the last bake" in err
    assert second["passes"]["trace"]["rays"] == 0  # not a gather ray traced again
    brighter = read_image(out / "lightmap.exr")
    assert brighter.sum() > 1.5 * lightmap.sum()  # the lighting was recomputed with the sun


def test_changed_geometry_recomputes_from_the_atlas_on(tmp_path):
    out = tmp_path / "bake"
    _bake(_scene(tmp_path), out)
    _, report = _bake(_scene(tmp_path, scale=2.0), out)
    assert report["reused"] == []
