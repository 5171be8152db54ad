//! Bounds on the numbers of a chunk, derived from the experiment: the scenario's reward terms
//! (weights and ranges, [`sim_core::task::reward::RewardSpec`]) and horizon, the action space
//! in normalised units and the actors' exploration, and the observation magnitude; and the
//! per-step checks against them (observations, actions, log-probabilities, reward terms, the
//! reward as the combination of its terms).
//!
//! The bounds refuse what an honest actor cannot send, never what it can: each is at least
//! ten standard deviations of the exploration noise, or a physical limit with orders of
//! magnitude to spare; a chunk inside them keeps every statistic the learner derives finite.

use std::fmt::{Display, LowerExp};

use gait_proto::v1::TrajectoryChunk;
use sim_core::task::Environment;
use sim_core::task::reward::RewardSpec;

use super::{Reason, Rejection};
use crate::algo::AlgorithmConfig;
use crate::algo::config::LOG_STD_RANGE;

/// Largest |observation| an actor may report, raw units: 10⁶. Observations are SI values of a
/// body (angles in rad, lengths in m, speeds in rad/s and m/s, contact forces per body
/// weight, the gait phase, the ball's state): the simulator terminates an episode whose
/// accelerations exceed 10⁴ rad/s² or m/s² (`[termination]`), so honest speeds stay orders of
/// magnitude below; the actor writes a value that is not finite in f32 as 0. 10⁶ squared, times
/// 10¹² samples, stays a finite f64 in the normaliser's statistics.
pub const MAX_OBSERVATION_MAGNITUDE: f64 = 1e6;

/// Largest |mean| of PPO's Gaussian policy counted on, normalised action units: 100. The mean
/// is a linear output (no tanh) and the environments clip actions to [−1, 1], so a mean
/// beyond a few units only saturates its component; its head starts at gain 0.01 and moves by
/// at most the learning rate per clipped gradient step (decision: a factor > 10 above what
/// saturation needs).
pub const MAX_GAUSSIAN_MEAN: f64 = 100.0;

/// Standard deviations of an exploration draw counted on: 10. A standard normal exceeds 10 in
/// magnitude with probability 1.5·10⁻²³, so 10¹² draws (a long run's every action component)
/// risk a false refusal with probability 10⁻¹¹.
pub const NOISE_TAIL_SIGMAS: f64 = 10.0;

/// ½ ln 2π, the normal density's constant.
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// What the numbers of every chunk of the experiment must lie in.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkBounds {
    /// Largest |observation| ([`MAX_OBSERVATION_MAGNITUDE`]), raw units.
    pub observation: f64,
    /// Largest |action|, normalised units ([`ChunkBounds::new`] derives it).
    pub action: f64,
    /// Range of a behaviour log-probability (PPO), nats; `None` without log-probabilities.
    pub log_prob: Option<(f64, f64)>,
    /// The scenario's reward: each term's weight and range.
    pub reward: RewardSpec,
    /// Longest episode, steps (the scenario's horizon).
    pub horizon_steps: u32,
}

impl ChunkBounds {
    /// The bounds of chunks of `env`'s scenario explored as `algorithm` explores:
    /// - PPO's actions a = μ + σ·z with |μ| ≤ [`MAX_GAUSSIAN_MEAN`], σ ≤ e² ([`LOG_STD_RANGE`])
    ///   and |z| ≤ [`NOISE_TAIL_SIGMAS`];
    /// - DDPG's a = tanh output (|·| ≤ 1) + Ornstein–Uhlenbeck noise x ← (1 − θ)x + σ·N(0, 1)
    ///   started at 0, whose spread never exceeds its stationary σ/√(θ(2 − θ)), so
    ///   |a| ≤ 1 + 10·σ/√(θ(2 − θ)) (the uniform warm-up draws lie in [−1, 1]);
    /// - PPO's log-probabilities log N(a; μ, σ²) = Σ_i (−½ z_i² − ln σ_i − ½ ln 2π) of d
    ///   components in [d·(−½·10² − 2 − ½ ln 2π), d·(20 − ½ ln 2π)].
    pub fn new(env: &dyn Environment, algorithm: &AlgorithmConfig) -> Self {
        let (log_std_min, log_std_max) = LOG_STD_RANGE;
        let d = env.action_space().len() as f64;
        let (action, log_prob) = match algorithm {
            AlgorithmConfig::Ppo(_) => {
                let action = MAX_GAUSSIAN_MEAN + log_std_max.exp() * NOISE_TAIL_SIGMAS;
                let low = d * (-0.5 * NOISE_TAIL_SIGMAS.powi(2) - log_std_max - HALF_LN_2PI);
                let high = d * (-log_std_min - HALF_LN_2PI);
                (action, Some((low, high)))
            }
            AlgorithmConfig::Ddpg(c) => {
                let stationary = c.ou_sigma / (c.ou_theta * (2.0 - c.ou_theta)).sqrt();
                (1.0 + NOISE_TAIL_SIGMAS * stationary, None)
            }
        };
        Self {
            observation: MAX_OBSERVATION_MAGNITUDE,
            action,
            log_prob,
            reward: env.reward_spec().clone(),
            horizon_steps: u32::try_from(env.horizon_steps()).unwrap_or(u32::MAX),
        }
    }

    /// The range [low, high] of one term (index `k`), widened by the f32 rounding of a value
    /// at its extreme.
    pub(super) fn term_range(&self, k: usize) -> (f64, f64) {
        let term = &self.reward.terms[k];
        let slack = f64::from(f32::EPSILON) * term.low.abs().max(term.high.abs());
        (term.low - slack, term.high + slack)
    }
}

/// Half the rounding of f32 values summed with magnitude `scale`, and then some: the
/// tolerance of a recomputed combination of f32 numbers.
pub(super) fn f32_tolerance(scale: f64) -> f64 {
    4.0 * f64::from(f32::EPSILON) * scale + f64::from(f32::MIN_POSITIVE)
}

/// A number for a message: in exponent notation from 10⁶ on (and below 10⁻⁴), so an absurd
/// value reads as `3e38`, not as 39 digits.
pub(super) fn show<T: Copy + Display + LowerExp + Into<f64>>(x: T) -> String {
    let magnitude = x.into().abs();
    if magnitude != 0.0 && !(1e-4..1e6).contains(&magnitude) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn refuse(reason: Reason, message: String) -> Result<(), Rejection> {
    Err(Rejection::new(reason, message))
}

/// Checks observations (and the cut observations), actions, log-probabilities and reward
/// terms against their bounds.
pub(super) fn check_steps(bounds: &ChunkBounds, chunk: &TrajectoryChunk) -> Result<(), Rejection> {
    let observations: [(&str, &[f32]); 2] = [
        ("observations", &chunk.observations),
        ("truncated_observations", &chunk.truncated_observations),
    ];
    for (field, values) in observations {
        if let Some(i) = first_beyond(values, bounds.observation) {
            return refuse(
                Reason::ObservationBound,
                format!(
                    "{field}[{i}]: expected |value| ≤ {} (MAX_OBSERVATION_MAGNITUDE, raw SI \
                     units), got {}",
                    show(bounds.observation),
                    show(values[i])
                ),
            );
        }
    }
    if let Some(i) = first_beyond(&chunk.actions, bounds.action) {
        return refuse(
            Reason::ActionBound,
            format!(
                "actions[{i}]: expected |value| ≤ {} (normalised units, the exploration's \
                 bound), got {}",
                show(bounds.action),
                show(chunk.actions[i])
            ),
        );
    }
    if let Some((low, high)) = bounds.log_prob
        && let Some(i) = chunk
            .log_probs
            .iter()
            .position(|&v| !(low..=high).contains(&f64::from(v)))
    {
        return refuse(
            Reason::LogProbBound,
            format!(
                "log_probs[{i}]: expected a Gaussian log-density of the action's components in \
                 [{low}, {high}] nats, got {}",
                show(chunk.log_probs[i])
            ),
        );
    }
    let terms = bounds.reward.terms.len();
    for (i, &value) in chunk.reward_terms.iter().enumerate() {
        let (low, high) = bounds.term_range(i % terms);
        if !(low..=high).contains(&f64::from(value)) {
            return refuse(
                Reason::RewardTermBound,
                format!(
                    "reward_terms[{i}] (step {}, term {}): expected a value in [{low}, {high}], \
                     got {}",
                    i / terms,
                    i % terms,
                    show(value)
                ),
            );
        }
    }
    Ok(())
}

/// The first index of `values` whose magnitude exceeds `bound`.
fn first_beyond(values: &[f32], bound: f64) -> Option<usize> {
    values.iter().position(|&v| f64::from(v).abs() > bound)
}

/// Checks each step's reward against the combination of its terms
/// ([`RewardSpec::total`]); a step in `unrewarded` (the simulator failed it) must have 0.
pub(super) fn check_rewards(
    bounds: &ChunkBounds,
    chunk: &TrajectoryChunk,
    unrewarded: &[usize],
) -> Result<(), Rejection> {
    let terms = bounds.reward.terms.len();
    for (t, &reward) in chunk.rewards.iter().enumerate() {
        let row = &chunk.reward_terms[t * terms..(t + 1) * terms];
        let expected = if unrewarded.contains(&t) {
            0.0
        } else {
            bounds.reward.total(row)
        };
        let scale: f64 = bounds
            .reward
            .terms
            .iter()
            .zip(row)
            .map(|(term, &v)| (term.weight * f64::from(v)).abs())
            .sum::<f64>()
            + f64::from(reward).abs();
        if (f64::from(reward) - expected).abs() > f32_tolerance(scale) {
            return refuse(
                Reason::RewardMismatch,
                format!(
                    "rewards[{t}]: expected the scenario's combination of reward_terms[{}..{}], \
                     {expected}, got {}",
                    t * terms,
                    (t + 1) * terms,
                    show(reward)
                ),
            );
        }
    }
    Ok(())
}
