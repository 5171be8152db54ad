//! What a trained policy must achieve on a scenario (`[criterion]` of a scenario file): the
//! checks that `gait eval` prints as PASS/FAIL, that the learner ranks its checkpoints by, and
//! that `gait results` reports. Only the checks whose keys are given apply; the study's
//! targets for its gaits are written in the built-in scenario files (issue 15's table).

use serde::Deserialize;

/// The checks of a scenario, judged on deterministic evaluation episodes of the policy.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CriterionConfig {
    /// Evaluation episodes (default 1; the kick's noise makes each shot differ, so it uses 10).
    pub episodes: u32,
    /// Length of each evaluation episode, s, and the time it must last without falling
    /// (default: the scenario's horizon, and falling is still a failure).
    pub duration_s: Option<f64>,
    /// Largest mean joint-angle RMSE against the reference, degrees.
    pub max_mean_joint_rmse_deg: Option<f64>,
    /// Coordinates left out of the joint-angle RMSE (a prosthesis's passive joints).
    pub ignore_coordinates: Vec<String>,
    /// Largest centre-of-mass RMSE against the reference, m.
    pub max_com_rmse_m: Option<f64>,
    /// Largest relative difference between the forward speed and the reference's.
    pub max_speed_error: Option<f64>,
    /// Smallest forward speed as a share of the reference's.
    pub min_speed_ratio: Option<f64>,
    /// Whether every step (strike to strike) must hold a flight phase (running).
    pub flight_every_stride: bool,
    /// Smallest peak rise of the centre of mass above its start as a share of the reference's.
    pub min_com_rise_ratio: Option<f64>,
    /// Fewest jumps (flight phases of at least 0.1 s) that rise at least
    /// `min_jump_rise_ratio` of the reference's peak rise.
    pub min_jumps: Option<u32>,
    /// The rise each counted jump needs, share of the reference's peak rise (default 0.8).
    pub min_jump_rise_ratio: f64,
    /// Largest gross metabolic rate (muscles plus the 1.51 W/kg basal rate), W/kg.
    pub max_metabolic_rate_w_per_kg: Option<f64>,
    /// Fewest shots on target among the episodes (kick).
    pub min_on_target: Option<u32>,
    /// Smallest mean episode return (the pendulum check).
    pub min_mean_return: Option<f64>,
}

impl Default for CriterionConfig {
    fn default() -> Self {
        Self {
            episodes: 1,
            duration_s: None,
            max_mean_joint_rmse_deg: None,
            ignore_coordinates: Vec::new(),
            max_com_rmse_m: None,
            max_speed_error: None,
            min_speed_ratio: None,
            flight_every_stride: false,
            min_com_rise_ratio: None,
            min_jumps: None,
            min_jump_rise_ratio: 0.8,
            max_metabolic_rate_w_per_kg: None,
            min_on_target: None,
            min_mean_return: None,
        }
    }
}

/// A key's name, value (when given), range test and what the range is, for the error.
type KeyCheck<'a> = (
    &'static str,
    Option<f64>,
    &'a dyn Fn(f64) -> bool,
    &'static str,
);

impl CriterionConfig {
    /// The first key outside its range, as (key, value, what is expected).
    pub(super) fn problem(&self) -> Option<(&'static str, f64, &'static str)> {
        const POSITIVE: &str = "a positive finite number";
        const SHARE: &str = "a number in (0, 10]";
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let share = |v: f64| v.is_finite() && v > 0.0 && v <= 10.0;
        let episodes = |v: f64| (1.0..=1000.0).contains(&v);
        let on_target = |v: f64| v <= f64::from(self.episodes);
        let checks: [KeyCheck<'_>; 11] = [
            (
                "criterion.episodes",
                Some(f64::from(self.episodes)),
                &episodes,
                "1 to 1000",
            ),
            ("criterion.duration_s", self.duration_s, &positive, POSITIVE),
            (
                "criterion.max_mean_joint_rmse_deg",
                self.max_mean_joint_rmse_deg,
                &positive,
                POSITIVE,
            ),
            (
                "criterion.max_com_rmse_m",
                self.max_com_rmse_m,
                &positive,
                POSITIVE,
            ),
            (
                "criterion.max_speed_error",
                self.max_speed_error,
                &share,
                SHARE,
            ),
            (
                "criterion.min_speed_ratio",
                self.min_speed_ratio,
                &share,
                SHARE,
            ),
            (
                "criterion.min_com_rise_ratio",
                self.min_com_rise_ratio,
                &share,
                SHARE,
            ),
            (
                "criterion.min_jump_rise_ratio",
                Some(self.min_jump_rise_ratio),
                &share,
                SHARE,
            ),
            (
                "criterion.max_metabolic_rate_w_per_kg",
                self.max_metabolic_rate_w_per_kg,
                &positive,
                POSITIVE,
            ),
            (
                "criterion.min_mean_return",
                self.min_mean_return,
                &f64::is_finite,
                "a finite number",
            ),
            (
                "criterion.min_on_target",
                self.min_on_target.map(f64::from),
                &on_target,
                "at most criterion.episodes",
            ),
        ];
        checks.into_iter().find_map(|(key, value, ok, expected)| {
            value.filter(|&v| !ok(v)).map(|v| (key, v, expected))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_keys_are_named() {
        assert_eq!(CriterionConfig::default().problem(), None);
        let negative = CriterionConfig {
            duration_s: Some(-1.0),
            ..CriterionConfig::default()
        };
        assert_eq!(
            negative.problem().map(|p| p.0),
            Some("criterion.duration_s")
        );
        let too_many = CriterionConfig {
            episodes: 5,
            min_on_target: Some(8),
            ..CriterionConfig::default()
        };
        assert_eq!(
            too_many.problem().map(|p| p.0),
            Some("criterion.min_on_target")
        );
    }
}
