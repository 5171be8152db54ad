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
