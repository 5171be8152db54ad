//! Muscle paths: their points and the generalized forces of tension. Length, lengthening speed
//! and moment arms need the skeleton's kinematics and are computed there
//! (`MusclePath::evaluate` and `MusclePath::moment_arms`, in `crate::kinematics`).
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

use nalgebra::{UnitComplex, Vector2, Vector3};

use crate::math::CoordinateFunction;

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
    /// Body index in [`crate::Model::bodies`].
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
pub(crate) struct ActivePoint {
    pub segment: Option<usize>,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    /// nᵢ = eᵢ₋₁ − eᵢ.
    pub direction: Vector3<f64>,
}

/// ∂Pᵢ/∂q_c in ground of a coordinate-dependent location component of an active point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MovingDerivative {
    /// Index in the active points.
    pub point: usize,
    /// State index of q_c.
    pub coordinate: usize,
    pub derivative: Vector3<f64>,
}

/// Workspace of one path: its active points at the last evaluation.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathScratch {
    pub(crate) active: Vec<ActivePoint>,
    pub(crate) moving: Vec<MovingDerivative>,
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
}
