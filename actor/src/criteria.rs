//! A scenario's criterion ([`CriterionConfig`], `[criterion]` of its file) applied to the
//! measures of deterministic evaluation episodes ([`crate::evaluate`]): each check with its
//! measured value, goal and PASS/FAIL, the verdict, and the score by which the learner keeps its
//! best checkpoint.
//!
//! Every check is judged on the worst episode (the shortest walk, the largest error), so PASS
//! means every episode passed. The score is the mean over the checks of each one's progress
//! towards its goal, in [0, 1] (1 when met; the time without falling counts as its share of
//! the goal), every other check's progress weighted by that share, since what an episode
//! measures holds only for the time it lived (a body that falls at once has barely left the
//! reference's first pose); ties (every check met) are broken by the mean return.

use gait_proto::v1::{EpisodeEvaluation, EvaluateResponse};
use serde::{Deserialize, Serialize};
use sim_core::task::{CriterionConfig, ScenarioConfig, ScenarioKind};

/// Which way a check's goal bounds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bound {
    /// The measured value must be at least the goal.
    AtLeast,
    /// The measured value must be at most the goal.
    AtMost,
}

/// One check of a criterion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What is checked, with its unit, e.g. `mean joint RMSE (°)`.
    pub name: String,
    /// The worst episode's value.
    pub measured: f64,
    /// The goal.
    pub goal: f64,
    /// Which way the goal bounds it.
    pub bound: Bound,
    /// Whether it is met.
    pub pass: bool,
}

impl Check {
    fn new(name: &str, measured: f64, bound: Bound, goal: f64) -> Self {
        let pass = match bound {
            Bound::AtLeast => measured >= goal,
            Bound::AtMost => measured <= goal,
        };
        Self {
            name: name.to_string(),
            measured,
            goal,
            bound,
            pass,
        }
    }

    /// Progress towards the goal in [0, 1]: 1 when met, else the ratio of the measured value
    /// to the goal (or its inverse), 0 when it has the wrong sign.
    pub fn progress(&self) -> f64 {
        if self.pass {
            return 1.0;
        }
        let ratio = match self.bound {
            Bound::AtLeast if self.goal < 0.0 => self.goal / self.measured,
            Bound::AtLeast => self.measured / self.goal,
            Bound::AtMost => self.goal / self.measured,
        };
        if ratio.is_finite() {
            ratio.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// The checks of one evaluation and what they add up to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Each check.
    pub checks: Vec<Check>,
    /// Whether every check is met.
    pub pass: bool,
    /// Mean progress of the checks, in [0, 1].
    pub score: f64,
    /// Mean episode return (the tie-break).
    pub mean_return: f64,
}

impl Verdict {
    /// Whether this verdict ranks above `other`: a higher score, or the same score and a higher
    /// mean return.
    pub fn is_better_than(&self, other: &Verdict) -> bool {
        const SAME: f64 = 1e-9;
        if (self.score - other.score).abs() > SAME {
            return self.score > other.score;
        }
        self.mean_return > other.mean_return
    }

    /// The check named `name`, if the criterion has it.
    pub fn check(&self, name: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.name == name)
    }
}

/// Name of a run's best checkpoint's directory in `checkpoints/` (kept by the learner).
pub const BEST_DIR: &str = "best";
/// The learner's judgement of the best checkpoint, in `best/`.
pub const EVALUATION_FILE: &str = "evaluation.json";

/// What `best/evaluation.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestEvaluation {
    /// Policy version of the checkpoint.
    pub version: u64,
    /// Environment steps when it was written.
    pub env_steps: u64,
    /// Training wall time when it was written, s.
    pub wall_time_s: f64,
    /// Its verdict.
    pub verdict: Verdict,
}

/// Names of the checks, as they appear in [`Check::name`].
pub mod names {
    /// Time the shortest episode lasted without falling, s.
    pub const TIME: &str = "time without falling (s)";
    /// Mean over the tracked coordinates of the joint-angle RMSE, degrees.
    pub const JOINT_RMSE: &str = "mean joint RMSE (°)";
    /// Centre-of-mass RMSE, m.
    pub const COM_RMSE: &str = "COM RMSE (m)";
    /// |speed / reference speed − 1|.
    pub const SPEED_ERROR: &str = "speed error vs reference";
    /// Speed / reference speed.
    pub const SPEED_RATIO: &str = "speed / reference";
    /// Share of the steps with a flight phase.
    pub const FLIGHT: &str = "steps with flight";
    /// Peak centre-of-mass rise / the reference's.
    pub const COM_RISE: &str = "COM rise / reference";
    /// Jumps that rise at least the required share of the reference's rise.
    pub const JUMPS: &str = "jumps";
    /// Gross metabolic rate, W/kg.
    pub const METABOLIC: &str = "gross metabolic rate (W/kg)";
    /// Shots on target.
    pub const ON_TARGET: &str = "shots on target";
    /// Mean episode return.
    pub const RETURN: &str = "mean return";
}

/// The evaluation's episode length for `scenario`: its criterion's duration, else its
/// horizon, s.
pub fn evaluation_duration_s(scenario: &ScenarioConfig) -> f64 {
    scenario
        .criterion
        .duration_s
        .unwrap_or(scenario.episode.horizon_steps as f64 * scenario.episode.control_interval_s)
}

/// Judges `response` (episodes of `evaluation_duration_s(scenario)`) by the scenario's
/// criterion.
pub fn judge(scenario: &ScenarioConfig, response: &EvaluateResponse) -> Verdict {
    let c = &scenario.criterion;
    let episodes = &response.episodes;
    let mut checks = Vec::new();
    if scenario.kind == ScenarioKind::Imitation && !episodes.is_empty() {
        let required = evaluation_duration_s(scenario);
        let dt = scenario.episode.control_interval_s;
        let survived = worst(episodes, f64::INFINITY, f64::min, |e| {
            if e.fell { e.duration_s } else { required }
        });
        checks.push(Check::new(
            names::TIME,
            survived,
            Bound::AtLeast,
            required - 0.5 * dt,
        ));
    }
    checks.extend(measure_checks(c, episodes));
    if let Some(goal) = c.min_on_target {
        let hits = episodes
            .iter()
            .filter(|e| e.kick_result == "on_target")
            .count();
        checks.push(Check::new(
            names::ON_TARGET,
            hits as f64,
            Bound::AtLeast,
            f64::from(goal),
        ));
    }
    let mean_return = if episodes.is_empty() {
        0.0
    } else {
        episodes.iter().map(|e| e.total_return).sum::<f64>() / episodes.len() as f64
    };
    if let Some(goal) = c.min_mean_return {
        checks.push(Check::new(names::RETURN, mean_return, Bound::AtLeast, goal));
    }
    let lived = checks
        .iter()
        .find(|c| c.name == names::TIME)
        .map_or(1.0, Check::progress);
    let score = if checks.is_empty() {
        0.0
    } else {
        let progress = checks.iter().map(|c| {
            if c.name == names::TIME {
                c.progress()
            } else {
                lived * c.progress()
            }
        });
        progress.sum::<f64>() / checks.len() as f64
    };
    Verdict {
        pass: !episodes.is_empty() && checks.iter().all(|c| c.pass),
        checks,
        score,
        mean_return,
    }
}

/// The checks on the episodes' gait measures that the criterion `c` asks for.
fn measure_checks(c: &CriterionConfig, episodes: &[EpisodeEvaluation]) -> Vec<Check> {
    let at_most = |name: &str, goal: Option<f64>, value: &dyn Fn(&EpisodeEvaluation) -> f64| {
        goal.map(|goal| {
            let measured = worst(episodes, f64::NEG_INFINITY, f64::max, value);
            Check::new(name, measured, Bound::AtMost, goal)
        })
    };
    let at_least = |name: &str, goal: Option<f64>, value: &dyn Fn(&EpisodeEvaluation) -> f64| {
        goal.map(|goal| {
            let measured = worst(episodes, f64::INFINITY, f64::min, value);
            Check::new(name, measured, Bound::AtLeast, goal)
        })
    };
    [
        at_most(names::JOINT_RMSE, c.max_mean_joint_rmse_deg, &|e| {
            mean_joint_rmse_deg(e, &c.ignore_coordinates)
        }),
        at_most(names::COM_RMSE, c.max_com_rmse_m, &|e| {
            e.center_of_mass_rmse_m
        }),
        at_most(names::SPEED_ERROR, c.max_speed_error, &|e| {
            (speed_ratio(e) - 1.0).abs()
        }),
        at_least(names::SPEED_RATIO, c.min_speed_ratio, &speed_ratio),
        at_least(names::FLIGHT, c.flight_every_stride.then_some(1.0), &|e| {
            if e.steps < 2 {
                0.0
            } else {
                f64::from(e.steps_with_flight) / f64::from(e.steps)
            }
        }),
        at_least(names::COM_RISE, c.min_com_rise_ratio, &|e| {
            ratio(e.peak_com_rise_m, e.reference_peak_com_rise_m)
        }),
        at_least(names::JUMPS, c.min_jumps.map(f64::from), &|e| {
            let needed = c.min_jump_rise_ratio * e.reference_peak_com_rise_m;
            e.jump_rises_m.iter().filter(|&&r| r >= needed).count() as f64
        }),
        at_most(names::METABOLIC, c.max_metabolic_rate_w_per_kg, &|e| {
            e.gross_metabolic_rate_w_per_kg
        }),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// Mean of the joint-angle RMSE over the tracked coordinates not in `ignore`, degrees.
pub fn mean_joint_rmse_deg(episode: &EpisodeEvaluation, ignore: &[String]) -> f64 {
    let kept: Vec<f64> = episode
        .joint_rmse
        .iter()
        .filter(|c| !ignore.contains(&c.coordinate))
        .map(|c| c.rmse_deg)
        .collect();
    if kept.is_empty() {
        0.0
    } else {
        kept.iter().sum::<f64>() / kept.len() as f64
    }
}

fn speed_ratio(e: &EpisodeEvaluation) -> f64 {
    ratio(e.speed_m_per_s, e.reference_speed_m_per_s)
}

/// `a / b`, 0 when `b` is 0.
fn ratio(a: f64, b: f64) -> f64 {
    if b.abs() > 1e-9 { a / b } else { 0.0 }
}

/// The worst value of `value` over the episodes, folded with `pick` from `start`.
fn worst(
    episodes: &[EpisodeEvaluation],
    start: f64,
    pick: fn(f64, f64) -> f64,
    value: impl Fn(&EpisodeEvaluation) -> f64,
) -> f64 {
    episodes.iter().map(value).fold(start, pick)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_proto::v1::CoordinateError;

    fn walk(duration_s: f64, fell: bool, rmse: &[(&str, f64)]) -> EpisodeEvaluation {
        EpisodeEvaluation {
            duration_s,
            fell,
            joint_rmse: rmse
                .iter()
                .map(|(name, deg)| CoordinateError {
                    coordinate: name.to_string(),
                    rmse_deg: *deg,
                })
                .collect(),
            center_of_mass_rmse_m: 0.05,
            total_return: 100.0,
            ..Default::default()
        }
    }

    fn response(episodes: Vec<EpisodeEvaluation>) -> EvaluateResponse {
        EvaluateResponse {
            episodes,
            ..Default::default()
        }
    }

    #[test]
    fn a_walk_passes_only_when_it_lasts_and_tracks() {
        let scenario = sim_core::task::load_scenario("walk_torque").unwrap();
        let good = judge(
            &scenario,
            &response(vec![walk(30.0, false, &[("hip", 4.0), ("knee", 5.0)])]),
        );
        assert!(good.pass, "{good:?}");
        assert_eq!(good.score, 1.0);
        let fell = judge(
            &scenario,
            &response(vec![walk(7.5, true, &[("hip", 4.0), ("knee", 5.0)])]),
        );
        assert!(!fell.pass);
        assert_eq!(fell.check(names::TIME).unwrap().measured, 7.5);
        // Time counts as its share of 30 s, and so do the other two checks, met in the 7.5 s.
        assert!((fell.score - 0.25).abs() < 1e-3, "{fell:?}");
        // A body that falls at once, near the reference's first pose, tracks it closer for that
        // moment than one that walks 2.8 s at 21°: it still ranks below it (the unweighted
        // mean would give 0.49 against 0.44).
        let fell_at_once = judge(
            &scenario,
            &response(vec![walk(0.09, true, &[("hip", 11.0), ("knee", 11.0)])]),
        );
        let stumbled = judge(
            &scenario,
            &response(vec![walk(2.8, true, &[("hip", 21.0), ("knee", 21.0)])]),
        );
        assert!(stumbled.is_better_than(&fell_at_once), "{fell_at_once:?}");
        let sloppy = judge(
            &scenario,
            &response(vec![walk(30.0, false, &[("hip", 8.0), ("knee", 12.0)])]),
        );
        assert!(!sloppy.pass);
        assert_eq!(sloppy.check(names::JOINT_RMSE).unwrap().measured, 10.0);
        assert!(good.is_better_than(&sloppy) && sloppy.is_better_than(&fell));
    }

    #[test]
    fn the_worst_episode_decides_and_ignored_joints_are_left_out() {
        let scenario = sim_core::task::load_scenario("transtibial_torque").unwrap();
        let verdict = judge(
            &scenario,
            &response(vec![
                walk(
                    30.0,
                    false,
                    &[("hip_flexion_r", 4.0), ("ankle_angle_r", 30.0)],
                ),
                walk(
                    30.0,
                    false,
                    &[("hip_flexion_r", 6.0), ("ankle_angle_r", 30.0)],
                ),
            ]),
        );
        assert!(verdict.pass, "{verdict:?}");
        assert_eq!(verdict.check(names::JOINT_RMSE).unwrap().measured, 6.0);
    }

    #[test]
    fn kicks_count_shots_on_target_and_the_pendulum_its_return() {
        let kick = sim_core::task::load_scenario("kick").unwrap();
        let shot = |result: &str| EpisodeEvaluation {
            kick_result: result.to_string(),
            ..Default::default()
        };
        let mut shots: Vec<_> = (0..7).map(|_| shot("on_target")).collect();
        shots.extend([shot("saved"), shot("wide"), shot("")]);
        let verdict = judge(&kick, &response(shots.clone()));
        assert!(!verdict.pass);
        assert_eq!(verdict.check(names::ON_TARGET).unwrap().measured, 7.0);
        shots[7] = shot("on_target");
        assert!(judge(&kick, &response(shots)).pass);

        let pendulum = sim_core::task::load_scenario("pendulum").unwrap();
        let episode = |total_return| EpisodeEvaluation {
            total_return,
            ..Default::default()
        };
        let solved = judge(&pendulum, &response(vec![episode(-150.0), episode(-190.0)]));
        assert!(solved.pass && solved.check(names::TIME).is_none());
        let random = judge(&pendulum, &response(vec![episode(-1200.0)]));
        assert!(!random.pass);
        assert!((random.score - 200.0 / 1200.0).abs() < 1e-9);
    }

    #[test]
    fn running_needs_flight_in_every_step_and_the_reference_speed() {
        let scenario = sim_core::task::load_scenario("run_torque").unwrap();
        let run = |steps_with_flight, speed| EpisodeEvaluation {
            duration_s: 20.0,
            steps: 40,
            steps_with_flight,
            speed_m_per_s: speed,
            reference_speed_m_per_s: 3.0,
            ..walk(20.0, false, &[("hip", 5.0)])
        };
        assert!(judge(&scenario, &response(vec![run(40, 2.9)])).pass);
        let walking = judge(&scenario, &response(vec![run(30, 2.9)]));
        assert!(!walking.pass && !walking.check(names::FLIGHT).unwrap().pass);
        let slow = judge(&scenario, &response(vec![run(40, 2.5)]));
        assert!(!slow.check(names::SPEED_ERROR).unwrap().pass);
    }
}
