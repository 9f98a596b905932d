#!/usr/bin/env bash
# Issue 7: Penumbra and Mitsuba 3 side by side, in one run, on the public peer scenes.
#
#   bench/peers.sh [OUT_DIR]          (default target/peers)
#
# Environment: PEERS (kit folder, default ../shared/peers beside the repo, else /work/shared/peers),
# PEERS_PYTHON (default ~/.venvs/peers/bin/python: mitsuba 3.9.1, openexr, numpy, see the kit's
# README), SCENES (default "P1_shadows P2_focus P3_icosphere P4_glass"), SPP (Penumbra ladder, default
# 16,64,256), MI_SPP (Mitsuba ladder, default "64 256"), SAMPLER (Penumbra, default sobol),
# NOISE / NOISE_PATH (comma-separated targets of Penumbra's adaptive renders, `render --noise X`,
# for the direct-lit and the path-traced scenes; default 0.001 / 0.04, near the error of the
# 256-spp rows so that both extrapolate to 1 % from the same regime; empty: no adaptive rows;
# peers.md reports the last target of each list).
#
# Writes OUT/penumbra_peers.json (Penumbra rows), OUT/mitsuba.json (Mitsuba rows from the kit's
# ladder.py, llvm_ad_rgb with ldsampler and independent), and OUT/peers.md: time to 1 % / 5 %
# relative RMSE (noise-corrected, extrapolated from the highest spp as the kit does) and the
# ratio Penumbra / Mitsuba for each scene.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-target/peers}
if [ -z "${PEERS:-}" ]; then
  if [ -d ../shared/peers ]; then PEERS=../shared/peers; else PEERS=/work/shared/peers; fi
fi
PEERS_PYTHON=${PEERS_PYTHON:-$HOME/.venvs/peers/bin/python}
SCENES=${SCENES:-"P1_shadows P2_focus P3_icosphere P4_glass"}
SPP=${SPP:-16,64,256}
MI_SPP=${MI_SPP:-"64 256"}
SAMPLER=${SAMPLER:-sobol}
NOISE=${NOISE-0.001}
NOISE_PATH=${NOISE_PATH-0.04}
mkdir -p "$OUT"
export PEERS_PYTHON

echo "== machine"; lscpu | grep -E "Model name|^CPU\(s\)" || true
echo "== load before: $(cut -d' ' -f1-3 /proc/loadavg)"
cargo build --release -q
./target/release/penumbra bench --peers "$PEERS" --peers-scenes "${SCENES// /,}" --peers-spp "$SPP" \
  --sampler "$SAMPLER" ${NOISE:+--peers-noise "$NOISE"} ${NOISE_PATH:+--peers-noise-path "$NOISE_PATH"} --out "$OUT"
echo "== load between: $(cut -d' ' -f1-3 /proc/loadavg)"
# shellcheck disable=SC2086
"$PEERS_PYTHON" "$PEERS/tools/ladder.py" --scenes $SCENES --spp $MI_SPP \
  --configs llvm_ad_rgb:ldsampler llvm_ad_rgb:independent \
  --out "$OUT/mitsuba.json" --results-md "$OUT/mitsuba.md"
echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$OUT" <<'EOF'
import json, sys, os
out = sys.argv[1]
pen = json.load(open(os.path.join(out, "penumbra_peers.json")))["rows"]
mi = json.load(open(os.path.join(out, "mitsuba.json")))["rows"]
def top(rows, scene, config):
    rr = [r for r in rows if r["scene"] == scene and r["config"] == config and "error" not in r]
    return max(rr, key=lambda r: r["spp"]) if rr else None
def adaptive(scene):
    rr = [r for r in pen if r["scene"] == scene and ":adaptive:" in r["config"]]
    return rr[-1] if rr else None
def f(x):
    return "n/a" if x is None else (f"{x:.0f}" if x >= 100 else f"{x:.3g}")
scenes = sorted({r["scene"] for r in pen})
pcfg = pen[0]["config"]
L = ["| scene | Penumbra (%s) t@1%% / t@5%% [s] | Mitsuba ldsampler t@1%% / t@5%% [s] | Mitsuba independent t@1%% [s] | ratio P/M(ld) @1%% | ratio P/M(ld) @5%% | Penumbra M samples/s, M rays/s | Mitsuba(ld) M samples/s | rel_rmse_c P / M(ld) at top spp | Penumbra adaptive t@1%% [s] (target, mean spp) | ratio adaptive/M(ld) @1%% |" % pcfg,
     "|---|---|---|---|---|---|---|---|---|---|---|"]
for s in scenes:
    p = top(pen, s, pcfg); m = top(mi, s, "llvm_ad_rgb:ldsampler"); mi_ind = top(mi, s, "llvm_ad_rgb:independent")
    r1 = p["t_to_1pct"] / m["t_to_1pct"] if m and m["t_to_1pct"] else None
    r5 = p["t_to_5pct"] / m["t_to_5pct"] if m and m["t_to_5pct"] else None
    pixels = p["samples_per_s"] * p["render_s"] / p["spp"]  # same image size for both
    msps = m["spp"] * pixels / m["render_s"] / 1e6 if m else None
    L.append(f"| {s} | {f(p['t_to_1pct'])} / {f(p['t_to_5pct'])} | {f(m and m['t_to_1pct'])} / {f(m and m['t_to_5pct'])} | "
             f"{f(mi_ind and mi_ind['t_to_1pct'])} | {f(r1)} | {f(r5)} | {p['samples_per_s']/1e6:.2f}, {p['rays_per_s']/1e6:.2f} | "
             f"{f(msps)} | {p['rel_rmse_c']:.4f} ({p['spp']:.0f} spp) / {m['rel_rmse_c'] if m else float('nan'):.4f} ({m['spp'] if m else 0} spp) | "
             + (f"{f(a['t_to_1pct'])} ({a['config'].rsplit(':', 1)[1]}, {a['spp']:.1f}) | {f(a['t_to_1pct'] / m['t_to_1pct'] if m and m['t_to_1pct'] else None)} |"
                if (a := adaptive(s)) else "n/a | n/a |"))
txt = "\n".join(L) + "\n"
open(os.path.join(out, "peers.md"), "w").write(txt)
print(txt)
EOF
echo "wrote $OUT/peers.md"
