//! Adam with state that checkpoints can hold, and gradient-norm clipping.
//!
//! `tch::nn::Optimizer` keeps Adam's moments inside libtorch without a way to read or restore
//! them, so a resumed run would restart the moments and bias corrections. This is Adam as
//! `torch.optim.Adam` computes it (β₁ 0.9, β₂ 0.999, ε 1e-8, no weight decay, PyTorch's
//! defaults), over named parameters, with its moments and step count exposed.

use std::collections::HashMap;

use tch::Tensor;

use super::networks::copy_checked;

/// First-moment decay β₁ (PyTorch's default).
pub const BETA1: f64 = 0.9;
/// Second-moment decay β₂ (PyTorch's default).
pub const BETA2: f64 = 0.999;
/// Denominator guard ε (PyTorch's default).
pub const EPSILON: f64 = 1e-8;

/// Whether a gradient of joint L2 norm `norm` may be stepped with: finite, and no larger than
/// √(f32::MAX) ≈ 1.8·10¹⁹, since Adam squares each component into its f32 second moment
/// (a larger one could make it infinite and freeze the parameter for good). An update whose
/// gradient fails this is skipped.
pub fn is_steppable(norm: f64) -> bool {
    norm.is_finite() && norm <= f64::from(f32::MAX).sqrt()
}

/// Adam over a fixed list of named parameters.
#[derive(Debug)]
pub struct Adam {
    parameters: Vec<(String, Tensor)>,
    exp_avg: Vec<Tensor>,
    exp_avg_sq: Vec<Tensor>,
    learning_rate: f64,
    steps: u64,
}

impl Adam {
    /// An optimiser of `parameters` (handles sharing storage with the network).
    pub fn new(parameters: Vec<(String, Tensor)>, learning_rate: f64) -> Self {
        let zeros = |p: &Tensor| tch::no_grad(|| p.zeros_like());
        let exp_avg = parameters.iter().map(|(_, p)| zeros(p)).collect();
        let exp_avg_sq = parameters.iter().map(|(_, p)| zeros(p)).collect();
        Self {
            parameters,
            exp_avg,
            exp_avg_sq,
            learning_rate,
            steps: 0,
        }
    }

    /// Clears every parameter's gradient.
    pub fn zero_grad(&mut self) {
        for (_, p) in &mut self.parameters {
            p.zero_grad();
        }
    }

    fn gradients(&self) -> Vec<Tensor> {
        self.parameters
            .iter()
            .map(|(_, p)| p.grad())
            .filter(Tensor::defined)
            .collect()
    }

    /// The joint L2 norm of the gradients (0 without any; NaN or infinite when one is).
    pub fn gradient_norm(&self) -> f64 {
        norm(&self.gradients())
    }

    /// Scales the gradients so their joint L2 norm is at most `max_norm`
    /// (`torch.nn.utils.clip_grad_norm_`, with its 1e-6 guard); returns the norm before
    /// clipping (a gradient that is not finite is left as it is).
    pub fn clip_grad_norm(&mut self, max_norm: f64) -> f64 {
        let grads = self.gradients();
        let norm = norm(&grads);
        if !norm.is_finite() {
            return norm;
        }
        let coefficient = (max_norm / (norm + 1e-6)).min(1.0);
        if coefficient < 1.0 {
            tch::no_grad(|| {
                for mut g in grads {
                    let _ = g.g_mul_scalar_(coefficient);
                }
            });
        }
        norm
    }

    /// One Adam step from the current gradients (parameters without a gradient are skipped;
    /// check the gradient with [`is_steppable`] first). In place, seven tensor operations per
    /// parameter (two temporaries) instead of thirteen allocating ones:
    /// m ← lerp(m, g, 1 − β₁), v ← lerp(v, g², 1 − β₂), θ ← θ + m / d with
    /// d = −(√v / √(1 − β₂ᵗ) + ε) / (lr / (1 − β₁ᵗ)), which is PyTorch's
    /// θ − lr/(1 − β₁ᵗ) · m / (√v / √(1 − β₂ᵗ) + ε).
    pub fn step(&mut self) {
        self.steps += 1;
        let bias1 = 1.0 - BETA1.powi(self.steps as i32);
        let bias2_sqrt = (1.0 - BETA2.powi(self.steps as i32)).sqrt();
        let step_size = self.learning_rate / bias1;
        tch::no_grad(|| {
            for (i, (_, p)) in self.parameters.iter_mut().enumerate() {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = self.exp_avg[i].lerp_(&g, 1.0 - BETA1);
                let _ = self.exp_avg_sq[i].lerp_(&g.square(), 1.0 - BETA2);
                let mut denominator = self.exp_avg_sq[i].sqrt();
                let _ = denominator.g_mul_scalar_(-1.0 / (bias2_sqrt * step_size));
                let _ = denominator.g_add_scalar_(-EPSILON / step_size);
                let _ = p.addcdiv_(&self.exp_avg[i], &denominator);
            }
        });
    }

    /// The state as named tensors: `<prefix>.<parameter>.exp_avg`, `….exp_avg_sq` and
    /// `<prefix>.step` (f64 scalar, as PyTorch's `state["step"]`).
    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut named = Vec::with_capacity(2 * self.parameters.len() + 1);
        for (i, (name, _)) in self.parameters.iter().enumerate() {
            named.push((
                format!("{prefix}.{name}.exp_avg"),
                self.exp_avg[i].shallow_clone(),
            ));
            named.push((
                format!("{prefix}.{name}.exp_avg_sq"),
                self.exp_avg_sq[i].shallow_clone(),
            ));
        }
        named.push((
            format!("{prefix}.step"),
            Tensor::from_slice(&[self.steps as f64]),
        ));
        named
    }

    /// Restores a state written by [`Self::state`]; the error names the tensor at fault.
    pub fn load_state(
        &mut self,
        prefix: &str,
        tensors: &HashMap<String, Tensor>,
    ) -> Result<(), String> {
        let get = |name: String| {
            tensors
                .get(&name)
                .ok_or_else(|| format!("tensor {name} is missing"))
                .map(|t| (name, t))
        };
        for i in 0..self.parameters.len() {
            let parameter = &self.parameters[i].0;
            let (name, source) = get(format!("{prefix}.{parameter}.exp_avg"))?;
            copy_checked(&name, &mut self.exp_avg[i], source)?;
            let (name, source) = get(format!("{prefix}.{parameter}.exp_avg_sq"))?;
            copy_checked(&name, &mut self.exp_avg_sq[i], source)?;
        }
        let (name, step) = get(format!("{prefix}.step"))?;
        if step.numel() != 1 {
            return Err(format!("tensor {name} must hold one value"));
        }
        let steps = step.double_value(&[0]);
        if !(steps >= 0.0 && steps.fract() == 0.0) {
            return Err(format!("tensor {name} = {steps} is not a step count"));
        }
        self.steps = steps as u64;
        Ok(())
    }
}

/// The joint L2 norm of `grads` (0 for none).
fn norm(grads: &[Tensor]) -> f64 {
    if grads.is_empty() {
        return 0.0;
    }
    let norms: Vec<Tensor> = grads.iter().map(Tensor::norm).collect();
    Tensor::stack(&norms, 0).norm().double_value(&[])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `torch.optim.Adam`'s update written out in f64 for one parameter vector.
    fn reference_steps(theta: &mut [f64], gradients: &[Vec<f64>], lr: f64) {
        let mut m = vec![0.0; theta.len()];
        let mut v = vec![0.0; theta.len()];
        for (t, g) in gradients.iter().enumerate() {
            let step = (t + 1) as i32;
            for i in 0..theta.len() {
                m[i] = BETA1 * m[i] + (1.0 - BETA1) * g[i];
                v[i] = BETA2 * v[i] + (1.0 - BETA2) * g[i] * g[i];
                let m_hat = m[i] / (1.0 - BETA1.powi(step));
                let denominator = v[i].sqrt() / (1.0 - BETA2.powi(step)).sqrt() + EPSILON;
                theta[i] -= lr * m_hat / denominator;
            }
        }
    }

    #[test]
    fn steps_agree_with_pytorchs_adam_written_out() {
        let initial = [0.5, -1.25, 3.0, 1e-3];
        let gradients: Vec<Vec<f64>> = (0..5)
            .map(|t| {
                let t = f64::from(t);
                vec![0.3 - t, 2.0 * t + 0.1, -1e-4, (t * 0.7).sin()]
            })
            .collect();
        let lr = 1e-2;
        let parameter = Tensor::from_slice(&initial).set_requires_grad(true);
        let mut adam = Adam::new(vec![("p".into(), parameter.shallow_clone())], lr);
        for g in &gradients {
            adam.zero_grad();
            // d(Σ p·g)/dp = g.
            (&parameter * Tensor::from_slice(g))
                .sum(tch::Kind::Double)
                .backward();
            adam.step();
        }
        let mut expected = initial;
        reference_steps(&mut expected, &gradients, lr);
        let got = Vec::<f64>::try_from(&parameter.detach()).unwrap();
        for (g, e) in got.iter().zip(expected) {
            assert!((g - e).abs() < 1e-12, "{got:?} vs {expected:?}");
        }
    }

    #[test]
    fn clipping_scales_the_joint_norm_to_the_bound() {
        let a = Tensor::from_slice(&[3.0f32, 0.0]).set_requires_grad(true);
        let b = Tensor::from_slice(&[4.0f32]).set_requires_grad(true);
        let mut adam = Adam::new(
            vec![
                ("a".into(), a.shallow_clone()),
                ("b".into(), b.shallow_clone()),
            ],
            1e-3,
        );
        ((&a * &a).sum(tch::Kind::Float) * 0.5 + (&b * &b).sum(tch::Kind::Float) * 0.5).backward();
        assert!((adam.clip_grad_norm(1.0) - 5.0).abs() < 1e-6);
        assert!((adam.gradient_norm() - 1.0).abs() < 1e-5);
    }
}
