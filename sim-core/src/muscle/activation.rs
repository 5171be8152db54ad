//! Excitation → activation: OpenSim's first-order activation dynamics.
//!
//! `da/dt = (u − a)/τ(a, u)` with `τ = τ_act·(0.5 + 1.5a)` when `u > a` and
//! `τ = τ_deact/(0.5 + 1.5a)` otherwise; u and a are first clamped to [a_min, 1].
//! Source: OpenSim `MuscleFirstOrderActivationDynamicModel::calcDerivative` \[OSC\], the law the
//! study states (`../shared/design/model-spec.md` §8.2); Thelen2003Muscle uses the same model.

/// Activation dynamics of one muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActivationDynamics {
    /// Activation time constant τ_act, s.
    pub activation_time_constant_s: f64,
    /// Deactivation time constant τ_deact, s.
    pub deactivation_time_constant_s: f64,
    /// Lower bound of excitation and activation (OpenSim default 0.01).
    pub minimum_activation: f64,
}

impl ActivationDynamics {
    /// `a` clamped to [a_min, 1].
    #[inline]
    pub fn clamp(&self, a: f64) -> f64 {
        a.clamp(self.minimum_activation, 1.0)
    }

    /// da/dt for activation `a` under excitation `u`, 1/s.
    #[inline]
    pub fn rate(&self, a: f64, u: f64) -> f64 {
        let (a, u) = (self.clamp(a), self.clamp(u));
        let tau = if u > a {
            self.activation_time_constant_s * (0.5 + 1.5 * a)
        } else {
            self.deactivation_time_constant_s / (0.5 + 1.5 * a)
        };
        (u - a) / tau
    }

    /// ∂(da/dt)/∂a (≤ 0), for linearly implicit integration, 1/s.
    #[inline]
    pub fn rate_slope(&self, a: f64, u: f64) -> f64 {
        let (a, u) = (self.clamp(a), self.clamp(u));
        if u > a {
            let tau = self.activation_time_constant_s * (0.5 + 1.5 * a);
            -1.0 / tau - (u - a) * 1.5 * self.activation_time_constant_s / (tau * tau)
        } else {
            let scale = 1.0 / self.deactivation_time_constant_s;
            scale * (-(0.5 + 1.5 * a) + 1.5 * (u - a))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Human0914's muscles: 10 ms / 40 ms (`model-spec.md` §8.1).
    const HUMAN0914: ActivationDynamics = ActivationDynamics {
        activation_time_constant_s: 0.01,
        deactivation_time_constant_s: 0.04,
        minimum_activation: 0.01,
    };

    #[test]
    fn rises_fast_and_falls_slowly() {
        // a = 0.2, u = 1: τ = 0.01·(0.5 + 0.3) = 8 ms → 100 /s.
        assert!((HUMAN0914.rate(0.2, 1.0) - 0.8 / 0.008).abs() < 1e-9);
        // a = 0.2, u = 0 (clamped to 0.01): τ = 0.04/0.8 = 50 ms → −0.19/0.05 = −3.8 /s.
        assert!((HUMAN0914.rate(0.2, 0.0) + 0.19 / 0.05).abs() < 1e-9);
        assert_eq!(HUMAN0914.rate(0.5, 0.5), 0.0);
    }

    #[test]
    fn slope_matches_finite_differences() {
        for (a, u) in [(0.1, 0.9), (0.7, 0.2), (0.3, 0.31), (0.5, 0.05)] {
            let h = 1e-7;
            let fd = (HUMAN0914.rate(a + h, u) - HUMAN0914.rate(a - h, u)) / (2.0 * h);
            assert!(
                (HUMAN0914.rate_slope(a, u) - fd).abs() < 1e-4 * fd.abs().max(1.0),
                "a {a} u {u}: {} vs {fd}",
                HUMAN0914.rate_slope(a, u)
            );
        }
    }
}
