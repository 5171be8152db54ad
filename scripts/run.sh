#!/usr/bin/env bash
# The main job: installs what is missing, builds the release binaries, and trains the built-in
# default (torque-driven walking, PPO) with a local learner and 2 actors, printing progress.
# Arguments are passed to `gait train` (e.g. scripts/run.sh configs/walk_muscle_ppo.toml
# --actors 4 --budget 30m). The run directory is printed at the start and at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
scripts/setup.sh
source scripts/env.sh  # again: LIBTORCH exists once setup has installed torch
cargo build --release -p gait-cli -p gait-learner -p gait-actor
if [ "$#" -eq 0 ]; then
  set -- configs/walk_torque_ppo.toml --actors 2
fi
exec "$CARGO_TARGET_DIR/release/gait" train "$@"
