"""Noise-corrected agreement of two renderers, each given as renders of two seeds.

    ~/.venvs/bpy/bin/python bench/cycles/compare.py --a P1.exr P2.exr --b C1.exr C2.exr [--json OUT]

With P = (P1 + P2)/2 and C = (C1 + C2)/2 per pixel and channel, the variance of each mean is
estimated from its halves, var_P = (P1 - P2)^2 / 4, and

    nc_rel_rmse = sqrt(max(0, mean((P - C)^2) - mean(var_P) - mean(var_C))) / mean(C),

the part of the difference that noise does not explain, relative to the image's mean. The
cross term mean((P1 - C1)(P2 - C2)), whose expectation is the squared bias with no noise
at all, is printed beside it, and the standard error of both from 16 x 16 pixel blocks.
EXR files are read through bpy, so this runs in the same Python as the Cycles renders.
"""
import json
import sys

import bpy
import numpy as np

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]


def files(flag):
    i = argv.index(flag)
    return argv[i + 1], argv[i + 2]


def load(path):
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Non-Color"  # the file's numbers, untouched
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    return px.reshape(h, w, 4)[::-1, :, :3].astype(np.float64)


p1, p2 = (load(f) for f in files("--a"))
c1, c2 = (load(f) for f in files("--b"))
P, C = (p1 + p2) / 2, (c1 + c2) / 2
var_p, var_c = (p1 - p2) ** 2 / 4, (c1 - c2) ** 2 / 4
mean_c = C.mean()
per_px = (P - C) ** 2 - var_p - var_c
cross = (p1 - c1) * (p2 - c2)
h, w, _ = P.shape
bh, bw = h // 16, w // 16


def block_se(x):
    # Standard error of the image mean of x from the spread of 16 x 16 pixel block means.
    b = x[:bh * 16, :bw * 16].reshape(bh, 16, bw, 16, 3).mean(axis=(1, 3, 4)).ravel()
    return b.std(ddof=1) / np.sqrt(b.size)


res = {
    "mean_a": P.mean(axis=(0, 1)).tolist(),
    "mean_b": C.mean(axis=(0, 1)).tolist(),
    "mean_ratio_a_over_b": float(P.mean() / mean_c),
    "raw_rel_rmse": float(np.sqrt(((P - C) ** 2).mean()) / mean_c),
    "noise_rel_rmse_a": float(np.sqrt(var_p.mean()) / mean_c),
    "noise_rel_rmse_b": float(np.sqrt(var_c.mean()) / mean_c),
    "nc_rel_rmse": float(np.sqrt(max(0.0, per_px.mean())) / mean_c),
    "nc_rel_mse": float(per_px.mean() / mean_c**2),
    "nc_rel_mse_se": float(block_se(per_px) / mean_c**2),
    "cross_rel_mse": float(cross.mean() / mean_c**2),
    "cross_rel_mse_se": float(block_se(cross) / mean_c**2),
}
for k, v in res.items():
    print(f"{k}: {v}")
if "--json" in argv:
    with open(argv[argv.index("--json") + 1], "w") as f:
        json.dump(res, f, indent=1)
