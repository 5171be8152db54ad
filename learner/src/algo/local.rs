//! An in-process actor for tests and learning checks: it runs sim-core environments
//! with a policy received as a `gait.v1.PolicyUpdate`, exactly as the wire conventions ask of
//! the real actor (plain-Rust MLP forward pass on normalised observations, Gaussian or
//! Ornstein–Uhlenbeck exploration, actions in [−1, 1] mapped to the action bounds), and builds
//! `gait.v1.TrajectoryChunk` messages.

use std::f64::consts::PI;
use std::time::Instant;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use sim_core::task::{Environment, EpisodeStatus};

use super::random::{self, standard_normal};
use super::{Algorithm, UpdateStats};
use gait_proto::v1::exploration::Noise;
use gait_proto::v1::{
    Activation, EpisodeStats, Exploration, PolicyArchitecture, PolicyUpdate, TrajectoryChunk,
};

/// Log-density of an action under N(mean, exp(log_std)²) by the wire formula
/// Σᵢ [−½((aᵢ − μᵢ)/σᵢ)² − log σᵢ − ½ log 2π], in f32 as an actor computes it.
pub fn gaussian_log_prob(action: &[f32], mean: &[f32], log_std: &[f32]) -> f32 {
    let half_log_two_pi = (0.5 * (2.0 * PI).ln()) as f32;
    action
        .iter()
        .zip(mean)
        .zip(log_std)
        .map(|((&a, &m), &s)| {
            let z = (a - m) / s.exp();
            -0.5 * z * z - s - half_log_two_pi
        })
        .sum()
}

struct Layer {
    weight: Vec<f32>,
    bias: Vec<f32>,
    inputs: usize,
}

/// A policy received from the learner, evaluated in plain Rust (f32).
pub struct PolicyNetwork {
    layers: Vec<Layer>,
    relu: bool,
    tanh_output: bool,
    log_std: Option<Vec<f32>>,
    mean: Vec<f32>,
    std: Vec<f32>,
    clip: f32,
}

impl PolicyNetwork {
    /// The network of `update` with the shape of `architecture`; the error names the tensor
    /// that is missing or has the wrong shape.
    pub fn new(architecture: &PolicyArchitecture, update: &PolicyUpdate) -> Result<Self, String> {
        let mut sizes = vec![architecture.observation_size as usize];
        sizes.extend(architecture.hidden.iter().map(|&h| h as usize));
        sizes.push(architecture.action_size as usize);
        let tensor = |name: &str, shape: &[usize]| -> Result<Vec<f32>, String> {
            let t = update
                .weights
                .iter()
                .find(|t| t.name == name)
                .ok_or_else(|| format!("tensor {name} is missing"))?;
            let got: Vec<usize> = t.shape.iter().map(|&d| d as usize).collect();
            if got != shape || t.data.len() != shape.iter().product::<usize>() {
                return Err(format!(
                    "tensor {name} has shape {got:?}, expected {shape:?}"
                ));
            }
            Ok(t.data.clone())
        };
        let mut layers = Vec::new();
        for i in 0..sizes.len() - 1 {
            layers.push(Layer {
                weight: tensor(&format!("layers.{i}.weight"), &[sizes[i + 1], sizes[i]])?,
                bias: tensor(&format!("layers.{i}.bias"), &[sizes[i + 1]])?,
                inputs: sizes[i],
            });
        }
        let log_std = if architecture.tanh_output {
            None
        } else {
            Some(tensor("log_std", &[architecture.action_size as usize])?)
        };
        let normalizer = update.normalizer.clone().unwrap_or_default();
        Ok(Self {
            layers,
            relu: architecture.activation == Activation::Relu as i32,
            tanh_output: architecture.tanh_output,
            log_std,
            mean: normalizer.mean,
            std: normalizer.std,
            clip: normalizer.clip,
        })
    }

    /// The deterministic action (PPO: the Gaussian mean; DDPG: the tanh output) for a raw
    /// observation.
    pub fn act(&self, observation: &[f32]) -> Vec<f32> {
        let mut x: Vec<f32> = observation
            .iter()
            .zip(&self.mean)
            .zip(&self.std)
            .map(|((&o, &m), &s)| ((o - m) / s).clamp(-self.clip, self.clip))
            .collect();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            let mut y = layer.bias.clone();
            for (j, out) in y.iter_mut().enumerate() {
                let row = &layer.weight[j * layer.inputs..(j + 1) * layer.inputs];
                *out += row.iter().zip(&x).map(|(w, v)| w * v).sum::<f32>();
            }
            let hidden = i < last;
            for v in &mut y {
                if hidden && self.relu {
                    *v = v.max(0.0);
                } else if hidden || self.tanh_output {
                    *v = v.tanh();
                }
            }
            x = y;
        }
        x
    }

    /// PPO's log standard deviation per action (`None` for a deterministic policy).
    pub fn log_std(&self) -> Option<&[f32]> {
        self.log_std.as_deref()
    }
}

struct Slot<E> {
    env: E,
    observation: Vec<f64>,
    run_id: u64,
    sequence: u64,
    steps_taken: u64,
    noise: Vec<f64>,
    episode_return: f64,
    term_returns: Vec<f64>,
    episode_length: u32,
}

/// Environments stepped with the learner's policy, producing chunks of `chunk_steps` steps.
pub struct LocalActor<E: Environment> {
    slots: Vec<Slot<E>>,
    exploration: Noise,
    chunk_steps: usize,
    rng: ChaCha8Rng,
    finished_returns: Vec<f64>,
}

fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&v| v as f32).collect()
}

/// Maps an action in [−1, 1] (clipped first) to the bounds [low, high].
fn scale_action(action: &[f32], low: &[f64], high: &[f64]) -> Vec<f64> {
    action
        .iter()
        .zip(low.iter().zip(high))
        .map(|(&a, (&lo, &hi))| lo + (f64::from(a.clamp(-1.0, 1.0)) + 1.0) * 0.5 * (hi - lo))
        .collect()
}

impl<E: Environment> LocalActor<E> {
    /// Actors over `envs` with the spec's exploration, episodes seeded from `seed`.
    pub fn new(mut envs: Vec<E>, exploration: &Exploration, chunk_steps: usize, seed: u64) -> Self {
        let mut rng = random::generator(seed, 1);
        let exploration = exploration
            .noise
            .unwrap_or(Noise::Gaussian(gait_proto::v1::GaussianPolicy {}));
        let slots = envs
            .drain(..)
            .map(|mut env| {
                let mut observation = vec![0.0; env.observation_size()];
                env.reset(rng.random(), &mut observation);
                Slot {
                    noise: vec![0.0; env.action_space().len()],
                    term_returns: vec![0.0; env.reward_terms().len()],
                    env,
                    observation,
                    run_id: rng.random(),
                    sequence: 0,
                    steps_taken: 0,
                    episode_return: 0.0,
                    episode_length: 0,
                }
            })
            .collect();
        Self {
            slots,
            exploration,
            chunk_steps,
            rng,
            finished_returns: Vec::new(),
        }
    }

    /// One chunk per environment, acting with `policy` of version `version`.
    pub fn collect(&mut self, policy: &PolicyNetwork, version: u64) -> Vec<TrajectoryChunk> {
        let mut chunks = Vec::with_capacity(self.slots.len());
        for (index, slot) in self.slots.iter_mut().enumerate() {
            let obs_size = slot.observation.len();
            let act_size = slot.noise.len();
            let terms = slot.term_returns.len();
            let t_max = self.chunk_steps;
            let mut chunk = TrajectoryChunk {
                actor_id: 0,
                run_id: slot.run_id,
                env_index: index as u32,
                sequence: slot.sequence,
                policy_version: version,
                steps: t_max as u32,
                observations: Vec::with_capacity((t_max + 1) * obs_size),
                actions: Vec::with_capacity(t_max * act_size),
                log_probs: Vec::new(),
                rewards: Vec::with_capacity(t_max),
                reward_terms: Vec::with_capacity(t_max * terms),
                terminated: Vec::with_capacity(t_max),
                truncated: Vec::with_capacity(t_max),
                truncated_observations: Vec::new(),
                episodes: Vec::new(),
            };
            slot.sequence += 1;
            let mut next = vec![0.0; obs_size];
            let mut term_values = vec![0.0; terms];
            for _ in 0..t_max {
                let observation = to_f32(&slot.observation);
                chunk.observations.extend_from_slice(&observation);
                let mean = policy.act(&observation);
                let action: Vec<f32> = match (&self.exploration, policy.log_std()) {
                    (Noise::Gaussian(_), Some(log_std)) => {
                        let action: Vec<f32> = mean
                            .iter()
                            .zip(log_std)
                            .map(|(&m, &s)| m + s.exp() * standard_normal(&mut self.rng) as f32)
                            .collect();
                        chunk
                            .log_probs
                            .push(gaussian_log_prob(&action, &mean, log_std));
                        action
                    }
                    (Noise::OrnsteinUhlenbeck(ou), _) => {
                        if slot.steps_taken < u64::from(ou.random_steps) {
                            (0..act_size)
                                .map(|_| self.rng.random_range(-1.0f32..=1.0))
                                .collect()
                        } else {
                            for x in &mut slot.noise {
                                *x += -ou.theta * *x + ou.sigma * standard_normal(&mut self.rng);
                            }
                            mean.iter()
                                .zip(&slot.noise)
                                .map(|(&m, &n)| (m + n as f32).clamp(-1.0, 1.0))
                                .collect()
                        }
                    }
                    (Noise::Gaussian(_), None) => mean,
                };
                let space = slot.env.action_space();
                let env_action = scale_action(&action, &space.low, &space.high);
                let result = slot.env.step(&env_action, &mut next, &mut term_values);
                slot.steps_taken += 1;
                chunk.actions.extend_from_slice(&action);
                chunk.rewards.push(result.reward as f32);
                chunk.reward_terms.extend(to_f32(&term_values));
                slot.episode_return += result.reward;
                for (sum, v) in slot.term_returns.iter_mut().zip(&term_values) {
                    *sum += v;
                }
                slot.episode_length += 1;
                chunk
                    .terminated
                    .push(matches!(result.status, EpisodeStatus::Terminated(_)));
                chunk
                    .truncated
                    .push(matches!(result.status, EpisodeStatus::Truncated));
                if result.status.is_done() {
                    if result.status == EpisodeStatus::Truncated {
                        chunk.truncated_observations.extend(to_f32(&next));
                    }
                    chunk.episodes.push(EpisodeStats {
                        total_return: slot.episode_return,
                        length: slot.episode_length,
                        term_returns: slot.term_returns.clone(),
                        end: match result.status {
                            EpisodeStatus::Terminated(t) => t.name().into(),
                            _ => "truncated".into(),
                        },
                    });
                    self.finished_returns.push(slot.episode_return);
                    slot.episode_return = 0.0;
                    slot.episode_length = 0;
                    slot.term_returns.iter_mut().for_each(|v| *v = 0.0);
                    slot.noise.iter_mut().for_each(|v| *v = 0.0);
                    slot.env.reset(self.rng.random(), &mut slot.observation);
                } else {
                    slot.observation.copy_from_slice(&next);
                }
            }
            chunk.observations.extend(to_f32(&slot.observation));
            chunks.push(chunk);
        }
        chunks
    }

    /// Returns of the episodes finished since the last call.
    pub fn take_finished_returns(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.finished_returns)
    }
}

/// Returns of `episodes` deterministic episodes (no exploration noise; episode k seeded from
/// `seed` + k), each run until the environment ends it.
pub fn evaluate<E: Environment>(
    env: &mut E,
    policy: &PolicyNetwork,
    episodes: usize,
    seed: u64,
) -> Vec<f64> {
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; env.reward_terms().len()];
    let (low, high) = (
        env.action_space().low.clone(),
        env.action_space().high.clone(),
    );
    (0..episodes)
        .map(|k| {
            env.reset(seed.wrapping_add(k as u64), &mut observation);
            let mut total = 0.0;
            loop {
                let action = scale_action(&policy.act(&to_f32(&observation)), &low, &high);
                let mut next = vec![0.0; observation.len()];
                let result = env.step(&action, &mut next, &mut terms);
                total += result.reward;
                observation = next;
                if result.status.is_done() {
                    break total;
                }
            }
        })
        .collect()
}

/// Where a local training run stands after an update.
#[derive(Debug, Clone)]
pub struct Progress {
    /// Environment steps collected so far.
    pub env_steps: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean return of the episodes finished since the previous report (`None` if none).
    pub mean_return: Option<f64>,
    /// Wall time since the start, s.
    pub elapsed_s: f64,
    /// The update just made.
    pub update: UpdateStats,
}

/// Alternates collection and updates until `env_steps` steps are collected, calling
/// `on_update` with the progress and the updated algorithm after each update; returns the
/// steps collected.
pub fn train<E: Environment>(
    algorithm: &mut dyn Algorithm,
    actor: &mut LocalActor<E>,
    env_steps: u64,
    mut on_update: impl FnMut(&Progress, &dyn Algorithm),
) -> u64 {
    let start = Instant::now();
    let architecture = algorithm.architecture();
    let (mut steps, mut episodes) = (0u64, 0u64);
    let mut returns = Vec::new();
    while steps < env_steps {
        let policy = PolicyNetwork::new(&architecture, &algorithm.policy())
            .expect("the learner's own policy has its architecture's shape");
        for chunk in actor.collect(&policy, algorithm.version()) {
            steps += u64::from(chunk.steps);
            algorithm.ingest(&chunk);
        }
        let finished = actor.take_finished_returns();
        episodes += finished.len() as u64;
        returns.extend(finished);
        while algorithm.ready() {
            let update = algorithm.update();
            let mean_return =
                (!returns.is_empty()).then(|| returns.iter().sum::<f64>() / returns.len() as f64);
            returns.clear();
            let progress = Progress {
                env_steps: steps,
                episodes,
                mean_return,
                elapsed_s: start.elapsed().as_secs_f64(),
                update,
            };
            on_update(&progress, algorithm);
        }
    }
    steps
}
