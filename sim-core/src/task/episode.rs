//! Episode timing and initialisation (`[episode]` of a scenario), shared by the environments.

use serde::Deserialize;

/// Episode timing and initialisation.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    /// Control interval, s (the study: 100 Hz).
    pub control_interval_s: f64,
    /// Steps before truncation.
    pub horizon_steps: usize,
    /// Reference-state initialisation at a random phase (training); otherwise at
    /// `initial_phase` (evaluation).
    pub random_phase: bool,
    /// Phase of the first state when `random_phase` is off, in [0, 1).
    pub initial_phase: f64,
    /// With `random_phase`, the probability that an episode starts at `initial_phase` all the
    /// same, in [0, 1] (default 0): a curriculum weight for a one-off motion whose start is the
    /// hard part (the jumps' take-off), which uniform phases visit in a small share of episodes.
    pub initial_phase_probability: f64,
    /// Whether the episode ends (`Terminated(TaskEnded)`, not a fall) at the last sample of a
    /// one-off reference (default off: the reference then holds its end pose until the
    /// horizon). For a motion with no objective after its end, such as the high jump, whose
    /// clip ends in flight: past it there is nothing to imitate. Only for a one-off reference.
    pub end_with_reference: bool,
    /// Muscle activation of the first state (fibres start at equilibrium).
    pub initial_activation: f64,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            control_interval_s: 0.01,
            horizon_steps: 1000,
            random_phase: true,
            initial_phase: 0.0,
            initial_phase_probability: 0.0,
            end_with_reference: false,
            initial_activation: 0.05,
        }
    }
}
