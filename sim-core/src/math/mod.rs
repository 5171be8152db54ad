//! Scalar functions of one coordinate used by joints and path points, Simbody's smooth step,
//! and the small dense solves of a step.

mod dense;
mod function;
mod smooth_step;
mod spline;

pub use dense::CholeskyFactor;
pub use function::{CoordinateFunction, FunctionValue};
pub use smooth_step::{smooth_step, step_between};
pub use spline::{SimmSpline, SplineError};
