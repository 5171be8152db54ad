//! Built-in scenarios (the study's gaits, the kick and the pendulum check), compiled into the
//! binary from `sim-core/scenarios/*.toml`, and the environment a scenario builds.

use std::path::Path;

use std::sync::Arc;

use super::config::{ConfigError, ScenarioConfig, ScenarioKind, load_model};
use super::environment::{ActionSpace, Environment, StepResult};
use super::error::ScenarioError;
use super::imitation::ImitationEnv;
use super::kick::KickEnv;
use super::pendulum::Pendulum;
use super::reward::RewardSpec;

/// (name, file text) of every built-in scenario; `walk_torque` is the default.
const BUILTIN: &[(&str, &str)] = &[
    (
        "walk_torque",
        include_str!("../../scenarios/walk_torque.toml"),
    ),
    (
        "walk_muscle",
        include_str!("../../scenarios/walk_muscle.toml"),
    ),
    (
        "run_torque",
        include_str!("../../scenarios/run_torque.toml"),
    ),
    (
        "run_muscle",
        include_str!("../../scenarios/run_muscle.toml"),
    ),
    ("high_jump", include_str!("../../scenarios/high_jump.toml")),
    (
        "repeated_jumps",
        include_str!("../../scenarios/repeated_jumps.toml"),
    ),
    (
        "locked_knee_torque",
        include_str!("../../scenarios/locked_knee_torque.toml"),
    ),
    (
        "locked_knee_muscle",
        include_str!("../../scenarios/locked_knee_muscle.toml"),
    ),
    (
        "transtibial",
        include_str!("../../scenarios/transtibial.toml"),
    ),
    (
        "transtibial_torque",
        include_str!("../../scenarios/transtibial_torque.toml"),
    ),
    (
        "walk_torque_clip2",
        include_str!("../../scenarios/walk_torque_clip2.toml"),
    ),
    ("kick", include_str!("../../scenarios/kick.toml")),
    ("pendulum", include_str!("../../scenarios/pendulum.toml")),
];

/// The default scenario: torque-driven walking.
pub const DEFAULT_SCENARIO: &str = "walk_torque";

/// Names of the built-in scenarios.
pub fn builtin_scenarios() -> Vec<&'static str> {
    BUILTIN.iter().map(|(name, _)| *name).collect()
}

/// The text of built-in scenario `name`.
pub fn builtin_scenario_text(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// A built-in scenario by name, or a scenario file by path.
pub fn load_scenario(source: &str) -> Result<ScenarioConfig, ConfigError> {
    if let Some(text) = builtin_scenario_text(source) {
        return ScenarioConfig::parse(text, &format!("built-in scenario '{source}'"));
    }
    let path = Path::new(source);
    if path.exists() {
        return ScenarioConfig::read(path);
    }
    Err(ConfigError::Unknown(
        source.to_string(),
        builtin_scenarios().join(", "),
    ))
}

/// Any environment a scenario builds (static dispatch in the actor's inner loop).
#[derive(Debug, Clone)]
pub enum TaskEnv {
    /// Imitation of a reference motion.
    Imitation(Box<ImitationEnv>),
    /// The seed's penalty kick.
    Kick(Box<KickEnv>),
    /// Gymnasium's Pendulum-v1.
    Pendulum(Pendulum),
}

impl TaskEnv {
    /// Builds the environment of `config`.
    pub fn new(config: &ScenarioConfig) -> Result<Self, ScenarioError> {
        match config.kind {
            ScenarioKind::Imitation => Ok(Self::Imitation(Box::new(ImitationEnv::new(config)?))),
            ScenarioKind::Pendulum => Ok(Self::Pendulum(Pendulum::new())),
            ScenarioKind::Kick => {
                let model = Arc::new(load_model(config)?);
                let env = KickEnv::with_model(&config.kick_scenario(), model)?;
                Ok(Self::Kick(Box::new(env)))
            }
        }
    }

    /// `count` environments of `config` sharing one model and reference.
    pub fn batch(config: &ScenarioConfig, count: usize) -> Result<Vec<Self>, ScenarioError> {
        let first = Self::new(config)?;
        let mut envs = Vec::with_capacity(count);
        for _ in 1..count {
            envs.push(first.clone());
        }
        envs.push(first);
        Ok(envs)
    }

    fn inner(&self) -> &dyn Environment {
        match self {
            Self::Imitation(env) => env.as_ref(),
            Self::Kick(env) => env.as_ref(),
            Self::Pendulum(env) => env,
        }
    }
}

impl Environment for TaskEnv {
    fn observation_size(&self) -> usize {
        self.inner().observation_size()
    }

    fn action_space(&self) -> &ActionSpace {
        match self {
            Self::Imitation(env) => env.action_space(),
            Self::Kick(env) => env.action_space(),
            Self::Pendulum(env) => env.action_space(),
        }
    }

    fn reward_terms(&self) -> &[String] {
        match self {
            Self::Imitation(env) => env.reward_terms(),
            Self::Kick(env) => env.reward_terms(),
            Self::Pendulum(env) => env.reward_terms(),
        }
    }

    fn reward_spec(&self) -> &RewardSpec {
        match self {
            Self::Imitation(env) => env.reward_spec(),
            Self::Kick(env) => env.reward_spec(),
            Self::Pendulum(env) => env.reward_spec(),
        }
    }

    fn horizon_steps(&self) -> usize {
        self.inner().horizon_steps()
    }

    fn control_interval_s(&self) -> f64 {
        self.inner().control_interval_s()
    }

    fn reset(&mut self, seed: u64, observation: &mut [f64]) {
        match self {
            Self::Imitation(env) => env.reset(seed, observation),
            Self::Kick(env) => env.reset(seed, observation),
            Self::Pendulum(env) => env.reset(seed, observation),
        }
    }

    fn step(
        &mut self,
        action: &[f64],
        observation: &mut [f64],
        reward_terms: &mut [f64],
    ) -> StepResult {
        match self {
            Self::Imitation(env) => env.step(action, observation, reward_terms),
            Self::Kick(env) => env.step(action, observation, reward_terms),
            Self::Pendulum(env) => env.step(action, observation, reward_terms),
        }
    }
}
