"""Environment-map layouts: texel order, directions and exact solid angles, in float64.

The float64 twin of `kernels/envmap_layout.cl` (the tests hold the kernel to it), plus the
image <-> texel conversions and the layout detection of `gi-bake sh`. Conventions are in
docs/conventions.md; in short, with texel t flat as [side or face][row][column], row 0 at top:

- ``paraboloid`` (paper §5.2.2), 2 sides of N x N; image: the +Z side stacked over the -Z side
  (N wide, 2N tall), or side by side when asked for explicitly.
- ``cube``, 6 faces of N x N in the OpenGL/KTX order +X, -X, +Y, -Y, +Z, -Z; image: a vertical
  (N x 6N) or horizontal (6N x N) strip in that order.
- ``equirect``, 2N x N latitude-longitude as three.js reads it; the top row is +Y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.core.errors import GiError

LAYOUTS = ("paraboloid", "cube", "equirect")
LAYOUT_CODE = {"paraboloid": 0, "cube": 1, "equirect": 2}  # the kernels' ENV_LAYOUT


@dataclass(frozen=True)
class Layout:
    """One environment-map layout at resolution n (the side of one face / the height)."""

    kind: str
    n: int

    def __post_init__(self) -> None:
        if self.kind not in LAYOUTS:
            raise GiError(f"unknown layout {self.kind!r}: use one of {', '.join(LAYOUTS)}")
        if self.n < 2:
            raise GiError(f"{self.kind} resolution {self.n} is too small: use at least 2")

    @property
    def texel_count(self) -> int:
        return (6 if self.kind == "cube" else 2) * self.n * self.n

    @property
    def code(self) -> int:
        return LAYOUT_CODE[self.kind]


# --- directions ---------------------------------------------------------------------------


def paraboloid_directions(n: int) -> np.ndarray:
    """(2, n, n, 3) directions of the paraboloid texels; rim texels look along the rim."""
    h = 2.0 / n
    c = h * (np.arange(n) + 0.5) - 1.0
    s, t = np.meshgrid(c, -c)  # t = 1 - 2(j+1/2)/n: row 0 at the top
    r2 = s * s + t * t
    k = np.where(r2 > 1.0, 1.0 / np.sqrt(np.maximum(r2, 1.0)), 1.0)
    s, t = s * k, t * k
    q = 1.0 + s * s + t * t
    z = np.maximum(1.0 - s * s - t * t, 0.0)
    front = np.stack([2 * s, 2 * t, z], axis=-1) / q[..., None]
    back = front * np.array([1.0, 1.0, -1.0])
    return np.stack([front, back])


def cube_directions(n: int) -> np.ndarray:
    """(6, n, n, 3) unit directions, OpenGL face orientation."""
    c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    sc, tc = np.meshgrid(c, c)
    one = np.ones_like(sc)
    faces = [
        (one, -tc, -sc),
        (-one, -tc, sc),
        (sc, one, tc),
        (sc, -one, -tc),
        (sc, -tc, one),
        (-sc, -tc, -one),
    ]
    d = np.stack([np.stack(f, axis=-1) for f in faces])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def equirect_directions(n: int) -> np.ndarray:
    """(n, 2n, 3) directions: beta = pi(1/2 - v), alpha = 2 pi (u - 1/2)."""
    w = 2 * n
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(n) + 0.5) / n
    alpha, beta = np.meshgrid(2 * np.pi * (u - 0.5), np.pi * (0.5 - v))
    cb = np.cos(beta)
    return np.stack([cb * np.cos(alpha), np.sin(beta), cb * np.sin(alpha)], axis=-1)


def directions(layout: Layout) -> np.ndarray:
    """(T, 3) float64 texel directions in flat texel order."""
    fn = {"paraboloid": paraboloid_directions, "cube": cube_directions,
          "equirect": equirect_directions}[layout.kind]
    return fn(layout.n).reshape(-1, 3)


# --- solid angles -------------------------------------------------------------------------


def _paraboloid_primitive(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """h(s, t) with d omega over [s0,s1]x[t0,t1] = h(s1,t1) - h(s0,t1) - h(s1,t0) + h(s0,t0).

    From Green's theorem on d omega = 4/(1+s^2+t^2)^2 ds dt (docs/conventions.md).
    """
    a = np.sqrt(1.0 + s * s)
    b = np.sqrt(1.0 + t * t)
    return 2 * s / a * np.arctan(t / a) + 2 * t / b * np.arctan(s / b)


def _disk_square_area(s0, s1, t0, t1, samples: int = 48) -> np.ndarray:
    """Paraboloid solid angle of (square ∩ unit disk), integrating along s = sin(phi).

    For fixed s the t-integral of 4/(1+s^2+t^2)^2 is closed form. Between the points where the
    rim crosses t = t0 or t = t1 the rest is smooth in phi (s = sin phi turns the rim's
    sqrt(1 - s^2) into cos phi), so Gauss-Legendre converges to float64 precision.
    """
    x, w = np.polynomial.legendre.leggauss(samples)

    def inner(s, ta, tb):  # closed-form integral over t in [ta, tb]
        a2 = 1.0 + s * s
        a = np.sqrt(a2)

        def g(t):
            return 2.0 * (t / (a2 * (a2 + t * t)) + np.arctan(t / a) / (a2 * a))

        return np.where(tb > ta, g(tb) - g(ta), 0.0)

    lo_s, hi_s = np.clip(s0, -1.0, 1.0), np.clip(s1, -1.0, 1.0)
    cuts = [lo_s, hi_s]
    for tt in (t0, t1):
        r = np.sqrt(np.maximum(1.0 - tt * tt, 0.0))
        for c in (-r, r):
            cuts.append(np.clip(c, lo_s, hi_s))
    phi = np.arcsin(np.sort(np.stack(cuts), axis=0))
    total = np.zeros(np.shape(s0))
    for lo, hi in zip(phi[:-1], phi[1:]):
        half = 0.5 * (hi - lo)[..., None]
        p = 0.5 * (lo + hi)[..., None] + half * x
        s, rim = np.sin(p), np.cos(p)
        ta = np.maximum(np.asarray(t0)[..., None], -rim)
        tb = np.minimum(np.asarray(t1)[..., None], rim)
        total += half[..., 0] * np.sum(w * inner(s, ta, tb) * rim, axis=-1)
    return total


def paraboloid_solid_angles(n: int) -> np.ndarray:
    """(2, n, n) exact texel solid angles; rim texels count only their part inside the disk."""
    h = 2.0 / n
    edges = h * np.arange(n + 1) - 1.0
    s0, t0 = np.meshgrid(edges[:-1], -edges[1:])  # rows top to bottom: t0 is the lower edge
    s1, t1 = s0 + h, t0 + h
    far = np.maximum(abs(s0), abs(s1)) ** 2 + np.maximum(abs(t0), abs(t1)) ** 2
    near_s = np.where((s0 < 0) & (s1 > 0), 0.0, np.minimum(abs(s0), abs(s1)))
    near_t = np.where((t0 < 0) & (t1 > 0), 0.0, np.minimum(abs(t0), abs(t1)))
    near = near_s**2 + near_t**2
    p = _paraboloid_primitive
    dw = p(s1, t1) - p(s0, t1) - p(s1, t0) + p(s0, t0)
    rim = (far > 1.0) & (near < 1.0)
    dw[rim] = _disk_square_area(s0[rim], s1[rim], t0[rim], t1[rim])
    dw[near >= 1.0] = 0.0
    return np.stack([dw, dw])


def cube_solid_angles(n: int) -> np.ndarray:
    """(6, n, n) texel solid angles by the atan corner formula."""
    e = 2.0 * np.arange(n + 1) / n - 1.0
    x, y = np.meshgrid(e, e)
    f = np.arctan2(x * y, np.sqrt(1.0 + x * x + y * y))
    dw = f[1:, 1:] - f[:-1, 1:] - f[1:, :-1] + f[:-1, :-1]
    return np.broadcast_to(dw, (6, n, n)).copy()


def equirect_solid_angles(n: int) -> np.ndarray:
    """(n, 2n) texel solid angles (sin b0 - sin b1) * d alpha."""
    beta = np.pi * (0.5 - np.arange(n + 1) / n)
    row = (np.sin(beta[:-1]) - np.sin(beta[1:])) * (2 * np.pi / (2 * n))
    return np.repeat(row[:, None], 2 * n, axis=1)


def solid_angles(layout: Layout) -> np.ndarray:
    """(T,) float64 texel solid angles in flat texel order; they sum to 4 pi."""
    fn = {"paraboloid": paraboloid_solid_angles, "cube": cube_solid_angles,
          "equirect": equirect_solid_angles}[layout.kind]
    return fn(layout.n).reshape(-1)


# --- images <-> texels --------------------------------------------------------------------


def detect_layout(shape: tuple[int, ...], kind: str = "auto") -> tuple[Layout, str]:
    """The layout of an H x W image and how it is arranged ('stacked', 'side', 'strip-v', ...)."""
    h, w = shape[:2]
    if kind == "auto":
        if w == 2 * h:
            kind = "equirect"
        elif h == 2 * w:
            kind = "paraboloid"
        elif h == 6 * w or w == 6 * h:
            kind = "cube"
        else:
            raise GiError(
                f"a {w}x{h} image fits no layout: equirect is 2N x N, paraboloid N x 2N "
                "(+Z over -Z), cube a 6N x N or N x 6N strip; or pass --layout"
            )
    if kind == "equirect" and w == 2 * h:
        return Layout("equirect", h), "equirect"
    if kind == "paraboloid":
        if h == 2 * w:
            return Layout("paraboloid", w), "stacked"
        if w == 2 * h:
            return Layout("paraboloid", h), "side"
    if kind == "cube":
        if h == 6 * w:
            return Layout("cube", w), "strip-v"
        if w == 6 * h:
            return Layout("cube", h), "strip-h"
    if kind not in LAYOUTS:
        raise GiError(f"unknown layout {kind!r}: use auto, {', '.join(LAYOUTS)}")
    raise GiError(f"a {w}x{h} image is not a {kind} map (see docs/conventions.md for shapes)")


def image_to_texels(image: np.ndarray, arrangement: str) -> np.ndarray:
    """(T, C) texels in flat layout order from an H x W x C image."""
    c = image.shape[2]
    if arrangement in ("equirect", "stacked", "strip-v"):
        return image.reshape(-1, c)
    n = image.shape[0]
    parts = image.shape[1] // n  # 'side' (2) or 'strip-h' (6)
    return image.reshape(n, parts, n, c).transpose(1, 0, 2, 3).reshape(-1, c)


def texels_to_image(texels: np.ndarray, layout: Layout) -> np.ndarray:
    """The canonical image of a layout (paraboloid stacked, cube as a vertical strip)."""
    n = layout.n
    width = 2 * n if layout.kind == "equirect" else n
    return texels.reshape(-1, width, texels.shape[-1])


def direction_to_texel(layout: Layout, d: np.ndarray) -> np.ndarray:
    """Flat index of the texel each unit direction d (..., 3) falls in (nearest lookup)."""
    n = layout.n
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    if layout.kind == "equirect":
        beta = np.arcsin(np.clip(y, -1.0, 1.0))
        alpha = np.arctan2(z, x)
        i = np.clip(((alpha / (2 * np.pi) + 0.5) * 2 * n).astype(int), 0, 2 * n - 1)
        j = np.clip(((0.5 - beta / np.pi) * n).astype(int), 0, n - 1)
        return j * 2 * n + i
    if layout.kind == "paraboloid":
        side = (z < 0).astype(int)
        s = x / (1.0 + abs(z))
        t = y / (1.0 + abs(z))
        i = np.clip(((s + 1.0) * 0.5 * n).astype(int), 0, n - 1)
        j = np.clip(((1.0 - t) * 0.5 * n).astype(int), 0, n - 1)
        return (side * n + j) * n + i
    ax, ay, az = abs(x), abs(y), abs(z)
    face = np.where((ax >= ay) & (ax >= az), np.where(x > 0, 0, 1),
                    np.where(ay >= az, np.where(y > 0, 2, 3), np.where(z > 0, 4, 5)))
    ma = np.maximum(np.maximum(ax, ay), az)
    sc = np.select([face == 0, face == 1, face == 2, face == 3, face == 4], [-z, z, x, x, x], -x)
    tc = np.select([face == 0, face == 1, face == 2, face == 3, face == 4], [-y, -y, z, -z, -y], -y)
    i = np.clip(((sc / ma + 1.0) * 0.5 * n).astype(int), 0, n - 1)
    j = np.clip(((tc / ma + 1.0) * 0.5 * n).astype(int), 0, n - 1)
    return (face * n + j) * n + i
