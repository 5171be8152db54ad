//! Foot–ground contact: spheres against half-spaces with OpenSim's `HuntCrossleyForce`.
//!
//! The law is Simbody's (`Simbody/src/HuntCrossleyForce.cpp` \[SB\]; `model-spec.md` §6):
//! 1. each surface's stiffness property E is stored as k = E^(2/3);
//! 2. for a pair, s = k₂/(k₁+k₂), k = k₁·s, c = c₁·s + c₂·(1−s);
//! 3. penetration d = R − height of the sphere centre above the plane (no force for d ≤ 0);
//! 4. Hertz force f_H = (4/3)·k·d·√(R·k·d);
//! 5. f = f_H·(1 + 1.5·c·ḋ) with ḋ the approach speed; the normal force is max(f, 0);
//! 6. friction f·[min(v/v_t, 1)·(μ_d + 2(μ_s − μ_d)/(1 + (v/v_t)²)) + μ_v·v] against the slip
//!    velocity v, each μ the harmonic mean 2μ₁μ₂/(μ₁+μ₂) of the two surfaces;
//! 7. both act at the middle of the overlap (shifted by d·(½ − s) for unequal stiffness), directly
//!    below the sphere centre.
//!
//! Surface 1 is the half-space, surface 2 the sphere.
//!
//! **OpenSim 4.6's order effect, reproduced on purpose.** When a contact of a
//! `HuntCrossleyForce` separates faster than its elastic force can hold (f < 0, approach speed
//! below −1/(1.5·c)), OpenSim 4.6 applies no force for it *and none for the contacts of the same
//! `HuntCrossleyForce` that follow it* in the order its geometry is listed, while the ones
//! before it keep theirs. Measured with `opensim==4.6` on Human0914 (contact set
//! `platform r_heel r_toe`): with the heel lifting off at 0.75 m/s and the toe pressing at
//! 3.4 m/s both report 0 N; with the toe lifting off and the heel pressing the heel reports
//! 700 N. gait-rl follows OpenSim so that simulations agree; [`PairMaterial::sphere_force`]
//! returns `None` for such a contact and the dynamics skip the rest of its force.

use nalgebra::Vector2;

/// Combined Hunt–Crossley material of a sphere–half-space pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairMaterial {
    /// Effective stiffness k (already E^(2/3)-scaled and combined).
    pub stiffness: f64,
    /// Effective dissipation c, s/m.
    pub dissipation_s_per_m: f64,
    /// Static friction coefficient μ_s.
    pub static_friction: f64,
    /// Dynamic friction coefficient μ_d.
    pub dynamic_friction: f64,
    /// Viscous friction coefficient μ_v, s/m.
    pub viscous_friction_s_per_m: f64,
    /// Transition velocity v_t, m/s.
    pub transition_velocity_m_per_s: f64,
    /// s = k₂/(k₁+k₂): where in the overlap the force acts (½ for equal stiffness).
    pub stiffness_share: f64,
}

/// Hunt–Crossley parameters of one surface, as in the model file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceMaterial {
    /// OpenSim stiffness property E (the law uses E^(2/3)).
    pub stiffness: f64,
    /// Dissipation, s/m.
    pub dissipation_s_per_m: f64,
    /// Static friction coefficient.
    pub static_friction: f64,
    /// Dynamic friction coefficient.
    pub dynamic_friction: f64,
    /// Viscous friction coefficient, s/m.
    pub viscous_friction_s_per_m: f64,
}

impl PairMaterial {
    /// Combines the half-space (`plane`) and sphere surfaces as Simbody does.
    pub fn combine(
        plane: &SurfaceMaterial,
        sphere: &SurfaceMaterial,
        transition_velocity_m_per_s: f64,
    ) -> Self {
        let k1 = plane.stiffness.powf(2.0 / 3.0);
        let k2 = sphere.stiffness.powf(2.0 / 3.0);
        let share = k2 / (k1 + k2);
        let harmonic = |a: f64, b: f64| {
            if a == 0.0 && b == 0.0 {
                0.0
            } else {
                2.0 * a * b / (a + b)
            }
        };
        Self {
            stiffness: k1 * share,
            dissipation_s_per_m: plane.dissipation_s_per_m * share
                + sphere.dissipation_s_per_m * (1.0 - share),
            static_friction: harmonic(plane.static_friction, sphere.static_friction),
            dynamic_friction: harmonic(plane.dynamic_friction, sphere.dynamic_friction),
            viscous_friction_s_per_m: harmonic(
                plane.viscous_friction_s_per_m,
                sphere.viscous_friction_s_per_m,
            ),
            transition_velocity_m_per_s,
            stiffness_share: share,
        }
    }

    /// Force on the sphere (ground axes, N) for penetration `depth` (m, > 0) of a sphere of
    /// `radius` (m) into a plane with outward unit `normal`, when the sphere's material point at
    /// the contact moves with `point_velocity` (m/s). Returns (total force, normal part), or
    /// `None` when the contact separates so fast that f < 0 (see the module docs).
    #[inline]
    pub fn sphere_force(
        &self,
        radius: f64,
        depth: f64,
        normal: Vector2<f64>,
        point_velocity: Vector2<f64>,
    ) -> Option<(Vector2<f64>, f64)> {
        // Relative velocity of surface 1 (ground, at rest) with respect to surface 2 (sphere).
        let relative = -point_velocity;
        let approach_speed = relative.dot(&normal);
        let tangential = relative - normal * approach_speed;
        let k = self.stiffness;
        let hertz = (4.0 / 3.0) * k * depth * (radius * k * depth).sqrt();
        let f = hertz * (1.0 + 1.5 * self.dissipation_s_per_m * approach_speed);
        if f < 0.0 {
            return None;
        }
        let mut force = normal * f;
        let slip = tangential.norm();
        if slip != 0.0 {
            let ratio = slip / self.transition_velocity_m_per_s;
            let (us, ud) = (self.static_friction, self.dynamic_friction);
            let friction = f
                * (ratio.min(1.0) * (ud + 2.0 * (us - ud) / (1.0 + ratio * ratio))
                    + self.viscous_friction_s_per_m * slip);
            force += tangential * (friction / slip);
        }
        Some((force, f))
    }
}

impl PairMaterial {
    /// Velocity derivatives of [`PairMaterial::sphere_force`], for linearly implicit integration:
    /// (∂F_n/∂v_n, ∂F_t/∂v_t) ≤ 0, N·s/m, with v the sphere point's velocity along the outward
    /// normal and along the slip. The Stribeck region's small positive slope and the coupling of
    /// friction to the normal speed are left out, which keeps the matrix symmetric negative
    /// semidefinite (a W-method keeps its order with an approximate Jacobian).
    #[inline]
    pub fn damping(
        &self,
        radius: f64,
        depth: f64,
        normal: Vector2<f64>,
        point_velocity: Vector2<f64>,
    ) -> (f64, f64) {
        let k = self.stiffness;
        let hertz = (4.0 / 3.0) * k * depth * (radius * k * depth).sqrt();
        let approach_speed = -point_velocity.dot(&normal);
        let f = hertz * (1.0 + 1.5 * self.dissipation_s_per_m * approach_speed);
        if f < 0.0 {
            return (0.0, 0.0);
        }
        let normal_coefficient = -1.5 * self.dissipation_s_per_m * hertz;
        let slip = (point_velocity - normal * point_velocity.dot(&normal)).norm();
        let vt = self.transition_velocity_m_per_s;
        let r = slip / vt;
        let delta = self.static_friction - self.dynamic_friction;
        let slope = if r < 1.0 {
            (self.dynamic_friction + 2.0 * delta / (1.0 + r * r)
                - 4.0 * delta * r * r / (1.0 + r * r).powi(2))
                / vt
        } else {
            -4.0 * delta * r / (vt * (1.0 + r * r).powi(2))
        } + self.viscous_friction_s_per_m;
        (normal_coefficient, -f * slope.max(0.0))
    }
}

/// A sphere on a moving body against a half-space fixed to ground.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactPair {
    /// Name of the `HuntCrossleyForce` it belongs to (e.g. `foot_r`).
    pub force_name: String,
    /// Index of that force among the model's Hunt–Crossley forces (pairs of one force are
    /// contiguous and in OpenSim's processing order).
    pub(crate) force_index: usize,
    /// Sphere geometry name (e.g. `r_heel`).
    pub sphere_name: String,
    /// Half-space geometry name (e.g. `platform`).
    pub plane_name: String,
    /// Index of the sphere's body in [`crate::Model::bodies`].
    pub body: usize,
    /// Segment the sphere moves with.
    pub(crate) segment: usize,
    /// Sphere centre in the segment frame, m.
    pub(crate) center_in_segment: Vector2<f64>,
    /// Sphere radius, m.
    pub radius_m: f64,
    /// A point of the plane surface in ground, m.
    pub plane_point: Vector2<f64>,
    /// Outward unit normal of the plane in ground.
    pub plane_normal: Vector2<f64>,
    /// Combined material.
    pub material: PairMaterial,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Human0914's surfaces: 2e6, 1 s/m, μ 0.9 / 0.8 / 0.6 s/m (`model-spec.md` §6).
    fn human0914() -> PairMaterial {
        let surface = SurfaceMaterial {
            stiffness: 2.0e6,
            dissipation_s_per_m: 1.0,
            static_friction: 0.9,
            dynamic_friction: 0.8,
            viscous_friction_s_per_m: 0.6,
        };
        PairMaterial::combine(&surface, &surface, 0.1)
    }

    /// Check values computed with OpenSim 4.6 on Human0914 (`model-spec.md` §6). The spec
    /// prints d = 5.901 mm (±0.5 µm, i.e. ±0.011 N through f ∝ d^1.5) and forces to 0.01 N.
    #[test]
    fn matches_opensim_check_values() {
        const PRINTED_DIGITS_N: f64 = 0.02;
        let m = human0914();
        assert!((m.stiffness - 7937.005).abs() < 1e-3, "k = {}", m.stiffness);
        let up = Vector2::new(0.0, 1.0);
        let (rest, _) = m
            .sphere_force(0.04, 0.005901, up, Vector2::zeros())
            .unwrap();
        assert!((rest.y - 85.47).abs() < PRINTED_DIGITS_N, "at rest {rest}");
        let (pressing, _) = m
            .sphere_force(0.04, 0.005901, up, Vector2::new(0.0, -0.1))
            .unwrap();
        assert!(
            (pressing.y - 98.30).abs() < PRINTED_DIGITS_N,
            "moving down {pressing}"
        );
        let (slipping, _) = m
            .sphere_force(0.04, 0.005901, up, Vector2::new(0.5, 0.0))
            .unwrap();
        assert!(
            (slipping.x + 94.68).abs() < PRINTED_DIGITS_N,
            "slipping {slipping}"
        );
    }

    #[test]
    fn friction_opposes_slip_and_is_zero_without_slip() {
        let m = human0914();
        let up = Vector2::new(0.0, 1.0);
        for v in [-1.0, -0.05, 0.05, 1.0] {
            let (f, _) = m
                .sphere_force(0.04, 0.01, up, Vector2::new(v, 0.0))
                .unwrap();
            assert!(f.x * v < 0.0, "v = {v}, f = {f}");
        }
        let (f, _) = m.sphere_force(0.04, 0.01, up, Vector2::zeros()).unwrap();
        assert_eq!(f.x, 0.0);
    }

    #[test]
    fn damping_matches_finite_differences_of_the_force() {
        let m = human0914();
        let up = Vector2::new(0.0, 1.0);
        for (vx, vy) in [(0.03, -0.2), (-0.05, 0.1), (0.4, -0.1), (-1.0, 0.2)] {
            let v = Vector2::new(vx, vy);
            let (cn, ct) = m.damping(0.04, 0.01, up, v);
            let h = 1e-7;
            let fy = |dv: Vector2<f64>| m.sphere_force(0.04, 0.01, up, v + dv).unwrap().0;
            let dn = (fy(Vector2::new(0.0, h)).y - fy(Vector2::new(0.0, -h)).y) / (2.0 * h);
            let dt = (fy(Vector2::new(h, 0.0)).x - fy(Vector2::new(-h, 0.0)).x) / (2.0 * h);
            assert!(
                (cn - dn).abs() < 1e-4 * dn.abs().max(1.0),
                "normal {cn} vs {dn} at {v}"
            );
            assert!(
                (ct - dt.min(0.0)).abs() < 1e-4 * dt.abs().max(1.0),
                "tangential {ct} vs {dt} at {v}"
            );
        }
    }

    #[test]
    fn fast_separation_gives_no_force() {
        // f = f_H·(1 + 1.5·c·ḋ) < 0 for ḋ < −1/(1.5·c) = −0.667 m/s.
        let m = human0914();
        let up = Vector2::new(0.0, 1.0);
        assert!(
            m.sphere_force(0.04, 0.01, up, Vector2::new(0.3, 0.6))
                .is_some()
        );
        assert!(
            m.sphere_force(0.04, 0.01, up, Vector2::new(0.3, 0.7))
                .is_none()
        );
    }
}
