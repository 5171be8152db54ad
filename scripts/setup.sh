#!/usr/bin/env bash
# Installs what gait-rl needs and a fresh machine lacks. Idempotent: a second run only checks.
#   * the Rust toolchain must exist (cargo); nothing can fetch another one here;
#   * a Python virtual environment in $GAIT_CACHE_DIR/venv with scripts/requirements.txt
#     (OpenSim 4.6 for the reference checks), reinstalled only when that file changes;
#   * the published normative gait spreadsheet the tests compare with (scripts/normative_gait.py);
#   * Chromium (Debian's `chromium`) for the browser test of the report and the dashboard
#     (tests/tests/browser.rs), installed with apt-get where it is missing.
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
if ! command -v chromium >/dev/null 2>&1; then
  echo "setup: installing Chromium (Debian's chromium) for tests/tests/browser.rs"
  export DEBIAN_FRONTEND=noninteractive
  sudo_or_not=""
  if [ "$(id -u)" != 0 ]; then sudo_or_not="sudo"; fi
  if ! { $sudo_or_not apt-get install -y -q --no-install-recommends chromium >/dev/null 2>&1 \
      || { $sudo_or_not apt-get update -q >/dev/null 2>&1 \
           && $sudo_or_not apt-get install -y -q --no-install-recommends chromium >/dev/null; }; }; then
    echo "setup: could not install chromium; install it (apt-get install chromium) for the browser test" >&2
  fi
fi
echo "setup: ok (Python: $GAIT_PYTHON, build cache: $CARGO_TARGET_DIR)"
