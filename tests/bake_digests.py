"""Digests of every output file of `gi-bake bake`, for the determinism regression test.

A digest hashes what a file *says*, not its container's incidental bytes: an EXR its channel
names and float pixels, an .npz its arrays by name (a zip stores write times), report.json
without the measured times (and the device: each device's digests are kept apart), report.json
and probes.json without the keys that hash the bake's inputs and gi's code, PNG/GLB/other JSON
byte for byte. This module imports nothing from gi, so it outlives any move of gi's code.

    # this device's digests, into tests/data/bake_digests.json:
    python tests/bake_digests.py --record
"""

from __future__ import annotations

import hashlib
import io
import json
import sys
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from gi_cli import own_stage_cache, run_gi  # noqa: E402

DATA = Path(__file__).parent / "data" / "bake_digests.json"
# cases: (name, scene builder or spec, CLI flags); small so the test stays quick on 2 cores.
# Each pins the shadow rays at the default they were recorded with (scene.toml lists every
# setting), so the digest sets of devices this machine cannot run stay valid
PINNED = ["--shadow-samples", "32"]
CASES = {
    "cornell": ("builtin:cornell", ["--resolution", "64", "--directions", "32",
                                    "--light-samples", "32", *PINNED]),
    "room": ("builtin:room", ["--resolution", "64", "--directions", "32", "--bounces", "2",
                              *PINNED]),
    "gltf": ("gltf", ["--resolution", "64", "--directions", "32", "--bounces", "2", *PINNED]),
}
TIMING_KEYS = {"seconds", "mrays_per_s", "refine_seconds"}
# where and when it ran, not what it made (`reused`: what the stage caches held, a user-level
# one among them, gi.bake.cache.shared_cache)
RUN_KEYS = {"device", "created", "command", "reused"}
# hashes of what a bake was made from, gi's own code among them (gi.bake.cache.code_digest), so
# every commit changes them: report.json's and each probe's (probes.json) key
INPUT_KEYS = {"bake_key", "key"}


def gltf_scene(path: Path) -> Path:
    """A textured floor, an occluding box, a point and a spot light, as hand-written glTF."""
    from gltf_builder import GltfBuilder, quad

    g = GltfBuilder()
    pos, faces, normals, uv = quad(4.0)
    red = g.material(name="floor", pbrMetallicRoughness={"baseColorFactor": [0.8, 0.3, 0.2, 1]})
    grey = g.material(name="box", pbrMetallicRoughness={"baseColorFactor": [0.6, 0.6, 0.6, 1]})
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=red)]))
    lo, hi = -0.4, 0.4
    corners = np.array([[x, y, z] for x in (lo, hi) for y in (0.0, 0.8) for z in (lo, hi)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    bp, bf, bn = [], [], []
    for q in quads:  # flat-shaded faces, outward normals
        p = corners[list(q)]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        n /= np.linalg.norm(n)
        base = len(bp)
        bp += p.tolist()
        bn += [n.tolist()] * 4
        bf += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    g.node(name="box", mesh=g.mesh([g.primitive(bp, bf, bn, material=grey)]))
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    c = np.cos(np.pi / 4)
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "point", "intensity": 30.0, "color": [1.0, 0.9, 0.8]},
        {"type": "spot", "intensity": 60.0, "spot": {"innerConeAngle": 0.3,
                                                     "outerConeAngle": 0.6}}]}}
    g.node(name="lamp", translation=[1.0, 2.0, 0.5],
           extensions={"KHR_lights_punctual": {"light": 0}})
    g.node(name="spot", translation=[-0.8, 2.0, -0.6], rotation=[-c, 0, 0, c],
           extensions={"KHR_lights_punctual": {"light": 1}})
    path.write_text(g.gltf())
    return path


def _exr_digest(path: Path) -> str:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    h = hashlib.sha256(",".join(buf.spec().channelnames).encode())
    h.update(np.ascontiguousarray(buf.get_pixels(oiio.FLOAT)).tobytes())
    return h.hexdigest()


def _npz_digest(data: bytes) -> str:
    h = hashlib.sha256()
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        for name in sorted(z.files):
            a = z[name]
            h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _drop_incidental(obj):
    """A JSON value without its times, where it ran and the keys of its inputs."""
    if isinstance(obj, dict):
        return {k: _drop_incidental(v) for k, v in obj.items()
                if k not in TIMING_KEYS | RUN_KEYS | INPUT_KEYS}
    if isinstance(obj, list):
        return [_drop_incidental(v) for v in obj]
    return obj


def _drop_paths(obj):
    """A scene file's absolute paths by their file name: where the test ran is not what the
    bake made."""
    if isinstance(obj, dict):
        return {k: _drop_paths(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_drop_paths(v) for v in obj]
    return Path(obj).name if isinstance(obj, str) and obj.startswith("/") else obj


def file_digest(path: Path) -> str:
    data = path.read_bytes()
    if path.name == "scene.toml":
        import tomllib

        data = json.dumps(_drop_paths(tomllib.loads(data.decode())), sort_keys=True).encode()
    if path.suffix == ".exr":
        return _exr_digest(path)
    if path.suffix == ".npz" and zipfile.is_zipfile(io.BytesIO(data)):
        return _npz_digest(data)
    if path.name in ("report.json", "probes.json"):
        data = json.dumps(_drop_incidental(json.loads(data)), sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def folder_digests(folder: Path) -> dict[str, str]:
    """{file name: digest} of a bake folder's outputs (its cache excluded)."""
    return {p.name: file_digest(p) for p in sorted(folder.iterdir())
            if p.is_file() and not p.name.startswith(".")}


def bake_case(name: str, workdir: Path) -> Path:
    spec, flags = CASES[name]
    if spec == "gltf":
        spec = str(gltf_scene(workdir / "scene.gltf"))
    out = workdir / f"out-{name}"
    r = run_gi("bake", spec, "-o", out, "--quiet", *flags,
               env=own_stage_cache(workdir / f"cache-{name}"))
    if r.returncode != 0:
        raise RuntimeError(f"bake {name} failed: {r.stderr}")
    return out


def device_label() -> str:
    r = run_gi("devices", timeout=120)
    return [line for line in r.stdout.splitlines() if line.startswith("using ")][0]


def record() -> None:
    """Record this device's digests beside the other devices' (kernels compiled for another
    device may round differently, so each device has its own)."""
    import tempfile

    recorded = json.loads(DATA.read_text()) if DATA.is_file() else {"devices": {}}
    with tempfile.TemporaryDirectory() as tmp:
        cases = {}
        for name in CASES:
            work = Path(tmp) / name
            work.mkdir()
            cases[name] = folder_digests(bake_case(name, work))
    label = device_label()
    recorded["devices"][label] = cases
    recorded.get("dropped", {}).pop(label, None)  # every file of this device has its digest
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n")
    print(f"wrote {DATA}")


if __name__ == "__main__":
    if sys.argv[1:] == ["--record"]:
        record()
    else:
        sys.exit(__doc__)
