"""The probes of a finished bake (paper §5.2.2): placed by gi.probes.grid, captured and
projected by gi.probes.capture, the unchanged ones of an earlier bake reused.

Each probe's result is keyed by a hash of everything it sees (static geometry, materials,
lights, environment, bake settings) and of its position and capture settings. Dynamic meshes
are not in the key: moving one recomputes nothing. Changing a light or the sky changes every
key.
"""

from __future__ import annotations

import hashlib

import numpy as np

from gi.bake.cache import scene_key
from gi.bake.result import BakeResult
from gi.core.runtime import Runtime
from gi.probes.capture import Capturer
from gi.probes.grid import INSIDE_FRACTION, PROBE_LMAX, ProbeGrid, ProbeSet, grid_over


def probe_keys(base: str, positions: np.ndarray, size: int, lmax: int) -> list[str]:
    out = []
    for p in np.asarray(positions, float).reshape(-1, 3):
        h = hashlib.sha256(base.encode())
        h.update(np.round(p, 9).tobytes())
        h.update(f"{size}:{lmax}".encode())
        out.append(h.hexdigest()[:32])
    return out


def bake_probes(rt: Runtime, result: BakeResult, earlier: ProbeSet | None = None,
                size: int = 128, lmax: int = PROBE_LMAX,
                grid_shape: tuple[int, int, int] | None = None,
                progress=None) -> ProbeSet | None:
    """Probes for a finished bake: a grid when the scene has dynamic meshes, plus the scene's
    requested positions; unchanged probes of an `earlier` bake are reused. `progress(what,
    done, total)` hears of each batch captured."""
    scene = result.scene
    grid = None
    positions = [np.zeros((0, 3))]
    if scene.dynamic_meshes:
        bounds = np.stack([np.concatenate([m.positions for m in scene.static_meshes]).min(0),
                           np.concatenate([m.positions for m in scene.static_meshes]).max(0)])
        grid = grid_over(bounds, grid_shape)
        positions.append(grid.positions())
    if len(scene.probes):
        positions.append(np.asarray(scene.probes, float).reshape(-1, 3))
    positions = np.concatenate(positions)
    if not len(positions):
        return None
    capturer = Capturer(rt, result.bvh, result.atlas.layout.uv, result.two_sided,
                        result.image(result.radiance, dilated=True), scene.environment, size, lmax)
    keys = probe_keys(scene_key(scene, result.settings), positions, size, lmax)
    return update_probes(capturer, positions, keys, probe_cache(earlier), grid, progress)


CAPTURE_BATCH = 16  # probes captured a launch, so progress can be shown


def update_probes(capturer, positions: np.ndarray, keys: list[str],
                  cache: dict[str, tuple[np.ndarray, bool]], grid: ProbeGrid | None = None,
                  progress=None) -> ProbeSet:
    """Capture the probes whose keys are not in `cache` (key -> (coeffs, inside))."""
    positions = np.asarray(positions, float).reshape(-1, 3)
    stale = [i for i, k in enumerate(keys) if k not in cache]
    for first in range(0, len(stale), CAPTURE_BATCH):
        batch = stale[first:first + CAPTURE_BATCH]
        cap = capturer.capture(positions[batch])
        for n, i in enumerate(batch):
            cache[keys[i]] = (cap.coeffs[n], bool(cap.backface_fraction[n] > INSIDE_FRACTION))
        if progress:
            progress("probes", first + len(batch), len(stale))
    coeffs = np.stack([cache[k][0] for k in keys]) if keys else np.zeros((0, 1, 3))
    inside = np.array([cache[k][1] for k in keys], bool)
    return ProbeSet(positions, coeffs, inside, list(keys), capturer.lmax, grid, stale)


def probe_cache(probes: ProbeSet | None) -> dict[str, tuple[np.ndarray, bool]]:
    """An earlier bake's probes by key, for update_probes (nothing if there were none)."""
    if probes is None:
        return {}
    return {k: (c, bool(i)) for k, c, i in zip(probes.keys, probes.coeffs, probes.inside)}
