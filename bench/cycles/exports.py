"""Files as Blender writes them, for trying Penumbra's loaders on real exports:

    ~/.venvs/bpy/bin/python bench/cycles/exports.py OUT_DIR

Writes one file (or file set) per case into OUT_DIR: the factory cube scene as .glb, as .gltf
+ .bin + textures and as OBJ + MTL; several materials on one mesh; vertex colours; a mapping
node (KHR_texture_transform); Principled specular, transmission and emission strength; a
camera whose sensor fit differs from the image's aspect; an orthographic camera; one light of
each kind; a skinned, animated mesh; a Draco-compressed mesh; a texture in a folder whose
name has spaces (OBJ + MTL). With `--cycles SPP`, also OUT/cycles_CASE.exr, Cycles' image of
each glTF case (the settings of `cycles_common.py`, 16 bounces), to compare with
`penumbra render OUT/CASE.glb --width 320 --height 240 --integrator path --max-depth 16`.
"""
import math
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cycles_common import render_exr  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
out = argv[0]
cycles_spp = int(argv[argv.index("--cycles") + 1]) if "--cycles" in argv else 0
os.makedirs(out, exist_ok=True)


def reset(factory=False):
    bpy.ops.wm.read_factory_settings(use_empty=not factory)
    s = bpy.context.scene
    s.render.resolution_x, s.render.resolution_y = 320, 240
    return s


def glb(name, **kw):
    bpy.ops.export_scene.gltf(filepath=os.path.join(out, name), export_format="GLB", export_cameras=True,
                              export_lights=True, **kw)
    if cycles_spp > 0:
        s = bpy.context.scene
        for obj in s.objects:
            if obj.type == "LIGHT":
                obj.data.shadow_soft_size = 0.0  # glTF's lights are points
        if s.world is None:
            s.world = bpy.data.worlds.new("black")
        s.world.use_nodes = True
        s.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
        render_exr(s, os.path.join(out, "cycles_" + name.replace(".glb", ".exr")), cycles_spp, bounces=16)


def camera(loc=(6, -6, 4.5), target=(0, 0, 0), **props):
    from mathutils import Vector
    data = bpy.data.cameras.new("cam")
    for k, v in props.items():
        setattr(data, k, v)
    cam = bpy.data.objects.new("cam", data)
    bpy.context.scene.collection.objects.link(cam)
    cam.location = loc
    cam.rotation_euler = (Vector(target) - Vector(loc)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.camera = cam
    return cam


def principled(name, **inputs):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    b = m.node_tree.nodes["Principled BSDF"]
    for k, v in inputs.items():
        b.inputs[k].default_value = v
    return m, b


def checker_image(path, n=32):
    img = bpy.data.images.new("checker", n, n)
    px = []
    for y in range(n):
        for x in range(n):
            c = 0.9 if ((x // 4) + (y // 4)) % 2 == 0 else 0.1
            px += [c, c * 0.8, c * 0.5, 1.0]
    img.pixels = px
    os.makedirs(os.path.dirname(path), exist_ok=True)
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    return img


# 1. The factory startup scene: a cube, a 1000 W point light, a camera.
reset(factory=True)
glb("cube.glb")
bpy.ops.export_scene.gltf(filepath=os.path.join(out, "cube_sep", "cube.gltf"), export_format="GLTF_SEPARATE",
                          export_cameras=True, export_lights=True)
bpy.ops.wm.obj_export(filepath=os.path.join(out, "cube.obj"), export_materials=True)

# 2. Several materials on one mesh (a cube whose faces alternate).
reset()
bpy.ops.mesh.primitive_cube_add()
cube = bpy.context.object
for name, rgb in [("red", (0.8, 0.1, 0.1, 1)), ("green", (0.1, 0.8, 0.1, 1)), ("blue", (0.1, 0.1, 0.8, 1))]:
    cube.data.materials.append(principled(name, **{"Base Color": rgb})[0])
for i, p in enumerate(cube.data.polygons):
    p.material_index = i % 3
bpy.ops.object.light_add(type="SUN", location=(2, -2, 5), rotation=(0.6, 0.3, 0))
camera()
glb("multimat.glb")
bpy.ops.wm.obj_export(filepath=os.path.join(out, "multimat.obj"), export_materials=True)

# 3. Vertex colours (COLOR_0), used by the material through a Color Attribute node.
reset()
bpy.ops.mesh.primitive_cube_add()
cube = bpy.context.object
attr = cube.data.color_attributes.new("Col", "BYTE_COLOR", "CORNER")
for i, d in enumerate(attr.data):
    d.color = [(1, 0.1, 0.1, 1), (0.1, 1, 0.1, 1), (0.1, 0.1, 1, 1), (1, 1, 0.1, 1)][i % 4]
m, b = principled("painted", **{"Base Color": (0.8, 0.8, 0.8, 1)})
node = m.node_tree.nodes.new("ShaderNodeVertexColor")
node.layer_name = "Col"
m.node_tree.links.new(node.outputs["Color"], b.inputs["Base Color"])
cube.data.materials.append(m)
bpy.ops.object.light_add(type="SUN", location=(2, -2, 5), rotation=(0.6, 0.3, 0))
camera()
glb("vertex_colors.glb", export_vertex_color="MATERIAL")

# 4. A mapping node between the UVs and the image: KHR_texture_transform.
reset()
img = checker_image(os.path.join(out, "tex", "checker.png"))
bpy.ops.mesh.primitive_plane_add(size=4)
plane = bpy.context.object
m, b = principled("mapped")
t = m.node_tree.nodes.new("ShaderNodeTexImage")
t.image = img
mp = m.node_tree.nodes.new("ShaderNodeMapping")
mp.inputs["Scale"].default_value = (3, 2, 1)
mp.inputs["Location"].default_value = (0.25, 0.1, 0)
mp.inputs["Rotation"].default_value = (0, 0, math.radians(30))
uv = m.node_tree.nodes.new("ShaderNodeTexCoord")
m.node_tree.links.new(uv.outputs["UV"], mp.inputs["Vector"])
m.node_tree.links.new(mp.outputs["Vector"], t.inputs["Vector"])
m.node_tree.links.new(t.outputs["Color"], b.inputs["Base Color"])
plane.data.materials.append(m)
bpy.ops.object.light_add(type="SUN", location=(0, 0, 5))
camera(loc=(0, -0.01, 7))
glb("texture_transform.glb")

# 5. Principled extensions: specular, transmission + ior, emission strength.
reset()
for i, (name, inputs) in enumerate([
    ("specular", {"Base Color": (0.2, 0.3, 0.8, 1), "Specular IOR Level": 1.0, "Specular Tint": (1, 0.5, 0.5, 1),
                  "Roughness": 0.3}),
    ("glass", {"Transmission Weight": 1.0, "IOR": 1.45, "Roughness": 0.05}),
    ("glow", {"Emission Color": (1, 0.6, 0.2, 1), "Emission Strength": 5.0, "Base Color": (0, 0, 0, 1)}),
    ("metal", {"Metallic": 1.0, "Roughness": 0.4, "Base Color": (0.9, 0.6, 0.3, 1)}),
]):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.8, location=(i * 2 - 3, 0, 0.8))
    bpy.ops.object.shade_smooth()
    bpy.context.object.data.materials.append(principled(name, **inputs)[0])
bpy.ops.mesh.primitive_plane_add(size=20)
bpy.ops.object.light_add(type="AREA", location=(0, -2, 5))
bpy.context.object.data.energy = 500
camera(loc=(0, -9, 3), target=(0, 0, 0.8))
glb("principled.glb")

# 6. Sensor fit: a horizontal 50 degree field of view on a portrait image, and Blender's
# "Auto" on a landscape one (the exporter writes yfov and an aspectRatio).
reset(factory=True)
bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_y = 240, 320
cam = bpy.context.scene.camera
cam.data.sensor_fit = "HORIZONTAL"
cam.data.lens_unit = "FOV"
cam.data.angle = math.radians(50)
glb("camera_portrait.glb")

# 7. An orthographic camera.
reset(factory=True)
bpy.context.scene.camera.data.type = "ORTHO"
bpy.context.scene.camera.data.ortho_scale = 6
glb("camera_ortho.glb")

# 8. One light of each kind over a white floor, seen from above: point 500 W, spot 800 W
# (60 degrees, hard edge), sun 3 W/m²; and an area light of 300 W, which glTF cannot carry.
for kind, loc, energy in [("POINT", (0, 0, 3), 500), ("SPOT", (0, 0, 4), 800), ("SUN", (0, 0, 10), 3),
                          ("AREA", (0, 0, 3), 300)]:
    reset()
    bpy.ops.mesh.primitive_plane_add(size=20)
    bpy.context.object.data.materials.append(principled("white", **{"Base Color": (0.8, 0.8, 0.8, 1),
                                                                      "Specular IOR Level": 0.0, "Roughness": 1.0})[0])
    bpy.ops.object.light_add(type=kind, location=loc, rotation=(0.3, 0, 0))
    bpy.context.object.data.energy = energy
    if kind == "SPOT":
        bpy.context.object.data.spot_size = math.radians(60)
        bpy.context.object.data.spot_blend = 0.0
    camera(loc=(0, -0.01, 12), target=(0, 0, 0))
    glb(f"light_{kind.lower()}.glb")

# 9. A skinned mesh with an animated armature (rest pose expected).
reset()
bpy.ops.mesh.primitive_cylinder_add(vertices=16, depth=4, location=(0, 0, 2))
cyl = bpy.context.object
bpy.ops.object.armature_add(location=(0, 0, 0))
arm = bpy.context.object
cyl.select_set(True)
arm.select_set(True)
bpy.context.view_layer.objects.active = arm
bpy.ops.object.parent_set(type="ARMATURE_AUTO")
arm.pose.bones[0].rotation_mode = "XYZ"
for f, angle in [(1, 0), (20, 45)]:
    arm.pose.bones[0].rotation_euler = (math.radians(angle), 0, 0)
    arm.pose.bones[0].keyframe_insert("rotation_euler", frame=f)
bpy.context.scene.frame_set(20)
bpy.ops.object.light_add(type="SUN", location=(2, -2, 5), rotation=(0.6, 0.3, 0))
camera(loc=(8, -8, 6), target=(0, 0, 2))
glb("skinned.glb")

# 10. Draco compression (KHR_draco_mesh_compression, a required extension).
reset(factory=True)
try:
    glb("draco.glb", export_draco_mesh_compression_enable=True)
except Exception as e:  # the wheel may lack the Draco library
    print("draco export failed:", e)

# 11. OBJ + MTL with the texture in a folder whose name has spaces.
reset()
img = checker_image(os.path.join(out, "my textures", "wood grain.png"))
bpy.ops.mesh.primitive_cube_add()
m, b = principled("wood")
t = m.node_tree.nodes.new("ShaderNodeTexImage")
t.image = img
m.node_tree.links.new(t.outputs["Color"], b.inputs["Base Color"])
bpy.context.object.data.materials.append(m)
bpy.ops.mesh.primitive_uv_sphere_add(location=(2.5, 0, 0))
bpy.context.object.data.materials.append(principled("plain")[0])
bpy.ops.wm.obj_export(filepath=os.path.join(out, "spaces.obj"), export_materials=True, path_mode="RELATIVE",
                      export_object_groups=True, export_normals=False)
bpy.ops.export_scene.gltf(filepath=os.path.join(out, "spaces_sep", "spaces.gltf"), export_format="GLTF_SEPARATE")
