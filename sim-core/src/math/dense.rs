//! Cholesky factorisation of the small symmetric positive definite systems of one step.
//!
//! Hand-written rather than nalgebra's `Cholesky` because the step solves one such system per
//! integration step (M·q̈ = h, or (M − hD)·Δq̇ = h·h) for 9 to 20 coordinates: nalgebra's
//! dynamically sized factorisation consumes and returns its matrix and costs about 2500
//! instructions for 9×9 here, this loop about a third of that (measured with callgrind on the
//! muscle-driven benchmark). The tests check it against nalgebra.

use nalgebra::DMatrix;

/// The lower Cholesky factor L of an n×n matrix A = L·Lᵀ, kept for solving.
#[derive(Debug, Clone, PartialEq)]
pub struct CholeskyFactor {
    n: usize,
    /// L, column-major (entries above the diagonal are not read).
    lower: Vec<f64>,
}

impl CholeskyFactor {
    /// A workspace for n×n systems.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            lower: vec![0.0; n * n],
        }
    }

    /// Factors the symmetric matrix given by `entry(i, j)` for i ≥ j (the lower triangle);
    /// false (and an unusable factor) when it is not positive definite.
    #[inline]
    pub fn factor_with(&mut self, entry: impl Fn(usize, usize) -> f64) -> bool {
        let n = self.n;
        let l = &mut self.lower;
        for j in 0..n {
            let mut diagonal = entry(j, j);
            for k in 0..j {
                diagonal -= l[j + k * n] * l[j + k * n];
            }
            if diagonal.is_nan() || diagonal <= 0.0 {
                return false;
            }
            let pivot = diagonal.sqrt();
            l[j + j * n] = pivot;
            let inverse = 1.0 / pivot;
            for i in j + 1..n {
                let mut sum = entry(i, j);
                for k in 0..j {
                    sum -= l[i + k * n] * l[j + k * n];
                }
                l[i + j * n] = sum * inverse;
            }
        }
        true
    }

    /// Factors `matrix` (its lower triangle); false when it is not positive definite.
    pub fn factor(&mut self, matrix: &DMatrix<f64>) -> bool {
        let (a, n) = (matrix.as_slice(), self.n);
        self.factor_with(|i, j| a[i + j * n])
    }

    /// Overwrites `b` with A⁻¹·b.
    #[inline]
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let (n, l) = (self.n, &self.lower);
        for j in 0..n {
            b[j] /= l[j + j * n];
            let bj = b[j];
            for i in j + 1..n {
                b[i] -= l[i + j * n] * bj;
            }
        }
        for j in (0..n).rev() {
            let mut sum = b[j];
            for i in j + 1..n {
                sum -= l[i + j * n] * b[i];
            }
            b[j] = sum / l[j + j * n];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn solves_like_nalgebra() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in [1, 2, 9, 20] {
            let g = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let a = &g * g.transpose() + DMatrix::identity(n, n) * 0.1;
            let b = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let expected = a.clone().cholesky().unwrap().solve(&b);
            let mut factor = CholeskyFactor::new(n);
            assert!(factor.factor(&a));
            let mut x = b.as_slice().to_vec();
            factor.solve_in_place(&mut x);
            for (ours, theirs) in x.iter().zip(expected.iter()) {
                assert!(
                    (ours - theirs).abs() <= 1e-10 * theirs.abs().max(1.0),
                    "n = {n}"
                );
            }
        }
    }

    #[test]
    fn refuses_matrices_that_are_not_positive_definite() {
        let mut factor = CholeskyFactor::new(2);
        assert!(!factor.factor(&DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])));
        assert!(!factor.factor(&DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0])));
        assert!(!factor.factor(&DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0])));
    }
}
