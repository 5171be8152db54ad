# Sourced by the scripts: where gait-rl keeps what outlives a clone (override any of these).
#   GAIT_CACHE_DIR    ~/.cache/gait-rl: Python environment, build cache, reference values
#   CARGO_TARGET_DIR  $GAIT_CACHE_DIR/target, so a fresh clone reuses earlier builds
#   GAIT_PYTHON       the environment's python
#   GAIT_SHARED_DIR   the design notes and data: ../shared next to this repository, or next to
#                     the repository this clone was made from
export GAIT_CACHE_DIR="${GAIT_CACHE_DIR:-$HOME/.cache/gait-rl}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$GAIT_CACHE_DIR/target}"
export GAIT_PYTHON="${GAIT_PYTHON:-$GAIT_CACHE_DIR/venv/bin/python}"
if [ -z "${GAIT_SHARED_DIR:-}" ]; then
  for candidate in "$PWD/../shared" "$(git remote get-url origin 2>/dev/null)/../shared"; do
    if [ -d "$candidate/data" ]; then
      GAIT_SHARED_DIR="$(cd "$candidate" && pwd)"
      break
    fi
  done
fi
if [ -z "${GAIT_SHARED_DIR:-}" ]; then
  echo "gait-rl: the shared design notes and data (../shared) were not found; set GAIT_SHARED_DIR" >&2
  return 1 2>/dev/null || exit 1
fi
export GAIT_SHARED_DIR
#   LIBTORCH          libtorch for the learner (tch): the `torch` package of that environment
#                     (PyPI torch==2.15.0, installed by setup.sh); the learner binary finds its
#                     libraries through an rpath set by learner/build.rs
if [ -z "${LIBTORCH:-}" ]; then
  LIBTORCH="$(ls -d "$GAIT_CACHE_DIR"/venv/lib/python3*/site-packages/torch 2>/dev/null | head -1 || true)"
fi
if [ -n "${LIBTORCH:-}" ]; then
  export LIBTORCH
fi
