//! Analyses of recorded or simulated motions: inverse dynamics and static optimisation.

pub mod filter;
pub mod inverse_dynamics;
pub mod trajectory;

use thiserror::Error;

pub use inverse_dynamics::{InverseDynamicsResult, ground_offset, inverse_dynamics};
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
    /// The model has no `pelvis_ty` to calibrate the ground height with.
    #[error("the model has no free pelvis_ty coordinate to place the feet on the ground")]
    NoVerticalCoordinate,
    /// No vertical offset within ±0.3 m makes the contact forces carry body weight.
    #[error("the feet never carry body weight within ±0.3 m of the recorded height")]
    NoGroundContact,
}
