#!/usr/bin/env bash
# Issue 3, check 2: times OpenSim 4.6 and `gait bench sim` on Human0914 with muscles in one run
# and prints the ratio (scripts/speed_vs_opensim.py). Installs what is missing first.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
scripts/setup.sh
cargo build --release -p gait-cli --quiet
"$GAIT_PYTHON" scripts/speed_vs_opensim.py --gait "$CARGO_TARGET_DIR/release/gait" "$@"
