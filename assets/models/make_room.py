"""Authors assets/models/room.glb and room.obj + room.mtl with Blender (bpy from PyPI), and
renders a Cycles reference of the same scene.

    ~/.venvs/bpy/bin/python assets/models/make_room.py OUT_DIR [--cycles-spp N]

The scene: a textured floor (a checker image), two boxes that share one mesh (linked duplicates:
the glTF file stores the mesh once), a smooth sphere, an emissive quad overhead (a mesh light)
and a camera; a black world (as Penumbra opens the file). Everything is diffuse, so Penumbra's path tracer and Cycles
estimate the same image (the Cycles settings are `bench/cycles/cycles_common.py`'s).
"""
import math
import os
import sys

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench", "cycles"))
from cycles_common import diffuse, emitter, render_exr  # noqa: E402

out = sys.argv[sys.argv.index("--") + 1] if "--" in sys.argv else sys.argv[1]
spp = int(sys.argv[sys.argv.index("--cycles-spp") + 1]) if "--cycles-spp" in sys.argv else 0
os.makedirs(out, exist_ok=True)

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = 320, 240


# An 8x8 checker, 64 px, saved beside the models (sRGB PNG).
n = 64
checker = bpy.data.images.new("checker", n, n)
px = []
for y in range(n):
    for x in range(n):
        c = 0.8 if ((x // 8) + (y // 8)) % 2 == 0 else 0.25
        px += [c, c, c, 1.0]
checker.pixels = px
checker.filepath_raw = os.path.join(out, "checker.png")
checker.file_format = "PNG"
checker.save()

bpy.ops.mesh.primitive_plane_add(size=6, location=(0, 0, 0))
floor = bpy.context.object
floor.name = "floor"
floor.data.materials.append(diffuse("floor", (1, 1, 1), checker))

bpy.ops.mesh.primitive_cube_add(size=1, location=(-0.8, 0.2, 0.5))
box = bpy.context.object
box.name = "box"
box.data.materials.append(diffuse("red", (0.7, 0.15, 0.1)))
twin = box.copy()  # a linked duplicate: the same mesh data
twin.name = "box_twin"
twin.location = (1.0, 0.7, 0.3)
twin.scale = (0.6, 0.6, 0.6)
twin.rotation_euler = (0, 0, math.radians(30))
scene.collection.objects.link(twin)

bpy.ops.mesh.primitive_uv_sphere_add(radius=0.45, location=(0.1, -0.8, 0.45), segments=48, ring_count=24)
ball = bpy.context.object
ball.name = "ball"
bpy.ops.object.shade_smooth()
ball.data.materials.append(diffuse("white", (0.8, 0.8, 0.8)))

bpy.ops.mesh.primitive_plane_add(size=1.2, location=(0.3, 0.2, 2.6))
lamp = bpy.context.object
lamp.name = "lamp"
lamp.rotation_euler = (math.radians(180), 0, 0)  # facing down
lamp.data.materials.append(emitter("lamp", (1.0, 0.95, 0.85), 12.0))

cam_data = bpy.data.cameras.new("camera")
cam_data.lens_unit = "FOV"
cam_data.angle = math.radians(50)
cam = bpy.data.objects.new("camera", cam_data)
scene.collection.objects.link(cam)
cam.location = (0.0, -4.6, 2.3)
direction = (0.0 - cam.location[0], 0.0 - cam.location[1], 0.5 - cam.location[2])
from mathutils import Vector  # noqa: E402

cam.rotation_euler = Vector(direction).to_track_quat("-Z", "Y").to_euler()
scene.camera = cam

world = bpy.data.worlds.new("world")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
scene.world = world

bpy.ops.export_scene.gltf(filepath=os.path.join(out, "room.glb"), export_format="GLB", export_cameras=True,
                          export_apply=False)
bpy.ops.wm.obj_export(filepath=os.path.join(out, "room.obj"), export_materials=True, path_mode="RELATIVE",
                      forward_axis="NEGATIVE_Z", up_axis="Y")

if spp > 0:
    render_exr(scene, os.path.join(out, "room_cycles.exr"), spp, bounces=16)
