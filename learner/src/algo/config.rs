//! Hyper-parameters of the learning algorithms, as read from an experiment's TOML.
//!
//! Defaults are the study's (`shared/design/TASK.md`, "Training Hyper-parameters": 2 × 512 tanh;
//! PPO γ 0.995, policy lr 3e-4, value lr 1e-3, clip 0.2, GAE λ 0.95; DDPG for the torque model
//! γ 0.99, actor lr 3e-4, critic lr 3e-3, τ 0.001, batch 128, replay 50,000, Ornstein–Uhlenbeck
//! noise). Where the study gives no value the default is CleanRL's
//! (`ppo_continuous_action.py`, `ddpg_continuous_action.py`) or Stable-Baselines3's, and says so.
//!
//! In an experiment's TOML (see [`crate::config`]) these are the `[network]`, `[ppo]` and
//! `[ddpg]` tables; `experiment.algorithm` picks which of `[ppo]` and `[ddpg]` becomes the
//! [`AlgorithmConfig`]:
//!
//! ```toml
//! [experiment]
//! algorithm = "ppo"
//!
//! [network]
//! hidden = [64, 64]
//! activation = "tanh"
//!
//! [ppo]
//! gamma = 0.9
//! ```

use serde::Deserialize;

use super::AlgoError;
use crate::bounds::{OutOfRange, positive, within};

/// Clip of normalised observations, in standard deviations: Stable-Baselines3's `VecNormalize`
/// `clip_obs` and CleanRL's `TransformObservation(np.clip(obs, -10, 10))`.
pub const OBSERVATION_CLIP: f32 = 10.0;

/// Added to the running variance before the square root, so a constant observation component
/// gets a finite scale: std = √(var + 1e-8) (Stable-Baselines3's `VecNormalize` epsilon).
pub const VARIANCE_EPSILON: f64 = 1e-8;

/// Range of PPO's `log_std`, enforced after every optimiser step: σ in [e⁻²⁰, e²] ≈
/// [2·10⁻⁹, 7.4] normalised action units (Stable-Baselines3's and CleanRL's SAC bounds
/// `LOG_STD_MIN` −20, `LOG_STD_MAX` 2). A σ above 7 spreads most draws beyond the [−1, 1] the
/// environments clip to; one below 10⁻⁸ is deterministic in f32. The range makes the
/// behaviour log-probabilities the actors report boundable (see `wire::validate`).
pub const LOG_STD_RANGE: (f64, f64) = (-20.0, 2.0);

/// Hidden-layer nonlinearity of every network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// Hyperbolic tangent (the study's, and CleanRL's PPO).
    Tanh,
    /// Rectified linear unit (CleanRL's and Stable-Baselines3's DDPG).
    Relu,
}

/// The multilayer perceptrons: policy, value function and (unless
/// [`DdpgConfig::critic_hidden`] says otherwise) the DDPG critic.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    /// Width of each hidden layer, units. Default [512, 512] (the study's network-size study:
    /// {512, 512} best of five).
    pub hidden: Vec<usize>,
    /// Hidden nonlinearity. Default tanh (the study).
    pub activation: Activation,
    /// Whether the untrained policy's mean action is the environment's rest action
    /// ([`sim_core::task::ActionSpace::rest`]: muscle excitations at the episode's initial
    /// activation, 0.05) rather than the middle of every range (excitation 0.5, every muscle
    /// co-contracting from the first step). Set through the output layer's bias; PD targets
    /// and torques rest mid-range either way. Default false: a 30-min muscle walk started at
    /// rest spent no less (README, batch G). A resumed run keeps its weights.
    pub start_at_rest: bool,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        Self {
            hidden: vec![512, 512],
            activation: Activation::Tanh,
            start_at_rest: false,
        }
    }
}

/// Proximal policy optimisation with a clipped surrogate, GAE, a state-independent Gaussian
/// policy and a separate value network (CleanRL's `ppo_continuous_action.py`), learning from
/// the actors' behaviour log-probabilities.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Discount factor per step. Default 0.995 (the study, PPO muscle model).
    pub gamma: f64,
    /// GAE λ. Default 0.95 (the study).
    pub gae_lambda: f64,
    /// Clip ε of the probability ratio. Default 0.2 (the study).
    pub clip: f64,
    /// Adam learning rate of the policy (mean network and `log_std`). Default 3e-4 (the study).
    pub policy_lr: f64,
    /// Adam learning rate of the value network. Default 1e-3 (the study).
    pub value_lr: f64,
    /// Passes over each batch. Default 10 (CleanRL `update_epochs`, SB3 `n_epochs`).
    pub epochs: usize,
    /// Steps per minibatch (the last one of an epoch may be smaller). Default 256
    /// (gait-rl: 16 minibatches of the default batch).
    pub minibatch_size: usize,
    /// Fresh environment steps per update, summed over all actors. Default 4096 (gait-rl:
    /// e.g. 32 environments × 128 steps).
    pub batch_steps: usize,
    /// Weight of the entropy bonus. Default 0.0 (CleanRL `ent_coef`).
    pub entropy_coef: f64,
    /// Weight of the value loss ½(V − R)². Default 0.5 (CleanRL `vf_coef`); with separate
    /// networks and optimisers it only matters through Adam's ε and gradient clipping.
    pub value_coef: f64,
    /// Largest L2 norm of each network's gradient (policy and value clipped separately).
    /// Default 0.5 (CleanRL `max_grad_norm`).
    pub max_grad_norm: f64,
    /// Chunks whose policy version is more than this many versions behind the learner are
    /// dropped and counted, versions: the hard bound on staleness. Default 8 (gait-rl
    /// decision: with [`Self::vtrace`] the chunks a few versions old that queue behind a busy
    /// learner are corrected, not dropped; README, "Learner throughput").
    pub max_policy_lag: u64,
    /// Correct chunks acted by an older policy with V-trace (Espeholt et al. 2018, IMPALA;
    /// Sample Factory's APPO): truncated importance weights of the current policy against the
    /// behaviour log-probabilities in the value targets and the advantages
    /// ([`super::ppo::vtrace_gae`]); on fresh data it is GAE. Default true.
    pub vtrace: bool,
    /// V-trace's ρ̄, the truncation of the importance weight on each step's TD error.
    /// Default 1.0 (Espeholt et al. 2018).
    pub vtrace_rho_clip: f64,
    /// V-trace's c̄, the truncation of the importance weights in the traces (times λ).
    /// Default 1.0 (Espeholt et al. 2018).
    pub vtrace_c_clip: f64,
    /// Initial log standard deviation of the Gaussian policy in normalised action space.
    /// Default −0.5, σ ≈ 0.61 (gait-rl decision; CleanRL starts at 0).
    pub initial_log_std: f64,
    /// Standardise advantages within each minibatch. Default true (CleanRL `norm_adv`).
    pub normalize_advantages: bool,
    /// Normalise observations by running mean and variance. Default true (CleanRL's
    /// `NormalizeObservation`).
    pub normalize_observations: bool,
    /// Largest KL divergence, nats, of the policy from the learner's own policy before the
    /// update: an update stops (skipping the rest of its epochs) at the first minibatch whose
    /// approximate KL exceeds 1.5 × `target_kl` (Stable-Baselines3's `target_kl` rule; CleanRL's
    /// `--target-kl`, checked after each epoch). Measured against the learner's policy, not the
    /// actors' older one, so policy lag does not stop an update. Default `None`, no limit
    /// (SB3's and CleanRL's default).
    pub target_kl: Option<f64>,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.995,
            gae_lambda: 0.95,
            clip: 0.2,
            policy_lr: 3e-4,
            value_lr: 1e-3,
            epochs: 10,
            minibatch_size: 256,
            batch_steps: 4096,
            entropy_coef: 0.0,
            value_coef: 0.5,
            max_grad_norm: 0.5,
            max_policy_lag: 8,
            vtrace: true,
            vtrace_rho_clip: 1.0,
            vtrace_c_clip: 1.0,
            initial_log_std: -0.5,
            normalize_advantages: true,
            normalize_observations: true,
            target_kl: None,
        }
    }
}

/// Deep deterministic policy gradient (Lillicrap et al. 2016; CleanRL's
/// `ddpg_continuous_action.py`) with a replay buffer, target networks and Ornstein–Uhlenbeck
/// exploration in the actors.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdpgConfig {
    /// Discount factor per step. Default 0.99 (the study, torque model; 0.995 for muscles).
    pub gamma: f64,
    /// Adam learning rate of the actor. Default 3e-4 (the study, torque; 4e-4 for muscles).
    pub actor_lr: f64,
    /// Adam learning rate of the critic. Default 3e-3 (the study, torque; 4e-3 for muscles).
    pub critic_lr: f64,
    /// Polyak factor of the target networks per gradient step. Default 0.001 (the study).
    pub tau: f64,
    /// Transitions per gradient step. Default 128 (the study).
    pub batch_size: usize,
    /// Transitions kept, the oldest replaced first. Default 50,000 (the study).
    pub replay_capacity: usize,
    /// Transitions in the replay buffer before the first gradient step. Default 10,000
    /// (Stable-Baselines3 zoo's usual `learning_starts`).
    pub learning_starts: usize,
    /// Gradient steps per environment step received once learning has started. Default 1.0
    /// (SB3 `train_freq` 1, `gradient_steps` 1).
    pub updates_per_step: f64,
    /// Mean-reversion rate θ of the actors' Ornstein–Uhlenbeck noise per step (x ← x − θx +
    /// σ·N(0, 1)). Default 0.15 (Lillicrap et al. 2016).
    pub ou_theta: f64,
    /// Scale σ of the Ornstein–Uhlenbeck noise per step, normalised action units. Default 0.2
    /// (Lillicrap et al. 2016).
    pub ou_sigma: f64,
    /// Uniform-random steps per actor environment before it follows the policy. Default 0.
    pub random_steps: u32,
    /// Normalise observations by running mean and variance. Default true (gait-rl: the gait
    /// observations span accelerations of thousands and phases in [0, 1]).
    pub normalize_observations: bool,
    /// Hidden widths of the critic, units; `None` uses [`NetworkConfig::hidden`].
    pub critic_hidden: Option<Vec<usize>>,
    /// Two critics, each trained on the TD target with the smaller of the two target critics'
    /// Q (clipped double Q-learning); the actor follows the first. One of TD3's three changes to
    /// DDPG against the critic's overestimation (Fujimoto, van Hoof & Meger 2018, "Addressing
    /// function approximation error in actor-critic methods", ICML; CleanRL's
    /// `td3_continuous_action.py`). Default false (the study's DDPG).
    pub twin_critics: bool,
    /// Standard deviation of the Gaussian noise added to the target actor's action in the TD
    /// target, normalised action units, clipped at ±`target_noise_clip` and the action kept in
    /// [−1, 1] (TD3's target policy smoothing: 0.2). Default 0 (DDPG).
    pub target_policy_noise: f64,
    /// Clip of the target policy noise, normalised action units. Default 0.5 (TD3).
    pub target_noise_clip: f64,
    /// Critic steps per actor step and target-network update (TD3's delayed policy updates:
    /// 2). Default 1 (DDPG).
    pub policy_delay: usize,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            actor_lr: 3e-4,
            critic_lr: 3e-3,
            tau: 0.001,
            batch_size: 128,
            replay_capacity: 50_000,
            learning_starts: 10_000,
            updates_per_step: 1.0,
            ou_theta: 0.15,
            ou_sigma: 0.2,
            random_steps: 0,
            normalize_observations: true,
            critic_hidden: None,
            twin_critics: false,
            target_policy_noise: 0.0,
            target_noise_clip: 0.5,
            policy_delay: 1,
        }
    }
}

/// Which algorithm learns, with its hyper-parameters (`experiment.algorithm` with the `[ppo]`
/// or `[ddpg]` table).
#[derive(Debug, Clone, PartialEq)]
pub enum AlgorithmConfig {
    /// Proximal policy optimisation.
    Ppo(PpoConfig),
    /// Deep deterministic policy gradient.
    Ddpg(DdpgConfig),
}

impl Default for AlgorithmConfig {
    fn default() -> Self {
        Self::Ppo(PpoConfig::default())
    }
}

impl AlgorithmConfig {
    /// Whether the actors send each action's behaviour log-probability (PPO's Gaussian
    /// exploration; DDPG's Ornstein–Uhlenbeck noise has none it needs).
    pub fn behaviour_log_probs(&self) -> bool {
        match self {
            Self::Ppo(_) => true,
            Self::Ddpg(_) => false,
        }
    }

    /// Checks every value's range; the error names the key, the value and the allowed range.
    pub fn validate(&self, network: &NetworkConfig) -> Result<(), AlgoError> {
        self.check_ranges(network)
            .map_err(|e| AlgoError::Config(e.to_string()))?;
        if let Self::Ddpg(c) = self
            && c.learning_starts > c.replay_capacity
        {
            return Err(AlgoError::Config(format!(
                "ddpg.learning_starts = {}: expected at most ddpg.replay_capacity = {}",
                c.learning_starts, c.replay_capacity
            )));
        }
        Ok(())
    }

    fn check_ranges(&self, network: &NetworkConfig) -> Result<(), OutOfRange> {
        layer_widths("network.hidden", &network.hidden)?;
        match self {
            Self::Ppo(c) => {
                within("ppo.gamma", c.gamma, 0.0..=1.0)?;
                within("ppo.gae_lambda", c.gae_lambda, 0.0..=1.0)?;
                positive("ppo.clip", c.clip, 10.0)?;
                positive("ppo.policy_lr", c.policy_lr, 1.0)?;
                positive("ppo.value_lr", c.value_lr, 1.0)?;
                within("ppo.epochs", c.epochs, 1..=1000)?;
                within("ppo.minibatch_size", c.minibatch_size, 1..=MAX_BATCH)?;
                within("ppo.batch_steps", c.batch_steps, 1..=MAX_BATCH)?;
                within("ppo.entropy_coef", c.entropy_coef, -10.0..=10.0)?;
                within("ppo.value_coef", c.value_coef, 0.0..=1e3)?;
                positive("ppo.max_grad_norm", c.max_grad_norm, 1e6)?;
                within("ppo.max_policy_lag", c.max_policy_lag, 0..=1_000_000)?;
                positive("ppo.vtrace_rho_clip", c.vtrace_rho_clip, 1e3)?;
                positive("ppo.vtrace_c_clip", c.vtrace_c_clip, 1e3)?;
                if let Some(target_kl) = c.target_kl {
                    positive("ppo.target_kl", target_kl, 1e3)?;
                }
                within(
                    "ppo.initial_log_std",
                    c.initial_log_std,
                    LOG_STD_RANGE.0..=LOG_STD_RANGE.1,
                )
            }
            Self::Ddpg(c) => {
                within("ddpg.gamma", c.gamma, 0.0..=1.0)?;
                positive("ddpg.actor_lr", c.actor_lr, 1.0)?;
                positive("ddpg.critic_lr", c.critic_lr, 1.0)?;
                positive("ddpg.tau", c.tau, 1.0)?;
                within("ddpg.batch_size", c.batch_size, 1..=MAX_BATCH)?;
                within("ddpg.replay_capacity", c.replay_capacity, 1..=MAX_REPLAY)?;
                within("ddpg.updates_per_step", c.updates_per_step, 0.0..=1e3)?;
                // The noise x ← (1 − θ)x + σ·N(0, 1) is stable for θ in (0, 2).
                positive("ddpg.ou_theta", c.ou_theta, 2.0)?;
                if c.ou_theta >= 2.0 {
                    return Err(OutOfRange {
                        key: "ddpg.ou_theta",
                        value: c.ou_theta.to_string(),
                        expected: "a value in (0, 2) (stable Ornstein–Uhlenbeck noise)".into(),
                    });
                }
                within("ddpg.ou_sigma", c.ou_sigma, 0.0..=1e3)?;
                if let Some(hidden) = &c.critic_hidden {
                    layer_widths("ddpg.critic_hidden", hidden)?;
                }
                within(
                    "ddpg.target_policy_noise",
                    c.target_policy_noise,
                    0.0..=10.0,
                )?;
                positive("ddpg.target_noise_clip", c.target_noise_clip, 10.0)?;
                within("ddpg.policy_delay", c.policy_delay, 1..=1000)
            }
        }
    }
}

/// Largest PPO batch, minibatch and DDPG batch, samples.
const MAX_BATCH: usize = 10_000_000;
/// Largest DDPG replay buffer, transitions.
const MAX_REPLAY: usize = 100_000_000;
/// Most hidden layers, and widest one.
const MAX_LAYERS: usize = 64;
const MAX_WIDTH: usize = 65_536;
/// Most weights between hidden layers (Σ widthᵢ × widthᵢ₊₁): 10⁸ f32 are 400 MB, with Adam's
/// two moments 1.2 GB per network. The study's largest, 1024 × 512, has 0.5 M.
const MAX_HIDDEN_WEIGHTS: usize = 100_000_000;

/// Hidden layers: at most [`MAX_LAYERS`], each of 1 to [`MAX_WIDTH`] units, with at most
/// [`MAX_HIDDEN_WEIGHTS`] weights between them (a network the learner's memory holds).
fn layer_widths(key: &'static str, hidden: &[usize]) -> Result<(), OutOfRange> {
    within(key, hidden.len(), 0..=MAX_LAYERS).map_err(|e| OutOfRange {
        expected: format!("at most {MAX_LAYERS} layers"),
        value: format!("{} layers", e.value),
        ..e
    })?;
    hidden
        .iter()
        .try_for_each(|&width| within(key, width, 1..=MAX_WIDTH))?;
    let weights: usize = hidden.windows(2).map(|pair| pair[0] * pair[1]).sum();
    within(key, weights, 0..=MAX_HIDDEN_WEIGHTS).map_err(|e| OutOfRange {
        expected: format!("at most {MAX_HIDDEN_WEIGHTS} weights between hidden layers"),
        value: format!("{} weights", e.value),
        ..e
    })
}
