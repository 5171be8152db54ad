//! Multilayer perceptrons on libtorch tensors, initialised from the algorithm's own generator.
//!
//! A network is a list of affine layers `layers.<i>.weight` [out, in] and `layers.<i>.bias`
//! \[out\] (PyTorch's `nn.Linear` layout, so a Python `nn.Sequential` of `Linear`s loads the
//! safetensors after renaming), with the hidden nonlinearity between layers and optionally tanh
//! on the output.

use std::collections::HashMap;

use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

use super::config::Activation;
use super::random::standard_normal;

/// How the weights of a new network are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// Orthogonal weights with gain √2 on hidden layers and `output_gain` on the last one, zero
    /// biases (CleanRL `layer_init`: 0.01 for the policy mean, 1 for the value head).
    Orthogonal {
        /// Gain of the last layer.
        output_gain: f64,
    },
    /// PyTorch's `nn.Linear` default: weights and biases uniform in ±1/√fan_in (CleanRL's DDPG).
    PytorchDefault,
}

/// An MLP whose parameters are leaf tensors with gradients.
#[derive(Debug)]
pub struct Mlp {
    weights: Vec<Tensor>,
    biases: Vec<Tensor>,
    activation: Activation,
    tanh_output: bool,
}

impl Mlp {
    /// A network with layer widths `sizes` (input first, output last), `f32` on `device`.
    pub fn new(
        sizes: &[usize],
        activation: Activation,
        tanh_output: bool,
        init: Init,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Self {
        assert!(sizes.len() >= 2, "an MLP needs input and output sizes");
        let layers = sizes.len() - 1;
        let mut weights = Vec::with_capacity(layers);
        let mut biases = Vec::with_capacity(layers);
        for i in 0..layers {
            let (fan_in, fan_out) = (sizes[i], sizes[i + 1]);
            let (weight, bias) = match init {
                Init::Orthogonal { output_gain } => {
                    let gain = if i + 1 == layers {
                        output_gain
                    } else {
                        std::f64::consts::SQRT_2
                    };
                    (
                        orthogonal(fan_out, fan_in, gain, rng),
                        Tensor::zeros([fan_out as i64], (Kind::Float, Device::Cpu)),
                    )
                }
                Init::PytorchDefault => {
                    let bound = 1.0 / (fan_in as f64).sqrt();
                    let mut uniform = |n: usize| {
                        let values: Vec<f32> = (0..n)
                            .map(|_| {
                                ((2.0 * rand::RngExt::random::<f64>(rng) - 1.0) * bound) as f32
                            })
                            .collect();
                        Tensor::from_slice(&values)
                    };
                    let weight = uniform(fan_out * fan_in).view([fan_out as i64, fan_in as i64]);
                    (weight, uniform(fan_out))
                }
            };
            weights.push(weight.to_device(device).set_requires_grad(true));
            biases.push(bias.to_device(device).set_requires_grad(true));
        }
        Self {
            weights,
            biases,
            activation,
            tanh_output,
        }
    }

    /// The output for a batch of inputs [batch, in].
    pub fn forward(&self, input: &Tensor) -> Tensor {
        let last = self.weights.len() - 1;
        let mut x = input.shallow_clone();
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            x = x.linear(w, Some(b));
            if i < last {
                x = match self.activation {
                    Activation::Tanh => x.tanh(),
                    Activation::Relu => x.relu(),
                };
            } else if self.tanh_output {
                x = x.tanh();
            }
        }
        x
    }

    /// Parameters by name, `layers.<i>.weight` and `layers.<i>.bias` in layer order (handles
    /// sharing storage and gradients with the network).
    pub fn named_parameters(&self) -> Vec<(String, Tensor)> {
        let mut named = Vec::with_capacity(2 * self.weights.len());
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            named.push((format!("layers.{i}.weight"), w.shallow_clone()));
            named.push((format!("layers.{i}.bias"), b.shallow_clone()));
        }
        named
    }

    /// Overwrites every parameter with `tensors[name]`; the error names a missing tensor or a
    /// shape that differs.
    pub fn load(&mut self, tensors: &HashMap<String, Tensor>) -> Result<(), String> {
        for (name, mut parameter) in self.named_parameters() {
            let source = tensors
                .get(&name)
                .ok_or_else(|| format!("tensor {name} is missing"))?;
            copy_checked(&name, &mut parameter, source)?;
        }
        Ok(())
    }

    /// Whether backward passes through this network compute its parameters' gradients (off
    /// while only the gradient with respect to its input is needed, e.g. DDPG's actor step
    /// through the critic).
    pub fn set_trainable(&self, trainable: bool) {
        for parameter in self.weights.iter().chain(&self.biases) {
            let _ = parameter.set_requires_grad(trainable);
        }
    }

    /// Adds `values` (one per output) to the output layer's bias, e.g. to centre an untrained
    /// policy's actions.
    ///
    /// # Panics
    /// When `values` does not have one value per output.
    pub fn shift_output_bias(&mut self, values: &[f64]) {
        let bias = self.biases.last_mut().expect("an MLP has an output layer");
        assert_eq!(bias.size(), [values.len() as i64], "one bias per output");
        let values: Vec<f32> = values.iter().map(|&v| v as f32).collect();
        let source = Tensor::from_slice(&values).to_device(bias.device());
        let _ = tch::no_grad(|| bias.g_add_(&source));
    }

    /// Makes this network a copy of `other` (same architecture).
    pub fn copy_from(&mut self, other: &Mlp) {
        tch::no_grad(|| {
            for ((_, mut mine), (_, theirs)) in self
                .named_parameters()
                .into_iter()
                .zip(other.named_parameters())
            {
                mine.copy_(&theirs);
            }
        });
    }

    /// Polyak averaging toward `other`: θ ← (1 − τ)·θ + τ·θ_other.
    pub fn soft_update(&mut self, other: &Mlp, tau: f64) {
        tch::no_grad(|| {
            for ((_, mut mine), (_, theirs)) in self
                .named_parameters()
                .into_iter()
                .zip(other.named_parameters())
            {
                let _ = mine.lerp_(&theirs, tau);
            }
        });
    }
}

/// Copies `source` into `target` under `no_grad`, checking shape and converting to the target's
/// kind and device.
pub fn copy_checked(name: &str, target: &mut Tensor, source: &Tensor) -> Result<(), String> {
    if source.size() != target.size() {
        return Err(format!(
            "tensor {name} has shape {:?}, expected {:?}",
            source.size(),
            target.size()
        ));
    }
    let source = source.to_kind(target.kind()).to_device(target.device());
    tch::no_grad(|| target.copy_(&source));
    Ok(())
}

/// A [rows, cols] orthogonal matrix times `gain`, as `torch.nn.init.orthogonal_`: the Q of the
/// QR decomposition of a standard normal matrix, signs fixed by R's diagonal.
fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut ChaCha8Rng) -> Tensor {
    let values: Vec<f64> = (0..rows * cols).map(|_| standard_normal(rng)).collect();
    let mut flat = Tensor::from_slice(&values).view([rows as i64, cols as i64]);
    if rows < cols {
        flat = flat.t_copy();
    }
    let (q, r) = Tensor::linalg_qr(&flat, "reduced");
    let mut q = q * r.diag(0).sign();
    if rows < cols {
        q = q.t_copy();
    }
    (q * gain).to_kind(Kind::Float).contiguous()
}
