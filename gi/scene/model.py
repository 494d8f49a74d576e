"""The scene: world-space meshes, diffuse materials, lights and the environment.

Plain dataclasses, the input of every later stage (scene -> plan -> atlas -> trace -> ...).
Units follow docs/conventions.md: metres, +Y up, linear RGB; a material's albedo is rho and its
emission the radiance Le; a point or spot light of intensity I (candela) gives
E = I cos(theta) / d^2, a directional light of intensity I (lux) gives E = I cos(theta).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gi.core.errors import GiError


@dataclass
class Material:
    name: str
    albedo: np.ndarray  # (3,) base colour factor, linear
    emission: np.ndarray  # (3,) emitted radiance Le: emissive factor x strength
    albedo_texture: np.ndarray | None = None  # (H, W, 3) linear, multiplied by `albedo`
    emission_texture: np.ndarray | None = None  # (H, W, 3) linear, multiplied by `emission`
    double_sided: bool = False
    metallic: float = 0.0  # glTF's metallicFactor: the share of the surface that is metal
    metallic_texture: np.ndarray | None = None  # (H, W) its texture (metallicRoughness's blue)
    # cut-outs (gi.trace.cutout): OPAQUE, MASK (a hole where alpha < alpha_cutoff) or BLEND
    # (1 - alpha of the light through); alpha = the factor x the texture (TEXCOORD_0)
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    alpha: float = 1.0
    alpha_texture: np.ndarray | None = None  # (H, W) linear alpha

    @property
    def emits(self) -> bool:
        return bool(np.any(self.emission > 0))

    @property
    def diffuse(self) -> np.ndarray:
        """(3,) the diffuse albedo a bake uses: the base colour x (1 - metallic), glTF's
        metal-rough model (a metal reflects no light diffusely: it keeps its lightmap, but
        sends none of it on). Where a texture modulates metallic, that factor is applied per
        texel (gi.atlas.raster.apply_textures) and this is the base colour."""
        if self.metallic_texture is not None:
            return self.albedo
        return self.albedo * (1.0 - self.metallic)


@dataclass
class Mesh:
    """One triangle mesh in world space with one material."""

    name: str
    positions: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64
    normals: np.ndarray | None  # (V, 3) unit shading normals; None: flat (clean_mesh makes them)
    material: int  # index into Scene.materials
    uv0: np.ndarray | None = None  # (V, 2) texture coordinates, glTF convention (v down)
    uv1: np.ndarray | None = None  # (V, 2) lightmap coordinates as given (TEXCOORD_1)
    dynamic: bool = False  # lit by SH probes, left out of the lightmap bake
    node: int | None = None  # the glTF node it hangs from (Scene.source), for the export
    # (V, 3) linear vertex colours (glTF COLOR_0, OBJ's `v x y z r g b`): the base colour's factor
    color0: np.ndarray | None = None

    @property
    def triangle_count(self) -> int:
        return len(self.faces)


SUN_ANGULAR_DIAMETER = float(np.radians(0.53))  # the sun's, seen from the earth: the default
MAX_ANGULAR_DIAMETER_DEG = 20.0  # past this a "sun" is an area light: model it as one


@dataclass
class Light:
    """A KHR_lights_punctual light in world space (or the scene file's sun)."""

    kind: str  # "directional" | "point" | "spot"
    color: np.ndarray  # (3,) linear
    intensity: float  # lux (directional) or candela (point, spot)
    position: np.ndarray  # (3,) world (unused for directional)
    direction: np.ndarray  # (3,) unit, the way the light travels (the node's -Z)
    name: str = ""
    range: float | None = None
    inner_cone: float = 0.0  # radians (spot)
    outer_cone: float = np.pi / 4  # radians (spot)
    node: int | None = None  # the glTF node that holds it (Scene.source); None: from a TOML file
    # directional: the full angle of the light's disc, radians (0: a point-like, hard sun); its
    # shadows' penumbra is d tan(angular_diameter) wide at d behind an edge (kernels/direct.cl)
    angular_diameter: float = SUN_ANGULAR_DIAMETER


# A clear day's sky as gi's gradient, W/(m^2 sr) on the scale of a sun given in lux (1e5 at
# noon): the builtin room's, and `--sky gradient`'s
DAYLIGHT_SKY = {"zenith": [2500.0, 3500.0, 6000.0], "horizon": [6000.0, 6000.0, 6000.0],
                "ground": [1500.0, 1400.0, 1200.0]}


@dataclass
class Environment:
    """What a ray that leaves the scene sees: nothing, a constant, a gradient sky or a map."""

    kind: str = "none"  # "none" | "constant" | "gradient" | "map"
    color: np.ndarray = field(default_factory=lambda: np.zeros(3))  # constant
    zenith: np.ndarray = field(default_factory=lambda: np.zeros(3))  # gradient
    horizon: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ground: np.ndarray = field(default_factory=lambda: np.zeros(3))
    map_path: str | None = None  # map: an .exr/.hdr file in any layout
    intensity: float = 1.0

    @property
    def is_black(self) -> bool:
        if self.kind == "none":
            return True
        if self.kind == "constant":
            return not np.any(self.color * self.intensity > 0)
        if self.kind == "gradient":
            return not np.any(np.concatenate([self.zenith, self.horizon, self.ground]) > 0)
        return False


@dataclass
class GltfSource:
    """The glTF a scene was read from, as it was: the export writes its node hierarchy, names,
    materials, textures, cameras and lights back out around the baked meshes."""

    tree: dict  # the JSON, unmodified
    binary: bytes | None  # a .glb's binary chunk
    folder: Path  # where its relative URIs point
    allow_outside: bool = False  # whether those may leave the folder (gi.core.fileio)


@dataclass
class Scene:
    name: str
    meshes: list[Mesh]
    materials: list[Material]
    lights: list[Light] = field(default_factory=list)
    environment: Environment = field(default_factory=Environment)
    probes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # requested positions
    settings: dict = field(default_factory=dict)  # bake settings from a scene file
    warnings: list[str] = field(default_factory=list)  # what the loader repaired or ignored
    camera: tuple | None = None  # (eye, target) for previews; None: framed from the bounds
    source: GltfSource | None = None  # set when the scene came from one glTF file
    recipe: dict = field(default_factory=dict)  # the scene file that makes it (gi.scene.file)

    @property
    def static_meshes(self) -> list[Mesh]:
        return [m for m in self.meshes if not m.dynamic]

    @property
    def dynamic_meshes(self) -> list[Mesh]:
        return [m for m in self.meshes if m.dynamic]

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)

    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner of all meshes."""
        if not self.meshes:
            return np.zeros((2, 3))
        pts = np.concatenate([m.positions for m in self.meshes])
        return np.stack([pts.min(axis=0), pts.max(axis=0)])

    def view(self) -> tuple[np.ndarray, np.ndarray]:
        """(eye, target) of the preview camera."""
        if self.camera is not None:
            return np.asarray(self.camera[0], float), np.asarray(self.camera[1], float)
        lo, hi = self.bounds()
        centre = (lo + hi) / 2
        return centre + np.array([0.55, 0.45, 1.0]) * self.size * 0.9, centre

    @property
    def size(self) -> float:
        """The diagonal of the bounds: the scale tolerances are relative to."""
        b = self.bounds()
        return float(np.linalg.norm(b[1] - b[0]))


def triangle_areas(tris: np.ndarray) -> np.ndarray:
    """(F,) areas of (F, 3, 3) triangles."""
    return 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]),
                                axis=1)


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (for meshes that bring none); unit, or +Y where undefined."""
    p = positions[faces]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # length = 2 x area
    n = np.zeros_like(positions)
    for c in range(3):
        np.add.at(n, faces[:, c], fn)
    return normalize_rows(n)


def normalize_rows(v: np.ndarray, fallback=(0.0, 1.0, 0.0)) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    ok = np.isfinite(length) & (length > 1e-30)
    return np.where(ok, v / np.where(ok, length, 1.0), np.asarray(fallback, float))


def flat_shaded(mesh: Mesh) -> Mesh:
    """Each triangle its own three vertices with its face normal: what glTF asks of a primitive
    without NORMAL (spec 3.7.2.1, "client implementations must calculate flat normals")."""
    corners = mesh.faces.ravel()
    p = mesh.positions[mesh.faces]
    n = normalize_rows(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    mesh.positions = mesh.positions[corners]
    mesh.normals = np.repeat(n, 3, axis=0)
    mesh.uv0 = None if mesh.uv0 is None else np.asarray(mesh.uv0)[corners]
    mesh.uv1 = None if mesh.uv1 is None else np.asarray(mesh.uv1)[corners]
    mesh.color0 = None if mesh.color0 is None else np.asarray(mesh.color0)[corners]
    mesh.faces = np.arange(len(corners), dtype=np.int64).reshape(-1, 3)
    return mesh


def clean_mesh(mesh: Mesh, warnings: list[str]) -> Mesh | None:
    """Drop faces that cannot be baked (NaN vertices, out-of-range or repeated indices), warn."""
    f = np.asarray(mesh.faces, np.int64)
    v = np.asarray(mesh.positions, np.float64)
    if len(v) == 0 or len(f) == 0:
        warnings.append(f"mesh {mesh.name!r} has no triangles: ignored")
        return None
    bad_index = (f < 0).any(axis=1) | (f >= len(v)).any(axis=1)
    if bad_index.any():
        raise GiError(f"mesh {mesh.name!r}: {int(bad_index.sum())} triangles index vertices "
                      "that do not exist: the file is broken")
    finite = np.isfinite(v).all(axis=1)
    bad = ~finite[f].all(axis=1)
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    if bad.any():
        warnings.append(f"mesh {mesh.name!r}: {int(bad.sum())} triangles with NaN/Inf vertices "
                        "dropped")
    drop = bad | repeated
    if drop.all():
        warnings.append(f"mesh {mesh.name!r} has no usable triangles: ignored")
        return None
    mesh.faces = f[~drop]
    mesh.positions = np.where(finite[:, None], v, 0.0)
    if mesh.normals is None:
        return flat_shaded(mesh)
    n = np.asarray(mesh.normals, np.float64)
    if n.shape != v.shape:
        raise GiError(f"mesh {mesh.name!r}: {len(n)} normals for {len(v)} vertices")
    length = np.linalg.norm(n, axis=1)
    unusable = ~(np.isfinite(length) & (length > 1e-30))
    if unusable[mesh.faces].any():
        used = np.zeros(len(v), bool)
        used[mesh.faces] = True
        warnings.append(f"mesh {mesh.name!r}: {int((unusable & used).sum())} normals are zero "
                        "or not finite: the surface's own normal used there")
        n = np.where(unusable[:, None], vertex_normals(mesh.positions, mesh.faces), n)
    mesh.normals = normalize_rows(n)
    p = mesh.positions[mesh.faces]
    winding = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    against = np.einsum("ij,ij->i", winding, mesh.normals[mesh.faces].sum(axis=1)) < 0
    if against.mean() > 0.5:
        warnings.append(f"mesh {mesh.name!r}: the normals of {int(against.sum())} of "
                        f"{len(against)} triangles point against their winding (flipped?)")
    return mesh
