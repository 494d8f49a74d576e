"""SH probes for dynamic objects (paper §5.2.2–5.2.4): where they go, how a point between them
is lit, and the files they are written to (what they see, and which are stale:
gi.probes.bake).

- Placement: a grid over the static scene's bounds when the scene has dynamic meshes, plus the
  positions a scene file asks for. A probe that sees back faces over more than
  `INSIDE_FRACTION` of its sphere is inside geometry: kept in the files, flagged, and left out
  of interpolation.
- Interpolation: trilinear over the grid's 8 corners around a point, renormalised over the
  corners that are not inside geometry (the nearest valid probe when none is).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gi.sh.folder import CONVENTION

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
