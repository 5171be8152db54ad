//! Property test of the wire boundary (`wire::decode_trajectory`): honest chunks of the actor's
//! own rollout (`gait_actor::Rollout` through `InProcess`) of the torque walk under PPO and the
//! kick under DDPG, damaged at random — any number of any float field set to a hostile value,
//! vectors cut or grown, flags flipped, steps and episode statistics changed, strings replaced.
//! The boundary never panics; it refuses with a message naming a field of the chunk, or it
//! accepts a trajectory whose every number is finite and whose observations lie within the
//! bound. The honest chunks themselves are accepted.

use gait_learner::algo::{AlgorithmConfig, DdpgConfig, NetworkConfig, PpoConfig, build};
use gait_learner::config::ResolvedScenario;
use gait_learner::in_process::{InProcess, InProcessOptions};
use gait_learner::wire::validate::bounds::MAX_OBSERVATION_MAGNITUDE;
use gait_proto::v1::TrajectoryChunk;
use proptest::prelude::*;
use proptest::test_runner::Config;
use sim_core::task::Environment;

/// The fields a refusal may name.
const FIELDS: [&str; 14] = [
    "steps",
    "observations",
    "actions",
    "log_probs",
    "rewards",
    "reward_terms",
    "terminated",
    "truncated",
    "truncated_observations",
    "episodes",
    "env_index",
    "sequence",
    "policy_version",
    "actor_id",
];

/// Honest chunks of `scenario` under `algorithm`, with the actor that made them.
fn honest(scenario: &str, algorithm: AlgorithmConfig) -> (InProcess, Vec<TrajectoryChunk>) {
    let network = NetworkConfig {
        hidden: vec![16, 16],
        ..NetworkConfig::default()
    };
    let env = ResolvedScenario::load(scenario).unwrap().build().unwrap();
    let learner = build(
        algorithm.clone(),
        &network,
        env.observation_size(),
        env.action_space().len(),
        1,
        tch::Device::Cpu,
    );
    let options = InProcessOptions {
        scenario: scenario.into(),
        envs: 2,
        chunk_steps: 32,
        seed: 9,
    };
    let mut actor = InProcess::new(&options, &algorithm, learner.as_ref()).unwrap();
    let mut chunks = Vec::new();
    for _ in 0..4 {
        chunks.extend(actor.collect_chunks());
    }
    (actor, chunks)
}

fn hostile_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(-f32::MAX),
        Just(3e38),
        Just(1e7),
        Just(0.0),
        -1e3..1e3f32,
    ]
}

/// One damage to a chunk.
#[derive(Debug, Clone)]
enum Damage {
    /// Float field `field` (0..6) at a position set to a value.
    Float { field: usize, at: usize, to: f32 },
    /// A vector (0..8) cut or grown by this many entries.
    Length { field: usize, by: i32 },
    /// A flag of `terminated` or `truncated` flipped.
    Flag { truncated: bool, at: usize },
    /// `steps` set.
    Steps(u32),
    /// An episode statistic changed (which, value).
    Episode { which: usize, to: f64 },
    /// The `end` of an episode replaced.
    End(String),
    /// An episode summary added or removed.
    Episodes { add: bool },
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        4 => (0..6usize, any::<usize>(), hostile_f32())
            .prop_map(|(field, at, to)| Damage::Float { field, at, to }),
        1 => (0..8usize, -3..3i32).prop_map(|(field, by)| Damage::Length { field, by }),
        1 => (any::<bool>(), any::<usize>()).prop_map(|(truncated, at)| Damage::Flag { truncated, at }),
        1 => prop_oneof![Just(0u32), Just(1), Just(33), Just(u32::MAX), 0..40u32].prop_map(Damage::Steps),
        1 => (
            0..3usize,
            prop_oneof![Just(f64::NAN), Just(5e299), Just(-1e10), Just(0.0), -1e3..1e3f64]
        )
            .prop_map(|(which, to)| Damage::Episode { which, to }),
        1 => prop_oneof![
            Just("truncated".to_string()),
            Just("pelvis_too_low".to_string()),
            Just(String::new()),
            Just("x".repeat(70)),
            "[a-z_]{1,20}",
        ]
        .prop_map(Damage::End),
        1 => any::<bool>().prop_map(|add| Damage::Episodes { add }),
    ]
}

fn floats(chunk: &mut TrajectoryChunk, field: usize) -> &mut Vec<f32> {
    match field {
        0 => &mut chunk.observations,
        1 => &mut chunk.actions,
        2 => &mut chunk.log_probs,
        3 => &mut chunk.rewards,
        4 => &mut chunk.reward_terms,
        _ => &mut chunk.truncated_observations,
    }
}

fn resize<T: Clone>(values: &mut Vec<T>, by: i32, fill: T) {
    let length = (values.len() as i64 + i64::from(by)).max(0) as usize;
    values.resize(length, fill);
}

fn apply(chunk: &mut TrajectoryChunk, damage: &Damage) {
    match damage {
        Damage::Float { field, at, to } => {
            let values = floats(chunk, *field);
            if !values.is_empty() {
                let i = at % values.len();
                values[i] = *to;
            }
        }
        Damage::Length { field: 6, by } => resize(&mut chunk.terminated, *by, false),
        Damage::Length { field: 7, by } => resize(&mut chunk.truncated, *by, true),
        Damage::Length { field, by } => resize(floats(chunk, *field), *by, 0.5),
        Damage::Flag { truncated, at } => {
            let flags = if *truncated {
                &mut chunk.truncated
            } else {
                &mut chunk.terminated
            };
            if !flags.is_empty() {
                let i = at % flags.len();
                flags[i] = !flags[i];
            }
        }
        Damage::Steps(steps) => chunk.steps = *steps,
        Damage::Episode { which, to } => {
            if let Some(episode) = chunk.episodes.first_mut() {
                match which {
                    0 => episode.total_return = *to,
                    1 => episode.length = to.abs().min(f64::from(u32::MAX)) as u32,
                    _ => {
                        if let Some(term) = episode.term_returns.first_mut() {
                            *term = *to;
                        }
                    }
                }
            }
        }
        Damage::End(end) => {
            if let Some(episode) = chunk.episodes.first_mut() {
                episode.end = end.clone();
            }
        }
        Damage::Episodes { add: true } => {
            let copy = chunk.episodes.first().cloned().unwrap_or_default();
            chunk.episodes.push(copy);
        }
        Damage::Episodes { add: false } => {
            chunk.episodes.pop();
        }
    }
}

fn check(actor: &InProcess, chunk: TrajectoryChunk) -> Result<(), TestCaseError> {
    match actor.decode(chunk) {
        Ok(trajectory) => {
            let parts = trajectory.parts();
            let values = parts
                .observations
                .iter()
                .chain(&parts.actions)
                .chain(&parts.log_probs)
                .chain(&parts.rewards)
                .chain(&parts.reward_terms)
                .chain(&parts.truncated_observations);
            prop_assert!(values.clone().all(|v| v.is_finite()));
            prop_assert!(
                parts
                    .observations
                    .iter()
                    .all(|v| f64::from(v.abs()) <= MAX_OBSERVATION_MAGNITUDE)
            );
            prop_assert!(
                trajectory
                    .episodes()
                    .iter()
                    .all(|e| e.total_return.is_finite() && e.end.len() <= 64)
            );
        }
        Err(rejection) => prop_assert!(
            FIELDS.iter().any(|f| rejection.message.contains(f)),
            "{}",
            rejection.message
        ),
    }
    Ok(())
}

proptest! {
    #![proptest_config(Config { cases: 64, failure_persistence: None, ..Config::default() })]

    #[test]
    fn damaged_chunks_are_refused_by_field_or_decode_finite(
        damages in prop::collection::vec(damage(), 1..4),
        pick in any::<prop::sample::Index>(),
        ddpg in any::<bool>(),
    ) {
        thread_local! {
            static HONEST: [(InProcess, Vec<TrajectoryChunk>); 2] = [
                honest("walk_torque", AlgorithmConfig::Ppo(PpoConfig::default())),
                honest("kick", AlgorithmConfig::Ddpg(DdpgConfig::default())),
            ];
        }
        HONEST.with(|honest| {
            let (actor, chunks) = &honest[usize::from(ddpg)];
            let chunk = chunks[pick.index(chunks.len())].clone();
            prop_assert!(actor.decode(chunk.clone()).is_ok(), "the honest chunk is accepted");
            let mut damaged = chunk;
            for damage in &damages {
                apply(&mut damaged, damage);
            }
            check(actor, damaged)
        })?;
    }
}
