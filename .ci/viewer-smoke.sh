#!/usr/bin/env bash
# Smoke test of the real viewer window under Xvfb: launches target/release/penumbra (the README
# command's binary, default scene), takes two screenshots a few seconds apart and checks that
# they show a rendered scene (not flat), that they differ (refinement and a scripted slider
# change), and that the process is still alive; then screenshots the error view, an A/B split
# and an equal-time comparison (PENUMBRA_SHOW), with the convergence panel beside the first two.
# Exits non-zero on failure.
#
# Installs nothing. It needs these Debian packages (installed by .ci/run):
#   xvfb libxcursor1 libxi6 libxrandr2 libxkbcommon-x11-0 mesa-vulkan-drivers libegl1 libegl-mesa0 imagemagick
# (plus coreutils, grep, awk and renice from the base system). Recommended as well:
#   libgl1 libglx-mesa0 libgl1-mesa-dri
# which give the window OpenGL (glow) on llvmpipe, 5-8x the UI frame rate of wgpu on lavapipe;
# without them the viewer falls back to wgpu by itself and the test still passes.
#
# Environment: PENUMBRA_BIN (default target/release/penumbra), SMOKE_DISPLAY (default :97),
# SMOKE_SECONDS (delay before the first screenshot, default 5).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${PENUMBRA_BIN:-target/release/penumbra}
DISP=${SMOKE_DISPLAY:-:97}
FIRST=${SMOKE_SECONDS:-5}
OUT=target/ci/viewer-smoke
mkdir -p "$OUT"
rm -f "$OUT"/*.png "$OUT"/*.log

fail() { echo "viewer smoke: FAIL: $*" >&2; [ -f "$OUT/viewer.log" ] && tail -20 "$OUT/viewer.log" >&2; exit 1; }
for tool in Xvfb import identify compare; do
  command -v "$tool" >/dev/null || fail "$tool not found (see the package list at the top of $0)"
done
[ -x "$BIN" ] || fail "$BIN not built (cargo build --release)"

Xvfb "$DISP" -screen 0 1280x800x24 -nolisten tcp >"$OUT/xvfb.log" 2>&1 &
XVFB=$!
APP=
cleanup() {
  [ -n "$APP" ] && kill "$APP" 2>/dev/null || true
  kill "$XVFB" 2>/dev/null || true
}
trap cleanup EXIT
sock="/tmp/.X11-unix/X${DISP#:}"
for _ in $(seq 100); do [ -S "$sock" ] && break; sleep 0.1; done
[ -S "$sock" ] || fail "Xvfb did not start on $DISP"

export DISPLAY="$DISP"
unset WAYLAND_DISPLAY
XDG_RUNTIME_DIR=$(mktemp -d)
chmod 700 "$XDG_RUNTIME_DIR"
export XDG_RUNTIME_DIR
# PENUMBRA_STATS logs the UI frame rate and the restart -> first image latency;
# PENUMBRA_AUTO_EDIT_MS changes the aperture every 3 s like a slider drag would.
PENUMBRA_STATS=1 PENUMBRA_AUTO_EDIT_MS=3000 "$BIN" >"$OUT/viewer.log" 2>&1 &
APP=$!

sleep "$FIRST"
kill -0 "$APP" 2>/dev/null || fail "the viewer exited early"
import -window root "$OUT/shot1.png"
sleep 4
kill -0 "$APP" 2>/dev/null || fail "the viewer exited"
import -window root "$OUT/shot2.png"
kill -0 "$APP" 2>/dev/null || fail "the viewer died after the screenshots"

for s in shot1 shot2; do
  sd=$(identify -format '%[fx:standard_deviation]' "$OUT/$s.png")
  echo "viewer smoke: $s stddev $sd"
  awk -v s="$sd" 'BEGIN { exit !(s > 0.03) }' || fail "$s is flat (stddev $sd): nothing rendered"
done
diff_px=$(compare -metric AE "$OUT/shot1.png" "$OUT/shot2.png" null: 2>&1 || true)
diff_px=${diff_px%% *}
echo "viewer smoke: $diff_px pixels differ between the screenshots"
awk -v d="$diff_px" 'BEGIN { exit !(d + 0 > 500) }' || fail "the screenshots do not differ ($diff_px pixels)"
grep '^\[penumbra\]' "$OUT/viewer.log" | tail -8 || true
kill "$APP" 2>/dev/null || true
wait "$APP" 2>/dev/null || true
APP=

# Look-dev states (PENUMBRA_SHOW): the error view, and an A/B split after a light move; the
# convergence panel is on the right of every screenshot.
show() { # name, seconds
  PENUMBRA_SHOW=$1 "$BIN" >"$OUT/viewer-$1.log" 2>&1 &
  APP=$!
  sleep "$2"
  kill -0 "$APP" 2>/dev/null || fail "the viewer exited (PENUMBRA_SHOW=$1)"
  import -window root "$OUT/$1.png"
  kill "$APP" 2>/dev/null || true
  wait "$APP" 2>/dev/null || true
  APP=
  sd=$(identify -format '%[fx:standard_deviation]' "$OUT/$1.png")
  echo "viewer smoke: $1 stddev $sd"
  awk -v s="$sd" 'BEGIN { exit !(s > 0.03) }' || fail "$1.png is flat (stddev $sd)"
}
show error "$FIRST"
show ab-split $((FIRST + 5))
show equal-time $((FIRST + 7))
diff_px=$(compare -metric AE "$OUT/error.png" "$OUT/ab-split.png" null: 2>&1 || true)
diff_px=${diff_px%% *}
awk -v d="$diff_px" 'BEGIN { exit !(d + 0 > 500) }' || fail "the error view and the A/B split look the same ($diff_px pixels differ)"
diff_px=$(compare -metric AE "$OUT/ab-split.png" "$OUT/equal-time.png" null: 2>&1 || true)
diff_px=${diff_px%% *}
awk -v d="$diff_px" 'BEGIN { exit !(d + 0 > 500) }' || fail "the equal-time view looks like the A/B split ($diff_px pixels differ)"
echo "viewer smoke: OK ($OUT/shot1.png, $OUT/shot2.png, $OUT/error.png, $OUT/ab-split.png, $OUT/equal-time.png)"
