//! The kicking task's settings (`[kick]` of a scenario): goal geometry, ball, stance and
//! weights, with the defaults and their sources ([`super`]'s module docs).

use std::collections::BTreeMap;

use serde::Deserialize;

use super::ball::BallContact;

/// The kicking task's geometry, ball, stance and weights (`[kick]`); every key has a default.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KickConfig {
    /// Penalty mark to goal line, m (default 11, Law 1).
    pub goal_distance_m: f64,
    /// Goal height to the crossbar's underside, m (default 2.44, Law 1).
    pub goal_height_m: f64,
    /// The keeper's reach at the goal plane as a height interval [low, high], m (default
    /// [0, 1.627], the lower two thirds; see the module docs).
    pub keeper_reach_m: [f64; 2],
    /// Target height at the goal plane, m (default: the middle between the reach and the
    /// crossbar).
    pub target_height_m: Option<f64>,
    /// Ball radius, m (default 0.11, Law 2).
    pub ball_radius_m: f64,
    /// Ball mass, kg (default 0.43, Law 2).
    pub ball_mass_kg: f64,
    /// Horizontal distance from the foremost stance sphere's centre at reset to the ball centre,
    /// m (default 0.2: the ball lies just ahead of the stance foot, where the kicking foot
    /// rises from the bottom of its swing; in the plane the stance foot is beside it).
    pub ball_ahead_m: f64,
    /// Half-width of the uniform random shift of the ball along x at reset, m (default 0.02).
    pub ball_position_noise_m: f64,
    /// Initial values of coordinates, rad or m; coordinates not listed start at 0, speeds at 0,
    /// and `pelvis_ty` is set so that the stance foot touches the ground (default: standing on a
    /// slightly bent left leg, its foot flat and the centre of mass a few millimetres ahead of
    /// its ankle; the right knee bent 0.6 rad and the ankle 0.4 rad up, its toe 4 cm off the
    /// ground: pelvis_tilt −0.03, hip_flexion_l 0.05, knee_angle_l −0.1, ankle_angle_l 0.1,
    /// knee_angle_r −0.6, ankle_angle_r 0.4).
    pub initial_pose: BTreeMap<String, f64>,
    /// Half-width of the uniform random perturbation of every rotational coordinate at reset,
    /// rad (default 0.02).
    pub pose_noise_rad: f64,
    /// Contact spheres of the foot held to the ground (default `l_heel`, `l_toe`).
    pub stance_spheres: Vec<String>,
    /// Contact spheres that touch the ball (default `r_heel`, `r_toe`).
    pub kicking_spheres: Vec<String>,
    /// Stiffness of each stance-sphere hold, N/m (default 2·10⁵).
    pub hold_stiffness_n_per_m: f64,
    /// Damping of each stance-sphere hold, N·s/m (default 2·10³).
    pub hold_damping_n_s_per_m: f64,
    /// Ball–ground contact (default: the model's parameters for the stance foot's ground).
    pub ball_ground: Option<BallContact>,
    /// Ball–foot contact (default E 2·10⁶, c 0.1 s/m, μ_s = μ_d 0.5, μ_v 0, v_t 0.1 m/s).
    pub ball_foot: BallContact,
    /// Longest integration piece while the ball is within reach of the foot, s (default 1e-4).
    pub contact_step_s: f64,
    /// Time the ball must be free of the foot after a touch to count as released, s (default
    /// 0.01).
    pub release_time_s: f64,
    /// Distance d₀ of the task term 1/(1 + d/d₀), m (default 1).
    pub distance_scale_m: f64,
    /// Weight of the task term (default 1).
    pub task_weight: f64,
    /// Weight of the on-target indicator (default 0: reported only).
    pub on_target_weight: f64,
    /// Weight of the approach term, per m the kicking foot closes on the ball before its first
    /// touch (default 1; decision, "Episode and reward" in [`super`]).
    pub approach_weight: f64,
    /// Penalty of an episode ended by a `[termination]` check before the release (default 1:
    /// the task term's largest value; decision, "Episode and reward" in [`super`]).
    pub fall_penalty: f64,
}

impl Default for KickConfig {
    fn default() -> Self {
        let goal_height_m = 2.44;
        Self {
            goal_distance_m: 11.0,
            goal_height_m,
            keeper_reach_m: [0.0, goal_height_m * 2.0 / 3.0],
            target_height_m: None,
            ball_radius_m: 0.11,
            ball_mass_kg: 0.43,
            ball_ahead_m: 0.2,
            ball_position_noise_m: 0.02,
            initial_pose: [
                ("pelvis_tilt", -0.03),
                ("hip_flexion_l", 0.05),
                ("knee_angle_l", -0.1),
                ("ankle_angle_l", 0.1),
                ("knee_angle_r", -0.6),
                ("ankle_angle_r", 0.4),
            ]
            .into_iter()
            .map(|(name, value)| (name.to_string(), value))
            .collect(),
            pose_noise_rad: 0.02,
            stance_spheres: vec!["l_heel".into(), "l_toe".into()],
            kicking_spheres: vec!["r_heel".into(), "r_toe".into()],
            hold_stiffness_n_per_m: 2.0e5,
            hold_damping_n_s_per_m: 2.0e3,
            ball_ground: None,
            ball_foot: BallContact {
                stiffness: 2.0e6,
                dissipation_s_per_m: 0.1,
                static_friction: 0.5,
                dynamic_friction: 0.5,
                viscous_friction_s_per_m: 0.0,
                transition_velocity_m_per_s: 0.1,
            },
            contact_step_s: 1e-4,
            release_time_s: 0.01,
            distance_scale_m: 1.0,
            task_weight: 1.0,
            on_target_weight: 0.0,
            approach_weight: 1.0,
            fall_penalty: 1.0,
        }
    }
}

impl KickConfig {
    /// The target height, m: the configured one or the middle between reach and crossbar.
    pub fn target_height(&self) -> f64 {
        self.target_height_m
            .unwrap_or(0.5 * (self.keeper_reach_m[1] + self.goal_height_m))
    }

    /// Whether a ball centre crossing the goal plane at `height_m` is inside the goal and
    /// outside the keeper's reach, the whole ball counted.
    pub fn on_target(&self, height_m: f64) -> bool {
        let r = self.ball_radius_m;
        let [low, high] = self.keeper_reach_m;
        let in_goal = height_m - r >= 0.0 && height_m + r <= self.goal_height_m;
        in_goal && (height_m - r >= high || height_m + r <= low)
    }

    /// The task term 1/(1 + d/d₀) for a shortest distance `distance_m`.
    pub fn task_reward(&self, distance_m: f64) -> f64 {
        1.0 / (1.0 + distance_m / self.distance_scale_m)
    }

    /// The first unusable value, as (key, value, what is expected).
    pub(super) fn problem(&self) -> Option<(&'static str, f64, &'static str)> {
        const POSITIVE: &str = "a positive finite number";
        const NON_NEGATIVE: &str = "a finite number ≥ 0";
        let [low, high] = self.keeper_reach_m;
        let target = self.target_height();
        let checks = [
            ("kick.goal_distance_m", self.goal_distance_m, POSITIVE),
            ("kick.ball_radius_m", self.ball_radius_m, POSITIVE),
            ("kick.ball_mass_kg", self.ball_mass_kg, POSITIVE),
            ("kick.contact_step_s", self.contact_step_s, POSITIVE),
            ("kick.distance_scale_m", self.distance_scale_m, POSITIVE),
            (
                "kick.ball_position_noise_m",
                self.ball_position_noise_m,
                NON_NEGATIVE,
            ),
            ("kick.pose_noise_rad", self.pose_noise_rad, NON_NEGATIVE),
            (
                "kick.hold_stiffness_n_per_m",
                self.hold_stiffness_n_per_m,
                NON_NEGATIVE,
            ),
            (
                "kick.hold_damping_n_s_per_m",
                self.hold_damping_n_s_per_m,
                NON_NEGATIVE,
            ),
            ("kick.release_time_s", self.release_time_s, NON_NEGATIVE),
            ("kick.approach_weight", self.approach_weight, NON_NEGATIVE),
            ("kick.fall_penalty", self.fall_penalty, NON_NEGATIVE),
        ];
        let sign = checks.into_iter().find(|&(_, value, expected)| {
            let bound_ok = if expected == POSITIVE {
                value > 0.0
            } else {
                value >= 0.0
            };
            !(value.is_finite() && bound_ok)
        });
        sign.or_else(|| {
            [
                (
                    "kick.goal_height_m",
                    self.goal_height_m,
                    self.goal_height_m > 2.0 * self.ball_radius_m,
                    "more than the ball's diameter",
                ),
                (
                    "kick.keeper_reach_m",
                    high,
                    low.is_finite() && high.is_finite() && low <= high,
                    "[low, high] with low ≤ high",
                ),
                (
                    "kick.target_height_m",
                    target,
                    target.is_finite(),
                    "a finite height",
                ),
                (
                    "kick.ball_ahead_m",
                    self.ball_ahead_m,
                    self.ball_ahead_m.is_finite(),
                    "a finite distance",
                ),
            ]
            .into_iter()
            .find(|&(_, _, ok, _)| !ok)
            .map(|(key, value, _, expected)| (key, value, expected))
        })
    }
}
