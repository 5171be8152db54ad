//! Muscle–tendon units: path geometry, activation dynamics, contraction models (OpenSim's
//! Millard2012EquilibriumMuscle and Thelen2003Muscle) and metabolic energy.

pub mod activation;
pub mod contraction;
pub mod curves;
pub mod metabolics;
pub mod millard;
pub mod path;
pub mod pennation;
pub mod thelen;

use thiserror::Error;

pub use activation::ActivationDynamics;
pub use contraction::{Contraction, FiberVelocitySlopes, MuscleParameters, PathMotion};
pub use metabolics::{MetabolicRate, Wang2012};
pub use millard::{MillardError, MillardMuscle};
pub use path::MusclePath;
pub use thelen::{ThelenError, ThelenMuscle};

/// Why a muscle cannot be built or initialised.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MuscleError {
    /// A Millard2012 muscle's parameters or equilibrium.
    #[error(transparent)]
    Millard(#[from] MillardError),
    /// A Thelen2003 muscle's parameters or equilibrium.
    #[error(transparent)]
    Thelen(#[from] ThelenError),
}

/// How a muscle's fibre and tendon produce force.
#[derive(Debug, Clone)]
#[allow(
    clippy::large_enum_variant,
    reason = "muscles are stored inline in one Vec; boxing would add a pointer chase per evaluation"
)]
pub enum ContractionModel {
    /// OpenSim `Millard2012EquilibriumMuscle`.
    Millard(MillardMuscle),
    /// OpenSim `Thelen2003Muscle`.
    Thelen(ThelenMuscle),
}

impl ContractionModel {
    /// Fibre and tendon at activation `a`, fibre-length state and path motion, with the
    /// partial derivatives of the fibre velocity for linearly implicit integration.
    #[inline]
    pub fn contraction_and_slope(
        &self,
        activation: f64,
        fiber_length_m: f64,
        path: PathMotion,
    ) -> (Contraction, FiberVelocitySlopes) {
        self.contraction_from_guess(activation, fiber_length_m, path, 0.0)
    }

    /// [`Self::contraction_and_slope`] with a Millard fibre-velocity solve started from the
    /// normalized velocity `guess` (see [`MillardMuscle::contraction_from_guess`]; Thelen's
    /// velocity is explicit and ignores it).
    #[inline]
    pub fn contraction_from_guess(
        &self,
        activation: f64,
        fiber_length_m: f64,
        path: PathMotion,
        guess: f64,
    ) -> (Contraction, FiberVelocitySlopes) {
        match self {
            Self::Millard(m) => m.contraction_from_guess(activation, fiber_length_m, path, guess),
            Self::Thelen(m) => {
                // One-sided differences of 1e-7·l_opt suffice for the approximate Jacobian of
                // a linearly implicit step.
                let contraction = m.contraction(activation, fiber_length_m, path);
                let step = 1e-7 * m.parameters().optimal_fiber_length_m;
                let difference = |nudged: Contraction| {
                    let slope =
                        (nudged.fiber_velocity_m_per_s - contraction.fiber_velocity_m_per_s) / step;
                    if slope.is_finite() { slope } else { 0.0 }
                };
                let longer_path = PathMotion {
                    length_m: path.length_m + step,
                    ..path
                };
                let slopes = FiberVelocitySlopes {
                    per_fiber_length: difference(m.contraction(
                        activation,
                        fiber_length_m + step,
                        path,
                    )),
                    per_path_length: difference(m.contraction(
                        activation,
                        fiber_length_m,
                        longer_path,
                    )),
                };
                (contraction, slopes)
            }
        }
    }

    /// Fibre length at equilibrium with the tendon for activation `a` and the path motion, m.
    pub fn equilibrium_fiber_length(
        &self,
        activation: f64,
        path: PathMotion,
    ) -> Result<f64, MuscleError> {
        match self {
            Self::Millard(m) => Ok(m.equilibrium_fiber_length(activation, path)?),
            Self::Thelen(m) => Ok(m.equilibrium_fiber_length(activation, path)?),
        }
    }

    /// Whether the fibre length is a state (compliant tendon).
    pub fn has_fiber_length_state(&self) -> bool {
        match self {
            Self::Millard(m) => !m.rigid_tendon(),
            Self::Thelen(_) => true,
        }
    }

    /// The muscle–tendon parameters.
    pub fn parameters(&self) -> &MuscleParameters {
        match self {
            Self::Millard(m) => m.parameters(),
            Self::Thelen(m) => m.parameters(),
        }
    }

    /// The OpenSim class name of the model.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Millard(_) => "Millard2012EquilibriumMuscle",
            Self::Thelen(_) => "Thelen2003Muscle",
        }
    }
}

/// A compiled muscle–tendon unit.
#[derive(Debug, Clone)]
pub struct Muscle {
    /// Muscle name (e.g. `vasti_r`).
    pub name: String,
    /// Excitation → activation dynamics.
    pub activation: ActivationDynamics,
    /// Fibre and tendon mechanics.
    pub contraction: ContractionModel,
    /// Path from origin to insertion.
    pub path: MusclePath,
    /// Metabolic energy model.
    pub metabolics: Wang2012,
    /// Activation of the default state.
    pub default_activation: f64,
}
