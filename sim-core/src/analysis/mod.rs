//! Analyses of recorded or simulated motions: inverse dynamics and static optimisation.
//!
//! A motion file becomes a [`KinematicTrajectory`] (filtered q, q̇, q̈); [`ground_offset`]
//! places its feet on the model's ground; [`inverse_dynamics()`] gives the joint moments,
//! [`static_optimization()`] the muscle activations that produce them,
//! [`metabolic_rate_of_activations`] what those activations cost and [`pd_reach`] whether a
//! torque-driven model's PD actuators can produce them at all; [`root_residuals()`] how far the
//! motion is from one the ground forces can produce.

pub mod filter;
pub mod inverse_dynamics;
pub mod metabolic_cost;
mod muscle_paths;
pub mod pd_capability;
mod qp;
pub mod root_residuals;
pub mod static_optimization;
pub mod trajectory;

use thiserror::Error;

pub use inverse_dynamics::{
    ContactEstimate, ContactForce, ForefootLoad, InverseDynamicsOptions, InverseDynamicsResult,
    feet, ground_offset, inverse_dynamics,
};
pub use metabolic_cost::{MetabolicEstimate, metabolic_rate_of_activations};
pub use pd_capability::{PdReach, PdShortfall, pd_reach};
pub use root_residuals::{RootResidual, root_residuals};
pub use static_optimization::{
    StaticOptimizationOptions, StaticOptimizationResult, actuated_coordinates, static_optimization,
};
pub use trajectory::{KinematicTrajectory, TrajectoryOptions};

/// Why an analysis could not run.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AnalysisError {
    /// Too few frames to differentiate.
    #[error("{path}: {frames} frames; at least 3 are needed")]
    TooShort {
        /// File.
        path: String,
        /// Frames found.
        frames: usize,
    },
    /// Time does not increase.
    #[error("{path}:{line}: time {time_s} s does not increase")]
    TimeNotIncreasing {
        /// File.
        path: String,
        /// 1-based line.
        line: usize,
        /// The time found, s.
        time_s: f64,
    },
    /// A time window keeps too few frames.
    #[error(
        "the time window {start_s}–{end_s} s keeps {frames} frames of the motion's {first_s}–{last_s} s; at least 3 are needed"
    )]
    WindowTooShort {
        /// Window start, s.
        start_s: f64,
        /// Window end, s.
        end_s: f64,
        /// Frames inside it.
        frames: usize,
        /// The motion's first time, s.
        first_s: f64,
        /// The motion's last time, s.
        last_s: f64,
    },
    /// The model has no `pelvis_ty` to calibrate the ground height with.
    #[error("the model has no free pelvis_ty coordinate to place the feet on the ground")]
    NoVerticalCoordinate,
    /// Whole-body contact estimation needs the root (pelvis) to translate freely in the plane.
    #[error(
        "the model's root segment has no two free translations (pelvis_tx, pelvis_ty) to balance the whole body with"
    )]
    NoRootTranslations,
    /// No vertical offset within ±0.3 m makes the contact forces carry body weight.
    #[error("the feet never carry body weight within ±0.3 m of the recorded height")]
    NoGroundContact,
    /// An option is out of range.
    #[error("{name} = {value}: expected {expected}")]
    InvalidOption {
        /// Which option.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// Static optimisation needs muscles.
    #[error("the model has no muscles to optimise (a torque-driven variant?)")]
    NoMuscles,
    /// The moments do not belong to the trajectory.
    #[error("the inverse-dynamics result has {moments} frames, the trajectory {trajectory}")]
    FrameMismatch {
        /// Frames of the trajectory.
        trajectory: usize,
        /// Frames of the moments.
        moments: usize,
    },
    /// The optimiser found no solution at a frame.
    #[error("static optimisation failed at t = {time_s} s: the solver ended with {status}")]
    OptimizationFailed {
        /// Frame time, s.
        time_s: f64,
        /// The solver's final status.
        status: String,
    },
}
