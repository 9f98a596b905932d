"""The Cycles side of `bench/cycles.sh`: authors a diffuse-only scene with an emissive quad
(a mesh light) under an equirectangular environment map, exports it to glTF, writes the
Penumbra scene that includes it and sets the same map, and renders Cycles references.

    ~/.venvs/bpy/bin/python bench/cycles/env_scene.py OUT_DIR [--spp N] [--seeds 1,2]
        [--width W --height H]

Writes OUT/env.exr (the map, 128 x 64, linear, made here), OUT/env_room.glb, OUT/env_room.toml
and, with --spp > 0, OUT/cycles_seedS.exr per seed.

The map is lopsided on purpose (a warm sun at azimuth 60 degrees and 35 degrees up, a green
patch on the other side, a blue sky over a brown ground), and the camera sees it past the
floor's edges, so a map turned or mirrored differently in the two renderers shows. Blender's
equirectangular lookup (Cycles' `direction_to_equirectangular`, Z up) puts the image's centre
column along +x and its left edge along -x, u growing towards +y; in glTF's frame (Blender's
(x, y, z) is glTF's (x, z, -y)) that is Penumbra's convention (left edge along -z, u growing
towards +x) turned by -90 degrees about +y, so the Penumbra scene says `rotate = -90`.
"""
import math
import os
import sys

import bpy
import numpy as np
from mathutils import Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cycles_common import diffuse, emitter, render_exr  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]


def opt(name, default):
    return argv[argv.index(name) + 1] if name in argv else default


out = argv[0]
spp = int(opt("--spp", "0"))
seeds = [int(s) for s in opt("--seeds", "1,2").split(",")]
width, height = int(opt("--width", "320")), int(opt("--height", "240"))
os.makedirs(out, exist_ok=True)

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = width, height
scene.render.resolution_percentage = 100

# The environment map, row 0 on top: elevation e from +90 (top) to -90 degrees, azimuth a
# measured in Blender's frame from +x towards +y.
W, H = 128, 64
e = (0.5 - (np.arange(H) + 0.5) / H)[:, None] * math.pi
a = (0.5 - (np.arange(W) + 0.5) / W)[None, :] * 2 * math.pi  # u = 0.5 - atan2(y, x)/(2 pi)
d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e) * np.ones_like(a)], -1)
sky = np.where(e[..., None] > 0, [0.35, 0.5, 0.9], [0.25, 0.18, 0.12]) * (0.6 + 0.4 * np.abs(np.sin(e)))[..., None]
sun_dir = np.array([math.cos(math.radians(35)) * math.cos(math.radians(60)),
                    math.cos(math.radians(35)) * math.sin(math.radians(60)), math.sin(math.radians(35))])
sun = np.exp((d @ sun_dir - 1) / 0.004)[..., None] * [40.0, 30.0, 18.0]
patch_dir = np.array([math.cos(math.radians(200)), math.sin(math.radians(200)), 0.15])
patch_dir /= np.linalg.norm(patch_dir)
patch = np.exp((d @ patch_dir - 1) / 0.03)[..., None] * [0.2, 2.0, 0.3]
env = (sky + sun + patch).astype(np.float32)
img = bpy.data.images.new("env", W, H, float_buffer=True, alpha=False)
rgba = np.concatenate([env, np.ones((H, W, 1), np.float32)], -1)
img.pixels.foreach_set(rgba[::-1].ravel())  # Blender's rows go bottom-up
env_path = os.path.join(out, "env.exr")
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.image_settings.color_mode = "RGB"
scene.render.image_settings.color_depth = "32"
img.save_render(env_path, scene=scene)


def place(obj, name, material):
    obj.name = name
    obj.data.materials.append(material)
    # Cycles moves shadow rays of smooth meshes off the surface by default (0.1); Penumbra
    # does not.
    obj.shadow_terminator_geometry_offset = 0.0
    return obj


bpy.ops.mesh.primitive_plane_add(size=8, location=(0, 0, 0))
place(bpy.context.object, "floor", diffuse("grey", (0.5, 0.5, 0.5)))
bpy.ops.mesh.primitive_cube_add(size=1, location=(-0.8, 0.2, 0.5))
place(bpy.context.object, "box", diffuse("red", (0.6, 0.15, 0.1)))
bpy.ops.mesh.primitive_cube_add(size=1, location=(1.3, 1.0, 0.8), rotation=(0, 0, math.radians(20)))
tower = place(bpy.context.object, "tower", diffuse("green", (0.2, 0.5, 0.25)))
tower.scale = (0.4, 0.4, 1.6)
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.45, location=(0.5, -0.7, 0.45), segments=64, ring_count=32)
place(bpy.context.object, "ball", diffuse("white", (0.7, 0.7, 0.7)))
bpy.ops.object.shade_smooth()
bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 0.0, 2.5), rotation=(math.radians(180), 0, 0))
place(bpy.context.object, "lamp", emitter("lamp", (1.0, 0.9, 0.8), 10.0))

# The camera: a vertical field of view of 40 degrees, whatever the image's aspect.
vfov = 40.0
cam_data = bpy.data.cameras.new("camera")
cam_data.sensor_fit = "VERTICAL"
cam_data.sensor_height = 24.0
cam_data.lens = 12.0 / math.tan(math.radians(vfov / 2))
cam = bpy.data.objects.new("camera", cam_data)
scene.collection.objects.link(cam)
eye, target = Vector((0.0, -4.6, 2.3)), Vector((0.0, 0.0, 0.5))
cam.location = eye
cam.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
scene.camera = cam

world = bpy.data.worlds.new("world")
world.use_nodes = True
nodes = world.node_tree.nodes
tex = nodes.new("ShaderNodeTexEnvironment")
tex.image = bpy.data.images.load(env_path)
tex.image.colorspace_settings.name = "Linear Rec.709"
tex.interpolation = "Closest"  # Penumbra's map is piecewise constant (nearest texel)
tex.projection = "EQUIRECTANGULAR"
world.node_tree.links.new(tex.outputs["Color"], nodes["Background"].inputs["Color"])
nodes["Background"].inputs["Strength"].default_value = 1.0
scene.world = world

bpy.ops.export_scene.gltf(filepath=os.path.join(out, "env_room.glb"), export_format="GLB", export_cameras=True,
                          export_lights=False)


def gl(v):  # Blender's frame to glTF's (+y up)
    return [round(v.x, 6), round(v.z, 6), round(-v.y, 6)]


with open(os.path.join(out, "env_room.toml"), "w") as f:
    f.write(f"""# Written by bench/cycles/env_scene.py: the Blender scene env_room.glb under the map env.exr.
[render]
width = {width}
height = {height}
integrator = "path"
max_depth = 64

[camera]
position = {gl(eye)}
look_at = {gl(target)}
vfov_deg = {vfov}

[environment]
file = "env.exr"
rotate = -90

[[objects]]
type = "mesh"
file = "env_room.glb"
""")

for s in seeds if spp > 0 else []:
    render_exr(scene, os.path.join(out, f"cycles_seed{s}.exr"), spp, seed=s, bounces=64)
