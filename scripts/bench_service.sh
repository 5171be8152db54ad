#!/usr/bin/env bash
# Throughput of the distributed service on this machine, in one run:
#   1. env steps/s of one actor core with inference (walk_torque, 16 envs, 2×256 and 2×512 tanh);
#   2. learner samples/s per PPO update (the default config: 2×256, batch 4096, 10 epochs);
#   3. end-to-end env steps/s of `gait train configs/walk_torque_ppo.toml` with 1, 2 and 4
#      actors (SECONDS each, default 40), each as a ratio to 1 actor, and which side the
#      learner reports as the bottleneck.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
seconds="${SECONDS_PER_RUN:-40}"
cargo build --release -q -p gait-cli -p gait-learner -p gait-actor
echo "== 1. one actor core, inference included"
cargo test -q -p gait-actor --release --test throughput -- --ignored --nocapture 2>&1 | grep -E "steps/s|µs" || true
gait="$CARGO_TARGET_DIR/release/gait"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "== 2, 3. end to end, configs/walk_torque_ppo.toml (PPO 2×256), ${seconds} s per run"
printf "%-7s %14s %10s %14s %22s %16s\n" actors env_steps/s ratio stale_share bottleneck learner_samples/s
base=""
for actors in 1 2 4; do
  run="$work/run-$actors"
  "$gait" train configs/walk_torque_ppo.toml --actors "$actors" --budget "${seconds}s" --run-dir "$run" > "$work/train-$actors.log" 2>&1
  python3 - "$run" "$actors" "${base:-0}" <<'PY' > "$work/row"
import csv, json, sys
run, actors, base = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
rows = list(csv.DictReader(open(f"{run}/metrics.csv")))
last = rows[-1]
rate = float(last["env_steps"]) / max(float(last["time_s"]), 1e-9)
stale = float(last["stale_chunks"])
accepted = sum(1 for _ in open(f"{run}/metrics.jsonl"))
bottlenecks = [r["bottleneck"] for r in rows[len(rows) // 2:]]
bottleneck = max(set(bottlenecks), key=bottlenecks.count)
samples = []
for line in open(f"{run}/metrics.jsonl"):
    losses = json.loads(line).get("losses")
    if losses and losses.get("update_seconds"):
        samples.append(losses["samples"] * 10 / losses["update_seconds"])
per_update = sum(samples) / len(samples) if samples else float("nan")
steps = float(last["env_steps"])
chunk_steps = 128
stale_share = stale * chunk_steps / steps if steps else 0.0
ratio = rate / base if base else 1.0
print(f"{actors:<7} {rate:14.0f} {ratio:10.2f} {stale_share:14.2f} {bottleneck:>22} {per_update:16.0f}")
PY
  cat "$work/row"
  if [ -z "$base" ]; then
    base="$(python3 -c "import csv; r=list(csv.DictReader(open('$run/metrics.csv')))[-1]; print(float(r['env_steps'])/float(r['time_s']))")"
  fi
done
echo "learner_samples/s = samples × epochs / update time (gradient passes over the batch per second)"
