#!/usr/bin/env python3
"""Writes the tiny model files the asset tests and examples use (standard library only):

* checker.png        4x4 sRGB checker (red / white), a diffuse texture
* sky.png            16x8 equirectangular sky with a bright patch, an environment map
* glow.png           2x2 emission texture
* crate.obj/.mtl     a textured cube, a glossy plinth and an emissive panel (OBJ + MTL)
* panel.obj          a bare 1x1 quad facing down (an emitter for integrator tests)
* missing_mtl.obj    names an MTL file that does not exist (an error test)
* missing_tex.obj/.mtl  an MTL whose map_Kd names a missing image (an error test)
* lamp.gltf/.bin and lamp.glb: a node tree (TRS parent, matrix child) of a cube mesh with
  normals and UVs, a floor, a glass sphere-ish octahedron, an emissive quad, a perspective
  camera and a KHR_lights_punctual point light; materials use base colour (factor and an
  embedded texture in the .glb), metallic/roughness, KHR_materials_specular, transmission +
  ior, and emissive strength.

Run from anywhere: python3 tests/data/models/make_models.py
"""
import json
import math
import os
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))


def png(width, height, rows):
    """An 8-bit RGB PNG from rows of (r, g, b) tuples."""
    raw = b"".join(b"\x00" + bytes(c for px in row for c in px) for row in rows)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


def write(name, data):
    with open(os.path.join(HERE, name), "wb" if isinstance(data, bytes) else "w") as f:
        f.write(data)


CHECKER = png(4, 4, [[(200, 30, 30) if (x + y) % 2 == 0 else (255, 255, 255) for x in range(4)] for y in range(4)])
GLOW = png(2, 2, [[(255, 200, 120), (255, 255, 255)], [(255, 255, 255), (255, 200, 120)]])

# A unit cube centred at the origin: 6 faces, 4 corners each, outward winding, UVs per face.
CUBE_FACES = [
    ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
]


def cube(half=0.5):
    pos, nrm, uv, idx = [], [], [], []
    for n, u, v in CUBE_FACES:
        base = len(pos)
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            pos.append(tuple(half * (n[i] + su * u[i] + sv * v[i]) for i in range(3)))
            nrm.append(n)
            uv.append(((su + 1) / 2, (1 - sv) / 2))
        idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return pos, nrm, uv, idx


def obj_files():
    pos, nrm, uv, idx = cube()
    lines = ["# A textured crate on a glossy plinth, lit by an emissive panel", "mtllib crate.mtl", "o crate"]
    lines += ["v %g %g %g" % (p[0], p[1] + 0.5, p[2]) for p in pos]
    lines += ["vt %g %g" % (t[0], 1 - t[1]) for t in uv]  # OBJ's v grows upwards
    lines += ["vn %g %g %g" % n for n in nrm]
    lines.append("usemtl crate")
    for i in range(0, len(idx), 3):
        a, b, c = (k + 1 for k in idx[i : i + 3])
        lines.append("f %d/%d/%d %d/%d/%d %d/%d/%d" % (a, a, a, b, b, b, c, c, c))
    lines += ["o plinth", "v -2 0 -2", "v 2 0 -2", "v 2 0 2", "v -2 0 2", "usemtl plinth", "f -4 -1 -2", "f -4 -2 -3"]
    lines += ["o panel", "v -0.6 2.2 -0.6", "v 0.6 2.2 -0.6", "v 0.6 2.2 0.6", "v -0.6 2.2 0.6", "usemtl panel"]
    lines += ["f -4 -3 -2", "f -4 -2 -1"]
    write("crate.obj", "\n".join(lines) + "\n")
    write(
        "crate.mtl",
        "\n".join(
            [
                "newmtl crate",
                "Kd 1 1 1",
                "map_Kd checker.png",
                "illum 1",
                "",
                "newmtl plinth",
                "Kd 0.5 0.5 0.55",
                "Ks 0.3 0.3 0.3",
                "Ns 200",
                "illum 2",
                "",
                "newmtl panel",
                "Kd 0 0 0",
                "Ke 6 6 6",
                "map_Ke glow.png",
                "",
            ]
        ),
    )
    # A 1x1 panel facing down at y = 1 (a light in the integrator tests).
    write("panel.obj", "v -0.5 1 -0.5\nv 0.5 1 -0.5\nv 0.5 1 0.5\nv -0.5 1 0.5\nf 1 2 3\nf 1 3 4\n")
    write("missing_mtl.obj", "mtllib nowhere.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    write("missing_tex.obj", "mtllib missing_tex.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    write("missing_tex.mtl", "newmtl a\nKd 1 1 1\n\nmap_Kd no_such_image.png\n")


def quat_y(deg):
    h = math.radians(deg) / 2
    return [0.0, math.sin(h), 0.0, math.cos(h)]


def gltf_files():
    """lamp.gltf + lamp.bin (external texture) and lamp.glb (texture embedded)."""
    buf = bytearray()
    views, accessors = [], []

    def add(data, fmt, count, kind, comp, target=None, minmax=None):
        while len(buf) % 4:
            buf.append(0)
        off = len(buf)
        buf.extend(struct.pack("<" + fmt * count, *data) if fmt else data)
        view = {"buffer": 0, "byteOffset": off, "byteLength": len(buf) - off}
        if target:
            view["target"] = target
        views.append(view)
        if kind is None:
            return len(views) - 1
        acc = {"bufferView": len(views) - 1, "componentType": comp, "count": count // {"VEC3": 3, "VEC2": 2, "SCALAR": 1}[kind], "type": kind}
        if minmax:
            acc["min"], acc["max"] = minmax
        accessors.append(acc)
        return len(accessors) - 1

    def mesh_data(pos, nrm, uv, idx):
        flat = [c for p in pos for c in p]
        mins = [min(p[i] for p in pos) for i in range(3)]
        maxs = [max(p[i] for p in pos) for i in range(3)]
        a_pos = add(flat, "f", len(flat), "VEC3", 5126, 34962, (mins, maxs))
        attrs = {"POSITION": a_pos}
        if nrm:
            f = [c for n in nrm for c in n]
            attrs["NORMAL"] = add(f, "f", len(f), "VEC3", 5126, 34962)
        if uv:
            f = [c for t in uv for c in t]
            attrs["TEXCOORD_0"] = add(f, "f", len(f), "VEC2", 5126, 34962)
        a_idx = add(idx, "H", len(idx), "SCALAR", 5123, 34963)
        return attrs, a_idx

    cube_attrs, cube_idx = mesh_data(*cube())
    floor = ([(-3, 0, -3), (3, 0, -3), (3, 0, 3), (-3, 0, 3)], None, None, [0, 2, 1, 0, 3, 2])
    floor_attrs, floor_idx = mesh_data(*floor)
    octa_pos = [(0.4, 0, 0), (-0.4, 0, 0), (0, 0.4, 0), (0, -0.4, 0), (0, 0, 0.4), (0, 0, -0.4)]
    octa_idx = [0, 2, 4, 4, 2, 1, 1, 2, 5, 5, 2, 0, 4, 3, 0, 1, 3, 4, 5, 3, 1, 0, 3, 5]
    octa_attrs, octa_idx_acc = mesh_data(octa_pos, None, None, octa_idx)
    panel = ([(-0.5, 0, -0.5), (0.5, 0, -0.5), (0.5, 0, 0.5), (-0.5, 0, 0.5)], None, None, [0, 1, 2, 0, 2, 3])
    panel_attrs, panel_idx = mesh_data(*panel)
    image_view = add(CHECKER, None, 0, None, None)
    materials = [
        {"name": "crate", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "baseColorTexture": {"index": 0}, "metallicFactor": 0, "roughnessFactor": 0.6}},
        {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.6, 0.65, 1], "metallicFactor": 0, "roughnessFactor": 1}, "extensions": {"KHR_materials_specular": {"specularFactor": 0}}},
        {"name": "glass", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0, "roughnessFactor": 0}, "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1}, "KHR_materials_ior": {"ior": 1.5}}},
        {"name": "gold", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 0.78, 0.34, 1], "metallicFactor": 1, "roughnessFactor": 0.3}},
        {"name": "panel", "emissiveFactor": [1, 0.9, 0.8], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}},
    ]
    meshes = [
        {"name": "cube", "primitives": [{"attributes": cube_attrs, "indices": cube_idx, "material": 0}]},
        {"name": "floor", "primitives": [{"attributes": floor_attrs, "indices": floor_idx, "material": 1}]},
        {"name": "gem", "primitives": [{"attributes": octa_attrs, "indices": octa_idx_acc, "material": 2}]},
        {"name": "gold_cube", "primitives": [{"attributes": cube_attrs, "indices": cube_idx, "material": 3}]},
        {"name": "panel", "primitives": [{"attributes": panel_attrs, "indices": panel_idx, "material": 4}]},
    ]
    # The camera looks from +z, a little above, down at the origin (rotation about x).
    tilt = math.radians(-15) / 2
    nodes = [
        {"name": "group", "translation": [0, 0.5, 0], "rotation": quat_y(30), "children": [1, 2]},
        {"name": "crate", "mesh": 0},
        # A matrix node: translate (1.2, -0.2, 0) and scale 0.6.
        {"name": "gold", "mesh": 3, "matrix": [0.6, 0, 0, 0, 0, 0.6, 0, 0, 0, 0, 0.6, 0, 1.2, -0.2, 0, 1]},
        {"name": "floor", "mesh": 1},
        {"name": "gem", "mesh": 2, "translation": [-1.2, 0.4, 0.6]},
        {"name": "panel", "mesh": 4, "translation": [0, 2.5, 0], "rotation": [1, 0, 0, 0]},
        {"name": "Camera", "camera": 0, "translation": [0, 1.6, 5.5], "rotation": [math.sin(tilt), 0, 0, math.cos(tilt)]},
        {"name": "Lamp", "extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [2, 3, 2]},
        # A second camera straight above, looking down (-90° about x).
        {"name": "Top", "camera": 1, "translation": [0, 8, 0], "rotation": [-math.sqrt(0.5), 0, 0, math.sqrt(0.5)]},
    ]
    doc = {
        "asset": {"version": "2.0", "generator": "penumbra tests/data/models/make_models.py"},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_specular", "KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_emissive_strength"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"name": "Lamp", "type": "point", "color": [1, 1, 1], "intensity": 683 * 40 / (4 * math.pi)}]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 3, 4, 5, 6, 7, 8]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "cameras": [
            {"name": "Camera", "type": "perspective", "perspective": {"yfov": math.radians(35), "znear": 0.1, "aspectRatio": 16 / 9}},
            {"name": "Top", "type": "perspective", "perspective": {"yfov": math.radians(50), "znear": 0.1}},
        ],
        "samplers": [{"magFilter": 9728, "wrapS": 10497, "wrapT": 33071}],
        "textures": [{"sampler": 0, "source": 0}],
        "accessors": accessors,
        "bufferViews": views,
    }
    while len(buf) % 4:
        buf.append(0)
    # .glb: the image inside the binary chunk.
    glb_doc = dict(doc, images=[{"bufferView": image_view, "mimeType": "image/png"}], buffers=[{"byteLength": len(buf)}])
    js = json.dumps(glb_doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(buf), 0x004E4942) + bytes(buf)
    write("lamp.glb", struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    # .gltf + .bin: the image as a file beside it.
    gltf_doc = dict(doc, images=[{"uri": "checker.png"}], buffers=[{"byteLength": len(buf), "uri": "lamp.bin"}])
    write("lamp.gltf", json.dumps(gltf_doc, indent=1))
    write("lamp.bin", bytes(buf))


# A 16x8 latitude-longitude sky: blue above, a bright patch (the "sun"), grey ground below.
SKY = png(16, 8, [[(255, 250, 230) if (x, y) in ((5, 2), (6, 2)) else ((90, 140, 220) if y < 4 else (60, 55, 50)) for x in range(16)] for y in range(8)])
write("sky.png", SKY)
write("checker.png", CHECKER)
write("glow.png", GLOW)
obj_files()
gltf_files()
