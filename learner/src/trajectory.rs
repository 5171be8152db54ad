//! A trajectory as the learner holds it: T steps of one actor environment, decoded from the
//! wire by [`crate::wire`] and checked there, so every [`Trajectory`] keeps the layout of
//! [`gait_proto::chunk`]: (T + 1) observation rows, T actions, rewards and flags, a
//! behaviour log-probability per step under PPO, one cut observation per truncated step.

use gait_proto::chunk::{ChunkLayout, ChunkOrigin};

/// One finished episode's summary, as the actor counted it.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// Undiscounted return.
    pub total_return: f64,
    /// Steps.
    pub length: u32,
    /// Return of each reward term (the scenario's order).
    pub term_returns: Vec<f64>,
    /// `truncated`, or the termination's name.
    pub end: String,
}

/// A checked trajectory (build it with [`crate::wire::decode_trajectory`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    layout: ChunkLayout,
    origin: ChunkOrigin,
    parts: TrajectoryParts,
    episodes: Vec<EpisodeSummary>,
}

/// The step data of a trajectory, laid out as [`gait_proto::chunk`] describes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrajectoryParts {
    /// (T + 1) × observation size, raw.
    pub observations: Vec<f32>,
    /// T × action size, normalised (before clipping).
    pub actions: Vec<f32>,
    /// T behaviour log-probabilities (PPO), else empty.
    pub log_probs: Vec<f32>,
    /// T total rewards.
    pub rewards: Vec<f32>,
    /// T × reward terms.
    pub reward_terms: Vec<f32>,
    /// T flags: the step ended in a terminal state.
    pub terminated: Vec<bool>,
    /// T flags: the horizon cut the episode after the step.
    pub truncated: Vec<bool>,
    /// One observation per truncated step: the state the horizon cut.
    pub truncated_observations: Vec<f32>,
}

impl Trajectory {
    /// A trajectory of parts already checked against `layout` (only the wire boundary builds
    /// them).
    pub(crate) fn from_checked(
        layout: ChunkLayout,
        origin: ChunkOrigin,
        parts: TrajectoryParts,
        episodes: Vec<EpisodeSummary>,
    ) -> Self {
        Self {
            layout,
            origin,
            parts,
            episodes,
        }
    }

    /// Steps (T ≥ 1).
    pub fn steps(&self) -> usize {
        self.parts.rewards.len()
    }

    /// Where it comes from: actor, run, env, sequence and the policy version that acted.
    pub fn origin(&self) -> ChunkOrigin {
        self.origin
    }

    /// Versions between the policy that acted and `current` (0 when it is the current one).
    pub fn policy_lag(&self, current: u64) -> u64 {
        current.saturating_sub(self.origin.policy_version)
    }

    /// The T pre-step observation rows.
    pub fn step_observations(&self) -> &[f32] {
        self.layout.step_observations(&self.parts.observations)
    }

    /// The step data.
    pub fn parts(&self) -> &TrajectoryParts {
        &self.parts
    }

    /// The observation that follows each step (the cut state for a truncated step).
    pub fn next_observations(&self) -> impl Iterator<Item = &[f32]> {
        self.layout.next_observations(
            &self.parts.observations,
            &self.parts.truncated,
            &self.parts.truncated_observations,
        )
    }

    /// The episodes finished in the trajectory.
    pub fn episodes(&self) -> &[EpisodeSummary] {
        &self.episodes
    }

    /// The step data, taken by value.
    pub fn into_parts(self) -> TrajectoryParts {
        self.parts
    }
}
