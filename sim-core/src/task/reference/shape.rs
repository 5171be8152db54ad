//! Cycle-shape comparison of joint-angle curves.
//!
//! A *cycle* here is one period of a curve sampled at `N` equal phase steps: sample `i` is the
//! value at phase `i / N` (cycles), so the sample at phase 1 (= phase 0) is not repeated. Two
//! cycles are compared by their **shape**: each one's mean is removed, the second is shifted
//! circularly by the phase that fits best, and the root-mean-square difference is taken. For a
//! motion with several coordinates, [`cycle_shape_rmse_joint`] picks **one** shift for all of
//! them together (independent shifts per joint would be too lenient: they could hide a wrong
//! timing between joints) and reports every coordinate's RMSE at that shift.
//!
//! Recordings are cut into time-normalised cycles with [`cut_cycle`] (one cycle from a start
//! time and a period) or [`mean_cycle`] (the average of the cycles between consecutive events,
//! e.g. heel strikes of the same foot), both by linear interpolation in time.

/// Result of comparing two cycles of one coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeComparison {
    /// RMS difference of the two mean-removed cycles at the best shift (units of the input,
    /// rad for angles).
    pub rmse_rad: f64,
    /// The best shift `s`, in cycles, in `[0, 1)`: `b(φ + s)` matches `a(φ)`.
    pub shift_fraction: f64,
}

/// Result of comparing several coordinates of two motions with one common shift.
#[derive(Debug, Clone, PartialEq)]
pub struct JointShapeComparison {
    /// RMS difference of each coordinate's mean-removed cycles at the common shift (rad for
    /// angles), in the order of the input.
    pub rmse_rad: Vec<f64>,
    /// The common shift `s`, in cycles, in `[0, 1)`: `b(φ + s)` matches `a(φ)` for every
    /// coordinate. It minimises the sum of the squared errors of all coordinates.
    pub shift_fraction: f64,
}

impl JointShapeComparison {
    /// Mean of the per-coordinate RMSE values (rad for angles).
    pub fn mean_rmse_rad(&self) -> f64 {
        self.rmse_rad.iter().sum::<f64>() / self.rmse_rad.len().max(1) as f64
    }

    /// Largest per-coordinate RMSE (rad for angles).
    pub fn max_rmse_rad(&self) -> f64 {
        self.rmse_rad.iter().copied().fold(0.0, f64::max)
    }
}

/// Resamples one cycle (`N` samples at phases `i/N`) to `n` samples at phases `j/n`, by
/// periodic linear interpolation. An empty input gives an empty output.
pub fn resample_cycle(cycle: &[f64], n: usize) -> Vec<f64> {
    let m = cycle.len();
    if m == 0 {
        return Vec::new();
    }
    if m == n {
        return cycle.to_vec();
    }
    (0..n)
        .map(|j| {
            let x = j as f64 * m as f64 / n as f64;
            let i = x.floor() as usize % m;
            let f = x - x.floor();
            cycle[i] * (1.0 - f) + cycle[(i + 1) % m] * f
        })
        .collect()
}

fn demeaned(cycle: &[f64]) -> Vec<f64> {
    let mean = cycle.iter().sum::<f64>() / cycle.len().max(1) as f64;
    cycle.iter().map(|v| v - mean).collect()
}

/// Sum of squared differences between `a` and `b` shifted by `k` samples.
fn shifted_sse(a: &[f64], b: &[f64], k: usize) -> f64 {
    let n = a.len();
    (0..n).map(|i| (a[i] - b[(i + k) % n]).powi(2)).sum()
}

/// Shape difference of two cycles of one coordinate: each mean removed, best circular shift of
/// `b`. When the lengths differ, both are resampled to the longer one (see
/// [`resample_cycle`]). Two empty cycles give zero.
pub fn cycle_shape_rmse(a: &[f64], b: &[f64]) -> ShapeComparison {
    let joint = cycle_shape_rmse_joint(&[a], &[b]);
    ShapeComparison {
        rmse_rad: joint.rmse_rad[0],
        shift_fraction: joint.shift_fraction,
    }
}

/// Shape difference of several coordinates of two motions with **one** common circular shift:
/// `a[j]` and `b[j]` are one cycle of coordinate `j` of each motion. Each cycle's own mean is
/// removed; the shift minimises the total squared error over all coordinates; the RMSE of every
/// coordinate at that shift is reported. All cycles are resampled to the longest length given.
///
/// # Panics
/// When `a` and `b` hold different numbers of coordinates.
pub fn cycle_shape_rmse_joint(a: &[&[f64]], b: &[&[f64]]) -> JointShapeComparison {
    assert_eq!(
        a.len(),
        b.len(),
        "both motions need the same number of coordinates"
    );
    let n = a.iter().chain(b).map(|c| c.len()).max().unwrap_or(0);
    if n == 0 {
        return JointShapeComparison {
            rmse_rad: vec![0.0; a.len()],
            shift_fraction: 0.0,
        };
    }
    let prepare = |c: &&[f64]| demeaned(&resample_cycle(c, n));
    let a: Vec<Vec<f64>> = a.iter().map(prepare).collect();
    let b: Vec<Vec<f64>> = b.iter().map(prepare).collect();
    let mut best = (f64::INFINITY, 0);
    for k in 0..n {
        let total: f64 = a.iter().zip(&b).map(|(x, y)| shifted_sse(x, y, k)).sum();
        if total < best.0 {
            best = (total, k);
        }
    }
    let k = best.1;
    JointShapeComparison {
        rmse_rad: a
            .iter()
            .zip(&b)
            .map(|(x, y)| (shifted_sse(x, y, k) / n as f64).sqrt())
            .collect(),
        shift_fraction: k as f64 / n as f64,
    }
}

/// Linear interpolation of a recording at time `t` (s); `times` strictly increasing. Outside
/// the recording it holds the first or last value.
pub fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    assert_eq!(times.len(), values.len(), "one value per time");
    assert!(!times.is_empty(), "an empty recording has no value");
    let last = times.len() - 1;
    if t <= times[0] {
        return values[0];
    }
    if t >= times[last] {
        return values[last];
    }
    let i = times.partition_point(|&x| x <= t) - 1;
    let f = (t - times[i]) / (times[i + 1] - times[i]);
    values[i] * (1.0 - f) + values[i + 1] * f
}

/// One time-normalised cycle of a recording: `n` samples at `start_s + period_s · i/n`, linearly
/// interpolated (`times` in s, strictly increasing).
pub fn cut_cycle(times: &[f64], values: &[f64], start_s: f64, period_s: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| interpolate(times, values, start_s + period_s * i as f64 / n as f64))
        .collect()
}

/// The average time-normalised cycle between consecutive events (`events_s`, e.g. the heel
/// strikes of one foot, s): each interval is cut with [`cut_cycle`] over its own duration and
/// the cycles are averaged sample by sample. Fewer than two events give an empty cycle.
pub fn mean_cycle(times: &[f64], values: &[f64], events_s: &[f64], n: usize) -> Vec<f64> {
    let cycles: Vec<Vec<f64>> = events_s
        .windows(2)
        .map(|w| cut_cycle(times, values, w[0], w[1] - w[0], n))
        .collect();
    if cycles.is_empty() {
        return Vec::new();
    }
    (0..n)
        .map(|i| cycles.iter().map(|c| c[i]).sum::<f64>() / cycles.len() as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    fn sampled(n: usize, f: impl Fn(f64) -> f64) -> Vec<f64> {
        (0..n).map(|i| f(i as f64 / n as f64)).collect()
    }

    #[test]
    fn identical_curves_differ_by_nothing() {
        let a = sampled(100, |p| (TAU * p).sin() + 0.3 * (2.0 * TAU * p).cos());
        let c = cycle_shape_rmse(&a, &a);
        assert!(c.rmse_rad < 1e-12 && c.shift_fraction == 0.0, "{c:?}");
    }

    #[test]
    fn a_shifted_sine_matches_at_its_shift() {
        let a = sampled(200, |p| (TAU * p).sin());
        let b = sampled(200, |p| (TAU * (p - 0.25)).sin());
        let c = cycle_shape_rmse(&a, &b);
        assert!(c.rmse_rad < 1e-12, "{c:?}");
        assert!((c.shift_fraction - 0.25).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn offsets_are_removed() {
        let a = sampled(100, |p| (TAU * p).cos());
        let b: Vec<f64> = a.iter().map(|v| v + 0.7).collect();
        assert!(cycle_shape_rmse(&a, &b).rmse_rad < 1e-12);
    }

    #[test]
    fn amplitude_differences_remain() {
        // RMS of 0.5·sin is 0.5/√2.
        let a = sampled(400, |p| (TAU * p).sin());
        let b = sampled(400, |p| 0.5 * (TAU * p).sin());
        let c = cycle_shape_rmse(&a, &b);
        assert!((c.rmse_rad - 0.5 / 2f64.sqrt()).abs() < 1e-9, "{c:?}");
    }

    #[test]
    fn different_lengths_are_resampled() {
        let a = sampled(100, |p| (TAU * p).sin());
        let b = sampled(240, |p| (TAU * p).sin());
        assert!(cycle_shape_rmse(&a, &b).rmse_rad < 1e-3);
    }

    #[test]
    fn one_shift_serves_every_joint() {
        // Joint 1 alone would fit at shift 0.25, joint 2 at 0; together the shift is a
        // compromise and both keep an error.
        let a1 = sampled(200, |p| (TAU * p).sin());
        let a2 = sampled(200, |p| (TAU * p).cos());
        let b1 = sampled(200, |p| (TAU * (p - 0.25)).sin());
        let b2 = a2.clone();
        let c = cycle_shape_rmse_joint(&[&a1, &a2], &[&b1, &b2]);
        assert!(c.rmse_rad.iter().all(|&e| e > 0.1), "{c:?}");
        let alone = cycle_shape_rmse(&a1, &b1);
        assert!(alone.rmse_rad < 1e-12);
        // In phase: both zero.
        let c = cycle_shape_rmse_joint(&[&a1, &a2], &[&a1, &a2]);
        assert!(c.max_rmse_rad() < 1e-12 && c.mean_rmse_rad() < 1e-12);
    }

    #[test]
    fn cycles_are_cut_and_averaged() {
        // A recording of sin(2π t / 0.8) sampled at 100 Hz from 0.1 s.
        let times: Vec<f64> = (0..400).map(|i| 0.1 + i as f64 * 0.01).collect();
        let values: Vec<f64> = times.iter().map(|t| (TAU * t / 0.8).sin()).collect();
        let cut = cut_cycle(&times, &values, 0.2, 0.8, 100);
        let expected = sampled(100, |p| (TAU * (p + 0.25)).sin());
        let worst = cut
            .iter()
            .zip(&expected)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3, "{worst}");
        let mean = mean_cycle(&times, &values, &[0.2, 1.0, 1.8, 2.6], 100);
        let worst = mean
            .iter()
            .zip(&expected)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3, "{worst}");
        assert!(mean_cycle(&times, &values, &[0.2], 100).is_empty());
        assert_eq!(interpolate(&times, &values, -1.0), values[0]);
    }

    #[test]
    fn resampling_keeps_a_constant_and_wraps() {
        assert_eq!(resample_cycle(&[2.0; 7], 13), vec![2.0; 13]);
        // Halfway between the last sample and the first (periodic).
        let r = resample_cycle(&[0.0, 1.0], 4);
        assert_eq!(r, vec![0.0, 0.5, 1.0, 0.5]);
        assert!(resample_cycle(&[], 5).is_empty());
    }
}
