"""`gi-bake inspect DIR --show irradiance|error|variance|charts|probes`: look where the error is.

Draws a bake's static meshes in 3D with pyvista, textured (nearest texel, so each texel shows)
by one quantity of the atlas through a colour map with its scale bar:

- irradiance: the luminance of E (lightmap.exr);
- error: the estimated relative standard error sigma/E of each texel (error.exr);
- variance: sigma^2, the variance of E's luminance (error.exr x lightmap.exr, squared);
- charts: each UV chart in its own colour (chart.exr);
- probes: the irradiance, with each SH probe of probes.json as a small sphere whose surface at
  normal n shows E(n) = sum_lm A_l L_lm Y_lm(n) (paper eq. 8) on the same colour scale.

Interactive by default; `--screenshot out.png` renders off-screen (EGL, no display needed).
Nothing here makes an OpenCL context: it reads only the files a bake wrote.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gi.core.color import LUMINANCE
from gi.core.errors import GiError, SettingError
from gi.core.fileio import atomic_path
from gi.output.folder import BakeFolder
from gi.probes.grid import ProbeSet
from gi.sh.irradiance import irradiance_f64

SHOW = ("irradiance", "error", "variance", "charts", "probes", "rejected")
CMAP = {"irradiance": "inferno", "error": "viridis", "variance": "magma", "rejected": "cividis"}
TITLE = {"irradiance": "E (luminance)", "error": "relative standard error of E",
         "variance": "variance of E", "rejected": "rejected by the leak guard"}


@dataclass
class InspectedBake:
    """The parts of a bake's output folder that inspect draws."""

    tri_pos: np.ndarray  # (F, 3, 3) layout triangles
    tri_uv: np.ndarray  # (F, 3, 2) lightmap UVs in texels
    width: int
    height: int
    texel: np.ndarray  # (T,) flat indices of the filled texels
    lightmap: np.ndarray  # (H, W, 3) E
    error: np.ndarray  # (H, W) relative standard error
    chart: np.ndarray  # (H, W) chart id, -1 in gutters
    eye: np.ndarray
    target: np.ndarray
    rejected: np.ndarray | None = None  # (T,) bool: texels the leak guard rejected


def read_bake(path: str | Path) -> InspectedBake:
    folder = BakeFolder(path)
    t = folder.texels()
    eye, target, _ = folder.camera()
    return InspectedBake(t.tri_pos, t.tri_uv, t.width, t.height, t.texel,
                         folder.image("lightmap"), folder.image("error"), folder.image("chart"),
                         eye, target, t.rejected)


def quantity(bake: InspectedBake, show: str) -> np.ndarray:
    """(H, W) the scalar a --show draws, per atlas texel."""
    lum = bake.lightmap @ LUMINANCE
    if show in ("irradiance", "probes"):
        return lum
    if show == "error":
        return bake.error
    if show == "variance":
        return (bake.error * lum) ** 2
    if show == "charts":
        return bake.chart
    if show == "rejected":
        out = np.zeros(bake.width * bake.height)
        if bake.rejected is not None:
            out[bake.texel[bake.rejected]] = 1.0
        return out.reshape(bake.height, bake.width)
    raise SettingError("show", show, f"use one of {', '.join(SHOW)}")


LOG_SCALE = ("irradiance", "variance", "probes")  # span decades: a sun patch beside shade


@dataclass(frozen=True)
class Scale:
    lo: float
    hi: float
    log: bool

    def unit(self, values: np.ndarray) -> np.ndarray:
        """values -> [0, 1] along the scale."""
        if self.log:
            v = np.log10(np.maximum(values, self.lo))
            t = (v - np.log10(self.lo)) / (np.log10(self.hi) - np.log10(self.lo))
        else:
            t = (values - self.lo) / (self.hi - self.lo)
        return np.clip(t, 0.0, 1.0)


def value_scale(values: np.ndarray, texel: np.ndarray, show: str) -> Scale:
    """Up to the 99th percentile over the filled texels (one hot texel does not wash out the
    rest); from 0 (linear), or from the 1st percentile but at most 4 decades down (log)."""
    if show == "rejected":  # a mask: 0 kept, 1 rejected
        return Scale(0.0, 1.0, False)
    v = values.ravel()[texel] if len(texel) else np.zeros(1)
    hi = float(np.percentile(v, 99))
    if not hi > 0:
        hi = float(v.max()) if v.max() > 0 else 1.0
    if show not in LOG_SCALE:
        return Scale(0.0, hi, False)
    positive = v[v > 0]
    lo = float(np.percentile(positive, 1)) if len(positive) else hi * 1e-4
    return Scale(min(max(lo, hi * 1e-4), hi * 0.5), hi, True)


def colour_image(values: np.ndarray, show: str, scale: Scale) -> np.ndarray:
    """(H, W, 3) uint8: the colour map of `values`, or one colour per chart."""
    if show == "charts":
        ids = values.astype(np.int64)
        hue = (ids * 0.6180339887) % 1.0  # golden-ratio hues: neighbouring ids look apart
        import matplotlib.colors as mc

        rgb = mc.hsv_to_rgb(np.stack([hue, np.full_like(hue, 0.55), np.full_like(hue, 0.95)],
                                     axis=-1))
        rgb[ids < 0] = 0.25
        return (rgb * 255 + 0.5).astype(np.uint8)
    import matplotlib

    cmap = matplotlib.colormaps[CMAP.get(show, "inferno")]
    return (cmap(scale.unit(values))[..., :3] * 255 + 0.5).astype(np.uint8)


def probe_irradiance(coeffs: np.ndarray, lmax: int, normals: np.ndarray) -> np.ndarray:
    """(N,) luminance of E(n) of one probe at `normals` (paper eq. 8)."""
    return irradiance_f64(np.asarray(coeffs, float), lmax, normals) @ LUMINANCE


def probe_spheres(probes: ProbeSet, bake: InspectedBake, scale: Scale) -> list:
    """A small sphere per probe, each point coloured by E at its normal on `scale`; probes
    inside geometry are left out (they take no part in lighting)."""
    import matplotlib
    import pyvista as pv

    if probes.grid is not None:
        radius = 0.15 * float(np.min(probes.grid.step))
    else:
        radius = 0.02 * float(np.ptp(bake.tri_pos.reshape(-1, 3), axis=0).max())
    cmap = matplotlib.colormaps[CMAP["irradiance"]]
    balls = []
    for p, c, inside in zip(probes.positions, probes.coeffs, probes.inside):
        if inside:
            continue
        ball = pv.Sphere(radius=radius, center=p, theta_resolution=24, phi_resolution=16)
        n = np.asarray(ball.points) - p
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        e = probe_irradiance(c, probes.lmax, n)
        ball["colour"] = (cmap(scale.unit(e))[:, :3] * 255 + 0.5).astype(np.uint8)
        balls.append(ball)
    return balls


def _use_egl_without_display(screenshot: bool) -> None:
    # VTK's wheels pick X by default; with no display (CI, ssh) EGL renders off-screen
    if screenshot or not os.environ.get("DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def inspect_bake(folder: str | Path, show: str, screenshot: str | Path | None = None,
                 size: tuple[int, int] = (960, 720)) -> Path | None:
    """Draw the bake in `folder` coloured by `show`; a PNG when `screenshot` is given."""
    if show not in SHOW:
        raise SettingError("show", show, f"use one of {', '.join(SHOW)}")
    if screenshot is not None and Path(screenshot).suffix.lower() != ".png":
        raise SettingError("screenshot", str(screenshot), "give a .png path")
    bake = read_bake(folder)
    probes = None
    if show == "probes":
        probes = BakeFolder(folder).probes()
        if probes is None:
            raise GiError(f"{folder}: no probes.json (the scene has no dynamic mesh and no "
                          "requested probe)")
    _use_egl_without_display(screenshot is not None)
    import pyvista as pv

    values = quantity(bake, show)
    scale = value_scale(values, bake.texel, show)
    cmap = CMAP.get(show, CMAP["irradiance"])
    texture = pv.Texture(colour_image(values, show, scale))
    texture.interpolate = False  # each texel a flat square: the atlas as the bake sees it
    faces = len(bake.tri_pos)
    mesh = pv.PolyData(bake.tri_pos.reshape(-1, 3),
                       np.column_stack([np.full(faces, 3), np.arange(3 * faces).reshape(-1, 3)]
                                       ).ravel())
    # texel (x, y) -> (s, t); pyvista puts an image's first row at t = 1
    st = bake.tri_uv.reshape(-1, 2) / [bake.width, bake.height]
    mesh.active_texture_coordinates = np.column_stack([st[:, 0], 1.0 - st[:, 1]])

    plotter = pv.Plotter(off_screen=screenshot is not None, window_size=list(size))
    plotter.add_mesh(mesh, texture=texture, lighting=False)
    if show != "charts":  # the scale bar: an invisible point carrying the colour map
        bar = pv.PolyData(bake.tri_pos[:1, 0])
        bar["value"] = np.array([scale.hi])
        plotter.add_mesh(bar, scalars="value", cmap=cmap, clim=(scale.lo, scale.hi),
                         log_scale=scale.log, opacity=0.0, show_scalar_bar=True,
                         scalar_bar_args={"title": TITLE.get(show, TITLE["irradiance"])})
    if probes is not None:
        for ball in probe_spheres(probes, bake, scale):
            plotter.add_mesh(ball, rgb=True, scalars="colour", lighting=False)
    plotter.camera_position = [tuple(bake.eye), tuple(bake.target), (0.0, 1.0, 0.0)]
    plotter.add_text(f"{Path(folder).name}: {show}", font_size=10)
    if screenshot is None:
        plotter.show(title=f"gi-bake inspect {folder} --show {show}")
        return None
    with atomic_path(screenshot) as tmp:
        plotter.screenshot(str(tmp))
    plotter.close()
    return Path(screenshot)
