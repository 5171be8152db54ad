//! Property test of the policy reader: a `PolicyUpdate` and `PolicyArchitecture` as a
//! checkpoint's `.pb` files or a learner's broadcast hold them, damaged at random (shapes,
//! names, data lengths, values, sizes, activation, normaliser). Building the network never
//! panics: it fails with an error naming what is wrong, or it builds a network whose actions
//! are finite for finite observations.

mod common;

use common::{architecture, random_update};
use gait_actor::PolicyNetwork;
use gait_proto::v1::{Activation, PolicyArchitecture, PolicyUpdate};
use proptest::prelude::*;
use proptest::test_runner::Config;

/// One damage to the policy files.
#[derive(Debug, Clone)]
enum Damage {
    /// A dimension of a tensor's shape set to a value.
    Shape { tensor: usize, dim: usize, to: u32 },
    /// A tensor's data cut or grown by this many values.
    Length { tensor: usize, by: i32 },
    /// A weight set to a value.
    Value { tensor: usize, at: usize, to: f32 },
    /// A tensor renamed.
    Rename { tensor: usize, to: String },
    /// A tensor removed.
    Remove { tensor: usize },
    /// A tensor given twice.
    Duplicate { tensor: usize },
    /// The architecture's observation, action or hidden sizes changed.
    Size { which: usize, to: u32 },
    /// The activation's wire value set.
    Activation(i32),
    /// A normaliser value (mean, std, clip) set.
    Normalizer { which: usize, at: usize, to: f32 },
}

fn hostile_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(f32::MAX),
        Just(f32::MIN_POSITIVE),
        -1e3..1e3f32,
    ]
}

fn hostile_u32() -> impl Strategy<Value = u32> {
    prop_oneof![Just(0), Just(1), Just(u32::MAX), Just(1 << 20), 0..64u32]
}

fn damage() -> impl Strategy<Value = Damage> {
    let tensor = 0..8usize;
    prop_oneof![
        (tensor.clone(), 0..3usize, hostile_u32()).prop_map(|(tensor, dim, to)| Damage::Shape {
            tensor,
            dim,
            to
        }),
        (tensor.clone(), -5..5i32).prop_map(|(tensor, by)| Damage::Length { tensor, by }),
        (tensor.clone(), 0..64usize, hostile_f32()).prop_map(|(tensor, at, to)| Damage::Value {
            tensor,
            at,
            to
        }),
        (
            tensor.clone(),
            prop_oneof![
                Just("log_std".to_string()),
                Just("layers.9.weight".to_string()),
                Just(String::new()),
                "[a-z.0-9]{1,16}",
            ]
        )
            .prop_map(|(tensor, to)| Damage::Rename { tensor, to }),
        tensor.clone().prop_map(|tensor| Damage::Remove { tensor }),
        tensor.prop_map(|tensor| Damage::Duplicate { tensor }),
        (0..4usize, hostile_u32()).prop_map(|(which, to)| Damage::Size { which, to }),
        (-2..4i32).prop_map(Damage::Activation),
        (0..3usize, 0..8usize, hostile_f32()).prop_map(|(which, at, to)| Damage::Normalizer {
            which,
            at,
            to
        }),
    ]
}

fn apply(arch: &mut PolicyArchitecture, update: &mut PolicyUpdate, damage: &Damage) {
    let count = update.weights.len();
    match damage {
        Damage::Shape { tensor, dim, to } => {
            let shape = &mut update.weights[tensor % count].shape;
            match shape.get_mut(*dim) {
                Some(d) => *d = *to,
                None => shape.push(*to),
            }
        }
        Damage::Length { tensor, by } => {
            let data = &mut update.weights[tensor % count].data;
            let length = (data.len() as i64 + i64::from(*by)).max(0) as usize;
            data.resize(length, 0.5);
        }
        Damage::Value { tensor, at, to } => {
            let data = &mut update.weights[tensor % count].data;
            if !data.is_empty() {
                let i = at % data.len();
                data[i] = *to;
            }
        }
        Damage::Rename { tensor, to } => update.weights[tensor % count].name = to.clone(),
        Damage::Remove { tensor } => {
            update.weights.remove(tensor % count);
        }
        Damage::Duplicate { tensor } => {
            let copy = update.weights[tensor % count].clone();
            update.weights.push(copy);
        }
        Damage::Size { which, to } => match which {
            0 => arch.observation_size = *to,
            1 => arch.action_size = *to,
            2 => arch.hidden.push(*to),
            _ => arch.hidden[0] = *to,
        },
        Damage::Activation(value) => arch.activation = *value,
        Damage::Normalizer { which, at, to } => {
            let normalizer = update.normalizer.as_mut().expect("a normaliser");
            match which {
                0 => {
                    let i = at % normalizer.mean.len();
                    normalizer.mean[i] = *to;
                }
                1 => {
                    let i = at % normalizer.std.len();
                    normalizer.std[i] = *to;
                }
                _ => normalizer.clip = *to,
            }
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 512, failure_persistence: None, ..Config::default() })]

    #[test]
    fn damaged_policies_build_or_are_refused_by_name(
        damages in prop::collection::vec(damage(), 1..4),
        seed in any::<u64>(),
    ) {
        let mut arch = architecture(5, 2, &[6], Activation::Tanh, false);
        let mut update = random_update(&arch, 3, seed);
        prop_assume!(update.weights.len() <= 8);
        for damage in &damages {
            apply(&mut arch, &mut update, damage);
            if update.weights.is_empty() {
                break;
            }
        }
        match PolicyNetwork::from_update(&arch, &update) {
            Ok(mut network) => {
                let observations = vec![0.3f32; network.observation_size() * 2];
                let mut actions = vec![0.0f32; network.action_size() * 2];
                network.forward(&observations, 2, &mut actions);
                prop_assert!(actions.iter().all(|a| a.is_finite()), "{actions:?}");
            }
            Err(error) => prop_assert!(!error.to_string().is_empty()),
        }
    }
}
