//! Muscle path kinematics: a path's length, lengthening speed and moment arms at the
//! skeleton's current kinematics (the geometry of [`crate::muscle::path`]).

use nalgebra::{Point2, Vector3};

use super::Kinematics;
use crate::model::Model;
use crate::muscle::PathMotion;
use crate::muscle::path::{
    ActivePoint, Condition, MovingDerivative, MusclePath, PathForce, PathScratch,
};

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
