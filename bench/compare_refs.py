#!/usr/bin/env python3
"""Do two references of the same scenes agree? For each NAME, OLD/refs/NAME_ref.exr and
NEW/refs/NAME_ref.exr (each with its _ref_var.exr, the variance of its mean, as
bench/variants.sh caches them): the noise-corrected relative RMSE between them
(sqrt(max(MSE - mean(var_a + var_b), 0)) / mean), the image mean ratio, and z-scores of
16x16 block sums (rough where the variances come from two halves: one degree of freedom a pixel).

    $PEERS_PYTHON bench/compare_refs.py OLD_DIR NEW_DIR NAME...   (PEERS: the kit, as bench/peers.sh)
"""
import sys
from pathlib import Path

import numpy as np

import os  # noqa: E402

PEERS = os.environ.get("PEERS", str(Path(__file__).resolve().parent.parent.parent / "shared/peers"))
sys.path.insert(0, str(Path(PEERS) / "tools"))
import metrics  # noqa: E402


def compare(old: Path, new: Path, name: str) -> str:
    a, va = (metrics.read_exr(str(new / "refs" / f"{name}{s}.exr")) for s in ("_ref", "_ref_var"))
    b, vb = (metrics.read_exr(str(old / "refs" / f"{name}{s}.exr")) for s in ("_ref", "_ref_var"))
    mse, noise = ((a - b) ** 2).mean(), (va + vb).mean()
    rc = np.sqrt(max(mse - noise, 0.0)) / b.mean()
    z = []
    for y in range(0, a.shape[0] - 15, 16):
        for x in range(0, a.shape[1] - 15, 16):
            d = (a[y:y + 16, x:x + 16] - b[y:y + 16, x:x + 16]).sum()
            v = (va[y:y + 16, x:x + 16] + vb[y:y + 16, x:x + 16]).sum()
            if v > 0:
                z.append(d / np.sqrt(v))
    z = np.array(z)
    return (f"{name}: rel_rmse_c between {rc:.5f} (raw {np.sqrt(mse) / b.mean():.5f}, noise "
            f"{np.sqrt(noise) / b.mean():.5f}); mean ratio {a.mean() / b.mean():.5f}; block z rms "
            f"{np.sqrt((z ** 2).mean()):.2f} max {abs(z).max():.2f} over {len(z)} blocks")


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    old, new = Path(sys.argv[1]), Path(sys.argv[2])
    for n in sys.argv[3:]:
        print(compare(old, new, n))
