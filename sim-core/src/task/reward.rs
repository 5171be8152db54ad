//! Rewards: the study's imitation terms and effort costs, each reported every step.
//!
//! Imitation (`../shared/design/TASK.md`, Reward Function Formulation; as in DeepMimic and
//! MASS): r_q = exp(−σ_q Σ_j (q̂_j − q_j)²) over the tracked coordinates, r_e = exp(−σ_e Σ_e
//! ‖p̂_e − p_e‖²) over the end effectors relative to the pelvis, r_c = exp(−σ_c ‖p̂_c − p_c‖²)
//! for the centre of mass in ground, with σ 10 / 20 / 15 (rad⁻², m⁻², m⁻²) and the product
//! r_q·r_e·r_c as the imitation reward (a term switched off counts as 1).
//! Effort: motor work Σ_i |τ_i Δθ_i| per step (J), the muscles' Wang et al. 2012 metabolic energy
//! per step (J) and the mean squared excitation. Total = w_imitation·imitation −
//! w_motor·motor_work − w_metabolic·metabolic_energy − w_excitation·excitation +
//! w_balance·landing_balance (the continuous-jump objective, [`landing_balance`]).

use nalgebra::Vector2;
use serde::Deserialize;

use crate::dynamics::Dynamics;
use crate::model::Model;

/// Weights and widths of the reward terms; every one is a config key.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// σ_q of the pose term, rad⁻² (the seed: 10).
    pub pose_sigma: f64,
    /// σ_e of the end-effector term, m⁻² (the seed: 20).
    pub end_effector_sigma: f64,
    /// σ_c of the centre-of-mass term, m⁻² (the seed: 15).
    pub center_of_mass_sigma: f64,
    /// Whether r_q enters the imitation product.
    pub pose: bool,
    /// Whether r_e enters the imitation product (the seed's reward study: position + COM fails
    /// to generalise; adding the feet gives stable limit cycles).
    pub end_effector: bool,
    /// Whether r_c enters the imitation product.
    pub center_of_mass: bool,
    /// Weight of the imitation product.
    pub imitation_weight: f64,
    /// Weight of the motor work, per J.
    pub motor_work_weight: f64,
    /// Weight of the metabolic energy, per J.
    pub metabolic_weight: f64,
    /// Weight of the mean squared excitation.
    pub excitation_weight: f64,
    /// Weight of the landing-balance term (0: off).
    pub landing_balance_weight: f64,
    /// Width of the landing-balance term, m⁻².
    pub landing_balance_sigma: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            pose_sigma: 10.0,
            end_effector_sigma: 20.0,
            center_of_mass_sigma: 15.0,
            pose: true,
            end_effector: true,
            center_of_mass: true,
            imitation_weight: 1.0,
            motor_work_weight: 0.0,
            metabolic_weight: 0.0,
            excitation_weight: 0.0,
            landing_balance_weight: 0.0,
            landing_balance_sigma: 50.0,
        }
    }
}

/// Largest mechanical or metabolic power an effort term may report, W: 10 MW. A sprinter's
/// whole-body peak is about 2–3 kW and the study's PD actuators (200 N·m) would need joint
/// speeds of hundreds of rad/s on every coordinate to reach 10⁵ W; the bound leaves two orders
/// of magnitude above what even the last step of a diverging simulation (ended by the
/// acceleration check, 10⁴ rad/s²) reports, and keeps a step's energy, ×
/// [`RewardSpec`]'s control interval, a finite f32.
pub const MAX_EFFORT_POWER_W: f64 = 1e7;

/// One reward term: its weight in the step's total and the range its value lies in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TermSpec {
    /// Weight of the term in the total (negative for a cost).
    pub weight: f64,
    /// Smallest value of the term at one step.
    pub low: f64,
    /// Largest value of the term at one step.
    pub high: f64,
}

impl TermSpec {
    /// A term of `weight` in [`low`, `high`].
    pub fn new(weight: f64, low: f64, high: f64) -> Self {
        Self { weight, low, high }
    }

    /// A term of `weight` in [0, 1] (exponential rewards, indicators, excitations).
    pub fn unit(weight: f64) -> Self {
        Self::new(weight, 0.0, 1.0)
    }

    /// An effort term (J per step) of `weight`: in [0, [`MAX_EFFORT_POWER_W`] × the control
    /// interval].
    pub fn effort(weight: f64, control_interval_s: f64) -> Self {
        Self::new(weight, 0.0, MAX_EFFORT_POWER_W * control_interval_s)
    }
}

/// How a task's step reward is made of the terms its step writes: total = Σ_k w_k·term_k, each
/// term in its range. The environments compute their reward with [`Self::total`] and the
/// learner checks the actors' rewards with it: there is one formula.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardSpec {
    /// One entry per term, in the order the step writes them.
    pub terms: Vec<TermSpec>,
}

impl RewardSpec {
    /// The weighted total Σ_k w_k·term_k of one step's terms (f64 or f32 values).
    pub fn total<T: Copy + Into<f64>>(&self, terms: &[T]) -> f64 {
        self.terms
            .iter()
            .zip(terms)
            .map(|(spec, &value)| spec.weight * value.into())
            .sum()
    }

    /// The range [low, high] of one step's total: each weighted term at its extreme, and 0
    /// (the reward of a step that earns none, [`crate::task::EpisodeStatus::earns_reward`]).
    pub fn total_range(&self) -> (f64, f64) {
        let (mut low, mut high) = (0.0, 0.0);
        for term in &self.terms {
            let (a, b) = (term.weight * term.low, term.weight * term.high);
            low += a.min(b);
            high += a.max(b);
        }
        (low.min(0.0), high.max(0.0))
    }
}

impl RewardConfig {
    /// The imitation task's reward in the order of [`REWARD_TERMS`]: the imitation product and
    /// its three factors, the excitation and the landing balance in [0, 1], the two energies
    /// per step of `control_interval_s` seconds; weights as the module doc's total (the
    /// factors enter through the product only).
    pub fn spec(&self, control_interval_s: f64) -> RewardSpec {
        RewardSpec {
            terms: vec![
                TermSpec::unit(self.imitation_weight),
                TermSpec::unit(0.0),
                TermSpec::unit(0.0),
                TermSpec::unit(0.0),
                TermSpec::effort(-self.motor_work_weight, control_interval_s),
                TermSpec::effort(-self.metabolic_weight, control_interval_s),
                TermSpec::unit(-self.excitation_weight),
                TermSpec::unit(self.landing_balance_weight),
            ],
        }
    }
}

/// Names of the reward terms, in the order of [`RewardTerms::write`].
pub const REWARD_TERMS: [&str; 8] = [
    "imitation",
    "pose",
    "end_effector",
    "center_of_mass",
    "motor_work_j",
    "metabolic_energy_j",
    "excitation",
    "landing_balance",
];

/// The value of every term at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    /// r_q.
    pub pose: f64,
    /// r_e.
    pub end_effector: f64,
    /// r_c.
    pub center_of_mass: f64,
    /// Motor work of the step, J.
    pub motor_work_j: f64,
    /// Metabolic energy of the step, J.
    pub metabolic_energy_j: f64,
    /// Mean squared excitation.
    pub excitation: f64,
    /// Landing balance in [0, 1].
    pub landing_balance: f64,
}

impl RewardTerms {
    /// The imitation product of the enabled terms.
    pub fn imitation(&self, config: &RewardConfig) -> f64 {
        let on = |enabled: bool, value: f64| if enabled { value } else { 1.0 };
        on(config.pose, self.pose)
            * on(config.end_effector, self.end_effector)
            * on(config.center_of_mass, self.center_of_mass)
    }

    /// Writes the terms in the order of [`REWARD_TERMS`].
    pub fn write(&self, config: &RewardConfig, out: &mut [f64]) {
        out[..REWARD_TERMS.len()].copy_from_slice(&[
            self.imitation(config),
            self.pose,
            self.end_effector,
            self.center_of_mass,
            self.motor_work_j,
            self.metabolic_energy_j,
            self.excitation,
            self.landing_balance,
        ]);
    }
}

/// Motor work of a control step, J: Σ_i |τ_i · Δθ_i| over the PD actuators, with the torques
/// of `dynamics` (evaluated at the step's end) and the coordinate change `previous_q` → `q`.
pub fn motor_work_j(model: &Model, dynamics: &Dynamics, q: &[f64], previous_q: &[f64]) -> f64 {
    model
        .actuators()
        .iter()
        .zip(&dynamics.actuator_torques)
        .map(|(a, tau)| (tau * (q[a.coordinate] - previous_q[a.coordinate])).abs())
        .sum()
}

/// Wang et al. 2012 metabolic power of all muscles at the evaluated state, W (basal excluded).
pub fn metabolic_power_w(model: &Model, dynamics: &Dynamics) -> f64 {
    model
        .muscles()
        .iter()
        .zip(&dynamics.muscles)
        .map(|(m, s)| {
            m.metabolics
                .rate(s.excitation, s.activation, &s.contraction)
                .total_w()
        })
        .sum()
}

/// r_q = exp(−σ Σ (q̂ − q)²) over `coordinates` (state indices).
pub fn pose_reward(sigma: f64, coordinates: &[usize], reference: &[f64], q: &[f64]) -> f64 {
    let error: f64 = coordinates
        .iter()
        .map(|&i| (reference[i] - q[i]).powi(2))
        .sum();
    (-sigma * error).exp()
}

/// exp(−σ Σ ‖p̂ − p‖²) over matching points.
pub fn point_reward(sigma: f64, reference: &[Vector2<f64>], actual: &[Vector2<f64>]) -> f64 {
    let error: f64 = reference
        .iter()
        .zip(actual)
        .map(|(r, p)| (r - p).norm_squared())
        .sum();
    (-sigma * error).exp()
}

/// The continuous-jump landing objective (the seed added "an extra objective to balance itself
/// while landing" without a formula; **decision**): while any foot touches the ground,
/// exp(−σ (x_COM − x̄_contact)²), the centre of mass over the mean contact point; 1 in flight.
pub fn landing_balance(sigma: f64, com_x: f64, contact_x: Option<f64>) -> f64 {
    match contact_x {
        Some(x) => (-sigma * (com_x - x).powi(2)).exp(),
        None => 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_are_one_at_the_reference_and_fall_away_from_it() {
        let q = [0.1, 0.2, -0.3];
        assert_eq!(pose_reward(10.0, &[0, 1, 2], &q, &q), 1.0);
        let moved = [0.1, 0.3, -0.3];
        let r = pose_reward(10.0, &[0, 1, 2], &q, &moved);
        assert!((r - (-10.0_f64 * 0.01).exp()).abs() < 1e-12);
        let p = [Vector2::new(0.1, -0.9)];
        assert_eq!(point_reward(20.0, &p, &p), 1.0);
        assert!(point_reward(20.0, &p, &[Vector2::new(0.2, -0.9)]) < 1.0);
        assert_eq!(landing_balance(50.0, 0.3, Some(0.3)), 1.0);
        assert!(landing_balance(50.0, 0.3, Some(0.5)) < 0.2);
        assert_eq!(landing_balance(50.0, 0.3, None), 1.0);
    }

    #[test]
    fn the_spec_combines_the_written_terms_as_the_total_and_bounds_it() {
        let config = RewardConfig {
            motor_work_weight: 0.01,
            metabolic_weight: 0.002,
            excitation_weight: 0.5,
            landing_balance_weight: 0.3,
            ..Default::default()
        };
        let terms = RewardTerms {
            pose: 0.5,
            end_effector: 0.25,
            center_of_mass: 0.8,
            motor_work_j: 3.0,
            metabolic_energy_j: 7.0,
            excitation: 0.2,
            landing_balance: 0.9,
        };
        let mut written = [0.0; REWARD_TERMS.len()];
        terms.write(&config, &mut written);
        let spec = config.spec(0.01);
        let expected = 0.1 - 0.01 * 3.0 - 0.002 * 7.0 - 0.5 * 0.2 + 0.3 * 0.9;
        assert!((spec.total(&written) - expected).abs() < 1e-12);
        let as_f32 = written.map(|v| v as f32);
        assert!((spec.total(&as_f32) - expected).abs() < 1e-6);
        // Each energy at most 10 MW × 10 ms = 10⁵ J; the imitation and balance at most 1.
        let (low, high) = spec.total_range();
        assert!((low - (-(0.01 + 0.002) * 1e5 - 0.5)).abs() < 1e-9, "{low}");
        assert!((high - 1.3).abs() < 1e-12, "{high}");
    }

    #[test]
    fn disabled_terms_leave_the_product() {
        let terms = RewardTerms {
            pose: 0.5,
            end_effector: 0.25,
            center_of_mass: 0.8,
            ..Default::default()
        };
        let mut config = RewardConfig::default();
        assert!((terms.imitation(&config) - 0.1).abs() < 1e-12);
        config.end_effector = false;
        assert!((terms.imitation(&config) - 0.4).abs() < 1e-12);
    }
}
