#!/usr/bin/env bash
# Mitsuba references for the held-out scenes of make_scenes.py: independent-sampler chunks
# (2048 spp direct, 1024 path) for at least 100 s (200 s path) and four chunks; the mean and
# the variance of the mean from the chunks, in OUT_DIR/refs (as the kit's refs/).
#   bench/heldout/mitsuba_refs.sh OUT_DIR      (SCENES: which, default all H*.json)
set -u
OUT=${1:-target/heldout}; HERE=$(cd "$(dirname "$0")" && pwd)
PEERS=${PEERS:-$HERE/../../../shared/peers}
cd "$OUT"; mkdir -p refs chunks
PY=${PEERS_PYTHON:-$HOME/.venvs/peers/bin/python}; T=$PEERS/tools
for f in ${SCENES:-H*.json}; do
  n=${f%.json}; budget=100; chunk=2048
  if grep -q '"path"' $f; then budget=200; chunk=1024; fi
  t0=$(date +%s); k=0
  while [ $(( $(date +%s) - t0 )) -lt $budget ] || [ $k -lt 4 ]; do
    $PY $T/render_mitsuba.py $f --spp $chunk --seed $((7000 + k)) --out chunks/${n}_$k.exr > /dev/null 2>&1 || { echo "fail $n"; break; }
    k=$((k+1))
  done
  $PY - $n $k "$T" <<'PY'
import sys; sys.path.insert(0, sys.argv[3]); import metrics, numpy as np
n,k=sys.argv[1],int(sys.argv[2])
a=np.array([metrics.read_exr(f'chunks/{n}_{i}.exr') for i in range(k)])
metrics.write_exr(f'refs/{n}_ref.exr',a.mean(0).astype('float32'))
metrics.write_exr(f'refs/{n}_ref_var.exr',(a.var(0,ddof=1)/k).astype('float32'))
print(n,'chunks',k)
PY
done
