//! Scalar functions of one coordinate used by joints and path points, and Simbody's smooth step.

mod function;
mod smooth_step;
mod spline;

pub use function::{CoordinateFunction, FunctionValue};
pub use smooth_step::{smooth_step, step_between};
pub use spline::{SimmSpline, SplineError};
