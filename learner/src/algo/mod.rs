//! The learning algorithms: PPO and DDPG on libtorch, behind one [`Algorithm`] interface the
//! training loop drives (ingest trajectories, update when ready, publish the policy,
//! checkpoint). They see only the learner's domain types ([`Trajectory`],
//! [`PolicySnapshot`]); [`crate::wire`] converts to and from `gait.v1`.
//!
//! Conventions shared with the actors: observations arrive raw and are normalised with the
//! learner's [`normalizer`]; actions are in normalised space [−1, 1]. PPO's behaviour policy is
//! a ~ N(μ(o), exp(log_std)) with the log-probability of the unclipped action; DDPG's is
//! clip(tanh output + Ornstein–Uhlenbeck noise, ±1). The trajectory layout is
//! `gait_proto::chunk`'s.

pub mod checkpoint;
pub mod config;
pub mod ddpg;
pub mod networks;
pub mod normalizer;
pub mod optimizer;
pub mod policy;
pub mod ppo;
pub mod random;
pub mod replay;

#[cfg(test)]
mod non_finite_tests;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use config::{Activation, AlgorithmConfig, DdpgConfig, NetworkConfig, PpoConfig};
pub use policy::{NamedTensor, NormalizerSnapshot, PolicyShape, PolicySnapshot};

use crate::trajectory::Trajectory;

/// A learning algorithm as the training loop drives it.
pub trait Algorithm: Send {
    /// Takes a checked trajectory. Returns [`Ingest::Accepted`], or [`Ingest::Stale`] when
    /// PPO's trajectory is more than `max_policy_lag` versions old (dropped); either way with
    /// its policy lag, which the training loop counts.
    fn ingest(&mut self, trajectory: Trajectory) -> Ingest;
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
    fn policy(&self) -> PolicySnapshot;
    /// The policy network's shape (PPO: Gaussian mean, `tanh_output` false; DDPG: true).
    fn architecture(&self) -> PolicyShape;
    /// Centres the policy's actions on `normalized` (one value per action, in [−1, 1]) by
    /// adding to its output layer's bias what moves a zero output there: PPO adds `normalized`
    /// to a zero bias, so its Gaussian mean is `normalized` up to the output weights'
    /// orthogonal gain of 0.01; DDPG adds atanh(`normalized`) under its tanh. A 0 changes
    /// nothing. Meant for a fresh algorithm, before its first update.
    fn centre_actions_on(&mut self, normalized: &[f64]);
    /// Writes everything needed to resume exactly into `dir`, an existing empty directory
    /// (file list in [`checkpoint`]); the replay buffer only with `include_replay`.
    fn save(&self, dir: &Path, include_replay: bool) -> Result<(), AlgoError>;
    /// Restores from a directory written by [`Self::save`] under the same configuration; the
    /// error names the file and what is wrong. On error the algorithm may be partly restored.
    fn load(&mut self, dir: &Path) -> Result<(), AlgoError>;
}

/// What [`Algorithm::ingest`] did with a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ingest {
    /// Kept for learning.
    Accepted {
        /// Environment steps of the trajectory.
        steps: usize,
        /// Algorithm version − the trajectory's policy version.
        lag: u64,
    },
    /// Dropped: the trajectory's policy is too old.
    Stale {
        /// Environment steps of the trajectory.
        steps: usize,
        /// Algorithm version − the trajectory's policy version.
        lag: u64,
    },
}

impl Ingest {
    /// The trajectory's policy lag, versions.
    pub fn lag(self) -> u64 {
        match self {
            Self::Accepted { lag, .. } | Self::Stale { lag, .. } => lag,
        }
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
    /// Gradient steps skipped because their loss or gradients were not finite (nothing moved;
    /// DDPG: a critic step that was taken stays).
    pub skipped_gradient_steps: usize,
    /// Wall time of the update, s.
    pub seconds: f64,
    /// Where that time went.
    pub phases: UpdatePhases,
    /// Algorithm-specific diagnostics.
    pub losses: Losses,
}

/// Wall time of an update by phase, s (libtorch's CPU kernels are synchronous, so the clock
/// around them is their cost; on a GPU launches are asynchronous and the time shows where the
/// host waited). The rest of [`UpdateStats::seconds`] is statistics and bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdatePhases {
    /// Assembling inputs: PPO's value (and policy) pass, GAE or V-trace, normalisation and
    /// the per-epoch shuffle; DDPG's replay sampling and normalisation.
    pub batch_s: f64,
    /// Losses and their backward passes.
    pub forward_backward_s: f64,
    /// Gradient clipping, the Adam steps and (DDPG) the target networks' Polyak update.
    pub optimizer_s: f64,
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
        /// KL(old ‖ new) estimate mean((r − 1) − log r) (CleanRL's `approx_kl`), with the
        /// learner's policy before the update as the old one, nats.
        approx_kl: f64,
        /// The same estimate against the actors' behaviour policy (the one the clipped ratio
        /// is taken against): `approx_kl` plus what policy lag adds, nats.
        behaviour_kl: f64,
        /// 1 when the update stopped early at `ppo.target_kl`, else 0.
        stopped_at_target_kl: f64,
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
            ("skipped_gradient_steps", self.skipped_gradient_steps as f64),
            ("update_seconds", self.seconds),
            ("batch_seconds", self.phases.batch_s),
            ("forward_backward_seconds", self.phases.forward_backward_s),
            ("optimizer_seconds", self.phases.optimizer_s),
        ];
        match self.losses {
            Losses::Ppo {
                policy_loss,
                value_loss,
                entropy,
                approx_kl,
                behaviour_kl,
                stopped_at_target_kl,
                clip_fraction,
                explained_variance,
                action_std,
            } => metrics.extend([
                ("policy_loss", policy_loss),
                ("value_loss", value_loss),
                ("entropy", entropy),
                ("approx_kl", approx_kl),
                ("behaviour_kl", behaviour_kl),
                ("stopped_at_target_kl", stopped_at_target_kl),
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
    /// A tensor to be saved or loaded holds a NaN or an infinity: refused, never written or
    /// restored.
    #[error("{}: tensor {tensor} holds a non-finite value", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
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

/// Named libtorch tensors as plain f32 data (the published policy).
fn named_tensors(named: &[(String, tch::Tensor)]) -> Vec<NamedTensor> {
    named
        .iter()
        .map(|(name, t)| NamedTensor {
            name: name.clone(),
            shape: t.size().iter().map(|&d| d as usize).collect(),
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

/// The fields every algorithm's `state.json` has.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CommonState {
    format: u32,
    algorithm: String,
    observation_size: usize,
    action_size: usize,
    hidden: Vec<usize>,
    version: u64,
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
