#!/usr/bin/env bash
# Soak of the learner's edge (issue 13): a learner (configs/walk_torque_ppo.toml) with 4 actors
# for MINUTES (default 30) while one actor is killed (SIGKILL) and restarted every minute and
# `gait-hostile` sends every hostile case in rounds (finite-but-absurd chunks, replays, gaps,
# impersonation, missing secrets, oversized messages, stalled streams, cancelled evaluations).
# Every SAMPLE_S (default 30) s it samples the learner's resident memory, open file descriptors,
# training-queue depth, policy version and rejected chunks into runs/soak-<UTC time>/samples.csv,
# and at the end prints the samples at start, middle and end.
#
# Fails (exit 1) when the hostile client found a hole, when the learner died, or when memory or
# descriptors were not flat: RSS at the end above 1.25 × the first sample after warm-up
# + 64 MiB, or more than 32 descriptors more than then.
#
#   scripts/soak.sh              # 30 minutes
#   MINUTES=5 scripts/soak.sh    # a shorter look
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
minutes="${MINUTES:-30}"
sample_s="${SAMPLE_S:-30}"
cargo build --release -q -p gait-learner -p gait-actor -p gait-integration-tests --bin gait-learner --bin gait-actor --bin gait-hostile
bin="$CARGO_TARGET_DIR/release"
run="runs/soak-$(date -u +%Y%m%dT%H%M%SZ)"
mkdir -p "$run"
GAIT_TOKEN="$(head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n')"
export GAIT_TOKEN
port="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
metrics_port="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
learner_url="http://127.0.0.1:$port"

pids=()
cleanup() {
  for pid in "${pids[@]}" "${actors[@]:-}"; do
    [ -n "$pid" ] && kill "$pid" 2>/dev/null || true
  done
  wait 2>/dev/null || true
}
trap cleanup EXIT

"$bin/gait-learner" configs/walk_torque_ppo.toml --run-dir "$run/learner" \
  --listen "127.0.0.1:$port" --metrics-listen "127.0.0.1:$metrics_port" \
  --budget-seconds "$(( (minutes + 10) * 60 ))" --quiet > "$run/learner.log" 2>&1 &
learner=$!
pids+=("$learner")
for _ in $(seq 60); do
  curl -sf "http://127.0.0.1:$metrics_port/metrics" > /dev/null && break
  sleep 1
done

actors=()
start_actor() {
  "$bin/gait-actor" --learner "$learner_url" --envs 8 --name "soak-$1" >> "$run/actor-$1.log" 2>&1 &
  actors[$1]=$!
}
for k in 0 1 2 3; do start_actor "$k"; done

"$bin/gait-hostile" --learner "$learner_url" --rounds 0 --pause-s 20 > "$run/hostile.log" 2>&1 &
hostile=$!
pids+=("$hostile")

metric() {  # metric NAME: a Prometheus metric of the learner, summed over its labels
  curl -sf "http://127.0.0.1:$metrics_port/metrics" \
    | awk -v name="$1" '$1 == name || index($1, name "{") == 1 { sum += $2; seen = 1 } END { print seen ? sum : "" }'
}
echo "time_s,rss_kib,open_fds,queue_depth,policy_version,rejected_chunks,actor_restarts" > "$run/samples.csv"
echo "soak: learner $learner_url, $minutes min, samples every $sample_s s in $run/samples.csv"
start=$(date +%s)
next_kill=$((start + 60))
next_sample=$start
restarts=0
while [ $(( $(date +%s) - start )) -lt $((minutes * 60)) ]; do
  now=$(date +%s)
  if ! kill -0 "$learner" 2>/dev/null; then
    echo "soak: the learner died; see $run/learner.log" >&2
    exit 1
  fi
  if [ "$now" -ge "$next_kill" ]; then
    k=$((restarts % 4))
    kill -9 "${actors[$k]}" 2>/dev/null || true
    wait "${actors[$k]}" 2>/dev/null || true
    start_actor "$k"
    restarts=$((restarts + 1))
    next_kill=$((now + 60))
  fi
  if [ "$now" -ge "$next_sample" ]; then
    rss=$(awk '/^VmRSS/ { print $2 }' "/proc/$learner/status")
    fds=$(ls "/proc/$learner/fd" | wc -l)
    echo "$((now - start)),$rss,$fds,$(metric gait_queue_depth),$(metric gait_policy_version),$(metric gait_rejected_chunks_total),$restarts" >> "$run/samples.csv"
    tail -1 "$run/samples.csv"
    next_sample=$((now + sample_s))
  fi
  sleep 1
done
kill "$hostile" 2>/dev/null || true
holes=$(grep -c "| BROKEN |" "$run/hostile.log" || true)
rounds=$(grep -c "published policy finite" "$run/hostile.log" || true)
python3 - "$run/samples.csv" "$holes" "$rounds" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
holes, rounds = int(sys.argv[2]), int(sys.argv[3])
warm = rows[min(2, len(rows) - 1)]  # after a minute of warm-up
middle, end = rows[len(rows) // 2], rows[-1]
print(f"{'':8} {'time_s':>7} {'rss_MiB':>8} {'fds':>5} {'queue':>6} {'version':>8} {'rejected':>9}")
for name, row in [("start", rows[0]), ("warm", warm), ("middle", middle), ("end", end)]:
    print(f"{name:8} {row['time_s']:>7} {int(row['rss_kib']) / 1024:8.1f} {row['open_fds']:>5} "
          f"{row['queue_depth']:>6} {row['policy_version']:>8} {row['rejected_chunks']:>9}")
print(f"hostile rounds: {rounds}, holes found: {holes}")
rss_ok = int(end["rss_kib"]) <= 1.25 * int(warm["rss_kib"]) + 64 * 1024
fds_ok = int(end["open_fds"]) <= int(warm["open_fds"]) + 32
print(f"memory flat: {rss_ok}, descriptors flat: {fds_ok}")
sys.exit(0 if rss_ok and fds_ok and holes == 0 and rounds > 0 else 1)
PY
