"""What the Blender scripts share: the diffuse and emissive materials they author, and the
Cycles settings that make its image the estimate Penumbra's path tracer makes: plain path
tracing (no denoising, no adaptive sampling, no clamping, no light threshold), a box pixel
filter one pixel wide (Penumbra's; Cycles' default is Blackman-Harris 1.5 px), linear 32-bit
EXR with the Standard view transform (nothing of AgX/Filmic reaches the file), and the seed.

Used by `assets/models/make_room.py` and `bench/cycles/env_scene.py` (bpy 4.5 from PyPI).
"""
import bpy


def diffuse(name, rgb, image=None):
    """A Principled BSDF with no specular layer (roughness 1), base colour `rgb` or the image
    `image`: what the glTF exporter writes as base colour only and the OBJ exporter as Kd, and
    a Lambertian lobe in Cycles."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    if image is not None:
        tex = m.node_tree.nodes.new("ShaderNodeTexImage")
        tex.image = image
        m.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    return m


def emitter(name, rgb, strength):
    """A black `diffuse` material emitting `rgb` × `strength` (both exporters read it)."""
    m = diffuse(name, (0.0, 0.0, 0.0))
    bsdf = m.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Emission Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Emission Strength"].default_value = strength
    return m


def render_exr(scene, path, spp, seed=0, bounces=64):
    """Renders `scene` with Cycles on the CPU into the linear EXR `path`."""
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.samples = spp
    c.seed = seed
    c.use_animated_seed = False
    c.use_denoising = False
    c.use_adaptive_sampling = False
    c.max_bounces = bounces
    c.diffuse_bounces = bounces
    c.glossy_bounces = bounces
    c.transmission_bounces = bounces
    c.transparent_max_bounces = bounces
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.sample_clamp_direct = 0
    c.sample_clamp_indirect = 0
    c.light_sampling_threshold = 0.0
    c.blur_glossy = 0.0
    scene.render.use_persistent_data = False
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.image_settings.exr_codec = "ZIP"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
