//! OpenSim's `SimmSpline`: an interpolating cubic spline of the Forsythe–Malcolm–Moler kind.
//!
//! End conditions: the third derivative at each end equals that of the cubic through the first
//! (last) four knots, estimated by divided differences; with three knots the ends are "natural"
//! and with two the spline is a straight line. Outside the knots the spline continues as a
//! straight line with the end slope (zero curvature). This is the scheme of Forsythe, Malcolm and
//! Moler, *Computer Methods for Mathematical Computations* (1977), §4.4, as OpenSim implements it
//! in `OpenSim/Common/SimmSpline.cpp`; the knee and vasti splines of the gait models rely on it
//! (`../shared/design/model-spec.md` §4.3).

use thiserror::Error;

/// Why a set of knots cannot form a spline.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SplineError {
    /// `x` and `y` have different lengths.
    #[error("x has {x} values but y has {y}")]
    LengthMismatch {
        /// Number of abscissae.
        x: usize,
        /// Number of ordinates.
        y: usize,
    },
    /// Fewer than two knots.
    #[error("a spline needs at least 2 knots, got {0}")]
    TooFewKnots(usize),
    /// A knot is not a finite number.
    #[error("knot {index} is not finite (x = {x}, y = {y})")]
    NotFinite {
        /// Index of the knot.
        index: usize,
        /// Its abscissa.
        x: f64,
        /// Its ordinate.
        y: f64,
    },
    /// The abscissae do not increase strictly.
    #[error("x must increase strictly, but x[{index}] = {next} follows {previous}")]
    NotIncreasing {
        /// Index of the offending knot.
        index: usize,
        /// The knot before it.
        previous: f64,
        /// The offending abscissa.
        next: f64,
    },
}

/// A cubic spline through knots `(x[i], y[i])`, evaluated with its first two derivatives.
///
/// On interval `i` the spline is `y[i] + h·(b[i] + h·(c[i] + h·d[i]))` with `h = x − x[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimmSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

impl SimmSpline {
    /// Fits the spline through the knots. `x` must increase strictly.
    pub fn new(x: &[f64], y: &[f64]) -> Result<Self, SplineError> {
        if x.len() != y.len() {
            return Err(SplineError::LengthMismatch {
                x: x.len(),
                y: y.len(),
            });
        }
        let n = x.len();
        if n < 2 {
            return Err(SplineError::TooFewKnots(n));
        }
        for i in 0..n {
            if !x[i].is_finite() || !y[i].is_finite() {
                return Err(SplineError::NotFinite {
                    index: i,
                    x: x[i],
                    y: y[i],
                });
            }
            if i > 0 && x[i] <= x[i - 1] {
                return Err(SplineError::NotIncreasing {
                    index: i,
                    previous: x[i - 1],
                    next: x[i],
                });
            }
        }
        let (b, c, d) = fit_coefficients(x, y);
        Ok(Self {
            x: x.to_vec(),
            y: y.to_vec(),
            b,
            c,
            d,
        })
    }

    /// The knot abscissae.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// The knot ordinates.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Value, first and second derivative at `at`.
    pub fn eval(&self, at: f64) -> [f64; 3] {
        let n = self.x.len();
        if at < self.x[0] {
            return [self.y[0] + (at - self.x[0]) * self.b[0], self.b[0], 0.0];
        }
        if at > self.x[n - 1] {
            return [
                self.y[n - 1] + (at - self.x[n - 1]) * self.b[n - 1],
                self.b[n - 1],
                0.0,
            ];
        }
        // Interval k with x[k] <= at <= x[k+1]; the last knot belongs to the last interval.
        let k = self.x.partition_point(|&knot| knot <= at).clamp(1, n - 1) - 1;
        let h = at - self.x[k];
        let (b, c, d) = (self.b[k], self.c[k], self.d[k]);
        [
            self.y[k] + h * (b + h * (c + h * d)),
            b + h * (2.0 * c + 3.0 * h * d),
            2.0 * c + 6.0 * h * d,
        ]
    }

    /// Value at `at`.
    pub fn value(&self, at: f64) -> f64 {
        self.eval(at)[0]
    }
}

/// Coefficients `b`, `c`, `d` of the Forsythe–Malcolm–Moler spline.
///
/// Solves the symmetric tridiagonal system for the second-derivative unknowns `σ[i]` (held in
/// `c`) with the divided-difference end conditions, then turns them into the polynomial
/// coefficients of each interval.
fn fit_coefficients(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = x.len();
    let mut b = vec![0.0; n];
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    if n == 2 {
        let slope = (y[1] - y[0]) / (x[1] - x[0]);
        return (vec![slope; 2], c, d);
    }
    let last = n - 1;
    // d: interval widths; b: diagonal; c: right-hand side (second divided differences).
    d[0] = x[1] - x[0];
    c[1] = (y[1] - y[0]) / d[0];
    for i in 1..last {
        d[i] = x[i + 1] - x[i];
        b[i] = 2.0 * (d[i - 1] + d[i]);
        c[i + 1] = (y[i + 1] - y[i]) / d[i];
        c[i] = c[i + 1] - c[i];
    }
    // End conditions: match the third derivative of the cubic through the end four knots.
    b[0] = -d[0];
    b[last] = -d[last - 1];
    c[0] = 0.0;
    c[last] = 0.0;
    if n > 3 {
        let start = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0]);
        let end = c[last - 1] / (x[last] - x[last - 2]) - c[last - 2] / (x[last - 1] - x[last - 3]);
        c[0] = start * d[0] * d[0] / (x[3] - x[0]);
        c[last] = -end * d[last - 1] * d[last - 1] / (x[last] - x[last - 3]);
    }
    // Gaussian elimination of the tridiagonal system, then back substitution.
    for i in 1..n {
        let t = d[i - 1] / b[i - 1];
        b[i] -= t * d[i - 1];
        c[i] -= t * c[i - 1];
    }
    c[last] /= b[last];
    for i in (0..last).rev() {
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
    }
    // Polynomial coefficients per interval.
    b[last] = (y[last] - y[last - 1]) / d[last - 1] + d[last - 1] * (c[last - 1] + 2.0 * c[last]);
    for i in 0..last {
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
        d[i] = (c[i + 1] - c[i]) / d[i];
        c[i] *= 3.0;
    }
    c[last] *= 3.0;
    d[last] = d[last - 1];
    (b, c, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Knee translation splines of Human0914 (`../shared/design/model-params.toml`).
    #[allow(clippy::approx_constant)] // knots as printed in the model file, not π fractions
    fn knee_splines() -> (SimmSpline, SimmSpline) {
        let tx = SimmSpline::new(
            &[
                -2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344,
                0.337395, 0.490178, 1.52146, 2.0944,
            ],
            &[
                -0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227, -0.005435,
                -0.005574, -0.005435, -0.00525,
            ],
        )
        .unwrap();
        let ty = SimmSpline::new(
            &[
                -2.0944, -1.22173, -0.523599, -0.349066, -0.174533, 0.159149, 2.0944,
            ],
            &[
                -0.4226, -0.4082, -0.399, -0.3976, -0.3966, -0.395264, -0.396,
            ],
        )
        .unwrap();
        (tx, ty)
    }

    /// Check values computed with OpenSim 4.6 (model-spec §4.2), printed to 6 decimals.
    #[test]
    fn knee_translation_matches_opensim_check_values() {
        const PRINTED_DIGITS_M: f64 = 5e-7;
        let (tx, ty) = knee_splines();
        for (q, x, y) in [
            (0.0, -0.004500, -0.395821),
            (-90f64.to_radians(), 0.003259, -0.413992),
            (-120f64.to_radians(), -0.0032, -0.4226),
        ] {
            let (ex, ey) = (tx.value(q) - x, ty.value(q) - y);
            assert!(
                ex.abs() < PRINTED_DIGITS_M && ey.abs() < PRINTED_DIGITS_M,
                "q={q}: error ({ex}, {ey}) m"
            );
        }
    }

    #[test]
    fn interpolates_knots_and_extrapolates_linearly() {
        let (tx, _) = knee_splines();
        for (&x, &y) in tx.x().iter().zip(tx.y()) {
            assert!((tx.value(x) - y).abs() < 1e-15);
        }
        let [v0, s0, c0] = tx.eval(-2.0944);
        let [v, s, c] = tx.eval(-2.5944);
        assert!(
            (v - (v0 - 0.5 * s0)).abs() < 1e-15 && s == s0 && c == 0.0,
            "{c0}"
        );
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let (tx, ty) = knee_splines();
        let h = 1e-6;
        for spline in [&tx, &ty] {
            for i in 0..200 {
                let q = -2.0 + 3.9 * i as f64 / 199.0;
                let [_, slope, curvature] = spline.eval(q);
                let fd_slope = (spline.value(q + h) - spline.value(q - h)) / (2.0 * h);
                let fd_curv = (spline.eval(q + h)[1] - spline.eval(q - h)[1]) / (2.0 * h);
                assert!(
                    (slope - fd_slope).abs() < 1e-8,
                    "slope at {q}: {slope} vs {fd_slope}"
                );
                assert!(
                    (curvature - fd_curv).abs() < 1e-5,
                    "curvature at {q}: {curvature} vs {fd_curv}"
                );
            }
        }
    }

    #[test]
    fn reproduces_a_cubic_exactly() {
        // The end conditions are exact for cubics, so the spline is the cubic itself.
        let xs: Vec<f64> = (0..7).map(|i| i as f64 * 0.3 - 0.5).collect();
        let f = |x: f64| 0.2 + x - 0.7 * x * x + 0.4 * x * x * x;
        let ys: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
        let s = SimmSpline::new(&xs, &ys).unwrap();
        for i in 0..50 {
            let x = -0.5 + 1.8 * i as f64 / 49.0;
            assert!((s.value(x) - f(x)).abs() < 1e-12);
        }
    }

    #[test]
    fn rejects_bad_knots() {
        assert_eq!(
            SimmSpline::new(&[0.0], &[1.0]),
            Err(SplineError::TooFewKnots(1))
        );
        assert!(matches!(
            SimmSpline::new(&[0.0, 0.0], &[1.0, 2.0]),
            Err(SplineError::NotIncreasing { .. })
        ));
        assert!(matches!(
            SimmSpline::new(&[0.0, 1.0], &[1.0]),
            Err(SplineError::LengthMismatch { .. })
        ));
        assert!(matches!(
            SimmSpline::new(&[0.0, f64::NAN], &[1.0, 2.0]),
            Err(SplineError::NotFinite { .. })
        ));
    }
}
