//! The metabolic rate of an activation solution: what a motion costs when its muscles work as
//! static optimisation asks, under that analysis' own assumptions.
//!
//! Per frame and muscle, with the activation a of the solution:
//!
//! - the fibre follows the path with a rigid tendon: l_M·cos α = L − l_s, with the constant
//!   pennated width l_M·sin α = l_opt·sin α_opt, so l_M = √((L − l_s)² + (l_opt sin α_opt)²)
//!   and v_M = (L − l_s)/l_M · L̇ (L, L̇ the path's length and lengthening speed);
//! - its force is the ideal generator's F = F_max·a along the tendon (no force–length–velocity
//!   scaling, as [`super::static_optimization()`] assumes), so F_T = F_active = F;
//! - the excitation equals the activation (no activation dynamics between frames);
//!
//! and the rate is the model's own [`Wang2012`](crate::muscle::Wang2012) energy model (the one
//! the task's reward and `gait eval` use), plus the basal 1.51 W/kg. It estimates what tracking
//! the motion costs with the least activation (Σa², not energy, is minimised, so it is not a
//! strict lower bound): the floor a learned controller of the same model meets when it tracks
//! that motion without co-contraction.

use super::muscle_paths::MusclePaths;
use super::trajectory::KinematicTrajectory;
use crate::model::Model;
use crate::muscle::metabolics::BASAL_W_PER_KG;
use crate::muscle::{Contraction, MetabolicRate};

/// Metabolic rates per frame and muscle of an activation solution.
#[derive(Debug, Clone, PartialEq)]
pub struct MetabolicEstimate {
    /// Frame times, s.
    pub times_s: Vec<f64>,
    /// The four parts of each muscle's rate per frame ([`Model::muscles`] order), W.
    pub rates: Vec<Vec<MetabolicRate>>,
    /// The model's mass, kg.
    pub body_mass_kg: f64,
}

impl MetabolicEstimate {
    /// Mean over the frames of muscle `m`'s rate, W.
    pub fn mean_muscle_w(&self, m: usize) -> f64 {
        mean(self.rates.iter().map(|frame| frame[m].total_w()))
    }

    /// Mean over the frames of the four parts summed over the muscles, W.
    pub fn mean_parts(&self) -> MetabolicRate {
        let frames = self.rates.len().max(1) as f64;
        let mut sum = MetabolicRate::default();
        for rate in self.rates.iter().flatten() {
            sum.activation_w += rate.activation_w;
            sum.maintenance_w += rate.maintenance_w;
            sum.shortening_w += rate.shortening_w;
            sum.work_w += rate.work_w;
        }
        MetabolicRate {
            activation_w: sum.activation_w / frames,
            maintenance_w: sum.maintenance_w / frames,
            shortening_w: sum.shortening_w / frames,
            work_w: sum.work_w / frames,
        }
    }

    /// Gross metabolic rate: the muscles' mean over the frames per kg of body, plus the basal
    /// 1.51 W/kg, W/kg.
    pub fn gross_w_per_kg(&self) -> f64 {
        BASAL_W_PER_KG + self.mean_parts().total_w() / self.body_mass_kg
    }
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if count == 0 { 0.0 } else { sum / count as f64 }
}

/// The metabolic rate of `activations` (per frame of `trajectory`, [`Model::muscles`] order,
/// e.g. [`super::StaticOptimizationResult::activations`]); see the [module](self) docs.
///
/// # Panics
/// When `activations` has not one row per frame, each of one entry per muscle.
pub fn metabolic_rate_of_activations(
    model: &Model,
    trajectory: &KinematicTrajectory,
    activations: &[Vec<f64>],
) -> MetabolicEstimate {
    let muscles = model.muscles.len();
    assert_eq!(
        activations.len(),
        trajectory.len(),
        "one activation row per frame"
    );
    let mut paths = MusclePaths::new(model);
    let mut rates = Vec::with_capacity(trajectory.len());
    for (k, a) in activations.iter().enumerate() {
        assert_eq!(a.len(), muscles, "one activation per muscle");
        let dynamics = paths.at(model, trajectory, k, a);
        let frame = model
            .muscles
            .iter()
            .zip(&dynamics.muscles)
            .zip(a)
            .map(|((muscle, sample), &activation)| {
                let p = muscle.contraction.parameters();
                let width = p.optimal_fiber_length_m * p.pennation_angle_at_optimal_rad.sin();
                let along = (sample.path.length_m - p.tendon_slack_length_m).max(0.0);
                let fiber_length = along.hypot(width);
                let force = p.max_isometric_force_n * activation;
                let contraction = Contraction {
                    fiber_length_m: fiber_length,
                    normalized_fiber_length: fiber_length / p.optimal_fiber_length_m,
                    fiber_velocity_m_per_s: along / fiber_length
                        * sample.path.lengthening_speed_m_per_s,
                    tendon_force_n: force,
                    active_fiber_force_n: force,
                    ..Contraction::default()
                };
                muscle.metabolics.rate(activation, activation, &contraction)
            })
            .collect();
        rates.push(frame);
    }
    MetabolicEstimate {
        times_s: trajectory.times_s.clone(),
        rates,
        body_mass_kg: model.total_mass_kg(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A still pose costs the maintenance and activation heat of the activations only (no
    /// shortening, no work), and nothing but the basal rate at zero activation.
    #[test]
    fn a_still_pose_costs_heat_only_and_nothing_at_rest() {
        let model = Model::load_default().unwrap();
        let dof = model.dof();
        let frames = 3;
        let trajectory = KinematicTrajectory {
            times_s: (0..frames).map(|k| k as f64 * 0.01).collect(),
            q: vec![model.default_q(); frames],
            qd: vec![vec![0.0; dof]; frames],
            qdd: vec![vec![0.0; dof]; frames],
            defaulted: Vec::new(),
        };
        let muscles = model.muscles.len();
        let rest = metabolic_rate_of_activations(&model, &trajectory, &vec![vec![0.0; muscles]; 3]);
        assert!((rest.gross_w_per_kg() - BASAL_W_PER_KG).abs() < 1e-12);
        let half = metabolic_rate_of_activations(&model, &trajectory, &vec![vec![0.5; muscles]; 3]);
        let parts = half.mean_parts();
        assert_eq!((parts.shortening_w, parts.work_w), (0.0, 0.0));
        // Each muscle's heat at u = a = 0.5 with f = 0.5 is m·[20 sin(π/4) + 66.5(1 − cos(π/4))]
        // (activation) plus m·g(l̃)·[37 sin(π/4) + 55.5(1 − cos(π/4))] (maintenance).
        let s = std::f64::consts::FRAC_PI_4.sin();
        for (m, muscle) in model.muscles.iter().enumerate() {
            let mass = muscle.metabolics.mass_kg;
            let activation_heat = mass * (20.0 * s + 66.5 * (1.0 - s));
            let maintenance_max = mass * (37.0 * s + 55.5 * (1.0 - s));
            let w = half.mean_muscle_w(m);
            assert!(
                w >= activation_heat && w <= activation_heat + maintenance_max + 1e-9,
                "{}: {w} W",
                muscle.name
            );
        }
    }
}
