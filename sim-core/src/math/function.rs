//! Runtime form of OpenSim's one-argument functions (`Constant`, `LinearFunction`, `SimmSpline`).

use super::SimmSpline;

/// A function of one coordinate, as used by a joint's transform axes and by moving path points.
#[derive(Debug, Clone, PartialEq)]
pub enum CoordinateFunction {
    /// `f(q) = value`.
    Constant(f64),
    /// `f(q) = slope·q + intercept` (OpenSim `LinearFunction`, coefficients in that order).
    Linear {
        /// df/dq.
        slope: f64,
        /// f(0).
        intercept: f64,
    },
    /// OpenSim `SimmSpline` through the given knots.
    Spline(SimmSpline),
}

/// Value and first two derivatives of a [`CoordinateFunction`] at one argument.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FunctionValue {
    /// f(q).
    pub value: f64,
    /// df/dq.
    pub slope: f64,
    /// d²f/dq².
    pub curvature: f64,
}

impl CoordinateFunction {
    /// Evaluates the function and its derivatives at `q`.
    #[inline]
    pub fn eval(&self, q: f64) -> FunctionValue {
        match self {
            Self::Constant(value) => FunctionValue {
                value: *value,
                slope: 0.0,
                curvature: 0.0,
            },
            Self::Linear { slope, intercept } => FunctionValue {
                value: slope * q + intercept,
                slope: *slope,
                curvature: 0.0,
            },
            Self::Spline(spline) => {
                let [value, slope, curvature] = spline.eval(q);
                FunctionValue {
                    value,
                    slope,
                    curvature,
                }
            }
        }
    }

    /// This function multiplied by `factor` (for axis signs and length scaling).
    pub fn scaled(&self, factor: f64) -> Self {
        match self {
            Self::Constant(value) => Self::Constant(value * factor),
            Self::Linear { slope, intercept } => Self::Linear {
                slope: slope * factor,
                intercept: intercept * factor,
            },
            Self::Spline(spline) => {
                let y: Vec<f64> = spline.y().iter().map(|v| v * factor).collect();
                Self::Spline(SimmSpline::new(spline.x(), &y).expect("scaling keeps knots valid"))
            }
        }
    }
}
