//! PPO's rollout batch: the accepted trajectories' step data until the next update, and its
//! checkpoint file `batch.safetensors`.

use std::collections::HashMap;
use std::path::Path;

use tch::{Kind, Tensor};

use super::super::AlgoError;
use super::super::checkpoint::{self, error};
use crate::trajectory::TrajectoryParts;

/// The checkpoint file of the batch.
pub const FILE: &str = "batch.safetensors";

/// The trajectories of the next update, in arrival order (reward terms are not kept: PPO
/// learns from the total reward).
#[derive(Debug, Default)]
pub struct Batch {
    segments: Vec<TrajectoryParts>,
    steps: usize,
}

impl Batch {
    /// Adds one trajectory's step data.
    pub fn push(&mut self, mut parts: TrajectoryParts) {
        parts.reward_terms = Vec::new();
        self.steps += parts.rewards.len();
        self.segments.push(parts);
    }

    /// Environment steps held.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The trajectories, emptying the batch.
    pub fn take(&mut self) -> Vec<TrajectoryParts> {
        self.steps = 0;
        std::mem::take(&mut self.segments)
    }

    /// Writes `dir/batch.safetensors`: `steps` (i64, one per trajectory) and the trajectories'
    /// fields concatenated in order as f32 — `observations` [Σ (T + 1), obs], `actions`
    /// [Σ T, act], `log_probs`, `rewards`, `terminated` and `truncated` (0/1) [Σ T],
    /// `truncated_observations` [Σ truncations, obs].
    pub fn save(
        &self,
        dir: &Path,
        observation_size: usize,
        action_size: usize,
    ) -> Result<(), AlgoError> {
        let concat_f32 = |field: fn(&TrajectoryParts) -> &[f32], cols: usize| {
            let values: Vec<f32> = self
                .segments
                .iter()
                .flat_map(|p| field(p).iter().copied())
                .collect();
            Tensor::from_slice(&values).view([-1, cols as i64])
        };
        let concat_flags = |field: fn(&TrajectoryParts) -> &[bool]| {
            let values: Vec<f32> = self
                .segments
                .iter()
                .flat_map(|p| field(p).iter().map(|&b| f32::from(u8::from(b))))
                .collect();
            Tensor::from_slice(&values)
        };
        let steps: Vec<i64> = self
            .segments
            .iter()
            .map(|p| p.rewards.len() as i64)
            .collect();
        let tensors = vec![
            ("steps".to_string(), Tensor::from_slice(&steps)),
            (
                "observations".into(),
                concat_f32(|p| &p.observations, observation_size),
            ),
            ("actions".into(), concat_f32(|p| &p.actions, action_size)),
            (
                "log_probs".into(),
                concat_f32(|p| &p.log_probs, 1).view([-1]),
            ),
            ("rewards".into(), concat_f32(|p| &p.rewards, 1).view([-1])),
            ("terminated".into(), concat_flags(|p| &p.terminated)),
            ("truncated".into(), concat_flags(|p| &p.truncated)),
            (
                "truncated_observations".into(),
                concat_f32(|p| &p.truncated_observations, observation_size),
            ),
        ];
        checkpoint::write_tensors(dir, FILE, &tensors)
    }

    /// Reads what [`Self::save`] wrote; the error names the file and the tensor at fault.
    pub fn load(
        dir: &Path,
        observation_size: usize,
        action_size: usize,
    ) -> Result<Self, AlgoError> {
        let tensors = checkpoint::read_tensors(dir, FILE, tch::Device::Cpu)?;
        Self::from_tensors(&tensors, observation_size, action_size)
            .map_err(|message| error(dir, FILE, message))
    }

    fn from_tensors(
        tensors: &HashMap<String, Tensor>,
        observation_size: usize,
        action_size: usize,
    ) -> Result<Self, String> {
        let get = |name: &str| {
            tensors
                .get(name)
                .ok_or_else(|| format!("tensor {name} is missing"))
        };
        let floats = |name: &str| -> Result<Vec<f32>, String> {
            Vec::<f32>::try_from(&get(name)?.to_kind(Kind::Float).reshape([-1]))
                .map_err(|e| format!("tensor {name}: {e}"))
        };
        let steps = Vec::<i64>::try_from(&get("steps")?.to_kind(Kind::Int64).reshape([-1]))
            .map_err(|e| format!("tensor steps: {e}"))?;
        let column = |name: &'static str| -> Result<Column, String> {
            Ok(Column {
                name,
                values: floats(name)?,
                at: 0,
            })
        };
        let mut columns = Columns {
            observations: column("observations")?,
            actions: column("actions")?,
            log_probs: column("log_probs")?,
            rewards: column("rewards")?,
            terminated: column("terminated")?,
            truncated: column("truncated")?,
            truncated_observations: column("truncated_observations")?,
            observation_size,
            action_size,
        };
        let mut batch = Self::default();
        for &t in &steps {
            let t = usize::try_from(t).map_err(|_| format!("steps holds {t}"))?;
            batch.push(columns.next_segment(t)?);
        }
        if !columns.is_empty() {
            return Err(format!(
                "the tensors hold more values than the {} trajectories of `steps`",
                steps.len()
            ));
        }
        Ok(batch)
    }
}

/// One concatenated field of a saved batch, read from the front.
struct Column {
    name: &'static str,
    values: Vec<f32>,
    at: usize,
}

impl Column {
    /// The next `n` values.
    fn take(&mut self, n: usize) -> Result<Vec<f32>, String> {
        let left = self.values.len() - self.at;
        if left < n {
            return Err(format!(
                "tensor {} ends early: {n} more values needed, {left} left",
                self.name
            ));
        }
        self.at += n;
        Ok(self.values[self.at - n..self.at].to_vec())
    }

    fn is_exhausted(&self) -> bool {
        self.at == self.values.len()
    }
}

/// The concatenated fields of a saved batch, consumed one trajectory at a time.
struct Columns {
    observations: Column,
    actions: Column,
    log_probs: Column,
    rewards: Column,
    terminated: Column,
    truncated: Column,
    truncated_observations: Column,
    observation_size: usize,
    action_size: usize,
}

impl Columns {
    /// The next trajectory of `steps` steps.
    fn next_segment(&mut self, steps: usize) -> Result<TrajectoryParts, String> {
        let (o, a) = (self.observation_size, self.action_size);
        let flags = |values: Vec<f32>| values.into_iter().map(|f| f != 0.0).collect::<Vec<_>>();
        let log_probs = if self.log_probs.values.is_empty() {
            0
        } else {
            steps
        };
        let truncated = flags(self.truncated.take(steps)?);
        let truncations = truncated.iter().filter(|&&f| f).count();
        Ok(TrajectoryParts {
            observations: self.observations.take((steps + 1) * o)?,
            actions: self.actions.take(steps * a)?,
            log_probs: self.log_probs.take(log_probs)?,
            rewards: self.rewards.take(steps)?,
            reward_terms: Vec::new(),
            terminated: flags(self.terminated.take(steps)?),
            truncated,
            truncated_observations: self.truncated_observations.take(truncations * o)?,
        })
    }

    fn is_empty(&self) -> bool {
        [
            &self.observations,
            &self.actions,
            &self.log_probs,
            &self.rewards,
            &self.terminated,
            &self.truncated,
            &self.truncated_observations,
        ]
        .iter()
        .all(|c| c.is_exhausted())
    }
}
