"""Builds the Blender-made test fixture: a small open room (floor, two walls, a box moving
over one second, an emissive panel) with an image texture, a normal map, roughness/metallic
maps, a point light, a sun and a camera, and exports it with the glTF exporter's default
settings (only cameras and punctual lights switched on, which the exporter leaves off by
default), once in its default lighting mode "Standard" and once in "Unitless". Run with
Debian's Blender:

  blender -b --factory-startup --python tests/scenes/blender/make_fixture.py -- OUT_DIR [--blend]

writes OUT_DIR/room_maps.glb and OUT_DIR/room_maps_compat.glb (committed in
tests/scenes/blender/) and, with
--blend, OUT_DIR/room_maps.blend for bench/blender_cycles.sh to render with Cycles. The
light values the tests check: point 100 W, sun 3 W/m² (Blender's units); the panel emits
radiance 2·(1, 0.9, 0.7).
"""
import math
import os
import sys

import bpy
from mathutils import Vector

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
out_dir = os.path.abspath(argv[0] if argv else ".")
save_blend = "--blend" in argv
os.makedirs(out_dir, exist_ok=True)

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 24


def image(name, size, texel, non_color):
    """A size×size image from texel(x, y) -> (r, g, b) in [0,1], saved as PNG beside the
    outputs so the exporter reads it as an ordinary image file."""
    img = bpy.data.images.new(name, size, size, alpha=False)
    px = []
    for y in range(size):
        for x in range(size):
            px.extend(texel(x / size, y / size) + (1.0,))
    img.pixels = px
    img.filepath_raw = os.path.join(out_dir, name + ".png")
    img.file_format = "PNG"
    img.save()
    img.pack()  # the .blend keeps its own copy once the PNG is removed
    if non_color:
        img.colorspace_settings.name = "Non-Color"
    return img


def checker(u, v):
    on = (int(u * 4) + int(v * 4)) % 2
    return (0.75, 0.55, 0.35) if on else (0.35, 0.45, 0.65)


def bumps(u, v):
    # A tangent-space normal field of sine ridges along u, stored as (n + 1)/2.
    s = 0.5 * math.cos(2 * math.pi * 3 * u)
    n = Vector((s, 0.0, 1.0)).normalized()
    return tuple(0.5 * c + 0.5 for c in n)


def rough_metal(u, v):
    # glTF's packing: G roughness, B metallic; stripes of metal at two roughnesses.
    metal = 1.0 if int(u * 4) % 2 else 0.0
    return (1.0, 0.25 + 0.5 * v, metal)


albedo = image("albedo", 32, checker, False)
normal = image("normal", 32, bumps, True)
rm = image("rough_metal", 16, rough_metal, True)


def material(name, color=(0.8, 0.8, 0.8), base_img=None, normal_img=None, rm_img=None, roughness=0.6):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = color + (1.0,)
    bsdf.inputs["Roughness"].default_value = roughness
    if base_img:
        t = nt.nodes.new("ShaderNodeTexImage")
        t.image = base_img
        nt.links.new(t.outputs["Color"], bsdf.inputs["Base Color"])
    if rm_img:
        t = nt.nodes.new("ShaderNodeTexImage")
        t.image = rm_img
        sep = nt.nodes.new("ShaderNodeSeparateColor")
        nt.links.new(t.outputs["Color"], sep.inputs["Color"])
        nt.links.new(sep.outputs["Green"], bsdf.inputs["Roughness"])
        nt.links.new(sep.outputs["Blue"], bsdf.inputs["Metallic"])
    if normal_img:
        t = nt.nodes.new("ShaderNodeTexImage")
        t.image = normal_img
        nm = nt.nodes.new("ShaderNodeNormalMap")
        nt.links.new(t.outputs["Color"], nm.inputs["Color"])
        nt.links.new(nm.outputs["Normal"], bsdf.inputs["Normal"])
    return m


floor_mat = material("floor", base_img=albedo, normal_img=normal)
wall_mat = material("wall", color=(0.7, 0.7, 0.68))
box_mat = material("box", color=(0.9, 0.6, 0.3), rm_img=rm)


def plane(name, size, location, rotation, mat):
    bpy.ops.mesh.primitive_plane_add(size=size, location=location, rotation=rotation)
    o = bpy.context.active_object
    o.name = name
    o.data.materials.append(mat)
    return o


plane("Floor", 4.0, (0, 0, 0), (0, 0, 0), floor_mat)
plane("BackWall", 4.0, (0, 2, 2), (math.pi / 2, 0, 0), wall_mat)
plane("LeftWall", 4.0, (-2, 0, 2), (0, math.pi / 2, 0), wall_mat)
bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.3, 0.4, 0.5), rotation=(0, 0, 0.4))
box = bpy.context.active_object
box.name = "Box"
box.data.materials.append(box_mat)
# The box slides 0.6 m along x from frame 1 to frame 25 (0 s to 1 s at 24 fps).
box.keyframe_insert("location", frame=1)
box.location.x += 0.6
box.keyframe_insert("location", frame=25)
scene.frame_set(1)

panel_mat = material("panel", color=(0.0, 0.0, 0.0))
panel_bsdf = panel_mat.node_tree.nodes["Principled BSDF"]
panel_bsdf.inputs["Emission"].default_value = (1.0, 0.9, 0.7, 1.0)
panel_bsdf.inputs["Emission Strength"].default_value = 2.0
panel = plane("Panel", 0.8, (-1.99, -0.8, 1.6), (0, math.pi / 2, 0), panel_mat)

point = bpy.data.lights.new("Lamp", "POINT")
point.energy = 100.0  # W
point.shadow_soft_size = 0.0  # a true point, as KHR_lights_punctual's
o = bpy.data.objects.new("Lamp", point)
o.location = (0.5, -0.5, 2.5)
scene.collection.objects.link(o)

sun = bpy.data.lights.new("Sun", "SUN")
sun.energy = 3.0  # W/m²
sun.angle = 0.0
o = bpy.data.objects.new("Sun", sun)
o.rotation_euler = (math.radians(40), math.radians(25), math.radians(30))
scene.collection.objects.link(o)

cam = bpy.data.cameras.new("Camera")
cam.sensor_fit = "VERTICAL"
cam.angle_y = math.radians(50)
o = bpy.data.objects.new("Camera", cam)
o.location = (3.6, -3.6, 2.4)
o.rotation_euler = (Vector((0, 0.3, 0.7)) - o.location).to_track_quat("-Z", "Y").to_euler()
scene.collection.objects.link(o)
scene.camera = o
scene.render.resolution_x, scene.render.resolution_y = 160, 120

bpy.ops.export_scene.gltf(filepath=os.path.join(out_dir, "room_maps.glb"), export_cameras=True, export_lights=True)
bpy.ops.export_scene.gltf(filepath=os.path.join(out_dir, "room_maps_compat.glb"), export_cameras=True,
                          export_lights=True, convert_lighting_mode="COMPAT")
for name in ("albedo", "normal", "rough_metal"):
    os.remove(os.path.join(out_dir, name + ".png"))
if save_blend:
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out_dir, "room_maps.blend"))
