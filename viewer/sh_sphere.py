"""A sphere lit by SH irradiance, shaded in the fragment shader as the paper's §5.2.4 does:

    E(n) = sum_k L_k A_k(n)      (eq. 8)

with A_k read from the packed A_lm texture (`alm_rgba.exr`: four coefficients per RGBA texel,
the normal map's +Z side left of its -Z side, see docs/conventions.md) at the normal's
paraboloid coordinates, and L_k (`sh.json`) as uniforms. Shown as albedo * E / pi, exposed,
Reinhard tone curve, sRGB: the same display chain as gi's preview PNGs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gi.sh.folder import ALM_RGBA, ShFolder

from .shaders import DISPLAY, SH_IRRADIANCE, set_sh_uniforms

VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_position;
out vec3 v_normal;
void main() {
    v_normal = in_position;  // unit sphere at the origin: the normal is the position
    gl_Position = mvp * vec4(in_position, 1.0);
}
"""

FRAGMENT = """
#version 330
""" + SH_IRRADIANCE + DISPLAY + """
uniform vec3 albedo;
in vec3 v_normal;
out vec4 frag;
void main() {
    frag = display(albedo * sh_irradiance(normalize(v_normal)) / 3.14159265358979);
}
"""


@dataclass(frozen=True)
class SHScene:
    coeffs: np.ndarray  # (K, 3) radiance L_lm, window applied (as in sh.json)
    alm_rgba: np.ndarray  # (G*M, 2M, 4) float32
    m: int

    @property
    def default_exposure(self) -> float:
        """1 / the mean radiance a white sphere sends out (L_00 / sqrt(4 pi)): display only."""
        mean = float(np.mean(self.coeffs[0])) / np.sqrt(4 * np.pi)
        return 1.0 / mean if mean > 0 else 1.0


def load_sh_scene(folder: str | Path) -> SHScene:
    sh = ShFolder(folder)
    sh.need(ALM_RGBA)  # both files there before either is read
    coeffs, _ = sh.coefficients()
    tex = sh.alm_rgba(len(coeffs))
    return SHScene(coeffs, tex, tex.shape[1] // 2)


def uv_sphere(rings: int = 96, segments: int = 192) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), triangle indices (F, 3)) of a unit sphere."""
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1)
    i = np.arange(rings)[:, None] * (segments + 1) + np.arange(segments)[None, :]
    quads = np.stack([i, i + segments + 1, i + 1, i + 1, i + segments + 1, i + segments + 2], -1)
    return v.reshape(-1, 3).astype(np.float32), quads.reshape(-1, 3).astype(np.int32)


class SHSphereRenderer:
    """GL resources for drawing one SHScene; `draw(mvp)` into the bound framebuffer."""

    def __init__(self, ctx, scene: SHScene, exposure: float | None = None,
                 albedo=(1.0, 1.0, 1.0)):
        self.ctx = ctx
        self.program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
        h, w, _ = scene.alm_rgba.shape
        self.texture = ctx.texture((w, h), 4, np.ascontiguousarray(scene.alm_rgba).tobytes(),
                                   dtype="f4")
        self.texture.repeat_x = self.texture.repeat_y = False
        verts, faces = uv_sphere()
        self.vao = ctx.vertex_array(self.program, [(ctx.buffer(verts.tobytes()), "3f",
                                                    "in_position")],
                                    index_buffer=ctx.buffer(faces.tobytes()))
        set_sh_uniforms(self.program, scene.coeffs, scene.m)
        self.program["albedo"].value = tuple(float(a) for a in albedo)
        self.exposure = scene.default_exposure if exposure is None else exposure

    def draw(self, mvp: bytes) -> None:
        self.program["mvp"].write(mvp)
        self.program["exposure"].value = float(self.exposure)
        self.texture.use(0)
        self.program["alm"].value = 0
        self.vao.render()
