//! The penalty-kick environment: episodes of a shooter and a ball on one simulator, judged
//! when the ball is released ("Episode and reward" and "Observation" in [`super`]).

use std::sync::Arc;

use nalgebra::{Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::ball::{BallState, BallisticPath, SphereContact};
use super::config::KickConfig;
use super::coupling::{Coupling, Problem, Shooter};
use crate::kinematics::Kinematics;
use crate::model::{Model, Motion};
use crate::simulator::{Simulator, StepError};
use crate::state::State;
use crate::task::action::ActionMap;
use crate::task::environment::{ActionSpace, Environment, EpisodeStatus, StepResult, Termination};
use crate::task::episode::EpisodeConfig;
use crate::task::error::ScenarioError;
use crate::task::observation::{
    ObservationConfig, ObservationGroup, ObservationInput, ObservationLayout,
};
use crate::task::reward::{RewardConfig, RewardSpec, TermSpec, metabolic_power_w, motor_work_j};
use crate::task::termination::TerminationConfig;

/// The root's vertical translation, set at reset so that the stance foot touches the ground.
pub const HEIGHT_COORDINATE: &str = "pelvis_ty";

/// Names of the reward terms, in the order written by [`KickEnv`]'s `step`.
pub const KICK_REWARD_TERMS: [&str; 6] = [
    "task",
    "on_target",
    "motor_work_j",
    "metabolic_energy_j",
    "approach_m",
    "fell",
];

/// Largest approach a step may report, m: the foot would need 100 m/s to close 1 m in 10 ms.
pub const MAX_APPROACH_M: f64 = 1.0;

/// Names of the values appended to the configured observation groups.
pub const BALL_OBSERVATIONS: [&str; 6] = [
    "ball/position_from_pelvis/x",
    "ball/position_from_pelvis/y",
    "ball/velocity/x",
    "ball/velocity/y",
    "target/from_ball/x",
    "target/from_ball/y",
];

/// What a kick environment is built from: the sections of its scenario.
#[derive(Debug, Clone, Copy)]
pub struct KickScenario<'a> {
    /// Scenario name (for errors).
    pub name: &'a str,
    /// The task's settings.
    pub kick: &'a KickConfig,
    /// Episode timing and initialisation.
    pub episode: &'a EpisodeConfig,
    /// Observation layout (without the gait phase).
    pub observation: &'a ObservationConfig,
    /// Body height that normalises contact moments, m.
    pub height_m: f64,
    /// Effort weights.
    pub reward: &'a RewardConfig,
    /// Termination bounds.
    pub termination: &'a TerminationConfig,
}

/// How a shot went, computed once when the ball is released.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KickOutcome {
    /// The predicted path from the release state.
    pub path: BallisticPath,
    /// Shortest distance between the path and the target, m.
    pub closest_distance_m: f64,
    /// Height of the ball centre where the path crosses the goal plane, if it gets there before
    /// coming down to the ground, m.
    pub goal_plane_height_m: Option<f64>,
    /// Whether it goes in above the keeper's reach.
    pub on_target: bool,
}

/// The value of every reward term at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KickTerms {
    /// Task term 1/(1 + d/d₀) at the release step, else 0.
    pub task: f64,
    /// 1 at the release step of a shot on target, else 0.
    pub on_target: f64,
    /// Motor work of the step Σ|τ·Δθ|, J.
    pub motor_work_j: f64,
    /// Metabolic energy of the step, J.
    pub metabolic_energy_j: f64,
    /// How much the gap between the kicking foot and the ball closed in the step, until the
    /// first touch (then 0), m, within ±[`MAX_APPROACH_M`].
    pub approach_m: f64,
    /// 1 at a step ended by a `[termination]` check before the release, else 0.
    pub fell: f64,
}

/// The penalty-kick environment on one simulator.
#[derive(Debug, Clone)]
pub struct KickEnv {
    model: Arc<Model>,
    simulator: Simulator,
    kinematics: Kinematics,
    config: KickConfig,
    layout: ObservationLayout,
    observation_names: Vec<String>,
    reward_spec: RewardSpec,
    termination: TerminationConfig,
    control_interval_s: f64,
    horizon_steps: usize,
    initial_activation: f64,
    action_space: ActionSpace,
    actions: ActionMap,
    reward_names: Vec<String>,
    coupling: Coupling,
    height_coordinate: usize,
    /// The unperturbed initial coordinates (pelvis height not yet set).
    base_q: Vec<f64>,
    root: usize,
    // Episode state.
    state: State,
    controls: Vec<f64>,
    previous_q: Vec<f64>,
    target: Vector2<f64>,
    goal_x: f64,
    outcome: Option<KickOutcome>,
    /// Gap between the kicking foot and the ball after the last step, m.
    kicking_gap_m: f64,
    steps: usize,
    last_terms: KickTerms,
    last_observation: Vec<f64>,
}

impl KickEnv {
    /// Builds the environment of `scenario` on a loaded model, shared between the instances of
    /// a batch.
    pub fn with_model(
        scenario: &KickScenario<'_>,
        model: Arc<Model>,
    ) -> Result<Self, ScenarioError> {
        let invalid = |(key, value, expected): Problem| ScenarioError::Invalid {
            scenario: scenario.name.to_string(),
            key,
            value,
            expected,
        };
        let kick = scenario.kick.clone();
        if let Some((key, value, expected)) = kick.problem() {
            return Err(invalid((key, value.to_string(), expected)));
        }
        check_episode(scenario.episode).map_err(invalid)?;
        let layout = ObservationLayout::new(&model, scenario.observation, scenario.height_m)
            .map_err(|source| ScenarioError::Observation {
                scenario: scenario.name.to_string(),
                source,
            })?;
        if layout.groups().contains(&ObservationGroup::Phase) {
            return Err(invalid((
                "observation.groups",
                "phase".into(),
                "preset = \"custom\" with groups without the phase (the kick has no reference)",
            )));
        }
        let coupling = Coupling::new(&model, &kick).map_err(invalid)?;
        let (height_coordinate, base_q) = initial_pose(&model, &kick).map_err(invalid)?;
        let (actions, action_space) = ActionMap::new(&model, scenario.episode.initial_activation);
        let observation_names = layout
            .names()
            .iter()
            .cloned()
            .chain(BALL_OBSERVATIONS.map(String::from))
            .collect::<Vec<_>>();
        let episode = scenario.episode;
        let mut env = Self {
            simulator: Simulator::new(Arc::clone(&model)),
            kinematics: Kinematics::new(&model),
            last_observation: vec![0.0; observation_names.len()],
            observation_names,
            layout,
            reward_spec: reward_spec(&kick, scenario.reward, episode.control_interval_s),
            termination: scenario.termination.clone(),
            control_interval_s: episode.control_interval_s,
            horizon_steps: episode.horizon_steps,
            initial_activation: episode.initial_activation,
            action_space,
            actions,
            reward_names: KICK_REWARD_TERMS.map(String::from).to_vec(),
            coupling,
            height_coordinate,
            base_q,
            root: model.root_body,
            state: model.default_state(),
            controls: model.default_controls(),
            previous_q: vec![0.0; model.dof()],
            target: Vector2::zeros(),
            goal_x: 0.0,
            outcome: None,
            kicking_gap_m: 0.0,
            steps: 0,
            last_terms: KickTerms::default(),
            config: kick,
            model,
        };
        env.state.q.copy_from_slice(&env.base_q);
        env.start(0.0).map_err(|message| ScenarioError::Muscles {
            scenario: scenario.name.to_string(),
            message,
        })?;
        Ok(env)
    }

    /// The model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The simulator (its external loads are the stance holds and the ball's reactions).
    pub fn simulator(&self) -> &Simulator {
        &self.simulator
    }

    /// The controls of the last action (PD targets, rad or m, then excitations), in the order
    /// of [`Model::control_names`].
    pub fn controls(&self) -> &[f64] {
        &self.controls
    }

    /// The task's settings.
    pub fn config(&self) -> &KickConfig {
        &self.config
    }

    /// The shooter's state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The ball's state.
    pub fn ball(&self) -> &BallState {
        self.coupling.ball()
    }

    /// Target point in ground (on the goal plane), m.
    pub fn target_m(&self) -> Vector2<f64> {
        self.target
    }

    /// x of the goal plane in ground, m.
    pub fn goal_line_x_m(&self) -> f64 {
        self.goal_x
    }

    /// The shot's outcome, once the ball has been released.
    pub fn outcome(&self) -> Option<&KickOutcome> {
        self.outcome.as_ref()
    }

    /// Per kicking sphere, its contact with the ball at the start of the last integration piece.
    pub fn ball_foot_contacts(&self) -> &[Option<SphereContact>] {
        self.coupling.contacts()
    }

    /// Gap between the nearest kicking sphere's surface and the ball's after the last step or
    /// reset, m.
    pub fn kicking_gap_m(&self) -> f64 {
        self.kicking_gap_m
    }

    /// The reward terms of the last step.
    pub fn last_reward_terms(&self) -> &KickTerms {
        &self.last_terms
    }

    /// Control steps since the reset.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The name of every observation index.
    pub fn observation_names(&self) -> &[String] {
        &self.observation_names
    }

    /// The last observation written.
    pub fn observation(&self) -> &[f64] {
        &self.last_observation
    }

    /// Largest distance of a stance sphere's centre from where it is held, m.
    pub fn stance_drift_m(&mut self) -> f64 {
        self.kinematics
            .update(&self.model, &self.state.q, &self.state.qd);
        self.coupling.stance_drift_m(&self.kinematics, &self.model)
    }

    /// The action whose PD targets are the coordinates `q` (state order; muscle excitations 0):
    /// e.g. holding the initial pose, or a scripted swing.
    pub fn pose_action(&self, q: &[f64], action: &mut [f64]) {
        self.actions.pose_action(q, 0.0, action);
    }

    /// Places the ball (e.g. to drop it, or against the foot); the episode's touch and release
    /// bookkeeping starts over.
    pub fn set_ball(&mut self, ball: BallState) {
        self.coupling.place_ball(ball);
        self.outcome = None;
    }

    /// Computes the ball's contacts at the current state, sets the reactions on the kicking
    /// spheres' bodies as external loads on the simulator (after the stance holds, one per
    /// kicking sphere in the order of `kicking_spheres`, zero without contact), and returns
    /// the total contact force on the ball (ground and foot), N. One coupling of the explicit
    /// splitting (module docs); [`Self::ball_foot_contacts`] then holds the foot contacts.
    pub fn couple(&mut self) -> Vector2<f64> {
        self.kinematics
            .update(&self.model, &self.state.q, &self.state.qd);
        self.coupling
            .couple(&self.kinematics, &self.model, &mut self.simulator)
    }

    /// Advances shooter and ball over one control interval.
    fn advance(&mut self) -> Result<(), StepError> {
        let mut shooter = Shooter {
            model: &self.model,
            kinematics: &mut self.kinematics,
            simulator: &mut self.simulator,
            state: &mut self.state,
            controls: &self.controls,
        };
        self.coupling.advance(&mut shooter, self.control_interval_s)
    }

    /// Starts an episode from the coordinates in the state (pelvis height adjusted, speeds 0):
    /// holds the stance spheres where they are, places the ball `ball_shift_m` beyond its
    /// nominal place, evaluates.
    fn start(&mut self, ball_shift_m: f64) -> Result<(), String> {
        self.steps = 0;
        self.state.time_s = 0.0;
        self.state.qd.fill(0.0);
        // Lower the pelvis until the lowest stance sphere touches the ground (the height
        // coordinate is a translation, so one correction is exact; the loop guards curved
        // joints).
        for _ in 0..3 {
            self.kinematics
                .update(&self.model, &self.state.q, &self.state.qd);
            let clearance = self
                .coupling
                .stance_clearance_m(&self.kinematics, &self.model);
            if clearance.abs() < 1e-12 {
                break;
            }
            self.state.q[self.height_coordinate] -= clearance;
        }
        self.kinematics
            .update(&self.model, &self.state.q, &self.state.qd);
        let front = self.coupling.hold_stance(&self.kinematics, &self.model);
        let ball_x = front + self.config.ball_ahead_m + ball_shift_m;
        let ground_height = self.coupling.plane_point().y;
        let rest_height = self.config.ball_radius_m - self.ball_rest_depth_m();
        self.set_ball(BallState {
            position_m: Vector2::new(ball_x, ground_height + rest_height),
            velocity_m_per_s: Vector2::zeros(),
        });
        self.goal_x = ball_x + self.config.goal_distance_m;
        self.target = Vector2::new(self.goal_x, ground_height + self.config.target_height());
        self.state.activation.fill(self.initial_activation);
        self.actions
            .holding_controls(&self.state.q, self.initial_activation, &mut self.controls);
        self.simulator
            .equilibrate_muscles(&mut self.state)
            .map_err(|e| e.to_string())?;
        self.previous_q.copy_from_slice(&self.state.q);
        self.couple();
        self.evaluate(true).map(|_| ()).map_err(|e| e.to_string())
    }

    /// Effort and approach terms, observation and termination checks at the current state;
    /// `touched_before`: whether the foot had touched the ball before this step (the approach
    /// then counts no more).
    fn evaluate(&mut self, touched_before: bool) -> Result<Option<Termination>, StepError> {
        let dt = self.control_interval_s;
        let dynamics = self.simulator.evaluate(&self.state, &self.controls)?;
        let model = &self.model;
        let motor_work_j = motor_work_j(model, dynamics, &self.state.q, &self.previous_q);
        let metabolic_power_w = metabolic_power_w(model, dynamics);
        let gap_m = self.coupling.kicking_gap_m(&dynamics.kinematics, model);
        let approach_m = if touched_before {
            0.0
        } else {
            (self.kicking_gap_m - gap_m).clamp(-MAX_APPROACH_M, MAX_APPROACH_M)
        };
        self.kicking_gap_m = gap_m;
        self.last_terms = KickTerms {
            task: 0.0,
            on_target: 0.0,
            motor_work_j,
            metabolic_energy_j: metabolic_power_w * dt,
            approach_m,
            fell: 0.0,
        };
        let pelvis = dynamics
            .kinematics
            .body_point(model, self.root, Vector3::zeros())
            .position;
        let termination = self.termination.check(
            pelvis.y,
            &dynamics.limit_forces,
            dynamics.last_accelerations(),
        );
        let n = self.layout.len();
        self.layout.write(
            model,
            &ObservationInput {
                state: &self.state,
                dynamics,
                phase: 0.0,
            },
            &mut self.last_observation[..n],
        );
        let ball = self.coupling.ball();
        let to_target = self.target - ball.position_m;
        self.last_observation[n..].copy_from_slice(&[
            ball.position_m.x - pelvis.x,
            ball.position_m.y - pelvis.y,
            ball.velocity_m_per_s.x,
            ball.velocity_m_per_s.y,
            to_target.x,
            to_target.y,
        ]);
        Ok(termination)
    }

    /// Penetration of the ball resting on the ground, where the Hertz force
    /// (4/3)·k·d·√(R·k·d) carries its weight: d = (m·|g| / ((4/3)·k^(3/2)·√R))^(2/3), m.
    pub fn ball_rest_depth_m(&self) -> f64 {
        self.coupling.ball_rest_depth_m()
    }

    /// Predicts the shot from the ball's current state (heights are measured from the ground
    /// plane, horizontal in these models, as is the ball's placement at reset).
    fn judge(&self) -> KickOutcome {
        let plane_height = self.coupling.plane_point().y;
        let ground = plane_height + self.config.ball_radius_m;
        let path = BallisticPath::new(
            *self.coupling.ball(),
            self.coupling.gravity(),
            self.goal_x,
            ground,
        );
        let (closest_distance_m, _) = path.closest_approach(self.target);
        let goal_plane_height_m = path.reaches_goal_plane.then(|| path.end().y - plane_height);
        KickOutcome {
            path,
            closest_distance_m,
            goal_plane_height_m,
            on_target: goal_plane_height_m.is_some_and(|h| self.config.on_target(h)),
        }
    }

    fn apply_action(&mut self, action: &[f64]) {
        self.actions.apply(action, &mut self.controls);
    }
}

/// The kick's reward in the order of [`KICK_REWARD_TERMS`]: the task term and the on-target
/// indicator in [0, 1], the two energies per step of `control_interval_s` seconds, the
/// approach in ±[`MAX_APPROACH_M`] and the fall indicator; weights of `[kick]` and the effort
/// weights of `[reward]` ("Episode and reward" in [`super`]).
fn reward_spec(kick: &KickConfig, reward: &RewardConfig, control_interval_s: f64) -> RewardSpec {
    RewardSpec {
        terms: vec![
            TermSpec::unit(kick.task_weight),
            TermSpec::unit(kick.on_target_weight),
            TermSpec::effort(-reward.motor_work_weight, control_interval_s),
            TermSpec::effort(-reward.metabolic_weight, control_interval_s),
            TermSpec::new(kick.approach_weight, -MAX_APPROACH_M, MAX_APPROACH_M),
            TermSpec::unit(-kick.fall_penalty),
        ],
    }
}

/// Checks the episode settings the kick uses.
fn check_episode(episode: &EpisodeConfig) -> Result<(), Problem> {
    if !(episode.control_interval_s.is_finite() && episode.control_interval_s > 0.0) {
        return Err((
            "episode.control_interval_s",
            episode.control_interval_s.to_string(),
            "a positive interval in seconds",
        ));
    }
    if episode.horizon_steps == 0 {
        return Err(("episode.horizon_steps", "0".into(), "at least 1"));
    }
    if !(0.0..=1.0).contains(&episode.initial_activation) {
        return Err((
            "episode.initial_activation",
            episode.initial_activation.to_string(),
            "an activation in [0, 1]",
        ));
    }
    Ok(())
}

/// The state index of [`HEIGHT_COORDINATE`] and the initial coordinates of `kick` (state order;
/// coordinates not listed at 0).
fn initial_pose(model: &Model, kick: &KickConfig) -> Result<(usize, Vec<f64>), Problem> {
    let height_coordinate = model.state_index(HEIGHT_COORDINATE).ok_or((
        "model.source",
        HEIGHT_COORDINATE.to_string(),
        "a model with a free pelvis_ty",
    ))?;
    let mut base_q = vec![0.0; model.dof()];
    for (name, &value) in &kick.initial_pose {
        let i = model.state_index(name).ok_or_else(|| {
            (
                "kick.initial_pose",
                name.clone(),
                "free coordinates of the model",
            )
        })?;
        base_q[i] = value;
    }
    Ok((height_coordinate, base_q))
}

impl Environment for KickEnv {
    fn observation_size(&self) -> usize {
        self.observation_names.len()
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
        self.state.q.copy_from_slice(&self.base_q);
        let noise = self.config.pose_noise_rad;
        for (i, value) in self.state.q.iter_mut().enumerate() {
            if noise > 0.0 && self.model.free_coordinate(i).motion == Motion::Rotational {
                *value += rng.random_range(-noise..=noise);
            }
        }
        let spread = self.config.ball_position_noise_m;
        let shift = if spread > 0.0 {
            rng.random_range(-spread..=spread)
        } else {
            0.0
        };
        if self.start(shift).is_err() {
            // The unperturbed pose was checked at construction.
            self.state.q.copy_from_slice(&self.base_q);
            let _ = self.start(0.0);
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
        let touched_before = self.coupling.touched();
        let advanced = self.advance();
        self.steps += 1;
        let evaluated = advanced.and_then(|()| self.evaluate(touched_before));
        let released = self.outcome.is_none() && self.coupling.released(self.config.release_time_s);
        let status = match evaluated {
            Err(_) => {
                self.last_terms = KickTerms::default();
                EpisodeStatus::Terminated(Termination::SimulatorFailure)
            }
            Ok(_) if released => {
                let outcome = self.judge();
                self.last_terms.task = self.config.task_reward(outcome.closest_distance_m);
                self.last_terms.on_target = if outcome.on_target { 1.0 } else { 0.0 };
                self.outcome = Some(outcome);
                EpisodeStatus::Terminated(Termination::TaskEnded)
            }
            Ok(Some(reason)) => {
                self.last_terms.fell = 1.0;
                EpisodeStatus::Terminated(reason)
            }
            Ok(None) if self.steps >= self.horizon_steps => EpisodeStatus::Truncated,
            Ok(None) => EpisodeStatus::Running,
        };
        observation.copy_from_slice(&self.last_observation);
        let t = &self.last_terms;
        reward_terms[..KICK_REWARD_TERMS.len()].copy_from_slice(&[
            t.task,
            t.on_target,
            t.motor_work_j,
            t.metabolic_energy_j,
            t.approach_m,
            t.fell,
        ]);
        let reward = if status.earns_reward() {
            self.reward_spec
                .total(&reward_terms[..KICK_REWARD_TERMS.len()])
        } else {
            0.0
        };
        StepResult { reward, status }
    }
}
