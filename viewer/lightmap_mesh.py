"""Draw lightmapped triangles: each fragment shows the texture at its lightmap UV, exposed,
Reinhard-tone-mapped and sRGB-encoded. The texture holds outgoing radiance Le + rho E / pi
(computed by the bake); this shader only samples it."""

from __future__ import annotations

import numpy as np

VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_position;
in vec2 in_uv;
out vec2 v_uv;
void main() {
    v_uv = in_uv;
    gl_Position = mvp * vec4(in_position, 1.0);
}
"""

FRAGMENT = """
#version 330
uniform sampler2D radiance;
uniform float exposure;
in vec2 v_uv;
out vec4 frag;
vec3 srgb(vec3 x) {
    return mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, x));
}
void main() {
    vec3 x = max(texture(radiance, v_uv).rgb * exposure, 0.0);
    frag = vec4(srgb(x / (1.0 + x)), 1.0);
}
"""


class LightmapMeshRenderer:
    """positions (V, 3) and uv (V, 2, normalised, glTF v-down) as unindexed triangles."""

    def __init__(self, ctx, positions: np.ndarray, uv: np.ndarray, radiance: np.ndarray,
                 exposure: float):
        self.program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
        h, w, _ = radiance.shape
        self.texture = ctx.texture((w, h), 3, np.ascontiguousarray(radiance, np.float32).tobytes(),
                                   dtype="f4")
        self.texture.repeat_x = self.texture.repeat_y = False
        data = np.concatenate([positions, uv], axis=1).astype(np.float32)
        self.vao = ctx.vertex_array(self.program, [(ctx.buffer(data.tobytes()), "3f 2f",
                                                    "in_position", "in_uv")])
        self.exposure = exposure

    def draw(self, mvp: bytes) -> None:
        self.program["mvp"].write(mvp)
        self.program["exposure"].value = float(self.exposure)
        self.texture.use(0)
        self.program["radiance"].value = 0
        self.vao.render()


def render_lightmapped(positions, uv, radiance, eye, target, size=(640, 480),
                       exposure: float = 1.0) -> np.ndarray:
    """(H, W, 3) uint8 headless (EGL) render of lightmapped triangles."""
    import moderngl

    from .camera import Camera, gl_matrix

    ctx = moderngl.create_standalone_context(backend="egl")
    try:
        w, h = size
        fbo = ctx.framebuffer(ctx.renderbuffer((w, h)), ctx.depth_renderbuffer((w, h)))
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        renderer = LightmapMeshRenderer(ctx, positions, uv, radiance, exposure)
        cam = Camera(tuple(eye), tuple(target), (0.0, 1.0, 0.0), 50.0)
        renderer.draw(gl_matrix(cam.projection(w / h, near=0.01 * np.linalg.norm(
            np.subtract(eye, target)), far=1000 * np.linalg.norm(np.subtract(eye, target))) @
                                cam.view()))
        pixels = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)
        return pixels[::-1].copy()
    finally:
        ctx.release()
