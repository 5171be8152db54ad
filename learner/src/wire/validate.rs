//! Validation of incoming trajectory chunks against the experiment spec: shapes, finite
//! numbers, a registered actor, a known run whose sequence numbers follow each other across
//! streams, a policy version not from the future. A failure says which field is wrong, what was expected and what came,
//! and carries the gRPC code the stream ends with.

use gait_proto::chunk::{ChunkLayout, ChunkOrigin};
use gait_proto::credential::ACTOR_SECRET_METADATA;
use gait_proto::v1::TrajectoryChunk;

/// What every chunk of the experiment must look like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkShape {
    /// Sizes of the chunk's fields ([`gait_proto::chunk`]).
    pub layout: ChunkLayout,
    /// Steps per chunk (T); actors may cut a chunk short at a policy change, so 1..=T.
    pub chunk_steps: u32,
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
    /// `policy_version` newer than the learner's.
    FutureVersion,
    /// The message could not be decoded or is larger than the limit.
    Decode,
}

impl Reason {
    /// Every reason, in label order of the metrics.
    pub const ALL: [Reason; 13] = [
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

/// Checks what a chunk holds against the shape: step count, vector lengths, finite values,
/// flags and episode statistics. Pure: it needs no learner state.
pub fn check_contents(shape: &ChunkShape, chunk: &TrajectoryChunk) -> Result<(), Rejection> {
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
    if chunk.episodes.len() > t {
        return Err(Rejection::new(
            Reason::Shape,
            format!(
                "episodes: expected at most {t} (one per step), got {}",
                chunk.episodes.len()
            ),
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

    const SHAPE: ChunkShape = ChunkShape {
        layout: ChunkLayout {
            observation_size: 3,
            action_size: 1,
            reward_terms: 2,
            log_probs: true,
        },
        chunk_steps: 4,
    };

    fn honest(steps: usize) -> TrajectoryChunk {
        let mut truncated = vec![false; steps];
        truncated[steps - 1] = true;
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
            rewards: vec![1.0; steps],
            reward_terms: vec![0.5; steps * 2],
            terminated: vec![false; steps],
            truncated,
            truncated_observations: vec![0.0; 3],
            episodes: vec![EpisodeStats {
                total_return: 4.0,
                length: 4,
                term_returns: vec![2.0, 2.0],
                end: "truncated".into(),
            }],
        }
    }

    #[test]
    fn honest_chunks_pass_and_short_ones_too() {
        check_contents(&SHAPE, &honest(4)).unwrap();
        check_contents(&SHAPE, &honest(1)).unwrap();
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
            let rejection = check_contents(&SHAPE, &chunk).unwrap_err();
            assert_eq!(rejection.reason, reason, "case {k}: {}", rejection.message);
            assert!(
                rejection.message.contains(needle),
                "case {k}: {}",
                rejection.message
            );
        }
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
