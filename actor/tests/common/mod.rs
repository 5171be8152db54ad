//! Builders shared by the actor's tests: specs for built-in scenarios and random policies.

#![allow(dead_code)] // each test binary uses part of it

use gait_proto::v1::exploration::Noise;
use gait_proto::v1::{
    Activation, Algorithm, ExperimentSpec, Exploration, GaussianPolicy, ObservationNormalizer,
    OrnsteinUhlenbeck, PolicyArchitecture, PolicyUpdate, Tensor,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A tensor from a name, shape and data.
pub fn tensor(name: &str, shape: &[u32], data: Vec<f32>) -> Tensor {
    Tensor {
        name: name.into(),
        shape: shape.to_vec(),
        data,
    }
}

/// An architecture.
pub fn architecture(
    obs: u32,
    act: u32,
    hidden: &[u32],
    activation: Activation,
    tanh_output: bool,
) -> PolicyArchitecture {
    PolicyArchitecture {
        observation_size: obs,
        action_size: act,
        hidden: hidden.to_vec(),
        activation: activation as i32,
        tanh_output,
    }
}

/// Random weights (uniform ±1/√in, as PyTorch's default init), a random normaliser and
/// `log_std` = −0.5, for `arch`.
pub fn random_update(arch: &PolicyArchitecture, version: u64, seed: u64) -> PolicyUpdate {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut widths = vec![arch.observation_size];
    widths.extend(&arch.hidden);
    widths.push(arch.action_size);
    let mut weights = Vec::new();
    for (i, pair) in widths.windows(2).enumerate() {
        let (n_in, n_out) = (pair[0], pair[1]);
        let bound = 1.0 / (n_in as f32).sqrt();
        let mut draw =
            |n: u32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
        weights.push(tensor(
            &format!("layers.{i}.weight"),
            &[n_out, n_in],
            draw(n_out * n_in),
        ));
        weights.push(tensor(&format!("layers.{i}.bias"), &[n_out], draw(n_out)));
    }
    weights.push(tensor(
        "log_std",
        &[arch.action_size],
        vec![-0.5; arch.action_size as usize],
    ));
    let obs = arch.observation_size as usize;
    PolicyUpdate {
        version,
        weights,
        normalizer: Some(ObservationNormalizer {
            mean: (0..obs).map(|_| rng.random_range(-0.1..0.1)).collect(),
            std: (0..obs).map(|_| rng.random_range(0.5..2.0)).collect(),
            clip: 5.0,
        }),
    }
}

/// A PPO spec for built-in scenario `scenario` with Gaussian exploration.
pub fn ppo_spec(
    scenario: &str,
    obs: u32,
    act: u32,
    hidden: &[u32],
    envs: u32,
    chunk_steps: u32,
) -> ExperimentSpec {
    ExperimentSpec {
        protocol_version: gait_proto::PROTOCOL_VERSION,
        run_name: format!("test-{scenario}"),
        actor_id: 7,
        experiment_seed: 42,
        envs,
        scenario_toml: sim_core::task::scenario::builtin_scenario_text(scenario)
            .expect("built-in scenario")
            .to_string(),
        files: Vec::new(),
        policy: Some(architecture(obs, act, hidden, Activation::Tanh, false)),
        algorithm: Algorithm::Ppo as i32,
        chunk_steps,
        exploration: Some(Exploration {
            noise: Some(Noise::Gaussian(GaussianPolicy {})),
        }),
        // A fake learner hands out its own.
        actor_secret: String::new(),
    }
}

/// A DDPG spec: tanh output and Ornstein–Uhlenbeck exploration.
pub fn ddpg_spec(
    scenario: &str,
    obs: u32,
    act: u32,
    envs: u32,
    chunk_steps: u32,
    random_steps: u32,
) -> ExperimentSpec {
    let mut spec = ppo_spec(scenario, obs, act, &[16, 16], envs, chunk_steps);
    spec.policy = Some(architecture(obs, act, &[16, 16], Activation::Relu, true));
    spec.algorithm = Algorithm::Ddpg as i32;
    spec.exploration = Some(Exploration {
        noise: Some(Noise::OrnsteinUhlenbeck(OrnsteinUhlenbeck {
            theta: 0.15,
            sigma: 0.2,
            random_steps,
        })),
    });
    spec
}
