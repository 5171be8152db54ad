//! Proximal policy optimisation (Schulman et al. 2017) for continuous actions, following
//! CleanRL's `ppo_continuous_action.py`: separate policy-mean and value MLPs (orthogonal init,
//! gain √2 hidden, 0.01 policy head, 1 value head), a state-independent `log_std`, GAE, the
//! clipped surrogate with per-minibatch advantage standardisation, an unclipped value loss and
//! gradient-norm clipping. The "old" policy is the actors' behaviour log-probability, so the
//! ratio of chunks a few versions old (up to `max_policy_lag`) is taken against the policy
//! that acted; their advantages and value targets are V-trace-corrected ([`vtrace_gae`],
//! as in IMPALA and Sample Factory's APPO), which on fresh chunks is GAE.
//!
//! An update gathers the batch once per epoch in the epoch's random order and steps on
//! contiguous views of it (no per-minibatch index or copy); the optimiser works in place
//! ([`super::optimizer`]); [`crate::algo::UpdatePhases`] says where the time went.
//!
//! The approximate KL is measured against the learner's own policy before the update (its
//! log-probabilities of the batch's actions, from the same pass as the values), so it says how
//! far one update moved the policy whatever the chunks' lag; `ppo.target_kl` stops an update
//! there as Stable-Baselines3 does. The KL against the behaviour policy is reported beside it.
//!
//! Gait-rl differences from CleanRL: the policy and value networks have their own Adam (the
//! study's separate learning rates) and their gradients are clipped separately; observations
//! are normalised by the learner (see [`super::normalizer`]) instead of a wrapper in the actor;
//! no learning-rate annealing (the learner does not know the run's length in updates).

use std::f64::consts::PI;
use std::path::Path;
use std::time::Instant;

use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

use super::checkpoint::{self, error};
use super::config::{LOG_STD_RANGE, NetworkConfig, PpoConfig};
use super::networks::{Init, Mlp};
use super::normalizer::ObservationNormalizer;
use super::optimizer::{Adam, is_steppable};
use super::random::{self, RngState};
use super::{
    AlgoError, Algorithm, CommonState, Ingest, Losses, PolicyShape, PolicySnapshot, UpdatePhases,
    UpdateStats, matrix, named_tensors, to_vec_f32,
};
use crate::trajectory::{Trajectory, TrajectoryParts};

mod batch;

use batch::Batch;

/// Name of the policy's log standard deviation tensor (wire and checkpoint).
pub const LOG_STD: &str = "log_std";

/// What one chunk's advantages and value targets are computed from, each of length T
/// (`values` T + 1).
#[derive(Debug, Clone, Copy)]
pub struct ChunkValues<'a> {
    /// Reward of each step.
    pub rewards: &'a [f32],
    /// V(observations\[t\]) for t = 0..=T (the last bootstraps the chunk end).
    pub values: &'a [f32],
    /// Whether each step ended its episode by termination (no bootstrap).
    pub terminated: &'a [bool],
    /// Whether each step ended its episode by truncation (bootstrapped from its cut state).
    pub truncated: &'a [bool],
    /// V of each truncated step's cut state, in order.
    pub truncated_values: &'a [f32],
}

/// Generalised advantage estimates and value targets of one chunk (Schulman et al. 2016):
/// [`vtrace_gae`] of an on-policy chunk (every importance weight 1). Returns
/// (advantages, returns = A + V), each of length T.
pub fn gae(chunk: ChunkValues<'_>, gamma: f64, lambda: f64) -> (Vec<f32>, Vec<f32>) {
    let on_policy = vec![0.0; chunk.rewards.len()];
    vtrace_gae(chunk, &on_policy, gamma, lambda, (1.0, 1.0))
}

/// Advantages and value targets of one chunk acted by an older policy: V-trace (Espeholt et
/// al. 2018) with GAE's λ in the traces.
///
/// With V'_t the value of the state after step t (0 after a terminated step,
/// `truncated_values[k]` after the k-th truncated one, `values[t + 1]` otherwise),
/// δ_t = r_t + γ·V'_t − V(o_t), the importance weight w_t = exp(`log_ratios[t]`) of the
/// current policy against the behaviour policy, ρ_t = min(ρ̄, w_t) and c_t = λ·min(c̄, w_t)
/// (`clips` = (ρ̄, c̄)), and Â the V-trace correction cut after every done step:
///
/// - value target v_t = V(o_t) + Â_t with Â_t = ρ_t·δ_t + γ·c_t·Â_{t+1} (V-trace's v_s);
/// - advantage A_t = δ_t + γ·c_t·Â_{t+1}: the step's own weight is left to PPO's clipped
///   ratio (which carries π/μ of step t), later steps are corrected by the truncated traces.
///
/// On-policy (every w = 1, ρ̄, c̄ ≥ 1) both are GAE(λ)'s: Â = A = Σ (γλ)ᵏ δ_{t+k}.
/// Returns (advantages, value targets), each of length T.
pub fn vtrace_gae(
    chunk: ChunkValues<'_>,
    log_ratios: &[f32],
    gamma: f64,
    lambda: f64,
    clips: (f64, f64),
) -> (Vec<f32>, Vec<f32>) {
    let steps = chunk.rewards.len();
    assert_eq!(chunk.values.len(), steps + 1, "values need T + 1 entries");
    assert_eq!(log_ratios.len(), steps, "one log ratio per step");
    // Value of the state after each step, as the target sees it.
    let mut next_values = Vec::with_capacity(steps);
    let mut k = 0;
    for t in 0..steps {
        let next = if chunk.truncated[t] {
            k += 1;
            f64::from(chunk.truncated_values[k - 1])
        } else {
            f64::from(chunk.values[t + 1])
        };
        next_values.push(if chunk.terminated[t] { 0.0 } else { next });
    }
    assert_eq!(
        k,
        chunk.truncated_values.len(),
        "one truncated value per truncated step"
    );
    let mut advantages = vec![0.0f32; steps];
    let mut targets = vec![0.0f32; steps];
    let mut next_correction = 0.0f64;
    for t in (0..steps).rev() {
        if chunk.terminated[t] || chunk.truncated[t] {
            next_correction = 0.0;
        }
        let weight = f64::from(log_ratios[t]).exp();
        let (rho, c) = (weight.min(clips.0), lambda * weight.min(clips.1));
        let value = f64::from(chunk.values[t]);
        let delta = f64::from(chunk.rewards[t]) + gamma * next_values[t] - value;
        let trace = gamma * c * next_correction;
        advantages[t] = (delta + trace) as f32;
        let correction = rho * delta + trace;
        targets[t] = (value + correction) as f32;
        next_correction = correction;
    }
    (advantages, targets)
}

/// Log-density of `actions` [batch, actions] under N(`mean`, exp(`log_std`)²) with
/// `log_std` \[actions\], summed over components: \[batch\].
pub fn gaussian_log_prob(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    let z = (actions - mean) / log_std.exp();
    (z.square() * -0.5 - log_std - 0.5 * (2.0 * PI).ln()).sum_dim_intlist(-1, false, Kind::Float)
}

/// Entropy of the diagonal Gaussian with `log_std` \[actions\], nats: Σ (½ + ½ log 2π + log σ).
pub fn gaussian_entropy(log_std: &Tensor) -> Tensor {
    (log_std + 0.5 + 0.5 * (2.0 * PI).ln()).sum(Kind::Float)
}

/// Largest |log π_new − log π_old| the ratio is computed from: 20, a ratio in
/// [e⁻²⁰, e²⁰] ≈ [2·10⁻⁹, 5·10⁸]. Beyond it a sample carries no gradient (the clamp's) instead
/// of an infinite ratio that would make its whole minibatch's loss infinite and skip it;
/// honest ratios stay within a few ε of 1.
pub const MAX_LOG_RATIO: f64 = 20.0;

/// log π_new − log π_old, clamped to ±[`MAX_LOG_RATIO`].
fn log_ratio(log_prob: &Tensor, old_log_prob: &Tensor) -> Tensor {
    (log_prob - old_log_prob).clamp(-MAX_LOG_RATIO, MAX_LOG_RATIO)
}

/// PPO's clipped surrogate loss mean(max(−A·r, −A·clip(r, 1 − ε, 1 + ε))) with the ratio
/// r = exp(log π_new − log π_old) (its logarithm clamped to ±[`MAX_LOG_RATIO`]).
pub fn clipped_surrogate(
    log_prob: &Tensor,
    old_log_prob: &Tensor,
    advantages: &Tensor,
    clip: f64,
) -> Tensor {
    let ratio = log_ratio(log_prob, old_log_prob).exp();
    let unclipped = -advantages * &ratio;
    let clipped = -advantages * ratio.clamp(1.0 - clip, 1.0 + clip);
    unclipped.maximum(&clipped).mean(Kind::Float)
}

/// PPO's learner state.
#[derive(Debug)]
pub struct Ppo {
    config: PpoConfig,
    network: NetworkConfig,
    observation_size: usize,
    action_size: usize,
    device: Device,
    policy: Mlp,
    log_std: Tensor,
    value: Mlp,
    policy_optimizer: Adam,
    value_optimizer: Adam,
    normalizer: ObservationNormalizer,
    rng: ChaCha8Rng,
    batch: Batch,
    version: u64,
}

impl Ppo {
    /// A freshly initialised learner (weights drawn from `seed`).
    pub fn new(
        config: PpoConfig,
        network: NetworkConfig,
        observation_size: usize,
        action_size: usize,
        seed: u64,
        device: Device,
    ) -> Self {
        let mut rng = random::generator(seed, 0);
        let sizes = |output: usize| {
            let mut sizes = vec![observation_size];
            sizes.extend(&network.hidden);
            sizes.push(output);
            sizes
        };
        let policy = Mlp::new(
            &sizes(action_size),
            network.activation,
            false,
            Init::Orthogonal { output_gain: 0.01 },
            &mut rng,
            device,
        );
        let value = Mlp::new(
            &sizes(1),
            network.activation,
            false,
            Init::Orthogonal { output_gain: 1.0 },
            &mut rng,
            device,
        );
        let log_std = Tensor::full(
            [action_size as i64],
            config.initial_log_std,
            (Kind::Float, device),
        )
        .set_requires_grad(true);
        let policy_optimizer =
            Adam::new(Self::policy_parameters(&policy, &log_std), config.policy_lr);
        let value_optimizer = Adam::new(value.named_parameters(), config.value_lr);
        Self {
            normalizer: ObservationNormalizer::new(
                observation_size,
                config.normalize_observations,
                device,
            ),
            config,
            network,
            observation_size,
            action_size,
            device,
            policy,
            log_std,
            value,
            policy_optimizer,
            value_optimizer,
            rng,
            batch: Batch::default(),
            version: 0,
        }
    }

    fn policy_parameters(policy: &Mlp, log_std: &Tensor) -> Vec<(String, Tensor)> {
        let mut named = policy.named_parameters();
        named.push((LOG_STD.to_string(), log_std.shallow_clone()));
        named
    }

    fn common_state(&self) -> CommonState {
        CommonState {
            format: checkpoint::FORMAT_VERSION,
            algorithm: "ppo".into(),
            observation_size: self.observation_size,
            action_size: self.action_size,
            hidden: self.network.hidden.clone(),
            version: self.version,
            rng: RngState::of(&self.rng),
        }
    }

    /// Flattened batch with advantages and value targets from the current value network
    /// (V-trace-corrected against the current policy when `ppo.vtrace` is on) and the current
    /// policy's log-probability of each action.
    fn prepare_batch(&self, batch: &[TrajectoryParts]) -> PreparedBatch {
        let (o, a) = (self.observation_size, self.action_size);
        // One value (and policy) pass over every observation row and every truncated one.
        let mut inputs: Vec<f32> = Vec::new();
        for segment in batch {
            inputs.extend_from_slice(&segment.observations);
        }
        for segment in batch {
            inputs.extend_from_slice(&segment.truncated_observations);
        }
        let (values, means) = tch::no_grad(|| {
            let x = self.normalizer.normalize(&matrix(&inputs, o, self.device));
            (
                to_vec_f32(&self.value.forward(&x)),
                to_vec_f32(&self.policy.forward(&x)),
            )
        });
        let log_std = to_vec_f32(&self.log_std);
        let steps: usize = batch.iter().map(|c| c.rewards.len()).sum();
        let mut prepared = PreparedBatch {
            observations: Vec::with_capacity(steps * o),
            actions: Vec::with_capacity(steps * a),
            log_probs: Vec::with_capacity(steps),
            proximal_log_probs: Vec::with_capacity(steps),
            advantages: Vec::with_capacity(steps),
            returns: Vec::with_capacity(steps),
            values: Vec::with_capacity(steps),
        };
        let mut row = 0;
        let mut truncated_row: usize = batch.iter().map(|c| c.rewards.len() + 1).sum();
        let mut log_ratios = Vec::new();
        for chunk in batch {
            let t = chunk.rewards.len();
            let truncated = chunk.truncated_observations.len() / o;
            let chunk_values = &values[row..row + t + 1];
            let proximal = (0..t).map(|step| {
                let mean = &means[(row + step) * a..(row + step + 1) * a];
                let action = &chunk.actions[step * a..(step + 1) * a];
                gait_actor::exploration::gaussian_log_prob(action, mean, &log_std) as f32
            });
            let first_proximal = prepared.proximal_log_probs.len();
            prepared.proximal_log_probs.extend(proximal);
            log_ratios.clear();
            log_ratios.extend(
                prepared.proximal_log_probs[first_proximal..]
                    .iter()
                    .zip(&chunk.log_probs)
                    .map(|(&current, &behaviour)| {
                        if self.config.vtrace {
                            (f64::from(current) - f64::from(behaviour))
                                .clamp(-MAX_LOG_RATIO, MAX_LOG_RATIO)
                                as f32
                        } else {
                            0.0
                        }
                    }),
            );
            let (advantages, returns) = vtrace_gae(
                ChunkValues {
                    rewards: &chunk.rewards,
                    values: chunk_values,
                    terminated: &chunk.terminated,
                    truncated: &chunk.truncated,
                    truncated_values: &values[truncated_row..truncated_row + truncated],
                },
                &log_ratios,
                self.config.gamma,
                self.config.gae_lambda,
                (self.config.vtrace_rho_clip, self.config.vtrace_c_clip),
            );
            row += t + 1;
            truncated_row += truncated;
            prepared
                .observations
                .extend_from_slice(&chunk.observations[..t * o]);
            prepared.actions.extend_from_slice(&chunk.actions);
            prepared.log_probs.extend_from_slice(&chunk.log_probs);
            prepared.advantages.extend(advantages);
            prepared.returns.extend(returns);
            prepared.values.extend_from_slice(&chunk_values[..t]);
        }
        prepared
    }
}

impl Ppo {
    /// The prepared batch on the device, observations normalised.
    fn batch_tensors(&self, prepared: &PreparedBatch) -> BatchTensors {
        let device = self.device;
        let vector = |v: &[f32]| Tensor::from_slice(v).to_device(device);
        BatchTensors {
            observations: self.normalizer.normalize(&matrix(
                &prepared.observations,
                self.observation_size,
                device,
            )),
            actions: matrix(&prepared.actions, self.action_size, device),
            old_log_probs: vector(&prepared.log_probs),
            proximal_log_probs: vector(&prepared.proximal_log_probs),
            advantages: vector(&prepared.advantages),
            returns: vector(&prepared.returns),
        }
    }

    /// One gradient step on a minibatch (`size` samples), unless its loss or a gradient is
    /// not finite ([`is_steppable`]) or its policy has already moved `ppo.target_kl` from the
    /// learner's policy before the update: then no parameter moves. Adds its forward-backward
    /// and optimiser time to `phases`.
    fn minibatch_step(
        &mut self,
        minibatch: &BatchTensors,
        size: usize,
        phases: &mut UpdatePhases,
    ) -> MinibatchStep {
        let started = Instant::now();
        let clip = self.config.clip;
        let mean = self.policy.forward(&minibatch.observations);
        let log_prob = gaussian_log_prob(&minibatch.actions, &mean, &self.log_std);
        let old = &minibatch.old_log_probs;
        let (approx_kl, behaviour_kl, clip_fraction) = tch::no_grad(|| {
            let log_prob = log_prob.detach();
            let kl = |old: &Tensor| {
                let log_ratio = log_ratio(&log_prob, old);
                ((log_ratio.exp() - 1.0) - &log_ratio)
                    .mean(Kind::Float)
                    .double_value(&[])
            };
            let ratio = log_ratio(&log_prob, old).exp();
            let clipped = (ratio - 1.0).abs().gt(clip).to_kind(Kind::Float);
            (
                kl(&minibatch.proximal_log_probs),
                kl(old),
                clipped.mean(Kind::Float).double_value(&[]),
            )
        });
        if self
            .config
            .target_kl
            .is_some_and(|target| approx_kl > TARGET_KL_MARGIN * target)
        {
            phases.forward_backward_s += started.elapsed().as_secs_f64();
            return MinibatchStep::ReachedTargetKl;
        }
        let mut advantage = minibatch.advantages.shallow_clone();
        if self.config.normalize_advantages && size > 1 {
            advantage = (&advantage - advantage.mean(Kind::Float)) / (advantage.std(true) + 1e-8);
        }
        let policy_loss = clipped_surrogate(&log_prob, old, &advantage, clip);
        let entropy = gaussian_entropy(&self.log_std);
        let value = self.value.forward(&minibatch.observations).squeeze_dim(-1);
        let value_loss = (value - &minibatch.returns).square().mean(Kind::Float) * 0.5;
        let loss = &policy_loss - &entropy * self.config.entropy_coef
            + &value_loss * self.config.value_coef;
        if !loss.double_value(&[]).is_finite() {
            phases.forward_backward_s += started.elapsed().as_secs_f64();
            return MinibatchStep::NotFinite;
        }
        self.policy_optimizer.zero_grad();
        self.value_optimizer.zero_grad();
        loss.backward();
        let backward_done = Instant::now();
        phases.forward_backward_s += (backward_done - started).as_secs_f64();
        let policy_norm = self
            .policy_optimizer
            .clip_grad_norm(self.config.max_grad_norm);
        let value_norm = self
            .value_optimizer
            .clip_grad_norm(self.config.max_grad_norm);
        if !(is_steppable(policy_norm) && is_steppable(value_norm)) {
            phases.optimizer_s += backward_done.elapsed().as_secs_f64();
            return MinibatchStep::NotFinite;
        }
        self.policy_optimizer.step();
        self.value_optimizer.step();
        tch::no_grad(|| {
            let _ = self.log_std.clamp_(LOG_STD_RANGE.0, LOG_STD_RANGE.1);
        });
        phases.optimizer_s += backward_done.elapsed().as_secs_f64();
        MinibatchStep::Stepped([
            policy_loss.double_value(&[]),
            value_loss.double_value(&[]),
            entropy.double_value(&[]),
            approx_kl,
            behaviour_kl,
            clip_fraction,
        ])
    }
}

/// How far past `ppo.target_kl` a minibatch's approximate KL may go before the update stops:
/// 1.5 (Stable-Baselines3's `PPO.train`).
const TARGET_KL_MARGIN: f64 = 1.5;

/// What one minibatch did.
enum MinibatchStep {
    /// It stepped; its policy loss, value loss, entropy, approximate KL (against the
    /// learner's policy before the update), KL against the behaviour policy and clip
    /// fraction, all measured before its step.
    Stepped([f64; 6]),
    /// Its loss or a gradient was not finite; nothing moved.
    NotFinite,
    /// The policy had moved more than `ppo.target_kl` allows; nothing moved and the update
    /// ends.
    ReachedTargetKl,
}

/// A prepared batch (or a minibatch of it) as tensors on the learner's device.
struct BatchTensors {
    observations: Tensor,
    actions: Tensor,
    /// The behaviour policy's log-probabilities (the clipped ratio's denominator).
    old_log_probs: Tensor,
    /// The learner's policy's before the update (the approximate KL's reference).
    proximal_log_probs: Tensor,
    advantages: Tensor,
    returns: Tensor,
}

impl BatchTensors {
    /// The rows of `order`, gathered once (one copy per tensor per epoch).
    fn shuffled(&self, order: &Tensor) -> Self {
        Self {
            observations: self.observations.index_select(0, order),
            actions: self.actions.index_select(0, order),
            old_log_probs: self.old_log_probs.index_select(0, order),
            proximal_log_probs: self.proximal_log_probs.index_select(0, order),
            advantages: self.advantages.index_select(0, order),
            returns: self.returns.index_select(0, order),
        }
    }

    /// Rows `start..start + len`, as views (no copy).
    fn rows(&self, start: usize, len: usize) -> Self {
        let (start, len) = (start as i64, len as i64);
        Self {
            observations: self.observations.narrow(0, start, len),
            actions: self.actions.narrow(0, start, len),
            old_log_probs: self.old_log_probs.narrow(0, start, len),
            proximal_log_probs: self.proximal_log_probs.narrow(0, start, len),
            advantages: self.advantages.narrow(0, start, len),
            returns: self.returns.narrow(0, start, len),
        }
    }
}

/// A batch flattened over its chunks, with its advantages and value targets.
struct PreparedBatch {
    observations: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    proximal_log_probs: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    values: Vec<f32>,
}

/// 1 − Var(y − ŷ)/Var(y) (NaN when the targets are constant).
fn explained_variance(predicted: &[f32], targets: &[f32]) -> f64 {
    let variance = |x: &mut dyn Iterator<Item = f64>| {
        let values: Vec<f64> = x.collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n
    };
    let target_variance = variance(&mut targets.iter().map(|&y| f64::from(y)));
    let residual_variance = variance(
        &mut targets
            .iter()
            .zip(predicted)
            .map(|(&y, &p)| f64::from(y) - f64::from(p)),
    );
    if target_variance == 0.0 {
        f64::NAN
    } else {
        1.0 - residual_variance / target_variance
    }
}

impl Algorithm for Ppo {
    fn ingest(&mut self, trajectory: Trajectory) -> Ingest {
        let steps = trajectory.steps();
        let lag = trajectory.policy_lag(self.version);
        if lag > self.config.max_policy_lag {
            return Ingest::Stale { steps, lag };
        }
        self.normalizer.observe(trajectory.step_observations());
        self.batch.push(trajectory.into_parts());
        Ingest::Accepted { steps, lag }
    }

    fn ready(&self) -> bool {
        self.batch.steps() >= self.config.batch_steps
    }

    fn update(&mut self) -> UpdateStats {
        let start = Instant::now();
        let mut phases = UpdatePhases::default();
        self.normalizer.commit();
        let batch = self.batch.take();
        let prepared = self.prepare_batch(&batch);
        let n = prepared.log_probs.len();
        let explained_variance = explained_variance(&prepared.values, &prepared.returns);
        let tensors = self.batch_tensors(&prepared);
        phases.batch_s += start.elapsed().as_secs_f64();
        // Policy loss, value loss, entropy, approx KL, behaviour KL, clip fraction.
        let mut sums = [0.0f64; 6];
        let (mut gradient_steps, mut skipped_gradient_steps) = (0, 0);
        let mut stopped_at_target_kl = false;
        let size = self.config.minibatch_size;
        'epochs: for _ in 0..self.config.epochs {
            let shuffling = Instant::now();
            let order: Vec<i64> = random::permutation(&mut self.rng, n)
                .into_iter()
                .map(|i| i as i64)
                .collect();
            let shuffled = tensors.shuffled(&Tensor::from_slice(&order).to_device(self.device));
            phases.batch_s += shuffling.elapsed().as_secs_f64();
            for first in (0..n).step_by(size) {
                let len = size.min(n - first);
                let minibatch = shuffled.rows(first, len);
                let step = match self.minibatch_step(&minibatch, len, &mut phases) {
                    MinibatchStep::Stepped(step) => step,
                    MinibatchStep::NotFinite => {
                        skipped_gradient_steps += 1;
                        continue;
                    }
                    MinibatchStep::ReachedTargetKl => {
                        stopped_at_target_kl = true;
                        break 'epochs;
                    }
                };
                for (sum, value) in sums.iter_mut().zip(step) {
                    *sum += value;
                }
                gradient_steps += 1;
            }
        }
        self.version += 1;
        let mean = |s: f64| s / gradient_steps.max(1) as f64;
        UpdateStats {
            version: self.version,
            samples: n,
            gradient_steps,
            skipped_gradient_steps,
            seconds: start.elapsed().as_secs_f64(),
            phases,
            losses: Losses::Ppo {
                policy_loss: mean(sums[0]),
                value_loss: mean(sums[1]),
                entropy: mean(sums[2]),
                approx_kl: mean(sums[3]),
                behaviour_kl: mean(sums[4]),
                stopped_at_target_kl: f64::from(u8::from(stopped_at_target_kl)),
                clip_fraction: mean(sums[5]),
                explained_variance,
                action_std: tch::no_grad(|| self.log_std.exp().mean(Kind::Float).double_value(&[])),
            },
        }
    }

    fn version(&self) -> u64 {
        self.version
    }

    fn policy(&self) -> PolicySnapshot {
        PolicySnapshot {
            version: self.version,
            tensors: named_tensors(&Self::policy_parameters(&self.policy, &self.log_std)),
            normalizer: self.normalizer.snapshot(),
        }
    }

    fn centre_actions_on(&mut self, normalized: &[f64]) {
        self.policy.shift_output_bias(normalized);
    }

    fn architecture(&self) -> PolicyShape {
        PolicyShape::new(
            self.observation_size,
            self.action_size,
            &self.network,
            false,
        )
    }

    fn save(&self, dir: &Path, _include_replay: bool) -> Result<(), AlgoError> {
        checkpoint::write_tensors(
            dir,
            "policy.safetensors",
            &Self::policy_parameters(&self.policy, &self.log_std),
        )?;
        checkpoint::write_tensors(dir, "value.safetensors", &self.value.named_parameters())?;
        let mut optimizer = self.policy_optimizer.state("policy");
        optimizer.extend(self.value_optimizer.state("value"));
        checkpoint::write_tensors(dir, "optimizer.safetensors", &optimizer)?;
        checkpoint::write_tensors(dir, "normalizer.safetensors", &self.normalizer.tensors())?;
        self.batch
            .save(dir, self.observation_size, self.action_size)?;
        checkpoint::write_json(dir, "state.json", &self.common_state())
    }

    fn load(&mut self, dir: &Path) -> Result<(), AlgoError> {
        let state: CommonState = checkpoint::read_json(dir, "state.json")?;
        state.check(dir, &self.common_state())?;
        let rng = state
            .rng
            .restore()
            .map_err(|e| error(dir, "state.json", e))?;

        let file = "policy.safetensors";
        let tensors = checkpoint::read_tensors(dir, file, self.device)?;
        self.policy
            .load(&tensors)
            .map_err(|e| error(dir, file, e))?;
        let log_std = tensors
            .get(LOG_STD)
            .ok_or_else(|| error(dir, file, format!("tensor {LOG_STD} is missing")))?;
        super::networks::copy_checked(LOG_STD, &mut self.log_std, log_std)
            .map_err(|e| error(dir, file, e))?;

        let file = "value.safetensors";
        let tensors = checkpoint::read_tensors(dir, file, self.device)?;
        self.value.load(&tensors).map_err(|e| error(dir, file, e))?;

        let file = "optimizer.safetensors";
        let tensors = checkpoint::read_tensors(dir, file, self.device)?;
        self.policy_optimizer
            .load_state("policy", &tensors)
            .map_err(|e| error(dir, file, e))?;
        self.value_optimizer
            .load_state("value", &tensors)
            .map_err(|e| error(dir, file, e))?;

        let file = "normalizer.safetensors";
        let tensors = checkpoint::read_tensors(dir, file, Device::Cpu)?;
        self.normalizer
            .load(&tensors)
            .map_err(|e| error(dir, file, e))?;

        self.batch = Batch::load(dir, self.observation_size, self.action_size)?;
        self.rng = rng;
        self.version = state.version;
        Ok(())
    }
}
