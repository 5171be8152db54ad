#!/usr/bin/env bash
# Throughput of the distributed service on this machine, in one run:
#   1. env steps/s of one actor core with inference (walk_torque, 16 envs, 2×256 and 2×512 tanh);
#   2. learner samples/s per PPO update (batch 4096, 10 epochs) as the runs of part 3 report it;
#   3. end-to-end env steps/s of `gait train configs/walk_torque_ppo.toml` with 2×512 and 2×256
#      nets (NETS, default "512 256") and 1, 2 and 4 actors (SECONDS_PER_RUN each, default 40),
#      each as a ratio to 1 actor, the share of received env steps discarded as stale, the mean
#      policy lag, and which side the learner reports as the bottleneck; LEARNER_THREADS
#      (default auto, the config's) may list thread counts to compare, e.g. "1 2";
#   4. the peer: stable-baselines3 PPO and DDPG on Gymnasium's MuJoCo Walker2d-v5 (2×512 tanh,
#      scripts/peer_sb3.py in its own environment, scripts/peer_env.sh; PEER_SECONDS each,
#      default 60), and gait-rl's 2-actor env steps/s of part 3 as a ratio to SB3 PPO's.
#      PEER_SECONDS=0 leaves it out; PEER_ONLY=1 runs only this part (no build, no ratio);
#      PEER_THREADS (default 1) is the peer's torch.set_num_threads: with 2 its OpenMP threads
#      and the MuJoCo stepping fight over the 2 cores (50 env steps/s instead of ~600).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
seconds="${SECONDS_PER_RUN:-40}"
peer_seconds="${PEER_SECONDS:-60}"
peer_threads="${PEER_THREADS:-1}"
peer_python=""
if [ "$peer_seconds" != 0 ]; then
  peer_python="$(scripts/peer_env.sh)"  # first time: installs the peer's environment (~5 GB)
fi

# Part 4, given gait-rl's 2-actor env steps/s of part 3 (empty when part 3 did not run).
peer() {
  local gait_rate="$1" algo
  echo "== 4. peer: stable-baselines3 on MuJoCo Walker2d-v5 (2×512 tanh, torch threads ${peer_threads}), ${peer_seconds} s per run"
  printf "%-9s %14s %21s %18s %25s\n" sb3 env_steps/s steady_env_steps/s gradient_steps/s steady_gradient_steps/s
  for algo in ppo ddpg; do
    "$peer_python" scripts/peer_sb3.py --algorithm "$algo" --seconds "$peer_seconds" --hidden 512 \
      --threads "$peer_threads" --seed 0 > "$work/peer-$algo.json"
    python3 - "$work/peer-$algo.json" <<'PY'
import json, sys
r = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
f = lambda v: "-" if v is None else f"{v:.0f}"
grad = r.get("gradient_steps_per_s") if r["algorithm"] == "ddpg" else None
steady_grad = r.get("steady_gradient_steps_per_s")
print(f"{r['algorithm']:<9} {f(r['env_steps_per_s']):>14} {f(r['steady_env_steps_per_s']):>21} "
      f"{f(grad):>18} {f(steady_grad):>25}")
PY
  done
  echo "steady = PPO from the end of the first rollout and update, whole cycles; DDPG from its first gradient step (after learning_starts 10,000)"
  if [ -n "$gait_rate" ]; then
    python3 - "$gait_rate" "$work/peer-ppo.json" <<'PY'
import json, sys
gait = float(sys.argv[1])
r = json.loads(open(sys.argv[2]).read().strip().splitlines()[-1])
steady = r["steady_env_steps_per_s"]
print(f"gait-rl 2 actors (part 3's first net) / SB3 PPO (2×512): "
      f"{gait / r['env_steps_per_s']:.2f} whole run, "
      + (f"{gait / steady:.2f} of SB3's steady rate" if steady else "no steady SB3 rate (run too short)")
      + " (issue 14's goal: ≥ 10 at 2×512)")
PY
  fi
  # What is compared: the PPO ratio above (gait-rl's first 2-actor row of part 3, 2×512 by
  # default, against SB3 PPO at 2×512). No gait-rl DDPG run is made here (parts 1–3 are PPO only, and
  # metrics.csv / metrics.jsonl give a DDPG run's env steps but only the last update's gradient
  # steps per report, not their total); the SB3 DDPG row is the peer for
  # configs/walk_torque_ddpg.toml (2×512, one gradient step per env step, batch 128), which
  # issue 14 asks to reach ≥ 4× its gradient steps/s.
}

if [ "${PEER_ONLY:-0}" = 1 ]; then
  work="$(mktemp -d)"
  trap 'rm -rf "$work"' EXIT
  peer ""
  exit 0
fi
cargo build --release -q -p gait-cli -p gait-learner -p gait-actor
echo "== 1. one actor core, inference included"
cargo test -q -p gait-actor --release --test throughput -- --ignored --nocapture 2>&1 | grep -E "steps/s|µs" || true
gait="$CARGO_TARGET_DIR/release/gait"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
nets="${NETS:-512 256}"
learner_threads="${LEARNER_THREADS:-auto}"
echo "== 2, 3. end to end, configs/walk_torque_ppo.toml with 2×N tanh nets (NETS: ${nets}), ${seconds} s per run"
echo "   learner threads: ${learner_threads} (auto: the config's experiment.learner_threads, 0 = libtorch's default)"
printf "%-4s %-7s %-7s %12s %7s %10s %8s %15s %14s\n" net threads actors env_steps/s ratio discarded mean_lag bottleneck samples/s
for net in $nets; do
  config="$work/walk_torque_ppo_$net.toml"
  sed "s/^hidden = .*/hidden = [$net, $net]/" configs/walk_torque_ppo.toml > "$config"
  for threads in $learner_threads; do
    thread_args=()
    if [ "$threads" != auto ]; then thread_args=(--learner-threads "$threads"); fi
    base=""
    for actors in 1 2 4; do
      run="$work/run-$net-$threads-$actors"
      "$gait" train "$config" --actors "$actors" --budget "${seconds}s" --run-dir "$run" "${thread_args[@]}" > "$work/train.log" 2>&1
      python3 - "$run" "$net" "$threads" "$actors" "${base:-0}" <<'PY' > "$work/row"
import csv, json, sys
run, net, threads, actors, base = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), float(sys.argv[5])
rows = list(csv.DictReader(open(f"{run}/metrics.csv")))
last = rows[-1]
rate = float(last["env_steps"]) / max(float(last["time_s"]), 1e-9)
bottlenecks = [r["bottleneck"] for r in rows[len(rows) // 2:]]
bottleneck = max(set(bottlenecks), key=bottlenecks.count)
lags = [float(r["mean_policy_lag"]) for r in rows[len(rows) // 2:] if float(r["steps_per_s"]) > 0]
samples = []
for line in open(f"{run}/metrics.jsonl"):
    losses = json.loads(line).get("losses")
    if losses and losses.get("update_seconds"):
        samples.append(losses["samples"] * 10 / losses["update_seconds"])
per_update = sum(samples) / len(samples) if samples else float("nan")
steps = float(last["env_steps"])
# Discarded: the steps of chunks the learner dropped as older than max_policy_lag, of all it
# received (each walk chunk is 128 steps).
stale_steps = float(last["stale_chunks"]) * 128
discarded = stale_steps / (steps + stale_steps) if steps else 0.0
ratio = rate / base if base else 1.0
lag = sum(lags) / len(lags) if lags else float("nan")
print(f"{net:<4} {threads:<7} {actors:<7} {rate:12.0f} {ratio:7.2f} {100 * discarded:9.1f}% {lag:8.2f} {bottleneck:>15} {per_update:14.0f}")
print(f"RATE {rate}")
PY
      grep -v '^RATE' "$work/row"
      rate="$(sed -n 's/^RATE //p' "$work/row")"
      if [ -z "$base" ]; then
        base="$rate"
      fi
      if [ "$actors" = 2 ] && [ -z "${rate_2:-}" ]; then
        rate_2="$rate"
      fi
    done
  done
done
echo "learner_samples/s = samples × epochs / update time (gradient passes over the batch per second)"
if [ "$peer_seconds" != 0 ]; then
  peer "$rate_2"
fi
