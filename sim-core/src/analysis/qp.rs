//! Small convex programs for the analyses, solved by Clarabel (Goulart & Chen 2024, "Clarabel:
//! An interior-point solver for conic programs with quadratic objectives", arXiv:2405.12762), a
//! maintained pure-Rust interior-point solver: quadratic objectives, linear equalities and
//! inequalities, and power cones (for Σ|x|ᵖ objectives with p ≠ 2).
//!
//! A program is `minimise ½·xᵀPx + cᵀx` subject to `A_eq·x = b_eq`, `A_le·x ≤ b_le` and
//! `tᵢ ≥ |zᵢ|^pᵢ`. Clarabel's standard form is `A·x + s = b, s ∈ K`; equalities use the zero
//! cone, inequalities the non-negative orthant and `t ≥ |z|ᵖ` the 3-D power cone
//! `{(u, v, w): u^α·v^(1−α) ≥ |w|, u, v ≥ 0}` with `(u, v, w) = (t, 1, z)` and α = 1/p.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// A linear form Σ coefficient·x[index].
pub(crate) type Linear = Vec<(usize, f64)>;

/// A convex program under construction (see the [module](self) docs).
#[derive(Debug, Clone, Default)]
pub(crate) struct ConvexProgram {
    variables: usize,
    /// Entries of P (i, j, value), summed.
    quadratic: Vec<(usize, usize, f64)>,
    linear: Vec<f64>,
    equalities: Vec<(Linear, f64)>,
    inequalities: Vec<(Linear, f64)>,
    /// (t, z, p): t ≥ |z|^p.
    powers: Vec<(usize, usize, f64)>,
}

/// The solver ended without a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct NotSolved(pub SolverStatus);

impl ConvexProgram {
    /// A program in `variables` unknowns with zero objective and no constraint.
    pub fn new(variables: usize) -> Self {
        Self {
            variables,
            linear: vec![0.0; variables],
            ..Self::default()
        }
    }

    /// Adds `weight·x[i]²` to the objective.
    pub fn add_square(&mut self, i: usize, weight: f64) {
        self.quadratic.push((i, i, 2.0 * weight));
    }

    /// Adds `weight·x[i]` to the objective.
    pub fn add_linear(&mut self, i: usize, weight: f64) {
        self.linear[i] += weight;
    }

    /// Requires `Σ a·x = rhs`.
    pub fn equal(&mut self, form: Linear, rhs: f64) {
        self.equalities.push((form, rhs));
    }

    /// Requires `Σ a·x ≤ rhs`.
    pub fn at_most(&mut self, form: Linear, rhs: f64) {
        self.inequalities.push((form, rhs));
    }

    /// Requires `x[t] ≥ |x[z]|^p` (p > 1).
    pub fn power_epigraph(&mut self, t: usize, z: usize, p: f64) {
        self.powers.push((t, z, p));
    }

    /// The minimiser, or the solver's status when it found none. A solution of reduced accuracy
    /// (`AlmostSolved`) is accepted.
    pub fn solve(&self) -> Result<Vec<f64>, NotSolved> {
        let n = self.variables;
        let (mut rows, mut cols, mut values) = (Vec::new(), Vec::new(), Vec::new());
        for &(i, j, v) in &self.quadratic {
            // Clarabel reads the upper triangle of P.
            let (i, j) = (i.min(j), i.max(j));
            rows.push(i);
            cols.push(j);
            values.push(v);
        }
        let p = CscMatrix::new_from_triplets(n, n, rows, cols, values);
        // Rows of A and b in the order of the cones.
        let mut constraint_rows: Vec<(&[(usize, f64)], f64)> = Vec::new();
        let mut cones = Vec::new();
        constraint_rows.extend(self.equalities.iter().map(|(f, v)| (f.as_slice(), *v)));
        if !self.equalities.is_empty() {
            cones.push(SupportedConeT::ZeroConeT(self.equalities.len()));
        }
        constraint_rows.extend(self.inequalities.iter().map(|(f, v)| (f.as_slice(), *v)));
        if !self.inequalities.is_empty() {
            cones.push(SupportedConeT::NonnegativeConeT(self.inequalities.len()));
        }
        let power_rows: Vec<[(usize, f64); 2]> = self
            .powers
            .iter()
            .map(|&(t, z, _)| [(t, -1.0), (z, -1.0)])
            .collect();
        for (&(_, _, power), pair) in self.powers.iter().zip(&power_rows) {
            // s = b − A·x = (t, 1, z).
            constraint_rows.push((&pair[..1], 0.0));
            constraint_rows.push((&[], 1.0));
            constraint_rows.push((&pair[1..], 0.0));
            cones.push(SupportedConeT::PowerConeT(1.0 / power));
        }
        let (mut rows, mut cols, mut values) = (Vec::new(), Vec::new(), Vec::new());
        for (row, (form, _)) in constraint_rows.iter().enumerate() {
            for &(j, a) in form.iter() {
                rows.push(row);
                cols.push(j);
                values.push(a);
            }
        }
        let rhs: Vec<f64> = constraint_rows.iter().map(|(_, v)| *v).collect();
        let a = CscMatrix::new_from_triplets(rhs.len(), n, rows, cols, values);
        // First tighter than Clarabel's 1e-8 defaults (the minimiser of a flat power-cone
        // objective is only as accurate as the square root of the gap tolerance), then, should
        // the solver stall there, with its defaults.
        let tight = DefaultSettings {
            verbose: false,
            tol_gap_abs: 1e-11,
            tol_gap_rel: 1e-11,
            tol_feas: 1e-10,
            ..DefaultSettings::default()
        };
        let default = DefaultSettings {
            verbose: false,
            ..DefaultSettings::default()
        };
        let mut status = SolverStatus::Unsolved;
        for settings in [tight, default] {
            let mut solver = DefaultSolver::new(&p, &self.linear, &a, &rhs, &cones, settings)
                .map_err(|_| NotSolved(SolverStatus::NumericalError))?;
            solver.solve();
            status = solver.solution.status;
            if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
                return Ok(solver.solution.x.clone());
            }
        }
        Err(NotSolved(status))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min x² + y² subject to x + y = 1: x = y = ½.
    #[test]
    fn equality_constrained_least_norm() {
        let mut program = ConvexProgram::new(2);
        program.add_square(0, 1.0);
        program.add_square(1, 1.0);
        program.equal(vec![(0, 1.0), (1, 1.0)], 1.0);
        let x = program.solve().unwrap();
        assert!(
            (x[0] - 0.5).abs() < 1e-7 && (x[1] - 0.5).abs() < 1e-7,
            "{x:?}"
        );
    }

    /// min (x − 2)² subject to x ≤ 1: the bound is active, x = 1.
    #[test]
    fn active_inequality() {
        let mut program = ConvexProgram::new(1);
        program.add_square(0, 1.0);
        program.add_linear(0, -4.0);
        program.at_most(vec![(0, 1.0)], 1.0);
        let x = program.solve().unwrap();
        assert!((x[0] - 1.0).abs() < 1e-7, "{x:?}");
    }

    /// min t₀ + t₁ with tᵢ ≥ |zᵢ|³ and z₀ + 2·z₁ = 3: stationarity 3z₀² = λ, 3z₁² = 2λ gives
    /// z₁ = √2·z₀, so z₀ = 3/(1 + 2√2).
    #[test]
    fn power_cone_objective() {
        let mut program = ConvexProgram::new(4);
        program.add_linear(0, 1.0);
        program.add_linear(1, 1.0);
        program.power_epigraph(0, 2, 3.0);
        program.power_epigraph(1, 3, 3.0);
        program.equal(vec![(2, 1.0), (3, 2.0)], 3.0);
        let x = program.solve().unwrap();
        let z0 = 3.0 / (1.0 + 2.0 * std::f64::consts::SQRT_2);
        assert!((x[2] - z0).abs() < 1e-5, "{x:?} vs {z0}");
        assert!((x[3] - std::f64::consts::SQRT_2 * z0).abs() < 1e-5, "{x:?}");
    }

    #[test]
    fn reports_infeasibility() {
        let mut program = ConvexProgram::new(1);
        program.add_square(0, 1.0);
        program.at_most(vec![(0, 1.0)], 0.0);
        program.at_most(vec![(0, -1.0)], -1.0);
        assert!(program.solve().is_err());
    }
}
