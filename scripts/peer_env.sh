#!/usr/bin/env bash
# Creates, or checks, the peer benchmark's Python environment $GAIT_CACHE_DIR/peer-venv with
# scripts/peer-requirements.txt (stable-baselines3, Gymnasium's MuJoCo environments, torch),
# reinstalled only when that file changes (a stamp, as scripts/setup.sh does for the main venv).
# Prints the environment's python on stdout; everything else goes to stderr.
set -euo pipefail
cd "$(dirname "$0")/.."
export GAIT_CACHE_DIR="${GAIT_CACHE_DIR:-$HOME/.cache/gait-rl}"
venv="$GAIT_CACHE_DIR/peer-venv"
stamp="$venv/.requirements.sha256"
want="$(sha256sum scripts/peer-requirements.txt | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ]; then
  echo "peer_env: creating the Python environment $venv" >&2
  mkdir -p "$GAIT_CACHE_DIR"
  python3 -m venv "$venv"
fi
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  echo "peer_env: installing scripts/peer-requirements.txt into $venv (first time: ~5 GB, torch)" >&2
  "$venv/bin/python" -m pip install --quiet --upgrade pip >&2
  "$venv/bin/python" -m pip install --quiet -r scripts/peer-requirements.txt >&2
  echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
