#!/usr/bin/env bash
# The test command: installs what is missing, then checks formatting, lints and runs every test.
# The OpenSim agreement tests and the task's checks print their numbers (--show-output).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
scripts/setup.sh
source scripts/env.sh  # again: LIBTORCH exists once setup has installed torch
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
cargo test --workspace --all-targets
cargo test --workspace --doc
# Again, printing the worst cases of the OpenSim agreement, the analyses, the Gymnasium pendulum,
# the built-in walk against normative data and the task's reference, replay and allocation checks
# (compiled and cached: seconds).
for check in opensim_agreement opensim_muscles opensim_thelen opensim_muscle_curves default_muscles analysis normative_walk pendulum; do
  cargo test -p gait-integration-tests --test "$check" -- --show-output --test-threads 1
done
for check in reference_builtin task no_allocation kick; do
  cargo test -p sim-core --test "$check" -- --show-output --test-threads 1
done
