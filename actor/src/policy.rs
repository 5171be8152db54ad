//! The policy network in plain Rust: a multilayer perceptron evaluated over a batch of
//! environments, from the weights the learner broadcasts (`PolicyUpdate`) and the architecture
//! of the experiment spec (`PolicyArchitecture`).
//!
//! Layout on the wire: `layers.<i>.weight` is `[out, in]` row-major and `layers.<i>.bias`
//! `[out]`, for i = 0..=hidden.len() (the last layer is the output); `log_std` `[actions]` is the
//! state-independent log standard deviation of PPO's Gaussian. Observations are normalised as
//! o_n = clamp((o − mean)/std, −clip, clip) before the first layer; hidden layers apply tanh or
//! relu; the output is linear (Gaussian mean) or tanh (`tanh_output`, DDPG). Everything is in
//! normalised units: actions in [−1, 1] are mapped to each component's bounds by the rollout.
//!
//! The forward pass is a small GEMM per layer: weights are repacked at load time into panels of
//! 8 outputs (each panel contiguous, input-major), and a block of 4 environments accumulates a
//! 4 × 8 tile in registers while streaming one panel (vectorised by the compiler for the
//! baseline x86-64 target, SSE2). Buffers are kept
//! between calls: a call allocates only when the batch is larger than every earlier one.

use std::collections::HashMap;

use gait_proto::v1::{Activation, PolicyArchitecture, PolicyUpdate};

/// Outputs per packed weight panel (one register tile's width).
const PANEL: usize = 8;
/// Environments per register tile.
const ROWS: usize = 4;

/// Why a policy update does not fit the architecture.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolicyError {
    /// The architecture itself is unusable (zero sizes, unspecified activation).
    #[error("policy architecture: {0}")]
    Architecture(String),
    /// A tensor the architecture needs is absent.
    #[error("policy tensor '{name}' is missing (expected shape {expected:?})")]
    Missing {
        /// Tensor name.
        name: String,
        /// Its expected shape.
        expected: Vec<usize>,
    },
    /// A tensor's declared shape is not the architecture's.
    #[error("policy tensor '{name}' has shape {found:?}, expected {expected:?}")]
    Shape {
        /// Tensor name.
        name: String,
        /// The shape it declares (or, for the normaliser, its length).
        found: Vec<usize>,
        /// The shape the architecture needs.
        expected: Vec<usize>,
    },
    /// A tensor holds a different number of values than its shape says.
    #[error("policy tensor '{name}' holds {found} values, its shape {shape:?} needs {expected}")]
    DataLength {
        /// Tensor name.
        name: String,
        /// Its declared shape.
        shape: Vec<usize>,
        /// Values present.
        found: usize,
        /// Values the shape needs.
        expected: usize,
    },
    /// A value is NaN or infinite (or, for the normaliser's std and clip, not positive).
    #[error("policy tensor '{name}' has the invalid value {value} at index {index} ({expected})")]
    Value {
        /// Tensor name.
        name: String,
        /// Flat index of the value.
        index: usize,
        /// The value.
        value: f32,
        /// What is expected.
        expected: &'static str,
    },
    /// A tensor is not part of the architecture.
    #[error(
        "policy tensor '{name}' is not part of the architecture (expected layers.0 to \
         layers.{last}, weight and bias, and optionally log_std)"
    )]
    Unexpected {
        /// Tensor name.
        name: String,
        /// Index of the output layer.
        last: usize,
    },
    /// A tensor name appears twice.
    #[error("policy tensor '{name}' appears twice")]
    Duplicate {
        /// Tensor name.
        name: String,
    },
}

/// Activation of the hidden layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hidden {
    Tanh,
    Relu,
}

/// What a layer applies to W·x + b.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Output {
    Linear,
    Tanh,
    Relu,
}

/// One dense layer, repacked for the batched kernel.
#[derive(Debug, Clone)]
struct Layer {
    inputs: usize,
    outputs: usize,
    /// Panels × inputs × PANEL: `packed[(p·inputs + i)·PANEL + k] = W[p·PANEL + k][i]`, zero
    /// beyond `outputs`.
    packed: Vec<f32>,
    /// Bias, padded with zeros to panels × PANEL.
    bias: Vec<f32>,
    output: Output,
}

impl Layer {
    fn panels(&self) -> usize {
        self.outputs.div_ceil(PANEL)
    }

    /// Row stride of this layer's output buffer (outputs padded to whole panels).
    fn stride(&self) -> usize {
        self.panels() * PANEL
    }

    /// y = f(W·x + b) for `rows` rows (a multiple of ROWS) of `x` (row stride `x_stride`) into
    /// `y` (row stride [`Self::stride`]).
    fn forward(&self, x: &[f32], x_stride: usize, rows: usize, y: &mut [f32]) {
        let n = self.inputs;
        let y_stride = self.stride();
        for p in 0..self.panels() {
            let panel = &self.packed[p * n * PANEL..(p + 1) * n * PANEL];
            let bias: [f32; PANEL] = self.bias[p * PANEL..(p + 1) * PANEL]
                .try_into()
                .expect("bias padded to whole panels");
            let (panel, _) = panel.as_chunks::<PANEL>();
            for r0 in (0..rows).step_by(ROWS) {
                let x0 = &x[r0 * x_stride..][..n];
                let x1 = &x[(r0 + 1) * x_stride..][..n];
                let x2 = &x[(r0 + 2) * x_stride..][..n];
                let x3 = &x[(r0 + 3) * x_stride..][..n];
                // Four named accumulators (not an array of them) keep the tile in registers.
                let (mut a0, mut a1, mut a2, mut a3) = (bias, bias, bias, bias);
                for ((((w, &v0), &v1), &v2), &v3) in panel.iter().zip(x0).zip(x1).zip(x2).zip(x3) {
                    axpy(&mut a0, v0, w);
                    axpy(&mut a1, v1, w);
                    axpy(&mut a2, v2, w);
                    axpy(&mut a3, v3, w);
                }
                let mut acc = [a0, a1, a2, a3];
                for (r, tile) in acc.iter_mut().enumerate() {
                    match self.output {
                        Output::Linear => {}
                        Output::Tanh => tile.iter_mut().for_each(|v| *v = tanh(*v)),
                        Output::Relu => tile.iter_mut().for_each(|v| *v = v.max(0.0)),
                    }
                    y[(r0 + r) * y_stride + p * PANEL..][..PANEL].copy_from_slice(tile);
                }
            }
        }
    }
}

/// acc += x·w over one panel's outputs (vectorised: a fixed-length lane loop).
#[inline(always)]
fn axpy(acc: &mut [f32; PANEL], x: f32, w: &[f32; PANEL]) {
    for k in 0..PANEL {
        acc[k] += x * w[k];
    }
}

/// tanh in f32 as a rational function (the odd 13/6 minimax fit Eigen uses), branch-free so
/// the tile loops vectorise; absolute error below 1e-6 on the whole line (tested).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    // Beyond ±7.9053111 tanh rounds to ±1 in f32.
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let mut p = -2.760_768_5e-16_f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 - 8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    let mut q = 1.198_258_4e-6_f32;
    q = q * x2 + 1.185_347e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525e-3;
    x * p / q
}

/// The policy MLP of one version with its observation normaliser, evaluated over batches.
#[derive(Debug, Clone)]
pub struct PolicyNetwork {
    version: u64,
    observation_size: usize,
    action_size: usize,
    layers: Vec<Layer>,
    log_std: Option<Vec<f32>>,
    mean: Vec<f32>,
    std: Vec<f32>,
    clip: f32,
    /// Rows the buffers hold (a multiple of ROWS).
    capacity: usize,
    /// Normalised observations, capacity × observation_size.
    input: Vec<f32>,
    /// Activations of alternate layers, capacity × the widest padded layer.
    buffers: [Vec<f32>; 2],
}

/// The normaliser's (mean, std, clip) for `observation_size` observations, checked (absent:
/// the identity, mean 0, std 1, no clipping); errors name the field.
fn checked_normalizer(
    normalizer: Option<&gait_proto::v1::ObservationNormalizer>,
    observation_size: usize,
) -> Result<(Vec<f32>, Vec<f32>, f32), PolicyError> {
    let Some(n) = normalizer else {
        return Ok((
            vec![0.0; observation_size],
            vec![1.0; observation_size],
            f32::INFINITY,
        ));
    };
    for (name, values) in [("normalizer.mean", &n.mean), ("normalizer.std", &n.std)] {
        if values.len() != observation_size {
            return Err(PolicyError::Shape {
                name: name.into(),
                found: vec![values.len()],
                expected: vec![observation_size],
            });
        }
        finite(name, values)?;
    }
    if let Some(index) = n.std.iter().position(|&s| s <= 0.0) {
        return Err(PolicyError::Value {
            name: "normalizer.std".into(),
            index,
            value: n.std[index],
            expected: "a positive standard deviation",
        });
    }
    if n.clip.is_nan() || n.clip <= 0.0 {
        return Err(PolicyError::Value {
            name: "normalizer.clip".into(),
            index: 0,
            value: n.clip,
            expected: "a positive bound (infinity: no clipping)",
        });
    }
    Ok((n.mean.clone(), n.std.clone(), n.clip))
}

/// A tensor's name, shape and data, checked against an expected shape.
fn checked<'a>(
    tensors: &mut HashMap<&'a str, &'a gait_proto::v1::Tensor>,
    name: &str,
    expected: &[usize],
) -> Result<&'a [f32], PolicyError> {
    let tensor = tensors.remove(name).ok_or_else(|| PolicyError::Missing {
        name: name.to_string(),
        expected: expected.to_vec(),
    })?;
    let shape: Vec<usize> = tensor.shape.iter().map(|&d| d as usize).collect();
    if shape != expected {
        return Err(PolicyError::Shape {
            name: name.to_string(),
            found: shape,
            expected: expected.to_vec(),
        });
    }
    let count: usize = expected.iter().product();
    if tensor.data.len() != count {
        return Err(PolicyError::DataLength {
            name: name.to_string(),
            shape,
            found: tensor.data.len(),
            expected: count,
        });
    }
    finite(name, &tensor.data)?;
    Ok(&tensor.data)
}

fn finite(name: &str, data: &[f32]) -> Result<(), PolicyError> {
    match data.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(PolicyError::Value {
            name: name.to_string(),
            index,
            value: data[index],
            expected: "a finite value",
        }),
        None => Ok(()),
    }
}

impl PolicyNetwork {
    /// Builds the network of `update` for `architecture`, checking every tensor's name, shape
    /// and values (errors name the tensor and what was expected). An absent normaliser means
    /// the identity (mean 0, std 1, no clipping).
    pub fn from_update(
        architecture: &PolicyArchitecture,
        update: &PolicyUpdate,
    ) -> Result<Self, PolicyError> {
        let observation_size = architecture.observation_size as usize;
        let action_size = architecture.action_size as usize;
        if observation_size == 0 || action_size == 0 {
            return Err(PolicyError::Architecture(format!(
                "observation_size {observation_size} and action_size {action_size} must be \
                 positive"
            )));
        }
        if let Some(i) = architecture.hidden.iter().position(|&h| h == 0) {
            return Err(PolicyError::Architecture(format!(
                "hidden layer {i} has no units"
            )));
        }
        let hidden = match architecture.activation() {
            Activation::Tanh => Hidden::Tanh,
            Activation::Relu => Hidden::Relu,
            Activation::Unspecified => {
                return Err(PolicyError::Architecture(format!(
                    "activation {} is not tanh or relu",
                    architecture.activation
                )));
            }
        };
        let mut tensors = HashMap::new();
        for tensor in &update.weights {
            if tensors.insert(tensor.name.as_str(), tensor).is_some() {
                return Err(PolicyError::Duplicate {
                    name: tensor.name.clone(),
                });
            }
        }
        let widths: Vec<usize> = std::iter::once(observation_size)
            .chain(architecture.hidden.iter().map(|&h| h as usize))
            .chain(std::iter::once(action_size))
            .collect();
        let last = widths.len() - 2;
        let mut layers = Vec::with_capacity(last + 1);
        for (i, pair) in widths.windows(2).enumerate() {
            let (inputs, outputs) = (pair[0], pair[1]);
            let weight = checked(
                &mut tensors,
                &format!("layers.{i}.weight"),
                &[outputs, inputs],
            )?;
            let bias = checked(&mut tensors, &format!("layers.{i}.bias"), &[outputs])?;
            let output = match (i == last, hidden) {
                (true, _) if architecture.tanh_output => Output::Tanh,
                (true, _) => Output::Linear,
                (false, Hidden::Tanh) => Output::Tanh,
                (false, Hidden::Relu) => Output::Relu,
            };
            layers.push(Layer::pack(inputs, outputs, weight, bias, output));
        }
        let log_std = match tensors.contains_key("log_std") {
            true => Some(checked(&mut tensors, "log_std", &[action_size])?.to_vec()),
            false => None,
        };
        if let Some(name) = tensors.keys().min() {
            return Err(PolicyError::Unexpected {
                name: name.to_string(),
                last,
            });
        }
        let (mean, std, clip) = checked_normalizer(update.normalizer.as_ref(), observation_size)?;
        Ok(Self {
            version: update.version,
            observation_size,
            action_size,
            layers,
            log_std,
            mean,
            std,
            clip,
            capacity: 0,
            input: Vec::new(),
            buffers: [Vec::new(), Vec::new()],
        })
    }

    /// Policy version (the learner's update counter).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Observation length the network reads.
    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    /// Action length the network writes.
    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// The Gaussian's log standard deviation per action component (normalised action units),
    /// when the update carried `log_std`.
    pub fn log_std(&self) -> Option<&[f32]> {
        self.log_std.as_deref()
    }

    /// Evaluates `batch` raw observations (`observations`: batch × observation_size, env-major)
    /// into `out` (batch × action_size): the Gaussian means, or the tanh actions with
    /// `tanh_output`, in normalised action space.
    ///
    /// # Panics
    ///
    /// When the slice lengths are not batch × observation_size and batch × action_size.
    pub fn forward(&mut self, observations: &[f32], batch: usize, out: &mut [f32]) {
        let (obs, act) = (self.observation_size, self.action_size);
        assert_eq!(
            observations.len(),
            batch * obs,
            "observations: batch × size"
        );
        assert_eq!(out.len(), batch * act, "out: batch × action size");
        let rows = batch.div_ceil(ROWS) * ROWS;
        self.reserve(rows);
        for (row, o) in self
            .input
            .chunks_exact_mut(obs)
            .zip(observations.chunks_exact(obs))
        {
            for j in 0..obs {
                row[j] = ((o[j] - self.mean[j]) / self.std[j]).clamp(-self.clip, self.clip);
            }
        }
        let [a, b] = &mut self.buffers;
        let (mut x, mut y) = (a, b);
        let mut x_stride = obs;
        for (i, layer) in self.layers.iter().enumerate() {
            let input = if i == 0 { &self.input[..] } else { &x[..] };
            layer.forward(input, x_stride, rows, y);
            x_stride = layer.stride();
            std::mem::swap(&mut x, &mut y);
        }
        for (row, o) in out.chunks_exact_mut(act).zip(x.chunks_exact(x_stride)) {
            row.copy_from_slice(&o[..act]);
        }
    }

    /// Grows the buffers to `rows` rows (a multiple of ROWS) when they are smaller.
    fn reserve(&mut self, rows: usize) {
        if rows <= self.capacity {
            return;
        }
        let widest = self.layers.iter().map(Layer::stride).max().unwrap_or(0);
        self.input.resize(rows * self.observation_size, 0.0);
        for buffer in &mut self.buffers {
            buffer.resize(rows * widest, 0.0);
        }
        self.capacity = rows;
    }
}

impl Layer {
    /// Repacks a row-major [outputs, inputs] weight matrix into panels.
    fn pack(inputs: usize, outputs: usize, weight: &[f32], bias: &[f32], output: Output) -> Self {
        let panels = outputs.div_ceil(PANEL);
        let mut packed = vec![0.0; panels * inputs * PANEL];
        for o in 0..outputs {
            let (p, k) = (o / PANEL, o % PANEL);
            for i in 0..inputs {
                packed[(p * inputs + i) * PANEL + k] = weight[o * inputs + i];
            }
        }
        let mut padded = vec![0.0; panels * PANEL];
        padded[..outputs].copy_from_slice(bias);
        Self {
            inputs,
            outputs,
            packed,
            bias: padded,
            output,
        }
    }
}
