//! Rollouts: the spec's environments stepped in lockstep with the policy, assembled into one
//! `TrajectoryChunk` per env every `chunk_steps` steps.
//!
//! Chunks and versions: every env's chunk covers the same T = `chunk_steps` batch steps, and a
//! chunk holds actions of one policy version only. A new policy given mid-chunk
//! ([`Rollout::set_policy`]) waits and is adopted at the next chunk boundary, so every chunk
//! is full length and is tagged with the version that chose all its actions; the extra policy
//! lag is at most T steps. A chunk in progress when the rollout is dropped is discarded (its
//! run_id never continues, so the learner drops the partial episode).

use std::path::{Path, PathBuf};

use gait_proto::chunk::{ChunkLayout, ChunkOrigin, ChunkWriter, StepEnd, StepRecord};
use gait_proto::v1::exploration::Noise;
use gait_proto::v1::{
    Algorithm, EpisodeStats, ExperimentSpec, PolicyArchitecture, TrajectoryChunk,
};
use rand::RngExt;
use sim_core::task::{
    ActionSpace, ConfigError, Environment, EpisodeStatus, ScenarioConfig, ScenarioError, TaskEnv,
    VectorEnv,
};

use crate::exploration::{Exploration, ExplorationError};
use crate::policy::{PolicyError, PolicyNetwork};

/// Why a rollout could not be built or a policy not used.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    /// The experiment spec is incomplete or inconsistent.
    #[error("experiment spec: {0}")]
    Spec(String),
    /// The scenario TOML does not parse.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The scenario's environment could not be built.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A scenario file could not be written to the private directory.
    #[error("scenario file {path}: {source}")]
    File {
        /// Where it was written.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The exploration parameters are unusable.
    #[error(transparent)]
    Exploration(#[from] ExplorationError),
    /// A policy does not fit the environments or the exploration.
    #[error("policy version {version}: {message}")]
    Policy {
        /// Its version.
        version: u64,
        /// What does not fit.
        message: String,
    },
    /// A policy update does not fit the architecture.
    #[error(transparent)]
    Weights(#[from] PolicyError),
}

/// The checked parts of an experiment spec a rollout needs.
#[derive(Debug, Clone)]
pub struct RolloutSpec {
    /// The policy network's architecture.
    pub architecture: PolicyArchitecture,
    /// The exploration noise.
    pub noise: Noise,
    /// Steps per chunk (T ≥ 1).
    pub chunk_steps: usize,
}

impl RolloutSpec {
    /// Checks the spec: an architecture, T ≥ 1, an algorithm and its matching exploration
    /// (PPO: Gaussian, DDPG: Ornstein–Uhlenbeck).
    pub fn from_spec(spec: &ExperimentSpec) -> Result<Self, RolloutError> {
        let error = |m: &str| RolloutError::Spec(m.to_string());
        let architecture = spec
            .policy
            .clone()
            .ok_or_else(|| error("no policy architecture"))?;
        if spec.chunk_steps == 0 {
            return Err(error("chunk_steps is 0"));
        }
        let noise = spec
            .exploration
            .and_then(|e| e.noise)
            .ok_or_else(|| error("no exploration"))?;
        let fits = match spec.algorithm() {
            Algorithm::Ppo => matches!(noise, Noise::Gaussian(_)),
            Algorithm::Ddpg => matches!(noise, Noise::OrnsteinUhlenbeck(_)),
            Algorithm::Unspecified => return Err(error("algorithm unspecified")),
        };
        if !fits {
            return Err(RolloutError::Spec(format!(
                "exploration {noise:?} does not belong to {}",
                spec.algorithm().as_str_name()
            )));
        }
        Ok(Self {
            architecture,
            noise,
            chunk_steps: spec.chunk_steps as usize,
        })
    }
}

/// A private directory (mode 0700) under the system's temporary directory, removed on drop.
struct PrivateDir(PathBuf);

impl PrivateDir {
    fn create() -> std::io::Result<Self> {
        use std::os::unix::fs::DirBuilderExt;
        let mut rng = rand::rng();
        loop {
            let path = std::env::temp_dir().join(format!(
                "gait-actor-{}-{:016x}",
                std::process::id(),
                rng.random::<u64>()
            ));
            match std::fs::DirBuilder::new().mode(0o700).create(&path) {
                Ok(()) => return Ok(Self(path)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            }
        }
    }
}

impl Drop for PrivateDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Builds `envs` environments of the spec's scenario. The files the spec carries are written
/// to a private temporary directory (kept only while the environments load) and the scenario's
/// `model.source` / `reference.motion` are pointed at them where they equal a file's `path`.
pub fn build_environments(
    spec: &ExperimentSpec,
    envs: usize,
) -> Result<Vec<TaskEnv>, RolloutError> {
    let mut config = ScenarioConfig::parse(&spec.scenario_toml, "the learner's scenario")?;
    let _dir = if spec.files.is_empty() {
        None
    } else {
        let dir = PrivateDir::create().map_err(|source| RolloutError::File {
            path: std::env::temp_dir(),
            source,
        })?;
        for (k, file) in spec.files.iter().enumerate() {
            let name = Path::new(&file.path).file_name().ok_or_else(|| {
                RolloutError::Spec(format!("file path '{}' has no file name", file.path))
            })?;
            // The index keeps two files of the same name apart; the name keeps the extension
            // the loaders dispatch on.
            let path = dir.0.join(format!("{k}-{}", name.to_string_lossy()));
            std::fs::write(&path, &file.text).map_err(|source| RolloutError::File {
                path: path.clone(),
                source,
            })?;
            let written = path.display().to_string();
            let mut used = false;
            for value in [&mut config.model.source, &mut config.reference.motion] {
                if *value == file.path {
                    *value = written.clone();
                    used = true;
                }
            }
            if !used {
                tracing::warn!(path = %file.path, "the scenario does not name this spec file");
            }
        }
        Some(dir)
    };
    Ok(TaskEnv::batch(&config, envs)?)
}

/// Running sums of one env's episode.
#[derive(Debug, Clone)]
struct Episode {
    total_return: f64,
    length: u32,
    term_returns: Vec<f64>,
}

/// One env's chunk in assembly.
#[derive(Debug)]
struct EnvChunk {
    run_id: u64,
    sequence: u64,
    writer: ChunkWriter,
}

/// M environments, the policy acting in them and the chunks they produce.
pub struct Rollout {
    batch: VectorEnv<TaskEnv>,
    actor_id: u64,
    chunk_steps: usize,
    policy: PolicyNetwork,
    pending: Option<PolicyNetwork>,
    exploration: Exploration,
    space: ActionSpace,
    terms: usize,
    /// Current observations as f32, M × observation size.
    observations: Vec<f32>,
    /// Policy outputs, M × action size.
    outputs: Vec<f32>,
    /// Sampled (unclipped) actions, M × action size.
    actions: Vec<f32>,
    /// Actions in the environment's bounds, M × action size.
    env_actions: Vec<f64>,
    log_probs: Vec<Option<f32>>,
    /// One step's reward terms as f32.
    step_terms: Vec<f32>,
    /// A truncated step's cut observation as f32.
    cut_observation: Vec<f32>,
    episodes: Vec<Episode>,
    chunks: Vec<EnvChunk>,
    /// Steps of the chunk in progress.
    step: usize,
    /// Observation values that were not finite in f32 (recorded as 0).
    non_finite: u64,
}

/// f64 → f32 with non-finite results (simulator blow-ups, overflow) written as 0, counted.
fn to_f32(values: &[f64], out: &mut [f32], non_finite: &mut u64) {
    for (o, &v) in out.iter_mut().zip(values) {
        let x = v as f32;
        if x.is_finite() {
            *o = x;
        } else {
            *o = 0.0;
            *non_finite += 1;
        }
    }
}

impl Rollout {
    /// Builds `envs` environments of the spec (see [`build_environments`]), reset with the
    /// episode seeds of (experiment seed, actor id, env), each with a fresh random run_id, and
    /// `policy` acting (it must fit the environments and the spec's exploration).
    pub fn new(
        spec: &ExperimentSpec,
        envs: usize,
        policy: PolicyNetwork,
    ) -> Result<Self, RolloutError> {
        let checked = RolloutSpec::from_spec(spec)?;
        if envs == 0 {
            return Err(RolloutError::Spec("no environments to run".into()));
        }
        let batch = VectorEnv::new(
            build_environments(spec, envs)?,
            spec.experiment_seed,
            spec.actor_id,
        );
        let (obs, act) = (batch.observation_size(), batch.action_size());
        let arch = &checked.architecture;
        if (arch.observation_size as usize, arch.action_size as usize) != (obs, act) {
            return Err(RolloutError::Spec(format!(
                "the architecture has {} observations and {} actions, the scenario {obs} and \
                 {act}",
                arch.observation_size, arch.action_size
            )));
        }
        let exploration = Exploration::new(
            &checked.noise,
            envs,
            act,
            spec.experiment_seed,
            spec.actor_id,
        )?;
        let space = batch.envs()[0].action_space().clone();
        let terms = batch.envs()[0].reward_terms().len();
        let layout = ChunkLayout {
            observation_size: obs,
            action_size: act,
            reward_terms: terms,
            log_probs: exploration.is_gaussian(),
        };
        let mut rollout = Self {
            actor_id: spec.actor_id,
            chunk_steps: checked.chunk_steps,
            pending: None,
            exploration,
            space,
            terms,
            observations: vec![0.0; envs * obs],
            outputs: vec![0.0; envs * act],
            actions: vec![0.0; envs * act],
            env_actions: vec![0.0; envs * act],
            log_probs: vec![None; envs],
            step_terms: vec![0.0; terms],
            cut_observation: vec![0.0; obs],
            episodes: vec![
                Episode {
                    total_return: 0.0,
                    length: 0,
                    term_returns: vec![0.0; terms],
                };
                envs
            ],
            chunks: Vec::with_capacity(envs),
            step: 0,
            non_finite: 0,
            policy: rollout_policy(policy, obs, act)?,
            batch,
        };
        rollout.check_policy(&rollout.policy)?;
        to_f32(
            &rollout.batch.observations,
            &mut rollout.observations,
            &mut rollout.non_finite,
        );
        let mut rng = rand::rng();
        for i in 0..envs {
            let mut writer = ChunkWriter::new(layout, rollout.chunk_steps);
            writer.start(&rollout.observations[i * obs..(i + 1) * obs]);
            rollout.chunks.push(EnvChunk {
                run_id: rng.random(),
                sequence: 0,
                writer,
            });
        }
        Ok(rollout)
    }

    /// Number of environments.
    pub fn envs(&self) -> usize {
        self.batch.len()
    }

    /// The version of the policy acting now.
    pub fn policy_version(&self) -> u64 {
        self.policy.version()
    }

    /// Run id of each env (random, fixed for the rollout's life).
    pub fn run_ids(&self) -> Vec<u64> {
        self.chunks.iter().map(|c| c.run_id).collect()
    }

    /// Observation values recorded as 0 because they were not finite in f32, so far.
    pub fn non_finite_observations(&self) -> u64 {
        self.non_finite
    }

    /// Queues `policy` to act from the next chunk boundary on (replacing one queued earlier);
    /// it must fit the environments and the exploration.
    pub fn set_policy(&mut self, policy: PolicyNetwork) -> Result<(), RolloutError> {
        let policy = rollout_policy(
            policy,
            self.batch.observation_size(),
            self.batch.action_size(),
        )?;
        self.check_policy(&policy)?;
        self.pending = Some(policy);
        Ok(())
    }

    fn check_policy(&self, policy: &PolicyNetwork) -> Result<(), RolloutError> {
        if self.exploration.is_gaussian() && policy.log_std().is_none() {
            return Err(RolloutError::Policy {
                version: policy.version(),
                message: "Gaussian exploration needs the log_std tensor".into(),
            });
        }
        Ok(())
    }

    /// One step of every env: the policy on the current observations, exploration, the batch
    /// step, and the records; after the chunk's last step, one chunk per env (env order) is
    /// appended to `out`.
    pub fn step(&mut self, out: &mut Vec<TrajectoryChunk>) {
        if self.step == 0
            && let Some(policy) = self.pending.take()
        {
            self.policy = policy;
        }
        self.act();
        self.batch.step(&self.env_actions);
        to_f32(
            &self.batch.observations,
            &mut self.observations,
            &mut self.non_finite,
        );
        for i in 0..self.batch.len() {
            self.record(i);
        }
        self.step += 1;
        if self.step == self.chunk_steps {
            self.step = 0;
            self.finish_chunks(out);
        }
    }

    /// The policy and exploration on the current observations: the sampled actions, their
    /// log-probabilities and the actions in the environments' bounds.
    fn act(&mut self) {
        let act = self.batch.action_size();
        self.policy
            .forward(&self.observations, self.batch.len(), &mut self.outputs);
        let log_std = self.policy.log_std().unwrap_or(&[]);
        for i in 0..self.batch.len() {
            let row = i * act..(i + 1) * act;
            self.log_probs[i] = self.exploration.sample(
                i,
                &self.outputs[row.clone()],
                log_std,
                &mut self.actions[row.clone()],
            );
            self.space
                .from_normalized(&self.actions[row.clone()], &mut self.env_actions[row]);
        }
    }

    /// Env `i`'s step into its chunk and its episode's sums; a finished episode's summary too.
    fn record(&mut self, i: usize) {
        let (obs, act, terms) = (
            self.batch.observation_size(),
            self.batch.action_size(),
            self.terms,
        );
        let s = self.batch.steps[i];
        let row_terms = &self.batch.reward_terms[i * terms..(i + 1) * terms];
        for (f, &v) in self.step_terms.iter_mut().zip(row_terms) {
            *f = v as f32;
        }
        let episode = &mut self.episodes[i];
        episode.total_return += s.result.reward;
        episode.length += 1;
        for (sum, &v) in episode.term_returns.iter_mut().zip(row_terms) {
            *sum += v;
        }
        let ended = s.result.status.end_name();
        let end = match s.result.status {
            EpisodeStatus::Running => StepEnd::Running,
            EpisodeStatus::Truncated => {
                to_f32(
                    &self.batch.final_observations[i * obs..(i + 1) * obs],
                    &mut self.cut_observation,
                    &mut self.non_finite,
                );
                StepEnd::Truncated {
                    cut: &self.cut_observation,
                }
            }
            EpisodeStatus::Terminated(_) => StepEnd::Terminated,
        };
        let summary = ended.map(|end| {
            let summary = EpisodeStats {
                total_return: episode.total_return,
                length: episode.length,
                term_returns: episode.term_returns.clone(),
                end: end.to_string(),
            };
            episode.total_return = 0.0;
            episode.length = 0;
            episode.term_returns.fill(0.0);
            summary
        });
        if summary.is_some() {
            self.exploration.reset(i);
        }
        let step = StepRecord {
            action: &self.actions[i * act..(i + 1) * act],
            log_prob: self.log_probs[i],
            reward: s.result.reward as f32,
            reward_terms: &self.step_terms,
            end,
            next_observation: &self.observations[i * obs..(i + 1) * obs],
        };
        self.chunks[i].writer.push_step(&step, summary);
    }

    /// Every env's chunk, stamped with its origin, onto `out`; the next chunks start.
    fn finish_chunks(&mut self, out: &mut Vec<TrajectoryChunk>) {
        let obs = self.batch.observation_size();
        for (i, env) in self.chunks.iter_mut().enumerate() {
            out.push(env.writer.finish(ChunkOrigin {
                actor_id: self.actor_id,
                run_id: env.run_id,
                env_index: i as u32,
                sequence: env.sequence,
                policy_version: self.policy.version(),
            }));
            env.sequence += 1;
            env.writer.start(&self.observations[i * obs..(i + 1) * obs]);
        }
    }
}

/// `policy` if its sizes are the environments'.
fn rollout_policy(
    policy: PolicyNetwork,
    obs: usize,
    act: usize,
) -> Result<PolicyNetwork, RolloutError> {
    if (policy.observation_size(), policy.action_size()) != (obs, act) {
        return Err(RolloutError::Policy {
            version: policy.version(),
            message: format!(
                "{} observations and {} actions, the environments have {obs} and {act}",
                policy.observation_size(),
                policy.action_size()
            ),
        });
    }
    Ok(policy)
}
