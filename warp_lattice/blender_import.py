"""Import a warp_lattice USD into Blender with the lattice's colours; optionally render a still.

Run it inside Blender (it needs nothing but Blender's own Python)::

    blender --python warp_lattice/blender_import.py -- cube100.usda
    blender -b --python warp_lattice/blender_import.py -- cube100.usda --render cube100.png

or with Blender as a Python module (``pip install bpy``, the ``blender`` extra; Python 3.11)::

    python warp_lattice/blender_import.py cube100.usda --render cube100.png --size 640x480

Why: Blender (4.2 to 5.0) imports a USD's UsdPreviewSurface materials onto meshes only, so the struts
(curves) and the nodes (a point cloud) arrive without the file's material and render grey. This script imports
the file as *File > Import > Universal Scene Description* would (the envelope, a guide, and the invisible
``/Lattice/States`` stay out unless ``--guide`` / ``--states``; the states then come in hidden) and gives every
imported curve and point cloud that carries ``displayColor`` a material whose Attribute node reads it (the file's
own ``Lattice`` material, or one made the same way). By hand: select *Struts*, *Material Properties > New*, and
connect an *Attribute* node named ``displayColor`` to the Base Color.

``--render`` adds a camera that frames the lattice, a sun and a dark background, and renders one frame (the last
by default: the lattice after its compressions) with Cycles on the CPU. The script prints one JSON line,
``warp_lattice_blender: {...}``, with the objects, their materials and the render's path.
"""

from __future__ import annotations

import argparse
import json
import sys

import bpy

MATERIAL = "warp_lattice displayColor"


def _args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="blender_import.py", description=__doc__.splitlines()[0])
    ap.add_argument("usd", help="a USD file written by warp-lattice run --out")
    ap.add_argument("--render", metavar="PNG", help="render one frame to this PNG")
    ap.add_argument("--frame", default="end", help="the frame to show or render: a number, start or end (default)")
    ap.add_argument("--size", default="320x240", help="render size WxH (default 320x240)")
    ap.add_argument("--samples", type=int, default=16, help="Cycles samples (default 16)")
    ap.add_argument("--guide", action="store_true", help="import the envelope too (a guide prim, translucent)")
    ap.add_argument("--states", action="store_true", help="import the invisible /Lattice/States too (hidden)")
    return ap.parse_args(argv)


def _argv() -> list[str]:
    """The script's own arguments: after ``--`` inside Blender, else after the script's name."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1:]
    return sys.argv[1:]


def lattice_material():
    """The material that shows a prim's displayColor: the USD's own ``Lattice`` (imported with "Import All
    Materials"), or a Principled BSDF whose Base Color is an Attribute node reading displayColor."""
    for mat in bpy.data.materials:
        tree = mat.node_tree
        if tree and any(n.bl_idname == "ShaderNodeAttribute" and n.attribute_name == "displayColor"
                        for n in tree.nodes):
            return mat
    mat = bpy.data.materials.new(MATERIAL)
    if bpy.app.version < (5, 0, 0):  # always on from Blender 5.0 (and the switch deprecated)
        mat.use_nodes = True
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    attr = tree.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "displayColor"
    tree.links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.45
    return mat


def import_lattice(path: str, guide: bool = False, states: bool = False) -> list:
    """Import ``path``; give its curves and point clouds the displayColor material; returns the new objects."""
    before = set(bpy.data.objects)
    bpy.ops.wm.usd_import(filepath=path, import_all_materials=True, import_guide=guide,
                          import_visible_only=not states, set_frame_range=True)
    new = [ob for ob in bpy.data.objects if ob not in before]
    for ob in new:  # Blender imports an invisible prim as visible: the states stay out of the viewport and renders
        if _under(ob, "States"):
            ob.hide_viewport = ob.hide_render = True
    material = None
    for ob in new:
        data = ob.data
        if ob.type in ("CURVES", "POINTCLOUD") and "displayColor" in data.attributes:
            material = material or lattice_material()
            data.materials.clear()
            data.materials.append(material)
    return new


def _under(ob, name: str) -> bool:
    """Whether ``ob`` is ``name`` or lies below an object of that name (the USD's prim hierarchy)."""
    while ob is not None:
        if ob.name == name or ob.name.startswith(name + "."):
            return True
        ob = ob.parent
    return False


def _frame(scene, which: str) -> int:
    return {"end": scene.frame_end, "start": scene.frame_start}.get(which) or int(which)


def add_camera_and_light(scene, objects) -> None:
    """A camera that frames the objects (from the front right, above), a sun, a dark grey world."""
    from mathutils import Vector

    depsgraph = bpy.context.evaluated_depsgraph_get()
    lo, hi = Vector((1e30,) * 3), Vector((-1e30,) * 3)
    for ob in objects:
        if ob.type in ("MESH", "CURVES", "POINTCLOUD"):
            for corner in ob.evaluated_get(depsgraph).bound_box:
                w = ob.matrix_world @ Vector(corner)
                lo, hi = Vector(map(min, lo, w)), Vector(map(max, hi, w))
    centre, size = (lo + hi) / 2, max((hi - lo).length, 1e-6)
    cam = bpy.data.objects.new("warp_lattice camera", bpy.data.cameras.new("warp_lattice camera"))
    scene.collection.objects.link(cam)
    direction = Vector((1.0, -1.3, 0.8)).normalized()
    cam.location = centre + direction * size * 2.0
    cam.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    cam.data.clip_start, cam.data.clip_end = size * 1e-3, size * 10
    scene.camera = cam
    sun = bpy.data.objects.new("warp_lattice sun", bpy.data.lights.new("warp_lattice sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.6, 0.2, 0.8)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("warp_lattice world")
    scene.world = world
    world.color = (0.03, 0.03, 0.03)
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next((n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground"), None)
    if background is not None:
        background.inputs["Color"].default_value = (0.03, 0.03, 0.03, 1.0)


def render(scene, path: str, size: str, samples: int) -> None:
    """One frame with Cycles on the CPU (no GPU or display needed)."""
    width, height = (int(v) for v in size.lower().split("x"))
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)


def main(argv: list[str] | None = None) -> dict:
    args = _args(_argv() if argv is None else argv)
    if bpy.app.background or _is_startup_scene():  # start empty: Blender's default 2 m cube would hide the lattice
        bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    objects = import_lattice(args.usd, guide=args.guide, states=args.states)
    scene.frame_set(_frame(scene, args.frame))
    if args.render:
        add_camera_and_light(scene, objects)
        render(scene, args.render, args.size, args.samples)
    info = {"usd": args.usd, "frame": scene.frame_current, "frames": [scene.frame_start, scene.frame_end],
            "render": args.render,
            "objects": {ob.name: {"type": ob.type, "hidden": ob.hide_render,
                                  "materials": [m.name for m in getattr(ob.data, "materials", []) if m is not None]}
                        for ob in objects},
            "materials": {m.name: _alpha(m) for m in bpy.data.materials}}
    print("warp_lattice_blender: " + json.dumps(info), flush=True)
    return info


def _is_startup_scene() -> bool:
    """Whether the open file is Blender's untouched startup scene (its cube, camera and light, nothing else)."""
    return not bpy.data.filepath and sorted(ob.name for ob in bpy.data.objects) == ["Camera", "Cube", "Light"]


def _alpha(material) -> float | None:
    """The Principled BSDF's Alpha of a material (the envelope's opacity), None without one."""
    tree = material.node_tree
    bsdf = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"), None) if tree else None
    return float(bsdf.inputs["Alpha"].default_value) if bsdf is not None else None


if __name__ == "__main__":
    main()
