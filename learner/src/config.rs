//! The experiment config: one TOML file with `[experiment]` (what to train, how long, where to
//! listen, when to checkpoint), `[network]`, `[ppo]`, `[ddpg]` and `[limits]` (the service's
//! bounds, [`crate::limits`]). Every key has a default, so
//! a file states only what differs; an unknown key is an error naming the key and the file.
//!
//! ```toml
//! [experiment]
//! scenario = "pendulum"
//! algorithm = "ppo"
//! budget_env_steps = 1_000_000
//!
//! [network]
//! hidden = [64, 64]
//!
//! [ppo]
//! gamma = 0.9
//! ```

use std::net::SocketAddr;
use std::path::{Component, Path, PathBuf};

use serde::Deserialize;
use sim_core::task::{DEFAULT_SCENARIO, ScenarioConfig};

use crate::algo::{AlgorithmConfig, DdpgConfig, NetworkConfig, PpoConfig};
use crate::auth::TokenDigest;
use crate::bounds::{OutOfRange, off_or_within, within};
use crate::limits::LimitsConfig;

/// Environment variable holding the shared token when the config has none.
pub const TOKEN_ENV: &str = "GAIT_TOKEN";

/// Environment variable naming a file that holds the token, when the config has none and
/// `GAIT_TOKEN` is unset.
pub const TOKEN_FILE_ENV: &str = "GAIT_TOKEN_FILE";

/// A complete experiment config.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// What to train, for how long, and how the service runs.
    #[serde(default)]
    pub experiment: ExperimentSection,
    /// The policy (and value or critic) networks.
    #[serde(default)]
    pub network: NetworkConfig,
    /// PPO's hyper-parameters (used when `experiment.algorithm = "ppo"`).
    #[serde(default)]
    pub ppo: PpoConfig,
    /// DDPG's hyper-parameters (used when `experiment.algorithm = "ddpg"`).
    #[serde(default)]
    pub ddpg: DdpgConfig,
    /// The service's bounds on connections, calls, actors, streams and time.
    #[serde(default)]
    pub limits: LimitsConfig,
}

/// Which learning algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlgorithmKind {
    /// Proximal policy optimisation (on-policy).
    #[default]
    Ppo,
    /// Deep deterministic policy gradient (off-policy, replay buffer).
    Ddpg,
}

/// Where the networks live.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceChoice {
    /// CUDA when libtorch sees a GPU, else the CPU.
    #[default]
    Auto,
    /// The CPU.
    Cpu,
    /// The first CUDA GPU (an error when there is none).
    Cuda,
}

impl DeviceChoice {
    /// The libtorch device, or why it cannot be had.
    pub fn resolve(self) -> Result<tch::Device, ConfigError> {
        match self {
            Self::Auto => Ok(tch::Device::cuda_if_available()),
            Self::Cpu => Ok(tch::Device::Cpu),
            Self::Cuda if tch::Cuda::is_available() => Ok(tch::Device::Cuda(0)),
            Self::Cuda => Err(ConfigError::Invalid {
                key: "experiment.device",
                message: "\"cuda\" was asked for but libtorch sees no CUDA device".into(),
            }),
        }
    }
}

/// `[experiment]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentSection {
    /// Name of the experiment; the run directory is `<name>-<UTC timestamp>`. Default: the
    /// config file's stem.
    pub name: String,
    /// A built-in scenario name (`walk_torque`, `pendulum`, ...) or a path to a scenario
    /// `.toml`, relative to this config file. Default `walk_torque`.
    pub scenario: String,
    /// `"ppo"` or `"ddpg"`. Default `"ppo"`.
    pub algorithm: AlgorithmKind,
    /// Seed of the experiment: network initialisation, minibatches, replay sampling and the
    /// actors' episode seeds. Default 0.
    pub seed: u64,
    /// Environments per actor when the actor does not ask for a number (at most
    /// `limits.max_envs_per_actor`). Default 16.
    pub envs_per_actor: u32,
    /// Steps per trajectory chunk (T). Default 128.
    pub chunk_steps: u32,
    /// Stop after this many environment steps in total (0: no step budget). Default 0.
    pub budget_env_steps: u64,
    /// Stop after this much training wall time in total, s, summed over resumes (0: no time
    /// budget). Default 0.
    pub budget_seconds: f64,
    /// `"auto"` (CUDA when libtorch sees a GPU), `"cpu"` or `"cuda"`. Default `"auto"`.
    pub device: DeviceChoice,
    /// libtorch's intra-op threads in the training loop (0: libtorch's default, one per
    /// core). Default 0: beside paced actors (which wait while the learner updates) all cores
    /// are fastest; 1 where the cores are busy with other work, since libtorch's threads then
    /// wait on each other (README, "Learner throughput").
    pub learner_threads: usize,
    /// Address of the gRPC service; port 0 picks a free port (printed and written to the run
    /// directory's `learner.addr`). Default `127.0.0.1:50051`.
    pub listen: SocketAddr,
    /// Checkpoint every this many updates (0: not by updates). Default 50.
    pub checkpoint_every_updates: u64,
    /// Checkpoint every this many seconds (0: not by time). Default 600.
    pub checkpoint_every_seconds: f64,
    /// Checkpoints kept, the newest ones (at least 1). Default 3.
    pub keep_checkpoints: usize,
    /// Include DDPG's replay buffer in checkpoints, so a resume continues with the same
    /// buffer (larger checkpoints). Default false.
    pub save_replay: bool,
    /// Shared secret every call must carry as `authorization: Bearer <token>`. At most one of
    /// `token`, `token_sha256` and `token_file`; with none, the environment's `GAIT_TOKEN`,
    /// else the file `GAIT_TOKEN_FILE` names, else calls are not authenticated (refused at
    /// start beyond loopback, see `allow_unauthenticated`). A run directory keeps its SHA-256
    /// digest (`token_sha256`), never the token. Default empty.
    pub token: String,
    /// The token's SHA-256 digest, 64 hexadecimal digits (`printf %s TOKEN | sha256sum`): the
    /// learner checks calls against it without knowing the token. Default empty.
    pub token_sha256: String,
    /// A file holding the token (surrounding whitespace trimmed), so that the config text
    /// holds no secret. Relative to this config file. Default none.
    pub token_file: Option<PathBuf>,
    /// Let a learner without a token listen beyond loopback (a warning is logged). Default
    /// false: such a start is refused.
    pub allow_unauthenticated: bool,
    /// PEM certificate chain of the service; with `tls_key` the service speaks TLS. Relative
    /// to this config file. Default none.
    pub tls_cert: Option<PathBuf>,
    /// PEM private key of the service (with `tls_cert`). Relative to this config file.
    /// Default none.
    pub tls_key: Option<PathBuf>,
    /// PEM certificate of the CA that signs clients' certificates: with it (and `tls_cert`),
    /// every client must present a certificate signed by this CA (mutual TLS), health probes
    /// included. Relative to this config file. Default none.
    pub tls_client_ca: Option<PathBuf>,
    /// Address of the Prometheus endpoint (`GET /metrics`); none serves no endpoint. Default
    /// none.
    pub metrics_listen: Option<SocketAddr>,
    /// Capacity of the queue between the service and the training loop, chunks: a full queue
    /// stops the service reading actors' streams (back-pressure). With PPO keep
    /// `max_queue_chunks × chunk_steps` well below `ppo.batch_steps`, or queued chunks grow
    /// older than `max_policy_lag` while the learner updates. Default 16.
    pub max_queue_chunks: usize,
    /// Seconds between progress lines and metrics rows. Default 2.
    pub progress_interval_s: f64,
}

impl Default for ExperimentSection {
    fn default() -> Self {
        Self {
            name: String::new(),
            scenario: DEFAULT_SCENARIO.into(),
            algorithm: AlgorithmKind::Ppo,
            seed: 0,
            envs_per_actor: 16,
            chunk_steps: 128,
            budget_env_steps: 0,
            budget_seconds: 0.0,
            device: DeviceChoice::Auto,
            learner_threads: 0,
            listen: SocketAddr::from(([127, 0, 0, 1], 50051)),
            checkpoint_every_updates: 50,
            checkpoint_every_seconds: 600.0,
            keep_checkpoints: 3,
            save_replay: false,
            token: String::new(),
            token_sha256: String::new(),
            token_file: None,
            allow_unauthenticated: false,
            tls_cert: None,
            tls_key: None,
            tls_client_ca: None,
            metrics_listen: None,
            max_queue_chunks: 16,
            progress_interval_s: 2.0,
        }
    }
}

/// Why an experiment config could not be used.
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
    /// Malformed TOML, an unknown key or a mistyped value.
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: String,
        /// What the parser says (line, key, expected).
        message: String,
    },
    /// A key has an unusable value.
    #[error("{key}: {message}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// Why.
        message: String,
    },
    /// A numeric key lies outside its range.
    #[error(transparent)]
    OutOfRange(#[from] OutOfRange),
    /// The scenario could not be read or built.
    #[error("experiment.scenario: {0}")]
    Scenario(String),
}

impl ExperimentConfig {
    /// Parses a config; `origin` names it in errors. Relative paths stay as written.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads a config file: an empty name becomes the file's stem, and relative scenario and
    /// TLS paths are resolved against the file's directory.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut config = Self::parse(&text, &path.display().to_string())?;
        if config.experiment.name.is_empty() {
            config.experiment.name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "experiment".into());
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let e = &mut config.experiment;
        if sim_core::task::scenario::builtin_scenario_text(&e.scenario).is_none() {
            let scenario = Path::new(&e.scenario);
            if scenario.is_relative() {
                e.scenario = base.join(scenario).display().to_string();
            }
        }
        let paths = [
            &mut e.tls_cert,
            &mut e.tls_key,
            &mut e.tls_client_ca,
            &mut e.token_file,
        ];
        for path in paths.into_iter().flatten() {
            if path.is_relative() {
                *path = base.join(&*path);
            }
        }
        config.validate()?;
        Ok(config)
    }

    /// Checks the values the parser cannot (ranges, pairs of keys, the algorithm's own); the
    /// error names the key, its value and the range it must lie in.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let e = &self.experiment;
        if e.name.is_empty()
            || e.name.contains(['/', '\\'])
            || e.name.starts_with('.')
            || e.name.chars().any(char::is_control)
        {
            return Err(ConfigError::Invalid {
                key: "experiment.name",
                message: "must be a plain file name (no '/', not starting with '.')".into(),
            });
        }
        e.check_ranges()?;
        e.check_auth()?;
        self.limits.validate()?;
        if e.envs_per_actor > self.limits.max_envs_per_actor {
            return Err(ConfigError::Invalid {
                key: "experiment.envs_per_actor",
                message: format!(
                    "= {}: expected at most limits.max_envs_per_actor = {}",
                    e.envs_per_actor, self.limits.max_envs_per_actor
                ),
            });
        }
        self.algorithm()
            .validate(&self.network)
            .map_err(|err| ConfigError::Invalid {
                key: "ppo / ddpg / network",
                message: err.to_string(),
            })
    }

    /// The algorithm with its section's hyper-parameters.
    pub fn algorithm(&self) -> AlgorithmConfig {
        match self.experiment.algorithm {
            AlgorithmKind::Ppo => AlgorithmConfig::Ppo(self.ppo.clone()),
            AlgorithmKind::Ddpg => AlgorithmConfig::Ddpg(self.ddpg.clone()),
        }
    }

    /// The digest of the token calls must carry, from the first of `experiment.token`,
    /// `experiment.token_sha256`, `experiment.token_file`, `GAIT_TOKEN` and the file of
    /// `GAIT_TOKEN_FILE` that is set (a token from the environment or a file with surrounding
    /// whitespace trimmed); `None` when none is (no authentication).
    pub fn token_digest(&self) -> Result<Option<TokenDigest>, ConfigError> {
        let e = &self.experiment;
        if !e.token.is_empty() {
            return Ok(Some(TokenDigest::of(&e.token)));
        }
        if !e.token_sha256.is_empty() {
            return TokenDigest::from_hex(&e.token_sha256)
                .map(Some)
                .ok_or_else(|| ConfigError::Invalid {
                    key: "experiment.token_sha256",
                    message: "expected 64 hexadecimal digits (a SHA-256 digest)".into(),
                });
        }
        if let Some(path) = &e.token_file {
            return read_token_file(path, "experiment.token_file").map(Some);
        }
        // Trimmed: a Kubernetes Secret made from a file keeps its final newline.
        let from_env = std::env::var(TOKEN_ENV).unwrap_or_default();
        if !from_env.trim().is_empty() {
            return Ok(Some(TokenDigest::of(from_env.trim())));
        }
        match std::env::var_os(TOKEN_FILE_ENV).filter(|p| !p.is_empty()) {
            Some(path) => read_token_file(Path::new(&path), TOKEN_FILE_ENV).map(Some),
            None => Ok(None),
        }
    }
}

/// The digest of the token in the file at `path` (surrounding whitespace trimmed); `source`
/// names where the path came from in errors.
fn read_token_file(path: &Path, source: &'static str) -> Result<TokenDigest, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Invalid {
        key: source,
        message: format!("reading the token file {}: {e}", path.display()),
    })?;
    let token = text.trim();
    if token.is_empty() {
        return Err(ConfigError::Invalid {
            key: source,
            message: format!("the token file {} is empty", path.display()),
        });
    }
    Ok(TokenDigest::of(token))
}

impl ExperimentSection {
    /// The numeric keys of `[experiment]`, each within its range.
    fn check_ranges(&self) -> Result<(), ConfigError> {
        within(
            "experiment.envs_per_actor",
            self.envs_per_actor,
            1..=MAX_ENVS_PER_ACTOR,
        )?;
        within(
            "experiment.chunk_steps",
            self.chunk_steps,
            1..=MAX_CHUNK_STEPS,
        )?;
        within(
            "experiment.budget_seconds",
            self.budget_seconds,
            0.0..=MAX_SECONDS,
        )?;
        off_or_within(
            "experiment.checkpoint_every_seconds",
            self.checkpoint_every_seconds,
            1.0..=MAX_SECONDS,
        )?;
        within(
            "experiment.keep_checkpoints",
            self.keep_checkpoints,
            1..=1000,
        )?;
        within("experiment.learner_threads", self.learner_threads, 0..=1024)?;
        within(
            "experiment.max_queue_chunks",
            self.max_queue_chunks,
            1..=65_536,
        )?;
        within(
            "experiment.progress_interval_s",
            self.progress_interval_s,
            0.1..=86_400.0,
        )?;
        Ok(())
    }

    /// The token and TLS keys: at most one token source, TLS files in pairs.
    fn check_auth(&self) -> Result<(), ConfigError> {
        let invalid = |key, message: &str| {
            Err(ConfigError::Invalid {
                key,
                message: message.into(),
            })
        };
        let sources = [
            !self.token.is_empty(),
            !self.token_sha256.is_empty(),
            self.token_file.is_some(),
        ];
        if sources.into_iter().filter(|&set| set).count() > 1 {
            return invalid(
                "experiment.token / token_sha256 / token_file",
                "give at most one of them",
            );
        }
        if !self.token_sha256.is_empty() && TokenDigest::from_hex(&self.token_sha256).is_none() {
            return invalid(
                "experiment.token_sha256",
                "expected 64 hexadecimal digits (a SHA-256 digest)",
            );
        }
        if self.tls_cert.is_some() != self.tls_key.is_some() {
            return invalid(
                "experiment.tls_cert / experiment.tls_key",
                "give both or neither",
            );
        }
        if self.tls_client_ca.is_some() && self.tls_cert.is_none() {
            return invalid(
                "experiment.tls_client_ca",
                "client certificates need TLS: give tls_cert and tls_key too",
            );
        }
        Ok(())
    }
}

/// Longest budget or checkpoint interval, s (about 31 years).
pub const MAX_SECONDS: f64 = 1e9;

/// Largest `envs_per_actor` and `limits.max_envs_per_actor`.
pub const MAX_ENVS_PER_ACTOR: u32 = 4096;

/// Largest `chunk_steps`.
pub const MAX_CHUNK_STEPS: u32 = 100_000;

/// A scenario as the learner uses it and sends it: the parsed config (paths resolved) and the
/// text and files actors rebuild it from.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedScenario {
    /// The parsed scenario, file paths absolute.
    pub config: ScenarioConfig,
    /// The scenario file's text.
    pub text: String,
    /// Files the scenario names (model, reference), by the path as written in the text, with
    /// their contents.
    pub files: Vec<(String, String)>,
}

impl ResolvedScenario {
    /// A built-in scenario by name, or a scenario file by path (its model and reference files
    /// are read too).
    pub fn load(source: &str) -> Result<Self, ConfigError> {
        if let Some(text) = sim_core::task::scenario::builtin_scenario_text(source) {
            return Self::from_text(text.to_string(), Path::new("."));
        }
        let path = Path::new(source);
        let text = std::fs::read_to_string(path).map_err(|e| {
            ConfigError::Scenario(format!(
                "{}: {e} (built-in scenarios: {})",
                path.display(),
                sim_core::task::builtin_scenarios().join(", ")
            ))
        })?;
        Self::from_text(text, path.parent().unwrap_or(Path::new(".")))
    }

    /// A scenario from its text; relative file paths in it are relative to `base`.
    pub fn from_text(text: String, base: &Path) -> Result<Self, ConfigError> {
        let mut config =
            ScenarioConfig::parse(&text, &base.join("scenario.toml").display().to_string())
                .map_err(|e| ConfigError::Scenario(e.to_string()))?;
        let mut files = Vec::new();
        for written in [&config.model.source, &config.reference.motion] {
            if !names_file(written) || files.iter().any(|(p, _): &(String, String)| p == written) {
                continue;
            }
            let relative = Path::new(written);
            if relative.is_relative()
                && relative
                    .components()
                    .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
            {
                return Err(ConfigError::Scenario(format!(
                    "'{written}': files a scenario names must lie in its directory or below \
                     (or be absolute paths)"
                )));
            }
            let full = base.join(relative);
            let contents = std::fs::read_to_string(&full)
                .map_err(|e| ConfigError::Scenario(format!("{}: {e}", full.display())))?;
            files.push((written.clone(), contents));
        }
        config.resolve_paths(base);
        Ok(Self {
            config,
            text,
            files,
        })
    }

    /// Builds the environment once, to check the scenario and read its sizes.
    pub fn build(&self) -> Result<sim_core::task::TaskEnv, ConfigError> {
        sim_core::task::TaskEnv::new(&self.config).map_err(|e| ConfigError::Scenario(e.to_string()))
    }
}

/// Whether a model source or motion names a file rather than a built-in (the rule of
/// [`ScenarioConfig::resolve_paths`]: it has an extension).
fn names_file(value: &str) -> bool {
    Path::new(value).extension().is_some()
}
