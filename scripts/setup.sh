#!/usr/bin/env bash
# Installs what gait-rl needs and a fresh machine lacks. Idempotent: a second run only checks.
#   * the Rust toolchain must exist (cargo); nothing can fetch another one here;
#   * a Python virtual environment in $GAIT_CACHE_DIR/venv with scripts/requirements.txt
#     (OpenSim 4.6 for the reference checks), reinstalled only when that file changes;
#   * the published normative gait spreadsheet the tests compare with (scripts/normative_gait.py).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo not found; install the Rust toolchain (https://rustup.rs) first" >&2
  exit 1
fi
for tool in rustfmt clippy-driver; do
  if ! command -v "$tool" >/dev/null 2>&1 && ! rustup component list --installed 2>/dev/null | grep -q "${tool%-driver}"; then
    rustup component add "${tool%-driver}" >/dev/null
  fi
done

venv="$GAIT_CACHE_DIR/venv"
stamp="$venv/.requirements.sha256"
want="$(sha256sum scripts/requirements.txt | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating the Python environment $venv"
  mkdir -p "$GAIT_CACHE_DIR"
  python3 -m venv "$venv"
fi
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  echo "setup: installing scripts/requirements.txt into $venv"
  "$venv/bin/python" -m pip install --quiet --upgrade pip
  "$venv/bin/python" -m pip install --quiet -r scripts/requirements.txt
  echo "$want" > "$stamp"
fi
# Published normative gait data (Schwartz et al. 2008) for the walk and inverse-dynamics checks,
# fetched once into $GAIT_CACHE_DIR/normative.
"$venv/bin/python" scripts/normative_gait.py --fetch >/dev/null
echo "setup: ok (Python: $GAIT_PYTHON, build cache: $CARGO_TARGET_DIR)"
