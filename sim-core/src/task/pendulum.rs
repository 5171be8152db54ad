//! Gymnasium's `Pendulum-v1`, reproduced step for step, for checking the learning algorithms
//! against known results (a tuned PPO or DDPG reaches a mean return of about −150 to −200;
//! random actions score about −1200).
//!
//! Dynamics and constants from Gymnasium 1.x `gymnasium/envs/classic_control/pendulum.py`:
//! θ̇ ← clip(θ̇ + (3g/(2l)·sin θ + 3/(m l²)·u)·dt, ±8), θ ← θ + θ̇·dt, with g 10 m/s², m 1 kg,
//! l 1 m, dt 0.05 s, u ∈ [−2, 2] N·m; cost = θ_n² + 0.1·θ̇² + 0.001·u² with θ_n = θ wrapped to
//! [−π, π); observation (cos θ, sin θ, θ̇); start θ ~ U(−π, π), θ̇ ~ U(−1, 1); 200 steps (the
//! `TimeLimit` of its registration). Checked against Gymnasium by `tests/tests/pendulum.rs`.

use std::f64::consts::PI;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::environment::{ActionSpace, Environment, EpisodeStatus, StepResult};
use super::reward::{RewardSpec, TermSpec};

/// Gravity, m/s² (Gymnasium's default `g=10.0`).
pub const GRAVITY_M_PER_S2: f64 = 10.0;
/// Pendulum mass, kg.
pub const MASS_KG: f64 = 1.0;
/// Pendulum length, m.
pub const LENGTH_M: f64 = 1.0;
/// Time step, s.
pub const DT_S: f64 = 0.05;
/// Torque bound, N·m.
pub const MAX_TORQUE_N_M: f64 = 2.0;
/// Speed bound, rad/s.
pub const MAX_SPEED_RAD_PER_S: f64 = 8.0;
/// Episode length of the registered environment, steps.
pub const HORIZON_STEPS: u32 = 200;
/// Weight of θ̇² in the cost, s²/rad².
pub const SPEED_COST: f64 = 0.1;
/// Weight of u² in the cost, 1/(N·m)².
pub const TORQUE_COST: f64 = 0.001;

/// The pendulum swing-up task.
#[derive(Debug, Clone)]
pub struct Pendulum {
    /// Angle from upright, rad.
    pub angle_rad: f64,
    /// Angular speed, rad/s.
    pub speed_rad_per_s: f64,
    steps: u32,
    action_space: ActionSpace,
    reward_terms: Vec<String>,
    reward_spec: RewardSpec,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl Pendulum {
    /// A pendulum hanging at rest (call [`Environment::reset`] to start an episode).
    pub fn new() -> Self {
        Self {
            angle_rad: PI,
            speed_rad_per_s: 0.0,
            steps: 0,
            action_space: ActionSpace {
                low: vec![-MAX_TORQUE_N_M],
                high: vec![MAX_TORQUE_N_M],
                names: vec!["torque".into()],
                rest: vec![0.0],
            },
            reward_terms: vec!["angle".into(), "speed".into(), "torque".into()],
            // Each cost term at its worst: |θ_n| ≤ π, |θ̇| ≤ 8 rad/s, |u| ≤ 2 N·m.
            reward_spec: RewardSpec {
                terms: vec![
                    TermSpec::new(1.0, -PI * PI, 0.0),
                    TermSpec::new(1.0, -SPEED_COST * MAX_SPEED_RAD_PER_S.powi(2), 0.0),
                    TermSpec::new(1.0, -TORQUE_COST * MAX_TORQUE_N_M.powi(2), 0.0),
                ],
            },
        }
    }

    fn observe(&self, observation: &mut [f64]) {
        observation[0] = self.angle_rad.cos();
        observation[1] = self.angle_rad.sin();
        observation[2] = self.speed_rad_per_s;
    }
}

/// θ wrapped to [−π, π), as Gymnasium's `angle_normalize`.
pub fn wrap_angle(theta: f64) -> f64 {
    (theta + PI).rem_euclid(2.0 * PI) - PI
}

impl Environment for Pendulum {
    fn observation_size(&self) -> usize {
        3
    }

    fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }

    fn reward_terms(&self) -> &[String] {
        &self.reward_terms
    }

    fn reward_spec(&self) -> &RewardSpec {
        &self.reward_spec
    }

    fn horizon_steps(&self) -> usize {
        HORIZON_STEPS as usize
    }

    fn control_interval_s(&self) -> f64 {
        DT_S
    }

    fn reset(&mut self, seed: u64, observation: &mut [f64]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.angle_rad = rng.random_range(-PI..PI);
        self.speed_rad_per_s = rng.random_range(-1.0..1.0);
        self.steps = 0;
        self.observe(observation);
    }

    fn step(
        &mut self,
        action: &[f64],
        observation: &mut [f64],
        reward_terms: &mut [f64],
    ) -> StepResult {
        let u = if action[0].is_finite() {
            action[0].clamp(-MAX_TORQUE_N_M, MAX_TORQUE_N_M)
        } else {
            0.0
        };
        let theta = self.angle_rad;
        let theta_dot = self.speed_rad_per_s;
        reward_terms[0] = -wrap_angle(theta).powi(2);
        reward_terms[1] = -SPEED_COST * theta_dot * theta_dot;
        reward_terms[2] = -TORQUE_COST * u * u;
        let acceleration = 3.0 * GRAVITY_M_PER_S2 / (2.0 * LENGTH_M) * theta.sin()
            + 3.0 / (MASS_KG * LENGTH_M * LENGTH_M) * u;
        let new_speed =
            (theta_dot + acceleration * DT_S).clamp(-MAX_SPEED_RAD_PER_S, MAX_SPEED_RAD_PER_S);
        self.angle_rad = theta + new_speed * DT_S;
        self.speed_rad_per_s = new_speed;
        self.steps += 1;
        self.observe(observation);
        StepResult {
            reward: self.reward_spec.total(reward_terms),
            status: if self.steps >= HORIZON_STEPS {
                EpisodeStatus::Truncated
            } else {
                EpisodeStatus::Running
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upright_and_still_costs_nothing() {
        let mut env = Pendulum::new();
        env.angle_rad = 0.0;
        env.speed_rad_per_s = 0.0;
        let (mut obs, mut terms) = ([0.0; 3], [0.0; 3]);
        let result = env.step(&[0.0], &mut obs, &mut terms);
        assert_eq!(result.reward, 0.0);
        assert_eq!(obs, [1.0, 0.0, 0.0]);
    }

    #[test]
    fn episodes_are_truncated_at_the_horizon_and_seeded() {
        let mut env = Pendulum::new();
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        env.reset(7, &mut a);
        env.reset(7, &mut b);
        assert_eq!(a, b);
        let mut terms = [0.0; 3];
        for k in 1..=HORIZON_STEPS {
            let status = env.step(&[1.0], &mut a, &mut terms).status;
            assert_eq!(status.is_done(), k == HORIZON_STEPS);
        }
    }

    #[test]
    fn wrap_matches_gymnasium() {
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-PI) + PI).abs() < 1e-12);
    }
}
