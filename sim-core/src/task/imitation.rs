//! The imitation environment: a simulator, a reference motion, an observation layout, rewards
//! and terminations, with reference-state initialisation.

use std::sync::Arc;

use nalgebra::{Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::action::ActionMap;
use super::config::{ScenarioConfig, load_model};
use super::environment::{ActionSpace, Environment, EpisodeStatus, StepResult, Termination};
use super::error::ScenarioError;
use super::observation::{ObservationInput, ObservationLayout};
use super::reference::ReferenceMotion;
use super::reward::{
    REWARD_TERMS, RewardConfig, RewardSpec, RewardTerms, landing_balance, metabolic_power_w,
    motor_work_j, point_reward, pose_reward,
};
use super::termination::TerminationConfig;
use crate::model::{Model, Motion};
use crate::simulator::{Simulator, StepError};
use crate::state::State;

/// The imitation task on one simulator.
#[derive(Debug, Clone)]
pub struct ImitationEnv {
    model: Arc<Model>,
    simulator: Simulator,
    reference: Arc<ReferenceMotion>,
    layout: ObservationLayout,
    reward: RewardConfig,
    reward_spec: RewardSpec,
    termination: TerminationConfig,
    control_interval_s: f64,
    horizon_steps: usize,
    random_phase: bool,
    initial_phase: f64,
    initial_phase_probability: f64,
    end_with_reference: bool,
    initial_activation: f64,
    action_space: ActionSpace,
    actions: ActionMap,
    reward_names: Vec<String>,
    /// Rotational free coordinates compared by the pose term.
    tracked: Vec<usize>,
    effector_bodies: Vec<usize>,
    effectors: Vec<Vector2<f64>>,
    state: State,
    controls: Vec<f64>,
    previous_q: Vec<f64>,
    last_observation: Vec<f64>,
    start_sample: usize,
    steps: usize,
    last_terms: RewardTerms,
    root: usize,
}

/// Prepares the scenario's reference motion for `model`.
pub fn load_reference(
    config: &ScenarioConfig,
    model: &Model,
) -> Result<ReferenceMotion, ScenarioError> {
    let r = &config.reference;
    let options = super::reference::ReferenceOptions {
        control_interval_s: config.episode.control_interval_s,
        period_s: r.period_s,
        start_s: r.start_s,
        clip_s: r.clip_s,
        cyclic: r.cyclic,
        mirror: r.mirror,
        treadmill_speed_m_per_s: r.treadmill_speed_m_per_s,
        vertical_offset_m: r.vertical_offset_m,
        ground_every_sample: r.ground_every_sample,
        end_effectors: r.end_effectors.clone(),
    };
    let error = |message: String| ScenarioError::Reference {
        scenario: config.name.clone(),
        message,
    };
    match super::reference::builtin::builtin_motion(&r.motion) {
        Some(motion) => ReferenceMotion::from_builtin(model, motion, &options),
        None => {
            let table = crate::storage::Table::read(std::path::Path::new(&r.motion))
                .map_err(|e| error(e.to_string()))?;
            ReferenceMotion::from_table(model, &table, &options)
        }
    }
    .map_err(|e| error(e.to_string()))
}

/// Refuses an episode whose control interval is not a positive number of seconds, whose
/// horizon is empty, whose initial phase is outside [0, 1) or whose initial activation is
/// outside [0, 1].
fn check_episode(config: &ScenarioConfig) -> Result<(), ScenarioError> {
    let invalid = |key, value: f64, expected| ScenarioError::Invalid {
        scenario: config.name.clone(),
        key,
        value: value.to_string(),
        expected,
    };
    let episode = &config.episode;
    if !(episode.control_interval_s.is_finite() && episode.control_interval_s > 0.0) {
        return Err(invalid(
            "episode.control_interval_s",
            episode.control_interval_s,
            "a positive interval in seconds",
        ));
    }
    if episode.horizon_steps == 0 {
        return Err(invalid("episode.horizon_steps", 0.0, "at least 1"));
    }
    if !(0.0..1.0).contains(&episode.initial_phase) {
        return Err(invalid(
            "episode.initial_phase",
            episode.initial_phase,
            "a phase in [0, 1)",
        ));
    }
    if !(0.0..=1.0).contains(&episode.initial_phase_probability) {
        return Err(invalid(
            "episode.initial_phase_probability",
            episode.initial_phase_probability,
            "a probability in [0, 1]",
        ));
    }
    if !(0.0..=1.0).contains(&episode.initial_activation) {
        return Err(invalid(
            "episode.initial_activation",
            episode.initial_activation,
            "an activation in [0, 1]",
        ));
    }
    Ok(())
}

impl ImitationEnv {
    /// Builds the environment of `config` (loads the model and prepares the reference).
    pub fn new(config: &ScenarioConfig) -> Result<Self, ScenarioError> {
        let model = Arc::new(load_model(config)?);
        let reference = Arc::new(load_reference(config, &model)?);
        Self::with_parts(config, model, reference)
    }

    /// Builds the environment from a loaded model and reference, shared between the instances
    /// of a batch.
    pub fn with_parts(
        config: &ScenarioConfig,
        model: Arc<Model>,
        reference: Arc<ReferenceMotion>,
    ) -> Result<Self, ScenarioError> {
        check_episode(config)?;
        let episode = &config.episode;
        if episode.end_with_reference && reference.is_cyclic() {
            return Err(ScenarioError::Invalid {
                scenario: config.name.clone(),
                key: "episode.end_with_reference",
                value: format!("true (reference '{}' is cyclic)", reference.name()),
                expected: "false for a cyclic reference: it has no end to stop at",
            });
        }
        let layout = ObservationLayout::new(&model, &config.observation, config.model.height_m)
            .map_err(|source| ScenarioError::Observation {
                scenario: config.name.clone(),
                source,
            })?;
        let (actions, space) = ActionMap::new(&model, episode.initial_activation);
        let tracked = (0..model.dof())
            .filter(|&i| model.free_coordinate(i).motion == Motion::Rotational)
            .collect();
        let effector_bodies: Vec<usize> = config
            .reference
            .end_effectors
            .iter()
            .filter_map(|name| model.body_index(name))
            .collect();
        let mut state = model.default_state();
        state.activation.fill(episode.initial_activation);
        let controls = model.default_controls();
        let simulator = Simulator::new(Arc::clone(&model));
        let mut env = Self {
            root: model.root_body,
            effectors: vec![Vector2::zeros(); effector_bodies.len()],
            effector_bodies,
            last_observation: vec![0.0; layout.len()],
            previous_q: vec![0.0; model.dof()],
            reward_names: REWARD_TERMS.map(String::from).to_vec(),
            action_space: space,
            actions,
            tracked,
            layout,
            reward: config.reward.clone(),
            reward_spec: config.reward.spec(episode.control_interval_s),
            termination: config.termination.clone(),
            control_interval_s: episode.control_interval_s,
            horizon_steps: episode.horizon_steps,
            random_phase: episode.random_phase,
            initial_phase: episode.initial_phase,
            initial_phase_probability: episode.initial_phase_probability,
            end_with_reference: episode.end_with_reference,
            initial_activation: episode.initial_activation,
            state,
            controls,
            start_sample: 0,
            steps: 0,
            last_terms: RewardTerms::default(),
            simulator,
            reference,
            model,
        };
        // An episode at the initial phase checks that the reference pose can be simulated.
        env.start_at(env.phase_sample(env.initial_phase))
            .map_err(|message| ScenarioError::Muscles {
                scenario: config.name.clone(),
                message,
            })?;
        Ok(env)
    }

    /// The model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The reference motion.
    pub fn reference(&self) -> &Arc<ReferenceMotion> {
        &self.reference
    }

    /// The observation layout (names of every index).
    pub fn observation_layout(&self) -> &ObservationLayout {
        &self.layout
    }

    /// The simulation state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The reward terms of the last step.
    pub fn last_reward_terms(&self) -> &RewardTerms {
        &self.last_terms
    }

    /// Control steps since the reset.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The simulator (its integrator and parameters; no external loads).
    pub fn simulator(&self) -> &Simulator {
        &self.simulator
    }

    /// The controls of the last action (PD targets, rad or m, then excitations), in the order
    /// of [`Model::control_names`].
    pub fn controls(&self) -> &[f64] {
        &self.controls
    }

    /// Reference sample index the episode started at.
    pub fn start_sample(&self) -> usize {
        self.start_sample
    }

    /// Current gait phase, in [0, 1).
    pub fn phase(&self) -> f64 {
        self.reference.frame(self.start_sample + self.steps).phase
    }

    /// The action whose PD targets are the reference pose one control step ahead (muscle
    /// excitations 0): replaying it checks that reference, kinematics and reward agree.
    pub fn reference_action(&self, action: &mut [f64]) {
        let frame = self.reference.frame(self.start_sample + self.steps + 1);
        self.actions.pose_action(frame.q, 0.0, action);
    }

    /// Whether the step reached the last sample of a one-off reference that ends the episode
    /// (`episode.end_with_reference`).
    fn reference_ended(&self) -> bool {
        self.end_with_reference && self.start_sample + self.steps + 1 >= self.reference.samples()
    }

    fn phase_sample(&self, phase: f64) -> usize {
        let samples = self.reference.samples();
        ((phase * samples as f64) as usize).min(samples - 1)
    }

    /// Sets the state to the reference at `sample` and evaluates the first observation.
    fn start_at(&mut self, sample: usize) -> Result<(), String> {
        self.start_sample = sample;
        self.steps = 0;
        self.state.time_s = 0.0;
        self.reference
            .pose(sample, &mut self.state.q, &mut self.state.qd);
        self.state.activation.fill(self.initial_activation);
        self.actions
            .holding_controls(&self.state.q, self.initial_activation, &mut self.controls);
        self.simulator
            .equilibrate_muscles(&mut self.state)
            .map_err(|e| e.to_string())?;
        self.previous_q.copy_from_slice(&self.state.q);
        self.evaluate().map(|_| ()).map_err(|e| e.to_string())
    }

    /// Replaces the simulation state (same model), e.g. to examine rewards and terminations of
    /// a constructed state; the step counter and reference phase are kept. Returns the
    /// termination the state triggers, if any, and refreshes the reward terms and observation.
    pub fn set_state(&mut self, state: State) -> Result<Option<Termination>, StepError> {
        let previous = std::mem::replace(&mut self.state, state);
        self.previous_q.copy_from_slice(&self.state.q);
        self.evaluate().inspect_err(|_| self.state = previous)
    }

    /// The last observation written.
    pub fn observation(&self) -> &[f64] {
        &self.last_observation
    }

    /// Evaluates the current state against the reference at the current step: reward terms
    /// (into `last_terms`), observation (into `last_observation`) and termination.
    fn evaluate(&mut self) -> Result<Option<Termination>, StepError> {
        let dt = self.control_interval_s;
        let frame = self.reference.frame(self.start_sample + self.steps);
        let dynamics = self.simulator.evaluate(&self.state, &self.controls)?;
        let model = &self.model;
        let kinematics = &dynamics.kinematics;
        let pelvis = kinematics
            .body_point(model, self.root, Vector3::zeros())
            .position;
        for (p, &b) in self.effectors.iter_mut().zip(&self.effector_bodies) {
            *p = (kinematics.body_point(model, b, Vector3::zeros()).position - pelvis).xy();
        }
        let com = kinematics.center_of_mass(model).position.xy();
        let motor_work_j = motor_work_j(model, dynamics, &self.state.q, &self.previous_q);
        let metabolic_power_w = metabolic_power_w(model, dynamics);
        let muscles = model.muscles().len();
        let excitation = if muscles == 0 {
            0.0
        } else {
            dynamics
                .muscles
                .iter()
                .map(|s| s.excitation * s.excitation)
                .sum::<f64>()
                / muscles as f64
        };
        let (mut contact_x, mut touching) = (0.0, 0usize);
        for sample in &dynamics.contacts {
            if sample.normal_force_n > 0.0 {
                contact_x += sample.point.x;
                touching += 1;
            }
        }
        self.last_terms = RewardTerms {
            pose: pose_reward(
                self.reward.pose_sigma,
                &self.tracked,
                frame.q,
                &self.state.q,
            ),
            end_effector: point_reward(
                self.reward.end_effector_sigma,
                frame.end_effectors,
                &self.effectors,
            ),
            center_of_mass: point_reward(
                self.reward.center_of_mass_sigma,
                std::slice::from_ref(&frame.center_of_mass),
                std::slice::from_ref(&com),
            ),
            motor_work_j,
            metabolic_energy_j: metabolic_power_w * dt,
            excitation,
            landing_balance: landing_balance(
                self.reward.landing_balance_sigma,
                com.x,
                (touching > 0).then(|| contact_x / touching as f64),
            ),
        };
        let termination = self.termination.check(
            pelvis.y,
            &dynamics.limit_forces,
            dynamics.last_accelerations(),
        );
        self.layout.write(
            model,
            &ObservationInput {
                state: &self.state,
                dynamics,
                phase: frame.phase,
            },
            &mut self.last_observation,
        );
        Ok(termination)
    }

    fn apply_action(&mut self, action: &[f64]) {
        self.actions.apply(action, &mut self.controls);
    }
}

impl Environment for ImitationEnv {
    fn observation_size(&self) -> usize {
        self.layout.len()
    }

    fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }

    fn reward_terms(&self) -> &[String] {
        &self.reward_names
    }

    fn reward_spec(&self) -> &RewardSpec {
        &self.reward_spec
    }

    fn horizon_steps(&self) -> usize {
        self.horizon_steps
    }

    fn control_interval_s(&self) -> f64 {
        self.control_interval_s
    }

    fn reset(&mut self, seed: u64, observation: &mut [f64]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let at_initial_phase = !self.random_phase
            || (self.initial_phase_probability > 0.0
                && rng.random_bool(self.initial_phase_probability));
        let sample = if at_initial_phase {
            self.phase_sample(self.initial_phase)
        } else {
            let last = if self.reference.is_cyclic() {
                self.reference.samples()
            } else {
                // A non-cyclic clip never starts on its last sample.
                (self.reference.samples() - 1).max(1)
            };
            rng.random_range(0..last)
        };
        if self.start_at(sample).is_err() {
            // The reference pose was checked at construction; a failure here can only come
            // from a pose of another phase: fall back to the checked one.
            let fallback = self.phase_sample(self.initial_phase);
            let _ = self.start_at(fallback);
        }
        observation.copy_from_slice(&self.last_observation);
    }

    fn step(
        &mut self,
        action: &[f64],
        observation: &mut [f64],
        reward_terms: &mut [f64],
    ) -> StepResult {
        self.apply_action(action);
        self.previous_q.copy_from_slice(&self.state.q);
        let stepped = self
            .simulator
            .step(&mut self.state, &self.controls, self.control_interval_s);
        self.steps += 1;
        let evaluated = stepped.and_then(|()| self.evaluate());
        observation.copy_from_slice(&self.last_observation);
        let status = match evaluated {
            Err(_) => {
                self.last_terms = RewardTerms::default();
                EpisodeStatus::Terminated(Termination::SimulatorFailure)
            }
            Ok(Some(reason)) => EpisodeStatus::Terminated(reason),
            Ok(None) if self.reference_ended() => EpisodeStatus::Terminated(Termination::TaskEnded),
            Ok(None) if self.steps >= self.horizon_steps => EpisodeStatus::Truncated,
            Ok(None) => EpisodeStatus::Running,
        };
        self.last_terms.write(&self.reward, reward_terms);
        let reward = if status.earns_reward() {
            self.reward_spec.total(reward_terms)
        } else {
            0.0
        };
        StepResult { reward, status }
    }
}
