//! Static optimisation: muscle activations that reproduce the inverse-dynamics joint moments,
//! frame by frame, with the least effort.
//!
//! At each frame, with the moment arms R(q) (m; `R[j][m] = −∂L_m/∂q_j`, [`Dynamics::moment_arms`])
//! and each muscle's maximum isometric force F_max,m (N), the study's problem is
//!
//! ```text
//! minimise   Σ_m a_m^p + Σ_j (r_j / r_opt)²
//! subject to Σ_m R[j][m]·F_max,m·a_m + r_j = τ_j   for every actuated coordinate j,
//!            a_min ≤ a_m ≤ 1,
//! ```
//!
//! i.e. OpenSim's `StaticOptimization` analysis (Anderson & Pandy 2001, "Static and dynamic
//! optimization solutions for gait are practically equivalent", J. Biomech. 34:153–161) with
//! `use_model_force_length_velocity_curve = false`: each muscle is an ideal force generator
//! F = F_max·a, without force–length–velocity scaling, passive fibre force or tendon. The
//! actuated coordinates are every free coordinate not of the root segment (hips, knees,
//! ankles); the root's (pelvis) generalized forces are the residuals of inverse dynamics,
//! which no muscle can balance. Each actuated coordinate has a reserve actuator r_j (N·m, or N
//! for a translation), as OpenSim's reserve `CoordinateActuator`s, whose "activation"
//! r_j/r_opt enters the objective squared: with r_opt = 1 N·m (the default) a reserve
//! of 10 N·m costs as much as 100 muscles at full activation, so reserves stay near zero where
//! the muscles can produce the moment, and an infeasible frame still has a solution whose
//! reserves show what the muscles lack.
//!
//! p = 2 (the default, OpenSim's `activation_exponent`) is a quadratic program; any p > 1 is
//! solved exactly as a power-cone program (minimise Σ t with t ≥ |a|ᵖ), both by Clarabel
//! (see `qp.rs`). Unlike OpenSim, which raises reserve activations to the same p, reserves
//! always cost their square: |r/r_opt|ᵖ of a reserve of tens of N·m dwarfs the muscles' terms
//! by 10⁴ and stalls the interior-point iteration, and a quadratic penalty serves the reserves'
//! purpose (last resort, near zero where the muscles suffice) for every p.

use super::AnalysisError;
use super::inverse_dynamics::InverseDynamicsResult;
use super::muscle_paths::MusclePaths;
use super::qp::ConvexProgram;
use super::trajectory::KinematicTrajectory;
use crate::dynamics::Dynamics;
use crate::model::Model;

/// Options of [`static_optimization`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticOptimizationOptions {
    /// Exponent p of the effort Σ aᵖ (OpenSim's `activation_exponent`), > 1; default 2.
    pub activation_exponent: f64,
    /// Optimal force r_opt of every reserve actuator, N·m (N for a translation); the reserve's
    /// cost is (r/r_opt)². Default 1: reserves are a last resort.
    pub reserve_optimal_force: f64,
    /// Bound activations below by each muscle's minimum activation (Millard2012: 0.01) instead
    /// of 0 (OpenSim's default lower control bound). Default false.
    pub use_minimum_activation: bool,
}

impl Default for StaticOptimizationOptions {
    fn default() -> Self {
        Self {
            activation_exponent: 2.0,
            reserve_optimal_force: 1.0,
            use_minimum_activation: false,
        }
    }
}

/// Activations, forces and reserves per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticOptimizationResult {
    /// Frame times, s.
    pub times_s: Vec<f64>,
    /// State indices of the actuated coordinates, the columns of `reserves`,
    /// `muscle_moments` and `moment_errors`.
    pub coordinates: Vec<usize>,
    /// Activation per frame and muscle ([`Model::muscles`] order), in [a_min, 1].
    pub activations: Vec<Vec<f64>>,
    /// Muscle force F_max·a per frame and muscle, N.
    pub muscle_forces_n: Vec<Vec<f64>>,
    /// Reserve actuator per frame and actuated coordinate, N·m (N for a translation).
    pub reserves: Vec<Vec<f64>>,
    /// Σ_m R·F of the muscles per frame and actuated coordinate, N·m.
    pub muscle_moments: Vec<Vec<f64>>,
    /// Muscle moment minus the inverse-dynamics moment per frame and actuated coordinate, N·m
    /// (−reserve, up to the solver's tolerance).
    pub moment_errors: Vec<Vec<f64>>,
}

impl StaticOptimizationResult {
    /// Root-mean-square over the frames of the moment error of actuated coordinate `column`
    /// (index into [`Self::coordinates`]), N·m.
    pub fn rms_moment_error(&self, column: usize) -> f64 {
        rms(self.moment_errors.iter().map(|e| e[column]))
    }

    /// Largest activation of muscle `m` over the frames.
    pub fn max_activation(&self, m: usize) -> f64 {
        self.activations
            .iter()
            .map(|a| a[m])
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Largest |reserve| over the frames and coordinates, N·m (N for a translation).
    pub fn max_abs_reserve(&self) -> f64 {
        self.reserves
            .iter()
            .flatten()
            .fold(0.0, |m, r| m.max(r.abs()))
    }
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if count == 0 {
        0.0
    } else {
        (sum / count as f64).sqrt()
    }
}

/// The actuated coordinates of `model`: every free coordinate not of the root segment, in
/// state order.
pub fn actuated_coordinates(model: &Model) -> Vec<usize> {
    let root: &[usize] = model
        .segments
        .iter()
        .find(|s| s.parent.is_none())
        .map(|s| s.own_coordinates.as_slice())
        .unwrap_or(&[]);
    (0..model.dof()).filter(|c| !root.contains(c)).collect()
}

/// Static optimisation of the inverse-dynamics moments `moments` of `trajectory` (same frames)
/// with the muscles of `model` (see the [module](self) docs).
pub fn static_optimization(
    model: &Model,
    trajectory: &KinematicTrajectory,
    moments: &InverseDynamicsResult,
    options: &StaticOptimizationOptions,
) -> Result<StaticOptimizationResult, AnalysisError> {
    check_inputs(model, trajectory, moments, options)?;
    let (p, r_opt) = (options.activation_exponent, options.reserve_optimal_force);
    let coordinates = actuated_coordinates(model);
    let f_max: Vec<f64> = model
        .muscles
        .iter()
        .map(|m| m.contraction.parameters().max_isometric_force_n)
        .collect();
    let lower = lower_bounds(model, options);
    let mut paths = MusclePaths::new(model);
    let mut arms = vec![0.0; model.dof()];
    let mut result = StaticOptimizationResult {
        times_s: trajectory.times_s.clone(),
        coordinates: coordinates.clone(),
        activations: Vec::with_capacity(trajectory.len()),
        muscle_forces_n: Vec::with_capacity(trajectory.len()),
        reserves: Vec::with_capacity(trajectory.len()),
        muscle_moments: Vec::with_capacity(trajectory.len()),
        moment_errors: Vec::with_capacity(trajectory.len()),
    };
    for k in 0..trajectory.len() {
        let dynamics = paths.at(model, trajectory, k, &lower);
        let strength = strengths(model, dynamics, &coordinates, &f_max, &mut arms);
        let tau: Vec<f64> = coordinates
            .iter()
            .map(|&c| moments.generalized_forces[k][c])
            .collect();
        let (a, reserves) = solve_frame(&strength, &tau, &lower, r_opt, p).map_err(|status| {
            AnalysisError::OptimizationFailed {
                time_s: trajectory.times_s[k],
                status: format!("{:?}", status.0),
            }
        })?;
        result.push_frame(&strength, &tau, &f_max, a, reserves);
    }
    Ok(result)
}

/// Refuses an exponent p ≤ 1, a reserve optimal force ≤ 0, a model without muscles and
/// moments whose frames are not the trajectory's.
fn check_inputs(
    model: &Model,
    trajectory: &KinematicTrajectory,
    moments: &InverseDynamicsResult,
    options: &StaticOptimizationOptions,
) -> Result<(), AnalysisError> {
    let p = options.activation_exponent;
    if !(p.is_finite() && p > 1.0) {
        return Err(AnalysisError::InvalidOption {
            name: "activation exponent",
            value: p,
            expected: "a number above 1",
        });
    }
    let r_opt = options.reserve_optimal_force;
    if !(r_opt.is_finite() && r_opt > 0.0) {
        return Err(AnalysisError::InvalidOption {
            name: "reserve optimal force",
            value: r_opt,
            expected: "a positive number of N·m",
        });
    }
    if model.muscles.is_empty() {
        return Err(AnalysisError::NoMuscles);
    }
    if moments.generalized_forces.len() != trajectory.len() {
        return Err(AnalysisError::FrameMismatch {
            trajectory: trajectory.len(),
            moments: moments.generalized_forces.len(),
        });
    }
    Ok(())
}

/// Each muscle's lower activation bound: its minimum activation or 0, as `options` choose.
fn lower_bounds(model: &Model, options: &StaticOptimizationOptions) -> Vec<f64> {
    model
        .muscles
        .iter()
        .map(|m| {
            if options.use_minimum_activation {
                m.activation.minimum_activation
            } else {
                0.0
            }
        })
        .collect()
}

/// strength[j][m] = R[j][m]·F_max,m, N·m per unit activation, at the kinematics `dynamics`
/// holds; `arms` is scratch of one entry per free coordinate.
fn strengths(
    model: &Model,
    dynamics: &Dynamics,
    coordinates: &[usize],
    f_max: &[f64],
    arms: &mut [f64],
) -> Vec<Vec<f64>> {
    let muscles = model.muscles.len();
    let mut strength = vec![vec![0.0; muscles]; coordinates.len()];
    for m in 0..muscles {
        dynamics.moment_arms(model, m, arms);
        for (j, &c) in coordinates.iter().enumerate() {
            strength[j][m] = arms[c] * f_max[m];
        }
    }
    strength
}

impl StaticOptimizationResult {
    /// Appends one frame's solution: activations `a`, `reserves` (N·m), and from them the
    /// muscle forces (N), moments and moment errors against `tau` (N·m).
    fn push_frame(
        &mut self,
        strength: &[Vec<f64>],
        tau: &[f64],
        f_max: &[f64],
        a: Vec<f64>,
        reserves: Vec<f64>,
    ) {
        let muscle_moments: Vec<f64> = strength
            .iter()
            .map(|row| row.iter().zip(&a).map(|(s, a)| s * a).sum())
            .collect();
        self.moment_errors
            .push(muscle_moments.iter().zip(tau).map(|(m, t)| m - t).collect());
        self.muscle_forces_n
            .push(a.iter().zip(f_max).map(|(a, f)| a * f).collect());
        self.activations.push(a);
        self.reserves.push(reserves);
        self.muscle_moments.push(muscle_moments);
    }
}

/// One frame's program: activations (clamped into [lower, 1] against the solver's last 1e-8)
/// and reserves (N·m) for the moments `tau` given `strength[j][m] = R·F_max` (N·m).
pub(crate) fn solve_frame(
    strength: &[Vec<f64>],
    tau: &[f64],
    lower: &[f64],
    reserve_optimal_force: f64,
    exponent: f64,
) -> Result<(Vec<f64>, Vec<f64>), super::qp::NotSolved> {
    let (muscles, joints) = (lower.len(), tau.len());
    // Unknowns: a (muscles), ρ = r/r_opt (joints), then for p ≠ 2 the epigraph variables t of
    // the muscles. Reserves cost ρ² whatever p: with |ρ|ᵖ a reserve of tens of N·m makes the
    // objective 10⁴ times that of the muscles, and the interior-point iteration stalls.
    let quadratic = exponent == 2.0;
    let unknowns = muscles + joints;
    let mut program = ConvexProgram::new(if quadratic {
        unknowns
    } else {
        unknowns + muscles
    });
    for m in 0..muscles {
        if quadratic {
            program.add_square(m, 1.0);
        } else {
            program.add_linear(unknowns + m, 1.0);
            program.power_epigraph(unknowns + m, m, exponent);
        }
    }
    for j in 0..joints {
        program.add_square(muscles + j, 1.0);
    }
    for (j, row) in strength.iter().enumerate() {
        let mut form: Vec<(usize, f64)> = row
            .iter()
            .enumerate()
            // Moment arms of 1e-13 m are round-off of muscles that do not cross the joint.
            .filter(|(_, s)| s.abs() > 1e-9)
            .map(|(m, s)| (m, *s))
            .collect();
        form.push((muscles + j, reserve_optimal_force));
        program.equal(form, tau[j]);
    }
    for (m, &low) in lower.iter().enumerate() {
        program.at_most(vec![(m, 1.0)], 1.0);
        program.at_most(vec![(m, -1.0)], -low);
    }
    let x = program.solve()?;
    let activations = (0..muscles).map(|m| x[m].clamp(lower[m], 1.0)).collect();
    let reserves = (0..joints)
        .map(|j| x[muscles + j] * reserve_optimal_force)
        .collect();
    Ok((activations, reserves))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tolerance on solutions of the hand-worked programs: Clarabel's gap tolerances here are
    /// 1e-11 (relative), and the numbers are O(1).
    const TOLERANCE: f64 = 1e-5;

    /// One joint, two muscles of strengths s₁ = 100, s₂ = 50 N·m, τ = 60 N·m, huge reserve
    /// cost. Minimising a₁² + a₂² on s₁a₁ + s₂a₂ = τ gives a ∝ s: aᵢ = sᵢ·τ/(s₁² + s₂²), so
    /// a₁ = 100·60/12500 = 0.48, a₂ = 0.24.
    #[test]
    fn two_muscles_one_joint_share_by_strength() {
        let (a, r) = solve_frame(&[vec![100.0, 50.0]], &[60.0], &[0.0, 0.0], 1e-3, 2.0).unwrap();
        assert!((a[0] - 0.48).abs() < TOLERANCE, "{a:?}");
        assert!((a[1] - 0.24).abs() < TOLERANCE, "{a:?}");
        assert!(r[0].abs() < 1e-3, "reserve {r:?}");
    }

    /// The same joint asked for 200 N·m, more than both muscles make at full activation
    /// (150 N·m): both saturate at 1 and the reserve supplies the missing 50 N·m.
    #[test]
    fn infeasible_moment_goes_to_the_reserve() {
        let (a, r) = solve_frame(&[vec![100.0, 50.0]], &[200.0], &[0.0, 0.0], 1.0, 2.0).unwrap();
        assert!(
            (a[0] - 1.0).abs() < TOLERANCE && (a[1] - 1.0).abs() < TOLERANCE,
            "{a:?}"
        );
        assert!((r[0] - 50.0).abs() < 1e-3, "reserve {r:?}");
    }

    /// A flexor (s = 80) and an extensor (s = −40) asked for −20 N·m: the extensor works
    /// alone, a₂ = 0.5, and the flexor stays at its lower bound 0 (co-contraction only costs).
    #[test]
    fn antagonist_rests_at_its_lower_bound() {
        let (a, _) = solve_frame(&[vec![80.0, -40.0]], &[-20.0], &[0.0, 0.0], 1e-3, 2.0).unwrap();
        assert!(a[0].abs() < TOLERANCE, "{a:?}");
        assert!((a[1] - 0.5).abs() < TOLERANCE, "{a:?}");
    }

    /// p = 3: stationarity 3aᵢ² = λ·sᵢ gives aᵢ ∝ √sᵢ: with s = (100, 25) and τ = 50,
    /// a₂ = a₁/2 and 100a₁ + 12.5a₁ = 50, a₁ = 4/9.
    #[test]
    fn other_exponents_use_the_power_cone() {
        let (a, _) = solve_frame(&[vec![100.0, 25.0]], &[50.0], &[0.0, 0.0], 1e-3, 3.0).unwrap();
        assert!((a[0] - 4.0 / 9.0).abs() < TOLERANCE, "{a:?}");
        assert!((a[1] - 2.0 / 9.0).abs() < TOLERANCE, "{a:?}");
    }
}
