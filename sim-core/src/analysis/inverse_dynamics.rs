//! Inverse dynamics: the generalized forces a kinematic trajectory requires, with the foot
//! contact forces the simulator's own contact model produces at those kinematics.
//!
//! At each frame `τ = M(q)·q̈ − h(q, q̇)`, where h holds gravity, Coriolis terms, Hunt–Crossley
//! contact, coordinate limit forces and springs (no actuator, no muscle). τ on hips, knees and
//! ankles are the net joint moments; τ on the root coordinates (pelvis) are residuals, small
//! when the recorded motion and the computed contact forces are consistent.
//!
//! Recorded kinematics rarely put the feet at exactly the model's ground height, so
//! [`ground_offset`] first shifts `pelvis_ty` until the contact forces carry body weight on
//! average over the trajectory (Σ F_y = m·g·T), a one-number calibration (bisection) of what
//! force plates would otherwise provide.

use super::AnalysisError;
use super::trajectory::KinematicTrajectory;
use crate::dynamics::{Dynamics, ForceSelection, StateView};
use crate::model::Model;

/// Generalized forces per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseDynamicsResult {
    /// Frame times, s.
    pub times_s: Vec<f64>,
    /// Required generalized force per frame and free coordinate, N·m or N.
    pub generalized_forces: Vec<Vec<f64>>,
    /// Total vertical contact force per frame, N.
    pub vertical_contact_force_n: Vec<f64>,
}

/// Inverse dynamics of `trajectory` (contact forces from the model's contact law).
pub fn inverse_dynamics(model: &Model, trajectory: &KinematicTrajectory) -> InverseDynamicsResult {
    let mut dynamics = Dynamics::new(model);
    let selection = ForceSelection::unactuated(true, true);
    let mut generalized_forces = Vec::with_capacity(trajectory.len());
    let mut vertical = Vec::with_capacity(trajectory.len());
    for k in 0..trajectory.len() {
        let (q, qd, qdd) = (&trajectory.q[k], &trajectory.qd[k], &trajectory.qdd[k]);
        dynamics.assemble(
            model,
            &StateView {
                q,
                qd,
                activation: &[],
                fiber_length: &[],
            },
            &[],
            selection,
        );
        let mass = dynamics.mass();
        let forces = dynamics.generalized_forces();
        generalized_forces.push(
            (0..model.dof())
                .map(|i| (0..model.dof()).map(|j| mass[(i, j)] * qdd[j]).sum::<f64>() - forces[i])
                .collect(),
        );
        vertical.push(dynamics.contacts.iter().map(|c| c.force.y).sum());
    }
    InverseDynamicsResult {
        times_s: trajectory.times_s.clone(),
        generalized_forces,
        vertical_contact_force_n: vertical,
    }
}

/// The `pelvis_ty` offset (m) at which the mean vertical contact force over the trajectory
/// equals body weight, searched in ±0.3 m by bisection.
pub fn ground_offset(
    model: &Model,
    trajectory: &KinematicTrajectory,
) -> Result<f64, AnalysisError> {
    let ty = model
        .state_index("pelvis_ty")
        .ok_or(AnalysisError::NoVerticalCoordinate)?;
    let weight = -model.total_mass_kg() * model.gravity().y;
    let mut dynamics = Dynamics::new(model);
    let selection = ForceSelection::unactuated(true, false);
    let mut q = vec![0.0; model.dof()];
    let mut mean_force = |offset: f64| {
        let mut total = 0.0;
        for k in 0..trajectory.len() {
            q.copy_from_slice(&trajectory.q[k]);
            q[ty] += offset;
            dynamics.assemble(
                model,
                &StateView {
                    q: &q,
                    qd: &trajectory.qd[k],
                    activation: &[],
                    fiber_length: &[],
                },
                &[],
                selection,
            );
            total += dynamics.contacts.iter().map(|c| c.force.y).sum::<f64>();
        }
        total / trajectory.len() as f64 - weight
    };
    let (mut low, mut high) = (-0.3, 0.3);
    if mean_force(low) < 0.0 || mean_force(high) > 0.0 {
        return Err(AnalysisError::NoGroundContact);
    }
    for _ in 0..60 {
        let mid = 0.5 * (low + high);
        if mean_force(mid) > 0.0 {
            low = mid
        } else {
            high = mid
        }
    }
    Ok(0.5 * (low + high))
}
