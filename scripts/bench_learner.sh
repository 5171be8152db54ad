#!/usr/bin/env bash
# Learner samples/s per update, before and after, in one run on this machine:
# learner/benches/update.rs (PPO and DDPG on recorded torque-walk chunks, 2×256 and 2×512) is
# run against the learner at BASELINE (default f622526, the learner before issue 14's work) and
# at this working tree, with 1 and 2 libtorch threads, and each case's ratio after / before is
# printed. The baseline is built in a temporary git worktree with its own build cache
# ($GAIT_CACHE_DIR/baseline-target, seeded from the main one). Nothing else should run meanwhile.
#   SECONDS_PER_CASE  timed seconds per case after one warm-up update (default 10)
#   THREADS           libtorch intra-op thread counts to try (default "1 2")
#   FILTER            only cases whose name contains it (e.g. ppo-512)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
baseline="${BASELINE:-f622526}"
seconds="${SECONDS_PER_CASE:-10}"
threads="${THREADS:-1 2}"
filter=()
if [ -n "${FILTER:-}" ]; then filter=(--filter "$FILTER"); fi
work="$(mktemp -d)"
cleanup() {
  git worktree remove --force "$work/base" >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT
git worktree add --detach -q "$work/base" "$baseline"
mkdir -p "$work/base/learner/benches"
cp learner/benches/update.rs "$work/base/learner/benches/update.rs"
if ! grep -q '^name = "update"' "$work/base/learner/Cargo.toml"; then
  printf '\n[[bench]]\nname = "update"\nharness = false\n' >> "$work/base/learner/Cargo.toml"
fi
base_target="$GAIT_CACHE_DIR/baseline-target"
if [ ! -d "$base_target" ]; then
  echo "seeding the baseline's build cache $base_target from $CARGO_TARGET_DIR"
  cp -a "$CARGO_TARGET_DIR" "$base_target"
fi
echo "building the baseline ($baseline) and this tree"
(cd "$work/base" && CARGO_TARGET_DIR="$base_target" cargo bench -q -p gait-learner --bench update --no-run 2>/dev/null)
cargo bench -q -p gait-learner --bench update --no-run 2>/dev/null
for n in $threads; do
  (cd "$work/base" && CARGO_TARGET_DIR="$base_target" \
    cargo bench -q -p gait-learner --bench update -- --seconds "$seconds" --threads "$n" "${filter[@]}") \
    > "$work/before-$n.txt"
  cargo bench -q -p gait-learner --bench update -- --seconds "$seconds" --threads "$n" "${filter[@]}" \
    > "$work/after-$n.txt"
done
python3 - "$work" "$baseline" $threads <<'PY'
import sys
work, baseline, threads = sys.argv[1], sys.argv[2], sys.argv[3:]

def rows(path):
    table = {}
    for line in open(path):
        parts = line.split()
        if len(parts) >= 5 and parts[0][:3] in ("ppo", "ddp") and parts[1].isdigit():
            phases = line.split("|", 1)[1].strip() if "|" in line else ""
            table[parts[0]] = (float(parts[2]), float(parts[3]), phases)
    return table

print(f"learner samples/s per update: before = {baseline}, after = this tree")
print(f"{'case':<9} {'threads':>7} {'before':>10} {'after':>10} {'ratio':>7}  after's phases")
for n in threads:
    before, after = rows(f"{work}/before-{n}.txt"), rows(f"{work}/after-{n}.txt")
    for case, (rate, _, phases) in after.items():
        old = before.get(case, (float("nan"),))[0]
        print(f"{case:<9} {n:>7} {old:>10.0f} {rate:>10.0f} {rate / old:>6.2f}×  {phases}")
print("samples/s: PPO batch steps × epochs, DDPG gradient steps × batch size, per second of update")
PY
