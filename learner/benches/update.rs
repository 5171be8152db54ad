//! Learner samples/s per update, PPO and DDPG at 2×256 and 2×512, on real torque-walk chunks.
//!
//! The chunks are recorded once from the actor's own rollout (`gait_learner::in_process`, the
//! code every `gait-actor` runs) and replayed into the algorithm with the learner's current
//! policy version, so nothing is stale and only the update is timed. PPO: samples/s =
//! batch steps × epochs / update wall time (gradient passes over the batch per second); DDPG:
//! gradient steps × batch size / update wall time, and gradient steps/s. Beside the rate, the
//! update's own phase timings (the `*_seconds` entries of its metrics) as shares of its time.
//!
//! `scripts/bench_learner.sh` runs this file against the learner at a baseline revision and at
//! the working tree in one go (it uses only the API both have) and prints the ratio.
//!
//! ```text
//! cargo bench -p gait-learner --bench update -- [--seconds S] [--filter ppo-512] [--threads N]
//! ```

use std::time::Instant;

use gait_learner::algo::{Algorithm, AlgorithmConfig, build};
use gait_learner::config::ExperimentConfig;
use gait_learner::in_process::{InProcess, InProcessOptions};
use gait_proto::v1::TrajectoryChunk;
use sim_core::task::Environment;

/// Environments of the recording actor (the walk configs' `envs_per_actor`).
const ENVS: u32 = 16;

/// One configuration to time.
struct Case {
    name: String,
    config: ExperimentConfig,
}

fn cases(filter: Option<&str>) -> Vec<Case> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs");
    let mut cases = Vec::new();
    for algorithm in ["ppo", "ddpg"] {
        let path = format!("{root}/walk_torque_{algorithm}.toml");
        let base = ExperimentConfig::read(std::path::Path::new(&path))
            .unwrap_or_else(|e| panic!("{path}: {e}"));
        for width in [256, 512] {
            let name = format!("{algorithm}-{width}");
            if filter.is_some_and(|f| !name.contains(f)) {
                continue;
            }
            let mut config = base.clone();
            config.network.hidden = vec![width, width];
            cases.push(Case { name, config });
        }
    }
    cases
}

/// Chunks of one actor, recorded with the algorithm's initial policy.
fn record(
    case: &Case,
    algorithm: &dyn Algorithm,
    steps: usize,
) -> (InProcess, Vec<TrajectoryChunk>) {
    let options = InProcessOptions {
        scenario: case.config.experiment.scenario.clone(),
        envs: ENVS,
        chunk_steps: case.config.experiment.chunk_steps,
        seed: 1,
    };
    let mut actor = InProcess::new(&options, &case.config.algorithm(), algorithm)
        .unwrap_or_else(|e| panic!("{}: {e}", case.name));
    let mut chunks = Vec::new();
    let per_round = (ENVS * case.config.experiment.chunk_steps) as usize;
    while chunks.len() * per_round / (ENVS as usize) < steps {
        chunks.extend(actor.collect_chunks());
    }
    (actor, chunks)
}

/// Ingests recorded chunks (cycling from `next`) as the current policy version's until the
/// algorithm is ready.
fn fill(
    actor: &InProcess,
    algorithm: &mut dyn Algorithm,
    chunks: &[TrajectoryChunk],
    next: &mut usize,
) {
    while !algorithm.ready() {
        let mut chunk = chunks[*next % chunks.len()].clone();
        *next += 1;
        chunk.policy_version = algorithm.version();
        let trajectory = actor
            .decode(chunk)
            .expect("recorded chunks pass the boundary");
        algorithm.ingest(trajectory);
    }
}

/// Times updates for `seconds` (after one warm-up update; at least `min_updates`) and prints
/// one row.
fn run(case: &Case, seconds: f64, min_updates: usize) {
    let config = case.config.algorithm();
    let mut algorithm = build(
        config.clone(),
        &case.config.network,
        observation_size(case),
        action_size(case),
        0,
        tch::Device::Cpu,
    );
    let record_steps = match &config {
        AlgorithmConfig::Ppo(ppo) => ppo.batch_steps,
        AlgorithmConfig::Ddpg(ddpg) => ddpg.learning_starts + 4096,
    };
    let (actor, chunks) = record(case, algorithm.as_ref(), record_steps);
    let mut next = 0;
    fill(&actor, algorithm.as_mut(), &chunks, &mut next);
    algorithm.update();
    let (mut updates, mut samples, mut gradient_steps, mut busy) = (0usize, 0usize, 0usize, 0.0);
    let mut phases: Vec<(&'static str, f64)> = Vec::new();
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds || updates < min_updates {
        fill(&actor, algorithm.as_mut(), &chunks, &mut next);
        let stats = algorithm.update();
        updates += 1;
        gradient_steps += stats.gradient_steps;
        busy += stats.seconds;
        samples += match &config {
            AlgorithmConfig::Ppo(ppo) => stats.samples * ppo.epochs,
            AlgorithmConfig::Ddpg(_) => stats.samples,
        };
        for (name, value) in stats.metrics() {
            if name.ends_with("_seconds") && name != "update_seconds" {
                match phases.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, sum)) => *sum += value,
                    None => phases.push((name, value)),
                }
            }
        }
    }
    let shares: Vec<String> = phases
        .iter()
        .map(|(name, sum)| {
            let phase = name.trim_end_matches("_seconds");
            format!("{phase} {:.0}%", 100.0 * sum / busy)
        })
        .collect();
    println!(
        "{:<9} {:>8} {:>12.0} {:>14.1} {:>10.3}  | {}",
        case.name,
        updates,
        samples as f64 / busy,
        gradient_steps as f64 / busy,
        busy / updates as f64,
        shares.join(", ")
    );
}

fn observation_size(case: &Case) -> usize {
    environment(case).observation_size()
}

fn action_size(case: &Case) -> usize {
    environment(case).action_space().len()
}

fn environment(case: &Case) -> sim_core::task::TaskEnv {
    gait_learner::config::ResolvedScenario::load(&case.config.experiment.scenario)
        .and_then(|s| s.build())
        .unwrap_or_else(|e| panic!("{}: {e}", case.name))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    // `cargo bench` passes --bench; `cargo test --all-targets` runs this without it: then one
    // update of each 2×256 case checks that the bench still works.
    let timing = args.iter().any(|a| a == "--bench");
    let seconds: f64 = match value("--seconds") {
        Some(s) => s.parse().expect("--seconds S"),
        None if timing => 10.0,
        None => 0.0,
    };
    let min_updates = if timing { 2 } else { 1 };
    let filter = value("--filter").or_else(|| (!timing).then(|| "256".to_string()));
    if let Some(threads) = value("--threads") {
        tch::set_num_threads(threads.parse().expect("--threads N"));
    }
    println!(
        "libtorch intra-op threads {}; {seconds} s per case after one warm-up update",
        tch::get_num_threads()
    );
    println!(
        "{:<9} {:>8} {:>12} {:>14} {:>10}  | phases (share of update time)",
        "case", "updates", "samples/s", "grad_steps/s", "update_s"
    );
    for case in cases(filter.as_deref()) {
        run(&case, seconds, min_updates);
    }
}
