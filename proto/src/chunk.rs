//! The layout of a `gait.v1.TrajectoryChunk`, owned here: the actor builds chunks with
//! [`ChunkWriter`], the learner checks and decodes them with [`ChunkLayout`].
//!
//! A chunk of T steps of one environment holds:
//!
//! | field | length | contents |
//! |---|---|---|
//! | `observations` | (T + 1) × observation size | row t precedes step t; row T follows the last step; after a done step the next row is the reset's first observation |
//! | `actions` | T × action size | normalised actions (before clipping to [−1, 1]) |
//! | `log_probs` | T with behaviour log-probabilities (PPO), else 0 | log π_behaviour(a_t ∣ o_t) |
//! | `rewards` | T | total reward of each step |
//! | `reward_terms` | T × reward terms | each term of each step |
//! | `terminated`, `truncated` | T each | how each step ended the episode (at most one is set) |
//! | `truncated_observations` | truncated steps × observation size | the state each truncation cut, in step order |
//! | `episodes` | one per done step | the summary of each episode finished in the chunk, in step order |

use crate::v1::{EpisodeStats, TrajectoryChunk};

/// Longest `EpisodeStats.end` the bound on a chunk's size leaves room for, bytes (`truncated` and
/// the termination names are under 20).
pub const MAX_EPISODE_END_BYTES: usize = 64;

/// The sizes that fix a chunk's layout for one experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkLayout {
    /// Observation length.
    pub observation_size: usize,
    /// Action length.
    pub action_size: usize,
    /// Number of reward terms.
    pub reward_terms: usize,
    /// Whether each action comes with its behaviour log-probability (PPO's Gaussian).
    pub log_probs: bool,
}

/// One repeated field's length in a chunk against what the layout expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLength {
    /// The field's name in `gait.v1.TrajectoryChunk`.
    pub field: &'static str,
    /// Values it must hold.
    pub expected: usize,
    /// Values it holds.
    pub got: usize,
    /// The rule, for messages.
    pub rule: &'static str,
}

impl ChunkLayout {
    /// Each repeated field of `chunk` with the length it must have for `chunk.steps` steps
    /// and its truncated steps.
    pub fn field_lengths(&self, chunk: &TrajectoryChunk) -> [FieldLength; 8] {
        let steps = chunk.steps as usize;
        let truncations = chunk.truncated.iter().filter(|&&t| t).count();
        let length = |field, expected, got, rule| FieldLength {
            field,
            expected,
            got,
            rule,
        };
        [
            length(
                "observations",
                (steps + 1) * self.observation_size,
                chunk.observations.len(),
                "(steps + 1) × observation size",
            ),
            length(
                "actions",
                steps * self.action_size,
                chunk.actions.len(),
                "steps × action size",
            ),
            if self.log_probs {
                length("log_probs", steps, chunk.log_probs.len(), "steps (PPO)")
            } else {
                length("log_probs", 0, chunk.log_probs.len(), "none (DDPG)")
            },
            length("rewards", steps, chunk.rewards.len(), "steps"),
            length(
                "reward_terms",
                steps * self.reward_terms,
                chunk.reward_terms.len(),
                "steps × reward terms",
            ),
            length("terminated", steps, chunk.terminated.len(), "steps"),
            length("truncated", steps, chunk.truncated.len(), "steps"),
            length(
                "truncated_observations",
                truncations * self.observation_size,
                chunk.truncated_observations.len(),
                "truncated steps × observation size",
            ),
        ]
    }

    /// Bytes of the largest chunk of at most `chunk_steps` steps legal in this layout, encoded:
    /// every step truncated (its cut observation sent) and ending an episode whose `end` has
    /// [`MAX_EPISODE_END_BYTES`], log-probabilities sent, every integer at its widest varint.
    pub fn max_encoded_len(&self, chunk_steps: usize) -> usize {
        use prost::encoding::encoded_len_varint;
        let t = chunk_steps;
        // Every field number is below 16: a one-byte key.
        let varint = |value: u64| 1 + encoded_len_varint(value);
        let delimited = |bytes: usize| 1 + encoded_len_varint(bytes as u64) + bytes;
        let floats = |n: usize| delimited(4 * n);
        let episode = delimited(
            (1 + 8)
                + varint(u32::MAX.into())
                + delimited(8 * self.reward_terms)
                + delimited(MAX_EPISODE_END_BYTES),
        );
        let obs = self.observation_size;
        4 * varint(u64::MAX)
            + 2 * varint(u32::MAX.into())
            + floats((t + 1) * obs)
            + floats(t * self.action_size)
            + 2 * floats(t)
            + floats(t * self.reward_terms)
            + 2 * delimited(t)
            + floats(t * obs)
            + t * episode
    }

    /// The T pre-step observation rows of `observations` ((T + 1) rows): the last row is the
    /// next chunk's first and is not part of this chunk's steps.
    pub fn step_observations<'a>(&self, observations: &'a [f32]) -> &'a [f32] {
        let rows = observations.len() / self.observation_size;
        &observations[..rows.saturating_sub(1) * self.observation_size]
    }

    /// The observation that follows each step, in step order: the state the horizon cut for a
    /// truncated step (the next row is already the reset's), otherwise the next row.
    pub fn next_observations<'a>(
        &self,
        observations: &'a [f32],
        truncated: &'a [bool],
        truncated_observations: &'a [f32],
    ) -> impl Iterator<Item = &'a [f32]> + 'a {
        let size = self.observation_size;
        let mut cut = truncated_observations.chunks_exact(size);
        truncated
            .iter()
            .enumerate()
            .map(move |(t, &was_truncated)| {
                if was_truncated {
                    cut.next()
                        .expect("one truncated observation per truncated step")
                } else {
                    &observations[(t + 1) * size..(t + 2) * size]
                }
            })
    }
}

/// How a step left its episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepEnd<'a> {
    /// The episode goes on.
    Running,
    /// A terminal state (fall, limit, task over): no bootstrap from it.
    Terminated,
    /// Cut by the horizon: `cut` is the observation of the state it cut.
    Truncated {
        /// The cut state's observation.
        cut: &'a [f32],
    },
}

/// One environment step as a chunk records it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord<'a> {
    /// The normalised action taken (before clipping).
    pub action: &'a [f32],
    /// Its behaviour log-probability (with a [`ChunkLayout::log_probs`] layout).
    pub log_prob: Option<f32>,
    /// Total reward.
    pub reward: f32,
    /// Each reward term.
    pub reward_terms: &'a [f32],
    /// How the step left the episode.
    pub end: StepEnd<'a>,
    /// The observation after the step (the reset's first one after a done step).
    pub next_observation: &'a [f32],
}

/// One environment's chunk in assembly, in the layout above; reused chunk after chunk.
#[derive(Debug, Clone)]
pub struct ChunkWriter {
    layout: ChunkLayout,
    chunk_steps: usize,
    chunk: TrajectoryChunk,
}

impl ChunkWriter {
    /// A writer of chunks of `chunk_steps` steps in `layout`.
    pub fn new(layout: ChunkLayout, chunk_steps: usize) -> Self {
        Self {
            layout,
            chunk_steps,
            chunk: TrajectoryChunk::default(),
        }
    }

    /// Starts a chunk (capacity reserved for T steps) at `observation`, its row 0.
    pub fn start(&mut self, observation: &[f32]) {
        let (t, layout) = (self.chunk_steps, self.layout);
        let c = &mut self.chunk;
        c.observations
            .reserve_exact((t + 1) * layout.observation_size);
        c.actions.reserve_exact(t * layout.action_size);
        if layout.log_probs {
            c.log_probs.reserve_exact(t);
        }
        c.rewards.reserve_exact(t);
        c.reward_terms.reserve_exact(t * layout.reward_terms);
        c.terminated.reserve_exact(t);
        c.truncated.reserve_exact(t);
        c.observations.extend_from_slice(observation);
    }

    /// Records one step (and, with `episode`, the summary of the episode it ended).
    pub fn push_step(&mut self, step: &StepRecord<'_>, episode: Option<EpisodeStats>) {
        let c = &mut self.chunk;
        c.actions.extend_from_slice(step.action);
        if let Some(log_prob) = step.log_prob {
            c.log_probs.push(log_prob);
        }
        c.rewards.push(step.reward);
        c.reward_terms.extend_from_slice(step.reward_terms);
        c.terminated.push(step.end == StepEnd::Terminated);
        c.truncated
            .push(matches!(step.end, StepEnd::Truncated { .. }));
        if let StepEnd::Truncated { cut } = step.end {
            c.truncated_observations.extend_from_slice(cut);
        }
        c.episodes.extend(episode);
        c.observations.extend_from_slice(step.next_observation);
    }

    /// The finished chunk stamped with its origin; the writer is empty afterwards (call
    /// [`Self::start`] for the next).
    pub fn finish(&mut self, origin: ChunkOrigin) -> TrajectoryChunk {
        let mut chunk = std::mem::take(&mut self.chunk);
        chunk.actor_id = origin.actor_id;
        chunk.run_id = origin.run_id;
        chunk.env_index = origin.env_index;
        chunk.sequence = origin.sequence;
        chunk.policy_version = origin.policy_version;
        chunk.steps = chunk.rewards.len() as u32;
        chunk
    }
}

/// Where a chunk comes from: which actor, environment run and place in it, which policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChunkOrigin {
    /// The id `Register` gave the actor.
    pub actor_id: u64,
    /// Random per environment instance.
    pub run_id: u64,
    /// The environment's index among the actor's.
    pub env_index: u32,
    /// The chunk's number within the run (from 0).
    pub sequence: u64,
    /// The policy version that chose every action of the chunk.
    pub policy_version: u64,
}

impl ChunkOrigin {
    /// The origin `chunk` carries.
    pub fn of(chunk: &TrajectoryChunk) -> Self {
        Self {
            actor_id: chunk.actor_id,
            run_id: chunk.run_id,
            env_index: chunk.env_index,
            sequence: chunk.sequence,
            policy_version: chunk.policy_version,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    #[test]
    fn the_largest_legal_chunk_encodes_to_the_bound() {
        let layout = ChunkLayout {
            observation_size: 3,
            action_size: 2,
            reward_terms: 2,
            log_probs: true,
        };
        let t = 5;
        let chunk = TrajectoryChunk {
            actor_id: u64::MAX,
            run_id: u64::MAX,
            env_index: u32::MAX,
            sequence: u64::MAX,
            policy_version: u64::MAX,
            steps: u32::MAX,
            observations: vec![1.0; (t + 1) * 3],
            actions: vec![1.0; t * 2],
            log_probs: vec![1.0; t],
            rewards: vec![1.0; t],
            reward_terms: vec![1.0; t * 2],
            terminated: vec![false; t],
            truncated: vec![true; t],
            truncated_observations: vec![1.0; t * 3],
            episodes: vec![
                EpisodeStats {
                    total_return: 1.0,
                    length: u32::MAX,
                    term_returns: vec![1.0; 2],
                    end: "e".repeat(MAX_EPISODE_END_BYTES),
                };
                t
            ],
        };
        assert_eq!(chunk.encoded_len(), layout.max_encoded_len(t));
    }

    const LAYOUT: ChunkLayout = ChunkLayout {
        observation_size: 2,
        action_size: 1,
        reward_terms: 1,
        log_probs: true,
    };

    #[test]
    fn a_written_chunk_has_the_lengths_the_layout_expects_and_decodes_its_next_observations() {
        let mut writer = ChunkWriter::new(LAYOUT, 3);
        writer.start(&[0.0, 0.5]);
        let ends = [
            StepEnd::Running,
            StepEnd::Truncated { cut: &[9.0, 9.5] },
            StepEnd::Terminated,
        ];
        for (t, end) in ends.into_iter().enumerate() {
            let next = [t as f32 + 1.0, t as f32 + 1.5];
            let step = StepRecord {
                action: &[0.1],
                log_prob: Some(-1.0),
                reward: 1.0,
                reward_terms: &[1.0],
                end,
                next_observation: &next,
            };
            writer.push_step(&step, None);
        }
        let chunk = writer.finish(ChunkOrigin::default());
        assert_eq!(chunk.steps, 3);
        for length in LAYOUT.field_lengths(&chunk) {
            assert_eq!(length.got, length.expected, "{}", length.field);
        }
        assert_eq!(
            LAYOUT.step_observations(&chunk.observations),
            &[0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
        );
        let next: Vec<&[f32]> = LAYOUT
            .next_observations(
                &chunk.observations,
                &chunk.truncated,
                &chunk.truncated_observations,
            )
            .collect();
        assert_eq!(next, [&[1.0, 1.5][..], &[9.0, 9.5], &[3.0, 3.5]]);
        assert_eq!(chunk.terminated, [false, false, true]);
    }
}
