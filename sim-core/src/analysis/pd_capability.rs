//! Whether the study's PD actuators can produce the moments a motion needs.
//!
//! A torque-driven model's action is a target inside the driven coordinate's range, turned into
//! τ = K_P (q_target − q) − K_D q̇ and clipped at the torque limit (`../shared/design/TASK.md`,
//! Models; [`PdActuator::torque`]). At a frame (q, q̇) the actuator can therefore give any
//! moment between its torques for the range's two ends, and nothing outside. Set against the
//! moments of [`inverse_dynamics`](super::inverse_dynamics()), this says where a reference is
//! out of the model's reach: no policy reproduces its exact motion there, however it is trained
//! (in double support the feet's shares of the ground force are an estimate, so there the
//! moments are one solution of several). A policy may still track the angles closely by moving
//! a little differently: the built-in walk's push-off is out of the left ankle's reach, and
//! torque walking tracks it within 5°.

use super::{AnalysisError, InverseDynamicsResult, KinematicTrajectory};
use crate::Model;
use crate::actuation::PdActuator;

/// One PD actuator's reach along a motion.
#[derive(Debug, Clone, PartialEq)]
pub struct PdReach {
    /// Actuator name.
    pub actuator: String,
    /// Frames compared.
    pub frames: usize,
    /// Frames whose required moment lies outside what the actuator can give.
    pub frames_out_of_reach: usize,
    /// The frame the required moment lies furthest outside the reach, if any.
    pub worst: Option<PdShortfall>,
}

/// The required moment and the actuator's reach at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdShortfall {
    /// Frame time, s.
    pub time_s: f64,
    /// Moment inverse dynamics requires, N·m.
    pub required_n_m: f64,
    /// Smallest and largest moment the actuator can give at the frame's q and q̇, N·m.
    pub reach_n_m: (f64, f64),
}

impl PdShortfall {
    /// How far the required moment lies outside the reach, N·m (0 inside it).
    pub fn excess_n_m(&self) -> f64 {
        let (low, high) = self.reach_n_m;
        (low - self.required_n_m)
            .max(self.required_n_m - high)
            .max(0.0)
    }
}

/// The reach of every joint PD actuator of `model` (residual actuators on the root aside: the
/// root's generalized force is the ground's, not a joint's) along `trajectory`, whose moments
/// are `moments`.
pub fn pd_reach(
    model: &Model,
    trajectory: &KinematicTrajectory,
    moments: &InverseDynamicsResult,
) -> Result<Vec<PdReach>, AnalysisError> {
    if moments.generalized_forces.len() != trajectory.q.len() {
        return Err(AnalysisError::FrameMismatch {
            trajectory: trajectory.q.len(),
            moments: moments.generalized_forces.len(),
        });
    }
    Ok(model
        .actuators()
        .iter()
        .filter(|a| !a.residual)
        .map(|actuator| reach_of(model, actuator, trajectory, moments))
        .collect())
}

fn reach_of(
    model: &Model,
    actuator: &PdActuator,
    trajectory: &KinematicTrajectory,
    moments: &InverseDynamicsResult,
) -> PdReach {
    let i = actuator.coordinate;
    let [low, high] = model.free_coordinate(i).range;
    let mut reach = PdReach {
        actuator: actuator.name.clone(),
        frames: trajectory.q.len(),
        frames_out_of_reach: 0,
        worst: None,
    };
    for (k, forces) in moments.generalized_forces.iter().enumerate() {
        let (q, qd) = (trajectory.q[k][i], trajectory.qd[k][i]);
        let frame = PdShortfall {
            time_s: trajectory.times_s[k],
            required_n_m: forces[i],
            reach_n_m: (actuator.torque(low, q, qd), actuator.torque(high, q, qd)),
        };
        if frame.excess_n_m() > 0.0 {
            reach.frames_out_of_reach += 1;
            if reach
                .worst
                .is_none_or(|w| frame.excess_n_m() > w.excess_n_m())
            {
                reach.worst = Some(frame);
            }
        }
    }
    reach
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One frame of the torque model at rest with the right knee at −90°.
    fn knee_frame(
        model: &Model,
        knee_moment_n_m: f64,
    ) -> (KinematicTrajectory, InverseDynamicsResult) {
        let knee = model.state_index("knee_angle_r").unwrap();
        let mut q = model.default_state().q;
        q[knee] = (-90.0f64).to_radians();
        let dof = model.dof();
        let mut forces = vec![0.0; dof];
        forces[knee] = knee_moment_n_m;
        let trajectory = KinematicTrajectory {
            times_s: vec![0.5],
            q: vec![q],
            qd: vec![vec![0.0; dof]],
            qdd: vec![vec![0.0; dof]],
            defaulted: Vec::new(),
        };
        let moments = InverseDynamicsResult {
            times_s: vec![0.5],
            generalized_forces: vec![forces],
            vertical_contact_force_n: vec![0.0],
            contact_forces: vec![Vec::new()],
        };
        (trajectory, moments)
    }

    #[test]
    fn the_knee_reaches_k_p_times_the_way_to_its_range_end() {
        let model = Model::load("torque").unwrap();
        // Knee range −120°…10° (the model file), K_P 100 N·m/rad (TASK.md): from −90° at rest
        // it extends with at most 100 · 100° = 174.5 N·m and flexes with at most 52.4 N·m.
        let knee = |moment: f64| {
            let (trajectory, moments) = knee_frame(&model, moment);
            let reach = pd_reach(&model, &trajectory, &moments).unwrap();
            assert!(
                reach.iter().all(|r| r.actuator != "pelvis_tilt"),
                "{reach:?}"
            );
            reach
                .into_iter()
                .find(|r| r.actuator == "knee_angle_r")
                .unwrap()
        };
        let within = knee(150.0);
        assert_eq!((within.frames, within.frames_out_of_reach), (1, 0));
        assert!(within.worst.is_none());
        let beyond = knee(190.0).worst.unwrap();
        let (low, high) = beyond.reach_n_m;
        // (The file gives the range in radians to 5 digits: 1e-4 N·m.)
        assert!((high - 100.0 * 100f64.to_radians()).abs() < 1e-4, "{high}");
        assert!((low + 100.0 * 30f64.to_radians()).abs() < 1e-4, "{low}");
        assert!((beyond.excess_n_m() - (190.0 - high)).abs() < 1e-12);
        assert_eq!(beyond.time_s, 0.5);
        assert!(
            knee(-60.0)
                .worst
                .is_some_and(|w| (w.excess_n_m() - (low + 60.0)).abs() < 1e-9)
        );
    }
}
