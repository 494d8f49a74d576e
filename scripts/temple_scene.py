#!/usr/bin/env python
"""A real-size outdoor scene for the atlas and bake benchmarks: a temple compound.

About 176 m across and 120k triangles in 60+ materials, written as a binary glTF by trimesh's
exporter (so gi reads a file another tool wrote, instanced meshes included) with a TOML scene
file beside it that adds a sun and a sky:

- rolling terrain (a 128 x 128 height field, textured grass, UVs tiled every 4 m);
- a temple on a stepped platform, a peristyle of fluted columns (one mesh, instanced), a
  gabled roof; eight shrines with pyramid roofs; a compound wall with grilles (cut-outs:
  `alphaMode: MASK` on a bar texture);
- bumpy statues (displaced icospheres, 1,280 triangles each), some bronze (metallicFactor 1);
- trees: a trunk and crossed leaf cards (cut-outs), instanced; benches and lanterns.

Every material has its own 64 x 64 texture (tinted value noise). The whole is made from a
seed, so the benchmarks are repeatable:

    .venv/bin/python scripts/temple_scene.py /tmp/temple        # temple.glb + temple.toml
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

MATERIALS = 64  # stone, plaster, wood and bronze tints (the issue asks for at least 50)
SIZE = 176.0  # metres across


def value_noise(rng: np.random.Generator, side: int, cells: int) -> np.ndarray:
    """(side, side) smooth noise in [0, 1]: a random grid bilinearly upsampled (tileable)."""
    grid = rng.random((cells, cells))
    t = np.arange(side) * cells / side
    i0 = np.floor(t).astype(int)
    f = t - i0
    f = f * f * (3 - 2 * f)
    i1 = (i0 + 1) % cells
    rows = grid[i0] * (1 - f)[:, None] + grid[i1] * f[:, None]
    return rows[:, i0] * (1 - f) + rows[:, i1] * f


def texture_image(rng: np.random.Generator, tint: np.ndarray, alpha: np.ndarray | None = None):
    from PIL import Image

    n = 0.6 * value_noise(rng, 64, 8) + 0.4 * value_noise(rng, 64, 32)
    rgb = np.clip(tint[None, None, :] * (0.7 + 0.6 * n[..., None]), 0, 1)
    if alpha is None:
        return Image.fromarray((255 * rgb).astype(np.uint8), "RGB")
    rgba = np.concatenate([rgb, alpha[..., None]], axis=2)
    return Image.fromarray((255 * rgba).astype(np.uint8), "RGBA")


def leaf_alpha() -> np.ndarray:
    """A leaf card's cut-out: blobs of leaves, about half the card open."""
    rng = np.random.default_rng(7)
    n = value_noise(rng, 64, 6)
    y, x = np.mgrid[0:64, 0:64] / 63.0
    round_ = 1 - ((x - 0.5) ** 2 + (y - 0.5) ** 2) * 3
    return ((n + round_) > 0.95).astype(float)


def grille_alpha() -> np.ndarray:
    """A grille: vertical bars 8 texels wide every 16 (half open)."""
    x = np.arange(64)
    bars = ((x // 8) % 2 == 0).astype(float)
    return np.tile(bars, (64, 1))


def build(seed: int = 0):
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    rng = np.random.default_rng(seed)
    scene = trimesh.Scene()
    materials = []
    kinds = ["stone", "plaster", "wood", "tile"]
    for k in range(MATERIALS):
        kind = kinds[k % len(kinds)]
        base = {"stone": [0.55, 0.52, 0.48], "plaster": [0.75, 0.70, 0.62],
                "wood": [0.45, 0.30, 0.18], "tile": [0.60, 0.25, 0.18]}[kind]
        tint = np.clip(np.array(base) * rng.uniform(0.75, 1.2, 3), 0.05, 0.95)
        materials.append(PBRMaterial(name=f"{kind}-{k}", baseColorTexture=texture_image(rng, tint),
                                     metallicFactor=0.0, roughnessFactor=0.8))
    grass = PBRMaterial(name="grass", baseColorTexture=texture_image(rng, np.array([.25, .4, .15])),
                        metallicFactor=0.0, roughnessFactor=1.0)
    bronze = PBRMaterial(name="bronze", baseColorFactor=[180, 120, 60, 255], metallicFactor=1.0,
                         roughnessFactor=0.4)
    leaves = PBRMaterial(name="leaves", baseColorTexture=texture_image(
        rng, np.array([.2, .45, .12]), leaf_alpha()), alphaMode="MASK", alphaCutoff=0.5,
        doubleSided=True, metallicFactor=0.0)
    grille = PBRMaterial(name="grille", baseColorTexture=texture_image(
        rng, np.array([.2, .2, .22]), grille_alpha()), alphaMode="MASK", alphaCutoff=0.5,
        doubleSided=True, metallicFactor=0.0)

    def textured(mesh, material, tile: float = 2.0):
        """mesh with box-projected TEXCOORD_0 (tiled every `tile` metres) and `material`."""
        v = np.asarray(mesh.vertices)
        n = np.abs(np.asarray(mesh.vertex_normals))
        axis = np.argmax(n, axis=1)
        u = np.where(axis == 0, v[:, 2], v[:, 0])
        w = np.where(axis == 1, v[:, 2], v[:, 1])
        mesh.visual = TextureVisuals(uv=np.stack([u, w], 1) / tile, material=material)
        return mesh

    def place(mesh, name: str, translation, yaw: float = 0.0, geom: str | None = None):
        t = trimesh.transformations.rotation_matrix(np.radians(yaw), [0, 1, 0])
        t[:3, 3] = translation
        scene.add_geometry(mesh, node_name=name, geom_name=geom or name, transform=t)

    def pick() -> PBRMaterial:
        return materials[int(rng.integers(MATERIALS))]

    def ground(x: float, z: float) -> float:
        return float(terrain_height(np.array([x]), np.array([z]))[0])

    # terrain: a height field (its own UVs tile the grass)
    cells = 128
    xs = np.linspace(-SIZE / 2, SIZE / 2, cells + 1)
    gx, gz = np.meshgrid(xs, xs)
    gy = terrain_height(gx, gz)
    verts = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], 1)
    i = np.arange(cells)
    r, c = np.meshgrid(i, i, indexing="ij")
    a = (r * (cells + 1) + c).ravel()
    faces = np.concatenate([np.stack([a, a + cells + 1, a + 1], 1),
                            np.stack([a + 1, a + cells + 1, a + cells + 2], 1)])
    terrain = trimesh.Trimesh(verts, faces, process=False)
    terrain.visual = TextureVisuals(uv=verts[:, [0, 2]] / 4.0, material=grass)
    scene.add_geometry(terrain, node_name="terrain", geom_name="terrain")

    # the temple: a stepped platform, a peristyle, an entablature and a gabled roof
    base_y = ground(0, 0)
    for step in range(4):
        box = trimesh.creation.box(extents=(40 - 2 * step, 0.5, 26 - 2 * step))
        place(textured(box, materials[0]), f"platform-{step}", (0, base_y + 0.25 + 0.5 * step, 0))
    top = base_y + 2.0
    column = fluted_column(trimesh, height=9.0, radius=0.8)
    textured(column, materials[1])
    spots = [(x, z) for x in np.linspace(-16, 16, 9) for z in (-10.0, 10.0)]
    spots += [(x, z) for x in (-16.0, 16.0) for z in np.linspace(-6.5, 6.5, 4)]
    for k, (x, z) in enumerate(spots):
        place(column, f"column-{k}", (x, top, z), geom="column")
    beam = trimesh.creation.box(extents=(35, 1.6, 23))
    place(textured(beam, materials[2]), "entablature", (0, top + 9.8, 0))
    place(textured(gable_roof(trimesh, 37, 25, 5.0), materials[3]), "roof", (0, top + 10.6, 0))
    cella = trimesh.creation.box(extents=(22, 9, 12)).subdivide().subdivide()
    place(textured(cella, materials[4]), "cella", (0, top + 4.5, 0))

    # shrines round the temple
    for k in range(8):
        ang = 2 * np.pi * k / 8 + 0.2
        x, z = 55 * np.cos(ang), 55 * np.sin(ang)
        y = ground(x, z)
        place(textured(trimesh.creation.box(extents=(8, 1, 8)), pick()), f"shrine-{k}-base",
              (x, y + 0.5, z), yaw=np.degrees(ang))
        for q, (dx, dz) in enumerate([(-3, -3), (3, -3), (3, 3), (-3, 3)]):
            place(column, f"shrine-{k}-column-{q}", (x + dx, y + 1.0, z + dz), geom="column")
        roof = trimesh.creation.cone(radius=5.5, height=3.5, sections=4)
        roof.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
        place(textured(roof, pick()), f"shrine-{k}-roof", (x, y + 10.0, z), yaw=45)
        for s in range(3):
            place(textured(statue(trimesh, rng, 0.9), bronze if s == 0 else pick()),
                  f"shrine-{k}-statue-{s}", (x + 2 * (s - 1), y + 1.9, z))

    # the compound wall with grilles
    half = 75.0
    for side in range(4):
        for seg in range(10):
            t = -half + (seg + 0.5) * (2 * half / 10)
            x, z = (t, -half) if side == 0 else (half, t) if side == 1 else \
                (-t, half) if side == 2 else (-half, -t)
            yaw = 90.0 * side
            y = ground(x, z)
            if seg % 3 == 1:  # a grille: a double-sided cut-out quad in a frame
                grid = trimesh.creation.box(extents=(14, 3, 0.05))
                place(textured(grid, grille, tile=1.0), f"grille-{side}-{seg}", (x, y + 1.5, z),
                      yaw=yaw)
            else:
                wall = trimesh.creation.box(extents=(15, 3, 0.8)).subdivide()
                place(textured(wall, pick()), f"wall-{side}-{seg}", (x, y + 1.5, z), yaw=yaw)

    # trees: one trunk and canopy mesh, instanced
    trunk = textured(trimesh.creation.cylinder(radius=0.3, height=5, sections=16), materials[6])
    canopy = leaf_cards(trimesh, rng, 24)
    canopy.visual = TextureVisuals(uv=canopy.metadata.pop("uv"), material=leaves)
    for k in range(48):
        ang, rad = rng.uniform(0, 2 * np.pi), rng.uniform(25, 70)
        x, z = rad * np.cos(ang), rad * np.sin(ang)
        y = ground(x, z)
        yaw = float(rng.uniform(0, 360))
        place(trunk, f"tree-{k}-trunk", (x, y + 2.5, z), yaw, geom="trunk")
        place(canopy, f"tree-{k}-canopy", (x, y + 6.0, z), yaw, geom="canopy")

    # statues in the courtyard, benches, lanterns
    for k in range(12):
        x, z = -27 + 54 * (k % 2), -22 + 4 * k
        y = ground(x, z)
        place(textured(statue(trimesh, rng, 1.2), bronze if k % 3 == 0 else pick()),
              f"statue-{k}", (x, y + 1.2, z))
    for k in range(24):
        x, z = rng.uniform(-60, 60), rng.uniform(-60, 60)
        if abs(x) < 24 and abs(z) < 16:
            continue
        y = ground(x, z)
        place(textured(trimesh.creation.box(extents=(2.0, 0.45, 0.6)), pick()), f"bench-{k}",
              (x, y + 0.225, z), yaw=float(rng.uniform(0, 180)))
        lamp = trimesh.creation.cylinder(radius=0.12, height=2.4, sections=12)
        place(textured(lamp, pick()), f"lantern-{k}", (x + 1.5, y + 1.2, z))
    return scene


def terrain_height(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Rolling hills, flat near the temple (metres)."""
    hills = 2.5 * np.sin(x / 23.0) * np.cos(z / 31.0) + 1.2 * np.sin((x + z) / 11.0)
    flat = np.clip((np.hypot(x / 30.0, z / 22.0) - 1.0), 0, 1)
    return hills * flat


def fluted_column(trimesh, height: float, radius: float):
    """A column with 20 flutes: a cylinder whose radius dips between the flutes."""
    col = trimesh.creation.cylinder(radius=radius, height=height, sections=80)
    v = col.vertices.copy()
    ang = np.arctan2(v[:, 2], v[:, 0])
    r = np.hypot(v[:, 0], v[:, 2])
    side = r > 1e-6
    r[side] *= 1 - 0.06 * np.abs(np.sin(10 * ang[side]))
    v[side, 0] = r[side] * np.cos(ang[side])
    v[side, 2] = r[side] * np.sin(ang[side])
    v[:, 1] += height / 2  # stands on its base
    col = trimesh.Trimesh(v, col.faces, process=False)
    cap = trimesh.creation.box(extents=(2.2 * radius, 0.4, 2.2 * radius))
    cap.apply_translation((0, height - 0.2, 0))
    return trimesh.util.concatenate([col, cap])


def gable_roof(trimesh, width: float, depth: float, rise: float):
    """A prism: a triangle across the depth, extruded along the width."""
    d = depth / 2
    profile = np.array([[-d, 0.0], [d, 0.0], [0.0, rise]])
    v = np.array([[x, y, z] for x in (-width / 2, width / 2) for z, y in profile])
    faces = [[0, 1, 2], [3, 5, 4], [0, 3, 4], [0, 4, 1], [1, 4, 5], [1, 5, 2],
             [2, 5, 3], [2, 3, 0]]
    return trimesh.Trimesh(v, faces, process=True).subdivide().subdivide()


def statue(trimesh, rng: np.random.Generator, size: float):
    """A bumpy figure: an icosphere stretched upright and displaced by low-frequency noise."""
    ico = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = ico.vertices.copy()
    k = rng.normal(size=(6, 3))
    phase = rng.uniform(0, 2 * np.pi, 6)
    bump = sum(0.08 * np.sin(v @ k[j] * 2 + phase[j]) for j in range(6))
    v *= (1 + bump)[:, None]
    v *= [0.45 * size, size, 0.45 * size]
    return trimesh.Trimesh(v, ico.faces, process=False)


def leaf_cards(trimesh, rng: np.random.Generator, count: int):
    """`count` crossed 2.5 m quads round a crown (each two triangles), with their UVs in
    metadata['uv']."""
    verts, faces, uvs = [], [], []
    for k in range(count):
        c = rng.normal(size=3) * [1.2, 0.9, 1.2]
        a = rng.uniform(0, np.pi)
        t = np.array([np.cos(a), 0, np.sin(a)]) * 1.25
        b = np.array([0, 1.25, 0]) + rng.normal(size=3) * 0.2
        quad = [c - t - b, c + t - b, c + t + b, c - t + b]
        base = 4 * k
        verts += quad
        faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
        uvs += [[0, 0], [1, 0], [1, 1], [0, 1]]
    mesh = trimesh.Trimesh(np.array(verts), np.array(faces), process=False)
    mesh.metadata["uv"] = np.array(uvs, float)
    return mesh


SCENE_FILE = """\
# The temple compound (scripts/temple_scene.py): a sun and a sky for its glTF.
scene = "temple.glb"
[environment]
zenith = [0.25, 0.45, 0.9]
horizon = [0.8, 0.85, 0.95]
ground = [0.2, 0.18, 0.15]
[sun]
elevation = 35
azimuth = 120
irradiance = 80000
[camera]
eye = [70.0, 30.0, 80.0]
target = [0.0, 4.0, 0.0]
"""


def write(folder: Path, seed: int = 0) -> Path:
    """Write temple.glb and temple.toml into `folder`; the scene file's path."""
    folder.mkdir(parents=True, exist_ok=True)
    glb = build(seed).export(file_type="glb")
    (folder / "temple.glb").write_bytes(glb)
    (folder / "temple.toml").write_text(SCENE_FILE)
    return folder / "temple.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    path = write(args.folder, args.seed)
    print(path)


if __name__ == "__main__":
    main()
