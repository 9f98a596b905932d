#!/usr/bin/env bash
# Variants of the public peer scenes (bench/variants/*.json, written by hand from P1-P4, and
# new scenes of the same kinds), rendered by Penumbra (uniform and adaptive) and Mitsuba 3 side
# by side in one run, to see whether the peers ratios carry over to scenes the kit does not
# have: wide aperture (V1), a small light (V2), two lights (V3), a sphere light cut by the frame
# (V4), a bright emitter behind a silhouette (V5), a glass caustic with the path tracer (V6), a
# 5120-triangle mesh with two lights in the frame (V7), a small light far behind the focal
# plane blurred into a disc by a wide lens (V8), two glass spheres' caustics of one small light
# with the path tracer (V9), thirteen lights of which none dominates (V10), a caustic through a
# 5120-triangle glass mesh with the path tracer (V11), a glass cube (12 triangles) whose flat
# faces shift the light instead of focusing it, with the path tracer (V12), two small bright
# lights far out of focus behind a wide lens (V13), a mirror's caustic with the path tracer and
# its light cut by the frame (V14), a bright light half hidden by a sphere given as a light of
# radiance 0 (V15), a small bright light half hidden by the 5120-triangle mesh (V16), a light
# rising behind the ground quad's far edge (V17), lights behind a sphere and a wall that reach back
# beyond them (V18), V4's light in the frame through a lens, in focus (V19), and V1's wide lens
# with a light in the upper frame behind the focal plane (V20), V5 through a lens (V21).
#
# There is no Mitsuba reference for them: the reference is Penumbra's own render in two halves
# with other seeds (cached in OUT/refs), each adaptive to REF_NOISE (REF_NOISE_PATH for
# path-traced variants; at most REF_SPP per pixel): a uniform reference of a scene with a light
# in the frame keeps more error at its edges than the adaptive renders it must judge. Their mean
# is the reference, and (A - B)^2 / 4 per pixel estimates the variance of its mean, so every
# error below is noise-corrected as the kit's are.
#
# t@1% = time * (rel_rmse_c / 0.01)^2, the kit's extrapolation (MSE ~ 1/time). "adaptive" is
# `penumbra render --noise ADAPTIVE_NOISE` (ADAPTIVE_NOISE_PATH for path-traced variants).
#
#   bench/variants.sh [OUT_DIR]        (default target/variants; PEERS, PEERS_PYTHON as bench/peers.sh)
#   environment: SPP (default 256), VARIANTS (names in bench/variants, or paths of other
#                peers-scene/1 JSON files; default: all of bench/variants), ADAPTIVE_NOISE (default 0.004),
#                ADAPTIVE_NOISE_PATH (default 0.04), REF_NOISE (default 0.0006),
#                REF_NOISE_PATH (default 0.02), REF_SPP (default 65536)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-target/variants}
if [ -z "${PEERS:-}" ]; then
  if [ -d ../shared/peers ]; then PEERS=../shared/peers; else PEERS=/work/shared/peers; fi
fi
PEERS_PYTHON=${PEERS_PYTHON:-$HOME/.venvs/peers/bin/python}
SPP=${SPP:-256}
REF_SPP=${REF_SPP:-65536}
REF_NOISE=${REF_NOISE:-0.0006}
REF_NOISE_PATH=${REF_NOISE_PATH:-0.02}
ADAPTIVE_NOISE=${ADAPTIVE_NOISE:-0.004}
ADAPTIVE_NOISE_PATH=${ADAPTIVE_NOISE_PATH:-0.04}
VARIANTS=${VARIANTS:-$(ls bench/variants/*.json | xargs -n1 basename | sed 's/\.json$//' | tr '\n' ' ')}
mkdir -p "$OUT/refs"
cargo build --release -q
pen=./target/release/penumbra
secs() { grep rendered | sed -E 's/.* in ([0-9.]+) s.*/\1/'; }
echo "== load before: $(cut -d' ' -f1-3 /proc/loadavg)"
{
  printf '| scene | Penumbra t@1%% [s] | adaptive t@1%% [s] | Mitsuba ldsampler t@1%% [s] | ratio P/M | ratio adaptive/M |'
  printf ' rel_rmse_c P / adaptive / M | adaptive mean spp |\n|---|---|---|---|---|---|---|---|\n'
} > "$OUT/variants.md"
for v in $VARIANTS; do
  if [ -f "$v" ]; then f=$v v=$(basename "$v" .json); else f=bench/variants/$v.json; fi
  ref="$OUT/refs/${v}_ref.exr"
  noise=$ADAPTIVE_NOISE ref_noise=$REF_NOISE
  if grep -q '"path"' "$f"; then noise=$ADAPTIVE_NOISE_PATH ref_noise=$REF_NOISE_PATH; fi
  if [ ! -f "$ref" ]; then
    $pen render "$f" --noise "$ref_noise" --spp "$REF_SPP" --seed 12345 --exr "$OUT/refs/${v}_a.exr" --quiet
    $pen render "$f" --noise "$ref_noise" --spp "$REF_SPP" --seed 54321 --exr "$OUT/refs/${v}_b.exr" --quiet
    "$PEERS_PYTHON" - "$OUT/refs" "$v" "$PEERS/tools" <<'PY'
import sys
d, v, tools = sys.argv[1:]
sys.path.insert(0, tools)
import metrics
a, b = metrics.read_exr(f"{d}/{v}_a.exr"), metrics.read_exr(f"{d}/{v}_b.exr")
metrics.write_exr(f"{d}/{v}_ref_var.exr", ((a - b) ** 2 / 4).astype("float32"))
metrics.write_exr(f"{d}/{v}_ref.exr", ((a + b) / 2).astype("float32"))
PY
  fi
  tp=$($pen render "$f" --spp "$SPP" --exr "$OUT/pen_$v.exr" 2>&1 | secs)
  adaptive_log=$($pen render "$f" --noise "$noise" --exr "$OUT/ada_$v.exr" 2>&1)
  ta=$(echo "$adaptive_log" | secs)
  sa=$(echo "$adaptive_log" | grep -oE '[0-9.]+ spp on average' | grep -oE '^[0-9.]+' || echo "?")
  "$PEERS_PYTHON" "$PEERS/tools/render_mitsuba.py" "$f" --spp "$SPP" --warm --sampler ldsampler \
    --out "$OUT/mi_$v.exr" --json "$OUT/mi_$v.json" > /dev/null
  tm=$("$PEERS_PYTHON" -c "import json,sys; print(json.load(open(sys.argv[1]))['render_s'])" "$OUT/mi_$v.json")
  "$PEERS_PYTHON" - "$OUT" "$v" "$ref" "$tp" "$ta" "$tm" "$PEERS/tools" "$sa" >> "$OUT/variants.md" <<'PY'
import sys
out, v, ref, tp, ta, tm, tools, sa = sys.argv[1:]
sys.path.insert(0, tools)
import metrics
r = metrics.read_exr(ref)
rv = metrics.read_exr(ref.replace("_ref.exr", "_ref_var.exr"))
e = {k: metrics.compare(metrics.read_exr(f"{out}/{k}_{v}.exr"), r, ref_var=rv, with_flip=False) for k in ("pen", "ada", "mi")}
t = lambda k, s: float(s) * (e[k]["rel_rmse_c"] / 0.01) ** 2
tp, ta, tm = t("pen", tp), t("ada", ta), t("mi", tm)
errs = " / ".join(f"{e[k]['rel_rmse_c']:.5f}" for k in ("pen", "ada", "mi"))
print(f"| {v} | {tp:.3g} | {ta:.3g} | {tm:.3g} | {tp / tm:.2f} | {ta / tm:.2f} | {errs} | {sa} |")
PY
done
echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
cat "$OUT/variants.md"
