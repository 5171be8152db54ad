//! Scenario configuration: one TOML file says which model, which reference, which observation,
//! reward and termination, and how episodes start. Built-in scenarios live in
//! `sim-core/scenarios/` (see [`super::scenario`]); every key has a default, so a file only
//! states what differs.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::criterion::CriterionConfig;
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
    /// What a trained policy must achieve (PASS/FAIL of `gait eval`, the learner's best
    /// checkpoint).
    #[serde(default)]
    pub criterion: CriterionConfig,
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
    /// A numeric key lies outside its range.
    #[error("{path}: {key} = {value}: expected {expected}")]
    Invalid {
        /// File.
        path: String,
        /// The key, e.g. `reward.pose_sigma`.
        key: &'static str,
        /// Its value.
        value: String,
        /// The range it must lie in.
        expected: String,
    },
    /// Neither a built-in scenario nor a file.
    #[error("no built-in scenario or file named '{0}' (built-in: {1})")]
    Unknown(String, String),
}

impl ScenarioConfig {
    /// Parses a scenario and checks the ranges of its numeric keys; `origin` names it in
    /// errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        if let Some((key, value, range)) = config.out_of_range() {
            return Err(ConfigError::Invalid {
                path: origin.to_string(),
                key,
                value: value.to_string(),
                expected: range.to_string(),
            });
        }
        if let Some((key, value, expected)) = config.criterion.problem() {
            return Err(ConfigError::Invalid {
                path: origin.to_string(),
                key,
                value: value.to_string(),
                expected: expected.to_string(),
            });
        }
        Ok(config)
    }

    /// The first numeric key of the model, reference, episode, reward and termination
    /// sections outside its range (the kick's own keys are checked where its environment is
    /// built): no value read from a file reaches the simulator as an infinite step, a zero
    /// height or a negative weight.
    fn out_of_range(&self) -> Option<(&'static str, f64, KeyRange)> {
        use KeyRange::{Closed, Positive};
        let (r, e, w, t) = (
            &self.reference,
            &self.episode,
            &self.reward,
            &self.termination,
        );
        let optional = |value: Option<f64>| value.unwrap_or(1.0);
        let weight = Closed(0.0, 1e6);
        [
            ("model.height_m", self.model.height_m, Positive(3.0)),
            ("reference.period_s", optional(r.period_s), Positive(100.0)),
            (
                "reference.start_s",
                r.start_s.unwrap_or(0.0),
                Closed(0.0, 1e4),
            ),
            ("reference.clip_s", optional(r.clip_s), Positive(1e4)),
            (
                "reference.treadmill_speed_m_per_s",
                r.treadmill_speed_m_per_s.unwrap_or(0.0),
                Closed(-20.0, 20.0),
            ),
            (
                "reference.vertical_offset_m",
                r.vertical_offset_m.unwrap_or(0.0),
                Closed(-10.0, 10.0),
            ),
            (
                "episode.control_interval_s",
                e.control_interval_s,
                Positive(1.0),
            ),
            (
                "episode.horizon_steps",
                e.horizon_steps as f64,
                Closed(1.0, 1e7),
            ),
            ("reward.pose_sigma", w.pose_sigma, weight),
            ("reward.end_effector_sigma", w.end_effector_sigma, weight),
            (
                "reward.center_of_mass_sigma",
                w.center_of_mass_sigma,
                weight,
            ),
            ("reward.imitation_weight", w.imitation_weight, weight),
            ("reward.motor_work_weight", w.motor_work_weight, weight),
            ("reward.metabolic_weight", w.metabolic_weight, weight),
            ("reward.excitation_weight", w.excitation_weight, weight),
            (
                "reward.landing_balance_weight",
                w.landing_balance_weight,
                weight,
            ),
            (
                "reward.landing_balance_sigma",
                w.landing_balance_sigma,
                weight,
            ),
            (
                "termination.min_pelvis_height_m",
                t.min_pelvis_height_m,
                Closed(-10.0, 10.0),
            ),
            (
                "termination.max_limit_force",
                t.max_limit_force,
                Positive(1e12),
            ),
            (
                "termination.max_acceleration",
                t.max_acceleration,
                Positive(1e12),
            ),
        ]
        .into_iter()
        .find(|&(_, value, range)| !range.contains(value))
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

/// The range of a numeric scenario key.
#[derive(Debug, Clone, Copy, PartialEq)]
enum KeyRange {
    /// `[min, max]`.
    Closed(f64, f64),
    /// `(0, max]`.
    Positive(f64),
}

impl KeyRange {
    fn contains(self, value: f64) -> bool {
        match self {
            Self::Closed(min, max) => (min..=max).contains(&value),
            Self::Positive(max) => value > 0.0 && value <= max,
        }
    }
}

impl std::fmt::Display for KeyRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Closed(min, max) => write!(f, "a value in [{min}, {max}]"),
            Self::Positive(max) => write!(f, "a value in (0, {max}]"),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_scenario_lies_within_the_ranges() {
        for name in super::super::builtin_scenarios() {
            super::super::load_scenario(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn values_out_of_range_are_errors_naming_file_key_and_range() {
        for (section, key, bad) in [
            ("model", "height_m", "0.0"),
            ("reference", "period_s", "-1.0"),
            ("reference", "start_s", "nan"),
            ("reference", "clip_s", "inf"),
            ("reference", "treadmill_speed_m_per_s", "1e30"),
            ("reference", "vertical_offset_m", "-inf"),
            ("episode", "control_interval_s", "1e30"),
            ("episode", "horizon_steps", "0"),
            ("reward", "pose_sigma", "-1.0"),
            ("reward", "end_effector_sigma", "nan"),
            ("reward", "center_of_mass_sigma", "1e300"),
            ("reward", "imitation_weight", "-1.0"),
            ("reward", "motor_work_weight", "inf"),
            ("reward", "metabolic_weight", "-0.5"),
            ("reward", "excitation_weight", "nan"),
            ("reward", "landing_balance_weight", "1e9"),
            ("reward", "landing_balance_sigma", "-2.0"),
            ("termination", "min_pelvis_height_m", "1e99"),
            ("termination", "max_limit_force", "0.0"),
            ("termination", "max_acceleration", "nan"),
        ] {
            let text = format!("name = \"x\"\n[{section}]\n{key} = {bad}\n");
            let error = ScenarioConfig::parse(&text, "bad.toml").unwrap_err();
            let message = error.to_string();
            assert!(
                matches!(error, ConfigError::Invalid { .. })
                    && message.starts_with("bad.toml: ")
                    && message.contains(&format!("{section}.{key} = "))
                    && message.contains("expected a value in"),
                "{section}.{key} = {bad}: {message}"
            );
        }
    }
}
