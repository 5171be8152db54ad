//! The interface every task exposes to the learner and the actors: `reset` and `step` on flat
//! `f64` buffers, with per-term rewards and separate termination and truncation.

use super::reward::RewardSpec;

/// Bounds of a box action space; actions outside are clipped by the environment.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSpace {
    /// Lower bound per action component.
    pub low: Vec<f64>,
    /// Upper bound per action component.
    pub high: Vec<f64>,
    /// Name per component (the actuator, muscle or joint it drives).
    pub names: Vec<String>,
    /// The action an untrained policy should centre on, per component (the learner's
    /// `network.start_at_rest`): mid-range for PD targets and torques, the episode's initial
    /// activation for muscle excitations (u = a keeps each activation where the reset put it,
    /// instead of the 0.5 of a mid-range excitation, which co-contracts every muscle).
    pub rest: Vec<f64>,
}

impl ActionSpace {
    /// Number of action components.
    pub fn len(&self) -> usize {
        self.low.len()
    }

    /// Whether the space has no components.
    pub fn is_empty(&self) -> bool {
        self.low.is_empty()
    }

    /// The action in this space of a policy output in normalised units: each component of
    /// `normalized` is clipped to [−1, 1] and mapped linearly onto [low, high],
    /// `low + (a + 1)/2 · (high − low)` (the wire convention of `gait.v1`: policies act in
    /// [−1, 1], whatever the environment's bounds). `action` has one value per component.
    pub fn from_normalized(&self, normalized: &[f32], action: &mut [f64]) {
        for (((out, &a), &low), &high) in action
            .iter_mut()
            .zip(normalized)
            .zip(&self.low)
            .zip(&self.high)
        {
            let a = f64::from(a.clamp(-1.0, 1.0));
            *out = low + (a + 1.0) * 0.5 * (high - low);
        }
    }

    /// The normalised policy output of `action` (the inverse of [`Self::from_normalized`]):
    /// `2 (x − low)/(high − low) − 1`, clipped to [−1, 1]; 0 for a component whose bounds are
    /// equal.
    pub fn to_normalized(&self, action: &[f64]) -> Vec<f64> {
        action
            .iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(&x, (&low, &high))| {
                if high > low {
                    (2.0 * (x - low) / (high - low) - 1.0).clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            })
            .collect()
    }
}

/// How the episode stands after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeStatus {
    /// The episode goes on.
    Running,
    /// The episode ended in a terminal state (fall, limit violation, simulator failure): the
    /// learner must not bootstrap from the next state.
    Terminated(Termination),
    /// The episode was cut by the horizon: the next state is not terminal, bootstrap from it.
    Truncated,
}

impl EpisodeStatus {
    /// Whether the episode is over (terminated or truncated).
    pub fn is_done(self) -> bool {
        match self {
            Self::Running => false,
            Self::Terminated(_) | Self::Truncated => true,
        }
    }

    /// The name an episode that ended in this status is reported with (`EpisodeStats.end` of
    /// `gait.v1`): `truncated` or the termination's name; `None` while it runs.
    pub fn end_name(self) -> Option<&'static str> {
        match self {
            Self::Running => None,
            Self::Truncated => Some(TRUNCATED),
            Self::Terminated(reason) => Some(reason.name()),
        }
    }

    /// Whether the step that ended in this status earns its reward: every step does except one
    /// the simulator failed (its terms are not meaningful), which is rewarded 0. Every status is
    /// named, so that a new one must decide.
    pub fn earns_reward(self) -> bool {
        match self {
            Self::Terminated(Termination::SimulatorFailure) => false,
            Self::Terminated(
                Termination::PelvisTooLow
                | Termination::LimitForce
                | Termination::Acceleration
                | Termination::TaskEnded,
            )
            | Self::Running
            | Self::Truncated => true,
        }
    }
}

/// The end name of an episode cut by the horizon ([`EpisodeStatus::end_name`]).
pub const TRUNCATED: &str = "truncated";

/// Why an episode terminated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Termination {
    /// The pelvis fell below the configured height.
    PelvisTooLow,
    /// A coordinate limit force exceeded its bound (the seed's |limit force| > 1000).
    LimitForce,
    /// A generalized acceleration exceeded its bound (the seed's |q̈| > 10000).
    Acceleration,
    /// The simulator refused the step or produced non-finite or diverging values.
    SimulatorFailure,
    /// A task-specific end: the kick's ball came to rest or left the field, or a one-off
    /// reference reached its end (`episode.end_with_reference`). Not a fall.
    TaskEnded,
}

impl Termination {
    /// Every termination.
    pub const ALL: [Termination; 5] = [
        Self::PelvisTooLow,
        Self::LimitForce,
        Self::Acceleration,
        Self::SimulatorFailure,
        Self::TaskEnded,
    ];

    /// Short snake_case name for logs and metrics.
    pub fn name(self) -> &'static str {
        match self {
            Self::PelvisTooLow => "pelvis_too_low",
            Self::LimitForce => "limit_force",
            Self::Acceleration => "acceleration",
            Self::SimulatorFailure => "simulator_failure",
            Self::TaskEnded => "task_ended",
        }
    }
}

/// What one step returns besides the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// Total reward of the step (the weighted combination of the terms,
    /// [`Environment::reward_spec`]).
    pub reward: f64,
    /// Whether and how the episode ended.
    pub status: EpisodeStatus,
}

/// A reinforcement-learning environment on flat buffers; implementations allocate nothing per
/// step.
pub trait Environment: Send {
    /// Length of the observation vector.
    fn observation_size(&self) -> usize;
    /// The action space.
    fn action_space(&self) -> &ActionSpace;
    /// Names of the reward terms written by [`Self::step`], in order.
    fn reward_terms(&self) -> &[String];
    /// The weights and ranges of those terms: a step's reward is `reward_spec().total(terms)`
    /// of the terms it wrote, or 0 when the step does not earn it
    /// ([`EpisodeStatus::earns_reward`]).
    fn reward_spec(&self) -> &RewardSpec;
    /// Steps after which an episode is truncated (its longest length).
    fn horizon_steps(&self) -> usize;
    /// Control interval, s (one `step`).
    fn control_interval_s(&self) -> f64;
    /// Starts an episode from the seed and writes the first observation.
    fn reset(&mut self, seed: u64, observation: &mut [f64]);
    /// Applies `action` for one control interval, writes the next observation and each reward
    /// term (order of [`Self::reward_terms`]).
    fn step(
        &mut self,
        action: &[f64],
        observation: &mut [f64],
        reward_terms: &mut [f64],
    ) -> StepResult;
}
