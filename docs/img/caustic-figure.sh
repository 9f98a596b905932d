#!/usr/bin/env bash
# Renders assets/caustic.toml with the three integrators at the same sample count and puts
# the images side by side, labelled with their render times: docs/img/caustic-integrators.png.
# Needs ImageMagick's `convert` for the labels and the montage.
#   bash docs/img/caustic-figure.sh [spp] [width] [height]
set -euo pipefail
cd "$(dirname "$0")/../.."
spp=${1:-64}
w=${2:-480}
h=${3:-320}
cargo build --release -q
out=$(mktemp -d)
panels=()
for i in distributed photon path; do
  # CPU time (user, both threads) is the fairer number on a shared machine; wall time beside it.
  line=$(/usr/bin/time -f "cpu %U" ./target/release/penumbra render assets/caustic.toml --integrator "$i" \
    --spp "$spp" --width "$w" --height "$h" --threads 2 --out "$out/$i.png" --quiet 2>&1 | grep -E "^rendered|^cpu" | tr '\n' ' ')
  secs=$(sed -E 's/.* in ([0-9.]+) s:.*/\1/' <<<"$line")
  cpu=$(sed -E 's/.*cpu ([0-9.]+).*/\1/' <<<"$line")
  echo "$i: wall $secs s, cpu $cpu s ($line)"
  convert "$out/$i.png" -gravity North -fill white -undercolor '#00000090' -pointsize 15 \
    -annotate +0+6 " $i, $spp spp: $(printf '%.1f' "$cpu") s CPU " "$out/$i-label.png"
  panels+=("$out/$i-label.png")
done
convert "${panels[@]}" +append docs/img/caustic-integrators.png
echo "wrote docs/img/caustic-integrators.png"
