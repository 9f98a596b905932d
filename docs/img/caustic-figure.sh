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
  line=$(./target/release/penumbra render assets/caustic.toml --integrator "$i" --spp "$spp" --width "$w" --height "$h" \
    --threads 2 --out "$out/$i.png" --quiet | head -1)
  secs=$(sed -E 's/.* in ([0-9.]+) s:.*/\1/' <<<"$line")
  echo "$i: $secs s ($line)"
  convert "$out/$i.png" -gravity North -fill white -undercolor '#00000090' -pointsize 16 \
    -annotate +0+6 " $i, $spp spp, $(printf '%.1f' "$secs") s " "$out/$i-label.png"
  panels+=("$out/$i-label.png")
done
convert "${panels[@]}" +append docs/img/caustic-integrators.png
echo "wrote docs/img/caustic-integrators.png"
