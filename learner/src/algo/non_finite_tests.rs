//! An update whose loss or gradients are not finite is skipped and leaves the weights as they
//! were: trajectories whose rewards overflow the advantages and TD targets, built past the
//! wire's validation with the crate's own constructor.

use gait_proto::chunk::{ChunkLayout, ChunkOrigin};
use tch::Device;

use super::{Activation, AlgorithmConfig, DdpgConfig, NetworkConfig, PpoConfig, build};
use crate::trajectory::{Trajectory, TrajectoryParts};

/// Pendulum-sized steps (3 observations, 1 action, 3 terms) with rewards of 3·10³⁸.
fn overflowing(log_probs: bool, steps: usize) -> Trajectory {
    let layout = ChunkLayout {
        observation_size: 3,
        action_size: 1,
        reward_terms: 3,
        log_probs,
    };
    let parts = TrajectoryParts {
        observations: vec![0.5; (steps + 1) * 3],
        actions: vec![0.1; steps],
        log_probs: if log_probs {
            vec![-1.0; steps]
        } else {
            Vec::new()
        },
        rewards: vec![3e38; steps],
        reward_terms: vec![0.0; steps * 3],
        terminated: vec![false; steps],
        truncated: vec![false; steps],
        truncated_observations: Vec::new(),
    };
    Trajectory::from_checked(layout, ChunkOrigin::default(), parts, Vec::new())
}

fn network() -> NetworkConfig {
    NetworkConfig {
        hidden: vec![8],
        activation: Activation::Tanh,
        ..NetworkConfig::default()
    }
}

/// Ingests the overflowing trajectory, updates, and checks that every gradient step was
/// skipped and the published weights are the old ones, finite.
fn skips_and_stays_finite(config: AlgorithmConfig, steps: usize) {
    let mut algorithm = build(config.clone(), &network(), 3, 1, 0, Device::Cpu);
    let before = algorithm.policy();
    algorithm.ingest(overflowing(config.behaviour_log_probs(), steps));
    assert!(algorithm.ready());
    let stats = algorithm.update();
    assert_eq!(stats.gradient_steps, 0, "{stats:?}");
    assert!(stats.skipped_gradient_steps > 0, "{stats:?}");
    let after = algorithm.policy();
    assert!(after.is_finite());
    assert_eq!(after.tensors, before.tensors);
    assert_eq!(after.version, before.version + 1);
}

#[test]
fn ppo_skips_the_minibatches_of_an_overflowing_batch() {
    let config = AlgorithmConfig::Ppo(PpoConfig {
        batch_steps: 64,
        minibatch_size: 16,
        epochs: 2,
        ..PpoConfig::default()
    });
    skips_and_stays_finite(config, 64);
}

#[test]
fn ddpg_skips_the_gradient_steps_of_an_overflowing_replay() {
    let config = AlgorithmConfig::Ddpg(DdpgConfig {
        batch_size: 16,
        learning_starts: 32,
        replay_capacity: 1000,
        ..DdpgConfig::default()
    });
    skips_and_stays_finite(config, 64);
}
