# Sourced by the scripts: where gait-rl keeps what outlives a clone (override any of these).
#   GAIT_CACHE_DIR    ~/.cache/gait-rl: Python environment, build cache, reference values
#   CARGO_TARGET_DIR  $GAIT_CACHE_DIR/target, so a fresh clone reuses earlier builds
#   GAIT_PYTHON       the environment's python
export GAIT_CACHE_DIR="${GAIT_CACHE_DIR:-$HOME/.cache/gait-rl}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$GAIT_CACHE_DIR/target}"
export GAIT_PYTHON="${GAIT_PYTHON:-$GAIT_CACHE_DIR/venv/bin/python}"
