//! The seed's penalty kick (appendix A of the study): the shooter stands with one foot fixed to
//! the ground and must strike a ball so that it flies into the goal but outside the
//! goalkeeper's reach. The reward is a linear combination of a task term, inversely related to
//! the shortest distance between the ball's path and a target, and the shooter's effort.
//!
//! # Planar reduction
//! The models are sagittal (x forward, y up), so the goal mouth's width collapses: seen from the
//! side, the goal is the vertical interval [0, H] of the plane x = x_spot + D, and the keeper's
//! reach is a height interval inside it (decision). Defaults (IFAB Laws of the Game):
//! - D = 11 m, the penalty mark's distance from the goal line (Law 1; Law 14 places the ball on
//!   the mark); the mark is where the ball lies at reset. H = 2.44 m to the crossbar (Law 1).
//! - Keeper's reach [0, 2H/3] = [0, 1.627] m: in Bar-Eli & Azar's analysis of 286 professional
//!   penalty kicks (Soccer & Society 10(2), 2009, 183–191) no shot into the upper third of the
//!   goal was saved, so the lower two thirds stand for what a keeper reaches.
//! - Target: the middle of the goal above the reach, (1.627 + 2.44)/2 = 2.033 m.
//!
//! A shot is on target when its free-flight path reaches the goal plane before coming down to
//! the ground, with the whole ball below the crossbar and outside the reach (Law 10: the whole
//! of the ball crosses the line; the seed's "collision bodies of required sizes"):
//! y_c + r ≤ H and y_c − r ≥ reach_high (or y_c + r ≤ reach_low), y_c the centre's height.
//!
//! # Shooter
//! The scenario's model and actuation (default the built-in `torque` model; the muscle model by
//! `[model]`), with the actions of [`super::imitation`]: PD targets a ∈ [−1, 1] mapped onto each
//! coordinate's range, muscle excitations in [0, 1]. The stance foot (default the left) is held
//! to the ground by stiff spring–dampers from the centres of its contact spheres (heel, toe) to
//! where they are at reset ([`ExternalLoad::anchor`], k = 2·10⁵ N/m, c = 2·10³ N·s/m; the
//! damper is integrated implicitly by the simulator, which an explicit one at 1 ms would not
//! survive on the light foot). The ground contact still acts on that foot; it stays within 4 mm
//! of its hold in the scripted kick of `tests/kick.rs`. The pelvis keeps its free tilt and
//! translations (the seed's "added degree of rotation about the pelvis" is the tilt in the
//! plane). Balancing on the held foot is the policy's task: with the initial pose held, the
//! shooter tips over in about 1.5 s.
//!
//! # Ball
//! FIFA size 5 (Law 2: circumference 68–70 cm, 410–450 g): radius 0.11 m (69 cm / 2π), mass
//! 0.43 kg; a particle with gravity, no spin and no air drag ([`BallState`],
//! [`sphere_contact`], [`plane_force`]). It touches the ground with the model's ground material
//! and the kicking foot's contact spheres (default the right heel and toe) with its own
//! Hunt–Crossley parameters: the model's foot material (c = 1 s/m) is made for walking speeds
//! and gives a coefficient of restitution of 0.07 at a 10 m/s strike (computed with this law).
//! With Hunt & Crossley's e ≈ 1 − c·v, c = 0.1 s/m gives e = 0.49 at 10 m/s and 0.38 at 15 m/s
//! (contact 13 ms, overlap 3 cm), the order of the e ≈ 0.5 estimated for instep kicks (Bull
//! Andersen, Dörge & Thomsen, Sports Engineering 2, 1999, 121–125). Stiffness 2·10⁶ as the
//! model's surfaces, friction μ 0.5 without viscous part (decisions). In the scripted kick the
//! toe meets the ball at about 10 m/s and the ball leaves at 11.2 m/s. The stance foot does not
//! touch the ball: in the plane it stands beside it (decision).
//!
//! # Coupling and integration
//! Each control interval (10 ms) is split into the simulator's integration steps (1 ms); while
//! the ball is within reach of a kicking sphere in the coming step, that step is split further
//! into `contact_step_s` pieces (0.1 ms). At each piece: the body's kinematics give the foot
//! spheres' positions and velocities; the ball–foot and ball–ground forces follow; the
//! reactions on the foot are set as external loads on the simulator; the body is stepped
//! (linearly implicit Euler) and the ball by semi-implicit Euler, v ← v + h·F/m, p ← p + h·v,
//! both with the forces of the start of the piece. This explicit splitting is first order in h.
//! Measured on the scripted kick, the ball's release velocity with 1 ms, 0.1 ms and 0.01 ms
//! pieces: (11.202, 2.171), (11.212, 2.099), (11.208, 2.092) m/s.
//!
//! # Episode and reward
//! Once the ball has been touched by the foot and then been free of it for `release_time_s`,
//! the path from its state then is predicted ([`BallisticPath`]), d = its shortest distance to
//! the target, and the episode ends (`Termination::TaskEnded`) with the task term
//! 1/(1 + d/d₀) ("indirectly proportional", d₀ = 1 m: half the reward for a miss by 1 m, about
//! the height of the free band above the keeper), and `on_target` 0 or 1. A ball rolling on the
//! ground has a path of one point: the task wants it lifted. Effort is reported every step as in
//! imitation: motor work Σ|τ·Δθ| (J) and the muscles' metabolic energy (J). Total =
//! w_task·task + w_on_target·on_target − w_motor·motor_work − w_metabolic·metabolic (`[kick]`
//! weights, `[reward]` effort weights). Episodes also end on simulator failure and on the checks
//! of `[termination]` (pelvis height, limit forces, accelerations; a step that releases the ball
//! ends as `TaskEnded` all the same), or are truncated at the horizon.
//!
//! # Observation
//! The configured groups of [`super::observation`] (without the gait phase: there is no
//! reference), then the ball centre relative to the pelvis origin (x, y, m), the ball velocity
//! (m/s) and the target relative to the ball centre (m), named in [`BALL_OBSERVATIONS`].

mod ball;

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::{Point2, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

pub use ball::{
    BallContact, BallState, BallisticPath, MovingSphere, SphereContact, plane_force, sphere_contact,
};

use super::action::ActionMap;
use super::config::ScenarioConfig;
use super::environment::{ActionSpace, Environment, EpisodeStatus, StepResult, Termination};
use super::imitation::{ScenarioError, load_model};
use super::observation::{ObservationGroup, ObservationInput, ObservationLayout};
use super::reward::{RewardConfig, metabolic_power_w, motor_work_j};
use super::termination::TerminationConfig;
use crate::contact::PairMaterial;
use crate::dynamics::ExternalLoad;
use crate::kinematics::Kinematics;
use crate::model::{Model, Motion};
use crate::simulator::{Simulator, StepError};
use crate::state::State;

/// The root's vertical translation, set at reset so that the stance foot touches the ground.
pub const HEIGHT_COORDINATE: &str = "pelvis_ty";

/// Names of the reward terms, in the order written by [`KickEnv`]'s `step`.
pub const KICK_REWARD_TERMS: [&str; 4] =
    ["task", "on_target", "motor_work_j", "metabolic_energy_j"];

/// Names of the values appended to the configured observation groups.
pub const BALL_OBSERVATIONS: [&str; 6] = [
    "ball/position_from_pelvis/x",
    "ball/position_from_pelvis/y",
    "ball/velocity/x",
    "ball/velocity/y",
    "target/from_ball/x",
    "target/from_ball/y",
];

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
    fn problem(&self) -> Option<(&'static str, f64, &'static str)> {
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

/// A contact sphere of the shooter: its body, centre in the body frame, radius.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BodySphere {
    body: usize,
    center_in_body: Vector2<f64>,
    radius_m: f64,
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
    reward: RewardConfig,
    termination: TerminationConfig,
    control_interval_s: f64,
    horizon_steps: usize,
    initial_activation: f64,
    action_space: ActionSpace,
    actions: ActionMap,
    reward_names: Vec<String>,
    stance: Vec<BodySphere>,
    kicking: Vec<BodySphere>,
    plane_point: Vector2<f64>,
    plane_normal: Vector2<f64>,
    ball_ground: PairMaterial,
    ball_foot: PairMaterial,
    gravity: Vector2<f64>,
    height_coordinate: usize,
    /// The unperturbed initial coordinates (pelvis height not yet set).
    base_q: Vec<f64>,
    root: usize,
    // Episode state.
    state: State,
    controls: Vec<f64>,
    previous_q: Vec<f64>,
    ball: BallState,
    /// Holds of the stance spheres, then one reaction of the ball per kicking sphere (zero
    /// without contact, so that the list never grows and stepping allocates nothing).
    loads: Vec<ExternalLoad>,
    contacts: Vec<Option<SphereContact>>,
    target: Vector2<f64>,
    goal_x: f64,
    touched: bool,
    free_time_s: f64,
    outcome: Option<KickOutcome>,
    steps: usize,
    last_terms: KickTerms,
    last_observation: Vec<f64>,
}

impl KickEnv {
    /// Builds the environment of `config` (kind = "kick").
    pub fn new(config: &ScenarioConfig) -> Result<Self, ScenarioError> {
        let model = Arc::new(load_model(config)?);
        Self::with_model(config, model)
    }

    /// Builds the environment on a loaded model, shared between the instances of a batch.
    pub fn with_model(config: &ScenarioConfig, model: Arc<Model>) -> Result<Self, ScenarioError> {
        let scenario = config.name.clone();
        let invalid =
            |key: &'static str, value: String, expected: &'static str| ScenarioError::Invalid {
                scenario: scenario.clone(),
                key,
                value,
                expected,
            };
        let kick = config.kick.clone();
        if let Some((key, value, expected)) = kick.problem() {
            return Err(invalid(key, value.to_string(), expected));
        }
        let episode = &config.episode;
        if !(episode.control_interval_s.is_finite() && episode.control_interval_s > 0.0) {
            return Err(invalid(
                "episode.control_interval_s",
                episode.control_interval_s.to_string(),
                "a positive interval in seconds",
            ));
        }
        if episode.horizon_steps == 0 {
            return Err(invalid("episode.horizon_steps", "0".into(), "at least 1"));
        }
        if !(0.0..=1.0).contains(&episode.initial_activation) {
            return Err(invalid(
                "episode.initial_activation",
                episode.initial_activation.to_string(),
                "an activation in [0, 1]",
            ));
        }
        let layout = ObservationLayout::new(&model, &config.observation, config.model.height_m)
            .map_err(|source| ScenarioError::Observation {
                scenario: scenario.clone(),
                source,
            })?;
        if layout.groups().contains(&ObservationGroup::Phase) {
            return Err(invalid(
                "observation.groups",
                "phase".into(),
                "preset = \"custom\" with groups without the phase (the kick has no reference)",
            ));
        }
        let spheres = |names: &[String], key: &'static str| {
            names
                .iter()
                .map(|name| {
                    let pair = model
                        .contact_pairs()
                        .iter()
                        .find(|p| p.sphere_name == *name)
                        .ok_or_else(|| {
                            invalid(key, name.clone(), "contact spheres of the model")
                        })?;
                    let body = &model.bodies()[pair.body];
                    let center =
                        body.pose_in_segment.inverse() * Point2::from(pair.center_in_segment);
                    Ok((
                        pair,
                        BodySphere {
                            body: pair.body,
                            center_in_body: center.coords,
                            radius_m: pair.radius_m,
                        },
                    ))
                })
                .collect::<Result<Vec<_>, ScenarioError>>()
        };
        let stance_pairs = spheres(&kick.stance_spheres, "kick.stance_spheres")?;
        let kicking_pairs = spheres(&kick.kicking_spheres, "kick.kicking_spheres")?;
        let Some((ground_pair, _)) = stance_pairs.first() else {
            return Err(invalid(
                "kick.stance_spheres",
                "[]".into(),
                "at least one sphere",
            ));
        };
        if kicking_pairs.is_empty() {
            return Err(invalid(
                "kick.kicking_spheres",
                "[]".into(),
                "at least one sphere",
            ));
        }
        let ball_ground = match &kick.ball_ground {
            Some(contact) => contact.clone(),
            None => model_ground_contact(&model, &ground_pair.force_name, &ground_pair.plane_name)
                .ok_or_else(|| {
                    invalid(
                        "kick.ball_ground",
                        ground_pair.plane_name.clone(),
                        "parameters (the model has none for this ground)",
                    )
                })?,
        };
        let (plane_point, plane_normal) = (ground_pair.plane_point, ground_pair.plane_normal);
        let stance = stance_pairs.iter().map(|(_, s)| *s).collect::<Vec<_>>();
        let kicking = kicking_pairs.iter().map(|(_, s)| *s).collect::<Vec<_>>();
        let height_coordinate = model.state_index(HEIGHT_COORDINATE).ok_or_else(|| {
            invalid(
                "model.source",
                HEIGHT_COORDINATE.into(),
                "a model with a free pelvis_ty",
            )
        })?;
        let mut base_q = vec![0.0; model.dof()];
        for (name, &value) in &kick.initial_pose {
            let i = model.state_index(name).ok_or_else(|| {
                invalid(
                    "kick.initial_pose",
                    name.clone(),
                    "free coordinates of the model",
                )
            })?;
            base_q[i] = value;
        }
        let (actions, action_space) = ActionMap::new(&model);
        let observation_names = layout
            .names()
            .iter()
            .cloned()
            .chain(BALL_OBSERVATIONS.map(String::from))
            .collect::<Vec<_>>();
        let mut loads = Vec::with_capacity(stance.len() + kicking.len());
        loads.extend(stance.iter().map(|s| {
            ExternalLoad::anchor(
                s.body,
                s.center_in_body,
                Vector2::zeros(),
                kick.hold_stiffness_n_per_m,
                kick.hold_damping_n_s_per_m,
            )
        }));
        loads.extend(
            kicking
                .iter()
                .map(|s| ExternalLoad::force(s.body, s.center_in_body, Vector2::zeros())),
        );
        let mut env = Self {
            simulator: Simulator::new(Arc::clone(&model)),
            kinematics: Kinematics::new(&model),
            last_observation: vec![0.0; observation_names.len()],
            observation_names,
            layout,
            reward: config.reward.clone(),
            termination: config.termination.clone(),
            control_interval_s: episode.control_interval_s,
            horizon_steps: episode.horizon_steps,
            initial_activation: episode.initial_activation,
            action_space,
            actions,
            reward_names: KICK_REWARD_TERMS.map(String::from).to_vec(),
            contacts: vec![None; kicking.len()],
            stance,
            kicking,
            plane_point,
            plane_normal,
            ball_ground: ball_ground.material(),
            ball_foot: kick.ball_foot.material(),
            gravity: model.gravity(),
            height_coordinate,
            base_q,
            root: model.root_body,
            state: model.default_state(),
            controls: model.default_controls(),
            previous_q: vec![0.0; model.dof()],
            ball: BallState {
                position_m: Vector2::zeros(),
                velocity_m_per_s: Vector2::zeros(),
            },
            loads,
            target: Vector2::zeros(),
            goal_x: 0.0,
            touched: false,
            free_time_s: 0.0,
            outcome: None,
            steps: 0,
            last_terms: KickTerms::default(),
            config: kick,
            model,
        };
        env.state.q.copy_from_slice(&env.base_q);
        env.start(0.0)
            .map_err(|message| ScenarioError::Muscles { scenario, message })?;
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
        &self.ball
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
        &self.contacts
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
        let mut drift: f64 = 0.0;
        for (sphere, load) in self.stance.iter().zip(&self.loads) {
            let (x, _) = sphere_motion(&self.kinematics, &self.model, sphere);
            drift = drift.max((x - load.anchor_m).norm());
        }
        drift
    }

    /// The action whose PD targets are the coordinates `q` (state order; muscle excitations 0):
    /// e.g. holding the initial pose, or a scripted swing.
    pub fn pose_action(&self, q: &[f64], action: &mut [f64]) {
        self.actions.pose_action(q, 0.0, action);
    }

    /// Places the ball (e.g. to drop it, or against the foot); the episode's touch and release
    /// bookkeeping starts over.
    pub fn set_ball(&mut self, ball: BallState) {
        self.ball = ball;
        self.touched = false;
        self.free_time_s = 0.0;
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
        self.couple_at_kinematics()
    }

    /// [`Self::couple`] with the kinematics already at the current state.
    fn couple_at_kinematics(&mut self) -> Vector2<f64> {
        let mut force = plane_force(
            &self.ball_ground,
            &self.ball,
            self.config.ball_radius_m,
            self.plane_point,
            self.plane_normal,
        );
        let reactions = &mut self.loads[self.stance.len()..];
        for ((sphere, contact), reaction) in self
            .kicking
            .iter()
            .zip(self.contacts.iter_mut())
            .zip(reactions)
        {
            let moving = moving_sphere(&self.kinematics, &self.model, sphere);
            *contact = sphere_contact(
                &self.ball_foot,
                &self.ball,
                self.config.ball_radius_m,
                &moving,
            );
            reaction.force_n = Vector2::zeros();
            if let Some(c) = contact {
                force += c.force_on_ball_n;
                let pose = self.kinematics.body_pose(&self.model, sphere.body);
                let point = pose.inverse_transform_point(&Point2::from(c.point_m));
                reaction.point_in_body_m = point.coords;
                reaction.force_n = -c.force_on_ball_n;
            }
        }
        self.simulator.set_external_loads(&self.loads);
        force
    }

    /// Whether a kicking sphere may touch the ball within `h_s` seconds (distance against the
    /// relative speed of the centres plus the sphere surface's rotation, 5 mm margin); uses the
    /// kinematics of the current state.
    fn ball_within_reach(&self, h_s: f64) -> bool {
        const MARGIN_M: f64 = 0.005;
        self.kicking.iter().any(|sphere| {
            let moving = moving_sphere(&self.kinematics, &self.model, sphere);
            let gap = (self.ball.position_m - moving.center_m).norm()
                - self.config.ball_radius_m
                - moving.radius_m;
            let speed = (self.ball.velocity_m_per_s - moving.velocity_m_per_s).norm()
                + moving.angular_velocity_rad_per_s.abs() * moving.radius_m;
            gap < speed * h_s + MARGIN_M
        })
    }

    /// One integration piece of `h_s` seconds from the kinematics of the current state:
    /// couple, step the body, step the ball.
    fn piece(&mut self, h_s: f64) -> Result<(), StepError> {
        let force = self.couple_at_kinematics();
        self.simulator.step(&mut self.state, &self.controls, h_s)?;
        let acceleration = force / self.config.ball_mass_kg + self.gravity;
        self.ball.velocity_m_per_s += acceleration * h_s;
        self.ball.position_m += self.ball.velocity_m_per_s * h_s;
        if !(self.ball.position_m.iter().all(|v| v.is_finite())
            && self.ball.velocity_m_per_s.iter().all(|v| v.is_finite()))
        {
            return Err(StepError::NonFinite {
                time_s: self.state.time_s,
                coordinate: "ball".into(),
            });
        }
        if self.contacts.iter().any(Option::is_some) {
            self.touched = true;
            self.free_time_s = 0.0;
        } else if self.touched {
            self.free_time_s += h_s;
        }
        Ok(())
    }

    /// Advances shooter and ball over one control interval.
    fn advance(&mut self) -> Result<(), StepError> {
        let parameters = *self.simulator.parameters();
        let steps = parameters.substeps(self.control_interval_s);
        let h = self.control_interval_s / steps as f64;
        for _ in 0..steps {
            self.kinematics
                .update(&self.model, &self.state.q, &self.state.qd);
            let pieces = if self.ball_within_reach(h) {
                ((h / self.config.contact_step_s) - 1e-9).ceil().max(1.0) as usize
            } else {
                1
            };
            for piece in 0..pieces {
                if piece > 0 {
                    self.kinematics
                        .update(&self.model, &self.state.q, &self.state.qd);
                }
                self.piece(h / pieces as f64)?;
            }
        }
        Ok(())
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
                .stance
                .iter()
                .map(|s| {
                    let (x, _) = sphere_motion(&self.kinematics, &self.model, s);
                    (x - self.plane_point).dot(&self.plane_normal) - s.radius_m
                })
                .fold(f64::INFINITY, f64::min);
            if clearance.abs() < 1e-12 {
                break;
            }
            self.state.q[self.height_coordinate] -= clearance;
        }
        self.kinematics
            .update(&self.model, &self.state.q, &self.state.qd);
        for (sphere, load) in self.stance.iter().zip(self.loads.iter_mut()) {
            load.anchor_m = sphere_motion(&self.kinematics, &self.model, sphere).0;
        }
        let front = self
            .stance
            .iter()
            .map(|s| sphere_motion(&self.kinematics, &self.model, s).0.x)
            .fold(f64::NEG_INFINITY, f64::max);
        let ball_x = front + self.config.ball_ahead_m + ball_shift_m;
        let ground_height = self.plane_point.y;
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
        self.evaluate().map(|_| ()).map_err(|e| e.to_string())
    }

    /// Effort terms, observation and termination checks at the current state.
    fn evaluate(&mut self) -> Result<Option<Termination>, StepError> {
        let dt = self.control_interval_s;
        let dynamics = self.simulator.evaluate(&self.state, &self.controls)?;
        let model = &self.model;
        let motor_work_j = motor_work_j(model, dynamics, &self.state.q, &self.previous_q);
        let metabolic_power_w = metabolic_power_w(model, dynamics);
        self.last_terms = KickTerms {
            task: 0.0,
            on_target: 0.0,
            motor_work_j,
            metabolic_energy_j: metabolic_power_w * dt,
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
        let ball = &self.ball;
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
        let k = self.ball_ground.stiffness;
        let weight = self.config.ball_mass_kg * self.gravity.norm();
        let hertz = (4.0 / 3.0) * k.powf(1.5) * self.config.ball_radius_m.sqrt();
        (weight / hertz).powf(2.0 / 3.0)
    }

    /// Predicts the shot from the ball's current state (heights are measured from the ground
    /// plane, horizontal in these models, as is the ball's placement at reset).
    fn judge(&self) -> KickOutcome {
        let ground = self.plane_point.y + self.config.ball_radius_m;
        let path = BallisticPath::new(self.ball, self.gravity, self.goal_x, ground);
        let (closest_distance_m, _) = path.closest_approach(self.target);
        let goal_plane_height_m = path
            .reaches_goal_plane
            .then(|| path.end().y - self.plane_point.y);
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

    fn total(&self) -> f64 {
        let t = &self.last_terms;
        self.config.task_weight * t.task + self.config.on_target_weight * t.on_target
            - self.reward.motor_work_weight * t.motor_work_j
            - self.reward.metabolic_weight * t.metabolic_energy_j
    }
}

/// Ground position and velocity of a sphere centre.
fn sphere_motion(
    kinematics: &Kinematics,
    model: &Model,
    sphere: &BodySphere,
) -> (Vector2<f64>, Vector2<f64>) {
    let c = sphere.center_in_body;
    let point = kinematics.body_point(model, sphere.body, Vector3::new(c.x, c.y, 0.0));
    (point.position.xy(), point.velocity.xy())
}

/// A sphere of the shooter as the ball sees it.
fn moving_sphere(kinematics: &Kinematics, model: &Model, sphere: &BodySphere) -> MovingSphere {
    let (center_m, velocity_m_per_s) = sphere_motion(kinematics, model, sphere);
    MovingSphere {
        center_m,
        velocity_m_per_s,
        angular_velocity_rad_per_s: kinematics.body_angular_velocity(model, sphere.body),
        radius_m: sphere.radius_m,
    }
}

/// The model's Hunt–Crossley parameters of `force` for the geometry `plane`, as ball contact
/// parameters.
fn model_ground_contact(model: &Model, force: &str, plane: &str) -> Option<BallContact> {
    let force = model
        .description()
        .hunt_crossley_forces
        .iter()
        .find(|f| f.name == force)?;
    let p = force
        .parameters
        .iter()
        .find(|p| p.geometry.iter().any(|g| g == plane))?;
    Some(BallContact {
        stiffness: p.stiffness,
        dissipation_s_per_m: p.dissipation_s_per_m,
        static_friction: p.static_friction,
        dynamic_friction: p.dynamic_friction,
        viscous_friction_s_per_m: p.viscous_friction_s_per_m,
        transition_velocity_m_per_s: force.transition_velocity_m_per_s,
    })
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
        let advanced = self.advance();
        self.steps += 1;
        let evaluated = advanced.and_then(|()| self.evaluate());
        let released = self.outcome.is_none()
            && self.touched
            && self.free_time_s >= self.config.release_time_s;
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
            Ok(Some(reason)) => EpisodeStatus::Terminated(reason),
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
        ]);
        let reward = match status {
            EpisodeStatus::Terminated(Termination::SimulatorFailure) => 0.0,
            _ => self.total(),
        };
        StepResult { reward, status }
    }
}
