//! Gait cycles of a recorded episode: a foot's strikes from its vertical ground reaction force,
//! and any signal over each cycle resampled to 0–100 % and summarised as mean ± SD (the usual
//! way gait laboratories show kinematics, e.g. Winter, *Biomechanics and Motor Control of Human
//! Movement*, 4th ed., 2009, ch. 1).

use gait_actor::evaluate::strike::StrikeDetector;

/// Points per cycle, 0 % to 100 %.
pub(crate) const POINTS: usize = 101;

/// The row indices of a foot's strikes in its vertical force `grf_y_n` (`gait eval`'s rule,
/// [`StrikeDetector`]).
pub(crate) fn strikes(times_s: &[f64], grf_y_n: &[f64], weight_n: f64) -> Vec<usize> {
    let Some(&first) = grf_y_n.first() else {
        return Vec::new();
    };
    let mut foot = StrikeDetector::new(first, weight_n);
    times_s
        .iter()
        .zip(grf_y_n)
        .enumerate()
        .skip(1)
        .filter_map(|(k, (&t, &f))| foot.update(f, weight_n, t).then_some(k))
        .collect()
}

/// Mean and SD over cycles of one signal, at [`POINTS`] points from 0 % to 100 %.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CycleProfile {
    /// Mean at each point.
    pub(crate) mean: Vec<f64>,
    /// Standard deviation at each point (0 for one cycle).
    pub(crate) sd: Vec<f64>,
    /// Cycles averaged.
    pub(crate) cycles: usize,
}

/// `values` (one per row) over each cycle between consecutive `strikes`, linearly resampled;
/// `None` without a whole cycle.
pub(crate) fn profile(values: &[f64], strikes: &[usize]) -> Option<CycleProfile> {
    let resampled: Vec<Vec<f64>> = strikes
        .windows(2)
        .filter(|w| w[1] > w[0] && w[1] < values.len())
        .map(|w| resample(&values[w[0]..=w[1]]))
        .collect();
    if resampled.is_empty() {
        return None;
    }
    let n = resampled.len() as f64;
    let mean: Vec<f64> = (0..POINTS)
        .map(|i| resampled.iter().map(|c| c[i]).sum::<f64>() / n)
        .collect();
    let sd = (0..POINTS)
        .map(|i| {
            if resampled.len() < 2 {
                return 0.0;
            }
            let var = resampled
                .iter()
                .map(|c| (c[i] - mean[i]).powi(2))
                .sum::<f64>()
                / (n - 1.0);
            var.sqrt()
        })
        .collect();
    Some(CycleProfile {
        mean,
        sd,
        cycles: resampled.len(),
    })
}

/// One cycle's samples at [`POINTS`] evenly spaced points (linear interpolation).
fn resample(cycle: &[f64]) -> Vec<f64> {
    let last = (cycle.len() - 1) as f64;
    (0..POINTS)
        .map(|i| {
            let at = i as f64 / (POINTS - 1) as f64 * last;
            let k = (at.floor() as usize).min(cycle.len() - 2);
            let f = at - k as f64;
            cycle[k] * (1.0 - f) + cycle[k + 1] * f
        })
        .collect()
}

/// Roughness of a signal sampled evenly: RMS of its second difference over RMS of its first,
/// in [0, 2]. A smooth curve sampled finely scores about ω·Δt (a 1 Hz sine at 100 Hz: 0.06);
/// white noise √3 ≈ 1.73; a signal of alternating spikes 2. `None` for a constant signal.
pub(crate) fn roughness(values: &[f64]) -> Option<f64> {
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let first: Vec<f64> = values.windows(2).map(|w| w[1] - w[0]).collect();
    let second: Vec<f64> = first.windows(2).map(|w| w[1] - w[0]).collect();
    let slope = rms(&first);
    (slope > 1e-12 && !second.is_empty()).then(|| rms(&second) / slope)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strikes_need_a_swing_and_cycles_average_to_the_signal() {
        // 100 Hz, a foot loaded for 0.6 s and lifted for 0.4 s, three times, with a 20 ms
        // chatter lift in the first stance.
        let times: Vec<f64> = (0..300).map(|k| k as f64 * 0.01).collect();
        let mut grf: Vec<f64> = times
            .iter()
            .map(|t| if t % 1.0 < 0.6 { 700.0 } else { 0.0 })
            .collect();
        grf[30] = 0.0;
        grf[31] = 0.0;
        assert_eq!(strikes(&times, &grf, 700.0), vec![100, 200]);
        // A sine of period 1 s: every cycle is the same, mean = one cycle, SD 0.
        let signal: Vec<f64> = times
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * t).sin())
            .collect();
        let p = profile(&signal, &[0, 100, 200]).unwrap();
        assert_eq!(p.cycles, 2);
        assert!((p.mean[25] - 1.0).abs() < 1e-9, "{}", p.mean[25]);
        assert!(p.sd.iter().all(|s| s.abs() < 1e-9));
        assert!(profile(&signal, &[5]).is_none());
    }

    #[test]
    fn roughness_tells_smooth_from_spiky() {
        let sine: Vec<f64> = (0..500)
            .map(|k| (2.0 * std::f64::consts::PI * k as f64 * 0.01).sin())
            .collect();
        let smooth = roughness(&sine).unwrap();
        assert!((smooth - 0.0628).abs() < 0.002, "{smooth}");
        let spikes: Vec<f64> = (0..500)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        assert!((roughness(&spikes).unwrap() - 2.0).abs() < 1e-9);
        assert!(roughness(&[3.0; 10]).is_none());
    }
}
