//! What every contraction model takes and returns: muscle–tendon parameters and the state of
//! fibre and tendon at one instant.

/// Parameters shared by the Hill-type contraction models (OpenSim `Muscle` properties).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleParameters {
    /// Maximum isometric force F_max, N.
    pub max_isometric_force_n: f64,
    /// Optimal fibre length l_opt, m.
    pub optimal_fiber_length_m: f64,
    /// Tendon slack length l_s, m.
    pub tendon_slack_length_m: f64,
    /// Pennation angle at optimal fibre length α_opt, rad.
    pub pennation_angle_at_optimal_rad: f64,
    /// Maximum contraction velocity v_max, optimal fibre lengths per second.
    pub max_contraction_velocity_lopt_per_s: f64,
}

/// Fibre and tendon at one state, as a contraction model computes them.
///
/// Forces are tensions (≥ 0 in normal operation); the fibre velocity is positive when the fibre
/// lengthens. Normalized quantities use l_opt, l_opt·v_max and F_max.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Contraction {
    /// Fibre length l_M (after clamping to the model's minimum), m.
    pub fiber_length_m: f64,
    /// Fibre lengthening velocity dl_M/dt, m/s (the derivative of the fibre-length state).
    pub fiber_velocity_m_per_s: f64,
    /// Pennation angle α, rad.
    pub pennation_angle_rad: f64,
    /// Tendon length l_T, m.
    pub tendon_length_m: f64,
    /// Tendon force, N: the force the muscle–tendon unit applies along its path.
    pub tendon_force_n: f64,
    /// Total fibre force along the fibre, N.
    pub fiber_force_n: f64,
    /// Active fibre force a·F_max·f_L·f_V along the fibre, N.
    pub active_fiber_force_n: f64,
    /// Passive fibre force (elastic plus damping) along the fibre, N.
    pub passive_fiber_force_n: f64,
    /// l_M / l_opt.
    pub normalized_fiber_length: f64,
    /// (dl_M/dt) / (l_opt·v_max).
    pub normalized_fiber_velocity: f64,
    /// Active force–length multiplier f_L.
    pub force_length_multiplier: f64,
    /// Force–velocity multiplier f_V.
    pub force_velocity_multiplier: f64,
    /// The fibre sits at its minimum length and may not shorten further (velocity set to 0).
    pub clamped: bool,
}

/// Partial derivatives of the fibre velocity dl_M/dt of a compliant-tendon muscle, for
/// linearly implicit integration (both 0 with a rigid tendon or a clamped fibre).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FiberVelocitySlopes {
    /// ∂(dl_M/dt)/∂l_M at fixed path length, 1/s.
    pub per_fiber_length: f64,
    /// ∂(dl_M/dt)/∂L at fixed fibre length (L the path length), 1/s.
    pub per_path_length: f64,
}

/// The kinematic input of a contraction model: the path's length and lengthening speed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathMotion {
    /// Muscle–tendon (path) length, m.
    pub length_m: f64,
    /// Path lengthening speed, m/s.
    pub lengthening_speed_m_per_s: f64,
}
