//! Fixed-step integration of the equations of motion.
//!
//! The default is the classical 4th-order Runge–Kutta method with a 1 ms step. The choice was
//! measured, not assumed (numbers in the README's "Simulator accuracy and speed" section): the
//! stiffest dynamics of these models are the Hunt–Crossley contact (normal stiffness of
//! ≈ 3·10⁴ N/m on a 1.6 kg foot) and the friction law's viscous regime below the 0.1 m/s
//! transition velocity (≈ 10·f_n N·s/m), which bound explicit methods to steps of about a
//! millisecond. Within that bound RK4 is accurate enough to follow OpenSim's error-controlled
//! integrator to well under the 1° / 2 mm agreement targets over 0.3 s, while semi-implicit
//! (symplectic) Euler, also offered, needs a step about ten times smaller for the same
//! trajectory error, which costs more than RK4's four evaluations. A variable-step method would
//! make RL episodes non-deterministic in cost and is left out on purpose.

use serde::{Deserialize, Serialize};

/// The integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical Runge–Kutta, 4 evaluations per step, 4th order.
    #[default]
    Rk4,
    /// Semi-implicit (symplectic) Euler: q̇ ← q̇ + h·q̈(q, q̇), then q ← q + h·q̇. One evaluation.
    SemiImplicitEuler,
}

/// Settings of the fixed-step integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegrationParameters {
    /// Method (default RK4).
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
            integrator: Integrator::Rk4,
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
