//! Early termination, as the seed: pelvis height below 0.75 m, a coordinate limit force above
//! 1000 (N·m or N), a generalized acceleration above 10000 (rad/s² or m/s²); the simulator's own
//! failures (non-finite or diverging state) terminate too.

use serde::Deserialize;

use super::environment::Termination;

/// Bounds of the termination checks; every one is a config key.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerminationConfig {
    /// Lowest allowed pelvis origin height, m (the seed: 0.75).
    pub min_pelvis_height_m: f64,
    /// Largest allowed |coordinate limit force|, N·m or N (the seed: 1000).
    pub max_limit_force: f64,
    /// Largest allowed |q̈|, rad/s² or m/s² (the seed: 10000).
    pub max_acceleration: f64,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        Self {
            min_pelvis_height_m: 0.75,
            max_limit_force: 1000.0,
            max_acceleration: 10000.0,
        }
    }
}

impl TerminationConfig {
    /// The first violated check, if any.
    pub fn check(
        &self,
        pelvis_height_m: f64,
        limit_forces: &[f64],
        accelerations: &[f64],
    ) -> Option<Termination> {
        // NaN counts as a violation of every bound.
        let exceeds =
            |values: &[f64], bound: f64| values.iter().any(|v| v.is_nan() || v.abs() > bound);
        if pelvis_height_m.is_nan() || pelvis_height_m < self.min_pelvis_height_m {
            Some(Termination::PelvisTooLow)
        } else if exceeds(limit_forces, self.max_limit_force) {
            Some(Termination::LimitForce)
        } else if exceeds(accelerations, self.max_acceleration) {
            Some(Termination::Acceleration)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_check_fires_on_its_own_violation() {
        let config = TerminationConfig::default();
        assert_eq!(config.check(0.9, &[10.0], &[100.0]), None);
        assert_eq!(
            config.check(0.7, &[10.0], &[100.0]),
            Some(Termination::PelvisTooLow)
        );
        assert_eq!(
            config.check(0.9, &[-1500.0], &[100.0]),
            Some(Termination::LimitForce)
        );
        assert_eq!(
            config.check(0.9, &[10.0], &[2.0e4]),
            Some(Termination::Acceleration)
        );
        assert_eq!(
            config.check(0.9, &[10.0], &[f64::NAN]),
            Some(Termination::Acceleration)
        );
    }
}
