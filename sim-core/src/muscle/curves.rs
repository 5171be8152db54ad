//! The Millard 2012 muscle curves as OpenSim 4.6 builds them: quintic-Bézier "smooth segmented
//! functions".
//!
//! Each curve is a chain of quintic Bézier "corners" joined with matching value and slope (and,
//! because of how the corners are built, zero curvature at every joint), continued outside its
//! domain by straight lines with the end slopes. All quantities are dimensionless: fibre lengths
//! are normalised by the optimal fibre length, tendon lengths by the tendon slack length, fibre
//! velocities by the maximum contraction velocity (negative = shortening) and forces by the
//! maximum isometric force.
//!
//! Sources: M. Millard, T. Uchida, A. Seth, S. L. Delp, "Flexing computational muscle: modeling
//! and simulation of musculotendon dynamics", *J. Biomech. Eng.* 135(2):021005 (2013); OpenSim
//! 4.x (Apache-2.0) `OpenSim/Common/SegmentedQuinticBezierToolkit.cpp` (corner construction,
//! Bézier derivatives), `OpenSim/Common/SmoothSegmentedFunction.cpp` (evaluation and linear
//! extrapolation), `OpenSim/Common/SmoothSegmentedFunctionFactory.cpp` (the four curve shapes),
//! `OpenSim/Actuators/{ActiveForceLength,ForceVelocity,FiberForceLength,TendonForceLength}Curve.cpp`
//! (property defaults) and `OpenSim/Actuators/Millard2012EquilibriumMuscle.cpp`
//! (`extendFinalizeFromProperties`: the parameter adjustments of [`MillardFormulation`]).
//! `tests/tests/opensim_muscle_curves.rs` checks every curve against OpenSim 4.6 itself.
//!
//! Exact evaluation ([`SmoothSegmentedFunction::value_slope_curvature`]) finds the Bézier
//! parameter u with x(u) = x by Newton's method with a bisection safeguard, started from a
//! cubic Hermite interpolant of u(x) tabulated per segment. The simulator's evaluation
//! ([`SmoothSegmentedFunction::value_and_slope`]) reads instead a quintic Hermite table of y(x)
//! built from the exact value, slope and curvature at equally spaced knots of each segment, with
//! as many cells as keep it within 1e-13 of the curve (1e-11 relative in slope): a few
//! nanoseconds instead of a root search, no allocation, and C² like the curve itself.

use std::sync::{Arc, Mutex, OnceLock, Weak};

use thiserror::Error;

/// OpenSim's `sqrt(SimTK::Eps)`: the slope difference below which two corner tangents count as
/// parallel, and the smallest gap between the active force–length curve's lengths.
const ROOT_EPS: f64 = 1.490_116_119_384_765_6e-8;

/// Cells of the per-segment table of initial guesses for u(x).
const GUESS_CELLS: usize = 32;

/// Fewest and most cells of a segment's quintic Hermite table of y(x).
const TABLE_CELLS: (usize, usize) = (16, 1 << 14);

/// Largest error of the table against the Bézier curve at the sampled points of every cell:
/// on y, absolute (the curves are of order 1), and on dy/dx, relative to max(1, |dy/dx|).
const TABLE_TOLERANCE: (f64, f64) = (1e-11, 1e-9);

/// Relative tolerance on x(u) − x when solving for u (absolute below |x| = 1).
const X_TOLERANCE: f64 = 1e-13;

/// Newton/bisection iterations allowed when solving for u; bisection alone needs about 55 to
/// reach the resolution of f64 on [0, 1].
const MAX_ITERATIONS: usize = 100;

/// Fibre damping below which OpenSim's Millard2012EquilibriumMuscle switches to its undamped
/// model (`MIN_NONZERO_DAMPING_COEFFICIENT`), in units of F_max per (l_opt·v_max).
pub const MIN_NONZERO_FIBER_DAMPING: f64 = 0.001;

/// Why a curve cannot be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CurveError {
    /// A parameter of a curve factory is outside the range OpenSim accepts.
    #[error("{curve}: {parameter} = {value} is outside its allowed range: {allowed}")]
    Parameter {
        /// The curve (OpenSim class name).
        curve: &'static str,
        /// The parameter (OpenSim property name).
        parameter: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, with the values of the parameters it depends on.
        allowed: String,
    },
    /// Two end points and slopes that do not make a C-shaped quintic Bézier corner (OpenSim's
    /// `calcQuinticBezierCornerControlPoints` check).
    #[error(
        "no C-shaped Bézier corner from ({x0}, {y0}) with slope {dydx0} to ({x1}, {y1}) with slope \
         {dydx1}: the tangent lines must meet closer to each point than the points are to each other"
    )]
    Corner {
        /// First end point, abscissa.
        x0: f64,
        /// First end point, ordinate.
        y0: f64,
        /// Slope at the first end point.
        dydx0: f64,
        /// Second end point, abscissa.
        x1: f64,
        /// Second end point, ordinate.
        y1: f64,
        /// Slope at the second end point.
        dydx1: f64,
    },
    /// Bézier segments that do not form a curve y(x) (see [`SmoothSegmentedFunction::new`]).
    #[error("Bézier segment {segment}: {reason}")]
    Segment {
        /// Index of the offending segment.
        segment: usize,
        /// What is wrong with it.
        reason: String,
    },
}

/// OpenSim's `SmoothSegmentedFunctionFactory::scaleCurviness`: maps a user curviness in [0, 1]
/// to the fraction c = 0.1 + 0.8·curviness of the way from each corner end to the tangents'
/// intersection at which [`corner_control_points`] places the inner control points.
pub fn scale_curviness(curviness: f64) -> f64 {
    0.1 + 0.8 * curviness
}

/// The control points `(x, y)` of a quintic Bézier corner from `(x0, y0)` with slope `dydx0` to
/// `(x1, y1)` with slope `dydx1` (OpenSim's
/// `SegmentedQuinticBezierToolkit::calcQuinticBezierCornerControlPoints`).
///
/// The tangent lines meet at (x_C, y_C) (at x_C = (x0 + x1)/2 when their slopes differ by at
/// most √ε); the control points are `[p0, p0 + c(p_C − p0)` twice, `p1 + c(p_C − p1)` twice,
/// `p1]`, with `c` an already scaled curviness in [0, 1] (see [`scale_curviness`]). The corner
/// must be C-shaped: the distance between the end points must exceed the distance from either
/// end point to the intersection.
pub fn corner_control_points(
    (x0, y0, dydx0): (f64, f64, f64),
    (x1, y1, dydx1): (f64, f64, f64),
    c: f64,
) -> Result<([f64; 6], [f64; 6]), CurveError> {
    if !(0.0..=1.0).contains(&c) {
        return Err(CurveError::Parameter {
            curve: "SegmentedQuinticBezierToolkit",
            parameter: "curviness",
            value: c,
            allowed: "[0, 1]".to_string(),
        });
    }
    let xc = if (dydx0 - dydx1).abs() > ROOT_EPS {
        (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    } else {
        0.5 * (x1 + x0)
    };
    let yc = (xc - x1) * dydx1 + y1;
    let to_corner0 = (xc - x0).powi(2) + (yc - y0).powi(2);
    let to_corner1 = (xc - x1).powi(2) + (yc - y1).powi(2);
    let between = (x1 - x0).powi(2) + (y1 - y0).powi(2);
    // Written so that NaN anywhere fails.
    if !(between > to_corner0 && between > to_corner1) {
        return Err(CurveError::Corner {
            x0,
            y0,
            dydx0,
            x1,
            y1,
            dydx1,
        });
    }
    let x0_mid = x0 + c * (xc - x0);
    let y0_mid = y0 + c * (yc - y0);
    let x1_mid = x1 + c * (xc - x1);
    let y1_mid = y1 + c * (yc - y1);
    Ok((
        [x0, x0_mid, x0_mid, x1_mid, x1_mid, x1],
        [y0, y0_mid, y0_mid, y1_mid, y1_mid, y1],
    ))
}

/// Power-basis coefficients `a` of a quintic Bézier with control points `p`:
/// `B(u) = Σ a_k u^k`.
fn power_basis(p: &[f64; 6]) -> [f64; 6] {
    [
        p[0],
        5.0 * (p[1] - p[0]),
        10.0 * (p[2] - 2.0 * p[1] + p[0]),
        10.0 * (p[3] - 3.0 * p[2] + 3.0 * p[1] - p[0]),
        5.0 * (p[4] - 4.0 * p[3] + 6.0 * p[2] - 4.0 * p[1] + p[0]),
        p[5] - 5.0 * p[4] + 10.0 * p[3] - 10.0 * p[2] + 5.0 * p[1] - p[0],
    ]
}

/// A quintic polynomial with its first two derivatives, in the power basis.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Quintic {
    /// Coefficients of u^0 … u^5.
    a: [f64; 6],
    /// Coefficients of the first derivative, u^0 … u^4.
    d1: [f64; 5],
    /// Coefficients of the second derivative, u^0 … u^3.
    d2: [f64; 4],
}

impl Quintic {
    fn from_control_points(p: &[f64; 6]) -> Self {
        let a = power_basis(p);
        Self {
            a,
            d1: [a[1], 2.0 * a[2], 3.0 * a[3], 4.0 * a[4], 5.0 * a[5]],
            d2: [2.0 * a[2], 6.0 * a[3], 12.0 * a[4], 20.0 * a[5]],
        }
    }

    #[inline]
    fn value(&self, u: f64) -> f64 {
        let a = &self.a;
        ((((a[5] * u + a[4]) * u + a[3]) * u + a[2]) * u + a[1]) * u + a[0]
    }

    #[inline]
    fn first(&self, u: f64) -> f64 {
        let d = &self.d1;
        (((d[4] * u + d[3]) * u + d[2]) * u + d[1]) * u + d[0]
    }

    #[inline]
    fn second(&self, u: f64) -> f64 {
        let d = &self.d2;
        ((d[3] * u + d[2]) * u + d[1]) * u + d[0]
    }
}

/// One Bézier segment with its polynomials and the table of initial guesses for u(x).
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    control_x: [f64; 6],
    control_y: [f64; 6],
    x: Quintic,
    y: Quintic,
    x_start: f64,
    x_end: f64,
    /// GUESS_CELLS / (x_end − x_start).
    cells_per_x: f64,
    /// Per cell, u(t) = c0 + t(c1 + t(c2 + t c3)) with t ∈ [0, 1] across the cell: the cubic
    /// Hermite interpolant of u(x) between the cell's ends.
    guess: [[f64; 4]; GUESS_CELLS],
    /// Cells of the y(x) table per unit x.
    table_cells_per_x: f64,
    /// Per cell, y(t) = Σ c_k t^k with t ∈ [0, 1] across the cell: the quintic Hermite
    /// interpolant of y, dy/dx and d²y/dx² at the cell's ends.
    table: Vec<[f64; 6]>,
}

/// Quintic Hermite coefficients in t ∈ [0, 1] over a cell of width `w` from (y, dy/dx, d²y/dx²)
/// at its ends.
fn quintic_hermite(w: f64, start: (f64, f64, f64), end: (f64, f64, f64)) -> [f64; 6] {
    let (y0, d0, s0) = (start.0, w * start.1, w * w * start.2);
    let (y1, d1, s1) = (end.0, w * end.1, w * w * end.2);
    let rise = y1 - y0;
    [
        y0,
        d0,
        0.5 * s0,
        10.0 * rise - 6.0 * d0 - 4.0 * d1 - 1.5 * s0 + 0.5 * s1,
        -15.0 * rise + 8.0 * d0 + 7.0 * d1 + 1.5 * s0 - s1,
        6.0 * rise - 3.0 * (d0 + d1) - 0.5 * (s0 - s1),
    ]
}

impl Segment {
    fn new(control_x: [f64; 6], control_y: [f64; 6]) -> Self {
        let mut segment = Self {
            control_x,
            control_y,
            x: Quintic::from_control_points(&control_x),
            y: Quintic::from_control_points(&control_y),
            x_start: control_x[0],
            x_end: control_x[5],
            cells_per_x: GUESS_CELLS as f64 / (control_x[5] - control_x[0]),
            guess: [[0.0; 4]; GUESS_CELLS],
            table_cells_per_x: 0.0,
            table: Vec::new(),
        };
        let width = (segment.x_end - segment.x_start) / GUESS_CELLS as f64;
        let knot = |j: usize| -> (f64, f64) {
            let (u, dxdu) = match j {
                0 => (0.0, segment.x.first(0.0)),
                GUESS_CELLS => (1.0, segment.x.first(1.0)),
                _ => {
                    let x = segment.x_start + j as f64 * width;
                    segment.solve(x, j as f64 / GUESS_CELLS as f64)
                }
            };
            (u, width / dxdu)
        };
        let mut guess = [[0.0; 4]; GUESS_CELLS];
        let (mut u0, mut s0) = knot(0);
        for (j, cell) in guess.iter_mut().enumerate() {
            let (u1, s1) = knot(j + 1);
            *cell = [
                u0,
                s0,
                3.0 * (u1 - u0) - 2.0 * s0 - s1,
                2.0 * (u0 - u1) + s0 + s1,
            ];
            (u0, s0) = (u1, s1);
        }
        segment.guess = guess;
        segment.build_table();
        segment
    }

    /// y, dy/dx and d²y/dx² at u.
    fn exact_at_u(&self, u: f64) -> (f64, f64, f64) {
        let (dxdu, dydu) = (self.x.first(u), self.y.first(u));
        let (d2xdu2, d2ydu2) = (self.x.second(u), self.y.second(u));
        (
            self.y.value(u),
            dydu / dxdu,
            (d2ydu2 * dxdu - d2xdu2 * dydu) / (dxdu * dxdu * dxdu),
        )
    }

    /// y, dy/dx and d²y/dx² at x in the segment; the ends use u = 0 and 1 exactly.
    fn exact_at_x(&self, x: f64) -> (f64, f64, f64) {
        if x <= self.x_start {
            self.exact_at_u(0.0)
        } else if x >= self.x_end {
            self.exact_at_u(1.0)
        } else {
            // One more Newton step takes u from the solver's 1e-13 to round-off, which the
            // table needs: its slopes divide knot values by the cell width.
            let (u, dxdu) = self.u_of(x);
            let u = (u - (self.x.value(u) - x) / dxdu).clamp(0.0, 1.0);
            self.exact_at_u(u)
        }
    }

    /// Fills the y(x) table, doubling its cells from 16 until every cell is within
    /// [`TABLE_TOLERANCE`] of the curve at its quarter points (or 16384 cells).
    fn build_table(&mut self) {
        let span = self.x_end - self.x_start;
        let mut cells = TABLE_CELLS.0;
        loop {
            let w = span / cells as f64;
            let knots: Vec<(f64, f64, f64)> = (0..=cells)
                .map(|j| self.exact_at_x(self.x_start + j as f64 * w))
                .collect();
            self.table = knots
                .windows(2)
                .map(|pair| quintic_hermite(w, pair[0], pair[1]))
                .collect();
            self.table_cells_per_x = cells as f64 / span;
            let within = (0..cells).all(|j| {
                [0.25, 0.5, 0.75].iter().all(|&t| {
                    let x = self.x_start + (j as f64 + t) * w;
                    let (y, dydx, _) = self.exact_at_x(x);
                    let (ty, tdydx) = self.table_value_and_slope(x);
                    (ty - y).abs() <= TABLE_TOLERANCE.0
                        && (tdydx - dydx).abs() <= TABLE_TOLERANCE.1 * dydx.abs().max(1.0)
                })
            });
            if within || cells >= TABLE_CELLS.1 {
                return;
            }
            cells *= 2;
        }
    }

    /// y and dy/dx from the table, for x in the segment.
    #[inline]
    fn table_value_and_slope(&self, x: f64) -> (f64, f64) {
        let t = (x - self.x_start) * self.table_cells_per_x;
        // `as` saturates: t < 0 (rounding) goes to cell 0, t past the end to the last cell.
        let cell = (t as usize).min(self.table.len() - 1);
        let t = t - cell as f64;
        let c = &self.table[cell];
        let value = ((((c[5] * t + c[4]) * t + c[3]) * t + c[2]) * t + c[1]) * t + c[0];
        let slope = (((5.0 * c[5] * t + 4.0 * c[4]) * t + 3.0 * c[3]) * t + 2.0 * c[2]) * t + c[1];
        (value, slope * self.table_cells_per_x)
    }

    /// u ∈ [0, 1] with |x(u) − x| ≤ 1e-13·max(1, |x|), and dx/du there, for x in the segment.
    #[inline]
    fn u_of(&self, x: f64) -> (f64, f64) {
        let t = (x - self.x_start) * self.cells_per_x;
        // `as` saturates: t < 0 (rounding) goes to cell 0, t ≥ GUESS_CELLS to the last cell.
        let cell = (t as usize).min(GUESS_CELLS - 1);
        let t = t - cell as f64;
        let c = &self.guess[cell];
        self.solve(x, c[0] + t * (c[1] + t * (c[2] + t * c[3])))
    }

    /// Newton's method on x(u) = x from `guess`, falling back to bisection whenever a step
    /// would leave the bracket [lo, hi] ⊂ [0, 1] that x(u) − x changes sign across (x(u)
    /// increases strictly, see [`SmoothSegmentedFunction::new`]).
    #[inline]
    fn solve(&self, x: f64, guess: f64) -> (f64, f64) {
        let tolerance = X_TOLERANCE * x.abs().max(1.0);
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let mut u = guess.clamp(0.0, 1.0);
        for _ in 0..MAX_ITERATIONS {
            let f = self.x.value(u) - x;
            let dxdu = self.x.first(u);
            if f.abs() <= tolerance {
                return (u, dxdu);
            }
            if f > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let newton = u - f / dxdu;
            u = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        (u, self.x.first(u))
    }
}

/// Where one segment's cells lie in a [`CurveTable`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct TableSegment {
    x_start: f64,
    cells_per_x: f64,
    first_cell: usize,
    last_cell: usize,
}

/// The y(x) tables of all segments of a curve in one array, with a small index: one evaluation
/// reads the index and one cell.
#[derive(Debug, Clone, PartialEq, Default)]
struct CurveTable {
    segments: Vec<TableSegment>,
    cells: Vec<[f64; 6]>,
}

impl CurveTable {
    /// Moves the segments' tables into one array.
    fn gather(segments: &mut [Segment]) -> Self {
        let mut table = Self::default();
        for segment in segments {
            let cells = std::mem::take(&mut segment.table);
            table.segments.push(TableSegment {
                x_start: segment.x_start,
                cells_per_x: segment.table_cells_per_x,
                first_cell: table.cells.len(),
                last_cell: table.cells.len() + cells.len() - 1,
            });
            table.cells.extend(cells);
        }
        table
    }

    /// Cells of each segment.
    #[cfg(test)]
    fn cells_per_segment(&self) -> Vec<usize> {
        self.segments
            .iter()
            .map(|s| s.last_cell + 1 - s.first_cell)
            .collect()
    }

    /// y and dy/dx for x in the domain; a joint belongs to the segment on its right.
    #[inline]
    fn value_and_slope(&self, x: f64) -> (f64, f64) {
        let mut segment = &self.segments[0];
        for next in &self.segments[1..] {
            if x < next.x_start {
                break;
            }
            segment = next;
        }
        let t = (x - segment.x_start) * segment.cells_per_x;
        // `as` saturates: t < 0 (rounding) goes to the first cell, t past the end to the last.
        let cell = (segment.first_cell + t as usize).min(segment.last_cell);
        let t = t - (cell - segment.first_cell) as f64;
        let c = &self.cells[cell];
        let value = ((((c[5] * t + c[4]) * t + c[3]) * t + c[2]) * t + c[1]) * t + c[0];
        let slope = (((5.0 * c[5] * t + 4.0 * c[4]) * t + 3.0 * c[3]) * t + 2.0 * c[2]) * t + c[1];
        (value, slope * segment.cells_per_x)
    }
}

/// A curve y(x) made of quintic Bézier segments, continued outside its domain by straight lines
/// with its end slopes (OpenSim's `SmoothSegmentedFunction`).
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothSegmentedFunction {
    segments: Vec<Segment>,
    table: CurveTable,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    dydx0: f64,
    dydx1: f64,
}

impl SmoothSegmentedFunction {
    /// A curve from quintic Bézier segments given as `(x control points, y control points)`,
    /// left to right, with end slopes `dydx0` (used below the first x control point) and
    /// `dydx1` (above the last one).
    ///
    /// The domain and the end values are the first and last control points. Each segment must
    /// start where the previous one ends, and x(u) must increase strictly on each segment; this
    /// is required through the sufficient condition that every segment's x control points do
    /// not decrease, with the first two and the last two distinct (true of every corner of
    /// [`corner_control_points`] whose tangents meet strictly between its ends). The slope and
    /// value of adjacent segments are not checked to match.
    pub fn new(
        segments: &[([f64; 6], [f64; 6])],
        dydx0: f64,
        dydx1: f64,
    ) -> Result<Self, CurveError> {
        let error = |segment: usize, reason: String| Err(CurveError::Segment { segment, reason });
        let (Some(first), Some(last)) = (segments.first(), segments.last()) else {
            return error(0, "a curve needs at least one segment".to_string());
        };
        for (i, (px, py)) in segments.iter().enumerate() {
            if px.iter().chain(py).any(|v| !v.is_finite()) {
                return error(
                    i,
                    format!("control points must be finite: x {px:?}, y {py:?}"),
                );
            }
            if px.windows(2).any(|w| w[1] < w[0]) || px[1] <= px[0] || px[5] <= px[4] {
                return error(
                    i,
                    format!(
                        "x control points {px:?} must not decrease, and the first two and last two \
                         must differ"
                    ),
                );
            }
            if i > 0 {
                let (qx, qy) = &segments[i - 1];
                if px[0] != qx[5] || py[0] != qy[5] {
                    return error(
                        i,
                        format!(
                            "starts at ({}, {}) but segment {} ends at ({}, {})",
                            px[0],
                            py[0],
                            i - 1,
                            qx[5],
                            qy[5]
                        ),
                    );
                }
            }
        }
        if !dydx0.is_finite() || !dydx1.is_finite() {
            return error(
                0,
                format!("end slopes must be finite, got {dydx0} and {dydx1}"),
            );
        }
        let mut segments: Vec<Segment> =
            segments.iter().map(|(x, y)| Segment::new(*x, *y)).collect();
        let table = CurveTable::gather(&mut segments);
        Ok(Self {
            segments,
            table,
            x0: first.0[0],
            x1: last.0[5],
            y0: first.1[0],
            y1: last.1[5],
            dydx0,
            dydx1,
        })
    }

    /// The curve through `knots` (x, y, dy/dx), one corner of [`corner_control_points`] between
    /// each pair, corner i with the scaled curviness `curviness[i]`; the end slopes are the
    /// first and last knots' slopes.
    fn from_corners(knots: &[(f64, f64, f64)], curviness: &[f64]) -> Result<Self, CurveError> {
        let segments = knots
            .windows(2)
            .zip(curviness)
            .map(|(pair, &c)| corner_control_points(pair[0], pair[1], c))
            .collect::<Result<Vec<_>, _>>()?;
        let dydx0 = knots.first().map_or(f64::NAN, |k| k.2);
        let dydx1 = knots.last().map_or(f64::NAN, |k| k.2);
        Self::new(&segments, dydx0, dydx1)
    }

    /// The domain `(x0, x1)` covered by the Bézier segments; outside it the curve is linear.
    pub fn domain(&self) -> (f64, f64) {
        (self.x0, self.x1)
    }

    /// The control points `(x, y)` of each segment, left to right.
    pub fn control_points(&self) -> impl ExactSizeIterator<Item = ([f64; 6], [f64; 6])> + '_ {
        self.segments.iter().map(|s| (s.control_x, s.control_y))
    }

    /// The segment holding x, for x in the domain; a joint belongs to the segment to its right
    /// (OpenSim's `calcIndex`).
    #[inline]
    fn segment(&self, x: f64) -> &Segment {
        let (last, inner) = self
            .segments
            .split_last()
            .expect("a curve has at least one segment (checked by new)");
        inner.iter().find(|s| x < s.x_end).unwrap_or(last)
    }

    /// y(x).
    #[inline]
    pub fn value(&self, x: f64) -> f64 {
        self.value_and_slope(x).0
    }

    /// y(x) and dy/dx, from the per-segment tables (within 1e-13 of the Bézier curve, 1e-11
    /// relative in slope).
    #[inline]
    pub fn value_and_slope(&self, x: f64) -> (f64, f64) {
        if x >= self.x0 && x <= self.x1 {
            self.table.value_and_slope(x)
        } else if x < self.x0 {
            (self.y0 + self.dydx0 * (x - self.x0), self.dydx0)
        } else if x > self.x1 {
            (self.y1 + self.dydx1 * (x - self.x1), self.dydx1)
        } else {
            (f64::NAN, f64::NAN)
        }
    }

    /// y(x), dy/dx and d²y/dx² = (y''x' − x''y')/x'³ (primes: d/du), exactly (root search for
    /// u); the second derivative is 0 outside the domain.
    #[inline]
    pub fn value_slope_curvature(&self, x: f64) -> (f64, f64, f64) {
        if x >= self.x0 && x <= self.x1 {
            let segment = self.segment(x);
            segment.exact_at_u(segment.u_of(x).0)
        } else {
            let (y, dydx) = self.value_and_slope(x);
            (y, dydx, if x.is_nan() { f64::NAN } else { 0.0 })
        }
    }

    /// The derivative of `order` 0 (the value), 1 or 2 at x (OpenSim's `calcDerivative`).
    ///
    /// # Panics
    /// For `order` > 2, which no Millard curve provides.
    pub fn derivative(&self, x: f64, order: u32) -> f64 {
        let (y, dydx, d2ydx2) = self.value_slope_curvature(x);
        match order {
            0 => y,
            1 => dydx,
            2 => d2ydx2,
            _ => panic!("SmoothSegmentedFunction::derivative: order {order} is not 0, 1 or 2"),
        }
    }
}

/// Returns a parameter error unless `ok` (the caller writes `ok` so that NaN fails it).
fn require(
    curve: &'static str,
    parameter: &'static str,
    value: f64,
    ok: bool,
    allowed: impl FnOnce() -> String,
) -> Result<(), CurveError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(CurveError::Parameter {
            curve,
            parameter,
            value,
            allowed: allowed(),
        })
    }
}

/// Checks an OpenSim curviness property, which must lie in [0, 1].
fn require_curviness(
    curve: &'static str,
    parameter: &'static str,
    value: f64,
) -> Result<(), CurveError> {
    require(
        curve,
        parameter,
        value,
        (0.0..=1.0).contains(&value),
        || "[0, 1]".to_string(),
    )
}

/// Parameters of the active force–length curve f_L(l̃_M) (OpenSim `ActiveForceLengthCurve`
/// properties; lengths are fibre lengths over the optimal fibre length, and f_L(1) = 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveForceLengthParameters {
    /// Normalised fibre length below which f_L is at its minimum (0.47 − 0.0259 = 0.4441).
    pub min_norm_active_fiber_length: f64,
    /// Normalised fibre length where the steep ascending limb gives way to the shallow one
    /// (OpenSim 4.x: 0.73; OpenSim 3.x: 0.6259).
    pub transition_norm_fiber_length: f64,
    /// Normalised fibre length above which f_L is at its minimum (1.8123, Gollapudi & Lin).
    pub max_norm_active_fiber_length: f64,
    /// Slope of the shallow ascending limb, per normalised length (0.8616).
    pub shallow_ascending_slope: f64,
    /// f_L at and beyond both ends (0.1; see [`MillardFormulation`] for when OpenSim changes it).
    pub minimum_value: f64,
}

impl Default for ActiveForceLengthParameters {
    /// OpenSim 4.6's property defaults (`ActiveForceLengthCurve::constructProperties`).
    fn default() -> Self {
        Self {
            min_norm_active_fiber_length: 0.47 - 0.0259,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
        }
    }
}

impl ActiveForceLengthParameters {
    /// The curve (`SmoothSegmentedFunctionFactory::createFiberActiveForceLengthCurve` with the
    /// curviness 1 that `ActiveForceLengthCurve` always passes): five corners through
    /// (l0, y_min, 0), the middle of the steep ascending limb, the middle of the shallow one
    /// (slope `shallow_ascending_slope`), (1, 1, 0), the middle of the descending limb
    /// (f = 0.5) and (l3, y_min, 0), where the plateau is widened by ±0.05.
    pub fn curve(&self) -> Result<SmoothSegmentedFunction, CurveError> {
        const CURVE: &str = "ActiveForceLengthCurve";
        let x0 = self.min_norm_active_fiber_length;
        let x1 = self.transition_norm_fiber_length;
        let x2 = 1.0;
        let x3 = self.max_norm_active_fiber_length;
        let ylow = self.minimum_value;
        let dydx = self.shallow_ascending_slope;
        require(CURVE, "min_norm_active_fiber_length", x0, x0 >= 0.0, || {
            ">= 0".to_string()
        })?;
        require(
            CURVE,
            "transition_norm_fiber_length",
            x1,
            x1 > x0 + ROOT_EPS && x2 > x1 + ROOT_EPS,
            || format!("(min_norm_active_fiber_length = {x0}, 1), exclusive by sqrt(eps)"),
        )?;
        require(
            CURVE,
            "max_norm_active_fiber_length",
            x3,
            x3 > x2 + ROOT_EPS,
            || "> 1 (by more than sqrt(eps))".to_string(),
        )?;
        require(
            CURVE,
            "minimum_value",
            ylow,
            (0.0..1.0).contains(&ylow),
            || "[0, 1)".to_string(),
        )?;
        let upper = (1.0 - ylow) / (x2 - x1);
        require(
            CURVE,
            "shallow_ascending_slope",
            dydx,
            dydx >= 0.0 && dydx < upper,
            || {
                format!(
                    "[0, (1 - minimum_value)/(1 - transition_norm_fiber_length) = {upper}) \
                     with minimum_value = {ylow}, transition_norm_fiber_length = {x1}"
                )
            },
        )?;
        let c = scale_curviness(1.0);
        // Half the plateau width (OpenSim: "half the width of the sarcomere 0.0259, but
        // TM Winter's data has a wider shoulder").
        let x_delta = 0.05 * x2;
        let xs = x2 - x_delta;
        let y0 = 0.0;
        let y1 = 1.0 - dydx * (xs - x1);
        let dydx01 = 1.25 * (y1 - y0) / (x1 - x0);
        let x01 = x0 + 0.5 * (x1 - x0);
        let y01 = y0 + 0.5 * (y1 - y0);
        let x1s = x1 + 0.5 * (xs - x1);
        let y1s = y1 + 0.5 * (1.0 - y1);
        let (y2, y3) = (1.0, 0.0);
        let x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta));
        let y23 = y2 + 0.5 * (y3 - y2);
        let dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta));
        SmoothSegmentedFunction::from_corners(
            &[
                (x0, ylow, 0.0),
                (x01, y01, dydx01),
                (x1s, y1s, dydx),
                (x2, y2, 0.0),
                (x23, y23, dydx23),
                (x3, ylow, 0.0),
            ],
            &[c; 5],
        )
    }
}

/// Parameters of the force–velocity curve f_V(ṽ_M) (OpenSim `ForceVelocityCurve` properties;
/// velocities are fibre lengthening velocities over v_max, so f_V(−1) = 0, f_V(0) = 1 and
/// f_V(1) = `max_eccentric_velocity_force_multiplier`). Slopes are per normalised velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceVelocityParameters {
    /// Slope at ṽ = −1 (0).
    pub concentric_slope_at_vmax: f64,
    /// Slope at ṽ = −0.9 (0.25).
    pub concentric_slope_near_vmax: f64,
    /// Slope at ṽ = 0 (5).
    pub isometric_slope: f64,
    /// Slope at ṽ = 1 (0).
    pub eccentric_slope_at_vmax: f64,
    /// Slope at ṽ = 0.9 (0.15).
    pub eccentric_slope_near_vmax: f64,
    /// f_V at ṽ = 1 (1.4).
    pub max_eccentric_velocity_force_multiplier: f64,
    /// Curviness of the two concentric corners, in [0, 1] (0.6).
    pub concentric_curviness: f64,
    /// Curviness of the two eccentric corners, in [0, 1] (0.9).
    pub eccentric_curviness: f64,
}

impl Default for ForceVelocityParameters {
    /// OpenSim 4.6's property defaults (`ForceVelocityCurve::constructProperties`).
    fn default() -> Self {
        Self {
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
        }
    }
}

impl ForceVelocityParameters {
    /// The curve (`SmoothSegmentedFunctionFactory::createFiberForceVelocityCurve`): four corners
    /// through (−1, 0), (−0.9, y_nearC), (0, 1), (0.9, y_nearE) and (1, f_max), where the
    /// points near v_max lie on the average of the two slopes there:
    /// y_nearC = 0.05·(s_nearC + s_C), y_nearE = f_max − 0.05·(s_nearE + s_E).
    pub fn curve(&self) -> Result<SmoothSegmentedFunction, CurveError> {
        const CURVE: &str = "ForceVelocityCurve";
        let fmax = self.max_eccentric_velocity_force_multiplier;
        let dydx_c = self.concentric_slope_at_vmax;
        let dydx_near_c = self.concentric_slope_near_vmax;
        let dydx_iso = self.isometric_slope;
        let dydx_e = self.eccentric_slope_at_vmax;
        let dydx_near_e = self.eccentric_slope_near_vmax;
        require(
            CURVE,
            "max_eccentric_velocity_force_multiplier",
            fmax,
            fmax > 1.0,
            || "> 1".to_string(),
        )?;
        require(
            CURVE,
            "concentric_slope_at_vmax",
            dydx_c,
            (0.0..1.0).contains(&dydx_c),
            || "[0, 1)".to_string(),
        )?;
        require(
            CURVE,
            "concentric_slope_near_vmax",
            dydx_near_c,
            dydx_near_c > dydx_c && dydx_near_c <= 1.0,
            || format!("(concentric_slope_at_vmax = {dydx_c}, 1]"),
        )?;
        require(CURVE, "isometric_slope", dydx_iso, dydx_iso > 1.0, || {
            "> 1".to_string()
        })?;
        require(
            CURVE,
            "eccentric_slope_at_vmax",
            dydx_e,
            dydx_e >= 0.0 && dydx_e < fmax - 1.0,
            || {
                format!(
                    "[0, max_eccentric_velocity_force_multiplier - 1 = {})",
                    fmax - 1.0
                )
            },
        )?;
        require(
            CURVE,
            "eccentric_slope_near_vmax",
            dydx_near_e,
            dydx_near_e >= dydx_e && dydx_near_e < fmax - 1.0,
            || {
                format!(
                    "[eccentric_slope_at_vmax = {dydx_e}, max_eccentric_velocity_force_multiplier \
                     - 1 = {})",
                    fmax - 1.0
                )
            },
        )?;
        require_curviness(CURVE, "concentric_curviness", self.concentric_curviness)?;
        require_curviness(CURVE, "eccentric_curviness", self.eccentric_curviness)?;
        let cc = scale_curviness(self.concentric_curviness);
        let ce = scale_curviness(self.eccentric_curviness);
        let (xc, yc) = (-1.0, 0.0);
        let (xe, ye) = (1.0, fmax);
        let x_near_c = -0.9;
        let y_near_c = yc + 0.5 * dydx_near_c * (x_near_c - xc) + 0.5 * dydx_c * (x_near_c - xc);
        let x_near_e = 0.9;
        let y_near_e = ye + 0.5 * dydx_near_e * (x_near_e - xe) + 0.5 * dydx_e * (x_near_e - xe);
        SmoothSegmentedFunction::from_corners(
            &[
                (xc, yc, dydx_c),
                (x_near_c, y_near_c, dydx_near_c),
                (0.0, 1.0, dydx_iso),
                (x_near_e, y_near_e, dydx_near_e),
                (xe, ye, dydx_e),
            ],
            &[cc, cc, ce, ce],
        )
    }
}

/// Parameters of the passive fibre force–length curve f_PE(l̃_M) (OpenSim
/// `FiberForceLengthCurve` properties; strains are l̃_M − 1, stiffnesses per normalised length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FiberForceLengthParameters {
    /// Fibre strain where the passive force starts (0).
    pub strain_at_zero_force: f64,
    /// Fibre strain where the passive force reaches F_max (0.7).
    pub strain_at_one_norm_force: f64,
    /// Slope of the toe region's line (0.2).
    pub stiffness_at_low_force: f64,
    /// Slope at F_max and beyond (2/(0.7 − 0)).
    pub stiffness_at_one_norm_force: f64,
    /// Curviness of both corners, in [0, 1] (0.75).
    pub curviness: f64,
}

impl Default for FiberForceLengthParameters {
    /// OpenSim 4.6's defaults: the property defaults of the strains (0, 0.7) with the optional
    /// properties derived from them ([`FiberForceLengthParameters::from_strains`]).
    fn default() -> Self {
        Self::from_strains(0.0, 0.7)
    }
}

impl FiberForceLengthParameters {
    /// The parameters OpenSim uses when a file sets the strains but leaves the optional
    /// properties (both stiffnesses and the curviness) empty, as Human0914 does
    /// (`FiberForceLengthCurve::ensureCurveUpToDate`): stiffness at F_max 2/(e1 − e0), at low
    /// force 0.2, curviness 0.75.
    pub fn from_strains(strain_at_zero_force: f64, strain_at_one_norm_force: f64) -> Self {
        Self {
            strain_at_zero_force,
            strain_at_one_norm_force,
            stiffness_at_low_force: 0.2,
            stiffness_at_one_norm_force: 2.0 / (strain_at_one_norm_force - strain_at_zero_force),
            curviness: 0.75,
        }
    }

    /// The curve (`SmoothSegmentedFunctionFactory::createFiberForceLengthCurve`): two corners
    /// through (1 + e0, 0, 0), a toe point a short way Δ = min(0.1/k_iso, 0.1(e1 − e0)) above
    /// it, on the line of slope `stiffness_at_low_force` that starts at Δ/2, and
    /// (1 + e1, 1, k_iso).
    pub fn curve(&self) -> Result<SmoothSegmentedFunction, CurveError> {
        const CURVE: &str = "FiberForceLengthCurve";
        let e_zero = self.strain_at_zero_force;
        let e_iso = self.strain_at_one_norm_force;
        let k_low = self.stiffness_at_low_force;
        let k_iso = self.stiffness_at_one_norm_force;
        require(CURVE, "strain_at_zero_force", e_zero, true, || {
            "finite".to_string()
        })?;
        require(
            CURVE,
            "strain_at_one_norm_force",
            e_iso,
            e_iso > e_zero,
            || format!("> strain_at_zero_force = {e_zero}"),
        )?;
        let k_min = 1.0 / (e_iso - e_zero);
        require(
            CURVE,
            "stiffness_at_one_norm_force",
            k_iso,
            k_iso > k_min,
            || format!("> 1/(strain_at_one_norm_force - strain_at_zero_force) = {k_min}"),
        )?;
        require(
            CURVE,
            "stiffness_at_low_force",
            k_low,
            k_low > 0.0 && k_low < k_min,
            || format!("(0, 1/(strain_at_one_norm_force - strain_at_zero_force) = {k_min})"),
        )?;
        require_curviness(CURVE, "curviness", self.curviness)?;
        let c = scale_curviness(self.curviness);
        let x_zero = 1.0 + e_zero;
        let x_iso = 1.0 + e_iso;
        let delta_x = (0.1 / k_iso).min(0.1 * (x_iso - x_zero));
        let x_low = x_zero + delta_x;
        let x_foot = x_zero + 0.5 * (x_low - x_zero);
        let y_low = k_low * (x_low - x_foot);
        SmoothSegmentedFunction::from_corners(
            &[
                (x_zero, 0.0, 0.0),
                (x_low, y_low, k_low),
                (x_iso, 1.0, k_iso),
            ],
            &[c, c],
        )
    }
}

/// Parameters of the tendon force–length curve f_T(l̃_T) (OpenSim `TendonForceLengthCurve`
/// properties; lengths are tendon lengths over the tendon slack length, strains l̃_T − 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TendonForceLengthParameters {
    /// Tendon strain at F_max (0.049, Maganaris & Paul 2002).
    pub strain_at_one_norm_force: f64,
    /// Slope of the linear region, per normalised length (1.375/0.049).
    pub stiffness_at_one_norm_force: f64,
    /// Normalised force where the toe region ends and the curve becomes linear (2/3).
    pub norm_force_at_toe_end: f64,
    /// Curviness of both corners, in [0, 1] (0.5).
    pub curviness: f64,
}

impl Default for TendonForceLengthParameters {
    /// OpenSim 4.6's defaults: the property default of the strain (0.049) with the optional
    /// properties derived from it ([`TendonForceLengthParameters::from_strain`]).
    fn default() -> Self {
        Self::from_strain(0.049)
    }
}

impl TendonForceLengthParameters {
    /// The parameters OpenSim uses when a file sets the strain but leaves the optional
    /// properties (stiffness, toe-end force, curviness) empty, as Human0914 does
    /// (`TendonForceLengthCurve::ensureCurveUpToDate`): stiffness 1.375/strain, toe end at
    /// 2/3 F_max, curviness 0.5.
    pub fn from_strain(strain_at_one_norm_force: f64) -> Self {
        Self {
            strain_at_one_norm_force,
            stiffness_at_one_norm_force: 1.375 / strain_at_one_norm_force,
            norm_force_at_toe_end: 2.0 / 3.0,
            curviness: 0.5,
        }
    }

    /// The curve (`SmoothSegmentedFunctionFactory::createTendonForceLengthCurve`): two corners
    /// through (1, 0, 0), a toe control point and the toe end (x_toe, f_toe, k_iso) on the
    /// linear region's line through (1 + e_iso, 1); the domain is [1, x_toe] and beyond it the
    /// curve is that line.
    pub fn curve(&self) -> Result<SmoothSegmentedFunction, CurveError> {
        const CURVE: &str = "TendonForceLengthCurve";
        let e_iso = self.strain_at_one_norm_force;
        let k_iso = self.stiffness_at_one_norm_force;
        let f_toe = self.norm_force_at_toe_end;
        require(
            CURVE,
            "strain_at_one_norm_force",
            e_iso,
            e_iso > 0.0,
            || "> 0".to_string(),
        )?;
        require(
            CURVE,
            "norm_force_at_toe_end",
            f_toe,
            f_toe > 0.0 && f_toe < 1.0,
            || "(0, 1)".to_string(),
        )?;
        require(
            CURVE,
            "stiffness_at_one_norm_force",
            k_iso,
            k_iso > 1.0 / e_iso,
            || format!("> 1/strain_at_one_norm_force = {}", 1.0 / e_iso),
        )?;
        require_curviness(CURVE, "curviness", self.curviness)?;
        let c = scale_curviness(self.curviness);
        let x_iso = 1.0 + e_iso;
        let y_toe = f_toe;
        let x_toe = (y_toe - 1.0) / k_iso + x_iso;
        // The line the toe tends to meets the x axis right of 1, which limits the toe's
        // curvature.
        let x_foot = 1.0 + (x_toe - 1.0) / 10.0;
        let y_toe_mid = 0.5 * y_toe;
        let x_toe_mid = (y_toe_mid - 1.0) / k_iso + x_iso;
        let dydx_toe_mid = y_toe_mid / (x_toe_mid - x_foot);
        let x_toe_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot);
        let y_toe_ctrl = dydx_toe_mid * (x_toe_ctrl - x_foot);
        SmoothSegmentedFunction::from_corners(
            &[
                (1.0, 0.0, 0.0),
                (x_toe_ctrl, y_toe_ctrl, dydx_toe_mid),
                (x_toe, y_toe, k_iso),
            ],
            &[c, c],
        )
    }
}

/// Which of Millard2012EquilibriumMuscle's formulations a muscle uses; OpenSim adjusts some curve
/// parameters to it when it finalizes the muscle (`extendFinalizeFromProperties`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MillardFormulation {
    /// Fibre damping ≥ [`MIN_NONZERO_FIBER_DAMPING`], or a rigid tendon: OpenSim sets the
    /// active force–length minimum value and both force–velocity slopes at v_max to 0 where
    /// they are positive (OpenSim 4.x logs "Parameter update for the damped-model").
    Damped,
    /// No fibre damping with an elastic tendon (the classic Hill model, whose state derivative
    /// divides by f_L and by the inverse of f_V): OpenSim raises the active force–length
    /// minimum value to at least 0.1 and each force–velocity slope at v_max to at least half
    /// the slope near v_max.
    Classic,
}

impl MillardFormulation {
    /// The formulation OpenSim 4.6 picks for a muscle with `fiber_damping` (F_max per
    /// l_opt·v_max) and `ignore_tendon_compliance`.
    pub fn of_muscle(fiber_damping: f64, ignore_tendon_compliance: bool) -> Self {
        if ignore_tendon_compliance || fiber_damping >= MIN_NONZERO_FIBER_DAMPING {
            Self::Damped
        } else {
            Self::Classic
        }
    }
}

/// Parameters of the four curves of a Millard2012EquilibriumMuscle.
///
/// `Default` is OpenSim 4.6's defaults for a muscle without curve elements in its file (the case
/// of every muscle in Human0914, `../shared/design/model-spec.md` §8.3), *before* the muscle's
/// adjustments: apply [`MillardCurveParameters::adjusted_for`] to get the curves OpenSim
/// simulates with (for Human0914's damped muscles, the active force–length minimum value
/// becomes 0). Note that OpenSim 4.x's default `transition_norm_fiber_length` is 0.73, where
/// OpenSim 3.x (and model-spec §8.3) have 0.6259.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MillardCurveParameters {
    /// Active force–length curve f_L.
    pub active_force_length: ActiveForceLengthParameters,
    /// Force–velocity curve f_V.
    pub force_velocity: ForceVelocityParameters,
    /// Passive fibre force–length curve f_PE.
    pub fiber_force_length: FiberForceLengthParameters,
    /// Tendon force–length curve f_T.
    pub tendon_force_length: TendonForceLengthParameters,
}

impl MillardCurveParameters {
    /// The parameters after OpenSim 4.6's adjustments for `formulation` (see
    /// [`MillardFormulation`]); the passive and tendon curves are never adjusted.
    pub fn adjusted_for(&self, formulation: MillardFormulation) -> Self {
        let mut adjusted = *self;
        let afl = &mut adjusted.active_force_length;
        let fv = &mut adjusted.force_velocity;
        match formulation {
            MillardFormulation::Damped => {
                if afl.minimum_value > 0.0 {
                    afl.minimum_value = 0.0;
                }
                if fv.concentric_slope_at_vmax > 0.0 {
                    fv.concentric_slope_at_vmax = 0.0;
                }
                if fv.eccentric_slope_at_vmax > 0.0 {
                    fv.eccentric_slope_at_vmax = 0.0;
                }
            }
            MillardFormulation::Classic => {
                if afl.minimum_value < 0.1 {
                    afl.minimum_value = 0.1;
                }
                let half_near = 0.5 * fv.concentric_slope_near_vmax;
                if fv.concentric_slope_at_vmax < half_near {
                    fv.concentric_slope_at_vmax = half_near;
                }
                let half_near = 0.5 * fv.eccentric_slope_near_vmax;
                if fv.eccentric_slope_at_vmax < half_near {
                    fv.eccentric_slope_at_vmax = half_near;
                }
            }
        }
        adjusted
    }
}

/// The four curves of a Millard2012EquilibriumMuscle.
#[derive(Debug, Clone, PartialEq)]
pub struct MillardCurves {
    /// Active force–length multiplier f_L(l_M/l_opt).
    pub active_force_length: SmoothSegmentedFunction,
    /// Force–velocity multiplier f_V(v_M/(l_opt·v_max)), lengthening positive.
    pub force_velocity: SmoothSegmentedFunction,
    /// Passive fibre force f_PE(l_M/l_opt) / F_max.
    pub fiber_force_length: SmoothSegmentedFunction,
    /// Tendon force f_T(l_T/l_s) / F_max.
    pub tendon_force_length: SmoothSegmentedFunction,
}

impl MillardCurves {
    /// Builds the curves from `parameters` as given (apply
    /// [`MillardCurveParameters::adjusted_for`] first to reproduce a muscle of OpenSim).
    pub fn new(parameters: &MillardCurveParameters) -> Result<Self, CurveError> {
        Ok(Self {
            active_force_length: parameters.active_force_length.curve()?,
            force_velocity: parameters.force_velocity.curve()?,
            fiber_force_length: parameters.fiber_force_length.curve()?,
            tendon_force_length: parameters.tendon_force_length.curve()?,
        })
    }

    /// The curves for `parameters`, built once per process while any muscle holds them: muscles
    /// with equal curve parameters (all of Human0914's) share one set of tables, which keeps
    /// them in the processor's cache.
    pub fn shared(parameters: &MillardCurveParameters) -> Result<Arc<Self>, CurveError> {
        type Cache = Mutex<Vec<(MillardCurveParameters, Weak<MillardCurves>)>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let cache = CACHE.get_or_init(Cache::default);
        // A poisoned lock only means another thread panicked while holding it; the list of
        // weak references stays valid.
        let mut entries = cache.lock().unwrap_or_else(|e| e.into_inner());
        entries.retain(|(_, curves)| curves.strong_count() > 0);
        if let Some(curves) = entries
            .iter()
            .find(|(p, _)| p == parameters)
            .and_then(|(_, c)| c.upgrade())
        {
            return Ok(curves);
        }
        let curves = Arc::new(Self::new(parameters)?);
        entries.push((*parameters, Arc::downgrade(&curves)));
        Ok(curves)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The curves of a Human0914 muscle (damped, OpenSim defaults).
    fn damped() -> MillardCurves {
        MillardCurves::new(
            &MillardCurveParameters::default().adjusted_for(MillardFormulation::Damped),
        )
        .unwrap()
    }

    fn all(curves: &MillardCurves) -> [(&'static str, &SmoothSegmentedFunction); 4] {
        [
            ("active_force_length", &curves.active_force_length),
            ("force_velocity", &curves.force_velocity),
            ("fiber_force_length", &curves.fiber_force_length),
            ("tendon_force_length", &curves.tendon_force_length),
        ]
    }

    /// `n + 1` evenly spaced points from 20 % of the domain width below it to 20 % above.
    fn grid(curve: &SmoothSegmentedFunction, n: usize) -> impl Iterator<Item = f64> {
        let (lo, hi) = curve.domain();
        let w = hi - lo;
        (0..=n).map(move |k| lo - 0.2 * w + 1.4 * w * k as f64 / n as f64)
    }

    /// De Casteljau evaluation of a quintic Bézier, independent of the power basis.
    fn de_casteljau(p: &[f64; 6], u: f64) -> f64 {
        let mut q = *p;
        for level in (1..6).rev() {
            for i in 0..level {
                q[i] = (1.0 - u) * q[i] + u * q[i + 1];
            }
        }
        q[0]
    }

    #[test]
    fn active_force_length_peaks_at_optimal_length() {
        let curves = damped();
        let (y, dydx) = curves.active_force_length.value_and_slope(1.0);
        assert!((y - 1.0).abs() < 1e-12, "{y}");
        assert!(dydx.abs() < 1e-12, "{dydx}");
        // Damped: no active force outside the active range.
        assert_eq!(curves.active_force_length.value(0.3), 0.0);
        assert_eq!(curves.active_force_length.value(2.0), 0.0);
        let classic = MillardCurves::new(
            &MillardCurveParameters::default().adjusted_for(MillardFormulation::Classic),
        )
        .unwrap();
        assert!((classic.active_force_length.value(0.3) - 0.1).abs() < 1e-15);
    }

    #[test]
    fn force_velocity_is_one_with_isometric_slope_at_rest() {
        let curves = damped();
        let (y, dydx) = curves.force_velocity.value_and_slope(0.0);
        assert!((y - 1.0).abs() < 1e-12, "{y}");
        assert!((dydx - 5.0).abs() < 1e-9, "{dydx}");
        assert!(curves.force_velocity.value(-1.0).abs() < 1e-13);
        assert!((curves.force_velocity.value(1.0) - 1.4).abs() < 1e-13);
    }

    #[test]
    fn tendon_reaches_one_at_its_strain_with_its_stiffness() {
        let curves = damped();
        let k_iso = 1.375 / 0.049;
        assert!(curves.tendon_force_length.value(1.0).abs() < 1e-13);
        let (y, dydx) = curves.tendon_force_length.value_and_slope(1.049);
        assert!((y - 1.0).abs() < 1e-12, "{y}");
        assert!((dydx - k_iso).abs() < 1e-9, "{dydx}");
        // The toe ends at 2/3 F_max, where the linear region starts.
        let (_, x_toe) = curves.tendon_force_length.domain();
        let (y, dydx) = curves.tendon_force_length.value_and_slope(x_toe);
        assert!((y - 2.0 / 3.0).abs() < 1e-12 && (dydx - k_iso).abs() < 1e-9);
    }

    #[test]
    fn passive_fiber_force_is_one_at_its_strain() {
        let curves = damped();
        assert!((curves.fiber_force_length.value(1.7) - 1.0).abs() < 1e-12);
        assert!(curves.fiber_force_length.value(1.0).abs() < 1e-13);
        assert_eq!(curves.fiber_force_length.value(0.8), 0.0);
    }

    #[test]
    fn segments_join_with_matching_value_slope_and_zero_curvature() {
        let params = MillardCurveParameters::default();
        for curves in [damped(), MillardCurves::new(&params).unwrap()] {
            for (name, curve) in all(&curves) {
                let segments: Vec<_> = curve.control_points().collect();
                for pair in segments.windows(2) {
                    let ((ax, ay), (bx, by)) = (pair[0], pair[1]);
                    let left = Quintic::from_control_points(&ax);
                    let left_y = Quintic::from_control_points(&ay);
                    let right = Quintic::from_control_points(&bx);
                    let right_y = Quintic::from_control_points(&by);
                    let slope_left = left_y.first(1.0) / left.first(1.0);
                    let slope_right = right_y.first(0.0) / right.first(0.0);
                    assert!(
                        (left_y.value(1.0) - right_y.value(0.0)).abs() < 1e-12,
                        "{name}"
                    );
                    assert!((slope_left - slope_right).abs() < 1e-9, "{name}");
                    // Through the public API, from both sides of the joint.
                    let joint = bx[0];
                    let h = 1e-11;
                    let (y_l, d_l) = curve.value_and_slope(joint - h);
                    let (y_r, d_r) = curve.value_and_slope(joint);
                    assert!(
                        (y_l - y_r).abs() < 1e-9,
                        "{name} at {joint}: {y_l} vs {y_r}"
                    );
                    assert!(
                        (d_l - d_r).abs() < 1e-9,
                        "{name} at {joint}: {d_l} vs {d_r}"
                    );
                    assert!(curve.derivative(joint, 2).abs() < 1e-6, "{name} at {joint}");
                }
                // The domain ends meet the straight continuations.
                let (lo, hi) = curve.domain();
                for (inside, outside) in [(lo, lo - 1e-11), (hi, hi + 1e-11)] {
                    let (y_i, d_i) = curve.value_and_slope(inside);
                    let (y_o, d_o) = curve.value_and_slope(outside);
                    assert!((y_i - y_o).abs() < 1e-9, "{name} at {inside}");
                    assert!(
                        (d_i - d_o).abs() < 1e-9,
                        "{name} at {inside}: {d_i} vs {d_o}"
                    );
                }
            }
        }
    }

    #[test]
    fn force_velocity_passive_and_tendon_curves_increase() {
        let curves = damped();
        for (name, curve) in &all(&curves)[1..] {
            let mut previous = f64::NEG_INFINITY;
            for x in grid(curve, 20_000) {
                let (y, dydx) = curve.value_and_slope(x);
                assert!(y >= previous, "{name} decreases at {x}");
                assert!(dydx >= 0.0, "{name} has slope {dydx} at {x}");
                previous = y;
            }
        }
    }

    #[test]
    fn curves_continue_linearly_outside_their_domain() {
        let curves = damped();
        for (name, curve) in all(&curves) {
            let (lo, hi) = curve.domain();
            let (y_lo, d_lo) = curve.value_and_slope(lo);
            let (y_hi, d_hi) = curve.value_and_slope(hi);
            for dx in [1e-3, 0.1, 1.0, 10.0] {
                let (y, d, c) = curve.value_slope_curvature(lo - dx);
                assert!(
                    (y - (y_lo - d_lo * dx)).abs() < 1e-9,
                    "{name} below by {dx}"
                );
                assert!((d - d_lo).abs() < 1e-9 && c == 0.0, "{name} below by {dx}");
                let (y, d, c) = curve.value_slope_curvature(hi + dx);
                assert!(
                    (y - (y_hi + d_hi * dx)).abs() < 1e-9,
                    "{name} above by {dx}"
                );
                assert!((d - d_hi).abs() < 1e-9 && c == 0.0, "{name} above by {dx}");
            }
            assert!(curve.value(f64::NAN).is_nan() && curve.derivative(f64::NAN, 2).is_nan());
        }
    }

    #[test]
    fn derivatives_agree_with_finite_differences() {
        for curves in [
            damped(),
            MillardCurves::new(&MillardCurveParameters::default()).unwrap(),
        ] {
            for (name, curve) in all(&curves) {
                let (start, end) = curve.domain();
                let h = 1e-5 * (end - start);
                // The third derivative jumps at the joints and domain ends, where a central
                // difference of the slope is off by about h·|jump|; they are left out here (the
                // continuity test covers them).
                let joints: Vec<f64> = curve.control_points().map(|(x, _)| x[0]).collect();
                let near_joint = |x: f64| {
                    joints
                        .iter()
                        .chain([&end])
                        .any(|j| (x - j).abs() < 100.0 * h)
                };
                for x in grid(curve, 3_000).filter(|&x| !near_joint(x)) {
                    let d1 = curve.derivative(x, 1);
                    let fd1 = (curve.value(x + h) - curve.value(x - h)) / (2.0 * h);
                    assert!(
                        (d1 - fd1).abs() <= 1e-6 * d1.abs().max(1.0),
                        "{name} d1 at {x}: {d1} vs {fd1}"
                    );
                    let d2 = curve.derivative(x, 2);
                    let fd2 = (curve.derivative(x + h, 1) - curve.derivative(x - h, 1)) / (2.0 * h);
                    assert!(
                        (d2 - fd2).abs() <= 1e-4 * d2.abs().max(1.0),
                        "{name} d2 at {x}: {d2} vs {fd2}"
                    );
                }
            }
        }
    }

    #[test]
    fn evaluation_inverts_x_of_u() {
        let curves = damped();
        for (name, curve) in all(&curves) {
            for (px, py) in curve.control_points() {
                for k in 0..=1000 {
                    let u = k as f64 / 1000.0;
                    let x = de_casteljau(&px, u);
                    let y = de_casteljau(&py, u);
                    // x is matched to 1e-13, so y to that times the slope (the exact evaluation;
                    // the tables are checked against it in `tables_agree_with_the_exact_curves`).
                    let (value, dydx, _) = curve.value_slope_curvature(x);
                    let bound = 1e-13 * (1.0 + dydx.abs()) + 1e-14;
                    assert!(
                        (value - y).abs() < bound,
                        "{name} at u = {u}: {value} vs {y}"
                    );
                }
            }
        }
    }

    #[test]
    fn defaults_and_adjustments_follow_opensim() {
        let p = MillardCurveParameters::default();
        assert_eq!(
            p.tendon_force_length.stiffness_at_one_norm_force,
            1.375 / 0.049
        );
        assert_eq!(p.tendon_force_length.norm_force_at_toe_end, 2.0 / 3.0);
        assert_eq!(p.fiber_force_length.stiffness_at_one_norm_force, 2.0 / 0.7);
        assert_eq!(p.active_force_length.minimum_value, 0.1);
        assert_eq!(
            MillardFormulation::of_muscle(0.1, false),
            MillardFormulation::Damped
        );
        assert_eq!(
            MillardFormulation::of_muscle(0.0, true),
            MillardFormulation::Damped
        );
        assert_eq!(
            MillardFormulation::of_muscle(0.0009, false),
            MillardFormulation::Classic
        );
        let damped = p.adjusted_for(MillardFormulation::Damped);
        assert_eq!(damped.active_force_length.minimum_value, 0.0);
        let classic = p.adjusted_for(MillardFormulation::Classic);
        assert_eq!(classic.active_force_length.minimum_value, 0.1);
        assert_eq!(classic.force_velocity.concentric_slope_at_vmax, 0.125);
        assert_eq!(classic.force_velocity.eccentric_slope_at_vmax, 0.075);
        assert_eq!(classic.fiber_force_length, p.fiber_force_length);
    }

    #[test]
    fn invalid_parameters_are_errors_naming_the_parameter() {
        let tendon = TendonForceLengthParameters {
            strain_at_one_norm_force: -0.1,
            ..Default::default()
        };
        let error = tendon.curve().unwrap_err();
        let message = error.to_string();
        assert!(
            message.contains("strain_at_one_norm_force") && message.contains("-0.1"),
            "{message}"
        );
        let fv = ForceVelocityParameters {
            eccentric_slope_near_vmax: 0.5,
            ..Default::default()
        };
        assert!(matches!(
            fv.curve(),
            Err(CurveError::Parameter {
                parameter: "eccentric_slope_near_vmax",
                ..
            })
        ));
        let afl = ActiveForceLengthParameters {
            transition_norm_fiber_length: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            afl.curve(),
            Err(CurveError::Parameter {
                parameter: "transition_norm_fiber_length",
                ..
            })
        ));
        let fpe = FiberForceLengthParameters {
            curviness: 1.5,
            ..Default::default()
        };
        assert!(matches!(
            fpe.curve(),
            Err(CurveError::Parameter {
                parameter: "curviness",
                ..
            })
        ));
        // Tangents that meet beyond the second point: no C-shaped corner.
        assert!(matches!(
            corner_control_points((0.0, 0.0, 0.0), (1.0, 1.0, -1.0), 0.5),
            Err(CurveError::Corner { .. })
        ));
        assert!(SmoothSegmentedFunction::new(&[], 0.0, 0.0).is_err());
        let x = [0.0, 0.1, 0.1, 0.05, 0.9, 1.0];
        assert!(SmoothSegmentedFunction::new(&[(x, [0.0; 6])], 0.0, 0.0).is_err());
    }

    #[test]
    fn tables_agree_with_the_exact_curves() {
        for curves in [
            damped(),
            MillardCurves::new(&MillardCurveParameters::default()).unwrap(),
        ] {
            for (name, curve) in all(&curves) {
                let (lo, hi) = curve.domain();
                let cells = curve.table.cells_per_segment();
                let (mut worst_value, mut worst_slope) = (0.0f64, 0.0f64);
                // 100 003 points: coprime with every cell count, so they fall all over the cells.
                let n = 100_003;
                for k in 0..=n {
                    let x = lo + (hi - lo) * k as f64 / n as f64;
                    let (y, dydx, _) = curve.value_slope_curvature(x);
                    let (ty, tdydx) = curve.value_and_slope(x);
                    worst_value = worst_value.max((ty - y).abs());
                    worst_slope = worst_slope.max((tdydx - dydx).abs() / dydx.abs().max(1.0));
                }
                println!(
                    "{name}: cells per segment {cells:?}, worst value error {worst_value:.1e}, slope {worst_slope:.1e}"
                );
                assert!(worst_value <= 10.0 * TABLE_TOLERANCE.0, "{name}");
                assert!(worst_slope <= 10.0 * TABLE_TOLERANCE.1, "{name}");
            }
        }
    }

    /// Prints the cost of one `value_and_slope` (meaningful with `--release`); no assertion.
    #[test]
    fn value_and_slope_timing() {
        let curves = damped();
        let n = if cfg!(debug_assertions) {
            20_000
        } else {
            2_000_000
        };
        for (name, curve) in all(&curves) {
            // Inside the domain only: outside, the curve is a line and costs next to nothing.
            let (lo, hi) = curve.domain();
            let xs: Vec<f64> = (0..1024)
                .map(|k| lo + (hi - lo) * ((k * 389) % 1024) as f64 / 1023.0)
                .collect();
            let start = std::time::Instant::now();
            let mut sum = 0.0;
            for k in 0..n {
                let (y, dydx) = curve.value_and_slope(std::hint::black_box(xs[k & 1023]));
                sum += y + dydx;
            }
            let elapsed = start.elapsed();
            std::hint::black_box(sum);
            println!(
                "{name}: {:.1} ns per value_and_slope",
                elapsed.as_secs_f64() * 1e9 / n as f64
            );
        }
    }
}
