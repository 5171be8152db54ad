//! Validation of incoming trajectory chunks against the experiment spec: shapes, finite
//! numbers, values within the bounds the spec implies ([`bounds`]), episode statistics that
//! fit the steps (`episodes`), a registered actor, a known run whose sequence numbers follow
//! each other across streams, a policy version not from the future. A failure says which field
//! is wrong, what was expected and what came, and carries the gRPC code the stream ends with.

use gait_proto::chunk::{ChunkLayout, ChunkOrigin};
use gait_proto::credential::ACTOR_SECRET_METADATA;
use gait_proto::v1::TrajectoryChunk;
use sim_core::task::Environment;

use crate::algo::AlgorithmConfig;

pub mod bounds;
mod episodes;

pub use bounds::ChunkBounds;

/// What every chunk of the experiment must look like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkShape {
    /// Sizes of the chunk's fields ([`gait_proto::chunk`]).
    pub layout: ChunkLayout,
    /// Steps per chunk (T); actors may cut a chunk short at a policy change, so 1..=T.
    pub chunk_steps: u32,
}

/// Everything a chunk of the experiment is checked against: its shape and the bounds of its
/// numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkSpec {
    /// Field sizes and steps.
    pub shape: ChunkShape,
    /// Value bounds.
    pub bounds: ChunkBounds,
}

impl ChunkSpec {
    /// The spec of chunks of `chunk_steps` steps of `env`'s scenario, learnt by `algorithm`.
    pub fn new(env: &dyn Environment, algorithm: &AlgorithmConfig, chunk_steps: u32) -> Self {
        Self {
            shape: ChunkShape {
                layout: ChunkLayout {
                    observation_size: env.observation_size(),
                    action_size: env.action_space().len(),
                    reward_terms: env.reward_terms().len(),
                    log_probs: algorithm.behaviour_log_probs(),
                },
                chunk_steps,
            },
            bounds: ChunkBounds::new(env, algorithm),
        }
    }
}

/// Why a chunk was rejected (the label of `rejected_chunks_total{reason}`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Reason {
    /// `actor_id` is not a live registration of this learner (never registered, expired, or
    /// before a restart).
    UnknownActor,
    /// The call's `x-gait-actor-secret` is missing or not the secret of the chunk's actor.
    ActorSecret,
    /// A chunk of another actor than the stream's first chunk.
    ActorMismatch,
    /// `env_index` beyond the environments granted to the actor.
    EnvIndex,
    /// The first chunk of a `run_id` does not have sequence 0, or the run does not fit its
    /// environment index.
    UnknownRun,
    /// The sequence number is one already accepted in the run (a replayed chunk).
    Replayed,
    /// The sequence number skips chunks of the run.
    SequenceGap,
    /// `steps` is 0 or more than the spec's chunk length.
    Steps,
    /// A vector's length does not match the spec.
    Shape,
    /// A number is NaN or infinite.
    NonFinite,
    /// Both terminated and truncated at one step.
    Flags,
    /// An observation beyond [`bounds::MAX_OBSERVATION_MAGNITUDE`].
    ObservationBound,
    /// An action beyond what the exploration can draw.
    ActionBound,
    /// A log-probability no Gaussian of the action dimension gives.
    LogProbBound,
    /// A reward term outside its range.
    RewardTermBound,
    /// A reward that is not the combination of its terms.
    RewardMismatch,
    /// Not one episode summary per step that ended an episode.
    EpisodeCount,
    /// An episode's `end` that does not name how its step ended.
    EpisodeEnd,
    /// An episode's `length` beyond the horizon or at odds with the chunk.
    EpisodeLength,
    /// An episode's returns beyond length × their range or at odds with each other.
    EpisodeReturn,
    /// `policy_version` newer than the learner's.
    FutureVersion,
    /// The message could not be decoded or is larger than the limit.
    Decode,
}

impl Reason {
    /// Every reason, in label order of the metrics.
    pub const ALL: [Reason; 22] = [
        Reason::UnknownActor,
        Reason::ActorSecret,
        Reason::ActorMismatch,
        Reason::EnvIndex,
        Reason::UnknownRun,
        Reason::Replayed,
        Reason::SequenceGap,
        Reason::Steps,
        Reason::Shape,
        Reason::NonFinite,
        Reason::Flags,
        Reason::ObservationBound,
        Reason::ActionBound,
        Reason::LogProbBound,
        Reason::RewardTermBound,
        Reason::RewardMismatch,
        Reason::EpisodeCount,
        Reason::EpisodeEnd,
        Reason::EpisodeLength,
        Reason::EpisodeReturn,
        Reason::FutureVersion,
        Reason::Decode,
    ];

    /// Label for metrics.
    pub fn label(self) -> &'static str {
        match self {
            Self::UnknownActor => "unknown_actor",
            Self::ActorSecret => "actor_secret",
            Self::ActorMismatch => "actor_mismatch",
            Self::EnvIndex => "env_index",
            Self::UnknownRun => "unknown_run",
            Self::Replayed => "replayed",
            Self::SequenceGap => "sequence_gap",
            Self::Steps => "steps",
            Self::Shape => "shape",
            Self::NonFinite => "non_finite",
            Self::Flags => "flags",
            Self::ObservationBound => "observation_bound",
            Self::ActionBound => "action_bound",
            Self::LogProbBound => "log_prob_bound",
            Self::RewardTermBound => "reward_term_bound",
            Self::RewardMismatch => "reward_mismatch",
            Self::EpisodeCount => "episode_count",
            Self::EpisodeEnd => "episode_end",
            Self::EpisodeLength => "episode_length",
            Self::EpisodeReturn => "episode_return",
            Self::FutureVersion => "future_version",
            Self::Decode => "decode",
        }
    }
}

/// A rejected chunk: why, and a message naming the field, the expected and the received.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rejection {
    /// The reason.
    pub reason: Reason,
    /// For people.
    pub message: String,
}

impl Rejection {
    fn new(reason: Reason, message: String) -> Self {
        Self { reason, message }
    }
}

/// Checks what a chunk holds against the spec: its shape (`check_shape`), then the bounds
/// of its numbers, its episode summaries against its steps, and its rewards and returns
/// against their terms. Pure: it needs no learner state.
pub fn check_contents(spec: &ChunkSpec, chunk: &TrajectoryChunk) -> Result<(), Rejection> {
    check_shape(&spec.shape, chunk)?;
    bounds::check_steps(&spec.bounds, chunk)?;
    let ends = episodes::check_ends(&spec.bounds, chunk)?;
    bounds::check_rewards(&spec.bounds, chunk, &ends.unrewarded)?;
    episodes::check_returns(&spec.bounds, chunk, &ends)
}

/// Checks a chunk's step count, vector lengths, finite values, flags and the size of its
/// episode summaries.
fn check_shape(shape: &ChunkShape, chunk: &TrajectoryChunk) -> Result<(), Rejection> {
    let t = chunk.steps as usize;
    if chunk.steps == 0 || chunk.steps > shape.chunk_steps {
        return Err(Rejection::new(
            Reason::Steps,
            format!(
                "steps: expected 1..={}, got {}",
                shape.chunk_steps, chunk.steps
            ),
        ));
    }
    let layout = &shape.layout;
    for length in layout.field_lengths(chunk) {
        if length.expected != length.got {
            return Err(Rejection::new(
                Reason::Shape,
                format!(
                    "{}: expected {} values ({}, steps = {t}, observation size {}, action size \
                     {}, {} reward terms), got {}",
                    length.field,
                    length.expected,
                    length.rule,
                    layout.observation_size,
                    layout.action_size,
                    layout.reward_terms,
                    length.got
                ),
            ));
        }
    }
    let floats: [(&str, &[f32]); 6] = [
        ("observations", &chunk.observations),
        ("actions", &chunk.actions),
        ("log_probs", &chunk.log_probs),
        ("rewards", &chunk.rewards),
        ("reward_terms", &chunk.reward_terms),
        ("truncated_observations", &chunk.truncated_observations),
    ];
    for (field, values) in floats {
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Rejection::new(
                Reason::NonFinite,
                format!("{field}[{i}]: expected a finite number, got {}", values[i]),
            ));
        }
    }
    if let Some(i) = (0..t).find(|&i| chunk.terminated[i] && chunk.truncated[i]) {
        return Err(Rejection::new(
            Reason::Flags,
            format!("terminated[{i}] and truncated[{i}]: expected at most one, got both"),
        ));
    }
    for (k, episode) in chunk.episodes.iter().enumerate() {
        if episode.term_returns.len() != layout.reward_terms {
            return Err(Rejection::new(
                Reason::Shape,
                format!(
                    "episodes[{k}].term_returns: expected {} values, got {}",
                    layout.reward_terms,
                    episode.term_returns.len()
                ),
            ));
        }
        let values = std::iter::once(&episode.total_return).chain(&episode.term_returns);
        if let Some(v) = values.into_iter().find(|v| !v.is_finite()) {
            return Err(Rejection::new(
                Reason::NonFinite,
                format!("episodes[{k}]: expected finite returns, got {v}"),
            ));
        }
    }
    Ok(())
}

/// Checks that the chunk's policy version is not newer than the learner's.
pub fn check_version(chunk: &ChunkOrigin, current: u64) -> Result<(), Rejection> {
    if chunk.policy_version > current {
        return Err(Rejection::new(
            Reason::FutureVersion,
            format!(
                "policy_version: expected at most the learner's current version {current}, got {}",
                chunk.policy_version
            ),
        ));
    }
    Ok(())
}

/// The runs of one registration, across all its streams: one run per environment index, its
/// first chunk with sequence 0 and each next chunk with the last one's sequence plus 1, so a
/// chunk replayed (in any stream) or one after a gap is refused. Holds one entry per
/// environment granted, no more.
#[derive(Debug)]
pub struct RunLedger {
    /// Per environment index, its run: (run_id, last accepted sequence).
    runs: Vec<Option<(u64, u64)>>,
}

impl RunLedger {
    /// The ledger of an actor granted `envs` environments, no run started.
    pub fn new(envs: u32) -> Self {
        Self {
            runs: vec![None; envs as usize],
        }
    }

    /// Checks the chunk's run and sequence without recording it (the environment index is
    /// checked against the grant first: [`check_env_index`]).
    pub fn check(&self, chunk: &ChunkOrigin) -> Result<(), Rejection> {
        let run = chunk.run_id;
        let current = self.runs.get(chunk.env_index as usize).copied().flatten();
        match current {
            None if chunk.sequence != 0 => Err(Rejection::new(
                Reason::UnknownRun,
                format!(
                    "run_id {run:#x}: unknown to this learner for env_index {}: expected its \
                     first chunk (sequence 0), got sequence {}",
                    chunk.env_index, chunk.sequence
                ),
            )),
            None => match self.runs.iter().flatten().find(|(id, _)| *id == run) {
                Some(_) => Err(Rejection::new(
                    Reason::UnknownRun,
                    format!(
                        "run_id {run:#x}: already runs on another env_index than {}",
                        chunk.env_index
                    ),
                )),
                None => Ok(()),
            },
            Some((id, _)) if id != run => Err(Rejection::new(
                Reason::UnknownRun,
                format!(
                    "run_id {run:#x}: env_index {} carries run {id:#x} (one run per \
                     environment and registration)",
                    chunk.env_index
                ),
            )),
            Some((_, last)) if chunk.sequence <= last => Err(Rejection::new(
                Reason::Replayed,
                format!(
                    "sequence of run_id {run:#x}: expected {}, got {} (a chunk already \
                     accepted)",
                    last.saturating_add(1),
                    chunk.sequence
                ),
            )),
            Some((_, last)) if chunk.sequence - last > 1 => Err(Rejection::new(
                Reason::SequenceGap,
                format!(
                    "sequence of run_id {run:#x}: expected {}, got {} ({} chunks missing)",
                    last + 1,
                    chunk.sequence,
                    chunk.sequence - last - 1
                ),
            )),
            Some(_) => Ok(()),
        }
    }

    /// Records an accepted chunk (one that passed [`Self::check`]).
    pub fn record(&mut self, chunk: &ChunkOrigin) {
        if let Some(slot) = self.runs.get_mut(chunk.env_index as usize) {
            *slot = Some((chunk.run_id, chunk.sequence));
        }
    }
}

/// Checks the chunk's environment index against the environments granted to its actor.
pub fn check_env_index(chunk: &TrajectoryChunk, envs: u32) -> Result<(), Rejection> {
    if chunk.env_index >= envs {
        return Err(Rejection::new(
            Reason::EnvIndex,
            format!(
                "env_index: expected less than the {envs} environments granted to actor {}, got {}",
                chunk.actor_id, chunk.env_index
            ),
        ));
    }
    Ok(())
}

/// The rejection of a chunk whose actor is not registered.
pub fn unknown_actor(actor_id: u64) -> Rejection {
    Rejection::new(
        Reason::UnknownActor,
        format!(
            "actor_id: expected a live registration of this learner, got {actor_id} (it expired \
             or the learner restarted: register again)"
        ),
    )
}

/// The rejection of a call whose `x-gait-actor-secret` is missing or not actor `actor_id`'s.
pub fn wrong_secret(actor_id: u64, presented: bool) -> Rejection {
    let what = if presented {
        "is not the secret of"
    } else {
        "is missing: it must carry the secret Register handed"
    };
    Rejection::new(
        Reason::ActorSecret,
        format!("{ACTOR_SECRET_METADATA} metadata {what} actor {actor_id}"),
    )
}

/// The rejection of a chunk of actor `got` in a stream of actor `stream`'s chunks.
pub fn actor_mismatch(stream: u64, got: u64) -> Rejection {
    Rejection::new(
        Reason::ActorMismatch,
        format!(
            "actor_id: expected {stream}, the actor of this stream's secret and first chunk, got \
             {got}"
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_proto::v1::EpisodeStats;
    use sim_core::task::pendulum::{HORIZON_STEPS, Pendulum};

    /// Pendulum chunks of at most 4 steps under PPO.
    fn spec() -> ChunkSpec {
        ChunkSpec::new(&Pendulum::new(), &AlgorithmConfig::default(), 4)
    }

    /// Each step's angle, speed and torque cost.
    const TERMS: [f32; 3] = [-0.5, -0.1, -0.001];

    /// The reward of a step of [`TERMS`].
    fn reward() -> f32 {
        TERMS.iter().map(|&t| f64::from(t)).sum::<f64>() as f32
    }

    /// A chunk of `steps` steps whose last one truncates an episode of the horizon's length.
    fn honest(steps: usize) -> TrajectoryChunk {
        let mut truncated = vec![false; steps];
        truncated[steps - 1] = true;
        let length = f64::from(HORIZON_STEPS);
        TrajectoryChunk {
            actor_id: 1,
            run_id: 7,
            env_index: 0,
            sequence: 0,
            policy_version: 0,
            steps: steps as u32,
            observations: vec![0.5; (steps + 1) * 3],
            actions: vec![0.1; steps],
            log_probs: vec![-1.0; steps],
            rewards: vec![reward(); steps],
            reward_terms: TERMS.repeat(steps),
            terminated: vec![false; steps],
            truncated,
            truncated_observations: vec![0.0; 3],
            episodes: vec![EpisodeStats {
                total_return: length * TERMS.iter().map(|&t| f64::from(t)).sum::<f64>(),
                length: HORIZON_STEPS,
                term_returns: TERMS.iter().map(|&t| length * f64::from(t)).collect(),
                end: "truncated".into(),
            }],
        }
    }

    #[test]
    fn honest_chunks_pass_and_short_ones_too() {
        check_contents(&spec(), &honest(4)).unwrap();
        check_contents(&spec(), &honest(1)).unwrap();
    }

    #[test]
    fn each_defect_names_its_field() {
        type Corrupt = Box<dyn Fn(&mut TrajectoryChunk)>;
        let cases: Vec<(Corrupt, Reason, &str)> = vec![
            (
                Box::new(|c| c.observations[2] = f32::NAN),
                Reason::NonFinite,
                "observations[2]",
            ),
            (
                Box::new(|c| c.actions.push(0.0)),
                Reason::Shape,
                "actions: expected 4",
            ),
            (
                Box::new(|c| c.log_probs.clear()),
                Reason::Shape,
                "log_probs",
            ),
            (
                Box::new(|c| c.steps = 5),
                Reason::Steps,
                "steps: expected 1..=4, got 5",
            ),
            (Box::new(|c| c.steps = 0), Reason::Steps, "got 0"),
            (
                Box::new(|c| c.truncated_observations.clear()),
                Reason::Shape,
                "truncated_observations",
            ),
            (
                Box::new(|c| c.terminated[3] = true),
                Reason::Flags,
                "terminated[3]",
            ),
            (
                Box::new(|c| {
                    c.episodes[0].term_returns.pop();
                }),
                Reason::Shape,
                "term_returns",
            ),
            (
                Box::new(|c| c.rewards[0] = f32::INFINITY),
                Reason::NonFinite,
                "rewards[0]",
            ),
        ];
        for (k, (corrupt, reason, needle)) in cases.into_iter().enumerate() {
            let mut chunk = honest(4);
            corrupt(&mut chunk);
            let rejection = check_contents(&spec(), &chunk).unwrap_err();
            assert_eq!(rejection.reason, reason, "case {k}: {}", rejection.message);
            assert!(
                rejection.message.contains(needle),
                "case {k}: {}",
                rejection.message
            );
        }
    }

    /// `chunk`'s rejection, checking its reason and that its message holds every needle.
    fn refused(chunk: &TrajectoryChunk, reason: Reason, needles: &[&str]) {
        let rejection = check_contents(&spec(), chunk).unwrap_err();
        assert_eq!(rejection.reason, reason, "{}", rejection.message);
        for needle in needles {
            assert!(
                rejection.message.contains(needle),
                "{needle:?} in {}",
                rejection.message
            );
        }
    }

    #[test]
    #[allow(
        clippy::too_many_lines,
        reason = "a table of out-of-bound chunks, one case per row"
    )]
    fn each_bound_names_its_field_the_bound_and_the_value() {
        type Corrupt = Box<dyn Fn(&mut TrajectoryChunk)>;
        let cases: Vec<(Corrupt, Reason, Vec<&str>)> = vec![
            (
                Box::new(|c| c.observations[5] = 3e38),
                Reason::ObservationBound,
                vec!["observations[5]", "1e6", "got 3"],
            ),
            (
                Box::new(|c| c.truncated_observations[1] = -2e6),
                Reason::ObservationBound,
                vec!["truncated_observations[1]", "got -2e6"],
            ),
            (
                Box::new(|c| c.actions[2] = 500.0),
                Reason::ActionBound,
                vec!["actions[2]", "173.89", "got 500"],
            ),
            (
                Box::new(|c| c.log_probs[1] = -1e30),
                Reason::LogProbBound,
                vec!["log_probs[1]", "[-52.91", "got -1e30"],
            ),
            (
                Box::new(|c| c.log_probs[0] = 1e30),
                Reason::LogProbBound,
                vec!["log_probs[0]", "19.08"],
            ),
            (
                Box::new(|c| c.reward_terms[4] = 0.5),
                Reason::RewardTermBound,
                vec!["reward_terms[4] (step 1, term 1)", "[-6.4", "got 0.5"],
            ),
            (
                Box::new(|c| c.rewards[1] = 3e38),
                Reason::RewardMismatch,
                vec!["rewards[1]", "reward_terms[3..6]", "-0.601", "got 3"],
            ),
            (
                Box::new(|c| c.rewards[2] = -0.5),
                Reason::RewardMismatch,
                vec!["rewards[2]", "got -0.5"],
            ),
            (
                Box::new(|c| c.episodes[0].total_return = 5e299),
                Reason::EpisodeReturn,
                vec!["episodes[0].total_return", "length 200", "got 5e299"],
            ),
            (
                Box::new(|c| c.episodes[0].total_return = -100.0),
                Reason::EpisodeReturn,
                vec![
                    "episodes[0].total_return",
                    "combination",
                    "-120.2",
                    "got -100",
                ],
            ),
            (
                Box::new(|c| c.episodes[0].term_returns[2] = -1e6),
                Reason::EpisodeReturn,
                vec!["episodes[0].term_returns[2]", "[-0.8", "got -1e6"],
            ),
            (
                Box::new(|c| c.episodes[0].length = 150),
                Reason::EpisodeLength,
                vec!["episodes[0].length", "the horizon, 200", "got 150"],
            ),
            (
                Box::new(|c| c.episodes[0].end = "x".repeat(1 << 20)),
                Reason::EpisodeEnd,
                vec!["episodes[0].end", "\"truncated\"", "1048576 bytes"],
            ),
            (
                Box::new(|c| c.episodes[0].end = "pelvis_too_low".into()),
                Reason::EpisodeEnd,
                vec!["episodes[0].end", "step 3 is truncated"],
            ),
            (
                Box::new(|c| c.episodes.clear()),
                Reason::EpisodeCount,
                vec!["episodes: expected one summary", "(1 of them), got 0"],
            ),
        ];
        for (corrupt, reason, needles) in cases {
            let mut chunk = honest(4);
            corrupt(&mut chunk);
            refused(&chunk, reason, &needles);
        }
        // A megabyte `end` is quoted, not echoed.
        let mut chunk = honest(4);
        chunk.episodes[0].end = "x".repeat(1 << 20);
        assert!(check_contents(&spec(), &chunk).unwrap_err().message.len() < 200);
    }

    #[test]
    fn a_step_the_simulator_failed_earns_nothing_and_ends_its_episode() {
        let mut chunk = honest(4);
        chunk.truncated[3] = false;
        chunk.truncated_observations.clear();
        chunk.terminated[1] = true;
        chunk.rewards[1] = 0.0;
        let step = TERMS.iter().map(|&t| f64::from(t)).sum::<f64>();
        chunk.episodes[0] = EpisodeStats {
            total_return: 5.0 * step,
            length: 6,
            term_returns: TERMS.iter().map(|&t| 6.0 * f64::from(t)).collect(),
            end: "simulator_failure".into(),
        };
        check_contents(&spec(), &chunk).unwrap();
        // Any other end earns the step its terms' reward.
        chunk.episodes[0].end = "pelvis_too_low".into();
        refused(&chunk, Reason::RewardMismatch, &["rewards[1]"]);
        chunk.episodes[0].end = "truncated".into();
        refused(&chunk, Reason::EpisodeEnd, &["step 1 is terminated"]);
        // A terminated episode is no shorter than its steps in the chunk.
        chunk.episodes[0].end = "simulator_failure".into();
        chunk.episodes[0].length = 1;
        refused(&chunk, Reason::EpisodeLength, &["at least 2 steps"]);
    }

    #[test]
    fn an_episode_started_in_the_chunk_is_as_long_as_its_steps() {
        let mut chunk = honest(4);
        chunk.terminated[0] = true;
        let step = TERMS.iter().map(|&t| f64::from(t)).sum::<f64>();
        let ended = EpisodeStats {
            total_return: 30.0 * step,
            length: 30,
            term_returns: TERMS.iter().map(|&t| 30.0 * f64::from(t)).collect(),
            end: "pelvis_too_low".into(),
        };
        chunk.episodes.insert(0, ended);
        // Steps 1..=3 follow a reset: the episode that ends at step 3 is 3 steps long.
        refused(
            &chunk,
            Reason::EpisodeLength,
            &[
                "episodes[1].length",
                "expected 3 steps (since the previous end",
            ],
        );
        chunk.episodes[1].length = 3;
        chunk.episodes[1].total_return = 3.0 * step;
        chunk.episodes[1].term_returns = TERMS.iter().map(|&t| 3.0 * f64::from(t)).collect();
        // ...which no truncation by a horizon of 200 steps is.
        refused(
            &chunk,
            Reason::EpisodeLength,
            &["episodes[1].length", "the horizon, 200 steps"],
        );
        chunk.truncated[3] = false;
        chunk.terminated[3] = true;
        chunk.truncated_observations.clear();
        chunk.episodes[1].end = "limit_force".into();
        check_contents(&spec(), &chunk).unwrap();
    }

    #[test]
    fn runs_start_at_zero_and_follow_on_without_replays_or_gaps() {
        let mut runs = RunLedger::new(2);
        let mut chunk = honest(4);
        let reason = |runs: &RunLedger, chunk: &TrajectoryChunk| {
            runs.check(&ChunkOrigin::of(chunk)).unwrap_err().reason
        };
        chunk.sequence = 3;
        assert_eq!(reason(&runs, &chunk), Reason::UnknownRun);
        chunk.sequence = 0;
        runs.check(&ChunkOrigin::of(&chunk)).unwrap();
        runs.record(&ChunkOrigin::of(&chunk));
        assert_eq!(reason(&runs, &chunk), Reason::Replayed);
        chunk.sequence = 2;
        assert_eq!(reason(&runs, &chunk), Reason::SequenceGap);
        chunk.sequence = 1;
        runs.check(&ChunkOrigin::of(&chunk)).unwrap();
        runs.record(&ChunkOrigin::of(&chunk));
        // The run on another environment, or another run on this one: refused.
        chunk.env_index = 1;
        assert_eq!(reason(&runs, &chunk), Reason::UnknownRun);
        chunk.sequence = 0;
        assert_eq!(reason(&runs, &chunk), Reason::UnknownRun);
        chunk.env_index = 0;
        chunk.run_id = 8;
        assert_eq!(reason(&runs, &chunk), Reason::UnknownRun);
        // A new run on the free environment starts at 0.
        chunk.env_index = 1;
        runs.check(&ChunkOrigin::of(&chunk)).unwrap();
    }

    #[test]
    fn versions_from_the_future_are_refused() {
        let mut chunk = honest(2);
        chunk.policy_version = 4;
        check_version(&ChunkOrigin::of(&chunk), 4).unwrap();
        let rejection = check_version(&ChunkOrigin::of(&chunk), 3).unwrap_err();
        assert_eq!(
            crate::wire::rejection_code(rejection.reason),
            tonic::Code::FailedPrecondition
        );
    }
}
