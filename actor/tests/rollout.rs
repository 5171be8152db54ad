//! Chunk assembly on `pendulum` and `walk_torque` with random policies: shapes, truncation
//! records, episode statistics, continuity between chunks, policy versions, spec files.

mod common;

use common::{ddpg_spec, ppo_spec, random_update};
use gait_actor::rollout::build_environments;
use gait_actor::{PolicyNetwork, Rollout};
use gait_proto::v1::{ExperimentSpec, FileContents, TrajectoryChunk};
use sim_core::task::{Environment, TaskEnv, VectorEnv, load_scenario};

/// (observation size, action size, reward terms) of a built-in scenario.
fn sizes(scenario: &str) -> (u32, u32, usize) {
    let env = TaskEnv::new(&load_scenario(scenario).unwrap()).unwrap();
    (
        env.observation_size() as u32,
        env.action_space().len() as u32,
        env.reward_terms().len(),
    )
}

fn policy(spec: &ExperimentSpec, version: u64, seed: u64) -> PolicyNetwork {
    let arch = spec.policy.as_ref().unwrap();
    PolicyNetwork::from_update(arch, &random_update(arch, version, seed)).unwrap()
}

/// Runs `chunks` chunks; returns them per env, in order.
fn collect(rollout: &mut Rollout, chunks: usize) -> Vec<Vec<TrajectoryChunk>> {
    let mut per_env = vec![Vec::new(); rollout.envs()];
    let mut out = Vec::new();
    while per_env[0].len() < chunks {
        rollout.step(&mut out);
        for chunk in out.drain(..) {
            per_env[chunk.env_index as usize].push(chunk);
        }
    }
    per_env
}

/// Every protocol invariant of one env's consecutive chunks; returns (terminated, truncated)
/// step counts.
fn check_chunks(
    chunks: &[TrajectoryChunk],
    obs: usize,
    act: usize,
    terms: usize,
    gaussian: bool,
) -> (usize, usize) {
    let t = chunks[0].steps as usize;
    let (mut terminated_steps, mut truncated_steps) = (0, 0);
    // The episode in progress: (reward sum, length, term sums).
    let mut episode = (0.0f64, 0u32, vec![0.0f64; terms]);
    for (k, c) in chunks.iter().enumerate() {
        assert_eq!(c.sequence, k as u64);
        assert_eq!(c.run_id, chunks[0].run_id);
        assert_eq!(c.steps as usize, t);
        assert_eq!(c.observations.len(), (t + 1) * obs);
        assert_eq!(c.actions.len(), t * act);
        assert_eq!(c.log_probs.len(), if gaussian { t } else { 0 });
        assert_eq!(c.rewards.len(), t);
        assert_eq!(c.reward_terms.len(), t * terms);
        assert_eq!(c.terminated.len(), t);
        assert_eq!(c.truncated.len(), t);
        assert!(c.observations.iter().all(|v| v.is_finite()));
        assert!(c.actions.iter().all(|v| v.is_finite()));
        assert!(c.log_probs.iter().all(|v| v.is_finite()));
        let truncated = c.truncated.iter().filter(|&&d| d).count();
        let terminated = c.terminated.iter().filter(|&&d| d).count();
        assert!(
            c.terminated
                .iter()
                .zip(&c.truncated)
                .all(|(&a, &b)| !(a && b))
        );
        assert_eq!(c.truncated_observations.len(), truncated * obs);
        assert_eq!(c.episodes.len(), truncated + terminated);
        truncated_steps += truncated;
        terminated_steps += terminated;
        if k + 1 < chunks.len() {
            assert_eq!(
                &c.observations[t * obs..],
                &chunks[k + 1].observations[..obs],
                "row T of chunk {k} is row 0 of chunk {}",
                k + 1
            );
        }
        let mut ended = c.episodes.iter();
        for s in 0..t {
            episode.0 += f64::from(c.rewards[s]);
            episode.1 += 1;
            let row = &c.reward_terms[s * terms..(s + 1) * terms];
            for (sum, &v) in episode.2.iter_mut().zip(row) {
                *sum += f64::from(v);
            }
            if c.terminated[s] || c.truncated[s] {
                let stats = ended.next().unwrap();
                assert_eq!(stats.end == "truncated", c.truncated[s]);
                assert!(
                    [
                        "truncated",
                        "pelvis_too_low",
                        "limit_force",
                        "acceleration",
                        "simulator_failure",
                        "task_ended"
                    ]
                    .contains(&stats.end.as_str())
                );
                assert_eq!(stats.length, episode.1);
                let tolerance = 1e-4 * (1.0 + episode.0.abs());
                assert!(
                    (stats.total_return - episode.0).abs() < tolerance,
                    "return {} vs rewards {}",
                    stats.total_return,
                    episode.0
                );
                assert_eq!(stats.term_returns.len(), terms);
                for (a, b) in stats.term_returns.iter().zip(&episode.2) {
                    assert!(
                        (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                        "term return {a} vs {b}"
                    );
                }
                episode = (0.0, 0, vec![0.0; terms]);
            }
        }
        assert!(ended.next().is_none());
    }
    (terminated_steps, truncated_steps)
}

#[test]
fn pendulum_chunks() {
    let (obs, act, terms) = sizes("pendulum");
    assert_eq!((obs, act, terms), (3, 1, 3));
    let spec = ppo_spec("pendulum", obs, act, &[8, 8], 3, 64);
    let mut rollout = Rollout::new(&spec, 3, policy(&spec, 5, 1)).unwrap();
    assert_eq!(rollout.policy_version(), 5);
    let run_ids = rollout.run_ids();
    assert!(run_ids[0] != run_ids[1] && run_ids[1] != run_ids[2] && run_ids[0] != run_ids[2]);
    let per_env = collect(&mut rollout, 10);
    for (i, chunks) in per_env.iter().enumerate() {
        assert_eq!(chunks.len(), 10);
        for c in chunks {
            assert_eq!(
                (c.actor_id, c.env_index, c.policy_version),
                (7, i as u32, 5)
            );
            assert_eq!(c.run_id, run_ids[i]);
        }
        let (terminated, truncated) = check_chunks(chunks, 3, 1, 3, true);
        // 640 steps of a 200-step horizon: truncations at steps 200, 400 and 600.
        assert_eq!((terminated, truncated), (0, 3));
        let all: Vec<bool> = chunks.iter().flat_map(|c| c.truncated.clone()).collect();
        let at: Vec<usize> = (0..all.len()).filter(|&s| all[s]).collect();
        assert_eq!(at, [199, 399, 599]);
        for c in chunks {
            for stats in &c.episodes {
                assert_eq!((stats.length, stats.end.as_str()), (200, "truncated"));
            }
            // The truncated state is a pendulum state (cos² + sin² = 1).
            for row in c.truncated_observations.chunks(3) {
                assert!((row[0] * row[0] + row[1] * row[1] - 1.0).abs() < 1e-5);
            }
        }
    }
}

#[test]
fn walk_torque_chunks_with_truncations_and_terminations() {
    let (obs, act, terms) = sizes("walk_torque");
    let mut spec = ppo_spec("walk_torque", obs, act, &[32, 32], 4, 32);
    // A short horizon, so truncations occur besides falls.
    spec.scenario_toml
        .push_str("\n[episode]\nhorizon_steps = 12\n");
    let mut rollout = Rollout::new(&spec, 4, policy(&spec, 2, 3)).unwrap();
    let per_env = collect(&mut rollout, 8);
    let (mut terminated, mut truncated) = (0, 0);
    for chunks in &per_env {
        let (a, b) = check_chunks(chunks, obs as usize, act as usize, terms, true);
        terminated += a;
        truncated += b;
    }
    assert!(
        truncated > 0 && terminated > 0,
        "{terminated} terminated, {truncated} truncated"
    );
    eprintln!("walk_torque: {terminated} terminations, {truncated} truncations in 1024 steps");
}

#[test]
fn ddpg_chunks_have_no_log_probs_and_start_uniform() {
    let (obs, act, terms) = sizes("pendulum");
    let spec = ddpg_spec("pendulum", obs, act, 2, 50, 100);
    let mut rollout = Rollout::new(&spec, 2, policy(&spec, 1, 4)).unwrap();
    let per_env = collect(&mut rollout, 4);
    for chunks in &per_env {
        check_chunks(chunks, 3, 1, terms, false);
        // The first 100 actions are uniform warm-up draws inside [−1, 1].
        let actions: Vec<f32> = chunks.iter().flat_map(|c| c.actions.clone()).collect();
        assert!(actions[..100].iter().all(|a| (-1.0..=1.0).contains(a)));
    }
}

#[test]
fn a_new_policy_takes_over_at_the_next_chunk() {
    let (obs, act, _) = sizes("pendulum");
    let spec = ppo_spec("pendulum", obs, act, &[8], 2, 10);
    let mut rollout = Rollout::new(&spec, 2, policy(&spec, 1, 1)).unwrap();
    let mut out = Vec::new();
    for _ in 0..4 {
        rollout.step(&mut out);
    }
    rollout.set_policy(policy(&spec, 2, 2)).unwrap();
    assert_eq!(rollout.policy_version(), 1);
    for _ in 0..6 {
        rollout.step(&mut out);
    }
    assert_eq!(out.len(), 2);
    assert!(out.iter().all(|c| c.policy_version == 1 && c.steps == 10));
    // A later one replaces a queued one.
    rollout.set_policy(policy(&spec, 3, 3)).unwrap();
    rollout.set_policy(policy(&spec, 4, 4)).unwrap();
    out.clear();
    for _ in 0..10 {
        rollout.step(&mut out);
    }
    assert_eq!(rollout.policy_version(), 4);
    assert!(out.iter().all(|c| c.policy_version == 4 && c.sequence == 1));
}

#[test]
fn unfit_policies_and_specs_are_refused() {
    let (obs, act, _) = sizes("pendulum");
    let spec = ppo_spec("pendulum", obs, act, &[8], 2, 10);
    let mut rollout = Rollout::new(&spec, 2, policy(&spec, 1, 1)).unwrap();
    // Gaussian exploration without log_std.
    let arch = spec.policy.clone().unwrap();
    let mut update = random_update(&arch, 2, 1);
    update.weights.retain(|t| t.name != "log_std");
    let no_log_std = PolicyNetwork::from_update(&arch, &update).unwrap();
    let error = rollout.set_policy(no_log_std).unwrap_err().to_string();
    assert!(error.contains("log_std"), "{error}");
    // Other sizes than the scenario's.
    let mut wide = spec.clone();
    wide.policy.as_mut().unwrap().observation_size = 4;
    let error = Rollout::new(&wide, 2, policy(&wide, 1, 1))
        .err()
        .unwrap()
        .to_string();
    assert!(error.contains("4 observations"), "{error}");
    let mut no_chunks = spec.clone();
    no_chunks.chunk_steps = 0;
    assert!(Rollout::new(&no_chunks, 2, policy(&spec, 1, 1)).is_err());
    let mut ddpg_with_gaussian = spec.clone();
    ddpg_with_gaussian.algorithm = gait_proto::v1::Algorithm::Ddpg as i32;
    let error = Rollout::new(&ddpg_with_gaussian, 2, policy(&spec, 1, 1))
        .err()
        .unwrap();
    assert!(error.to_string().contains("ALGORITHM_DDPG"), "{error}");
    let mut bad_toml = spec.clone();
    bad_toml.scenario_toml.push_str("\nunknown_key = 1\n");
    assert!(Rollout::new(&bad_toml, 2, policy(&spec, 1, 1)).is_err());
}

#[test]
fn spec_files_replace_the_model_source() {
    let (obs, act, _) = sizes("walk_muscle");
    let builtin = ppo_spec("walk_muscle", obs, act, &[8], 2, 10);
    let mut from_file = builtin.clone();
    from_file.scenario_toml = from_file
        .scenario_toml
        .replace("source = \"default\"", "source = \"bodies/human.toml\"");
    assert!(from_file.scenario_toml.contains("bodies/human.toml"));
    from_file.files = vec![
        FileContents {
            path: "bodies/human.toml".into(),
            text: include_str!("../../sim-core/models/gait9dof.toml").into(),
        },
        FileContents {
            path: "notes/unused.txt".into(),
            text: "not named by the scenario".into(),
        },
    ];
    let a = VectorEnv::new(build_environments(&builtin, 2).unwrap(), 1, 2);
    let b = VectorEnv::new(build_environments(&from_file, 2).unwrap(), 1, 2);
    assert_eq!(a.observations, b.observations);
    // Without the file the path does not exist.
    let mut missing = from_file.clone();
    missing.files.clear();
    assert!(build_environments(&missing, 1).is_err());
}
