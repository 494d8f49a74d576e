"""`gi-bake sample`: the baked irradiance at given points, for comparing a bake with
measurements or another renderer. Each point goes to the surface it lies on: of the texel
samples nearest to it (CANDIDATES of them), the one whose triangle passes closest to the point
(not merely the nearest sample, which beside a thin wall can be on the wall's other side); the
point is projected onto that triangle and the lightmap read bilinearly at its UV, which with
gutters of at least 2 texels never reaches another chart, and leaves out texels the leak guard
rejected (their sample lay inside a wall: their value is their neighbours', from either side).
Given normals with the points, a directional bake answers E for those normals from its L1 SH
(`irradiance_at`, the Python API of the same query)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.limits import MAX_COORDINATE
from gi.output.folder import BakeFolder, Texels
from gi.scene.model import triangle_areas
from gi.sh.lightmap import irradiance


CANDIDATES = 8  # nearest texel samples whose triangles a point is tried against
HEADER = ("x", "y", "z", "nx", "ny", "nz")  # the points file's columns (the normals optional)


def read_points(path: Path) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """(points (n, 3), unit normals (n, 3) or None, each point's line in the file (n,)) from CSV
    rows x,y,z or x,y,z,nx,ny,nz (every row the same; an optional header of those names; blank
    lines skipped)."""
    if not path.is_file():
        raise GiError(f"{path}: no such file")
    rows, lines = [], []
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise GiError(f"{path}: not a text file: expected CSV rows x,y,z") from None
    if "\0" in text:
        raise GiError(f"{path}: not a text file: expected CSV rows x,y,z")
    with io.StringIO(text, newline="") as f:
        for n, row in enumerate(csv.reader(f), 1):
            cells = [c.strip() for c in row]
            while cells and not cells[-1]:
                cells.pop()
            if not cells:
                continue
            if n == 1 and [c.lower() for c in cells] in (list(HEADER[:3]), list(HEADER)):
                continue  # the header
            width = len(rows[0]) if rows else len(cells)
            try:
                if len(cells) not in (3, 6) or len(cells) != width:
                    raise ValueError
                rows.append([float(v) for v in cells])
                lines.append(n)
            except ValueError:
                want = {3: "x,y,z", 6: "x,y,z,nx,ny,nz"}.get(width, "x,y,z or x,y,z,nx,ny,nz")
                raise GiError(f"{path}:{n}: expected {want} numbers, got {','.join(row)!r}") \
                    from None
    data = np.array(rows, float).reshape(len(rows), -1 if rows else 3)
    if not np.all(np.isfinite(data)):
        raise GiError(f"{path}: points and normals must be finite")
    pts, lines = data[:, :3], np.array(lines, int)
    if len(pts) and np.abs(pts).max() > MAX_COORDINATE:
        raise GiError(f"{path}: a point lies {np.abs(pts).max():.3g} m out; gi works within "
                      f"{MAX_COORDINATE:.0e} m")
    if data.shape[1] == 3:
        return pts, None, lines
    length = np.linalg.norm(data[:, 3:], axis=1)
    if np.any(length < 1e-6):
        line = lines[int(np.argmax(length < 1e-6))]
        raise GiError(f"{path}:{line}: the normal is zero: give a direction nx,ny,nz")
    return pts, data[:, 3:] / length[:, None], lines


def bilinear(image: np.ndarray, xy: np.ndarray, skip: np.ndarray | None = None) -> np.ndarray:
    """Bilinear lookup at texel-space coordinates (texel centres at i + 1/2), clamped. `skip`
    (H, W) bool: texels left out, the other taps' weights renormalised (all four skipped: the
    plain lookup)."""
    h, w = image.shape[:2]
    x = np.clip(xy[:, 0] - 0.5, 0, w - 1)
    y = np.clip(xy[:, 1] - 0.5, 0, h - 1)
    x0, y0 = np.minimum(x.astype(int), w - 2).clip(0), np.minimum(y.astype(int), h - 2).clip(0)
    fx, fy = (x - x0), (y - y0)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    taps = [(y0, x0, (1 - fx) * (1 - fy)), (y0, x1, fx * (1 - fy)), (y1, x0, (1 - fx) * fy),
            (y1, x1, fx * fy)]
    if skip is not None:
        kept = [wt * ~skip[ty, tx] for ty, tx, wt in taps]
        total = sum(kept)
        ok = total > 0
        taps = [(ty, tx, np.where(ok, k / np.where(ok, total, 1), wt))
                for (ty, tx, wt), k in zip(taps, kept)]
    return sum(image[ty, tx] * wt[:, None] for ty, tx, wt in taps)


def closest_barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentrics of the point of each triangle (n, 3, 3) nearest to p (n, 3)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b - a, c - a
    n = np.cross(e1, e2)
    n2 = np.maximum(np.einsum("ij,ij->i", n, n), 1e-300)
    q = p - (np.einsum("ij,ij->i", p - a, n) / n2)[:, None] * n  # onto the plane
    v = np.einsum("ij,ij->i", np.cross(q - a, e2), n) / n2
    w = np.einsum("ij,ij->i", np.cross(e1, q - a), n) / n2
    bary = np.stack([1 - v - w, v, w], axis=1).clip(0, None)
    return bary / np.maximum(bary.sum(axis=1, keepdims=True), 1e-300)


OFF_SURFACE_TEXELS = 4  # a point farther than this from every baked triangle is not on one


def texel_size(texels) -> float:
    """The side of the mean texel in metres: the baked area over the texel count."""
    area = float(triangle_areas(texels.tri_pos.astype(float)).sum())
    return float(np.sqrt(area / max(len(texels.texel), 1)))


@dataclass
class Irradiance:
    """What `irradiance_at` answers: E (n, 3) at each point, each point's distance to the
    surface it was read on in mean texels (above OFF_SURFACE_TEXELS: off every baked surface),
    and whether E is for the normals asked (False: the bake has no directional lightmap, or
    none were given, and E is for the surface's own normal)."""

    e: np.ndarray
    off_surface: np.ndarray
    for_normals: bool


def irradiance_at(folder: BakeFolder | str | Path, points: np.ndarray,
                  normals: np.ndarray | None = None) -> Irradiance:
    """The baked irradiance at points (n, 3) on the bake's surfaces. With unit `normals`
    (n, 3) and a directional bake, E for those normals by the paper's eq. 8 in l <= 1 from the
    texel's L1 SH (gi.sh.lightmap.irradiance): a normal-mapped pixel's, or a small object's
    resting there; else the lightmap's E, for the surface's own normal."""
    folder = folder if isinstance(folder, BakeFolder) else BakeFolder(folder).require()
    pts = np.asarray(points, float).reshape(-1, 3)
    texels = folder.texels()
    directional = normals is not None and folder.has_sh()
    if directional:
        sh, _ = folder.sh()
        coeffs, gap = lookup(sh.reshape(sh.shape[:2] + (12,)), pts, texels)
        e = irradiance(coeffs.reshape(-1, 4, 3), np.asarray(normals, float).reshape(-1, 3))
    else:
        e, gap = sample_image(folder, pts, "lightmap", texels)
    return Irradiance(e, gap / max(texel_size(texels), 1e-300), directional)


def sample_points(folder: BakeFolder, points_csv: Path
                  ) -> tuple[np.ndarray, Irradiance, np.ndarray]:
    """(n, 6 or 9) rows x, y, z[, nx, ny, nz], E_r, E_g, E_b of the points (and normals) in a
    CSV file, what `irradiance_at` said of them, and each point's line in the file."""
    pts, normals, lines = read_points(points_csv)
    got = irradiance_at(folder, pts, normals)
    given = [pts] if normals is None else [pts, normals]
    return np.concatenate(given + [got.e], axis=1), got, lines


def sample_image(folder: BakeFolder, pts: np.ndarray, name: str,
                 texels: Texels | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(n, C) one of the bake's images (BakeFolder.image) read at points (n, 3): the
    lightmap's E, or the error image's relative standard error beside it; and (n,) each
    point's distance to the triangle it was read on, in metres. `texels`: the folder's, when
    the caller has read them already."""
    texels = texels if texels is not None else folder.texels()
    image = folder.image(name)
    return lookup(image if image.ndim == 3 else image[..., None], pts, texels)


def lookup(image: np.ndarray, pts: np.ndarray, texels: Texels) -> tuple[np.ndarray, np.ndarray]:
    """(n, C) an atlas image (H, W, C) read at points (n, 3), and (n,) each point's distance
    to the triangle it was read on, in metres (the module's comment says how)."""
    from scipy.spatial import cKDTree  # here: every gi-bake command imports this module

    tri_pos, tri_uv = texels.tri_pos.astype(float), texels.tri_uv.astype(float)
    k = min(CANDIDATES, len(texels.position))
    _, near = cKDTree(texels.position).query(pts, k=k)
    near = near.reshape(len(pts), k)
    tris = texels.triangle[near]  # (n, k) candidate triangles
    flat = tris.ravel()
    w = closest_barycentric(np.repeat(pts, k, axis=0), tri_pos[flat])
    gap = np.linalg.norm(np.einsum("nk,nkc->nc", w, tri_pos[flat]) - np.repeat(pts, k, axis=0),
                         axis=1).reshape(len(pts), k)
    best = np.argmin(gap, axis=1)  # the first (nearest sample) among equals
    tri = tris[np.arange(len(pts)), best]
    w = w.reshape(len(pts), k, 3)[np.arange(len(pts)), best]
    uv = np.einsum("nk,nkc->nc", w, tri_uv[tri])
    # a texel the leak guard rejected holds its neighbours' value, from either side of the
    # wall whose inside its sample lay in: it takes no part where others can answer
    skip = np.zeros(texels.height * texels.width, bool)
    skip[texels.texel[texels.rejected]] = True
    return (bilinear(image, uv, skip.reshape(texels.height, texels.width)),
            gap[np.arange(len(pts)), best])
