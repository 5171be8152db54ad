//! Learning in CI: PPO learns Gymnasium's Pendulum-v1 through the real processes and gRPC.
//!
//! `gait train configs/pendulum_ppo.toml --actors 2` (the repository's tuned config: 2 actors ×
//! 4 environments, chunks of 512 steps, 4096-step batches, 2×64 tanh) runs twice in the
//! profile of the tests: once to a budget of 1 env step, which ends the run on its first chunk
//! before any update (the final checkpoint holds the untrained policy, version 0), and once to
//! [`TRAINED_BUDGET`] env steps. `gait eval --checkpoint RUN` (the run's best checkpoint) then
//! runs the same
//! [`EPISODES`] deterministic episodes (seed [`EVAL_SEED`]) with each policy, from its
//! checkpoint, and the test asserts:
//!
//! - the untrained policy's mean return is at most [`UNTRAINED_CEILING`]: the check
//!   discriminates (a policy that never learned cannot pass it by luck of the episodes);
//! - the trained policy's mean return is at least [`LEARNED_FLOOR`]; a broken gradient, value
//!   target, advantage, normaliser, policy publication, chunk layout or checkpoint stays near the
//!   untrained return and fails.
//!
//! Measured on the 2-core development VM in the debug profile on 2026-12-21 (`cargo test`; the
//! README's table of checks has the release runs to 1 M steps, −150.7 over 100 episodes):
//!
//! - untrained policy: −1173.3 in all three runs (its weights come from the config's seed, the
//!   episodes from the evaluation seed); the 1-step run (512 env steps, one chunk) takes
//!   1.2–1.6 s;
//! - trained, config seed 0, three runs: −132.1, −131.2, −128.2 after 150,016 env steps
//!   (36 updates, mean policy lag 4.3); `gait train` 55.8–60.8 s, the whole test 59.5–64.9 s
//!   (98 s the first time, about 36 s of which `common::gait()` spent rebuilding the debug
//!   binaries); a fourth run while another 2-actor training shared the two cores: −131.8,
//!   `gait train` 51.2 s;
//! - the learning curve, checkpoints every 4 updates evaluated the same way (config seeds 1
//!   and 2): −1081 / −1132 at 16k env steps, −703 / −596 at 49k, −594 / −509 at 66k, −160 /
//!   −181 at 82k, −140 / −140 at 98k, then −128 to −141 to the end (−131.8 / −127.9 at 150k).
//!
//! So [`LEARNED_FLOOR`] −250 sits about 120 below every trained return, which each run reached
//! by 82k–98k env steps, and 920 above the untrained one: a run that needs 1.5 times the steps
//! still passes (the curve at 100k: −140), one that learns nothing or needs about 2.3 times the
//! steps (the curve at 66k: −509 to −594) fails. [`UNTRAINED_CEILING`] −900 is 270 above the
//! untrained return.
//!
//! The wall time, env steps, updates, mean policy lag and both returns are printed
//! (`cargo test -p gait-integration-tests --test learning -- --nocapture`).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The tuned Pendulum-v1 PPO config (in-process it passes −200 by about 100k env steps).
const CONFIG: &str = "configs/pendulum_ppo.toml";
/// Env steps of the trained run (`gait train --budget`).
const TRAINED_BUDGET: &str = "150k";
/// Episodes of each evaluation (Pendulum-v1: 200 steps each).
const EPISODES: &str = "20";
/// Seed of the evaluation episodes, the same for both policies.
const EVAL_SEED: &str = "7";
/// Lowest mean return of the trained policy that passes.
const LEARNED_FLOOR: f64 = -250.0;
/// Highest mean return of the untrained policy: it must be far from the learned one.
const UNTRAINED_CEILING: f64 = -900.0;
/// How long one `gait train` may take before the test stops it and fails (a hang guard, well
/// above the measured times).
const TRAIN_DEADLINE: Duration = Duration::from_secs(300);

/// A finished `gait train` run and its final counters (`learner_state.json` of its newest
/// checkpoint).
struct TrainingRun {
    /// The run directory.
    dir: PathBuf,
    /// Wall time of `gait train`, s.
    seconds: f64,
    /// Environment steps the learner used.
    env_steps: u64,
    /// PPO updates.
    updates: u64,
    /// Mean policy lag of the accepted chunks, versions.
    mean_policy_lag: f64,
}

/// Runs `gait train CONFIG --actors 2 --budget BUDGET` into `run`; panics with its output when it
/// fails or outlasts [`TRAIN_DEADLINE`].
fn train(gait: &Path, run: &Path, budget: &str) -> TrainingRun {
    let log = run.with_extension("log");
    let started = Instant::now();
    let mut training = Command::new(gait)
        .arg("train")
        .arg(common::repo_root().join(CONFIG))
        .args(["--actors", "2", "--budget", budget, "--run-dir"])
        .arg(run)
        .env_remove("GAIT_TOKEN")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("gait train starts");
    let status = loop {
        if let Some(status) = training.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > TRAIN_DEADLINE {
            // SIGTERM: gait train stops its learner and actors before it exits.
            let _ = Command::new("kill").arg(training.id().to_string()).status();
            let _ = training.wait();
            panic!(
                "gait train --budget {budget} ran past {TRAIN_DEADLINE:?}:\n{}",
                std::fs::read_to_string(&log).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let seconds = started.elapsed().as_secs_f64();
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(
        status.success(),
        "gait train --budget {budget}: {status}\n{stderr}"
    );
    let state = newest_state(run);
    let count = |key: &str| {
        state[key]
            .as_u64()
            .unwrap_or_else(|| panic!("{key}: {state}"))
    };
    let accepted_chunks = count("accepted_chunks");
    TrainingRun {
        dir: run.to_path_buf(),
        seconds,
        env_steps: count("env_steps"),
        updates: count("updates"),
        mean_policy_lag: count("policy_lag_sum") as f64 / accepted_chunks.max(1) as f64,
    }
}

/// The training state of the run's newest checkpoint (`checkpoints/<version>/learner_state.json`).
fn newest_state(run: &Path) -> serde_json::Value {
    let newest = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join("learner_state.json").is_file())
        .max()
        .unwrap_or_else(|| panic!("no checkpoint in {}", run.display()));
    let text = std::fs::read_to_string(newest.join("learner_state.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The mean return of `gait eval --checkpoint RUN` over [`EPISODES`] episodes, parsed from its
/// `mean episode … mean return X` line; the run's best checkpoint (`checkpoints/best/`, which
/// the learner judged) must be the one evaluated.
fn mean_return(gait: &Path, run: &Path) -> f64 {
    let output = Command::new(gait)
        .args([
            "eval",
            "--episodes",
            EPISODES,
            "--seed",
            EVAL_SEED,
            "--checkpoint",
        ])
        .arg(run)
        .output()
        .expect("gait eval runs");
    let stdout = common::stdout(&output);
    assert!(
        output.status.success(),
        "gait eval --checkpoint {}:\n{stdout}\n{}",
        run.display(),
        common::stderr(&output)
    );
    assert!(
        stdout.contains("using the best checkpoint"),
        "gait eval takes the run's best checkpoint, judged by the learner:\n{stdout}"
    );
    stdout
        .lines()
        .filter(|line| line.starts_with("mean episode"))
        .find_map(|line| line.split("mean return ").nth(1))
        .and_then(|value| value.trim().parse().ok())
        .unwrap_or_else(|| panic!("no mean return in gait eval's output:\n{stdout}"))
}

#[test]
fn ppo_learns_pendulum_through_grpc() {
    let started = Instant::now();
    let gait = common::gait();
    let built = started.elapsed().as_secs_f64();
    let dir = common::scratch("pendulum");

    let untrained = train(&gait, &dir.join("untrained"), "1");
    assert_eq!(
        untrained.updates, 0,
        "the 1-step run must end before any update"
    );
    let untrained_return = mean_return(&gait, &untrained.dir);

    let trained = train(&gait, &dir.join("trained"), TRAINED_BUDGET);
    let trained_return = mean_return(&gait, &trained.dir);

    println!(
        "untrained (policy version 0): mean return {untrained_return:.1} over {EPISODES} \
         episodes; gait train {:.1} s, {} env steps",
        untrained.seconds, untrained.env_steps
    );
    println!(
        "trained: mean return {trained_return:.1} over {EPISODES} episodes; gait train \
         {:.1} s, {} env steps, {} updates, mean policy lag {:.2}",
        trained.seconds, trained.env_steps, trained.updates, trained.mean_policy_lag
    );
    println!(
        "learning check: {:.1} s in all, {built:.1} s of them building gait (floor \
         {LEARNED_FLOOR}, untrained ceiling {UNTRAINED_CEILING})",
        started.elapsed().as_secs_f64()
    );
    assert!(
        untrained_return <= UNTRAINED_CEILING,
        "the untrained policy returns {untrained_return:.1}, above {UNTRAINED_CEILING}: the \
         check no longer tells learning apart"
    );
    assert!(
        trained_return >= LEARNED_FLOOR,
        "PPO did not learn Pendulum-v1 through gRPC: mean return {trained_return:.1} after {} \
         env steps (floor {LEARNED_FLOOR}; untrained {untrained_return:.1}); runs in {}",
        trained.env_steps,
        dir.display()
    );
    let _ = std::fs::remove_dir_all(dir);
}
