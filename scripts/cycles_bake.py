"""Blender Cycles' lightmap bake of a gi `baked.glb`, for scripts/bench_bake.py's baseline.

Run by Blender, not by gi's Python:

    blender -b --factory-startup --python scripts/cycles_bake.py -- baked.glb 512 256 OUT [BOUNCES]

Imports the glTF (gi's own export: TEXCOORD_1 is gi's atlas), bakes Cycles' DIFFUSE pass with
direct and indirect light and no colour (that is E / pi for a Lambert surface) on the CPU, every
thread, no denoiser, into one float image over TEXCOORD_1, and writes its raw (H, W, 4) float32
pixels (rows bottom-up, as Blender keeps them; Debian's Blender has no numpy) to OUT, with the
bake's seconds in OUT.json. The world is black, as gi's builtin scenes; surfaces are Lambert and emitters
shine from their front only, as in gi.
"""

import array
import json
import sys
import time

import bpy


def as_gi_material(mat) -> None:
    """The glTF importer's Principled BSDF made gi's surface: a Diffuse BSDF of roughness 0
    (Lambert; the Principled's diffuse is Disney's, which at roughness 1 reflects more than
    its base colour at grazing angles, and its specular layer adds 4% more), plus emission
    from the front only (gi's emitters shine one way; Cycles' from both sides)."""
    if not mat.use_nodes:
        return
    tree = mat.node_tree
    output = next((n for n in tree.nodes if n.type == "OUTPUT_MATERIAL"), None)
    bsdf = next((n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
    if output is None or bsdf is None:
        return
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Roughness"].default_value = 0.0
    color = bsdf.inputs["Base Color"]
    if color.is_linked:  # a base colour texture stays
        tree.links.new(color.links[0].from_socket, diffuse.inputs["Color"])
    else:
        diffuse.inputs["Color"].default_value = color.default_value
    surface = diffuse.outputs["BSDF"]
    strength = bsdf.inputs["Emission Strength"].default_value
    emission_color = bsdf.inputs["Emission"]
    if strength > 0 and (emission_color.is_linked or any(emission_color.default_value[:3])):
        emission = tree.nodes.new("ShaderNodeEmission")
        if emission_color.is_linked:
            tree.links.new(emission_color.links[0].from_socket, emission.inputs["Color"])
        else:
            emission.inputs["Color"].default_value = emission_color.default_value
        geometry = tree.nodes.new("ShaderNodeNewGeometry")
        front = tree.nodes.new("ShaderNodeMath")
        front.operation = "MULTIPLY_ADD"  # backfacing x (-strength) + strength
        front.inputs[1].default_value = -strength
        front.inputs[2].default_value = strength
        tree.links.new(geometry.outputs["Backfacing"], front.inputs[0])
        tree.links.new(front.outputs[0], emission.inputs["Strength"])
        add = tree.nodes.new("ShaderNodeAddShader")
        tree.links.new(surface, add.inputs[0])
        tree.links.new(emission.outputs["Emission"], add.inputs[1])
        surface = add.outputs["Shader"]
    tree.links.new(surface, output.inputs["Surface"])


def main() -> None:
    import numpy  # Debian's Blender 3.4 glTF importer still says np.bool (gone in numpy 1.24)

    if not hasattr(numpy, "bool"):
        numpy.bool = bool
    args = sys.argv[sys.argv.index("--") + 1:]
    glb, res, spp, out = args[:4]
    res, spp = int(res), int(spp)
    bounces = int(args[4]) if len(args) > 4 else 64  # light paths' bounces (0: direct only)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=glb)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = spp
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False  # every texel gets `spp`: error ~ 1/sqrt(spp)
    scene.cycles.max_bounces = scene.cycles.diffuse_bounces = bounces
    scene.render.threads_mode = "AUTO"
    world = bpy.data.worlds.new("black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
    scene.world = world
    for mat in bpy.data.materials:
        as_gi_material(mat)
    image = bpy.data.images.new("lightmap", res, res, float_buffer=True)
    meshes = [o for o in scene.objects if o.type == "MESH"]
    bpy.ops.object.select_all(action="DESELECT")
    for obj in meshes:
        uvs = obj.data.uv_layers
        uvs.active_index = 1 if len(uvs) > 1 else 0  # gi's atlas: TEXCOORD_1
        for slot in obj.material_slots:
            nodes = slot.material.node_tree.nodes
            node = nodes.new("ShaderNodeTexImage")
            node.image = image
            nodes.active = node
        obj.select_set(True)
    bpy.context.view_layer.objects.active = meshes[0]
    t = time.perf_counter()
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT", "INDIRECT"}, margin=0,
                        use_clear=True, target="IMAGE_TEXTURES")
    seconds = time.perf_counter() - t
    px = array.array("f", bytes(4 * 4 * res * res))
    image.pixels.foreach_get(px)
    with open(out, "wb") as f:  # (H, W, 4) float32, rows bottom-up as Blender keeps them
        px.tofile(f)
    with open(out + ".json", "w") as f:
        json.dump({"seconds": seconds, "samples": spp, "resolution": res,
                   "blender": bpy.app.version_string}, f)


main()
