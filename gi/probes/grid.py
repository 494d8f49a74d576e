"""SH probes for dynamic objects (paper §5.2.2–5.2.4): where they go, what they see, which are
stale, how a point between them is lit, and the files they are written to.

- Placement: a grid over the static scene's bounds when the scene has dynamic meshes, plus the
  positions a scene file asks for. A probe that sees back faces over more than
  `INSIDE_FRACTION` of its sphere is inside geometry: kept in the files, flagged, and left out
  of interpolation.
- Keys: each probe's result is keyed by a hash of everything it sees (static geometry,
  materials, lights, environment, bake settings) and of its position and capture settings.
  Dynamic meshes are not in the key: moving one recomputes nothing. Changing a light or the sky
  changes every key.
- Interpolation: trilinear over the grid's 8 corners around a point, renormalised over the
  corners that are not inside geometry (the nearest valid probe when none is).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from gi.bake.cache import scene_key
from gi.bake.result import BakeResult
from gi.core.runtime import Runtime
from gi.probes.capture import Capturer
from gi.sh.environment import CONVENTION

INSIDE_FRACTION = 0.25
PROBE_LMAX = 2  # the band limit of baked probes (three.js LightProbe: 2)


@dataclass
class ProbeGrid:
    origin: np.ndarray  # (3,) position of probe (0, 0, 0)
    step: np.ndarray  # (3,) spacing
    shape: tuple[int, int, int]

    def positions(self) -> np.ndarray:
        """(nx*ny*nz, 3), x fastest."""
        ix, iy, iz = np.meshgrid(*(np.arange(s) for s in self.shape), indexing="ij")
        idx = np.stack([ix, iy, iz], -1).transpose(2, 1, 0, 3).reshape(-1, 3)
        return self.origin + idx * self.step

    def flat(self, i: int, j: int, k: int) -> int:
        return (k * self.shape[1] + j) * self.shape[0] + i


def grid_over(bounds: np.ndarray, shape: tuple[int, int, int] | None = None,
              spacing: float = 1.0) -> ProbeGrid:
    """A grid inside the bounds, half a cell in from every side."""
    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    extent = np.maximum(hi - lo, 1e-9)
    if shape is None:
        shape = tuple(int(v) for v in np.clip(np.round(extent / spacing), 2, 8))
    n = np.asarray(shape, float)
    step = extent / n
    return ProbeGrid(lo + step / 2, step, tuple(int(s) for s in shape))


@dataclass
class ProbeSet:
    positions: np.ndarray  # (P, 3)
    coeffs: np.ndarray  # (P, K, 3) radiance L_lm
    inside: np.ndarray  # (P,) bool: inside geometry, not interpolated
    keys: list[str]
    lmax: int
    grid: ProbeGrid | None = None  # the first grid.size probes form the grid
    recomputed: list[int] = field(default_factory=list)  # which probes this update captured

    def irradiance_coeffs_at(self, point) -> np.ndarray:
        """(K, 3) L_lm at a point: trilinear over the grid, skipping probes inside geometry."""
        p = np.asarray(point, float)
        valid = ~self.inside
        if self.grid is None:
            candidates = np.nonzero(valid)[0] if valid.any() else np.arange(len(self.positions))
            d = np.linalg.norm(self.positions[candidates] - p, axis=1)
            return self.coeffs[candidates[np.argmin(d)]]
        g = self.grid
        u = np.clip((p - g.origin) / g.step, 0, np.asarray(g.shape) - 1)
        i0 = np.minimum(np.floor(u).astype(int), np.asarray(g.shape) - 2).clip(0)
        f = u - i0
        total, weight = np.zeros(self.coeffs.shape[1:]), 0.0
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    i, j, k = (min(i0[0] + dx, g.shape[0] - 1), min(i0[1] + dy, g.shape[1] - 1),
                               min(i0[2] + dz, g.shape[2] - 1))
                    w = ((f[0] if dx else 1 - f[0]) * (f[1] if dy else 1 - f[1])
                         * (f[2] if dz else 1 - f[2]))
                    idx = g.flat(i, j, k)
                    if valid[idx] and w > 0:
                        total += w * self.coeffs[idx]
                        weight += w
        if weight > 0:
            return total / weight
        grid_n = int(np.prod(g.shape))
        ok = np.nonzero(valid[:grid_n])[0]
        if not len(ok):
            return self.coeffs[0]
        return self.coeffs[ok[np.argmin(np.linalg.norm(self.positions[ok] - p, axis=1))]]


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
                        result.image(result.radiance, rt), scene.environment, size, lmax)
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


def probes_from_json(data: dict) -> ProbeSet:
    """The ProbeSet of a probes.json document (raises ValueError, KeyError or TypeError if
    broken)."""
    items, grid = data["probes"], data.get("grid")
    g = (ProbeGrid(np.asarray(grid["origin"], float), np.asarray(grid["step"], float),
                   tuple(grid["shape"])) if grid else None)
    return ProbeSet(np.array([p["position"] for p in items], float).reshape(-1, 3),
                    np.array([p["coefficients"] for p in items], float),
                    np.array([p["inside"] for p in items], bool), [p["key"] for p in items],
                    int(data["lmax"]), g)


def probes_to_json(probes: ProbeSet) -> dict:
    """probes.json: gi's convention, every probe with its key."""
    grid = None
    if probes.grid is not None:
        grid = {"origin": probes.grid.origin.tolist(), "step": probes.grid.step.tolist(),
                "shape": list(probes.grid.shape), "order": "x fastest, then y, then z; the "
                "first nx*ny*nz probes"}
    return {"lmax": probes.lmax, "convention": CONVENTION, "grid": grid,
            "probes": [{"position": p.tolist(), "coefficients": c.tolist(), "inside": bool(ins),
                        "key": k}
                       for p, c, ins, k in zip(probes.positions, probes.coeffs, probes.inside,
                                               probes.keys)]}


def probes_to_threejs(probes: ProbeSet) -> list[dict]:
    """probes_threejs.json: three.js LightProbe objects."""
    return [{"type": "LightProbe", "position": p.tolist(), "intensity": 1.0,
             "sh": [float(v) for v in c[:9].ravel()], "inside": bool(ins)}
            for p, c, ins in zip(probes.positions, probes.coeffs, probes.inside)]


def probe_cache(probes: ProbeSet | None) -> dict[str, tuple[np.ndarray, bool]]:
    """An earlier bake's probes by key, for update_probes (nothing if there were none)."""
    if probes is None:
        return {}
    return {k: (c, bool(i)) for k, c, i in zip(probes.keys, probes.coeffs, probes.inside)}
