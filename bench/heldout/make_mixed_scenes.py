# Held-out peers-scene/1 scenes (F1-F5) that mix the kinds in ways the variants do not:
# a sphere light sunk into the ground in the frame (a shape meeting the light), glass under a
# wide lens with the path tracer, a row of four small lights in the frame each half hidden by a
# different kind of shape, a light seen only in a mirror sphere, and a defocused light cut by
# the sharp silhouette of the sphere in focus.
#   python3 bench/heldout/make_mixed_scenes.py OUT_DIR
#   VARIANTS="OUT_DIR/F1_light_in_ground.json ..." bash bench/variants.sh DIR
import json, math, os, shutil, sys
OUT = sys.argv[1] if len(sys.argv) > 1 else 'target/heldout-mixed'
os.makedirs(f'{OUT}/meshes', exist_ok=True)
shutil.copy(os.path.join(os.path.dirname(os.path.abspath(__file__)), '../variants/meshes/icosphere4.obj'), f'{OUT}/meshes/')
def diffuse(c): return {"type": "diffuse", "albedo": c}
ground = {"type": "quad", "corner": [-15, 0, 15], "edge_u": [30, 0, 0], "edge_v": [0, 0, -30], "material": "ground"}
def sphere(c, r, m): return {"type": "sphere", "center": c, "radius": r, "material": m}
def light(c, r, L): return {"type": "sphere", "center": c, "radius": r, "radiance": [L * 1.0, L * 0.95, L * 0.9]}
def scene(name, description, position, look_at, vfov, materials, objects, lights, aperture=0.0, focus=None,
          integrator="direct", size=(320, 240)):
    camera = {"position": position, "look_at": look_at, "up": [0, 1, 0], "vfov_deg": vfov, "aperture_radius": aperture}
    if focus:
        camera["focus_distance"] = math.dist(position, focus)
    return {"format": "peers-scene/1", "name": name, "description": description,
            "image": {"width": size[0], "height": size[1]}, "camera": camera,
            "integrator": {"type": integrator, "max_depth": 8},
            "materials": materials, "objects": objects, "lights": lights}
f1 = scene("F1_light_in_ground",
           "a sphere light (r 0.35) sunk 0.15 into the ground in the frame beside a diffuse sphere, a fill light out of frame",
           [0.0, 1.2, 5.5], [0.0, 0.5, 0.0], 40.0,
           {"ground": diffuse([0.7, 0.7, 0.7]), "a": diffuse([0.3, 0.55, 0.85])},
           [ground, sphere([0.9, 0.5, -0.2], 0.5, "a")],
           [light([-0.6, 0.2, 0.4], 0.35, 40), light([3.0, 4.5, 3.0], 0.8, 6)])
f2 = scene("F2_lens_glass_path",
           "path tracer: a glass sphere focused through a lens of radius 0.15, a diffuse sphere blurred behind, the light behind-left focusing a caustic",
           [-0.8, 1.8, 5.5], [0.3, 0.6, 0.3], 40.0,
           {"ground": diffuse([0.75, 0.75, 0.75]), "glass": {"type": "dielectric", "ior": 1.5}, "o": diffuse([0.8, 0.4, 0.15])},
           [ground, sphere([0.4, 0.7, 0.5], 0.7, "glass"), sphere([-1.3, 0.5, -1.5], 0.5, "o")],
           [light([-1.5, 3.5, -3.0], 0.4, 90)], aperture=0.15, focus=[0.4, 0.7, 0.5], integrator="path")
f3 = scene("F3_light_row_in_frame",
           "four small lights in a row in the frame, half hidden by a sphere, a quad's edge, the icosphere mesh and nothing",
           [0.0, 1.2, 6.5], [0.0, 1.0, 0.0], 44.0,
           {"ground": diffuse([0.65, 0.65, 0.65]), "a": diffuse([0.85, 0.3, 0.25]), "w": diffuse([0.7, 0.7, 0.6]),
            "m": diffuse([0.4, 0.75, 0.4])},
           [ground, sphere([-2.4, 0.6, 0.0], 0.6, "a"),
            {"type": "quad", "corner": [-1.6, 0.0, 0.2], "edge_u": [0.6, 0, 0], "edge_v": [0, 1.45, 0], "material": "w"},
            {"type": "mesh", "file": "meshes/icosphere4.obj", "normals": "flat", "material": "m"}],
           [light([-2.6, 1.2, -1.0], 0.15, 150), light([-1.16, 1.2, -0.8], 0.15, 150),
            light([0.75, 1.85, -1.2], 0.15, 150), light([2.2, 1.6, -0.8], 0.15, 150)])
f4 = scene("F4_light_in_mirror",
           "path tracer: a light out of the frame seen in a mirror sphere in the frame, a bright reflected edge",
           [0.0, 1.3, 6.0], [0.0, 0.8, 0.0], 38.0,
           {"ground": diffuse([0.7, 0.68, 0.64]), "mirror": {"type": "mirror"}, "b": diffuse([0.8, 0.8, 0.3])},
           [ground, sphere([0.0, 0.8, 0.0], 0.8, "mirror"), sphere([1.5, 0.4, 1.0], 0.4, "b")],
           [light([-1.5, 2.0, 5.0], 0.3, 120), light([3.0, 5.0, -2.0], 1.0, 6)], integrator="path")
f5 = scene("F5_bokeh_cut_by_focus",
           "aperture 0.3 focused on a sphere whose silhouette cuts the bokeh disc of a small light far behind it",
           [0.0, 1.0, 5.0], [0.0, 0.7, 0.0], 36.0,
           {"ground": diffuse([0.6, 0.6, 0.62]), "a": diffuse([0.8, 0.8, 0.8]), "b": diffuse([0.8, 0.3, 0.5])},
           [ground, sphere([0.0, 0.7, 0.0], 0.7, "a"), sphere([-1.6, 0.4, -2.0], 0.4, "b")],
           [light([0.75, 1.9, -8.0], 0.12, 300), light([-3.0, 5.0, 3.0], 0.8, 10)],
           aperture=0.3, focus=[0.0, 0.7, 0.0])
for d in (f1, f2, f3, f4, f5):
    with open(f'{OUT}/{d["name"]}.json', 'w') as f:
        json.dump(d, f, indent=1)
