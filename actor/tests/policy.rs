//! The policy forward pass against hand-computed networks, and its validation errors.

mod common;

use common::{architecture, random_update, tensor};
use gait_actor::PolicyNetwork;
use gait_actor::policy::{PolicyError, tanh};
use gait_proto::v1::{Activation, ObservationNormalizer, PolicyArchitecture, PolicyUpdate};

/// A 1-observation, one-hidden-unit relu network small enough to evaluate by hand:
/// o_n = clamp((o − 1)/2, ±clip), h = relu(2·o_n − 1), μ = 3·h + 0.5.
fn by_hand(clip: f32) -> (PolicyArchitecture, PolicyUpdate) {
    let arch = architecture(1, 1, &[1], Activation::Relu, false);
    let update = PolicyUpdate {
        version: 3,
        weights: vec![
            tensor("layers.0.weight", &[1, 1], vec![2.0]),
            tensor("layers.0.bias", &[1], vec![-1.0]),
            tensor("layers.1.weight", &[1, 1], vec![3.0]),
            tensor("layers.1.bias", &[1], vec![0.5]),
        ],
        normalizer: Some(ObservationNormalizer {
            mean: vec![1.0],
            std: vec![2.0],
            clip,
        }),
    };
    (arch, update)
}

#[test]
fn one_unit_relu_network_matches_hand_computation() {
    let (arch, update) = by_hand(10.0);
    let mut net = PolicyNetwork::from_update(&arch, &update).unwrap();
    assert_eq!(net.version(), 3);
    assert!(net.log_std().is_none());
    let mut out = [0.0; 3];
    // o = 3: o_n = 1, h = 1, μ = 3.5. o = 1: o_n = 0, h = relu(−1) = 0, μ = 0.5.
    // o = 7: o_n = 3, h = 5, μ = 15.5.
    net.forward(&[3.0, 1.0, 7.0], 3, &mut out);
    assert_eq!(out, [3.5, 0.5, 15.5]);
    // Clip 0.75: o = 7 gives o_n = 0.75, h = 0.5, μ = 2.
    let (arch, update) = by_hand(0.75);
    let mut net = PolicyNetwork::from_update(&arch, &update).unwrap();
    let mut out = [0.0; 2];
    net.forward(&[7.0, -100.0], 2, &mut out);
    // o = −100: o_n = −0.75, h = relu(−2.5) = 0, μ = 0.5.
    assert_eq!(out, [2.0, 0.5]);
}

/// Two observations, hidden [3] tanh, two tanh outputs, written out by hand:
/// x = ((0.5 − 0.5)/1, (2 − 0)/0.5) = (0, 4) clipped to (0, 3);
/// h = tanh(W0·x + b0) with W0 = [[1, 0], [0, 0.5], [1, −1]], b0 = (0.1, −1, 0):
///   (tanh 0.1, tanh 0.5, tanh −3);
/// a = tanh(W1·h + b1) with W1 = [[1, 1, 1], [0, 2, 0]], b1 = (0, −0.5).
#[test]
fn two_layer_tanh_network_with_clip_and_tanh_output() {
    let arch = architecture(2, 2, &[3], Activation::Tanh, true);
    let update = PolicyUpdate {
        version: 1,
        weights: vec![
            tensor(
                "layers.0.weight",
                &[3, 2],
                vec![1.0, 0.0, 0.0, 0.5, 1.0, -1.0],
            ),
            tensor("layers.0.bias", &[3], vec![0.1, -1.0, 0.0]),
            tensor(
                "layers.1.weight",
                &[2, 3],
                vec![1.0, 1.0, 1.0, 0.0, 2.0, 0.0],
            ),
            tensor("layers.1.bias", &[2], vec![0.0, -0.5]),
        ],
        normalizer: Some(ObservationNormalizer {
            mean: vec![0.5, 0.0],
            std: vec![1.0, 0.5],
            clip: 3.0,
        }),
    };
    let mut net = PolicyNetwork::from_update(&arch, &update).unwrap();
    let mut out = [0.0; 2];
    net.forward(&[0.5, 2.0], 1, &mut out);
    let h = [0.1f64.tanh(), 0.5f64.tanh(), (-3.0f64).tanh()];
    let expected = [(h[0] + h[1] + h[2]).tanh(), (2.0 * h[1] - 0.5).tanh()];
    for k in 0..2 {
        assert!(
            (f64::from(out[k]) - expected[k]).abs() < 2e-6,
            "{out:?} vs {expected:?}"
        );
    }
}

/// A direct f64 evaluation of the wire format (row-major [out, in] weights).
fn reference(arch: &PolicyArchitecture, update: &PolicyUpdate, obs: &[f32]) -> Vec<f64> {
    let n = update.normalizer.as_ref().unwrap();
    let mut x: Vec<f64> = obs
        .iter()
        .enumerate()
        .map(|(j, &o)| {
            let v = (f64::from(o) - f64::from(n.mean[j])) / f64::from(n.std[j]);
            v.clamp(-f64::from(n.clip), f64::from(n.clip))
        })
        .collect();
    let layers = arch.hidden.len() + 1;
    for i in 0..layers {
        let find = |name: String| update.weights.iter().find(|t| t.name == name).unwrap();
        let w = find(format!("layers.{i}.weight"));
        let b = find(format!("layers.{i}.bias"));
        let (n_out, n_in) = (w.shape[0] as usize, w.shape[1] as usize);
        let mut y = vec![0.0; n_out];
        for o in 0..n_out {
            let mut s = f64::from(b.data[o]);
            for k in 0..n_in {
                s += f64::from(w.data[o * n_in + k]) * x[k];
            }
            y[o] = if i + 1 < layers {
                match arch.activation() {
                    Activation::Relu => s.max(0.0),
                    _ => s.tanh(),
                }
            } else if arch.tanh_output {
                s.tanh()
            } else {
                s
            };
        }
        x = y;
    }
    x
}

#[test]
fn batched_forward_matches_direct_evaluation_for_odd_sizes() {
    // Sizes that are not multiples of the 4-row, 8-output tiles; batches 1, 5 and 13, and a
    // larger batch before a smaller one (buffers are reused).
    let cases = [
        architecture(3, 1, &[5, 7], Activation::Tanh, false),
        architecture(11, 6, &[9, 17, 3], Activation::Relu, false),
        architecture(91, 9, &[33], Activation::Tanh, true),
    ];
    for (c, arch) in cases.iter().enumerate() {
        let update = random_update(arch, 1, c as u64);
        let mut net = PolicyNetwork::from_update(arch, &update).unwrap();
        let (obs, act) = (arch.observation_size as usize, arch.action_size as usize);
        for batch in [13usize, 1, 5] {
            let input: Vec<f32> = (0..batch * obs)
                .map(|k| ((k * 37 % 101) as f32 / 10.0) - 5.0)
                .collect();
            let mut out = vec![0.0; batch * act];
            net.forward(&input, batch, &mut out);
            for r in 0..batch {
                let expected = reference(arch, &update, &input[r * obs..(r + 1) * obs]);
                for k in 0..act {
                    let got = f64::from(out[r * act + k]);
                    assert!(
                        (got - expected[k]).abs() < 1e-5 * (1.0 + expected[k].abs()),
                        "case {c} batch {batch} row {r} output {k}: {got} vs {}",
                        expected[k]
                    );
                }
            }
        }
    }
}

#[test]
fn log_std_is_exposed() {
    let arch = architecture(3, 2, &[4], Activation::Tanh, false);
    let net = PolicyNetwork::from_update(&arch, &random_update(&arch, 9, 1)).unwrap();
    assert_eq!(net.log_std(), Some(&[-0.5f32, -0.5][..]));
    assert_eq!(net.version(), 9);
}

#[test]
fn fast_tanh_is_within_1e_6_of_tanh() {
    let mut worst = 0.0f64;
    for k in -200_000..=200_000 {
        let x = k as f32 * 1e-4;
        worst = worst.max((f64::from(tanh(x)) - f64::from(x).tanh()).abs());
    }
    for x in [
        -1e30f32,
        -20.0,
        20.0,
        1e30,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ] {
        worst = worst.max((f64::from(tanh(x)) - f64::from(x).tanh()).abs());
    }
    assert!(worst < 1e-6, "worst error {worst:e}");
}

fn error(arch: &PolicyArchitecture, update: &PolicyUpdate) -> String {
    PolicyNetwork::from_update(arch, update)
        .unwrap_err()
        .to_string()
}

#[test]
fn errors_name_the_tensor_and_what_was_expected() {
    let arch = architecture(3, 2, &[4], Activation::Tanh, false);
    let good = random_update(&arch, 1, 2);
    assert!(PolicyNetwork::from_update(&arch, &good).is_ok());

    let mut missing = good.clone();
    missing.weights.retain(|t| t.name != "layers.1.bias");
    assert_eq!(
        PolicyNetwork::from_update(&arch, &missing).unwrap_err(),
        PolicyError::Missing {
            name: "layers.1.bias".into(),
            expected: vec![2],
        }
    );

    let mut shape = good.clone();
    shape.weights[0].shape = vec![3, 4];
    assert_eq!(
        error(&arch, &shape),
        "policy tensor 'layers.0.weight' has shape [3, 4], expected [4, 3]"
    );

    let mut length = good.clone();
    length.weights[2].data.pop();
    assert_eq!(
        error(&arch, &length),
        "policy tensor 'layers.1.weight' holds 7 values, its shape [2, 4] needs 8"
    );

    let mut nan = good.clone();
    nan.weights[1].data[2] = f32::NAN;
    let text = error(&arch, &nan);
    assert!(
        text.contains("'layers.0.bias'") && text.contains("index 2"),
        "{text}"
    );
    assert!(text.contains("NaN") && text.contains("finite"), "{text}");

    let mut infinite = good.clone();
    infinite.weights.last_mut().unwrap().data[1] = f32::INFINITY;
    assert!(error(&arch, &infinite).contains("'log_std'"));

    let mut extra = good.clone();
    extra
        .weights
        .push(tensor("layers.2.weight", &[1], vec![0.0]));
    assert_eq!(
        error(&arch, &extra),
        "policy tensor 'layers.2.weight' is not part of the architecture (expected layers.0 \
         to layers.1, weight and bias, and optionally log_std)"
    );

    let mut twice = good.clone();
    twice.weights.push(good.weights[0].clone());
    assert!(error(&arch, &twice).contains("'layers.0.weight' appears twice"));

    let mut log_std = good.clone();
    log_std.weights.last_mut().unwrap().shape = vec![3];
    assert!(error(&arch, &log_std).contains("'log_std' has shape [3], expected [2]"));

    let mut mean = good.clone();
    mean.normalizer.as_mut().unwrap().mean.push(0.0);
    assert!(error(&arch, &mean).contains("'normalizer.mean' has shape [4], expected [3]"));

    let mut std = good.clone();
    std.normalizer.as_mut().unwrap().std[1] = 0.0;
    let text = error(&arch, &std);
    assert!(
        text.contains("'normalizer.std'") && text.contains("index 1"),
        "{text}"
    );

    let mut std_nan = good.clone();
    std_nan.normalizer.as_mut().unwrap().std[0] = f32::NAN;
    assert!(error(&arch, &std_nan).contains("'normalizer.std'"));

    let mut clip = good.clone();
    clip.normalizer.as_mut().unwrap().clip = 0.0;
    assert!(error(&arch, &clip).contains("'normalizer.clip'"));

    let unspecified = architecture(3, 2, &[4], Activation::Unspecified, false);
    assert!(error(&unspecified, &good).contains("activation"));
}

#[test]
fn absent_normalizer_is_the_identity() {
    let (arch, mut update) = by_hand(10.0);
    update.normalizer = None;
    let mut net = PolicyNetwork::from_update(&arch, &update).unwrap();
    let mut out = [0.0];
    // o_n = 3, h = 5, μ = 15.5.
    net.forward(&[3.0], 1, &mut out);
    assert_eq!(out, [15.5]);
}
