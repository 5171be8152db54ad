//! Positions, velocities and velocity-product ("bias") accelerations of segments and points.
//!
//! Everything is expressed in ground. For a joint with parent frame F and moving frame M, M's
//! origin sits at `o_M = o_F + R_F·p(q)` and M is turned by `θ(q)` relative to F. Each free
//! coordinate k of the joint therefore moves every point x of the subtree with
//! `∂x/∂q_k = R_F·∂p/∂q_k + (∂θ/∂q_k)·ẑ×(x − o_M)`: a planar *twist* (angular part, linear part,
//! pivot `o_M`) from which Jacobians, generalized forces of point forces and the mass matrix
//! follow. The bias accelerations are those obtained with q̈ = 0 (Coriolis, centripetal and the
//! curvature of coupled joint functions such as the knee splines); with them the equations of
//! motion read `M q̈ = Σ Jᵀ(m·(g − a₀)) − Σ J_ωᵀ I α₀ + Q_applied` (no gyroscopic term in 2-D).

mod muscle_path;

use nalgebra::{Isometry2, Point2, Translation2, UnitComplex, Vector2, Vector3};

use crate::model::{JointAxis, Model};

/// `ẑ × v` for an in-plane vector.
#[inline]
pub(crate) fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// Motion of one segment in ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SegmentMotion {
    /// Segment frame in ground.
    pub pose: Isometry2<f64>,
    /// Angular velocity about +z, rad/s.
    pub angular_velocity: f64,
    /// Velocity of the segment origin, m/s.
    pub velocity: Vector2<f64>,
    /// Angular acceleration with q̈ = 0, rad/s².
    pub angular_bias: f64,
    /// Acceleration of the segment origin with q̈ = 0, m/s².
    pub acceleration_bias: Vector2<f64>,
    /// Centre of mass in ground, m.
    pub mass_center: Vector2<f64>,
}

impl SegmentMotion {
    const GROUND: Self = Self {
        pose: Isometry2::from_parts(
            Translation2::new(0.0, 0.0),
            UnitComplex::new_unchecked(nalgebra::Complex { re: 1.0, im: 0.0 }),
        ),
        angular_velocity: 0.0,
        velocity: Vector2::new(0.0, 0.0),
        angular_bias: 0.0,
        acceleration_bias: Vector2::new(0.0, 0.0),
        mass_center: Vector2::new(0.0, 0.0),
    };

    #[inline]
    fn origin(&self) -> Vector2<f64> {
        self.pose.translation.vector
    }

    /// Velocity of the material point at `x` (ground), m/s.
    #[inline]
    pub fn point_velocity(&self, x: Vector2<f64>) -> Vector2<f64> {
        self.velocity + perp(x - self.origin()) * self.angular_velocity
    }

    /// Bias acceleration of the material point at `x` (ground), m/s².
    #[inline]
    pub fn point_acceleration_bias(&self, x: Vector2<f64>) -> Vector2<f64> {
        let d = x - self.origin();
        self.acceleration_bias + perp(d) * self.angular_bias - d * self.angular_velocity.powi(2)
    }
}

/// How one free coordinate moves the points below its joint (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct CoordinateTwist {
    /// ∂θ/∂q, rad per unit of q.
    pub angular: f64,
    /// R_F·∂p/∂q, m per unit of q.
    pub linear: Vector2<f64>,
    /// The joint's moving-frame origin o_M in ground, m.
    pub pivot: Vector2<f64>,
}

impl CoordinateTwist {
    /// ∂x/∂q for a point at `x` below the joint.
    #[inline]
    pub fn point_jacobian(&self, x: Vector2<f64>) -> Vector2<f64> {
        self.linear + perp(x - self.pivot) * self.angular
    }

    /// The twist as (angular rate, velocity of the point at the ground origin): the point `x`
    /// moves with `u + ω·ẑ×x`.
    #[inline]
    pub fn at_origin(&self) -> (f64, Vector2<f64>) {
        (self.angular, self.linear - perp(self.pivot) * self.angular)
    }
}

/// Kinematic state of every segment and coordinate twist at one (q, q̇).
#[derive(Debug, Clone)]
pub struct Kinematics {
    pub(crate) segments: Vec<SegmentMotion>,
    pub(crate) twists: Vec<CoordinateTwist>,
}

/// Position and velocity of a point, in ground (x, y, z), m and m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointKinematics {
    /// Position, m.
    pub position: Vector3<f64>,
    /// Velocity, m/s.
    pub velocity: Vector3<f64>,
}

impl Kinematics {
    /// Workspace sized for `model`.
    pub fn new(model: &Model) -> Self {
        Self {
            segments: vec![SegmentMotion::GROUND; model.segments.len()],
            twists: vec![CoordinateTwist::default(); model.dof()],
        }
    }

    /// Computes every segment's motion and every coordinate twist at (q, q̇).
    pub fn update(&mut self, model: &Model, q: &[f64], qd: &[f64]) {
        for (s, segment) in model.segments.iter().enumerate() {
            let parent = match segment.parent {
                Some(p) => self.segments[p],
                None => SegmentMotion::GROUND,
            };
            let frame = parent.pose * segment.parent_offset;
            let frame_rotation = frame.rotation;
            let mut theta = segment.rotation_constant;
            let (mut theta_dot, mut theta_bias) = (0.0, 0.0);
            let mut p = segment.translation_constant;
            let (mut p_dot, mut p_bias) = (Vector2::zeros(), Vector2::zeros());
            for &c in &segment.own_coordinates {
                self.twists[c] = CoordinateTwist::default();
            }
            for term in &segment.terms {
                let (qc, qdc) = (q[term.coordinate], qd[term.coordinate]);
                let f = term.function.eval(qc);
                let twist = &mut self.twists[term.coordinate];
                match term.axis {
                    JointAxis::Rotation => {
                        theta += f.value;
                        theta_dot += f.slope * qdc;
                        theta_bias += f.curvature * qdc * qdc;
                        twist.angular += f.slope;
                    }
                    JointAxis::TranslationX | JointAxis::TranslationY => {
                        let axis = if term.axis == JointAxis::TranslationX {
                            Vector2::x()
                        } else {
                            Vector2::y()
                        };
                        p += axis * f.value;
                        p_dot += axis * (f.slope * qdc);
                        p_bias += axis * (f.curvature * qdc * qdc);
                        twist.linear += frame_rotation * axis * f.slope;
                    }
                }
            }
            let moving_origin = frame.translation.vector + frame_rotation * p;
            for &c in &segment.own_coordinates {
                self.twists[c].pivot = moving_origin;
            }
            let moving_frame = Isometry2::from_parts(
                Translation2::from(moving_origin),
                frame_rotation * UnitComplex::new(theta),
            );
            let pose = moving_frame * segment.child_offset_inverse;
            let origin = pose.translation.vector;
            let relative_velocity = frame_rotation * p_dot;
            let angular_velocity = parent.angular_velocity + theta_dot;
            let moving_origin_velocity = parent.point_velocity(moving_origin) + relative_velocity;
            let to_origin = origin - moving_origin;
            let velocity = moving_origin_velocity + perp(to_origin) * angular_velocity;
            let angular_bias = parent.angular_bias + theta_bias;
            let moving_origin_bias = parent.point_acceleration_bias(moving_origin)
                + perp(relative_velocity) * (2.0 * parent.angular_velocity)
                + frame_rotation * p_bias;
            let acceleration_bias = moving_origin_bias + perp(to_origin) * angular_bias
                - to_origin * angular_velocity.powi(2);
            let mass_center = (pose * Point2::from(segment.mass_center)).coords;
            self.segments[s] = SegmentMotion {
                pose,
                angular_velocity,
                velocity,
                angular_bias,
                acceleration_bias,
                mass_center,
            };
        }
    }

    /// Motion of the segment a body belongs to (ground for bodies welded to ground).
    pub(crate) fn segment_motion_ref(&self, segment: Option<usize>) -> &SegmentMotion {
        match segment {
            Some(s) => &self.segments[s],
            None => &SegmentMotion::GROUND,
        }
    }

    /// Motion of a segment (`None`: ground).
    pub(crate) fn segment_motion(&self, segment: Option<usize>) -> SegmentMotion {
        segment
            .map(|s| self.segments[s])
            .unwrap_or(SegmentMotion::GROUND)
    }

    /// Frame of body `b` in ground.
    pub fn body_pose(&self, model: &Model, b: usize) -> Isometry2<f64> {
        let body = &model.bodies[b];
        self.segment_motion(body.segment).pose * body.pose_in_segment
    }

    /// Angular velocity of body `b` about +z, rad/s.
    pub fn body_angular_velocity(&self, model: &Model, b: usize) -> f64 {
        self.segment_motion(model.bodies[b].segment)
            .angular_velocity
    }

    /// Position and velocity in ground of the point `local` (body frame, m) of body `b`.
    pub fn body_point(&self, model: &Model, b: usize, local: Vector3<f64>) -> PointKinematics {
        let body = &model.bodies[b];
        let motion = self.segment_motion(body.segment);
        let x = (motion.pose * body.pose_in_segment * Point2::new(local.x, local.y)).coords;
        let v = motion.point_velocity(x);
        PointKinematics {
            position: Vector3::new(x.x, x.y, body.z_m + local.z),
            velocity: Vector3::new(v.x, v.y, 0.0),
        }
    }

    /// Whole-body centre of mass and its velocity in ground.
    pub fn center_of_mass(&self, model: &Model) -> PointKinematics {
        let mut position = Vector3::zeros();
        let mut velocity = Vector3::zeros();
        let mut mass = 0.0;
        for (b, body) in model.bodies.iter().enumerate() {
            let com = self.body_point(model, b, body.mass_center_m);
            position += com.position * body.mass_kg;
            velocity += com.velocity * body.mass_kg;
            mass += body.mass_kg;
        }
        if mass > 0.0 {
            position /= mass;
            velocity /= mass;
        }
        PointKinematics { position, velocity }
    }
}
