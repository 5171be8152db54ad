//! Scenario configuration: one TOML file says which model, which reference, which observation,
//! reward and termination, and how episodes start. Built-in scenarios live in
//! `sim-core/scenarios/` (see [`super::scenario`]); every key has a default, so a file only
//! states what differs.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::episode::EpisodeConfig;
use super::error::ScenarioError;
use super::kick::config::KickConfig;
use super::kick::environment::KickScenario;
use super::observation::ObservationConfig;
use super::reward::RewardConfig;
use super::termination::TerminationConfig;
use crate::model::{Model, Variant};

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Scenario name (for logs and run directories).
    pub name: String,
    /// One line for people.
    #[serde(default)]
    pub description: String,
    /// What kind of environment.
    #[serde(default)]
    pub kind: ScenarioKind,
    /// The body.
    #[serde(default)]
    pub model: ModelConfig,
    /// The motion to imitate.
    #[serde(default)]
    pub reference: ReferenceConfig,
    /// Episode timing and initialisation.
    #[serde(default)]
    pub episode: EpisodeConfig,
    /// Observation layout.
    #[serde(default)]
    pub observation: ObservationConfig,
    /// Reward terms and weights.
    #[serde(default)]
    pub reward: RewardConfig,
    /// Termination bounds.
    #[serde(default)]
    pub termination: TerminationConfig,
    /// The kicking task (kind = "kick").
    #[serde(default)]
    pub kick: KickConfig,
}

/// Kinds of environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScenarioKind {
    /// Imitate a reference motion (every gait of the study).
    #[default]
    Imitation,
    /// The seed's penalty kick (appendix A).
    Kick,
    /// Gymnasium's Pendulum-v1, for checking the algorithms.
    Pendulum,
}

/// Which model, and how it is changed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Built-in model name (`default`, `torque`, `locked_knee`, `transtibial`) or a path to an
    /// `.osim` or gait-rl `.toml` file (relative to the scenario file).
    #[serde(default = "default_model")]
    pub source: String,
    /// Changes applied on top (actuation, locked coordinates, ...).
    #[serde(default)]
    pub variant: Option<Variant>,
    /// Body height used to normalise contact moments, m (Human0914: 1.80 m, TASK.md).
    #[serde(default = "default_height")]
    pub height_m: f64,
}

fn default_model() -> String {
    "torque".into()
}

fn default_height() -> f64 {
    1.80
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            source: default_model(),
            variant: None,
            height_m: default_height(),
        }
    }
}

/// The reference motion and how it is prepared (see
/// [`super::reference::ReferenceOptions`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Built-in motion name (`walk`, `run`, `high_jump`, `repeated_jumps`) or a path to a
    /// `.mot`, `.sto` or `.csv` file (relative to the scenario file).
    #[serde(default = "default_motion")]
    pub motion: String,
    /// Cycle period, s (default: built-in or detected).
    #[serde(default)]
    pub period_s: Option<f64>,
    /// Cycle start in the file, s.
    #[serde(default)]
    pub start_s: Option<f64>,
    /// Reference length used for reward, s (default one period); separate from the horizon.
    #[serde(default)]
    pub clip_s: Option<f64>,
    /// Whether the motion repeats (default: when a period is known).
    #[serde(default)]
    pub cyclic: Option<bool>,
    /// Swap left and right.
    #[serde(default)]
    pub mirror: bool,
    /// Treadmill belt speed, m/s.
    #[serde(default)]
    pub treadmill_speed_m_per_s: Option<f64>,
    /// Added to pelvis_ty, m (default: feet on the ground).
    #[serde(default)]
    pub vertical_offset_m: Option<f64>,
    /// Put the lowest foot point on the ground at every sample (walking references authored
    /// joint by joint).
    #[serde(default)]
    pub ground_every_sample: bool,
    /// End effectors of the reward, body names.
    #[serde(default = "default_end_effectors")]
    pub end_effectors: Vec<String>,
}

fn default_motion() -> String {
    "walk".into()
}

fn default_end_effectors() -> Vec<String> {
    super::reference::ReferenceOptions::default().end_effectors
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            motion: default_motion(),
            period_s: None,
            start_s: None,
            clip_s: None,
            cyclic: None,
            mirror: false,
            treadmill_speed_m_per_s: None,
            vertical_offset_m: None,
            ground_every_sample: false,
            end_effectors: default_end_effectors(),
        }
    }
}

/// Why a scenario could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The TOML is malformed or a key is unknown or mistyped.
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: String,
        /// What the parser says (line, key, expected type).
        message: String,
    },
    /// Neither a built-in scenario nor a file.
    #[error("no built-in scenario or file named '{0}' (built-in: {1})")]
    Unknown(String, String),
}

impl ScenarioConfig {
    /// Parses a scenario; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads a scenario file; relative model and motion paths are resolved against its
    /// directory.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut config = Self::parse(&text, &path.display().to_string())?;
        let base = path.parent().unwrap_or(Path::new("."));
        config.resolve_paths(base);
        Ok(config)
    }

    /// Makes relative file paths of the model and the reference absolute against `base`
    /// (built-in names are left as they are).
    pub fn resolve_paths(&mut self, base: &Path) {
        let resolve = |value: &mut String| {
            let path = PathBuf::from(&*value);
            let is_file = path.extension().is_some();
            if is_file && path.is_relative() {
                *value = base.join(path).display().to_string();
            }
        };
        resolve(&mut self.model.source);
        resolve(&mut self.reference.motion);
    }

    /// The sections a kick environment is built from.
    pub fn kick_scenario(&self) -> KickScenario<'_> {
        KickScenario {
            name: &self.name,
            kick: &self.kick,
            episode: &self.episode,
            observation: &self.observation,
            height_m: self.model.height_m,
            reward: &self.reward,
            termination: &self.termination,
        }
    }
}

/// Loads the scenario's model with its variant.
pub fn load_model(config: &ScenarioConfig) -> Result<Model, ScenarioError> {
    let wrap = |source| ScenarioError::Model {
        scenario: config.name.clone(),
        source,
    };
    let model = Model::load(&config.model.source).map_err(wrap)?;
    match &config.model.variant {
        Some(variant) => model.with_variant(variant).map_err(wrap),
        None => Ok(model),
    }
}
