"""Incremental bakes: unchanged scenes are not baked again; a changed light reuses the atlas
and the gather record (its directions; the lit-surface samples follow the lights); changed
geometry recomputes from the atlas on."""

import json

from gi_cli import own_stage_cache, run_gi


def _bake(scene_file, out):
    r = run_gi("bake", str(scene_file), "-o", str(out), "--resolution", "64", "--directions", "16",
               "--bounces", "1", "--light-samples", "4", "--quiet", timeout=300,
               env=own_stage_cache(out.parent / "gi-cache"))
    assert r.returncode == 0, r.stderr
    return r.stderr, json.loads((out / "report.json").read_text())


def _scene(tmp_path, sun=1000.0, disc=0.53):
    path = tmp_path / "scene.toml"
    # the sun comes in through the box's open front (azimuth 180: travelling towards +z)
    path.write_text(f'scene = "builtin:cornell"\n[sun]\nelevation = 30\nazimuth = 180\n'
                    f'irradiance = {sun}\nangular_diameter = {disc}\n')
    return path


def _floor_and_block(tmp_path, lift: float):
    """An OBJ: a 2 m floor under a 0.5 m block whose top is `lift` m above it, lit by a sun
    (a scene file beside it)."""
    obj = tmp_path / "room.obj"
    v = [(-1, 0, -1), (1, 0, -1), (1, 0, 1), (-1, 0, 1)]
    h = 0.25
    v += [(x, y, z) for y in (lift - 0.5, lift) for x, z in ((-h, -h), (h, -h), (h, h), (-h, h))]
    quads = [(1, 4, 3, 2), (9, 10, 11, 12), (5, 6, 10, 9), (6, 7, 11, 10), (7, 8, 12, 11),
             (8, 5, 9, 12), (5, 8, 7, 6)]  # floor up; the block's faces outwards
    obj.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v)
                   + "".join(f"f {a} {b} {c}\nf {a} {c} {d}\n" for a, b, c, d in quads))
    path = tmp_path / "scene.toml"
    path.write_text('scene = "room.obj"\n[sun]\nelevation = 60\nirradiance = 1000\n')
    return path


def test_unchanged_scene_does_nothing(tmp_path):
    out = tmp_path / "bake"
    _bake(_scene(tmp_path), out)
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()}
    err, _ = _bake(_scene(tmp_path), out)
    assert "up to date" in err and "nothing to do" in err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()} == stamps


def test_a_wider_sun_disc_bakes_again(tmp_path):
    # the disc widens every penumbra (kernels/direct.cl): the folder is no longer current
    out = tmp_path / "bake"
    _, first = _bake(_scene(tmp_path, disc=0.53), out)
    err, second = _bake(_scene(tmp_path, disc=5.0), out)
    assert "up to date" not in err and second["bake_key"] != first["bake_key"]
    assert second["reused"] == ["atlas", "bvh", "survey", "record"]


def test_changed_light_reuses_atlas_and_record(tmp_path):
    out = tmp_path / "bake"
    _, first = _bake(_scene(tmp_path, sun=1000.0), out)
    assert first["reused"] == [] and first["passes"]["trace"]["rays"] > 0
    from gi.core.fileio import read_image

    lightmap = read_image(out / "lightmap.exr")
    err, second = _bake(_scene(tmp_path, sun=3000.0), out)
    assert second["reused"] == ["atlas", "bvh", "survey", "record"]
    assert "reused from an earlier bake" in err
    # not a gather direction traced again; the lit-surface samples (gi.bake.lit) follow the
    # lights, so they alone are drawn anew
    trace = second["passes"]["trace"]
    assert trace["rays"] == trace["gathered_texels"] * trace["lit_samples"]
    brighter = read_image(out / "lightmap.exr")
    assert brighter.sum() > 1.5 * lightmap.sum()  # the lighting was recomputed with the sun


def test_changed_geometry_recomputes_from_the_atlas_on(tmp_path):
    """The same scene with its block moved up 10 cm: nothing may be reused (the atlas's
    positions and every gather ray change), and the new bake says so."""
    out = tmp_path / "bake"
    _, first = _bake(_floor_and_block(tmp_path, lift=0.6), out)
    err, report = _bake(_floor_and_block(tmp_path, lift=0.7), out)
    assert report["reused"] == [] and "up to date" not in err
    assert report["passes"]["trace"]["rays"] == first["passes"]["trace"]["rays"] > 0
    assert report["bake_key"] != first["bake_key"]
