"""Incremental bakes: each stage's output is kept under a key that hashes its inputs.

- `atlas`: static geometry (positions, faces, normals, lightmap UVs) and the UV settings;
  `bvh` (gi.trace.bvh) under the same key;
- `survey` (the leak guard's and Ward's distances, gi.bake.leak_guard): the atlas key, the
  cut-outs and the seed; `openings` (the sky's, gi.bake.openings): those and the sky;
- `record` (where every gather ray lands): the atlas key, the materials' sidedness and
  cut-outs, and the gather settings (directions, estimator, seed);
- `bake`: everything (scene, settings, plan): an unchanged scene is not baked again at all.
Lights and albedos are in the `bake` key only, so changing a light reuses the atlas, the
surveys and the record and recomputes only the lighting; changing geometry recomputes from the
atlas on. Entries live in `DIR/.gi-cache/`, one file each, written atomically.

The atlas (the unwrap and the rasterised atlases: seconds of xatlas on a large model, 0.2 s of
a 512² room's 2.8 s command) and the surveys (0.3 s of their rays there) also go to a
user-level cache beside the kernel binaries (`shared_cache()`, `GI_CACHE_DIR/stages`), as
Unity's GI cache keeps unwraps across scenes: the same geometry baked into another folder
skips them. That cache keeps its most recently used entries within SHARED_BYTES.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import threading
import zipfile
from dataclasses import asdict
from importlib import metadata
from pathlib import Path

import numpy as np

import gi
from gi.bake.plan import Plan
from gi.bake.settings import BakeSettings
from gi.core.errors import GiError
from gi.core.fileio import atomic_path
from gi.core.runtime import cache_root, kernel_dir
from gi.scene.model import Environment, Scene

VERSION = "gi-stage-cache-1"
# small beside the work they save (a 512² atlas 12 MB, its survey 1.4 MB; a record 80 MB)
SHARED_STAGES = ("atlas", "bvh", "survey", "openings")
SHARED_BYTES = 1 << 30  # the user-level cache's entries, the least recently used dropped


def _update_geometry(h, scene: Scene) -> None:
    for m in scene.static_meshes:
        h.update(m.name.encode())
        for a in (m.positions, m.faces, m.normals):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(b"-" if m.uv1 is None else np.ascontiguousarray(m.uv1).tobytes())


def _update_cutouts(h, scene: Scene) -> None:
    for mat in scene.materials:  # the holes the rays pass through
        _update_cutout(h, mat)


def _update_cutout(h, mat) -> None:
    """A material's cut-out (gi.trace.cutout), which changes what every ray sees; nothing for
    an opaque one (keys as before cut-outs)."""
    if mat.alpha_mode != "OPAQUE":
        h.update(repr((mat.alpha_mode, mat.alpha_cutoff, mat.alpha)).encode())
        if mat.alpha_texture is not None:
            h.update(hashlib.sha256(mat.alpha_texture.tobytes()).digest())


@functools.cache
def code_digest() -> str:
    """A hash of the code that makes a bake: every module of gi and every kernel, as installed.
    Each stage key derives from the atlas key or the scene key, which both take it, so that
    neither a bake folder nor an entry of the user-level cache made by another gi (an upgrade,
    a checkout of another commit) is taken for this one's."""
    h = hashlib.sha256()
    root = Path(gi.__file__).parent
    sources = [(p.relative_to(root).as_posix(), p) for p in root.rglob("*.py")]
    sources += [(f"kernels/{p.name}", p) for p in kernel_dir().glob("*.cl")]
    for name, path in sorted(sources):
        h.update(name.encode() + b"\0")
        h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def atlas_key(scene: Scene, settings: BakeSettings) -> str:
    h = hashlib.sha256(VERSION.encode())
    h.update(code_digest().encode())
    try:
        h.update(metadata.version("xatlas").encode())
    except metadata.PackageNotFoundError:
        h.update(b"no xatlas")
    _update_geometry(h, scene)
    h.update(json.dumps([settings.texel_density, settings.resolution, settings.padding]).encode())
    return h.hexdigest()[:32]


def record_key(scene: Scene, settings: BakeSettings, atlas: str,
               points: np.ndarray | None = None) -> str:
    """`points`: the texels gathered at (gi.bake.sparse), where not every texel is."""
    h = hashlib.sha256(atlas.encode())
    if points is not None:
        h.update(np.ascontiguousarray(points, np.int64).tobytes())
    for m in scene.static_meshes:  # which triangles reflect from both sides
        h.update(bytes([scene.materials[m.material].double_sided]))
    _update_cutouts(h, scene)
    h.update(json.dumps([settings.directions, settings.estimator, settings.seed]).encode())
    if not settings.leak_guard:  # the guard redirects samples that land on rejected texels
        h.update(b"no leak guard")
    if settings.visibility != "rays":  # keys of ray-traced records stay what they were
        h.update(json.dumps([settings.visibility, settings.peel_resolution,
                             settings.peel_layers]).encode())
    return h.hexdigest()[:32]


def survey_key(scene: Scene, atlas: str, seed: int, rays: int) -> str:
    """The hemisphere survey's (gi.bake.leak_guard): the atlas key (its texels' points and
    the geometry the rays meet), the cut-outs they pass through, its seed and rays."""
    h = hashlib.sha256(atlas.encode())
    _update_cutouts(h, scene)
    h.update(json.dumps([seed, rays]).encode())
    return h.hexdigest()[:32]


def _update_environment(h, env: Environment) -> None:
    h.update(json.dumps([env.kind, env.map_path, env.intensity]).encode())
    h.update(np.concatenate([env.color, env.zenith, env.horizon, env.ground]).tobytes())
    if env.map_path:
        h.update(hashlib.sha256(Path(env.map_path).read_bytes()).digest())


def openings_key(survey: str, environment: Environment, guarded: bool) -> str:
    """The sky's openings' (gi.bake.openings): the survey key (the texels, the geometry and
    cut-outs the rays meet, the seed), the sky they see, and whether the leak guard's rejected
    texels stay out."""
    h = hashlib.sha256(survey.encode())
    _update_environment(h, environment)
    h.update(b"guarded" if guarded else b"-")
    return h.hexdigest()[:32]


def scene_key(scene: Scene, settings: BakeSettings) -> str:
    """A hash of everything a probe sees: static geometry, materials, lights, environment and
    the bake settings (which shape the baked radiance), and the code (code_digest). Dynamic
    meshes are left out."""
    h = hashlib.sha256(code_digest().encode())
    for m in scene.static_meshes:
        h.update(m.name.encode())
        h.update(np.ascontiguousarray(m.positions, np.float64).tobytes())
        h.update(np.ascontiguousarray(m.faces, np.int64).tobytes())
        h.update(str(m.material).encode())
        if m.color0 is not None:
            h.update(np.ascontiguousarray(m.color0, np.float64).tobytes())
    for mat in scene.materials:
        h.update(np.concatenate([mat.albedo, mat.emission]).tobytes())
        for tex in (mat.albedo_texture, mat.emission_texture):
            h.update(b"-" if tex is None else hashlib.sha256(tex.tobytes()).digest())
        h.update(bytes([mat.double_sided]))
        _update_cutout(h, mat)
        if mat.metallic or mat.metallic_texture is not None:  # (none: keys as before)
            h.update(np.float64(mat.metallic).tobytes())
            if mat.metallic_texture is not None:
                h.update(hashlib.sha256(mat.metallic_texture.tobytes()).digest())
    for light in scene.lights:
        h.update(json.dumps([light.kind, light.intensity, light.range, light.inner_cone,
                             light.outer_cone, light.angular_diameter]).encode())
        h.update(np.concatenate([light.color, light.position, light.direction]).tobytes())
    _update_environment(h, scene.environment)
    h.update(settings_json(settings))
    return h.hexdigest()


def settings_json(settings: BakeSettings) -> bytes:
    """The settings as the keys hash them. A setting added later is left out at the value that
    bakes as before (directional = none), so a flat bake keeps its key: a folder baked before
    is still current, and its stage cache still serves."""
    fields = asdict(settings)
    if fields.get("directional") == "none":
        del fields["directional"]
    return json.dumps(fields, sort_keys=True, default=str).encode()


def bake_key(scene: Scene, settings: BakeSettings, plan: Plan,
             extra: dict | None = None) -> str:
    h = hashlib.sha256(scene_key(scene, settings).encode())
    if extra and any(v is not None for v in extra.values()):
        h.update(json.dumps(extra, sort_keys=True).encode())
    h.update(settings_json(settings))
    h.update(json.dumps(plan.to_json() if plan is not None else None).encode())
    return h.hexdigest()[:32]


class StageCache:
    """Arrays by stage and key, in a folder (the bake's `DIR/.gi-cache`). An entry may be
    written on a thread beside the bake (put's `beside`); every get and `settle` wait for it.
    `shared`: a user-level cache (shared_cache()) that SHARED_STAGES' entries also go to and
    come from. `budget`: the bytes this folder's entries may take, the least recently used
    dropped first; None: one entry a stage (a bake folder's)."""

    def __init__(self, folder: str | Path, shared: StageCache | None = None,
                 budget: int | None = None):
        self.folder = Path(folder)
        self.shared, self.budget = shared, budget
        self._writing: threading.Thread | None = None

    def settle(self) -> None:
        """Wait for the entry being written beside the bake, if any."""
        if self._writing is not None:
            self._writing.join()
            self._writing = None

    def _path(self, stage: str, key: str) -> Path:
        return self.folder / f"{stage}-{key}.npz"

    def get(self, stage: str, key: str) -> dict | None:
        self.settle()
        path = self._path(stage, key)
        if not path.is_file():
            return self.shared.get(stage, key) \
                if self.shared is not None and stage in SHARED_STAGES else None
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
            _remove(path)
            return None  # a damaged (truncated, foreign) entry is recomputed
        if self.budget is not None:
            try:
                os.utime(path)  # used: the last to be dropped
            except OSError:
                pass  # a read-only cache: its order stays the writes'
        return arrays

    def put(self, stage: str, key: str, arrays: dict, beside: bool = False) -> None:
        """Keep an entry; where the folder cannot be written the bake goes on uncached (the
        outputs' own writer says why it cannot write there). `beside`: on a thread, while the
        bake goes on (the arrays must not change until `settle`)."""
        self.settle()
        if self.shared is not None and stage in SHARED_STAGES:
            self.shared.put(stage, key, arrays)
        if beside:
            self._writing = threading.Thread(target=self._write, args=(stage, key, arrays),
                                             name="gi-stage-cache")
            self._writing.start()
        else:
            self._write(stage, key, arrays)

    def _write(self, stage: str, key: str, arrays: dict) -> None:
        try:
            if self.budget is not None and sum(
                    np.asarray(a).nbytes for a in arrays.values()) > self.budget:
                return  # larger than the whole cache
            if self.budget is None:
                for old in self.folder.glob(f"{stage}-*.npz"):  # one entry a stage is enough
                    if old != self._path(stage, key):
                        old.unlink(missing_ok=True)
            with atomic_path(self._path(stage, key)) as tmp:  # its name ends in .npz
                np.savez(tmp, **arrays)
            if self.budget is not None:
                self._prune()
        except (OSError, GiError):
            pass

    def _prune(self) -> None:
        """Drop the least recently used entries until the rest fit the budget."""
        entries = sorted(((st.st_mtime, st.st_size, p) for p, st in
                          ((p, p.stat()) for p in self.folder.glob("*.npz")
                           if not p.name.startswith("."))),  # a dot first: being written
                         reverse=True)
        kept = 0
        for _, size, path in entries:
            kept += size
            if kept > self.budget:
                _remove(path)


def _remove(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass  # a read-only cache keeps it; the bake recomputes what it cannot read


def shared_cache() -> StageCache:
    """The user-level stage cache beside the kernel binaries (gi.core.runtime.cache_root)."""
    return StageCache(cache_root() / "stages", budget=SHARED_BYTES)
