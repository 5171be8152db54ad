#!/usr/bin/env bash
# The learner's ingest ceiling (issue 14): for each experiment below, a local gait-learner on
# loopback and `gait bench ingest` against it, which records a pool of real chunks with the
# actor's rollout (this also times one actor core: the config's environments and network,
# inference included), then replays them at full speed from STREAMS registrations for
# SECONDS_PER_RUN s and reads the learner's own counters. Prints a Markdown table: env steps/s
# the learner took in (and MB/s of encoded chunks), updates/s, how busy the learner's training
# loop was and which side it reports as the bottleneck, one actor core's env steps/s, and
# their ratio: how many actor cores one learner feeds.
#
# Experiments: configs/walk_torque_ppo.toml and configs/walk_muscle_ppo.toml as they are
# (PPO, 2×256), the torque walk with the study's 2×512 ([network] hidden overridden in a copy),
# and the torque walk with updates off (ppo.batch_steps beyond what a run collects): the
# ceiling of the service's decode and validation plus the training loop's ingest alone. That
# one runs at most 10 s: its batch keeps every step it takes in (about 0.4 kB per step, some
# 2 GB in 10 s at this machine's rate).
#
#   scripts/bench_ingest.sh                           # 30 s per experiment, 4 streams
#   SECONDS_PER_RUN=10 STREAMS=8 scripts/bench_ingest.sh    # whole seconds
#
# (SECONDS_PER_RUN, not SECONDS: bash's SECONDS is its own clock.) The generator and the learner
# share this machine's cores: the table's `generator cores` says how much the generator took.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
seconds="${SECONDS_PER_RUN:-30}"
streams="${STREAMS:-4}"
no_update_seconds=$(( seconds < 10 ? seconds : 10 ))
record_chunks="${RECORD_CHUNKS:-256}"
cargo build --release -q -p gait-cli -p gait-learner
bin="$CARGO_TARGET_DIR/release"
work="$(mktemp -d)"
learner=""
cleanup() {
  if [ -n "$learner" ]; then kill -KILL "$learner" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
GAIT_TOKEN="$(head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n')"
export GAIT_TOKEN

# The config variants, in the work directory.
sed 's/^hidden = .*/hidden = [512, 512]/' configs/walk_torque_ppo.toml > "$work/walk_torque_ppo_2x512.toml"
sed 's/^batch_steps = .*/batch_steps = 10000000/' configs/walk_torque_ppo.toml > "$work/walk_torque_ppo_no_updates.toml"
cases=(
  "walk_torque_ppo|configs/walk_torque_ppo.toml|$seconds"
  "walk_muscle_ppo|configs/walk_muscle_ppo.toml|$seconds"
  "walk_torque_ppo (2×512)|$work/walk_torque_ppo_2x512.toml|$seconds"
  "walk_torque_ppo, updates off|$work/walk_torque_ppo_no_updates.toml|$no_update_seconds"
)

# run_case LABEL CONFIG SECONDS: one learner, one `gait bench ingest`; appends a row to
# $work/rows.
run_case() {
  local label="$1" config="$2" seconds="$3" dir
  dir="$work/case-$(printf '%s' "$label" | tr -c 'a-zA-Z0-9' '_')"
  mkdir -p "$dir"
  "$bin/gait-learner" "$config" --run-dir "$dir/run" --listen 127.0.0.1:0 --quiet \
    --budget-seconds 86400 > "$dir/learner.log" 2>&1 &
  learner=$!
  for _ in $(seq 120); do
    [ -s "$dir/run/learner.addr" ] && break
    if ! kill -0 "$learner" 2>/dev/null; then
      echo "bench_ingest: the learner of $label did not start:" >&2
      cat "$dir/learner.log" >&2
      exit 1
    fi
    sleep 0.5
  done
  echo "== $label: $config, $streams streams, $seconds s"
  "$bin/gait" bench ingest --learner "http://$(cat "$dir/run/learner.addr")" \
    --streams "$streams" --seconds "$seconds" --record-chunks "$record_chunks" | tee "$dir/bench.txt"
  # The learner is a throwaway: no final checkpoint (with updates off it would hold the batch).
  kill -KILL "$learner"
  wait "$learner" 2>/dev/null || true
  learner=""
  python3 - "$label" "$dir" "$seconds" >> "$work/rows" <<'PY'
import json, sys
label, dir, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
last = open(f"{dir}/bench.txt").read().strip().splitlines()[-1]
r = dict(field.split("=", 1) for field in last.split())
rows = [json.loads(line) for line in open(f"{dir}/run/metrics.jsonl")]
# The learner's progress rows of the measured window (the last SECONDS_PER_RUN s it reported).
end = rows[-1]["time_s"]
window = [row for row in rows if row["time_s"] >= end - seconds] or rows[-1:]
busy = sum(row["busy_s"] for row in window)
total = busy + sum(row["wait_s"] for row in window)
counts = {}
for row in window:
    counts[row["bottleneck"]] = counts.get(row["bottleneck"], 0) + 1
bottleneck = max(counts, key=counts.get)
print(
    f"| {label} | {r['net']} | {float(r['ingest_env_steps_per_s']):,.0f} "
    f"({float(r['fresh_env_steps_per_s']):,.0f} fresh) | {float(r['mb_per_s']):.1f} "
    f"| {float(r['updates_per_s']):.2f} | {100 * busy / max(total, 1e-9):.0f} %, {bottleneck} "
    f"| {float(r['generator_cores']):.2f} | {float(r['actor_env_steps_per_s']):,.0f} "
    f"| {float(r['actors_per_learner']):.2f} |"
)
PY
}

load_before="$(cut -d' ' -f1-3 /proc/loadavg)"
for case in "${cases[@]}"; do
  IFS='|' read -r label config case_seconds <<< "$case"
  run_case "$label" "$config" "$case_seconds"
done
echo
echo "$streams streams, $seconds s per experiment ($no_update_seconds s with updates off), $(nproc) cores; load average before: $load_before, after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "| config | net | learner ingest, env steps/s | MB/s | updates/s | learner busy, bottleneck | generator cores | one actor core, env steps/s | actor cores per learner |"
echo "|---|---|---|---|---|---|---|---|---|"
cat "$work/rows"
