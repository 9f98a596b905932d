#!/usr/bin/env bash
# Variants of the public peer scenes (bench/variants/*.json, written by hand from P1/P2), rendered
# by Penumbra and Mitsuba 3 side by side, to see whether the peers ratios carry over to scenes
# the kit does not have. There is no Mitsuba reference for them: the reference is Penumbra's own
# 8192-spp render with another seed (cached in OUT/refs; unbiased, and it agrees with the kit's
# references on P1-P3), so both sides are measured against the same image, without noise
# correction.
#
#   bench/variants.sh [OUT_DIR]        (default target/variants; PEERS, PEERS_PYTHON as bench/peers.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-target/variants}
if [ -z "${PEERS:-}" ]; then
  if [ -d ../shared/peers ]; then PEERS=../shared/peers; else PEERS=/work/shared/peers; fi
fi
PEERS_PYTHON=${PEERS_PYTHON:-$HOME/.venvs/peers/bin/python}
SPP=${SPP:-256}
mkdir -p "$OUT/refs"
cargo build --release -q
echo "== load before: $(cut -d' ' -f1-3 /proc/loadavg)"
printf '| scene | Penumbra t@1%% [s] | Mitsuba ldsampler t@1%% [s] | ratio | rel_rmse at %s spp P / M |\n|---|---|---|---|---|\n' "$SPP" > "$OUT/variants.md"
for f in bench/variants/*.json; do
  v=$(basename "$f" .json)
  ref="$OUT/refs/${v}_ref.exr"
  [ -f "$ref" ] || ./target/release/penumbra render "$f" --spp 8192 --seed 12345 --exr "$ref" --quiet
  tp=$(./target/release/penumbra render "$f" --spp "$SPP" --exr "$OUT/pen_$v.exr" 2>&1 | grep rendered | sed -E 's/.* in ([0-9.]+) s.*/\1/')
  "$PEERS_PYTHON" "$PEERS/tools/render_mitsuba.py" "$f" --spp "$SPP" --warm --sampler ldsampler \
    --out "$OUT/mi_$v.exr" --json "$OUT/mi_$v.json" > /dev/null
  tm=$("$PEERS_PYTHON" -c "import json,sys; print(json.load(open(sys.argv[1]))['render_s'])" "$OUT/mi_$v.json")
  "$PEERS_PYTHON" - "$OUT" "$v" "$ref" "$tp" "$tm" "$PEERS/tools" "$SPP" >> "$OUT/variants.md" <<'PY'
import sys
out, v, ref, tp, tm, tools, spp = sys.argv[1:]
sys.path.insert(0, tools)
import metrics
r = metrics.read_exr(ref)
p = metrics.compare(metrics.read_exr(f"{out}/pen_{v}.exr"), r, with_flip=False)
m = metrics.compare(metrics.read_exr(f"{out}/mi_{v}.exr"), r, with_flip=False)
t = lambda e, s: float(s) * (e["rmse"] / (0.01 * e["mean_ref"])) ** 2
tp, tm = t(p, tp), t(m, tm)
print(f"| {v} | {tp:.3g} | {tm:.3g} | {tp / tm:.2f} | {p['rel_rmse']:.5f} / {m['rel_rmse']:.5f} |")
PY
done
echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
cat "$OUT/variants.md"
