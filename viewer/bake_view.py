"""A baked scene in the viewer: static meshes from their lightmaps, dynamic ones from probes.

Static meshes: albedo × E/π + emission, E read bilinearly from the lightmap through the
lightmap UVs (paper §6). Dynamic meshes: albedo × E(n)/π + emission with
E(n) = Σ L_lm A_lm(n), A_lm read from its texture at the normal and L_lm as uniforms, from the
probe grid at the object's centre (paper §5.2.4). Modes: full GI, direct only (the bake's
bounces = 0 lightmap), lightmap only (E/π, white), SH only (every mesh lit by the probes), flat
(full GI from the flat lightmap); overlays: the texel grid and chart borders.

Sources: a bake folder (`gi-bake bake`) or its `baked.glb` (static meshes and the RGBM
lightmap only: no direct-only lightmap, no probes). A directional bake's `baked.glb` is shaded
per pixel for its normal-mapped normal n: E(n) by eq. 8 in l <= 1 from the texel's L1 SH
(gi.sh.lightmap, docs/consume.md), where the flat mode shows the one E a texel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.output.folder import BakeFolder
from gi.scene.file import load_scene
from gi.scene.glb import split_glb
from gi.scene.tangents import corner_tangents

from .glb_maps import directional_sh, normal_maps, rgbm_lightmap
from .shaders import DISPLAY, SH_IRRADIANCE, set_sh_uniforms

MODES = ("full", "direct", "lightmap", "sh", "flat")

STATIC_VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec3 in_albedo;    // per-vertex material, used when vertex_material = 1 (a .glb)
in vec3 in_emission;
in vec2 in_uv0;       // the normal map's (a .glb's TEXCOORD_0)
in vec4 in_tangent;   // glTF's TANGENT: xyz, and w the bitangent's sign
out vec2 v_uv;
out vec3 v_normal;
out vec3 v_albedo;
out vec3 v_emission;
out vec2 v_uv0;
out vec4 v_tangent;
void main() {
    v_uv = in_uv;
    v_uv0 = in_uv0;
    v_tangent = in_tangent;
    v_normal = in_normal;
    v_albedo = in_albedo;
    v_emission = in_emission;
    gl_Position = mvp * vec4(in_position, 1.0);
}
"""

STATIC_FRAGMENT = """
#version 330
""" + SH_IRRADIANCE + DISPLAY + """
uniform sampler2D lightmap;   // E, full GI
uniform sampler2D direct;     // E, bounces = 0
uniform sampler2D albedo_map;
uniform sampler2D emission_map;
uniform sampler2D chart_map;  // chart id per texel, -1 in gutters (nearest)
uniform vec2 atlas_size;
uniform int mode;             // 0 full, 1 direct, 2 lightmap only, 3 SH only, 4 flat
uniform int show_grid;
uniform int show_charts;
uniform int vertex_material;
uniform int directional;      // the L1 SH textures below hold the bake's (float, decoded)
uniform sampler2D sh_l00, sh_l1m1, sh_l10, sh_l11;
uniform int has_normal_map;
uniform sampler2D normal_map; // unit tangent-space normals
in vec2 v_uv;
in vec3 v_normal;
in vec3 v_albedo;
in vec3 v_emission;
in vec2 v_uv0;
in vec4 v_tangent;
out vec4 frag;
const float PI = 3.14159265358979;
vec3 shaded_normal() {
    vec3 n = normalize(v_normal);
    if (has_normal_map == 0) return n;
    vec3 t = normalize(v_tangent.xyz - n * dot(n, v_tangent.xyz));
    vec3 m = texture(normal_map, v_uv0).xyz;
    return normalize(t * m.x + v_tangent.w * cross(n, t) * m.y + n * m.z);
}
void main() {
    vec3 e = mode == 1 ? texture(direct, v_uv).rgb : texture(lightmap, v_uv).rgb;
    if (mode == 3) e = sh_irradiance(normalize(v_normal));
    if (directional == 1 && (mode == 0 || mode == 2)) {  // eq. 8, l <= 1
        vec3 n = shaded_normal();
        e = max(0.886227 * texture(sh_l00, v_uv).rgb + 1.023327 * (
            texture(sh_l1m1, v_uv).rgb * n.y + texture(sh_l10, v_uv).rgb * n.z +
            texture(sh_l11, v_uv).rgb * n.x), 0.0);
    }
    vec3 rho = vertex_material == 1 ? v_albedo : texture(albedo_map, v_uv).rgb;
    vec3 le = vertex_material == 1 ? v_emission : texture(emission_map, v_uv).rgb;
    vec3 radiance = mode == 2 ? e / PI : rho * e / PI + le;
    vec4 color = display(radiance);
    vec2 t = v_uv * atlas_size;
    if (show_grid == 1) {
        vec2 f = abs(fract(t) - 0.5);
        vec2 w = fwidth(t);
        if (any(greaterThan(f, 0.5 - w))) color.rgb = mix(color.rgb, vec3(0.0), 0.6);
    }
    if (show_charts == 1) {
        ivec2 c = ivec2(floor(t));
        float id = texelFetch(chart_map, c, 0).r;
        float right = texelFetch(chart_map, min(c + ivec2(1, 0), ivec2(atlas_size) - 1), 0).r;
        float down = texelFetch(chart_map, min(c + ivec2(0, 1), ivec2(atlas_size) - 1), 0).r;
        if (id != right || id != down) color.rgb = vec3(1.0, 0.1, 0.6);
    }
    frag = color;
}
"""

DYNAMIC_VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_normal;
void main() {
    v_normal = in_normal;
    gl_Position = mvp * vec4(in_position, 1.0);
}
"""

DYNAMIC_FRAGMENT = """
#version 330
""" + SH_IRRADIANCE + DISPLAY + """
uniform vec3 albedo;
uniform vec3 emission;
in vec3 v_normal;
out vec4 frag;
void main() {
    frag = display(albedo * sh_irradiance(normalize(v_normal)) / 3.14159265358979 + emission);
}
"""


@dataclass
class DynamicMesh:
    name: str
    positions: np.ndarray  # (3F, 3) unindexed
    normals: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    coeffs: np.ndarray | None = None  # L_lm at its centre, from the probes


@dataclass
class BakeScene:
    positions: np.ndarray  # (3F, 3) static triangles, unindexed
    normals: np.ndarray
    uv: np.ndarray  # (3F, 2) lightmap UVs, normalised
    lightmap: np.ndarray  # (H, W, 3) E
    direct: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    chart: np.ndarray  # (H, W) float chart id
    camera: tuple  # (eye, target)
    exposure: float
    dynamic: list[DynamicMesh] = field(default_factory=list)
    alm_rgba: np.ndarray | None = None
    alm_m: int = 0
    static_coeffs: np.ndarray | None = None  # L_lm for "SH only" on static meshes
    vertex_albedo: np.ndarray | None = None  # (3F, 3): a .glb's materials per vertex
    vertex_emission: np.ndarray | None = None
    sh: np.ndarray | None = None  # (H, W, 4, 3) a directional bake's L1 SH
    uv0: np.ndarray | None = None  # (3F, 2) the normal maps' texture coordinates
    tangents: np.ndarray | None = None  # (3F, 4)
    normal_maps: list[np.ndarray] = field(default_factory=list)  # (H, W, 3) unit, tangent space
    # (first vertex, count, index into normal_maps or -1): static triangles drawn together
    groups: list[tuple[int, int, int]] = field(default_factory=list)


def load_bake(path: Path) -> BakeScene:
    folder = BakeFolder(path)
    t = folder.texels()
    tri_pos, tri_uv, w, h = t.tri_pos, t.tri_uv, t.width, t.height
    eye, target, exposure = folder.camera()
    e1, e2 = tri_pos[:, 1] - tri_pos[:, 0], tri_pos[:, 2] - tri_pos[:, 0]
    face_n = np.cross(e1, e2)
    face_n /= np.maximum(np.linalg.norm(face_n, axis=1, keepdims=True), 1e-30)
    scene = BakeScene(
        tri_pos.reshape(-1, 3), np.repeat(face_n, 3, axis=0), (tri_uv / [w, h]).reshape(-1, 2),
        folder.image("lightmap"), folder.image("direct"), folder.image("albedo"),
        folder.image("emission"), folder.image("chart"),
        (tuple(eye), tuple(target)), exposure)
    if folder.has_image("alm_rgba") and folder.has_probes():
        scene.alm_rgba = folder.image("alm_rgba")
        scene.alm_m = scene.alm_rgba.shape[1] // 2
        probes = folder.probes()
        for m in folder.dynamic_meshes():
            centre = (m.positions.min(axis=0) + m.positions.max(axis=0)) / 2
            scene.dynamic.append(DynamicMesh(m.name, m.positions, m.normals, m.albedo,
                                             m.emission, probes.irradiance_coeffs_at(centre)))
        lo, hi = scene.positions.min(axis=0), scene.positions.max(axis=0)
        scene.static_coeffs = probes.irradiance_coeffs_at((lo + hi) / 2)
    return scene


def load_glb(path: Path) -> BakeScene:
    """A `baked.glb`: its static meshes and the RGBM lightmap its materials name through
    `MSFT_lightmap` (gi.scene.gltf_export), and a directional bake's L1 SH and the normal
    maps it lights (glb_maps)."""
    data = path.read_bytes()
    tree, blob = split_glb(data)
    lit = next((m for m in tree.get("materials", [])
                if "MSFT_lightmap" in m.get("extensions", {})), None)
    spec = lit["extensions"]["MSFT_lightmap"] if lit is not None else None
    if spec is None or spec.get("extras", {}).get("encoding") != "RGBM":
        raise GiError(f"{path}: no gi lightmap in this glTF: give a baked.glb from `gi-bake bake`")
    lightmap = rgbm_lightmap(tree, blob, spec)
    block = lit.get("extras", {}).get("gi", {}).get("directional")
    maps = normal_maps(tree, blob) if block else {}
    order = sorted(maps)
    scene = load_scene(path)
    pos, nrm, uv, alb, emi, uv0, tan, groups = [], [], [], [], [], [], [], []
    first = 0
    for m in scene.meshes:
        if m.uv1 is None or m.dynamic:
            continue
        mat = scene.materials[m.material]
        pos.append(m.positions[m.faces].reshape(-1, 3))
        nrm.append(m.normals[m.faces].reshape(-1, 3))
        uv.append(m.uv1[m.faces].reshape(-1, 2))
        alb.append(np.tile(mat.albedo, (3 * len(m.faces), 1)))
        emi.append(np.tile(mat.emission, (3 * len(m.faces), 1)))
        mapped = m.material in maps and m.uv0 is not None
        uv0.append(m.uv0[m.faces].reshape(-1, 2) if mapped else np.zeros((3 * len(m.faces), 2)))
        # the tangents baked.glb holds, made again the same way (gi.scene.tangents)
        tan.append(corner_tangents(pos[-1], nrm[-1], uv0[-1]) if mapped
                   else np.zeros((3 * len(m.faces), 4)))
        k = order.index(m.material) if mapped else -1
        if groups and groups[-1][2] == k:  # one draw for neighbours with the same normal map
            groups[-1] = (groups[-1][0], groups[-1][1] + 3 * len(m.faces), k)
        else:
            groups.append((first, 3 * len(m.faces), k))
        first += 3 * len(m.faces)
    eye, target = scene.view()  # the file's camera (the bake's preview camera), else framed
    exposure = spec["extras"].get("exposure") or 1.0 / max(float(lightmap.mean()) / np.pi, 1e-9)
    h, w = lightmap.shape[:2]
    # per-vertex albedo/emission go through 1x1 "atlases": the glb keeps them per material
    return BakeScene(np.concatenate(pos), np.concatenate(nrm), np.concatenate(uv), lightmap,
                     lightmap, np.ones((1, 1, 3), np.float32), np.zeros((1, 1, 3), np.float32),
                     np.zeros((h, w), np.float32), (tuple(eye), tuple(target)), float(exposure),
                     vertex_albedo=np.concatenate(alb), vertex_emission=np.concatenate(emi),
                     sh=directional_sh(tree, blob, block) if block else None,
                     uv0=np.concatenate(uv0), tangents=np.concatenate(tan),
                     normal_maps=[maps[k] for k in order], groups=groups)


class BakeRenderer:
    """GL resources for a BakeScene; `draw(mvp)` into the bound framebuffer."""

    def __init__(self, ctx, scene: BakeScene, exposure: float | None = None,
                 mode: str = "full", grid: bool = False, charts: bool = False):
        self.ctx, self.scene = ctx, scene
        self.mode, self.grid, self.charts = mode, grid, charts
        self.exposure = scene.exposure if exposure is None else exposure
        self.static = ctx.program(vertex_shader=STATIC_VERTEX, fragment_shader=STATIC_FRAGMENT)
        self.textures = {}
        for unit, (name, img) in enumerate((
                ("lightmap", scene.lightmap), ("direct", scene.direct),
                ("albedo_map", scene.albedo), ("emission_map", scene.emission),
                ("chart_map", scene.chart))):
            tex = self._float_texture(img)
            if name == "chart_map":
                import moderngl

                tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.textures[name] = (unit, tex)
        alm = scene.alm_rgba if scene.alm_rgba is not None else np.zeros((2, 4, 4), np.float32)
        self.alm = self._float_texture(alm)
        n = len(scene.positions)
        alb = scene.vertex_albedo if scene.vertex_albedo is not None else np.zeros((n, 3))
        emi = scene.vertex_emission if scene.vertex_emission is not None else np.zeros((n, 3))
        uv0 = scene.uv0 if scene.uv0 is not None else np.zeros((n, 2))
        tan = scene.tangents if scene.tangents is not None else np.zeros((n, 4))
        data = np.concatenate([scene.positions, scene.normals, scene.uv, alb, emi, uv0, tan],
                              axis=1).astype(np.float32)
        self.static_vao = ctx.vertex_array(self.static, [(ctx.buffer(data.tobytes()),
                                                          "3f 3f 2f 3f 3f 2f 4f", "in_position",
                                                          "in_normal", "in_uv", "in_albedo",
                                                          "in_emission", "in_uv0",
                                                          "in_tangent")])
        self.sh_textures = [] if scene.sh is None else [
            self._float_texture(scene.sh[..., k, :]) for k in range(4)]
        self.normal_textures = [self._float_texture(m, repeat=True) for m in scene.normal_maps]
        flat = np.array([[[0.0, 0.0, 1.0]]], np.float32)
        self.no_normal_map = self._float_texture(flat)
        self.dynamic = ctx.program(vertex_shader=DYNAMIC_VERTEX,
                                   fragment_shader=DYNAMIC_FRAGMENT)
        self.dynamic_vaos = []
        for mesh in scene.dynamic:
            d = np.concatenate([mesh.positions, mesh.normals], axis=1).astype(np.float32)
            vao = ctx.vertex_array(self.dynamic, [(ctx.buffer(d.tobytes()), "3f 3f",
                                                   "in_position", "in_normal")])
            self.dynamic_vaos.append((mesh, vao))

    def _float_texture(self, img: np.ndarray, repeat: bool = False):
        """A float texture of an (H, W) or (H, W, C) image, clamped at its edges unless
        `repeat` (a normal map's texture coordinates tile)."""
        h, w = img.shape[:2]
        tex = self.ctx.texture((w, h), img.shape[2] if img.ndim == 3 else 1,
                               np.ascontiguousarray(img, np.float32).tobytes(), dtype="f4")
        tex.repeat_x = tex.repeat_y = repeat
        return tex

    def _bind_sh(self, program, coeffs) -> None:
        self.alm.use(5)
        program["alm"].value = 5
        set_sh_uniforms(program, coeffs if coeffs is not None else np.zeros((9, 3)),
                        max(self.scene.alm_m, 1))

    def draw(self, mvp: bytes) -> None:
        p = self.static
        p["mvp"].write(mvp)
        p["exposure"].value = float(self.exposure)
        for name, (unit, tex) in self.textures.items():
            tex.use(unit)
            p[name].value = unit
        h, w = self.scene.lightmap.shape[:2]
        p["atlas_size"].value = (float(w), float(h))
        p["mode"].value = MODES.index(self.mode)
        p["show_grid"].value = int(self.grid)
        p["show_charts"].value = int(self.charts)
        p["vertex_material"].value = int(self.scene.vertex_albedo is not None)
        if "alm" in p:
            self._bind_sh(p, self.scene.static_coeffs)
        p["directional"].value = int(bool(self.sh_textures))
        for k, name in enumerate(("sh_l00", "sh_l1m1", "sh_l10", "sh_l11")):
            (self.sh_textures[k] if self.sh_textures else self.no_normal_map).use(7 + k)
            p[name].value = 7 + k
        p["normal_map"].value = 6
        for first, count, k in self.scene.groups or [(0, len(self.scene.positions), -1)]:
            (self.normal_textures[k] if k >= 0 else self.no_normal_map).use(6)
            p["has_normal_map"].value = int(k >= 0)
            self.static_vao.render(vertices=count, first=first)
        d = self.dynamic
        for mesh, vao in self.dynamic_vaos:
            d["mvp"].write(mvp)
            d["exposure"].value = float(self.exposure)
            d["albedo"].value = tuple(float(v) for v in mesh.albedo)
            d["emission"].value = tuple(float(v) for v in mesh.emission)
            self._bind_sh(d, mesh.coeffs)
            vao.render()
