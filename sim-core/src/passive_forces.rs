//! Passive generalized forces: OpenSim's `CoordinateLimitForce` and `SpringGeneralizedForce`.

use crate::math::step_between;

/// OpenSim `CoordinateLimitForce` on one coordinate, in SI units (rad or m).
///
/// `τ = −K_up(q)·(q − q_up) + K_lo(q)·(q_lo − q) − D·(K_up(q)/K_up + K_lo(q)/K_lo)·q̇`, where
/// `K_up(q)` rises from 0 at `q_up` to `K_up` at `q_up + transition` and `K_lo(q)` falls from
/// `K_lo` at `q_lo − transition` to 0 at `q_lo`, both along Simbody's C2 step. Inside the limits
/// the force is zero. Source: `OpenSim/Simulation/Model/CoordinateLimitForce.cpp` \[OSC\]; the
/// file's degree-based units are converted when the model is read (`model-spec.md` §7).
#[derive(Debug, Clone, PartialEq)]
pub struct CoordinateLimit {
    /// Force name (e.g. `KneeLimit_r`).
    pub name: String,
    /// State index of the coordinate.
    pub coordinate: usize,
    /// Upper limit, rad or m.
    pub upper_limit: f64,
    /// Full stiffness above the upper limit, N·m/rad or N/m.
    pub upper_stiffness: f64,
    /// Lower limit, rad or m.
    pub lower_limit: f64,
    /// Full stiffness below the lower limit, N·m/rad or N/m.
    pub lower_stiffness: f64,
    /// Damping beyond the limits, N·m·s/rad or N·s/m.
    pub damping: f64,
    /// Transition width, rad or m.
    pub transition: f64,
}

impl CoordinateLimit {
    /// Generalized force at coordinate value `q` and speed `qd`, N·m or N.
    #[inline]
    pub fn force(&self, q: f64, qd: f64) -> f64 {
        let (k_up, k_lo, damping) = self.profile(q);
        -k_up * (q - self.upper_limit) + k_lo * (self.lower_limit - q) - damping * qd
    }

    /// ∂τ/∂q̇ at coordinate value `q` (≤ 0), N·m·s/rad or N·s/m.
    #[inline]
    pub fn damping_derivative(&self, q: f64) -> f64 {
        -self.profile(q).2
    }
    /// (K_up(q), K_lo(q), D·(K_up(q)/K_up + K_lo(q)/K_lo)) at coordinate value `q`.
    #[inline]
    fn profile(&self, q: f64) -> (f64, f64, f64) {
        let k_up = step_between(
            0.0,
            self.upper_stiffness,
            self.upper_limit,
            self.upper_limit + self.transition,
            q,
        );
        let k_lo = step_between(
            self.lower_stiffness,
            0.0,
            self.lower_limit - self.transition,
            self.lower_limit,
            q,
        );
        let ratio = |k: f64, full: f64| if full == 0.0 { 0.0 } else { k / full };
        (
            k_up,
            k_lo,
            self.damping * (ratio(k_up, self.upper_stiffness) + ratio(k_lo, self.lower_stiffness)),
        )
    }
}

/// OpenSim `SpringGeneralizedForce`: `τ = −stiffness·(q − rest_length) − viscosity·q̇`.
/// Source: `OpenSim/Simulation/Model/SpringGeneralizedForce.cpp` \[OSC\].
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralizedSpring {
    /// Force name.
    pub name: String,
    /// State index of the coordinate.
    pub coordinate: usize,
    /// Stiffness, N·m/rad or N/m.
    pub stiffness: f64,
    /// Rest value, rad or m.
    pub rest_length: f64,
    /// Viscosity, N·m·s/rad or N·s/m.
    pub viscosity: f64,
}

impl GeneralizedSpring {
    /// Generalized force at coordinate value `q` and speed `qd`, N·m or N.
    #[inline]
    pub fn force(&self, q: f64, qd: f64) -> f64 {
        -self.stiffness * (q - self.rest_length) - self.viscosity * qd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Human0914 `KneeLimit_r` (`model-spec.md` §7): −5° … −120°, 2 N·m/deg, 0.2 N·m·s/deg, 0.01°.
    fn knee_limit() -> CoordinateLimit {
        let per_deg = 180.0 / std::f64::consts::PI;
        CoordinateLimit {
            name: "KneeLimit_r".into(),
            coordinate: 0,
            upper_limit: (-5f64).to_radians(),
            upper_stiffness: 2.0 * per_deg,
            lower_limit: (-120f64).to_radians(),
            lower_stiffness: 2.0 * per_deg,
            damping: 0.2 * per_deg,
            transition: 0.01f64.to_radians(),
        }
    }

    #[test]
    fn zero_inside_the_limits_even_when_moving() {
        let limit = knee_limit();
        for q in [-2.0, -1.0, -0.5, -0.1] {
            assert_eq!(limit.force(q, 3.0), 0.0, "q = {q}");
        }
    }

    #[test]
    fn beyond_the_transition_it_is_a_linear_spring_damper() {
        let limit = knee_limit();
        let q = 0.0; // 5° above the upper limit
        let expected = -limit.upper_stiffness * (q - limit.upper_limit) - limit.damping * 0.5;
        assert!(
            (limit.force(q, 0.5) - expected).abs() < 1e-9,
            "{} vs {expected}",
            limit.force(q, 0.5)
        );
        let q = -2.2;
        let expected = limit.lower_stiffness * (limit.lower_limit - q) - limit.damping * -0.5;
        assert!((limit.force(q, -0.5) - expected).abs() < 1e-9);
        // 5° beyond: 2 N·m/deg · 5° = 10 N·m pushing back.
        assert!((limit.force(0.0, 0.0) + 10.0).abs() < 1e-6);
    }

    #[test]
    fn spring_follows_hookes_law() {
        let spring = GeneralizedSpring {
            name: "ankleSpring".into(),
            coordinate: 0,
            stiffness: 225.0,
            rest_length: 0.0,
            viscosity: 1.0,
        };
        assert!((spring.force(0.1, -0.2) - (-22.5 + 0.2)).abs() < 1e-12);
    }
}
