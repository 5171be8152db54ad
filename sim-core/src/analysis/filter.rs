//! Zero-lag low-pass filtering of sampled coordinates, as gait labs filter kinematics before
//! differentiating them.
//!
//! A second-order Butterworth section (bilinear transform with pre-warping) is run forwards and
//! backwards, giving a fourth-order zero-phase filter; each pass uses the cutoff divided by
//! 0.802 so that the double pass has its −3 dB point at the requested frequency (Winter,
//! *Biomechanics and Motor Control of Human Movement*, 4th ed., 2009, §3.4.4.3). The ends are
//! extended by odd reflection to limit edge transients. Written here rather than taken from a
//! crate: it is a dozen lines of textbook formulas, and none of the DSP crates offers the
//! Winter-corrected double pass.

/// Winter's correction of the cutoff for a forward–backward pass of a 2nd-order Butterworth.
const DOUBLE_PASS_CORRECTION: f64 = 0.802;

/// Zero-lag 4th-order Butterworth low-pass of `signal` sampled at `sample_rate_hz`.
///
/// Returns the signal unchanged when the cutoff is at or above the Nyquist frequency or the
/// signal has fewer than 4 samples.
pub fn low_pass(signal: &[f64], sample_rate_hz: f64, cutoff_hz: f64) -> Vec<f64> {
    let n = signal.len();
    let corrected = cutoff_hz / DOUBLE_PASS_CORRECTION;
    if n < 4 || cutoff_hz.is_nan() || cutoff_hz <= 0.0 || corrected >= 0.5 * sample_rate_hz {
        return signal.to_vec();
    }
    let k = (std::f64::consts::PI * corrected / sample_rate_hz).tan();
    let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
    let b0 = k * k * norm;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm;
    let pad = (3 * 3).min(n - 1);
    let mut extended = Vec::with_capacity(n + 2 * pad);
    extended.extend((1..=pad).rev().map(|i| 2.0 * signal[0] - signal[i]));
    extended.extend_from_slice(signal);
    extended.extend((1..=pad).map(|i| 2.0 * signal[n - 1] - signal[n - 1 - i]));
    let pass = |x: &mut Vec<f64>| {
        let (mut x1, mut x2, mut y1, mut y2) = (x[0], x[0], x[0], x[0]);
        for value in x.iter_mut() {
            let y = b0 * *value + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
            (x2, x1) = (x1, *value);
            (y2, y1) = (y1, y);
            *value = y;
        }
    };
    pass(&mut extended);
    extended.reverse();
    pass(&mut extended);
    extended.reverse();
    extended[pad..pad + n].to_vec()
}

/// First derivative of samples at `times` by central differences (one-sided at the ends).
pub fn derivative(values: &[f64], times: &[f64]) -> Vec<f64> {
    let n = values.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            if a == b {
                0.0
            } else {
                (values[b] - values[a]) / (times[b] - times[a])
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_slow_and_removes_fast_signals() {
        let rate = 100.0;
        let t: Vec<f64> = (0..400).map(|i| i as f64 / rate).collect();
        let slow: Vec<f64> = t
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * 1.0 * t).sin())
            .collect();
        let noisy: Vec<f64> = t
            .iter()
            .zip(&slow)
            .map(|(t, s)| s + 0.2 * (2.0 * std::f64::consts::PI * 30.0 * t).sin())
            .collect();
        let filtered = low_pass(&noisy, rate, 6.0);
        let error = filtered[50..350]
            .iter()
            .zip(&slow[50..350])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(error < 0.02, "residual {error}");
    }

    #[test]
    fn cutoff_is_minus_3_db() {
        let rate = 200.0;
        let t: Vec<f64> = (0..2000).map(|i| i as f64 / rate).collect();
        let at_cutoff: Vec<f64> = t
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * 6.0 * t).sin())
            .collect();
        let filtered = low_pass(&at_cutoff, rate, 6.0);
        let amplitude = filtered[500..1500]
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(
            (amplitude - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.03,
            "gain {amplitude}"
        );
    }

    #[test]
    fn derivative_of_a_parabola_is_exact_inside() {
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| t * t).collect();
        let d = derivative(&y, &t);
        assert!((d[5] - 1.0).abs() < 1e-12);
    }
}
