//! DDPG's replay buffer: a ring of raw transitions, sampled uniformly with replacement.

use std::collections::HashMap;

use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

use super::random;

/// Transitions (o, a, r, terminated, o') with raw observations, the oldest overwritten first.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    capacity: usize,
    observation_size: usize,
    action_size: usize,
    observations: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<f32>,
    next_observations: Vec<f32>,
    /// Row the next transition is written to.
    position: usize,
}

/// A sampled minibatch as tensors: observations [B, obs] (raw), actions [B, act], rewards \[B\],
/// terminated \[B\] (0/1), next observations [B, obs] (raw).
#[derive(Debug)]
pub struct Sample {
    /// Raw observations.
    pub observations: Tensor,
    /// Actions taken, normalised space.
    pub actions: Tensor,
    /// Rewards.
    pub rewards: Tensor,
    /// 1 where the step terminated (no bootstrap), else 0.
    pub terminated: Tensor,
    /// Raw observations after the step (the cut state for truncated steps).
    pub next_observations: Tensor,
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions.
    pub fn new(capacity: usize, observation_size: usize, action_size: usize) -> Self {
        Self {
            capacity,
            observation_size,
            action_size,
            observations: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: Vec::new(),
            next_observations: Vec::new(),
            position: 0,
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the buffer holds nothing.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Stores one transition, replacing the oldest when full.
    pub fn push(
        &mut self,
        observation: &[f32],
        action: &[f32],
        reward: f32,
        terminated: bool,
        next_observation: &[f32],
    ) {
        let terminated = if terminated { 1.0 } else { 0.0 };
        if self.len() < self.capacity {
            self.observations.extend_from_slice(observation);
            self.actions.extend_from_slice(action);
            self.rewards.push(reward);
            self.terminated.push(terminated);
            self.next_observations.extend_from_slice(next_observation);
        } else {
            let (i, o, a) = (self.position, self.observation_size, self.action_size);
            self.observations[i * o..(i + 1) * o].copy_from_slice(observation);
            self.actions[i * a..(i + 1) * a].copy_from_slice(action);
            self.rewards[i] = reward;
            self.terminated[i] = terminated;
            self.next_observations[i * o..(i + 1) * o].copy_from_slice(next_observation);
        }
        self.position = (self.position + 1) % self.capacity;
    }

    /// `batch` transitions drawn uniformly with replacement (the buffer must not be empty).
    pub fn sample(&self, batch: usize, rng: &mut ChaCha8Rng, device: Device) -> Sample {
        let (o, a) = (self.observation_size, self.action_size);
        let mut observations = Vec::with_capacity(batch * o);
        let mut actions = Vec::with_capacity(batch * a);
        let mut rewards = Vec::with_capacity(batch);
        let mut terminated = Vec::with_capacity(batch);
        let mut next_observations = Vec::with_capacity(batch * o);
        for _ in 0..batch {
            let i = random::index(rng, self.len());
            observations.extend_from_slice(&self.observations[i * o..(i + 1) * o]);
            actions.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            rewards.push(self.rewards[i]);
            terminated.push(self.terminated[i]);
            next_observations.extend_from_slice(&self.next_observations[i * o..(i + 1) * o]);
        }
        let matrix = |v: &[f32], cols: usize| super::matrix(v, cols, device);
        let vector = |v: &[f32]| Tensor::from_slice(v).to_device(device);
        Sample {
            observations: matrix(&observations, o),
            actions: matrix(&actions, a),
            rewards: vector(&rewards),
            terminated: vector(&terminated),
            next_observations: matrix(&next_observations, o),
        }
    }

    /// Row written next (for checkpoints).
    pub fn position(&self) -> usize {
        self.position
    }

    /// The stored rows as f32 tensors `observations`, `actions`, `rewards`, `terminated`,
    /// `next_observations`.
    pub fn tensors(&self) -> Vec<(String, Tensor)> {
        let (o, a, n) = (
            self.observation_size as i64,
            self.action_size as i64,
            self.len() as i64,
        );
        vec![
            (
                "observations".into(),
                Tensor::from_slice(&self.observations).view([n, o]),
            ),
            (
                "actions".into(),
                Tensor::from_slice(&self.actions).view([n, a]),
            ),
            ("rewards".into(), Tensor::from_slice(&self.rewards)),
            ("terminated".into(), Tensor::from_slice(&self.terminated)),
            (
                "next_observations".into(),
                Tensor::from_slice(&self.next_observations).view([n, o]),
            ),
        ]
    }

    /// Restores rows written by [`Self::tensors`] and the write position; the error names the
    /// tensor at fault.
    pub fn load(
        &mut self,
        tensors: &HashMap<String, Tensor>,
        len: usize,
        position: usize,
    ) -> Result<(), String> {
        if len > self.capacity || position >= self.capacity.max(1) {
            return Err(format!(
                "{len} transitions at position {position} do not fit a capacity of {}",
                self.capacity
            ));
        }
        let get = |name: &str, shape: &[i64]| -> Result<Vec<f32>, String> {
            let t = tensors
                .get(name)
                .ok_or_else(|| format!("tensor {name} is missing"))?;
            if t.size() != shape {
                return Err(format!(
                    "tensor {name} has shape {:?}, expected {shape:?}",
                    t.size()
                ));
            }
            Vec::<f32>::try_from(&t.to_kind(Kind::Float).reshape([-1]))
                .map_err(|e| format!("tensor {name}: {e}"))
        };
        let (o, a, n) = (
            self.observation_size as i64,
            self.action_size as i64,
            len as i64,
        );
        self.observations = get("observations", &[n, o])?;
        self.actions = get("actions", &[n, a])?;
        self.rewards = get("rewards", &[n])?;
        self.terminated = get("terminated", &[n])?;
        self.next_observations = get("next_observations", &[n, o])?;
        self.position = position;
        Ok(())
    }
}
