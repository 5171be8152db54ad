//! The stick figure of a model: which points make its bones, feet, head and muscles, and where
//! they lie in ground at one pose.
//!
//! Bones join the joints of each body: from the joint that carries it (the body's attachment)
//! to each joint it carries, so the pelvis joins its hips and back, a femur its hip and knee, a
//! tibia its knee and ankle. A body that carries nothing (toes, torso) is drawn from its
//! attachment through its centre of mass to twice that distance; a torso (or trunk, or head)
//! gets a head circle on top. Each foot (the spheres of one Hunt–Crossley force) is the convex
//! hull of its contact spheres and of the joints of the rigid chain that holds them, up to the
//! first joint that moves (the ankle). Muscles are their active path points.

use crate::Model;
use crate::kinematics::Kinematics;
use crate::muscle::path::PathScratch;
use nalgebra::{Vector2, Vector3};

/// Which side of the body a part belongs to (ground z: + right, − left).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// z < 0, farther from a viewer on the right.
    Left,
    /// z = 0: pelvis, trunk.
    Centre,
    /// z > 0, nearer a viewer on the right.
    Right,
}

impl Side {
    fn of_z(z: f64) -> Self {
        if z > 1e-6 {
            Side::Right
        } else if z < -1e-6 {
            Side::Left
        } else {
            Side::Centre
        }
    }

    /// Drawing order, back to front for a viewer on the right.
    pub const BACK_TO_FRONT: [Side; 3] = [Side::Left, Side::Centre, Side::Right];
}

/// A point fixed in a body: body index and location in the body frame, m.
#[derive(Debug, Clone, Copy)]
struct BodyPoint {
    body: usize,
    local: Vector3<f64>,
}

impl BodyPoint {
    fn at(&self, model: &Model, kinematics: &Kinematics) -> Vector2<f64> {
        kinematics
            .body_point(model, self.body, self.local)
            .position
            .xy()
    }
}

#[derive(Debug, Clone)]
struct Bone {
    side: Side,
    from: BodyPoint,
    to: BodyPoint,
    /// Draw a head beyond `to`.
    head: bool,
}

#[derive(Debug, Clone)]
struct Foot {
    side: Side,
    /// Sphere centres and radii, m.
    spheres: Vec<(BodyPoint, f64)>,
    /// Joints of the rigid chain holding the spheres.
    joints: Vec<BodyPoint>,
}

/// The drawable parts of a model, fixed once.
#[derive(Debug, Clone)]
pub struct Skeleton {
    bones: Vec<Bone>,
    feet: Vec<Foot>,
    root: usize,
    /// Ground height (the contact plane), m.
    pub ground_y: f64,
}

/// Head radius, m.
const HEAD_RADIUS_M: f64 = 0.1;

/// A posed muscle: name, side and its active path points in ground, m.
#[derive(Debug, Clone)]
pub struct MuscleLine {
    /// Index in [`Model::muscles`].
    pub muscle: usize,
    /// Its name.
    pub name: String,
    /// Its side.
    pub side: Side,
    /// Active path points, origin to insertion, m.
    pub points: Vec<Vector2<f64>>,
}

/// One posed figure in ground, m.
#[derive(Debug, Clone)]
pub struct Pose {
    /// Bones: side, from, to.
    pub bones: Vec<(Side, Vector2<f64>, Vector2<f64>)>,
    /// Foot outlines (convex, counter-clockwise).
    pub feet: Vec<(Side, Vec<Vector2<f64>>)>,
    /// Contact spheres: side, centre, radius.
    pub spheres: Vec<(Side, Vector2<f64>, f64)>,
    /// Head: centre and radius.
    pub head: Option<(Vector2<f64>, f64)>,
    /// Muscles with an activation to show.
    pub muscles: Vec<MuscleLine>,
    /// Origin of the root body (the pelvis), m.
    pub root: Vector2<f64>,
    /// Whole-body centre of mass, m.
    pub center_of_mass: Vector2<f64>,
}

impl Pose {
    /// Every drawn point, for the extent of a drawing.
    pub fn extent_points(&self) -> Vec<Vector2<f64>> {
        let mut points = Vec::new();
        for (_, a, b) in &self.bones {
            points.extend([*a, *b]);
        }
        for (_, outline) in &self.feet {
            points.extend(outline.iter().copied());
        }
        if let Some((c, r)) = self.head {
            points.extend([c + Vector2::new(r, r), c - Vector2::new(r, r)]);
        }
        for m in &self.muscles {
            points.extend(m.points.iter().copied());
        }
        points
    }

    /// Lowest point of the contact spheres (of every drawn point when the model has none), m.
    pub fn lowest_y(&self) -> f64 {
        if self.spheres.is_empty() {
            self.extent_points()
                .iter()
                .map(|p| p.y)
                .fold(f64::INFINITY, f64::min)
        } else {
            self.spheres
                .iter()
                .map(|(_, c, r)| c.y - r)
                .fold(f64::INFINITY, f64::min)
        }
    }
}

/// Whether a joint has no coordinate-driven axis (a weld).
fn is_rigid(joint: &crate::model::description::JointDescription) -> bool {
    [&joint.rotation, &joint.translation_x, &joint.translation_y]
        .iter()
        .all(|axis| axis.as_ref().is_none_or(|a| a.coordinate.is_none()))
}

/// The joint that carries a body: its point (on the body's side), whether it is rigid, and
/// the parent body (`None` on ground).
type Attachment = (BodyPoint, bool, Option<usize>);

/// How the bodies of `model` hang together: per body, the joint that carries it (`None` for
/// the root) and the points of the joints it carries.
fn joint_tree(model: &Model) -> (Vec<Option<Attachment>>, Vec<Vec<BodyPoint>>) {
    let bodies = model.bodies();
    let mut attachment: Vec<Option<Attachment>> = vec![None; bodies.len()];
    let mut carried: Vec<Vec<BodyPoint>> = vec![Vec::new(); bodies.len()];
    for joint in &model.description().joints {
        let Some(child) = model.body_index(&joint.child) else {
            continue;
        };
        let point = BodyPoint {
            body: child,
            local: Vector3::from(joint.location_in_child_m),
        };
        let parent = model.body_index(&joint.parent);
        attachment[child] = Some((point, is_rigid(joint), parent));
        if let Some(p) = parent {
            carried[p].push(point);
        }
    }
    (attachment, carried)
}

/// The side of body `b` by its ground z.
fn side_of(model: &Model, b: usize) -> Side {
    Side::of_z(model.bodies()[b].z_m)
}

/// The bones of every body: from its attachment to each joint it carries, or, for a body that
/// carries nothing, through its centre of mass to twice that distance.
fn bones(
    model: &Model,
    attachment: &[Option<Attachment>],
    carried: &[Vec<BodyPoint>],
) -> Vec<Bone> {
    let mut bones = Vec::new();
    for (b, body) in model.bodies().iter().enumerate() {
        let from = match attachment[b] {
            Some((point, _, Some(_))) => point,
            // The root (or a body on ground): its origin.
            _ => BodyPoint {
                body: b,
                local: Vector3::zeros(),
            },
        };
        for to in &carried[b] {
            bones.push(Bone {
                side: side_of(model, b),
                from,
                to: *to,
                head: false,
            });
        }
        if carried[b].is_empty() {
            let reach = body.mass_center_m - from.local;
            if reach.xy().norm() > 0.01 {
                let name = body.name.to_ascii_lowercase();
                bones.push(Bone {
                    side: side_of(model, b),
                    from,
                    to: BodyPoint {
                        body: b,
                        local: from.local + reach * 2.0,
                    },
                    head: ["torso", "trunk", "head"].iter().any(|n| name.contains(n)),
                });
            }
        }
    }
    bones
}

/// The feet: the spheres of each Hunt–Crossley force, with the joints of the rigid chain that
/// holds them up to the first joint that moves.
fn feet(model: &Model, attachment: &[Option<Attachment>]) -> Vec<Foot> {
    let mut feet: Vec<(String, Foot)> = Vec::new();
    for pair in model.contact_pairs() {
        let Some(geometry) = model
            .description()
            .contact_geometry
            .iter()
            .find(|g| g.name == pair.sphere_name)
        else {
            continue;
        };
        let sphere = (
            BodyPoint {
                body: pair.body,
                local: Vector3::from(geometry.location_m),
            },
            pair.radius_m,
        );
        let index = match feet.iter().position(|(name, _)| *name == pair.force_name) {
            Some(i) => i,
            None => {
                feet.push((
                    pair.force_name.clone(),
                    Foot {
                        side: side_of(model, pair.body),
                        spheres: Vec::new(),
                        joints: Vec::new(),
                    },
                ));
                feet.len() - 1
            }
        };
        let foot = &mut feet[index].1;
        foot.spheres.push(sphere);
        // Up the rigid chain to the first moving joint.
        let mut body = pair.body;
        for _ in 0..model.bodies().len() {
            let Some((point, rigid, parent)) = attachment[body] else {
                break;
            };
            foot.joints.push(point);
            match (rigid, parent) {
                (true, Some(p)) => body = p,
                _ => break,
            }
        }
    }
    feet.into_iter().map(|(_, foot)| foot).collect()
}

impl Skeleton {
    /// The parts of `model`.
    pub fn new(model: &Model) -> Self {
        let (attachment, carried) = joint_tree(model);
        let ground_y = model
            .contact_pairs()
            .first()
            .map_or(0.0, |pair| pair.plane_point.y);
        Self {
            bones: bones(model, &attachment, &carried),
            feet: feet(model, &attachment),
            root: model
                .body_index(&model.root_body().name)
                .unwrap_or_default(),
            ground_y,
        }
    }

    /// The figure at coordinates `q`, with the muscles `muscles` (indices in
    /// [`Model::muscles`]).
    pub fn pose(&self, model: &Model, q: &[f64], muscles: &[usize]) -> Pose {
        let mut kinematics = Kinematics::new(model);
        let qd = vec![0.0; q.len()];
        kinematics.update(model, q, &qd);
        let mut head = None;
        let bones = self
            .bones
            .iter()
            .map(|bone| {
                let (a, b) = (
                    bone.from.at(model, &kinematics),
                    bone.to.at(model, &kinematics),
                );
                if bone.head {
                    let axis = (b - a).try_normalize(1e-9).unwrap_or(Vector2::y());
                    head = Some((b + axis * HEAD_RADIUS_M, HEAD_RADIUS_M));
                }
                (bone.side, a, b)
            })
            .collect();
        let mut spheres = Vec::new();
        let feet = self
            .feet
            .iter()
            .map(|foot| {
                let mut points: Vec<Vector2<f64>> = foot
                    .joints
                    .iter()
                    .map(|j| j.at(model, &kinematics))
                    .collect();
                for (centre, radius) in &foot.spheres {
                    let c = centre.at(model, &kinematics);
                    spheres.push((foot.side, c, *radius));
                    for k in 0..16 {
                        let angle = k as f64 * std::f64::consts::TAU / 16.0;
                        points.push(c + Vector2::new(angle.cos(), angle.sin()) * *radius);
                    }
                }
                (foot.side, convex_hull(points))
            })
            .collect();
        let muscles = muscles
            .iter()
            .map(|&m| {
                let muscle = &model.muscles()[m];
                let mut scratch = PathScratch::new(&muscle.path);
                muscle.path.evaluate(&kinematics, q, &qd, &mut scratch);
                let points: Vec<Vector3<f64>> = scratch.active_points().collect();
                let z = points.iter().map(|p| p.z).sum::<f64>() / points.len().max(1) as f64;
                MuscleLine {
                    muscle: m,
                    name: muscle.name.clone(),
                    side: Side::of_z(z),
                    points: points.iter().map(|p| p.xy()).collect(),
                }
            })
            .collect();
        let root = kinematics.body_pose(model, self.root).translation.vector;
        let center_of_mass = kinematics.center_of_mass(model).position.xy();
        Pose {
            bones,
            feet,
            spheres,
            head,
            muscles,
            root,
            center_of_mass,
        }
    }
}

/// Convex hull, counter-clockwise (Andrew's monotone chain).
fn convex_hull(mut points: Vec<Vector2<f64>>) -> Vec<Vector2<f64>> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    points.dedup_by(|a, b| (*a - *b).norm() < 1e-9);
    if points.len() < 3 {
        return points;
    }
    let cross = |o: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>| (a - o).perp(&(b - o));
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * points.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vector2<f64>>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_an_inner_point() {
        let p = |x, y| Vector2::new(x, y);
        let hull = convex_hull(vec![
            p(0.0, 0.0),
            p(1.0, 0.0),
            p(0.5, 0.5),
            p(1.0, 1.0),
            p(0.0, 1.0),
        ]);
        assert_eq!(hull.len(), 4);
        assert!(!hull.contains(&p(0.5, 0.5)));
    }

    #[test]
    fn default_model_has_legs_feet_and_a_head() {
        let model = Model::load_default().unwrap();
        let skeleton = Skeleton::new(&model);
        let q: Vec<f64> = (0..model.dof())
            .map(|i| model.free_coordinate(i).default_value)
            .collect();
        let pose = skeleton.pose(&model, &q, &[0]);
        assert_eq!(pose.feet.len(), 2);
        assert!(pose.head.is_some());
        assert!(pose.bones.iter().any(|b| b.0 == Side::Right));
        assert!(pose.bones.iter().any(|b| b.0 == Side::Left));
        // Standing height: the head top is well above the hips.
        let top = pose.head.unwrap().0.y + HEAD_RADIUS_M;
        assert!(top - pose.lowest_y() > 1.4, "{top} {}", pose.lowest_y());
        assert_eq!(pose.muscles[0].side, Side::Right);
    }
}
