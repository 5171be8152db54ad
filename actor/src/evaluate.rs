//! Deterministic evaluation episodes of a policy and the gait measures of each: what the
//! `Evaluate` call returns, and what `gait eval --checkpoint` computes locally. Needs no
//! libtorch: the policy is the actors' plain-Rust [`PolicyNetwork`].
//!
//! Episodes start at a fixed phase of the reference (no random phase) and run for the requested
//! duration (the scenario's horizon when none is given); actions are the policy's mean
//! (PPO) or its tanh output (DDPG), mapped to each component's bounds by the task's
//! [`ActionSpace::from_normalized`](sim_core::task::ActionSpace::from_normalized). Measures,
//! per episode:
//! - `fell`: terminated by the pelvis height, a limit force, an acceleration bound or a
//!   simulator failure (not by the horizon, nor by a task end such as the kick's ball);
//! - joint-angle RMSE per tracked (rotational) coordinate against the reference, degrees, and
//!   the centre-of-mass RMSE, m, over the steps of the episode;
//! - distance: forward travel of the centre of mass, m;
//! - cost of transport: motor work (torque models) or muscle metabolic energy (muscle models,
//!   without the basal rate) per body weight × distance; 0 when the body did not advance;
//! - mean metabolic rate: muscle metabolic energy per second, W (0 without muscles);
//! - cadence and step length from heel strikes: a foot's total contact force rising above 10 %
//!   of body weight after it fell below 2 % for at least 0.1 s (shorter lifts are chatter),
//!   counted only when the other foot struck last (a stance foot re-landing is no step);
//!   cadence = steps per minute between the first and the last strike, step length =
//!   centre-of-mass travel between them per step; step symmetry = the mean step length led by
//!   one foot over the other's, the shorter over the longer;
//! - speed: centre-of-mass travel per second, and the reference's over the same steps;
//! - flight: steps (strike to strike) holding at least 20 ms with no foot above 2 % of body
//!   weight, the longest such flight, and each flight of at least 0.1 s as a jump with its
//!   peak centre-of-mass rise above the episode's start; the peak rise of the whole episode and
//!   the reference's over every step the episode could have run (an episode that falls before
//!   the reference's peak is still measured against all of its rise);
//! - muscle models: gross metabolic rate (muscles plus the basal 1.51 W/kg of Wang et al. 2012)
//!   per kg; cost of transport per kg and metre, J/(kg·m);
//! - kick: the shot's result (on target, saved within the keeper's reach, wide), the ball's
//!   release speed and the closest distance of its path to the target.
//!
//! Episodes start at phase `initial_phase` of the reference (0 unless asked). With
//! `trajectory`, the first episode is recorded step by step ([`recording`]).

use std::ops::RangeInclusive;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::policy::PolicyNetwork;
use gait_proto::v1::{CoordinateError, EpisodeEvaluation, EvaluateResponse, Trajectory};
use recording::EpisodeRecorder;
use sim_core::model::Motion;
use sim_core::muscle::metabolics::BASAL_W_PER_KG;
use sim_core::task::kick::KickEnv;
use sim_core::task::{
    ActionSpace, Environment, EpisodeStatus, ImitationEnv, ScenarioConfig, ScenarioKind, TaskEnv,
    Termination, episode_seed,
};
use sim_core::{Model, Simulator, State};

pub mod animation;
pub mod recording;
pub mod strike;

use strike::{MIN_SWING_S, StrikeDetector};

/// Shortest time with both feet in the air that counts as a flight phase of a step, s: two
/// control steps, longer than a contact bounce; running's flight lasts about 0.1 s.
const MIN_FLIGHT_S: f64 = 0.02;
/// Rounding allowance of times computed as steps × control interval, s.
const TIME_TOLERANCE_S: f64 = 1e-9;

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    /// The scenario's environment could not be built.
    #[error(transparent)]
    Scenario(#[from] sim_core::task::ScenarioError),
    /// The policy does not fit the environment.
    #[error(
        "the policy reads {policy} values and writes {policy_actions}; the scenario has {env} observations and {env_actions} actions"
    )]
    Mismatch {
        /// Policy observation size.
        policy: usize,
        /// Policy action size.
        policy_actions: usize,
        /// Environment observation size.
        env: usize,
        /// Environment action size.
        env_actions: usize,
    },
    /// The caller asked it to stop (its flag was set) before it ended.
    #[error("the evaluation was cancelled after {steps} steps")]
    Cancelled {
        /// Environment steps it had run.
        steps: u64,
    },
}

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvaluateOptions {
    /// Episodes (each seeded `episode_seed(seed, 0, 0, k)`).
    pub episodes: u32,
    /// Episode length, s (0: the scenario's horizon).
    pub duration_s: f64,
    /// Seed of the episodes (matters where the start is random, e.g. the pendulum).
    pub seed: u64,
    /// Record the first episode step by step ([`recording`]: state, outputs, feet, reward
    /// terms, reference).
    pub trajectory: bool,
    /// Phase of the reference each episode starts at, in [0, 1) (imitation scenarios).
    pub initial_phase: f64,
}

/// Runs deterministic episodes of `policy` on the scenario `config` and measures them.
pub fn evaluate_policy(
    config: &ScenarioConfig,
    policy: &mut PolicyNetwork,
    options: &EvaluateOptions,
) -> Result<EvaluateResponse, EvaluateError> {
    evaluate_policy_until(config, policy, options, &AtomicBool::new(false))
}

/// [`evaluate_policy`], stopping with [`EvaluateError::Cancelled`] at the first step after
/// `cancel` is set (it is read before every environment step).
pub fn evaluate_policy_until(
    config: &ScenarioConfig,
    policy: &mut PolicyNetwork,
    options: &EvaluateOptions,
    cancel: &AtomicBool,
) -> Result<EvaluateResponse, EvaluateError> {
    let env = evaluation_env(config, options)?;
    let (obs, act) = (env.observation_size(), env.action_space().len());
    if policy.observation_size() != obs || policy.action_size() != act {
        return Err(EvaluateError::Mismatch {
            policy: policy.observation_size(),
            policy_actions: policy.action_size(),
            env: obs,
            env_actions: act,
        });
    }
    let dt = env.control_interval_s();
    let limit = if options.duration_s > 0.0 {
        ((options.duration_s / dt).round() as usize).max(1)
    } else {
        usize::MAX
    };
    let mut response = EvaluateResponse {
        policy_version: policy.version(),
        reward_terms: env.reward_terms().to_vec(),
        ..Default::default()
    };
    let mut evaluation = Evaluation::new(env, policy, limit, cancel);
    for k in 0..options.episodes {
        let seed = episode_seed(options.seed, 0, 0, u64::from(k));
        let (result, trajectory) = evaluation.episode(seed, options.trajectory && k == 0)?;
        response.episodes.push(result);
        if trajectory.is_some() {
            response.trajectory = trajectory;
        }
    }
    Ok(response)
}

/// The scenario's environment for evaluation: from phase 0, the horizon set to the requested
/// duration (the pendulum keeps its own).
fn evaluation_env(
    config: &ScenarioConfig,
    options: &EvaluateOptions,
) -> Result<TaskEnv, EvaluateError> {
    let mut config = config.clone();
    config.episode.random_phase = false;
    config.episode.initial_phase = options.initial_phase;
    let requested_steps = (options.duration_s > 0.0).then(|| {
        ((options.duration_s / config.episode.control_interval_s).round() as usize).max(1)
    });
    if let (Some(steps), false) = (requested_steps, config.kind == ScenarioKind::Pendulum) {
        config.episode.horizon_steps = steps;
    }
    Ok(TaskEnv::new(&config)?)
}

/// One environment, the policy and the buffers of its deterministic episodes.
struct Evaluation<'a> {
    env: TaskEnv,
    policy: &'a mut PolicyNetwork,
    space: ActionSpace,
    limit: usize,
    motor_term: Option<usize>,
    metabolic_term: Option<usize>,
    observation: Vec<f64>,
    observation_f32: Vec<f32>,
    normalised: Vec<f32>,
    action: Vec<f64>,
    step_terms: Vec<f64>,
    cancel: &'a AtomicBool,
    /// Steps run over all episodes so far.
    steps: u64,
}

impl<'a> Evaluation<'a> {
    fn new(
        env: TaskEnv,
        policy: &'a mut PolicyNetwork,
        limit: usize,
        cancel: &'a AtomicBool,
    ) -> Self {
        let (obs, act) = (env.observation_size(), env.action_space().len());
        let terms = env.reward_terms();
        Self {
            motor_term: terms.iter().position(|t| t == "motor_work_j"),
            metabolic_term: terms.iter().position(|t| t == "metabolic_energy_j"),
            step_terms: vec![0.0; terms.len()],
            space: env.action_space().clone(),
            observation: vec![0.0; obs],
            observation_f32: vec![0.0; obs],
            normalised: vec![0.0; act],
            action: vec![0.0; act],
            env,
            policy,
            limit,
            cancel,
            steps: 0,
        }
    }

    /// One episode from `seed` with the policy's deterministic action, its measures and, with
    /// `record`, its coordinates; Err when cancelled.
    fn episode(
        &mut self,
        seed: u64,
        record: bool,
    ) -> Result<(EpisodeEvaluation, Option<Trajectory>), EvaluateError> {
        let env = &mut self.env;
        let dt = env.control_interval_s();
        env.reset(seed, &mut self.observation);
        let mut gait = body(env).map(|(model, _, _)| GaitMeasures::new(model));
        let mut trajectory = record.then(|| EpisodeRecorder::new(env));
        if let (Some(gait), Some((_, state, _))) = (gait.as_mut(), body(env)) {
            gait.observe(state, None, 0.0);
        }
        if let Some(recorder) = trajectory.as_mut() {
            recorder.record(env, 0.0, None);
        }
        let mut result = EpisodeEvaluation::default();
        let mut term_returns = vec![0.0; self.step_terms.len()];
        let mut steps = 0usize;
        let mut end = "truncated".to_string();
        let mut fell = false;
        while steps < self.limit {
            if self.cancel.load(Ordering::Relaxed) {
                return Err(EvaluateError::Cancelled {
                    steps: self.steps + steps as u64,
                });
            }
            for (f, &o) in self.observation_f32.iter_mut().zip(&self.observation) {
                *f = o as f32;
            }
            self.policy
                .forward(&self.observation_f32, 1, &mut self.normalised);
            self.space
                .from_normalized(&self.normalised, &mut self.action);
            let step = env.step(&self.action, &mut self.observation, &mut self.step_terms);
            steps += 1;
            result.total_return += step.reward;
            for (sum, v) in term_returns.iter_mut().zip(&self.step_terms) {
                *sum += v;
            }
            let time = steps as f64 * dt;
            if let (Some(gait), Some((_, state, reference))) = (gait.as_mut(), body(env)) {
                gait.observe(state, reference, time);
            }
            if let Some(recorder) = trajectory.as_mut() {
                recorder.record(env, time, Some(&self.step_terms));
            }
            match step.status {
                EpisodeStatus::Running => {}
                EpisodeStatus::Truncated => break,
                EpisodeStatus::Terminated(reason) => {
                    end = reason.name().to_string();
                    fell = reason != Termination::TaskEnded;
                    break;
                }
            }
        }
        self.steps += steps as u64;
        result.length = steps as u32;
        result.duration_s = steps as f64 * dt;
        result.fell = fell;
        result.end = end;
        result.term_returns = term_returns.clone();
        if let (Some(gait), TaskEnv::Imitation(imitation)) = (gait.as_mut(), &*env) {
            gait.observe_reference_peak(imitation, steps + 1..=self.limit);
        }
        if let (Some(gait), Some((model, _, _))) = (gait, body(env)) {
            let energy_term = if model.muscles().is_empty() {
                self.motor_term
            } else {
                self.metabolic_term
            };
            let energy = Energy {
                transport_j: energy_term.map(|i| term_returns[i]).unwrap_or(0.0),
                metabolic_j: self.metabolic_term.map(|i| term_returns[i]).unwrap_or(0.0),
            };
            gait.finish(energy, result.duration_s, &mut result);
        }
        if let TaskEnv::Kick(kick) = env {
            write_kick(kick, &mut result);
        }
        Ok((result, trajectory.map(EpisodeRecorder::finish)))
    }
}

/// The model, state and current reference frame of an environment with a body.
fn body(env: &TaskEnv) -> Option<(&Arc<Model>, &State, Option<ReferencePose>)> {
    match env {
        TaskEnv::Imitation(env) => {
            let frame = env.reference().frame(env.start_sample() + env.steps());
            let pose = ReferencePose {
                q: frame.q.to_vec(),
                center_of_mass: (frame.center_of_mass.x, frame.center_of_mass.y),
            };
            Some((env.model(), env.state(), Some(pose)))
        }
        TaskEnv::Kick(env) => Some((env.model(), env.state(), None)),
        TaskEnv::Pendulum(_) => None,
    }
}

/// The reference at one step.
struct ReferencePose {
    q: Vec<f64>,
    center_of_mass: (f64, f64),
}

/// Accumulators of one episode's gait measures.
struct GaitMeasures {
    model: Arc<Model>,
    simulator: Simulator,
    controls: Vec<f64>,
    /// (name, state index) of the tracked coordinates.
    tracked: Vec<(String, usize)>,
    squared_errors: Vec<f64>,
    com_squared_error: f64,
    compared: usize,
    feet: Feet,
    weight_n: f64,
    /// Centre of mass at the start, m.
    start: Option<(f64, f64)>,
    last_x: f64,
    peak_y: f64,
    /// (time, centre-of-mass x, foot) of each strike.
    strikes: Vec<(f64, f64, usize)>,
    steps_with_flight: u32,
    flight: Flight,
    /// (time, centre of mass) of the reference at the first and the latest compared step.
    reference_first: Option<(f64, (f64, f64))>,
    reference_last: (f64, (f64, f64)),
    reference_peak_y: f64,
}

/// Each foot's contact pairs and whether it is on the ground.
struct Feet {
    /// Contact pairs of each foot (grouped by contact force).
    pairs: Vec<Vec<usize>>,
    /// Each foot's contact state.
    feet: Vec<StrikeDetector>,
}

/// The current flight phase (no foot on the ground) and the jumps so far.
#[derive(Default)]
struct Flight {
    /// (start time, s) of the flight under way.
    since: Option<f64>,
    /// Highest centre of mass of the flight under way, m.
    peak_y: f64,
    /// Whether the step under way held a flight of at least [`MIN_FLIGHT_S`].
    in_step: bool,
    longest_s: f64,
    /// Peak rise above the start of each flight of at least [`MIN_SWING_S`], m.
    jump_rises_m: Vec<f64>,
}

impl Feet {
    fn new(model: &Model) -> Self {
        let pairs: Vec<Vec<usize>> = model.feet().into_iter().map(|f| f.contact_pairs).collect();
        Self {
            feet: vec![StrikeDetector::new(0.0, 1.0); pairs.len()],
            pairs,
        }
    }

    /// Updates the contacts from the pairs' normal forces; returns the feet that struck the
    /// ground (after a swing of at least [`MIN_SWING_S`]) at `time_s`.
    fn update(&mut self, forces_n: &[f64], weight_n: f64, time_s: f64, first: bool) -> Vec<usize> {
        let mut struck = Vec::new();
        for (f, pairs) in self.pairs.iter().enumerate() {
            let force: f64 = pairs.iter().map(|&j| forces_n[j].max(0.0)).sum();
            if first {
                self.feet[f] = StrikeDetector::new(force, weight_n);
            } else if self.feet[f].update(force, weight_n, time_s) {
                struck.push(f);
            }
        }
        struck
    }

    fn airborne(&self) -> bool {
        !self.pairs.is_empty() && self.feet.iter().all(|f| !f.on_ground())
    }
}

impl Flight {
    /// Follows the flight phase at `time_s` with the centre of mass at height `y`, m, above
    /// the episode's start height `start_y`.
    fn observe(&mut self, airborne: bool, time_s: f64, y: f64, start_y: f64) {
        match (airborne, self.since) {
            (true, None) => {
                self.since = Some(time_s);
                self.peak_y = y;
            }
            (true, Some(since)) => {
                self.peak_y = self.peak_y.max(y);
                if time_s - since >= MIN_FLIGHT_S - TIME_TOLERANCE_S {
                    self.in_step = true;
                }
            }
            (false, Some(since)) => {
                let length = time_s - since;
                self.longest_s = self.longest_s.max(length);
                if length >= MIN_SWING_S - TIME_TOLERANCE_S {
                    self.jump_rises_m.push(self.peak_y - start_y);
                }
                self.since = None;
            }
            (false, None) => {}
        }
    }
}

impl GaitMeasures {
    fn new(model: &Arc<Model>) -> Self {
        let tracked: Vec<(String, usize)> = (0..model.dof())
            .filter(|&i| model.free_coordinate(i).motion == Motion::Rotational)
            .map(|i| (model.free_coordinate(i).name.clone(), i))
            .collect();
        Self {
            model: Arc::clone(model),
            simulator: Simulator::new(Arc::clone(model)),
            controls: model.default_controls(),
            squared_errors: vec![0.0; tracked.len()],
            tracked,
            com_squared_error: 0.0,
            compared: 0,
            feet: Feet::new(model),
            weight_n: model.total_mass_kg() * model.gravity().norm(),
            start: None,
            last_x: 0.0,
            peak_y: f64::NEG_INFINITY,
            strikes: Vec::new(),
            steps_with_flight: 0,
            flight: Flight::default(),
            reference_first: None,
            reference_last: (0.0, (0.0, 0.0)),
            reference_peak_y: f64::NEG_INFINITY,
        }
    }

    /// Measures one state (`reference`: the reference at the same step; none for the initial
    /// state, which only sets the starting point and contacts).
    fn observe(&mut self, state: &State, reference: Option<ReferencePose>, time_s: f64) {
        let Ok(dynamics) = self.simulator.evaluate(state, &self.controls) else {
            return;
        };
        let com = dynamics.kinematics.center_of_mass(&self.model).position;
        let first = self.start.is_none();
        let (_, start_y) = *self.start.get_or_insert((com.x, com.y));
        self.last_x = com.x;
        self.peak_y = self.peak_y.max(com.y);
        let forces: Vec<f64> = dynamics.contacts.iter().map(|c| c.normal_force_n).collect();
        for foot in self.feet.update(&forces, self.weight_n, time_s, first) {
            // A step is a strike of the other foot: the same foot landing again (a jittery
            // stance lifting and re-landing it) is chatter, not a step.
            if self
                .strikes
                .last()
                .is_some_and(|&(_, _, last)| last == foot)
            {
                continue;
            }
            if !self.strikes.is_empty() && self.flight.in_step {
                self.steps_with_flight += 1;
            }
            self.flight.in_step = false;
            self.strikes.push((time_s, com.x, foot));
        }
        self.flight
            .observe(self.feet.airborne(), time_s, com.y, start_y);
        if let Some(reference) = reference {
            for ((_, i), sum) in self.tracked.iter().zip(&mut self.squared_errors) {
                let e = state.q[*i] - reference.q[*i];
                *sum += e * e;
            }
            let (x, y) = reference.center_of_mass;
            self.com_squared_error += (com.x - x).powi(2) + (com.y - y).powi(2);
            self.compared += 1;
            self.reference_first.get_or_insert((time_s, (x, y)));
            self.reference_last = (time_s, (x, y));
            self.reference_peak_y = self.reference_peak_y.max(y);
        }
    }

    /// The reference's highest centre of mass over the steps the episode did not live
    /// through, so that a body that fell before the reference's peak is judged against the
    /// whole rise, not the part of it that came before the fall.
    fn observe_reference_peak(&mut self, env: &ImitationEnv, steps: RangeInclusive<usize>) {
        for step in steps {
            let y = env
                .reference()
                .frame(env.start_sample() + step)
                .center_of_mass
                .y;
            self.reference_peak_y = self.reference_peak_y.max(y);
        }
    }

    fn finish(self, energy: Energy, duration_s: f64, out: &mut EpisodeEvaluation) {
        if self.compared > 0 {
            let n = self.compared as f64;
            out.joint_rmse = self
                .tracked
                .iter()
                .zip(&self.squared_errors)
                .map(|((name, _), sum)| CoordinateError {
                    coordinate: name.clone(),
                    rmse_deg: (sum / n).sqrt().to_degrees(),
                })
                .collect();
            out.center_of_mass_rmse_m = (self.com_squared_error / n).sqrt();
        }
        let (start_x, start_y) = self.start.unwrap_or((self.last_x, 0.0));
        let distance = self.last_x - start_x;
        out.distance_m = distance;
        out.speed_m_per_s = if duration_s > 0.0 {
            distance / duration_s
        } else {
            0.0
        };
        if let Some((t0, (x0, y0))) = self.reference_first {
            let (t1, (x1, _)) = self.reference_last;
            if t1 > t0 {
                out.reference_speed_m_per_s = (x1 - x0) / (t1 - t0);
            }
            out.reference_peak_com_rise_m = self.reference_peak_y - y0;
        }
        out.peak_com_rise_m = self.peak_y - start_y;
        out.longest_flight_s = self.flight.longest_s;
        out.steps = self.strikes.len().saturating_sub(1) as u32;
        out.steps_with_flight = self.steps_with_flight;
        energy.write(&self.model, distance, duration_s, out);
        self.write_steps(distance, duration_s, out);
        out.jump_rises_m = self.flight.jump_rises_m;
    }

    /// Cadence, step length and symmetry from the strikes.
    fn write_steps(&self, distance: f64, duration_s: f64, out: &mut EpisodeEvaluation) {
        match self.strikes.as_slice() {
            [] => {}
            [_] => {
                out.cadence_steps_per_min = if duration_s > 0.0 {
                    60.0 / duration_s
                } else {
                    0.0
                };
                out.step_length_m = distance.max(0.0);
            }
            [(t0, x0, _), .., (t1, x1, _)] => {
                let steps = (self.strikes.len() - 1) as f64;
                if t1 > t0 {
                    out.cadence_steps_per_min = 60.0 * steps / (t1 - t0);
                }
                out.step_length_m = (x1 - x0) / steps;
            }
        }
        let mut by_foot = vec![(0.0, 0usize); self.feet.pairs.len()];
        for pair in self.strikes.windows(2) {
            let (_, x0, _) = pair[0];
            let (_, x1, foot) = pair[1];
            by_foot[foot].0 += x1 - x0;
            by_foot[foot].1 += 1;
        }
        let means: Vec<f64> = by_foot
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(sum, n)| sum / *n as f64)
            .collect();
        if means.len() == 2 && means.len() == by_foot.len() {
            let (short, long) = (means[0].min(means[1]), means[0].max(means[1]));
            if long > 0.0 {
                out.step_symmetry = short / long;
            }
        }
    }
}

/// The energy an episode spent, J: motor work (torque models) or muscle metabolic energy
/// (muscle models, basal excluded) for the cost of transport, and the muscles' metabolic
/// energy alone.
struct Energy {
    transport_j: f64,
    metabolic_j: f64,
}

impl Energy {
    /// Cost of transport (per weight × distance, and per kg and metre), mean and gross
    /// metabolic rate.
    fn write(&self, model: &Model, distance: f64, duration_s: f64, out: &mut EpisodeEvaluation) {
        let mass = model.total_mass_kg();
        let weight = mass * model.gravity().norm();
        if distance > 1e-3 && weight > 0.0 {
            out.cost_of_transport = self.transport_j / (weight * distance);
            out.cost_of_transport_j_per_kg_m = self.transport_j / (mass * distance);
        }
        if duration_s > 0.0 {
            out.mean_metabolic_rate_w = self.metabolic_j / duration_s;
            if !model.muscles().is_empty() && mass > 0.0 {
                out.gross_metabolic_rate_w_per_kg =
                    out.mean_metabolic_rate_w / mass + BASAL_W_PER_KG;
            }
        }
    }
}

/// The shot's result, release speed and closest distance to the target of a kick episode.
fn write_kick(env: &KickEnv, out: &mut EpisodeEvaluation) {
    let Some(outcome) = env.outcome() else {
        return;
    };
    let config = env.config();
    out.ball_speed_m_per_s = outcome.path.start.velocity_m_per_s.norm();
    out.ball_target_distance_m = outcome.closest_distance_m;
    let in_goal = outcome.goal_plane_height_m.is_some_and(|h| {
        h - config.ball_radius_m >= 0.0 && h + config.ball_radius_m <= config.goal_height_m
    });
    out.kick_result = if outcome.on_target {
        "on_target"
    } else if in_goal {
        "saved"
    } else {
        "wide"
    }
    .to_string();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steps the flight tracker through (airborne, height) samples 10 ms apart.
    fn fly(samples: &[(bool, f64)]) -> Flight {
        let mut flight = Flight::default();
        for (k, &(airborne, y)) in samples.iter().enumerate() {
            flight.observe(airborne, k as f64 * 0.01, y, 1.0);
        }
        flight
    }

    #[test]
    fn flights_of_a_tenth_of_a_second_are_jumps_and_bounces_are_not() {
        // A 10 ms bounce, then 150 ms in the air peaking 0.3 m above the start.
        let mut samples = vec![(false, 1.0), (true, 1.0), (false, 1.0)];
        samples
            .extend((0..15).map(|k| (true, 1.0 + 0.3 * (1.0 - ((k as f64 - 7.0) / 7.0).powi(2)))));
        samples.push((false, 1.0));
        let flight = fly(&samples);
        assert_eq!(flight.jump_rises_m.len(), 1);
        assert!((flight.jump_rises_m[0] - 0.3).abs() < 1e-9);
        assert!((flight.longest_s - 0.15).abs() < 1e-9);
        assert!(flight.in_step, "the flight marks the step under way");
        // Running's short flights make a step's flight phase but no jump.
        let running = fly(&[
            (false, 1.0),
            (true, 1.02),
            (true, 1.03),
            (true, 1.02),
            (false, 1.0),
        ]);
        assert!(running.in_step && running.jump_rises_m.is_empty());
        let walking = fly(&[(false, 1.0), (true, 1.0), (false, 1.0)]);
        assert!(!walking.in_step);
    }
}
