# Held-out peers-scene/1 scenes through a lens (D1-D3), written after the lens point moved to
# the Sobol' (0,2) pair (docs/benchmarks.md §2n) to see whether the wide-aperture ratios carry
# over: focus on a near sphere with the 5120-triangle icosphere and spheres blurred behind it
# (D1), a lens of radius 0.45 with a small bright light far behind in the frame (D2), a tilted
# camera in a corner of quad walls with a light close to the wall (D3).
#   python3 bench/heldout/make_lens_scenes.py OUT_DIR
#   VARIANTS="OUT_DIR/D1_near_focus_mesh.json ..." bash bench/variants.sh DIR
import json, math, os, shutil, sys
OUT = sys.argv[1] if len(sys.argv) > 1 else 'target/heldout-lens'
os.makedirs(f'{OUT}/meshes', exist_ok=True)
shutil.copy(os.path.join(os.path.dirname(os.path.abspath(__file__)), '../variants/meshes/icosphere4.obj'), f'{OUT}/meshes/')
def diffuse(c): return {"type": "diffuse", "albedo": c}
ground = {"type": "quad", "corner": [-15, 0, 15], "edge_u": [30, 0, 0], "edge_v": [0, 0, -30], "material": "ground"}
def scene(name, description, position, look_at, up, vfov, aperture, focus, materials, objects, lights):
    return {"format": "peers-scene/1", "name": name, "description": description,
            "image": {"width": 320, "height": 240},
            "camera": {"position": position, "look_at": look_at, "up": up, "vfov_deg": vfov,
                       "aperture_radius": aperture, "focus_distance": math.dist(position, focus)},
            "integrator": {"type": "direct", "max_depth": 8},
            "materials": materials, "objects": objects, "lights": lights}
d1 = scene("D1_near_focus_mesh",
           "focus on a near sphere, aperture 0.25, the icosphere mesh and spheres behind it blurred, light out of frame",
           [0.0, 1.1, 4.2], [-0.2, 0.5, 0.0], [0, 1, 0], 40.0, 0.25, [0.5, 0.3, 2.4],
           {"ground": diffuse([0.6, 0.6, 0.6]), "a": diffuse([0.85, 0.3, 0.2]), "b": diffuse([0.2, 0.6, 0.8]),
            "mesh": diffuse([0.8, 0.8, 0.5]), "c": diffuse([0.4, 0.8, 0.3])},
           [ground, {"type": "sphere", "center": [0.5, 0.3, 2.4], "radius": 0.3, "material": "a"},
            {"type": "sphere", "center": [-0.9, 0.45, 0.6], "radius": 0.45, "material": "b"},
            {"type": "mesh", "file": "meshes/icosphere4.obj", "normals": "flat", "material": "mesh"},
            {"type": "sphere", "center": [1.4, 0.6, -2.0], "radius": 0.6, "material": "c"}],
           [{"type": "sphere", "center": [2.5, 4.0, 3.0], "radius": 0.7, "radiance": [25, 25, 25]}])
d2 = scene("D2_wide_bokeh_scene",
           "aperture 0.45 focused on the middle sphere; a small bright light far behind in the frame (a bokeh disc), a fill light out of frame",
           [0.0, 1.4, 5.0], [0.0, 0.8, 0.0], [0, 1, 0], 38.0, 0.45, [0.0, 0.4, 0.0],
           {"ground": diffuse([0.5, 0.5, 0.55]), "a": diffuse([0.9, 0.9, 0.9]), "b": diffuse([0.9, 0.5, 0.2]),
            "c": diffuse([0.3, 0.3, 0.9])},
           [ground, {"type": "sphere", "center": [0.0, 0.4, 0.0], "radius": 0.4, "material": "a"},
            {"type": "sphere", "center": [1.2, 0.5, 1.8], "radius": 0.5, "material": "b"},
            {"type": "sphere", "center": [-1.5, 0.7, -3.0], "radius": 0.7, "material": "c"}],
           [{"type": "sphere", "center": [1.0, 2.2, -9.0], "radius": 0.15, "radiance": [400, 400, 400]},
            {"type": "sphere", "center": [-3.0, 5.0, 4.0], "radius": 0.8, "radiance": [12, 12, 12]}])
d3 = scene("D3_tilted_room_lens",
           "a tilted camera (aperture 0.2) in a corner of quad walls, focused on a sphere; one light near the back wall, one out of frame",
           [2.6, 1.3, 3.4], [0.0, 0.9, 0.0], [0.15, 1, 0], 45.0, 0.2, [0.2, 0.5, 0.3],
           {"ground": diffuse([0.7, 0.7, 0.7]), "wall": diffuse([0.75, 0.7, 0.6]), "a": diffuse([0.8, 0.2, 0.2]),
            "b": diffuse([0.2, 0.7, 0.3])},
           [ground,
            {"type": "quad", "corner": [-1.5, 0, -1.5], "edge_u": [6, 0, 0], "edge_v": [0, 3, 0], "material": "wall"},
            {"type": "quad", "corner": [-1.5, 0, 4.5], "edge_u": [0, 0, -6], "edge_v": [0, 3, 0], "material": "wall"},
            {"type": "sphere", "center": [0.2, 0.5, 0.3], "radius": 0.5, "material": "a"},
            {"type": "sphere", "center": [-0.8, 0.35, 1.6], "radius": 0.35, "material": "b"}],
           [{"type": "sphere", "center": [-0.6, 2.5, -0.9], "radius": 0.3, "radiance": [40, 40, 40]},
            {"type": "sphere", "center": [3.0, 3.5, 1.0], "radius": 0.5, "radiance": [15, 15, 15]}])
for d in (d1, d2, d3):
    with open(f'{OUT}/{d["name"]}.json', 'w') as f:
        json.dump(d, f, indent=1)
