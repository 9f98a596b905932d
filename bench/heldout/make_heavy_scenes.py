# Held-out peers-scene/1 scenes over a heavy mesh (G1, G2), to see whether the ratios hold when
# the BVH is deep: an 81,920-triangle bumpy blob (an icosphere subdivided six times, its radius
# displaced by a few sines) under a small bright light and a large dim one (G1, pinhole, the
# kit's P3 made heavy), and the same blob in focus through a lens of radius 0.2 with spheres
# blurred behind it (G2).
#   python3 bench/heldout/make_heavy_scenes.py OUT_DIR
#   VARIANTS="OUT_DIR/G1_heavy_mesh_lights.json OUT_DIR/G2_heavy_mesh_lens.json" bash bench/variants.sh DIR
import json, math, os, sys
OUT = sys.argv[1] if len(sys.argv) > 1 else 'target/heldout-heavy'
os.makedirs(f'{OUT}/meshes', exist_ok=True)


def blob(path, level, radius, center):
    t = (1 + 5 ** 0.5) / 2
    vs = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
          (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    vs = [tuple(c / math.sqrt(1 + t * t) for c in v) for v in vs]
    fs = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
          (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
          (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        cache = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = [(vs[a][i] + vs[b][i]) / 2 for i in range(3)]
                n = math.sqrt(sum(c * c for c in m))
                vs.append(tuple(c / n for c in m))
                cache[key] = len(vs) - 1
            return cache[key]
        fs = [g for a, b, c in fs for g in ((a, mid(a, b), mid(c, a)), (b, mid(b, c), mid(a, b)),
                                            (c, mid(c, a), mid(b, c)), (mid(a, b), mid(b, c), mid(c, a)))]
    def displaced(v):
        x, y, z = v
        r = radius * (1 + 0.08 * math.sin(7 * x + 2) * math.sin(6 * y) + 0.05 * math.sin(11 * z + 5 * x))
        return (center[0] + r * x, center[1] + r * y, center[2] + r * z)
    with open(path, 'w') as f:
        f.write(f'# bumpy blob, {len(fs)} triangles\n')
        for v in vs:
            f.write('v %.6f %.6f %.6f\n' % displaced(v))
        for a, b, c in fs:
            f.write(f'f {a + 1} {b + 1} {c + 1}\n')


blob(f'{OUT}/meshes/blob6.obj', 6, 0.8, (0.0, 0.85, 0.0))
def diffuse(c): return {"type": "diffuse", "albedo": c}
ground = {"type": "quad", "corner": [-12, 0, 12], "edge_u": [24, 0, 0], "edge_v": [0, 0, -24], "material": "ground"}
mesh = {"type": "mesh", "file": "meshes/blob6.obj", "normals": "flat", "material": "blob"}
def scene(name, description, position, look_at, vfov, aperture, focus, objects, lights):
    camera = {"position": position, "look_at": look_at, "up": [0, 1, 0], "vfov_deg": vfov, "aperture_radius": aperture}
    if focus:
        camera["focus_distance"] = math.dist(position, focus)
    return {"format": "peers-scene/1", "name": name, "description": description,
            "image": {"width": 320, "height": 240}, "camera": camera,
            "integrator": {"type": "direct", "max_depth": 8},
            "materials": {"ground": diffuse([0.65, 0.65, 0.65]), "blob": diffuse([0.8, 0.55, 0.35]),
                          "a": diffuse([0.3, 0.5, 0.85]), "b": diffuse([0.4, 0.8, 0.4])},
            "objects": objects, "lights": lights}
g1 = scene("G1_heavy_mesh_lights", "an 81,920-triangle bumpy blob on the ground under a small bright light and a large dim one, pinhole",
           [1.6, 2.4, 5.8], [0.0, 0.75, 0.0], 36.0, 0.0, None, [ground, mesh],
           [{"type": "sphere", "center": [-2.0, 2.6, 2.0], "radius": 0.15, "radiance": [300, 300, 300]},
            {"type": "sphere", "center": [3.2, 4.5, -2.8], "radius": 1.2, "radiance": [5, 5, 5]}])
g2 = scene("G2_heavy_mesh_lens", "the blob in focus through a lens of radius 0.2, two spheres blurred behind it, one light",
           [0.4, 1.3, 4.5], [0.0, 0.8, 0.0], 40.0, 0.2, [0.0, 0.85, 0.0],
           [ground, mesh, {"type": "sphere", "center": [-1.6, 0.5, -2.5], "radius": 0.5, "material": "a"},
            {"type": "sphere", "center": [1.5, 0.6, -3.5], "radius": 0.6, "material": "b"}],
           [{"type": "sphere", "center": [2.5, 4.0, 3.0], "radius": 0.7, "radiance": [25, 25, 25]}])
for d in (g1, g2):
    with open(f'{OUT}/{d["name"]}.json', 'w') as f:
        json.dump(d, f, indent=1)
