//! Muscle paths: length, lengthening speed, moment arms and the generalized forces of tension.
//!
//! A path is a polyline through points fixed in bodies (OpenSim `PathPoint`), points active
//! only while a coordinate lies in a range (`ConditionalPathPoint`) and points whose location is
//! a function of a coordinate (`MovingPathPoint`, the patellar insertion of the vasti). Its length
//! is the sum of the 3-D distances between consecutive active points, as in OpenSim's
//! `GeometryPath` (z is constant for every point of a planar model, `model-spec.md` §2).
//!
//! With eᵢ the unit vector from point i to point i+1 and nᵢ = eᵢ₋₁ − eᵢ (e₋₁ = e_last = 0), the
//! path length changes as `∂L/∂q = Σᵢ nᵢ·∂Pᵢ/∂q`. A tension F therefore acts on point i with the
//! force −F·nᵢ, whose generalized force is `−F·∂L/∂q = F·r` with the moment arms
//! `r = −∂L/∂q` (OpenSim's sign: positive tension on a muscle with r > 0 makes a positive
//! generalized torque).

use nalgebra::{Point2, UnitComplex, Vector2, Vector3};

use super::PathMotion;
use crate::kinematics::Kinematics;
use crate::math::CoordinateFunction;
use crate::model::Model;

/// When a path point takes part in the path.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Condition {
    /// Always.
    Always,
    /// While the free coordinate with this state index lies in `range` (inclusive), rad or m.
    InRange { coordinate: usize, range: [f64; 2] },
}

/// One coordinate-dependent component (x, y or z) of a moving point's location.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MovingComponent {
    /// 0, 1 or 2 for x, y, z in the body frame.
    pub axis: usize,
    /// State index of the argument coordinate.
    pub coordinate: usize,
    /// The location component as a function of that coordinate, m.
    pub function: CoordinateFunction,
}

/// A point of a muscle path.
#[derive(Debug, Clone, PartialEq)]
pub struct PathPoint {
    /// OpenSim point name.
    pub name: String,
    /// Body index in [`Model::bodies`].
    pub(crate) body: usize,
    /// Location in the body frame (the non-moving components), m.
    pub(crate) location: Vector3<f64>,
    /// Coordinate-dependent components.
    pub(crate) moving: Vec<MovingComponent>,
    /// When it is active.
    pub(crate) condition: Condition,
    /// The segment the body moves with (`None`: ground).
    pub(crate) segment: Option<usize>,
    /// Orientation of the body frame in the segment frame.
    pub(crate) body_rotation: UnitComplex<f64>,
    /// Location in the segment frame, m (without moving components; those are added at each
    /// evaluation).
    pub(crate) in_segment: Vector2<f64>,
    /// z of the point in ground, m (without a moving z component).
    pub(crate) z_m: f64,
}

impl PathPoint {
    /// A point at `location` (body frame, m) of body `body` of `bodies`, with the
    /// coordinate-dependent components `moving` (which replace those of `location`).
    pub(crate) fn new(
        name: String,
        body: usize,
        bodies: &[crate::model::Body],
        location: Vector3<f64>,
        moving: Vec<MovingComponent>,
        condition: Condition,
    ) -> Self {
        let b = &bodies[body];
        let in_segment = (b.pose_in_segment * Point2::new(location.x, location.y)).coords;
        Self {
            name,
            body,
            location,
            moving,
            condition,
            segment: b.segment,
            body_rotation: b.pose_in_segment.rotation,
            in_segment,
            z_m: b.z_m + location.z,
        }
    }
}

/// A muscle path.
#[derive(Debug, Clone, PartialEq)]
pub struct MusclePath {
    /// Points from origin to insertion.
    pub points: Vec<PathPoint>,
}

/// A force of a muscle's tension on the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PathForce {
    /// A force (ground axes, N) at a ground point of a segment.
    Point {
        /// Segment index.
        segment: usize,
        /// Point of application in ground, m.
        point: Vector2<f64>,
        /// Force, N.
        force: Vector2<f64>,
    },
    /// A generalized force on a coordinate, N·m or N.
    Coordinate {
        /// State index.
        coordinate: usize,
        /// Generalized force.
        force: f64,
    },
}

/// An active point at the last evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct ActivePoint {
    segment: Option<usize>,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    /// nᵢ = eᵢ₋₁ − eᵢ.
    direction: Vector3<f64>,
}

/// ∂Pᵢ/∂q_c in ground of a coordinate-dependent location component of an active point.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MovingDerivative {
    /// Index in the active points.
    point: usize,
    /// State index of q_c.
    coordinate: usize,
    derivative: Vector3<f64>,
}

/// Workspace of one path: its active points at the last evaluation.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathScratch {
    active: Vec<ActivePoint>,
    moving: Vec<MovingDerivative>,
}

impl PathScratch {
    /// A workspace for `path`.
    pub fn new(path: &MusclePath) -> Self {
        Self {
            active: Vec::with_capacity(path.points.len()),
            moving: Vec::with_capacity(path.points.iter().map(|p| p.moving.len()).sum()),
        }
    }

    /// Ground positions of the active points at the last evaluation, m.
    pub fn active_points(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        self.active.iter().map(|p| p.position)
    }
}

impl MusclePath {
    /// Path length and lengthening speed at the kinematics `kinematics` (already updated to q,
    /// q̇); fills `scratch` for the forces of the tension and [`Self::moment_arms`].
    pub fn evaluate(
        &self,
        kinematics: &Kinematics,
        q: &[f64],
        qd: &[f64],
        scratch: &mut PathScratch,
    ) -> PathMotion {
        scratch.active.clear();
        scratch.moving.clear();
        for point in &self.points {
            let active = match point.condition {
                Condition::Always => true,
                Condition::InRange { coordinate, range } => {
                    (range[0]..=range[1]).contains(&q[coordinate])
                }
            };
            if !active {
                continue;
            }
            let motion = kinematics.segment_motion_ref(point.segment);
            let index = scratch.active.len();
            let mut in_segment = point.in_segment;
            let mut z = point.z_m;
            let mut moving_velocity = Vector3::zeros();
            for component in &point.moving {
                let f = component.function.eval(q[component.coordinate]);
                // The function replaces the location's component: shift by the difference.
                let mut shift = Vector3::zeros();
                shift[component.axis] = f.value - point.location[component.axis];
                let mut in_body = Vector3::zeros();
                in_body[component.axis] = f.slope;
                in_segment += point.body_rotation * shift.xy();
                z += shift.z;
                let planar = motion.pose.rotation * (point.body_rotation * in_body.xy());
                let derivative = Vector3::new(planar.x, planar.y, in_body.z);
                moving_velocity += derivative * qd[component.coordinate];
                scratch.moving.push(MovingDerivative {
                    point: index,
                    coordinate: component.coordinate,
                    derivative,
                });
            }
            let planar = motion.pose * Point2::from(in_segment);
            let velocity = motion.point_velocity(planar.coords);
            scratch.active.push(ActivePoint {
                segment: point.segment,
                position: Vector3::new(planar.x, planar.y, z),
                velocity: Vector3::new(velocity.x, velocity.y, 0.0) + moving_velocity,
                direction: Vector3::zeros(),
            });
        }
        let mut length = 0.0;
        let mut speed = 0.0;
        let mut previous = Vector3::zeros();
        let count = scratch.active.len();
        for i in 0..count {
            let next = if i + 1 < count {
                let delta = scratch.active[i + 1].position - scratch.active[i].position;
                let distance = delta.norm();
                length += distance;
                let unit = if distance > 0.0 {
                    delta / distance
                } else {
                    Vector3::zeros()
                };
                speed += unit.dot(&(scratch.active[i + 1].velocity - scratch.active[i].velocity));
                unit
            } else {
                Vector3::zeros()
            };
            scratch.active[i].direction = previous - next;
            previous = next;
        }
        PathMotion {
            length_m: length,
            lengthening_speed_m_per_s: speed,
        }
    }

    /// Calls `apply` with every force of tension `tension_n` (N) on the path: the in-plane force
    /// on each active point fixed to a moving segment, and the generalized force through the
    /// coordinate-dependent locations of moving points.
    pub(crate) fn for_each_force(
        &self,
        scratch: &PathScratch,
        tension_n: f64,
        mut apply: impl FnMut(PathForce),
    ) {
        for point in &scratch.active {
            if let Some(segment) = point.segment {
                apply(PathForce::Point {
                    segment,
                    point: point.position.xy(),
                    force: point.direction.xy() * -tension_n,
                });
            }
        }
        for moving in &scratch.moving {
            let direction = scratch.active[moving.point].direction;
            apply(PathForce::Coordinate {
                coordinate: moving.coordinate,
                force: -tension_n * direction.dot(&moving.derivative),
            });
        }
    }

    /// Moment arms r = −∂L/∂q for every free coordinate (written into `out`, m or
    /// dimensionless for translations), from the last [`Self::evaluate`].
    pub fn moment_arms(
        &self,
        model: &Model,
        kinematics: &Kinematics,
        scratch: &PathScratch,
        out: &mut [f64],
    ) {
        out.fill(0.0);
        self.for_each_force(scratch, 1.0, |f| match f {
            PathForce::Point {
                segment,
                point,
                force,
            } => {
                for &k in &model.segments[segment].path {
                    out[k] += kinematics.twists[k].point_jacobian(point).dot(&force);
                }
            }
            PathForce::Coordinate { coordinate, force } => out[coordinate] += force,
        });
    }
}
