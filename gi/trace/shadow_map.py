"""Depth-buffer shadow maps for directional lights (paper §6.2; kernels/shadow_map.cl).

`--shadows map` replaces the shadow ray of every directional light by a lookup in its map: the
static triangles rasterised orthographically along the light, one depth per pixel. Its errors
are the classic three, each tied to a setting: acne (a surface shadowing itself: `bias` too
small), peter-panning (shadows detached from their casters: `bias` too large) and aliasing
(jagged, misplaced edges: `resolution` too low; `pcf` softens them). With more than one
shadow sample a texel, the taps spread over the texel's footprint and a sun's disc as the
rays do, the disc's width from the blockers' mean depth (percentage-closer soft shadows;
kernels/direct.cl's map_fraction, docs/methods.md). Point, spot and area lights keep their
shadow rays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.core.errors import SettingError
from gi.core.runtime import Runtime, check_allocation, device_buffer, get_program, to_device
from gi.trace.ortho import bounding_sphere, ortho_frame, raster_sizes

DIRECTIONAL = 0  # gi.bake.direct.LIGHT_KIND["directional"]
FAR = np.float32(np.inf).view(np.uint32)  # an empty pixel: nothing between light and scene


@dataclass(frozen=True)
class ShadowMapSettings:
    resolution: int = 2048  # pixels along each side of the map
    bias: float = 0.5  # depth bias in map pixels (on top of the receiver-plane bias)
    pcf: int = 1  # percentage-closer filter radius: (2 pcf + 1)^2 taps

    def check(self) -> "ShadowMapSettings":
        if not 16 <= self.resolution <= 16384:
            raise SettingError("ShadowMapSettings.resolution", self.resolution,
                               "use 16 .. 16384")
        if not (np.isfinite(self.bias) and self.bias >= 0):
            raise SettingError("ShadowMapSettings.bias", self.bias,
                               "a finite number of map pixels >= 0")
        if not 0 <= self.pcf <= 8:
            raise SettingError("ShadowMapSettings.pcf", self.pcf,
                               "a filter radius of 0 .. 8 pixels")
        return self


@dataclass
class ShadowMaps:
    """One map per directional light, as plain arrays (they travel with a
    gi.bake.passes.BakeJob)."""

    frames: np.ndarray  # (M, 16) float32 ortho.cl frames
    depth: np.ndarray  # (M, res * res) uint32: float bits of the nearest depth
    index: np.ndarray  # (L,) int32: each light's map, -1 for lights that cast shadow rays
    settings: ShadowMapSettings

    @property
    def resolution(self) -> int:
        return self.settings.resolution


def mapped_lights(maps: ShadowMaps | None) -> int:
    """How many lights a shadow map serves (they cast no shadow rays): 0 without maps."""
    return 0 if maps is None else int((maps.index >= 0).sum())


def mapped_kinds(lights: np.ndarray) -> np.ndarray:
    """The rows of `lights` (gi.bake.direct.pack_lights) that get a shadow map: the
    directional ones."""
    return np.nonzero(lights[:, 0] == DIRECTIONAL)[0] if len(lights) else np.zeros(0, int)


def shadow_maps(rt: Runtime, triangles: np.ndarray, lights: np.ndarray,
                settings: ShadowMapSettings) -> ShadowMaps:
    """Rasterise (F, 3, 3) triangles into a map for each directional row of `lights`
    (gi.bake.direct.pack_lights)."""
    settings.check()
    res = settings.resolution
    directional = mapped_kinds(lights)
    index = np.full(len(lights), -1, np.int32)
    index[directional] = np.arange(len(directional))
    check_allocation(rt, 4 * res * res, "ShadowMapSettings.resolution")
    centre, radius = bounding_sphere(triangles)
    tris = to_device(rt, np.ascontiguousarray(triangles, np.float32))
    prg = get_program(rt, "shadow_map.cl")
    frames = np.zeros((len(directional), 16), np.float32)
    depth = np.empty((len(directional), res * res), np.uint32)
    buf = device_buffer(rt, 4 * res * res)
    for m, row in enumerate(directional):
        frames[m] = ortho_frame(lights[row, 7:10], centre, radius, res)
        cl.enqueue_fill_buffer(rt.queue, buf, FAR, 0, 4 * res * res)
        prg.shadow_rasterize(rt.queue, *raster_sizes(len(triangles)), tris,
                             np.int32(len(triangles)), to_device(rt, frames[m]), buf)
        cl.enqueue_copy(rt.queue, depth[m], buf)
    return ShadowMaps(frames, depth, index, settings)


INSET_PIXELS = 2.0  # how far lookups are drawn into their triangle, in map pixels


def lookup_points(maps: ShadowMaps, corners: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """(T, 3) where each texel looks the maps up: its sample point (barycentrics `bary` on its
    triangle `corners`, (T, 3, 3)), moved towards the centroid just enough to lie INSET_PIXELS
    map pixels inside every edge (at most to the centroid of a smaller triangle).

    A texel cut by its chart's edge samples the nearest point of its triangle, on the edge:
    where two surfaces meet (a corner of the room, a shelf against a wall) that point lies on
    the other surface's plane too, at the very depth the map holds for it, and the depth test
    cannot tell in front from behind there, at any resolution or bias: the sun leaked into 3%
    of the room's texels. Inside its triangle the point lies behind the other surface by about
    the inset, which the bias then resolves; points already that far inside do not move, and
    the inset shrinks with the map's pixels, so the map's answer converges to the rays'."""
    margin = INSET_PIXELS * (float(maps.frames[:, 12].max()) if len(maps.frames) else 0.0)
    c = corners.astype(np.float64)
    b = bary.astype(np.float64)
    area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    # the altitude onto edge i (opposite corner i): distance to it = bary_i x altitude_i
    edges = np.stack([c[:, 2] - c[:, 1], c[:, 0] - c[:, 2], c[:, 1] - c[:, 0]], axis=1)
    altitude = area2[:, None] / np.maximum(np.linalg.norm(edges, axis=2), 1e-30)
    # bary(t) = (1 - t) b + t / 3; the least t putting every edge `margin` away
    need = margin / np.maximum(altitude, 1e-30)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_edge = np.where(b < need, (need - b) / np.maximum(1 / 3 - b, 1e-12), 0.0)
    t = np.clip(t_edge.max(axis=1), 0.0, 1.0)[:, None]
    moved = (1 - t) * b + t / 3
    return np.einsum("tk,tkc->tc", moved, c).astype(np.float32)


def shadow_map_args(rt: Runtime, maps: ShadowMaps | None, light_count: int,
                    points: np.ndarray | None = None) -> tuple:
    """direct.cl's shadow-map arguments on the device: every light casting rays when `maps`
    is None or holds no map; `points`: lookup_points (needed with maps)."""
    if maps is None or not len(maps.frames):
        index, frames, depth, res, bias, pcf = (np.full(max(light_count, 1), -1, np.int32),
                                                np.zeros(16, np.float32),
                                                np.zeros(1, np.uint32), 1, 0.0, 0)
        points = np.zeros(3, np.float32)
    else:
        index, frames, depth = maps.index, maps.frames, maps.depth
        res, bias, pcf = maps.resolution, maps.settings.bias, maps.settings.pcf
    return (to_device(rt, index), to_device(rt, frames), to_device(rt, depth),
            to_device(rt, np.ascontiguousarray(points, np.float32)), np.int32(res),
            np.float32(bias), np.int32(pcf))
