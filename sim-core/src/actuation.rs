//! PD target-angle actuation of the torque-driven model.
//!
//! `τ = clamp(K_P·(q_target − q) − K_D·q̇, −τ_max, τ_max)`, applied as a generalized force on the
//! coordinate. The study's gains are K_P 100 N·m/rad (ankle 50), K_D 5 N·m·s/rad (ankle 2) and
//! τ_max 200 N·m (\[THESIS\] "Actions and Control", `../shared/design/model-params.toml`
//! `[thesis_controller]`).

/// The study's proportional gain for hips, knees and the pelvis-tilt residual, N·m/rad.
pub const STUDY_KP_N_M_PER_RAD: f64 = 100.0;
/// The study's proportional gain for ankles, N·m/rad.
pub const STUDY_ANKLE_KP_N_M_PER_RAD: f64 = 50.0;
/// The study's derivative gain for hips, knees and the pelvis-tilt residual, N·m·s/rad.
pub const STUDY_KD_N_M_S_PER_RAD: f64 = 5.0;
/// The study's derivative gain for ankles, N·m·s/rad.
pub const STUDY_ANKLE_KD_N_M_S_PER_RAD: f64 = 2.0;
/// The study's actuator torque limit, N·m.
pub const STUDY_MAX_TORQUE_N_M: f64 = 200.0;

/// A PD actuator on one free coordinate. Its control is the target value (rad or m).
#[derive(Debug, Clone, PartialEq)]
pub struct PdActuator {
    /// Actuator name (by convention the coordinate's name).
    pub name: String,
    /// State index of the driven coordinate.
    pub coordinate: usize,
    /// Index of the coordinate in [`crate::Model::coordinates`].
    pub(crate) coordinate_id: usize,
    /// Proportional gain, N·m/rad.
    pub kp: f64,
    /// Derivative gain, N·m·s/rad.
    pub kd: f64,
    /// Torque limit, N·m.
    pub max_torque: f64,
    /// Residual actuator between ground and the root body (the study's pelvis-tilt actuator).
    pub residual: bool,
}

impl PdActuator {
    /// Generalized force for `target` at coordinate value `q` and speed `qd`, N·m.
    #[inline]
    pub fn torque(&self, target: f64, q: f64, qd: f64) -> f64 {
        (self.kp * (target - q) - self.kd * qd).clamp(-self.max_torque, self.max_torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_torque_follows_the_law_and_saturates() {
        let knee = PdActuator {
            name: "knee_angle_r".into(),
            coordinate: 0,
            coordinate_id: 0,
            kp: STUDY_KP_N_M_PER_RAD,
            kd: STUDY_KD_N_M_S_PER_RAD,
            max_torque: STUDY_MAX_TORQUE_N_M,
            residual: false,
        };
        assert!((knee.torque(0.5, 0.2, 1.0) - (100.0 * 0.3 - 5.0)).abs() < 1e-12);
        assert_eq!(knee.torque(5.0, 0.0, 0.0), 200.0);
        assert_eq!(knee.torque(-5.0, 0.0, 0.0), -200.0);
    }
}
