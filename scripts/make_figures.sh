#!/usr/bin/env bash
# Regenerates the filmstrips under docs/ (linked from the README) with `gait view`:
#   docs/builtin_walk.{svg,png}    the built-in walk, one stride, feet grounded at every sample;
#   docs/subject01_walk.{svg,png}  a real treadmill recording (../shared/data/gaits), one stride
#                                  from right heel strike (0.623 s) to the next (1.857 s).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
cargo build --release -q -p gait-cli
gait="$CARGO_TARGET_DIR/release/gait"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$gait" reference export walk --cycles 1 --ground-every-sample --out "$work/builtin_walk.mot"
gaits="${GAIT_SHARED_DIR:-../shared}/data/gaits"
for ext in svg png; do
  "$gait" view "$work/builtin_walk.mot" --frames 12 --out "docs/builtin_walk.$ext"
  "$gait" view "$gaits/subject01_walk_IK.mot" --treadmill-speed 1.1 --on-ground \
    --start 0.623 --end 1.857 --out "docs/subject01_walk.$ext"
done
