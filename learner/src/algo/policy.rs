//! The behaviour policy an algorithm publishes to the actors, as plain data: its shape, its
//! weights (f32, row-major) and the observation normaliser it expects. [`crate::wire`] turns
//! these into `gait.v1.PolicyArchitecture` and `gait.v1.PolicyUpdate`.

use super::config::{Activation, NetworkConfig};

/// The policy network's shape.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyShape {
    /// Inputs: raw observations, normalised by the published normaliser.
    pub observation_size: usize,
    /// Outputs: actions in normalised units [−1, 1].
    pub action_size: usize,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// A tanh on the output (DDPG's deterministic action); without it the output is PPO's
    /// Gaussian mean, with the `log_std` tensor beside the layers.
    pub tanh_output: bool,
}

impl PolicyShape {
    /// The shape of `network` between these sizes.
    pub fn new(
        observation_size: usize,
        action_size: usize,
        network: &NetworkConfig,
        tanh_output: bool,
    ) -> Self {
        Self {
            observation_size,
            action_size,
            hidden: network.hidden.clone(),
            activation: network.activation,
            tanh_output,
        }
    }
}

/// A named f32 tensor, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    /// `layers.<i>.weight` [out, in], `layers.<i>.bias` \[out\] or `log_std` \[actions\].
    pub name: String,
    /// Dimensions.
    pub shape: Vec<usize>,
    /// Values.
    pub data: Vec<f32>,
}

/// The observation normaliser the policy expects: x = clip((o − mean)/std, ±clip).
#[derive(Debug, Clone, PartialEq)]
pub struct NormalizerSnapshot {
    /// Mean per observation component.
    pub mean: Vec<f32>,
    /// Standard deviation per component.
    pub std: Vec<f32>,
    /// Clip of the normalised values, standard deviations.
    pub clip: f32,
}

impl NormalizerSnapshot {
    /// Whether it normalises to finite values: finite means, finite positive standard
    /// deviations and clip.
    pub fn is_finite(&self) -> bool {
        self.mean.iter().all(|m| m.is_finite())
            && self.std.iter().all(|s| s.is_finite() && *s > 0.0)
            && self.clip.is_finite()
            && self.clip > 0.0
    }
}

/// One published version of the behaviour policy.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicySnapshot {
    /// The algorithm's policy version (0 before the first update).
    pub version: u64,
    /// The weights.
    pub tensors: Vec<NamedTensor>,
    /// The normaliser.
    pub normalizer: NormalizerSnapshot,
}

impl PolicySnapshot {
    /// Whether every weight is finite and so is the normaliser
    /// ([`NormalizerSnapshot::is_finite`]): only such a policy is published or checkpointed.
    pub fn is_finite(&self) -> bool {
        self.tensors
            .iter()
            .all(|t| t.data.iter().all(|v| v.is_finite()))
            && self.normalizer.is_finite()
    }
}
