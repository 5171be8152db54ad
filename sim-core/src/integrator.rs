//! Fixed-step integration of the equations of motion.
//!
//! The default is ROS2 with a 1 ms step: a 2nd-order, L-stable Rosenbrock W-method (Verwer,
//! Spee, Blom & Hundsdorfer, SIAM J. Sci. Comput. 20(4):1456–1480, 1999), linearly implicit in
//! the velocity-dependent forces. The choice was measured, not assumed (README, "Simulator
//! accuracy and speed"). The stiffest terms of these models are velocity terms: the
//! Hunt–Crossley friction below its 0.1 m/s transition velocity (≈ 10·f_n N·s/m, 7000 N·s/m for
//! a foot carrying body weight) and the contact damping. They bound explicit methods to steps
//! of a fraction of a millisecond: against OpenSim's error-controlled RungeKuttaMerson on
//! Human0914's 0.3 s passive fall, RK4 at 1 ms is off by 0.88° RMS and needs 0.25 ms to agree,
//! semi-implicit Euler needs ~0.1 ms; ROS2 treats those terms implicitly and is off by 0.65° at
//! 1 ms (0.21° at 0.5 ms) for two evaluations per step, and stays stable however hard a foot is
//! loaded. Its W-method property keeps second order with the approximate Jacobian used here
//! (damping only). A variable-step method would make the cost of an RL step depend on the
//! state; RK4 and semi-implicit Euler remain available.

use serde::{Deserialize, Serialize};

/// The integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical Runge–Kutta, 4 evaluations per step, 4th order.
    Rk4,
    /// Semi-implicit (symplectic) Euler: q̇ ← q̇ + h·q̈(q, q̇), then q ← q + h·q̇. One evaluation.
    SemiImplicitEuler,
    /// ROS2, the 2nd-order L-stable Rosenbrock W-method of Verwer, Spee, Blom & Hundsdorfer
    /// (SIAM J. Sci. Comput. 20(4), 1999), linearly implicit in the stiff velocity-dependent
    /// forces (contact damping and friction, PD damping). Two evaluations per step.
    #[default]
    Ros2,
}

/// Settings of the fixed-step integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegrationParameters {
    /// Method (default ROS2).
    #[serde(default)]
    pub integrator: Integrator,
    /// Longest integration step, s (default 0.001). A control step is split into equal steps
    /// no longer than this.
    #[serde(default = "default_max_step_s")]
    pub max_step_s: f64,
    /// A generalized speed above this magnitude is reported as divergence, rad/s or m/s
    /// (default 1000).
    #[serde(default = "default_divergence_speed")]
    pub divergence_speed: f64,
}

fn default_max_step_s() -> f64 {
    0.001
}

fn default_divergence_speed() -> f64 {
    1000.0
}

impl Default for IntegrationParameters {
    fn default() -> Self {
        Self {
            integrator: Integrator::Ros2,
            max_step_s: default_max_step_s(),
            divergence_speed: default_divergence_speed(),
        }
    }
}

impl IntegrationParameters {
    /// Number of equal integration steps that cover `dt_s`.
    pub fn substeps(&self, dt_s: f64) -> usize {
        ((dt_s / self.max_step_s) - 1e-9).ceil().max(1.0) as usize
    }
}
