//! The learning algorithms: PPO and DDPG on libtorch, behind one [`Algorithm`] interface the
//! gRPC service drives (ingest chunks, update when ready, broadcast the policy, checkpoint).
//!
//! Wire conventions shared with the actors (`gait.v1`): observations arrive raw and are
//! normalised with the learner's [`normalizer`]; actions are in normalised space [−1, 1]. PPO's
//! behaviour policy is a ~ N(μ(o), exp(log_std)) and its `log_probs` are
//! Σᵢ [−½((aᵢ − μᵢ)/σᵢ)² − log σᵢ − ½ log 2π] of the unclipped action; DDPG's is
//! clip(tanh output + Ornstein–Uhlenbeck noise, ±1). A chunk of T steps has T + 1 observation
//! rows (the last one follows the last step; after a done step the next row is the reset's) and
//! one truncated observation per truncated step, the state the horizon cut.

pub mod checkpoint;
pub mod config;
pub mod ddpg;
pub mod local;
pub mod networks;
pub mod normalizer;
pub mod optimizer;
pub mod ppo;
pub mod random;
pub mod replay;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use config::{Activation, AlgorithmConfig, DdpgConfig, NetworkConfig, PpoConfig};
use gait_proto::v1::{PolicyArchitecture, PolicyUpdate, TrajectoryChunk};

/// A learning algorithm as the learner service drives it.
pub trait Algorithm: Send {
    /// Takes a validated chunk (shapes already checked against the spec by the service).
    /// Returns [`Ingest::Accepted`], or [`Ingest::Stale`] when PPO's chunk is more than
    /// `max_policy_lag` versions old (counted, dropped).
    fn ingest(&mut self, chunk: &TrajectoryChunk) -> Ingest;
    /// Whether there is enough data for an update (PPO: `batch_steps` fresh steps; DDPG:
    /// `learning_starts` transitions and at least one gradient step of budget).
    fn ready(&self) -> bool;
    /// One update (PPO: epochs × minibatches over the batch, then the batch is cleared; DDPG: a
    /// block of gradient steps). Increments the policy version.
    fn update(&mut self) -> UpdateStats;
    /// The current policy version (0 before the first update).
    fn version(&self) -> u64;
    /// The current behaviour policy for the actors: `layers.<i>.weight` [out, in],
    /// `layers.<i>.bias` \[out\], PPO also `log_std` \[actions\]; and the observation normaliser.
    fn policy(&self) -> PolicyUpdate;
    /// The policy network's shape (PPO: Gaussian mean, `tanh_output` false; DDPG: true).
    fn architecture(&self) -> PolicyArchitecture;
    /// Writes everything needed to resume exactly into `dir`, an existing empty directory
    /// (file list in [`checkpoint`]); the replay buffer only with `include_replay`.
    fn save(&self, dir: &Path, include_replay: bool) -> Result<(), AlgoError>;
    /// Restores from a directory written by [`Self::save`] under the same configuration; the
    /// error names the file and what is wrong. On error the algorithm may be partly restored.
    fn load(&mut self, dir: &Path) -> Result<(), AlgoError>;
    /// Counters for metrics.
    fn counters(&self) -> Counters;
}

/// What [`Algorithm::ingest`] did with a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ingest {
    /// Kept for learning.
    Accepted {
        /// Environment steps of the chunk.
        steps: usize,
    },
    /// Dropped: the chunk's policy is too old.
    Stale {
        /// Learner version − chunk policy version.
        lag: u64,
    },
}

/// Counters since the start of the run (restored by [`Algorithm::load`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Counters {
    /// Environment steps of accepted chunks.
    pub steps_ingested: u64,
    /// Chunks accepted.
    pub chunks_accepted: u64,
    /// Chunks dropped as stale.
    pub stale_chunks: u64,
    /// Environment steps of the stale chunks.
    pub stale_steps: u64,
    /// Σ policy lag of accepted chunks, versions (the mean is [`Self::mean_policy_lag`]).
    pub policy_lag_sum: u64,
}

impl Counters {
    /// Mean policy lag of accepted chunks, versions (0 before any).
    pub fn mean_policy_lag(&self) -> f64 {
        if self.chunks_accepted == 0 {
            0.0
        } else {
            self.policy_lag_sum as f64 / self.chunks_accepted as f64
        }
    }

    fn accept(&mut self, steps: usize, lag: u64) -> Ingest {
        self.steps_ingested += steps as u64;
        self.chunks_accepted += 1;
        self.policy_lag_sum += lag;
        Ingest::Accepted { steps }
    }

    fn reject(&mut self, steps: usize, lag: u64) -> Ingest {
        self.stale_chunks += 1;
        self.stale_steps += steps as u64;
        Ingest::Stale { lag }
    }
}

/// What one update did.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateStats {
    /// Policy version after the update.
    pub version: u64,
    /// Transitions used (PPO: steps of the batch; DDPG: gradient steps × batch size).
    pub samples: usize,
    /// Optimiser steps taken.
    pub gradient_steps: usize,
    /// Wall time of the update, s.
    pub seconds: f64,
    /// Algorithm-specific diagnostics.
    pub losses: Losses,
}

/// Diagnostics of an update, averaged over its gradient steps.
#[derive(Debug, Clone, PartialEq)]
pub enum Losses {
    /// PPO.
    Ppo {
        /// Clipped surrogate loss.
        policy_loss: f64,
        /// ½ (V − R)².
        value_loss: f64,
        /// Entropy of the Gaussian policy, nats.
        entropy: f64,
        /// KL(old ‖ new) estimate mean((r − 1) − log r) (CleanRL's `approx_kl`).
        approx_kl: f64,
        /// Share of samples whose ratio left [1 − ε, 1 + ε].
        clip_fraction: f64,
        /// 1 − Var(R − V)/Var(R) of the value predictions before the update.
        explained_variance: f64,
        /// Mean policy standard deviation after the update, normalised action units.
        action_std: f64,
    },
    /// DDPG.
    Ddpg {
        /// Mean squared TD error of the critic.
        critic_loss: f64,
        /// −mean Q(o, μ(o)).
        actor_loss: f64,
        /// Mean Q of the sampled transitions.
        q_mean: f64,
    },
}

impl UpdateStats {
    /// The statistics as (name, value) pairs for metric files and logs.
    pub fn metrics(&self) -> Vec<(&'static str, f64)> {
        let mut metrics = vec![
            ("version", self.version as f64),
            ("samples", self.samples as f64),
            ("gradient_steps", self.gradient_steps as f64),
            ("update_seconds", self.seconds),
        ];
        match self.losses {
            Losses::Ppo {
                policy_loss,
                value_loss,
                entropy,
                approx_kl,
                clip_fraction,
                explained_variance,
                action_std,
            } => metrics.extend([
                ("policy_loss", policy_loss),
                ("value_loss", value_loss),
                ("entropy", entropy),
                ("approx_kl", approx_kl),
                ("clip_fraction", clip_fraction),
                ("explained_variance", explained_variance),
                ("action_std", action_std),
            ]),
            Losses::Ddpg {
                critic_loss,
                actor_loss,
                q_mean,
            } => metrics.extend([
                ("critic_loss", critic_loss),
                ("actor_loss", actor_loss),
                ("q_mean", q_mean),
            ]),
        }
        metrics
    }
}

/// Errors of configuration and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum AlgoError {
    /// A hyper-parameter out of range.
    #[error("invalid algorithm configuration: {0}")]
    Config(String),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
    /// A checkpoint file is missing, malformed or does not fit the configuration.
    #[error("{}: {message}", path.display())]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// The algorithm of `algorithm` for the given sizes, initialised from `seed`, computing on
/// `device`.
///
/// # Panics
/// When the configuration fails [`AlgorithmConfig::validate`] (check it when loading the
/// experiment) or a size is zero.
pub fn build(
    algorithm: AlgorithmConfig,
    network: &NetworkConfig,
    observation_size: usize,
    action_size: usize,
    seed: u64,
    device: tch::Device,
) -> Box<dyn Algorithm> {
    if let Err(e) = algorithm.validate(network) {
        panic!("{e}");
    }
    assert!(
        observation_size > 0 && action_size > 0,
        "observation and action sizes must be positive"
    );
    match algorithm {
        AlgorithmConfig::Ppo(config) => Box::new(ppo::Ppo::new(
            config,
            network.clone(),
            observation_size,
            action_size,
            seed,
            device,
        )),
        AlgorithmConfig::Ddpg(config) => Box::new(ddpg::Ddpg::new(
            config,
            network.clone(),
            observation_size,
            action_size,
            seed,
            device,
        )),
    }
}

/// The wire form of named f32 tensors (`gait.v1.Tensor`).
fn to_proto_tensors(named: &[(String, tch::Tensor)]) -> Vec<gait_proto::v1::Tensor> {
    named
        .iter()
        .map(|(name, t)| gait_proto::v1::Tensor {
            name: name.clone(),
            shape: t.size().iter().map(|&d| d as u32).collect(),
            data: to_vec_f32(t),
        })
        .collect()
}

/// The values of a tensor, flattened, as f32 on the CPU.
fn to_vec_f32(t: &tch::Tensor) -> Vec<f32> {
    let flat = t
        .detach()
        .to_device(tch::Device::Cpu)
        .to_kind(tch::Kind::Float)
        .reshape([-1]);
    Vec::<f32>::try_from(&flat).expect("a flat f32 tensor converts to Vec<f32>")
}

/// An f32 tensor [rows, cols] on `device` from row-major values.
fn matrix(values: &[f32], cols: usize, device: tch::Device) -> tch::Tensor {
    tch::Tensor::from_slice(values)
        .view([-1, cols as i64])
        .to_device(device)
}

/// Observation after step `t` for the value target: the truncated observation for a
/// truncated step (`truncated_index` counts the truncated steps before `t`), otherwise the next
/// row of `observations`.
fn next_observation(
    chunk: &TrajectoryChunk,
    observation_size: usize,
    t: usize,
    truncated_index: usize,
) -> &[f32] {
    if chunk.truncated[t] {
        &chunk.truncated_observations
            [truncated_index * observation_size..(truncated_index + 1) * observation_size]
    } else {
        &chunk.observations[(t + 1) * observation_size..(t + 2) * observation_size]
    }
}

/// The pre-step observation rows of a chunk (T rows; the final row is the next chunk's
/// first and is not counted twice by the normaliser).
fn step_observations(chunk: &TrajectoryChunk, observation_size: usize) -> &[f32] {
    &chunk.observations[..chunk.steps as usize * observation_size]
}

/// The policy architecture actors are told: sizes, hidden widths and activation of `network`,
/// with a tanh output (DDPG) or a linear Gaussian mean (PPO).
fn wire_architecture(
    observation_size: usize,
    action_size: usize,
    network: &NetworkConfig,
    tanh_output: bool,
) -> PolicyArchitecture {
    PolicyArchitecture {
        observation_size: observation_size as u32,
        action_size: action_size as u32,
        hidden: network.hidden.iter().map(|&h| h as u32).collect(),
        activation: network.activation.to_proto() as i32,
        tanh_output,
    }
}

/// The fields every algorithm's `state.json` has.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CommonState {
    format: u32,
    algorithm: String,
    observation_size: usize,
    action_size: usize,
    hidden: Vec<usize>,
    version: u64,
    counters: Counters,
    rng: random::RngState,
}

impl CommonState {
    /// Checks a loaded state against this algorithm's configuration.
    fn check(&self, dir: &Path, expected: &CommonState) -> Result<(), AlgoError> {
        checkpoint::expect_equal(dir, "format", &self.format, &checkpoint::FORMAT_VERSION)?;
        checkpoint::expect_equal(dir, "algorithm", &self.algorithm, &expected.algorithm)?;
        checkpoint::expect_equal(
            dir,
            "observation_size",
            &self.observation_size,
            &expected.observation_size,
        )?;
        checkpoint::expect_equal(dir, "action_size", &self.action_size, &expected.action_size)?;
        checkpoint::expect_equal(dir, "hidden", &self.hidden, &expected.hidden)
    }
}
