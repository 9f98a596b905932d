#!/usr/bin/env bash
# CI smoke test of `penumbra bench` (issue 4): one scene at a tiny size, checking only that the
# bench runs and writes its files. The numbers live in docs/benchmarks.md, never in a test.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=target/ci/bench
rm -rf "$OUT"; mkdir -p "$OUT"
./target/release/penumbra bench assets/scene1.toml --out "$OUT" --width 32 --height 18 \
  --ladder 1,4 --ref-spp 16 --effect-spp 1 --cache "$OUT/cache" > "$OUT.log" 2>&1 || { cat "$OUT.log"; exit 1; }
for f in convergence.csv convergence.png slopes.csv effects.csv sampler_cost.csv summary.md; do
  test -s "$OUT/$f" || { echo "bench smoke: $OUT/$f missing or empty"; cat "$OUT.log"; exit 1; }
done
# 4 samplers x 2 rungs + header
test "$(wc -l < "$OUT/convergence.csv")" -eq 9 || { echo "bench smoke: unexpected convergence.csv"; cat "$OUT/convergence.csv"; exit 1; }
./target/release/penumbra render assets/scene1.toml --width 32 --height 18 --noise 0.2 --spp 64 \
  --exr "$OUT/noise.exr" --quiet > /dev/null
test -s "$OUT/noise.exr"
echo "bench smoke: ok"
