//! The ball of the kick: a point mass with a radius, its Hunt–Crossley contacts against the
//! ground and against the foot's contact spheres, and its predicted free flight.
//!
//! Contact uses the law of [`crate::contact`] (Simbody's `HuntCrossleyForce`, as OpenSim
//! computes it) for both pairs:
//! - ball–ground: a sphere of radius r_b against the ground half-space, exactly as a foot sphere;
//! - ball–foot sphere: two spheres. As Simbody does for a sphere–sphere contact, the Hertz force
//!   uses the effective radius R = r₁r₂/(r₁+r₂); the depth is d = r₁ + r₂ − |c_b − c_s|, the
//!   normal n runs along the centre line from the foot sphere (surface 1) to the ball (surface
//!   2), the force acts at the middle of the overlap on that line (shifted by d·(½ − s) as for
//!   the plane), and the approach and slip speeds are those of the ball relative to the foot's
//!   material point there (v_b − v_s − ω·ẑ×(p − c_s)).
//!
//! The ball does not spin (a particle: no rolling, no Magnus force), and flies without air drag
//! (decision): over the 11 m of a penalty, drag ½ρC_dπr²v² (ρ 1.2 kg/m³, C_d ≈ 0.25) would slow
//! a 25 m/s shot by some 3 m/s and lower its path; modelling it would call for the spin and its
//! lift as well. The predicted path is the vacuum parabola.

use nalgebra::Vector2;
use serde::Deserialize;

use crate::contact::{PairMaterial, SurfaceMaterial};

/// Hunt–Crossley parameters of one ball contact (OpenSim `ContactParameters` of a
/// `HuntCrossleyForce` whose geometry is the ball and the other surface, so both surfaces carry
/// them; SI units).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BallContact {
    /// OpenSim's stiffness property E, N/m² (used as E^(2/3)).
    pub stiffness: f64,
    /// Hunt–Crossley dissipation c, s/m.
    pub dissipation_s_per_m: f64,
    /// Static friction coefficient.
    pub static_friction: f64,
    /// Dynamic friction coefficient.
    pub dynamic_friction: f64,
    /// Viscous friction coefficient, s/m.
    pub viscous_friction_s_per_m: f64,
    /// Slip speed below which friction is scaled down, m/s.
    pub transition_velocity_m_per_s: f64,
}

impl BallContact {
    /// The combined material of the pair (both surfaces with these parameters, as one OpenSim
    /// `ContactParameters` entry gives them).
    pub fn material(&self) -> PairMaterial {
        let surface = SurfaceMaterial {
            stiffness: self.stiffness,
            dissipation_s_per_m: self.dissipation_s_per_m,
            static_friction: self.static_friction,
            dynamic_friction: self.dynamic_friction,
            viscous_friction_s_per_m: self.viscous_friction_s_per_m,
        };
        PairMaterial::combine(&surface, &surface, self.transition_velocity_m_per_s)
    }
}

/// Position and velocity of the ball centre in ground (x forward, y up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallState {
    /// Centre, m.
    pub position_m: Vector2<f64>,
    /// Velocity, m/s.
    pub velocity_m_per_s: Vector2<f64>,
}

/// One ball–sphere contact at an instant (ground axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereContact {
    /// Overlap d = r_b + r_s − distance of the centres, m (> 0).
    pub depth_m: f64,
    /// Point of application, m.
    pub point_m: Vector2<f64>,
    /// Force on the ball, N; the sphere's body receives its opposite at the same point.
    pub force_on_ball_n: Vector2<f64>,
    /// Its normal part, N.
    pub normal_force_n: f64,
}

/// A sphere of a body as the ball sees it: centre, its velocity, the body's angular velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingSphere {
    /// Centre in ground, m.
    pub center_m: Vector2<f64>,
    /// Velocity of the centre, m/s.
    pub velocity_m_per_s: Vector2<f64>,
    /// Angular velocity of its body about +z, rad/s.
    pub angular_velocity_rad_per_s: f64,
    /// Radius, m.
    pub radius_m: f64,
}

/// The contact of the ball (radius `ball_radius_m`) with `sphere`, or `None` when they do not
/// overlap or separate so fast that the Hunt–Crossley force would pull (f < 0, see
/// [`PairMaterial::sphere_force`]).
pub fn sphere_contact(
    material: &PairMaterial,
    ball: &BallState,
    ball_radius_m: f64,
    sphere: &MovingSphere,
) -> Option<SphereContact> {
    let delta = ball.position_m - sphere.center_m;
    let distance = delta.norm();
    let depth = ball_radius_m + sphere.radius_m - distance;
    if depth <= 0.0 || distance <= 0.0 {
        return None;
    }
    let normal = delta / distance;
    let radius = ball_radius_m * sphere.radius_m / (ball_radius_m + sphere.radius_m);
    let shift = depth * (0.5 - material.stiffness_share);
    let point = sphere.center_m + normal * (sphere.radius_m - 0.5 * depth + shift);
    let arm = point - sphere.center_m;
    let sphere_point_velocity =
        sphere.velocity_m_per_s + Vector2::new(-arm.y, arm.x) * sphere.angular_velocity_rad_per_s;
    let relative = ball.velocity_m_per_s - sphere_point_velocity;
    let (force, normal_force) = material.sphere_force(radius, depth, normal, relative)?;
    Some(SphereContact {
        depth_m: depth,
        point_m: point,
        force_on_ball_n: force,
        normal_force_n: normal_force,
    })
}

/// Force on the ball (N) from a half-space through `plane_point_m` with outward unit normal
/// `plane_normal` (zero when apart or separating fast).
pub fn plane_force(
    material: &PairMaterial,
    ball: &BallState,
    ball_radius_m: f64,
    plane_point_m: Vector2<f64>,
    plane_normal: Vector2<f64>,
) -> Vector2<f64> {
    let height = (ball.position_m - plane_point_m).dot(&plane_normal);
    let depth = ball_radius_m - height;
    if depth <= 0.0 {
        return Vector2::zeros();
    }
    material
        .sphere_force(ball_radius_m, depth, plane_normal, ball.velocity_m_per_s)
        .map_or(Vector2::zeros(), |(force, _)| force)
}

/// The ball's free flight from a release state, p(t) = p₀ + v₀t + ½gt², up to `end_time_s`:
/// the first time its centre reaches the goal plane x = x_goal or comes down to the ground
/// height y_ground (its radius above the ground), whichever is first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallisticPath {
    /// Release state.
    pub start: BallState,
    /// Gravitational acceleration g, m/s².
    pub gravity_m_per_s2: Vector2<f64>,
    /// Time of flight considered, s (≥ 0).
    pub end_time_s: f64,
    /// Whether the path ends on the goal plane (rather than on the ground first).
    pub reaches_goal_plane: bool,
}

impl BallisticPath {
    /// The path from `start` under `gravity_m_per_s2` (pointing down, y < 0), ending on the goal
    /// plane x = `goal_x_m` or where the centre comes down to `ground_y_m`.
    pub fn new(
        start: BallState,
        gravity_m_per_s2: Vector2<f64>,
        goal_x_m: f64,
        ground_y_m: f64,
    ) -> Self {
        let (p, v) = (start.position_m, start.velocity_m_per_s);
        let to_goal = if v.x > 0.0 && p.x <= goal_x_m {
            (goal_x_m - p.x) / v.x
        } else {
            f64::INFINITY
        };
        // y(t) = y₀ + v_y t − ½γt² with γ = −g_y > 0: its later root at the ground height; a
        // centre that never rises to it (resting in contact) lands at once.
        let gamma = -gravity_m_per_s2.y;
        let rise = p.y - ground_y_m;
        let discriminant = v.y * v.y + 2.0 * gamma * rise;
        let to_ground = if gamma > 0.0 && discriminant >= 0.0 {
            ((v.y + discriminant.sqrt()) / gamma).max(0.0)
        } else if gamma > 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        let end = to_goal.min(to_ground);
        Self {
            start,
            gravity_m_per_s2,
            end_time_s: if end.is_finite() { end } else { 0.0 },
            reaches_goal_plane: to_goal.is_finite() && to_goal <= to_ground,
        }
    }

    /// Centre at time `t_s` after release, m.
    pub fn at(&self, t_s: f64) -> Vector2<f64> {
        self.start.position_m
            + self.start.velocity_m_per_s * t_s
            + self.gravity_m_per_s2 * (0.5 * t_s * t_s)
    }

    /// Where the path ends (on the goal plane or the ground), m.
    pub fn end(&self) -> Vector2<f64> {
        self.at(self.end_time_s)
    }

    /// The shortest distance (m) between `target_m` and the path, and the time (s) it occurs.
    ///
    /// With a = p₀ − target, d²(t) = |a + v₀t + ½gt²|² has the stationary points of
    /// (a + v₀t + ½gt²)·(v₀ + gt) = 0, the cubic
    /// ½|g|²t³ + 3/2 (v₀·g)t² + (a·g + |v₀|²)t + a·v₀ = 0; the minimum over [0, T] is at one of
    /// its real roots inside the interval or at an end.
    pub fn closest_approach(&self, target_m: Vector2<f64>) -> (f64, f64) {
        let a = self.start.position_m - target_m;
        let v = self.start.velocity_m_per_s;
        let g = self.gravity_m_per_s2;
        let coefficients = [
            0.5 * g.norm_squared(),
            1.5 * v.dot(&g),
            a.dot(&g) + v.norm_squared(),
            a.dot(&v),
        ];
        let distance = |t: f64| (self.at(t) - target_m).norm();
        let mut best = (distance(0.0), 0.0);
        let mut consider = |t: f64| {
            if (0.0..=self.end_time_s).contains(&t) {
                let d = distance(t);
                if d < best.0 {
                    best = (d, t);
                }
            }
        };
        consider(self.end_time_s);
        for t in real_roots(coefficients).into_iter().flatten() {
            consider(t);
        }
        best
    }
}

/// Real roots of c₀t³ + c₁t² + c₂t + c₃ (any degree down to 1 when leading coefficients are 0),
/// each polished by Newton steps.
fn real_roots([c3, c2, c1, c0]: [f64; 4]) -> [Option<f64>; 3] {
    let polynomial = |t: f64| ((c3 * t + c2) * t + c1) * t + c0;
    let slope = |t: f64| (3.0 * c3 * t + 2.0 * c2) * t + c1;
    let polish = |mut t: f64| {
        for _ in 0..3 {
            let s = slope(t);
            if s == 0.0 {
                break;
            }
            let next = t - polynomial(t) / s;
            if !next.is_finite() {
                break;
            }
            t = next;
        }
        Some(t)
    };
    if c3 == 0.0 {
        // Quadratic or linear.
        if c2 == 0.0 {
            return [(c1 != 0.0).then(|| -c0 / c1), None, None];
        }
        let discriminant = c1 * c1 - 4.0 * c2 * c0;
        if discriminant < 0.0 {
            return [None, None, None];
        }
        let root = discriminant.sqrt();
        return [
            polish((-c1 + root) / (2.0 * c2)),
            polish((-c1 - root) / (2.0 * c2)),
            None,
        ];
    }
    // Depressed cubic s³ + ps + q = 0 with t = s − b/3 (Cardano; three real roots by the
    // trigonometric form).
    let (b, c, d) = (c2 / c3, c1 / c3, c0 / c3);
    let p = c - b * b / 3.0;
    let q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d;
    let shift = -b / 3.0;
    let discriminant = (q / 2.0).powi(2) + (p / 3.0).powi(3);
    if discriminant > 0.0 || p == 0.0 {
        let root = discriminant.max(0.0).sqrt();
        let s = (-q / 2.0 + root).cbrt() + (-q / 2.0 - root).cbrt();
        [polish(s + shift), None, None]
    } else {
        let radius = 2.0 * (-p / 3.0).sqrt();
        let angle = ((3.0 * q / (p * radius)).clamp(-1.0, 1.0)).acos() / 3.0;
        let third = 2.0 * std::f64::consts::PI / 3.0;
        [0.0, 1.0, 2.0].map(|k| polish(radius * (angle - k * third).cos() + shift))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_roots_are_found() {
        // (t − 1)(t − 2)(t + 3) = t³ − 7t + 6.
        let mut roots: Vec<f64> = real_roots([1.0, 0.0, -7.0, 6.0])
            .into_iter()
            .flatten()
            .collect();
        roots.sort_by(f64::total_cmp);
        for (r, e) in roots.iter().zip([-3.0, 1.0, 2.0]) {
            assert!((r - e).abs() < 1e-12, "{roots:?}");
        }
        // t³ + t + 2 = (t + 1)(t² − t + 2): one real root.
        let single: Vec<f64> = real_roots([1.0, 0.0, 1.0, 2.0])
            .into_iter()
            .flatten()
            .collect();
        assert_eq!(single.len(), 1);
        assert!((single[0] + 1.0).abs() < 1e-12, "{single:?}");
        // Linear: 2t − 1.
        assert_eq!(real_roots([0.0, 0.0, 2.0, -1.0])[0], Some(0.5));
    }
}
