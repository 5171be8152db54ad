//! The actor's plain-Rust forward pass (`gait_actor::PolicyNetwork`) against the learner's tch
//! network on the same weights and observation normaliser: the study's 2 × 512 tanh policy on the
//! seed observation of torque walking (91 values, 7 actions), PPO's linear mean and DDPG's tanh
//! output, a relu variant, over a batch of random observations.

use gait_actor::PolicyNetwork;
use gait_learner::algo::config::Activation;
use gait_learner::algo::networks::{Init, Mlp};
use gait_learner::algo::normalizer::ObservationNormalizer;
use gait_learner::algo::{NamedTensor, PolicyShape, PolicySnapshot};
use gait_learner::wire;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

fn named(name: &str, tensor: &Tensor) -> NamedTensor {
    NamedTensor {
        name: name.to_string(),
        shape: tensor.size().iter().map(|&d| d as usize).collect(),
        data: Vec::<f32>::try_from(&tensor.reshape([-1])).unwrap(),
    }
}

/// Largest |actor − learner| over a batch, for one architecture.
fn worst_difference(hidden: &[usize], activation: Activation, tanh_output: bool) -> f64 {
    tch::set_num_threads(1);
    let (observations, actions, batch) = (91usize, 7usize, 64usize);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut sizes = vec![observations];
    sizes.extend_from_slice(hidden);
    sizes.push(actions);
    let network = Mlp::new(
        &sizes,
        activation,
        tanh_output,
        Init::Orthogonal { output_gain: 1.0 },
        &mut rng,
        Device::Cpu,
    );
    // A normaliser with real statistics: observations of varied scale and offset.
    let raw: Vec<f32> = (0..batch * observations)
        .map(|k| {
            let column = (k % observations) as f32;
            (rng.random::<f32>() - 0.5) * (1.0 + column) + 0.1 * column
        })
        .collect();
    let mut normalizer = ObservationNormalizer::new(observations, true, Device::Cpu);
    normalizer.observe(&raw);
    normalizer.commit();
    let input = Tensor::from_slice(&raw).view([batch as i64, observations as i64]);
    let expected = tch::no_grad(|| network.forward(&normalizer.normalize(&input)));
    let expected = Vec::<f32>::try_from(&expected.to_kind(Kind::Float).reshape([-1])).unwrap();

    let update = wire::policy_update(&PolicySnapshot {
        version: 3,
        tensors: network
            .named_parameters()
            .iter()
            .map(|(name, t)| named(name, t))
            .collect(),
        normalizer: normalizer.snapshot(),
    });
    let architecture = wire::policy_architecture(&PolicyShape {
        observation_size: observations,
        action_size: actions,
        hidden: hidden.to_vec(),
        activation,
        tanh_output,
    });
    let mut actor = PolicyNetwork::from_update(&architecture, &update).unwrap();
    let mut out = vec![0.0f32; batch * actions];
    actor.forward(&raw, batch, &mut out);
    out.iter()
        .zip(&expected)
        .map(|(a, e)| f64::from((a - e).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn the_actors_forward_pass_matches_the_learners_network() {
    for (hidden, activation, tanh_output, label) in [
        (
            vec![512, 512],
            Activation::Tanh,
            false,
            "2×512 tanh, Gaussian mean (PPO)",
        ),
        (
            vec![512, 512],
            Activation::Tanh,
            true,
            "2×512 tanh, tanh output (DDPG)",
        ),
        (vec![256, 256], Activation::Relu, false, "2×256 relu"),
        (vec![1024, 512], Activation::Tanh, false, "1024×512 tanh"),
    ] {
        let worst = worst_difference(&hidden, activation, tanh_output);
        println!("{label}: worst |actor − learner| over 64 observations × 7 actions = {worst:.2e}");
        assert!(worst < 1e-5, "{label}: {worst}");
    }
}
