#!/usr/bin/env bash
# Issue 12: Penumbra's path tracer against Blender's Cycles on a scene Blender authored and
# exported to glTF (diffuse surfaces, an emissive quad, an environment map the TOML scene adds).
#
#   bench/cycles.sh [OUT_DIR]          (default target/cycles-env)
#
# Environment: BPY_PYTHON (default ~/.venvs/bpy/bin/python, bpy 4.5 from PyPI), CYCLES_SPP
# (per seed, default 2048), PENUMBRA_SPP (per seed, default 8192), SEEDS (two, default "1 2"),
# WIDTH, HEIGHT (default 320 x 240).
#
# Writes OUT/env.exr, OUT/env_room.glb, OUT/env_room.toml (bench/cycles/env_scene.py),
# OUT/cycles_seedS.exr, OUT/penumbra_seedS.exr, and OUT/compare.json: the noise-corrected
# relative RMSE with each side's variance from its two seeds (bench/cycles/compare.py).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-target/cycles-env}
BPY_PYTHON=${BPY_PYTHON:-$HOME/.venvs/bpy/bin/python}
CYCLES_SPP=${CYCLES_SPP:-2048}
PENUMBRA_SPP=${PENUMBRA_SPP:-8192}
read -r S1 S2 <<<"${SEEDS:-1 2}"
WIDTH=${WIDTH:-320}
HEIGHT=${HEIGHT:-240}
mkdir -p "$OUT"
cargo build --release -q -p penumbra
echo "== machine"; lscpu | grep -E "Model name|^CPU\(s\)" || true
echo "== load before: $(cut -d' ' -f1-3 /proc/loadavg)"
time "$BPY_PYTHON" bench/cycles/env_scene.py "$OUT" --spp "$CYCLES_SPP" --seeds "$S1,$S2" \
  --width "$WIDTH" --height "$HEIGHT" | grep -E "^Saved|^Time" || true
for s in "$S1" "$S2"; do
  ./target/release/penumbra render "$OUT/env_room.toml" --spp "$PENUMBRA_SPP" --seed "$s" \
    --exr "$OUT/penumbra_seed$s.exr" --out "$OUT/penumbra_seed$s.png"
done
echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
"$BPY_PYTHON" bench/cycles/compare.py --a "$OUT/penumbra_seed$S1.exr" "$OUT/penumbra_seed$S2.exr" \
  --b "$OUT/cycles_seed$S1.exr" "$OUT/cycles_seed$S2.exr" --json "$OUT/compare.json" | grep -v "^Read\|^Info"
