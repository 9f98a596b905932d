#!/usr/bin/env bash
# CI for the Ray farm: installs the Python side into a venv, runs its unit tests, starts a local
# Ray cluster of a head and extra worker nodes on this machine (loopback addresses only), renders
# a small scene in chunks with faults injected (a task that fails once, a worker process killed
# mid-render, a corrupt partial, a worker node stopped mid-render) and checks that every result
# is bit-identical to a single-process `penumbra render`. Exits non-zero on any failure; the
# cluster is always stopped (by the ids of the processes this script started).
#
# An adaptive render (--noise) is split by tiles round after round (with a failing task and a
# killed worker) and compared with a single `penumbra render --noise`.
#
# Usage: bash farm/ci.sh            (from anywhere; builds target/release/penumbra if needed)
# Env:   PENUMBRA_FARM_VENV  venv to use/create (default ~/.venvs/penumbra-farm)
#        RAY_SPEC            pip requirement for Ray (default ray[client]==2.61.0)
#        PYTHON              interpreter for the venv (default python3)
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD
PASSED=0
FAILED=0
same() { # same A B: byte-identical files (on a difference, show the EXR headers' text)
  cmp "$1" "$2" && return 0
  diff <(strings -n 3 "$1" | head -n 40) <(strings -n 3 "$2" | head -n 40) | head -n 20
  return 1
}
pass() { PASSED=$((PASSED + 1)); echo "ok: $*"; }
fail() { FAILED=$((FAILED + 1)); echo "FAILED: $*"; }

echo "== farm: build penumbra"
cargo build --release --quiet
BIN=$REPO/target/release/penumbra
export PENUMBRA_BIN=$BIN

echo "== farm: python side"
VENV=${PENUMBRA_FARM_VENV:-$HOME/.venvs/penumbra-farm}
PY=${PYTHON:-python3}
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "${RAY_SPEC:-ray[client]==2.61.0}" pytest
rm -rf "$REPO/farm/build" "$REPO"/farm/*.egg-info # no stale build of an older checkout
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "$REPO/farm"
rm -rf "$REPO/farm/build" "$REPO"/farm/*.egg-info
"$VENV/bin/python" -c 'import ray, sys; print("python", sys.version.split()[0], "ray", ray.__version__)'

echo "== farm: unit tests (pytest)"
if (cd "$REPO/farm" && "$VENV/bin/python" -m pytest -q -p no:cacheprovider tests); then
  pass "pytest"
else
  fail "pytest"
fi

# ---- a local multi-node Ray cluster, loopback only --------------------------------------
WORK=$(mktemp -d /tmp/pfci.XXXXXX) # short: Ray's unix socket paths live under it
export RAY_USAGE_STATS_ENABLED=0   # no usage reports leave the machine
export RAY_AUTH_TOKEN_PATH=$WORK/token
export PENUMBRA_FARM_CACHE=$WORK/cache # where the workers unpack shipped scenes and binaries
"$VENV/bin/python" -c 'import secrets; print(secrets.token_hex(32))' >"$RAY_AUTH_TOKEN_PATH"
free_port() { "$VENV/bin/python" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
PORT=$(free_port)
CLIENT_PORT=$(free_port)
HEAD=127.0.0.2 # Ray rewrites 127.0.0.1 to the machine's external address; other 127/8 addresses it keeps
NODE_PIDS=()

start_node() { # start_node LOGNAME ARGS...: a `ray start --block` in its own process group
  local log=$WORK/$1.log
  shift
  setsid "$VENV/bin/ray" start --block --disable-usage-stats --num-cpus=1 "$@" >"$log" 2>&1 &
  NODE_PIDS+=($!)
  echo $! >"$WORK/$(basename "$log" .log).pid"
}

stop_node() { # stop_node PID: SIGTERM (the node drains and stops its processes), then SIGKILL its group
  local pid=$1
  kill -TERM "$pid" 2>/dev/null || return 0
  for _ in $(seq 1 60); do
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.5
  done
  kill -KILL -- "-$pid" 2>/dev/null || true
}

cleanup() {
  local rc=$?
  set +e
  for ((i = ${#NODE_PIDS[@]} - 1; i >= 0; i--)); do # workers first, the head last
    stop_node "${NODE_PIDS[$i]}"
  done
  if [ "$rc" -ne 0 ] || [ "$FAILED" -ne 0 ]; then
    for f in "$WORK"/*.log; do
      echo "---- $f (tail)"
      tail -n 25 "$f"
    done
  fi
  if [ -n "${FARM_CI_KEEP:-}" ]; then echo "kept $WORK"; else rm -rf "$WORK"; fi
  exit "$rc"
}
trap cleanup EXIT

wait_nodes() { # wait_nodes N: until the cluster has N alive nodes (at most 150 s)
  for pid in "${NODE_PIDS[@]}"; do
    kill -0 "$pid" 2>/dev/null || { echo "a ray node (pid $pid) exited while starting"; return 1; }
  done
  timeout 150 "$VENV/bin/python" - "$HEAD:$PORT" "$1" <<'EOF'
import sys, time, ray
ray.init(address=sys.argv[1], _node_ip_address="127.0.0.2", logging_level="ERROR", log_to_driver=False)
want, end = int(sys.argv[2]), time.time() + 120
while sum(1 for n in ray.nodes() if n["Alive"]) < want:
    if time.time() > end:
        sys.exit(f"the cluster did not reach {want} nodes")
    time.sleep(0.5)
EOF
}

echo "== farm: start a Ray head ($HEAD:$PORT) and worker nodes (127.0.0.3, 127.0.0.4)"
t0=$(date +%s)
start_node head --head --node-ip-address=$HEAD --port="$PORT" --ray-client-server-port="$CLIENT_PORT" \
  --include-dashboard=false --temp-dir="$WORK/ray"
wait_nodes 1
start_node worker1 --address="$HEAD:$PORT" --node-ip-address=127.0.0.3
wait_nodes 2
echo "cluster up in $(($(date +%s) - t0)) s"

FARM=("$VENV/bin/penumbra-farm" --address "$HEAD:$PORT" --node-ip-address "$HEAD" --binary "$BIN")
SCENE=$REPO/assets/scene4.toml # motion blur and area lights
SIZE=(--width 160 --height 90)
OUT=$WORK/out
mkdir -p "$OUT"

echo "== farm: 6 chunks with a task that fails once, a worker killed mid-render and a corrupt partial"
"$BIN" render "$SCENE" "${SIZE[@]}" --spp 24 --out "$OUT/single.png" --exr "$OUT/single.exr" --quiet
if "${FARM[@]}" "$SCENE" "${SIZE[@]}" --spp 24 --chunks 6 --out "$OUT/farm.png" --exr "$OUT/farm.exr" \
  --fail-once 1 --kill-once 3 --corrupt-once 4 --fault-dir "$WORK/faults" 2>&1 | tee "$WORK/farm1.log"; then
  if same "$OUT/single.exr" "$OUT/farm.exr" && same "$OUT/single.png" "$OUT/farm.png"; then
    pass "chunked render with faults is bit-identical to the single render (EXR and PNG bytes)"
  else
    fail "chunked render differs from the single render"
  fi
  for m in fail_once-0_1 kill_once-0_3 corrupt_once-0_4; do
    if [ -e "$WORK/faults/$m" ]; then pass "fault hook $m fired"; else fail "fault hook $m did not fire"; fi
  done
  if grep -q "corrupt partial: frame 0 chunk 4" "$WORK/farm1.log"; then
    pass "the corrupt partial was detected and recomputed"
  else
    fail "the corrupt partial was not reported"
  fi
else
  fail "penumbra-farm with faults exited non-zero"
fi

echo "== farm: adaptive (--noise): rounds split by tiles, a task that fails once and a worker killed mid-render"
"$BIN" render "$SCENE" "${SIZE[@]}" --noise 0.03 --spp 256 --out "$OUT/single_noise.png" --exr "$OUT/single_noise.exr" --quiet
if "${FARM[@]}" "$SCENE" "${SIZE[@]}" --noise 0.03 --spp 256 --chunks 3 --out "$OUT/farm_noise.png" \
  --exr "$OUT/farm_noise.exr" --fail-once 2:1 --kill-once 3:0 --fault-dir "$WORK/faults" 2>&1 | tee "$WORK/farm_noise.log"; then
  if same "$OUT/single_noise.exr" "$OUT/farm_noise.exr" && same "$OUT/single_noise.png" "$OUT/farm_noise.png"; then
    pass "adaptive farm render is bit-identical to penumbra render --noise (EXR and PNG bytes)"
  else
    fail "adaptive farm render differs from penumbra render --noise"
  fi
  for m in fail_once-2_1 kill_once-3_0; do
    if [ -e "$WORK/faults/$m" ]; then pass "fault hook $m fired"; else fail "fault hook $m did not fire"; fi
  done
  if grep -q "adaptive render finished after round" "$WORK/farm_noise.log"; then
    pass "the adaptive farm stopped at the target"
  else
    fail "the adaptive farm did not report its end"
  fi
else
  fail "penumbra-farm --noise exited non-zero"
fi

echo "== farm: an animation of 2 frames (successive shutter intervals), binary shipped through Ray"
if "${FARM[@]}" "$SCENE" "${SIZE[@]}" --spp 8 --chunks 3 --frames 2 --frame-shutter 0.5 --ship-binary \
  --exr "$OUT/anim_{frame}.exr" --quiet; then
  ok_frames=1
  for f in 0 1; do
    sh=$([ $f = 0 ] && echo 0.0..0.5 || echo 0.5..1.0)
    "$BIN" render "$SCENE" "${SIZE[@]}" --spp 8 --shutter "$sh" --exr "$OUT/single_$f.exr" --quiet
    same "$OUT/single_$f.exr" "$OUT/anim_$f.exr" || ok_frames=0
  done
  if cmp -s "$OUT/anim_0.exr" "$OUT/anim_1.exr"; then ok_frames=0; echo "the two frames are equal"; fi
  if [ $ok_frames = 1 ]; then pass "animation frames equal single renders of their shutter intervals"; else fail "animation frames"; fi
else
  fail "penumbra-farm --frames exited non-zero"
fi

echo "== farm: through Ray Client (ray://$HEAD:$CLIENT_PORT)"
"$BIN" render "$SCENE" --width 80 --height 45 --spp 12 --exr "$OUT/single_client.exr" --quiet
client_render() {
  "$VENV/bin/penumbra-farm" "$SCENE" --width 80 --height 45 --spp 12 --chunks 3 --exr "$OUT/client.exr" \
    --binary "$BIN" --address "ray://$HEAD:$CLIENT_PORT" --quiet
}
# Ray Client's per-client server has been seen to fail to start once in a while on a loaded
# machine (its log is shown); one more connection is allowed.
client_note=""
if ! client_render; then
  tail -n 20 "$WORK"/ray/session_latest/logs/ray_client_server_2*.err 2>/dev/null || true
  client_note=" (on the second connection)"
  client_render || true
fi
if [ -e "$OUT/client.exr" ] && same "$OUT/single_client.exr" "$OUT/client.exr"; then
  pass "Ray Client render is bit-identical$client_note"
else
  fail "Ray Client render"
fi

echo "== farm: a worker node stopped mid-render"
start_node worker2 --address="$HEAD:$PORT" --node-ip-address=127.0.0.4
wait_nodes 3
"$BIN" render "$SCENE" --width 320 --height 180 --spp 64 --exr "$OUT/single_big.exr" --quiet
"${FARM[@]}" "$SCENE" --width 320 --height 180 --spp 64 --chunks 12 --exr "$OUT/farm_big.exr" \
  >"$WORK/farm3.log" 2>&1 &
farm_pid=$!
# Kill node 127.0.0.4 (SIGKILL of its whole process group: raylet, Ray workers and their
# penumbra renders) while it is rendering a chunk.
W2=$(cat "$WORK/worker2.pid")
renders_under() { # renders_under PID: is a `penumbra` process a descendant of PID?
  ps -eo pid=,ppid=,comm= | awk -v root="$1" '
    { parent[$1] = $2; name[$1] = $3 }
    END { for (p in name) if (name[p] == "penumbra") { q = p; while (q > 1) { if (q == root) exit 0; q = parent[q] } } exit 1 }'
}
for _ in $(seq 1 300); do
  renders_under "$W2" && break
  kill -0 "$farm_pid" 2>/dev/null || break
  sleep 0.1
done
if renders_under "$W2"; then
  echo "killing worker node 127.0.0.4 mid-render at $(date +%T)"
  mid_render=1
else
  echo "node 127.0.0.4 got no chunk before the farm finished; killing it anyway"
  mid_render=0
fi
kill -KILL -- "-$W2" 2>/dev/null || true
if wait "$farm_pid"; then
  cat "$WORK/farm3.log" | grep -v "^\[" || true
  if same "$OUT/single_big.exr" "$OUT/farm_big.exr"; then
    pass "render survived a worker node killed mid-render ($mid_render) and is bit-identical"
  else
    fail "render after a killed worker node differs"
  fi
else
  cat "$WORK/farm3.log"
  fail "penumbra-farm exited non-zero after a worker node was killed"
fi

# Which nodes rendered chunks (success lines of the two fault tests; tiny chunks may all land
# on one node in one test, so both tests count). grep reads the files itself: piping `cat`
# into `grep -q` under pipefail fails at random when grep exits before cat has written all.
if grep -q "from 127.0.0.2 " "$WORK/farm1.log" "$WORK/farm3.log" &&
  grep -q "from 127.0.0.3 " "$WORK/farm1.log" "$WORK/farm3.log"; then
  pass "chunks ran on both the head (127.0.0.2) and a worker node (127.0.0.3)"
else
  fail "chunks did not run on both the head and a worker node"
fi

echo "== farm: the driver refuses to merge what does not belong together"
"$BIN" render "$SCENE" "${SIZE[@]}" --samples 0..4 --partial "$OUT/a.exr" --quiet
"$BIN" render "$SCENE" "${SIZE[@]}" --samples 4..8 --seed 9 --partial "$OUT/b.exr" --quiet
if "$BIN" merge "$OUT/a.exr" "$OUT/b.exr" --out "$OUT/x.png" 2>"$WORK/merge.err"; then
  fail "merge of mismatched partials succeeded"
elif grep -q "b.exr does not match" "$WORK/merge.err"; then
  pass "merge refuses mismatched partials: $(cat "$WORK/merge.err")"
else
  fail "unexpected merge error: $(cat "$WORK/merge.err")"
fi

echo "farm: $PASSED passed, $FAILED failed"
[ "$FAILED" -eq 0 ]
