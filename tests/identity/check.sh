#!/usr/bin/env bash
# Bit-identity check: renders every assets scene, the bench variants, the identity scenes
# beside this script and (where ../shared/peers is present) the peers kit's scenes with every
# integrator and sampler at a small size, plus a few option variants, and compares the SHA-256
# of each PNG, EXR and partial with tests/identity/hashes.txt.
#
#   bash tests/identity/check.sh            # compare (exit 1 and a diff on any change)
#   bash tests/identity/check.sh --record   # rewrite hashes.txt (only for an intended change)
#
# A refactoring must leave every line unchanged; a change that means to alter images records
# new hashes in the same commit and says why.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${PENUMBRA_BIN:-target/release/penumbra}
HASHES=tests/identity/hashes.txt
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

scenes=(assets/*.toml bench/variants/*.json tests/identity/scenes/*.toml)
kit=../shared/peers/scenes
if [ -d "$kit" ]; then scenes+=("$kit"/*.json); fi
# Kit scenes are labelled kit/NAME; without the kit beside the repo their lines are not compared.
expected() { if [ -d "$kit" ]; then cat "$HASHES"; else grep -v '^kit/' "$HASHES"; fi; }

run() { # label, spp, then render options
  local label=$1 spp=$2; shift 2
  "$BIN" render "$@" --spp "$spp" --threads 2 --quiet --out "$OUT/i.png" --exr "$OUT/i.exr" > /dev/null
  "$BIN" render "$@" --samples 3..5 --threads 2 --quiet --partial "$OUT/p.exr" > /dev/null
  printf '%s %s %s %s\n' "$label" \
    "$(sha256sum < "$OUT/i.png" | cut -c1-16)" "$(sha256sum < "$OUT/i.exr" | cut -c1-16)" \
    "$(sha256sum < "$OUT/p.exr" | cut -c1-16)"
}

{
  for s in "${scenes[@]}"; do
    name=$(basename "$s"); name=${name%.*}
    case "$s" in "$kit"/*) name="kit/$name" ;; esac
    for integ in distributed photon path; do
      for samp in independent stratified sobol mt; do
        run "$name/$integ/$samp" 9 "$s" --width 24 --height 16 --integrator "$integ" --sampler "$samp"
      done
    done
  done
  # Options that change which code runs.
  o=(assets/scene1.toml --width 32 --height 18)
  run scene1/light-samples-1 5 "${o[@]}" --light-samples 1
  run scene1/light-samples-3 5 "${o[@]}" --light-samples 3
  run scene1/light-samples-7 5 "${o[@]}" --light-samples 7
  run scene1/max-depth-2 5 "${o[@]}" --max-depth 2
  run scene1/seed-7 5 "${o[@]}" --seed 7
  run caustic/photon-options 5 assets/caustic.toml --width 32 --height 18 --integrator photon \
    --photons 3000 --photon-radius 0.08 --photon-indirect false
  run caustic/path-no-specular 5 assets/caustic.toml --width 32 --height 18 --integrator path \
    --specular-sampling false
  run scene4/shutter 5 assets/scene4.toml --width 32 --height 18 --shutter 0.2..0.6
} > "$OUT/now.txt"

if [ "${1:-}" = "--record" ]; then
  cp "$OUT/now.txt" "$HASHES"
  echo "identity: recorded $(wc -l < "$HASHES") hashes in $HASHES"
  exit 0
fi
if ! diff -u <(expected) "$OUT/now.txt"; then
  echo "identity: images differ from $HASHES (see the diff above)"
  exit 1
fi
echo "identity: $(wc -l < "$OUT/now.txt") renders bit-identical"
