#!/usr/bin/env python3
"""A floor under N small sphere lights in the frame (default 400), as a Penumbra TOML scene on
stdout: the many-lights case of docs/benchmarks.md §2i.

    python3 bench/many_lights_scene.py [N] > stars.toml
"""
import random
import sys

n = int(sys.argv[1]) if len(sys.argv) > 1 else 400
random.seed(3)
print("""[render]
width = 640
height = 360
spp = 16
[camera]
position = [0, 1, 6]
look_at = [0, 1, 0]
vfov_deg = 50
[materials.white]
diffuse = [0.7, 0.7, 0.7]
[[objects]]
type = "plane"
point = [0, 0, 0]
normal = [0, 1, 0]
material = "white"
""")
for _ in range(n):
    x, y = random.uniform(-4, 4), random.uniform(0.5, 3.5)
    print(f'[[lights]]\ntype = "sphere"\ncenter = [{x:.3f}, {y:.3f}, -1.0]\nradius = 0.04\nradiance = [30, 30, 30]')
