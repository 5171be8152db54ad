//! Fixed-step integration of the equations of motion.
//!
//! The default is linearly implicit Euler with a 1 ms step (MuJoCo's "implicitfast" scheme,
//! Todorov, Erez & Tassa, IROS 2012, extended to the muscle states). The choice was measured
//! against OpenSim, not assumed (README, "Simulator accuracy and speed"):
//!
//! - The stiffest terms of these models are velocity terms: the Hunt–Crossley friction below its
//!   0.1 m/s transition velocity (≈ 10·f_n N·s/m, 7000 N·s/m for a foot carrying body weight)
//!   and the contact damping. Explicit methods need a fraction of a millisecond for them
//!   (against OpenSim's error-controlled RungeKuttaMerson on Human0914's 0.3 s passive fall, RK4
//!   at 1 ms is off by 0.88° RMS, semi-implicit Euler needs ~0.1 ms). Implicit Euler solves
//!   (M − hD)·Δq̇ = h·h with D = ∂h/∂q̇ of those terms, which costs no more than the explicit
//!   solve of M·q̈ = h: one evaluation per step.
//! - Each fibre length is linearly implicit in its own slope ∂l̇_M/∂l_M and, through the path,
//!   follows the skeleton over the step (∂l̇_M/∂L·L̇). Without that coupling a fibre lags its
//!   path by one step, which cost 0.9° RMS on Human0914's 0.3 s muscle-driven test.
//! - Measured on the 0.3 s tests at 1 ms: passive fall 0.50° RMS (Human0914), muscle-driven
//!   0.35° (Human0914), 0.54° and 0.38° (osim-rl's Thelen models); at 2 ms 0.41° and 0.71° on
//!   Human0914. ROS2 (2nd order, two evaluations per step) is off by 0.65° on the passive fall
//!   at 1 ms and 0.19° on the muscle-driven test.
//!
//! A variable-step method would make the cost of an RL step depend on the state; RK4,
//! semi-implicit Euler and ROS2 remain available.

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
    Ros2,
    /// Linearly implicit Euler (MuJoCo's "implicitfast"): the velocity update solves
    /// (M − hD)·Δq̇ = h·h(q, q̇) with D = ∂h/∂q̇ of the stiff velocity-dependent forces, then
    /// q ← q + h·q̇; muscle states are linearly implicit in their own diagonal slope. One
    /// evaluation per step, 1st order.
    #[default]
    ImplicitEuler,
}

/// Settings of the fixed-step integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegrationParameters {
    /// Method (default linearly implicit Euler, [`Integrator::ImplicitEuler`]).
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
            integrator: Integrator::ImplicitEuler,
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
