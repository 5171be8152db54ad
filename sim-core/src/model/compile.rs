//! Compilation of a [`ModelDescription`] into a runnable [`Model`].
//!
//! Bodies joined by welds, or by joints whose coordinates are all locked, are merged into one
//! rigid *segment* with lumped mass properties (parallel-axis theorem; exact for rigid
//! attachments). Every remaining joint becomes a list of coordinate-dependent terms on the
//! rotation and the two in-plane translations of its spatial transform.

use std::collections::HashMap;

use nalgebra::{Isometry2, Point2, Vector2, Vector3};

use super::description::{
    Actuation, AxisFunction, ContactGeometryDescription, ContactParameters, ContactShape,
    HuntCrossleyDescription, JointDescription, ModelDescription, MuscleDescription, MuscleModel,
    PathPointDescription,
};
use super::{Body, Coordinate, JointAxis, JointTerm, Model, ModelError, Segment};
use crate::actuation::PdActuator;
use crate::contact::{ContactPair, PairMaterial, SurfaceMaterial};
use crate::math::{CoordinateFunction, SimmSpline};
use crate::muscle::metabolics::{DEFAULT_SLOW_TWITCH_RATIO, muscle_mass_kg};
use crate::muscle::path::{Condition, MovingComponent, PathPoint};
use crate::muscle::{
    ActivationDynamics, ContractionModel, MillardMuscle, Muscle, MuscleParameters, MusclePath,
    ThelenMuscle, Wang2012,
};
use crate::passive_forces::{CoordinateLimit, GeneralizedSpring};

const GROUND: &str = "ground";

/// A resolved axis of a joint transform.
enum ResolvedAxis {
    Constant(f64),
    Term(usize, CoordinateFunction),
}

struct Compiler<'a> {
    origin: &'a str,
    description: &'a ModelDescription,
    splines: HashMap<&'a str, SimmSpline>,
    coordinate_ids: HashMap<&'a str, usize>,
    coordinates: Vec<Coordinate>,
}

pub(crate) fn compile(description: ModelDescription, origin: &str) -> Result<Model, ModelError> {
    let mut compiler = Compiler {
        origin,
        description: &description,
        splines: HashMap::new(),
        coordinate_ids: HashMap::new(),
        coordinates: Vec::new(),
    };
    compiler.read_splines()?;
    compiler.check_bodies()?;
    let joint_order = compiler.joint_order()?;
    let free_coordinates = compiler.read_coordinates()?;
    let structure = compiler.build_segments(&joint_order)?;
    let contact_pairs = compiler.contact_pairs(&structure)?;
    let (limits, springs) = compiler.passive_forces()?;
    let actuators = compiler.actuators()?;
    let muscles = compiler.muscles(&structure)?;
    let root_body = description
        .joints
        .iter()
        .find(|j| j.parent == GROUND)
        .and_then(|j| structure.bodies.iter().position(|b| b.name == j.child))
        .ok_or_else(|| compiler.invalid("model", "no joint connects a body to ground"))?;
    let gravity = Vector2::new(
        description.gravity_m_per_s2[0],
        description.gravity_m_per_s2[1],
    );
    if !gravity.iter().all(|g| g.is_finite()) {
        return Err(compiler.invalid("gravity_m_per_s2", "must be finite"));
    }
    let coordinates = compiler.coordinates;
    let model = Model {
        origin: origin.to_string(),
        gravity,
        coordinates,
        free_coordinates,
        bodies: structure.bodies,
        segments: structure.segments,
        contact_pairs,
        limits,
        springs,
        actuators,
        muscles,
        root_body,
        description,
    };
    Ok(model)
}

/// Bodies and segments after welds are merged.
struct Structure {
    bodies: Vec<Body>,
    segments: Vec<Segment>,
}

/// Where a body sits: its segment (`None` for ground), its pose in that segment's frame and its
/// out-of-plane offset z, m.
#[derive(Clone, Copy)]
struct Placement {
    segment: Option<usize>,
    pose: Isometry2<f64>,
    z_m: f64,
}

impl Placement {
    /// The ground frame itself.
    fn ground() -> Self {
        Self {
            segment: None,
            pose: Isometry2::identity(),
            z_m: 0.0,
        }
    }
}

/// A joint's spatial transform: constant rotation (rad) and translation (m) plus the terms that
/// depend on free coordinates.
struct JointTransform {
    rotation_constant: f64,
    translation_constant: Vector2<f64>,
    terms: Vec<JointTerm>,
}

/// A joint's frame in its parent body and the inverse of its frame in the child body, with the
/// out-of-plane offsets (m) of both and of the joint's own z translation.
struct JointFrames {
    parent: Isometry2<f64>,
    child_inverse: Isometry2<f64>,
    parent_z_m: f64,
    child_z_m: f64,
    translation_z_m: f64,
}

impl JointFrames {
    /// The child body's z offset, m, given its parent's.
    fn child_z(&self, parent_z_m: f64) -> f64 {
        parent_z_m + self.parent_z_m + self.translation_z_m - self.child_z_m
    }

    /// The child's pose in its parent's segment when the joint is a weld (constant transform).
    fn weld(&self, parent_pose: Isometry2<f64>, transform: &JointTransform) -> Isometry2<f64> {
        let joint_transform =
            Isometry2::new(transform.translation_constant, transform.rotation_constant);
        parent_pose * self.parent * joint_transform * self.child_inverse
    }
}

impl<'a> Compiler<'a> {
    fn invalid(&self, context: impl Into<String>, reason: impl Into<String>) -> ModelError {
        ModelError::Invalid {
            path: self.origin.to_string(),
            context: context.into(),
            reason: reason.into(),
        }
    }

    fn read_splines(&mut self) -> Result<(), ModelError> {
        for (name, data) in &self.description.splines {
            let spline =
                SimmSpline::new(&data.x, &data.y).map_err(|source| ModelError::Spline {
                    path: self.origin.to_string(),
                    name: name.clone(),
                    source,
                })?;
            self.splines.insert(name.as_str(), spline);
        }
        Ok(())
    }

    fn check_bodies(&self) -> Result<(), ModelError> {
        let mut seen = HashMap::new();
        for body in &self.description.bodies {
            let context = format!("body '{}'", body.name);
            if body.name == GROUND {
                return Err(self.invalid(
                    context,
                    "the name 'ground' is reserved for the ground frame",
                ));
            }
            if seen.insert(body.name.as_str(), ()).is_some() {
                return Err(self.invalid(context, "defined twice"));
            }
            if !(body.mass_kg.is_finite() && body.mass_kg >= 0.0) {
                return Err(self.invalid(
                    context,
                    format!("mass_kg must be ≥ 0, got {}", body.mass_kg),
                ));
            }
            if !(body.inertia_zz_kg_m2.is_finite() && body.inertia_zz_kg_m2 >= 0.0) {
                return Err(self.invalid(
                    context,
                    format!(
                        "inertia_zz_kg_m2 must be ≥ 0, got {}",
                        body.inertia_zz_kg_m2
                    ),
                ));
            }
            if !body.mass_center_m.iter().all(|v| v.is_finite()) {
                return Err(self.invalid(context, "mass_center_m must be finite"));
            }
        }
        Ok(())
    }

    /// Joint indices ordered parent before child; checks that the bodies form one tree on ground.
    fn joint_order(&self) -> Result<Vec<usize>, ModelError> {
        let joints = &self.description.joints;
        let body_exists = |name: &str| self.description.bodies.iter().any(|b| b.name == name);
        let mut joint_of_child: HashMap<&str, usize> = HashMap::new();
        for (j, joint) in joints.iter().enumerate() {
            let context = format!("joint '{}'", joint.name);
            if !body_exists(&joint.child) {
                return Err(self.invalid(
                    context,
                    format!("child body '{}' is not defined", joint.child),
                ));
            }
            if joint.parent != GROUND && !body_exists(&joint.parent) {
                return Err(self.invalid(
                    context,
                    format!("parent body '{}' is not defined", joint.parent),
                ));
            }
            if let Some(&other) = joint_of_child.get(joint.child.as_str()) {
                return Err(self.invalid(
                    context,
                    format!(
                        "body '{}' is already the child of joint '{}'",
                        joint.child, joints[other].name
                    ),
                ));
            }
            joint_of_child.insert(joint.child.as_str(), j);
        }
        let mut order = Vec::with_capacity(joints.len());
        let mut reached = vec![GROUND];
        while let Some(parent) = reached.pop() {
            for (j, joint) in joints.iter().enumerate() {
                if joint.parent == parent {
                    order.push(j);
                    reached.push(joint.child.as_str());
                }
            }
        }
        for body in &self.description.bodies {
            if !joint_of_child.contains_key(body.name.as_str()) {
                return Err(self.invalid(
                    format!("body '{}'", body.name),
                    "no joint connects it to the model",
                ));
            }
            if !order.iter().any(|&j| joints[j].child == body.name) {
                return Err(self.invalid(
                    format!("body '{}'", body.name),
                    "its joints form a loop that does not reach ground",
                ));
            }
        }
        Ok(order)
    }

    /// Reads every coordinate; returns the coordinate ids of the free ones (state order).
    fn read_coordinates(&mut self) -> Result<Vec<usize>, ModelError> {
        let mut free = Vec::new();
        for joint in &self.description.joints {
            for c in &joint.coordinates {
                let context = format!("coordinate '{}' of joint '{}'", c.name, joint.name);
                if self.coordinate_ids.contains_key(c.name.as_str()) {
                    return Err(
                        self.invalid(context, "a coordinate of that name is already defined")
                    );
                }
                if !(c.range.iter().all(|v| v.is_finite()) && c.range[0] <= c.range[1]) {
                    return Err(self.invalid(
                        context,
                        format!("range must be finite [min, max], got {:?}", c.range),
                    ));
                }
                if !(c.default_value.is_finite() && c.default_speed.is_finite()) {
                    return Err(
                        self.invalid(context, "default_value and default_speed must be finite")
                    );
                }
                let id = self.coordinates.len();
                let state_index = (!c.locked).then(|| {
                    free.push(id);
                    free.len() - 1
                });
                self.coordinate_ids.insert(c.name.as_str(), id);
                self.coordinates.push(Coordinate {
                    name: c.name.clone(),
                    motion: c.motion,
                    range: c.range,
                    default_value: c.default_value,
                    default_speed: c.default_speed,
                    state_index,
                    joint: joint.name.clone(),
                });
            }
        }
        Ok(free)
    }

    fn resolve_axis(
        &self,
        joint: &str,
        axis_name: &str,
        axis: &AxisFunction,
    ) -> Result<ResolvedAxis, ModelError> {
        let context = format!("joint '{joint}' {axis_name}");
        match (&axis.coordinate, axis.constant) {
            (None, Some(value)) => {
                if axis.linear.is_some() || axis.spline.is_some() {
                    return Err(
                        self.invalid(context, "a constant axis takes no 'linear' or 'spline'")
                    );
                }
                if !value.is_finite() {
                    return Err(self.invalid(context, "constant must be finite"));
                }
                Ok(ResolvedAxis::Constant(value))
            }
            (Some(name), None) => {
                let function = match (&axis.spline, axis.linear) {
                    (Some(_), Some(_)) => {
                        return Err(
                            self.invalid(context, "give either 'linear' or 'spline', not both")
                        );
                    }
                    (Some(spline), None) => CoordinateFunction::Spline(
                        self.splines.get(spline.as_str()).cloned().ok_or_else(|| {
                            self.invalid(
                                context.clone(),
                                format!("spline '{spline}' is not defined"),
                            )
                        })?,
                    ),
                    (None, linear) => {
                        let [slope, intercept] = linear.unwrap_or([1.0, 0.0]);
                        CoordinateFunction::Linear { slope, intercept }
                    }
                };
                let id = *self.coordinate_ids.get(name.as_str()).ok_or_else(|| {
                    self.invalid(
                        context.clone(),
                        format!("coordinate '{name}' is not defined"),
                    )
                })?;
                let coordinate = &self.coordinates[id];
                if coordinate.joint != joint {
                    return Err(self.invalid(
                        context,
                        format!("coordinate '{name}' belongs to joint '{}'; coupling across joints is not supported", coordinate.joint),
                    ));
                }
                Ok(match coordinate.state_index {
                    Some(index) => ResolvedAxis::Term(index, function),
                    None => ResolvedAxis::Constant(function.eval(coordinate.default_value).value),
                })
            }
            _ => Err(self.invalid(context, "give exactly one of 'coordinate' or 'constant'")),
        }
    }

    /// Walks the joints parent before child: a joint with a free coordinate starts a new
    /// segment, any other joint welds its child into the parent's segment.
    fn build_segments(&self, joint_order: &[usize]) -> Result<Structure, ModelError> {
        let description = self.description;
        let index_of: HashMap<&str, usize> = description
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| (b.name.as_str(), i))
            .collect();
        let mut placements = vec![Placement::ground(); description.bodies.len()];
        let mut segments: Vec<Segment> = Vec::new();
        for &j in joint_order {
            let joint = &description.joints[j];
            let child = index_of[joint.child.as_str()];
            let parent = index_of
                .get(joint.parent.as_str())
                .map_or_else(Placement::ground, |&p| placements[p]);
            let transform = self.joint_transform(joint)?;
            let own_coordinates = self.own_coordinates(joint, &transform.terms)?;
            let frames = self.joint_frames(joint)?;
            let z_m = frames.child_z(parent.z_m);
            placements[child] = if transform.terms.is_empty() {
                Placement {
                    segment: parent.segment,
                    pose: frames.weld(parent.pose, &transform),
                    z_m,
                }
            } else {
                let mut path = parent
                    .segment
                    .map(|p| segments[p].path.clone())
                    .unwrap_or_default();
                path.extend(&own_coordinates);
                segments.push(Segment {
                    name: joint.child.clone(),
                    parent: parent.segment,
                    parent_offset: parent.pose * frames.parent,
                    child_offset_inverse: frames.child_inverse,
                    rotation_constant: transform.rotation_constant,
                    translation_constant: transform.translation_constant,
                    terms: transform.terms,
                    own_coordinates,
                    path,
                    mass_kg: 0.0,
                    mass_center: Vector2::zeros(),
                    inertia_zz: 0.0,
                });
                Placement {
                    segment: Some(segments.len() - 1),
                    pose: Isometry2::identity(),
                    z_m,
                }
            };
        }
        let bodies = self.placed_bodies(&placements);
        lump_mass_properties(&mut segments, &bodies);
        Ok(Structure { bodies, segments })
    }

    /// Splits a joint's three axes into the constant part of its transform and the terms that
    /// depend on free coordinates.
    fn joint_transform(&self, joint: &JointDescription) -> Result<JointTransform, ModelError> {
        let mut transform = JointTransform {
            rotation_constant: 0.0,
            translation_constant: Vector2::zeros(),
            terms: Vec::new(),
        };
        let axes = [
            ("rotation", &joint.rotation, JointAxis::Rotation),
            (
                "translation_x",
                &joint.translation_x,
                JointAxis::TranslationX,
            ),
            (
                "translation_y",
                &joint.translation_y,
                JointAxis::TranslationY,
            ),
        ];
        for (axis_name, axis, kind) in axes {
            let Some(axis) = axis else { continue };
            match self.resolve_axis(&joint.name, axis_name, axis)? {
                ResolvedAxis::Constant(value) => match kind {
                    JointAxis::Rotation => transform.rotation_constant += value,
                    JointAxis::TranslationX => transform.translation_constant.x += value,
                    JointAxis::TranslationY => transform.translation_constant.y += value,
                },
                ResolvedAxis::Term(coordinate, function) => transform.terms.push(JointTerm {
                    coordinate,
                    function,
                    axis: kind,
                }),
            }
        }
        Ok(transform)
    }

    /// State indices of the joint's free coordinates; each must drive one of its axes.
    fn own_coordinates(
        &self,
        joint: &JointDescription,
        terms: &[JointTerm],
    ) -> Result<Vec<usize>, ModelError> {
        let mut own_coordinates = Vec::new();
        for c in &joint.coordinates {
            let Some(index) = self.coordinates[self.coordinate_ids[c.name.as_str()]].state_index
            else {
                continue;
            };
            if !terms.iter().any(|t| t.coordinate == index) {
                return Err(self.invalid(
                    format!("joint '{}'", joint.name),
                    format!("coordinate '{}' drives none of the joint's axes", c.name),
                ));
            }
            own_coordinates.push(index);
        }
        Ok(own_coordinates)
    }

    /// The joint's frames in its parent and child bodies, checked finite.
    fn joint_frames(&self, joint: &JointDescription) -> Result<JointFrames, ModelError> {
        let [px, py, pz] = joint.location_in_parent_m;
        let [cx, cy, cz] = joint.location_in_child_m;
        if ![
            px,
            py,
            pz,
            cx,
            cy,
            cz,
            joint.orientation_in_parent_rad,
            joint.orientation_in_child_rad,
            joint.translation_z_m,
        ]
        .iter()
        .all(|v| v.is_finite())
        {
            return Err(self.invalid(
                format!("joint '{}'", joint.name),
                "frame locations and orientations must be finite",
            ));
        }
        Ok(JointFrames {
            parent: Isometry2::new(Vector2::new(px, py), joint.orientation_in_parent_rad),
            child_inverse: Isometry2::new(Vector2::new(cx, cy), joint.orientation_in_child_rad)
                .inverse(),
            parent_z_m: pz,
            child_z_m: cz,
            translation_z_m: joint.translation_z_m,
        })
    }

    /// The compiled bodies, each placed in its segment.
    fn placed_bodies(&self, placements: &[Placement]) -> Vec<Body> {
        self.description
            .bodies
            .iter()
            .zip(placements)
            .map(|(b, placement)| Body {
                name: b.name.clone(),
                segment: placement.segment,
                pose_in_segment: placement.pose,
                z_m: placement.z_m,
                mass_kg: b.mass_kg,
                mass_center_m: Vector3::from(b.mass_center_m),
                inertia_zz_kg_m2: b.inertia_zz_kg_m2,
            })
            .collect()
    }

    /// Every sphere–half-space pair that a Hunt–Crossley force lists, with combined materials.
    fn contact_pairs(&self, structure: &Structure) -> Result<Vec<ContactPair>, ModelError> {
        let by_name = self.contact_geometry(structure)?;
        let mut pairs = Vec::new();
        for (force_index, force) in self.description.hunt_crossley_forces.iter().enumerate() {
            let context = format!("HuntCrossleyForce '{}'", force.name);
            if !(force.transition_velocity_m_per_s.is_finite()
                && force.transition_velocity_m_per_s > 0.0)
            {
                return Err(self.invalid(context, "transition_velocity_m_per_s must be > 0"));
            }
            let surfaces = self.force_surfaces(&context, force, &by_name)?;
            for &(p, plane_material) in &surfaces {
                if self.description.contact_geometry[p].shape != ContactShape::HalfSpace {
                    continue;
                }
                let plane = self.ground_plane(&context, p, structure)?;
                for &(s, sphere_material) in &surfaces {
                    let Some(sphere) =
                        sphere_on_segment(&self.description.contact_geometry[s], structure)
                    else {
                        continue;
                    };
                    pairs.push(ContactPair {
                        force_name: force.name.clone(),
                        force_index,
                        sphere_name: sphere.name.to_string(),
                        plane_name: plane.name.to_string(),
                        body: sphere.body,
                        segment: sphere.segment,
                        center_in_segment: sphere.center_in_segment,
                        radius_m: sphere.radius_m,
                        plane_point: plane.point,
                        plane_normal: plane.normal,
                        material: PairMaterial::combine(
                            &plane_material,
                            &sphere_material,
                            force.transition_velocity_m_per_s,
                        ),
                    });
                }
            }
            self.check_sphere_pairs(&context, &surfaces, structure)?;
        }
        Ok(pairs)
    }

    /// Checks the contact geometry (unique names, known bodies, sphere radius > 0, non-zero
    /// half-space normal); returns each geometry's index by name.
    fn contact_geometry(
        &self,
        structure: &Structure,
    ) -> Result<HashMap<&'a str, usize>, ModelError> {
        let mut by_name = HashMap::new();
        for (g, item) in self.description.contact_geometry.iter().enumerate() {
            let context = format!("contact geometry '{}'", item.name);
            if by_name.insert(item.name.as_str(), g).is_some() {
                return Err(self.invalid(context, "defined twice"));
            }
            if item.body != GROUND && !structure.bodies.iter().any(|b| b.name == item.body) {
                return Err(self.invalid(context, format!("body '{}' is not defined", item.body)));
            }
            match item.shape {
                ContactShape::Sphere => {
                    let radius = item
                        .radius_m
                        .ok_or_else(|| self.invalid(context.clone(), "a sphere needs radius_m"))?;
                    if !(radius.is_finite() && radius > 0.0) {
                        return Err(
                            self.invalid(context, format!("radius_m must be > 0, got {radius}"))
                        );
                    }
                }
                ContactShape::HalfSpace => {
                    let n = item.outward_normal.ok_or_else(|| {
                        self.invalid(context.clone(), "a half-space needs outward_normal")
                    })?;
                    if !(n.iter().all(|v| v.is_finite()) && n[0].hypot(n[1]) > 0.0) {
                        return Err(self
                            .invalid(context, "outward_normal must be a finite non-zero vector"));
                    }
                }
            }
        }
        Ok(by_name)
    }

    /// The geometries a force lists, each with its surface material, in the order listed.
    fn force_surfaces(
        &self,
        context: &str,
        force: &HuntCrossleyDescription,
        by_name: &HashMap<&str, usize>,
    ) -> Result<Vec<(usize, SurfaceMaterial)>, ModelError> {
        let mut surfaces: Vec<(usize, SurfaceMaterial)> = Vec::new();
        for parameters in &force.parameters {
            let material = self.surface_material(context, parameters)?;
            for name in &parameters.geometry {
                let &g = by_name.get(name.as_str()).ok_or_else(|| {
                    self.invalid(context, format!("geometry '{name}' is not defined"))
                })?;
                if surfaces.iter().any(|(other, _)| *other == g) {
                    return Err(self.invalid(context, format!("geometry '{name}' is listed twice")));
                }
                surfaces.push((g, material));
            }
        }
        Ok(surfaces)
    }

    /// One parameter set's surface material: stiffness > 0, dissipation and friction ≥ 0.
    fn surface_material(
        &self,
        context: &str,
        parameters: &ContactParameters,
    ) -> Result<SurfaceMaterial, ModelError> {
        let material = SurfaceMaterial {
            stiffness: parameters.stiffness,
            dissipation_s_per_m: parameters.dissipation_s_per_m,
            static_friction: parameters.static_friction,
            dynamic_friction: parameters.dynamic_friction,
            viscous_friction_s_per_m: parameters.viscous_friction_s_per_m,
        };
        let values = [
            material.stiffness,
            material.dissipation_s_per_m,
            material.static_friction,
            material.dynamic_friction,
            material.viscous_friction_s_per_m,
        ];
        if !(values.iter().all(|v| v.is_finite() && *v >= 0.0) && material.stiffness > 0.0) {
            return Err(self.invalid(
                context,
                "stiffness must be > 0 and dissipation and friction ≥ 0",
            ));
        }
        Ok(material)
    }

    /// Half-space geometry `index` in the ground frame; it must be fixed to ground.
    fn ground_plane(
        &self,
        context: &str,
        index: usize,
        structure: &Structure,
    ) -> Result<GroundPlane<'a>, ModelError> {
        let plane = &self.description.contact_geometry[index];
        let (plane_segment, plane_pose) =
            match structure.bodies.iter().position(|b| b.name == plane.body) {
                Some(b) => (
                    structure.bodies[b].segment,
                    structure.bodies[b].pose_in_segment,
                ),
                None => (None, Isometry2::identity()),
            };
        if plane_segment.is_some() {
            return Err(self.invalid(
                context,
                format!("half-space '{}' is fixed to moving body '{}'; only half-spaces fixed to ground are supported", plane.name, plane.body),
            ));
        }
        let [nx, ny] = plane.outward_normal.expect("checked in contact_geometry");
        let normal = (plane_pose.rotation * Vector2::new(nx, ny)).normalize();
        let point = plane_pose * Point2::new(plane.location_m[0], plane.location_m[1]);
        Ok(GroundPlane {
            name: &plane.name,
            point: point.coords,
            normal,
        })
    }

    /// Sphere–sphere contact is only accepted between spheres that can never move relative to
    /// each other (same segment), where it has no effect.
    fn check_sphere_pairs(
        &self,
        context: &str,
        surfaces: &[(usize, SurfaceMaterial)],
        structure: &Structure,
    ) -> Result<(), ModelError> {
        let geometry = &self.description.contact_geometry;
        let segment_of = |g: usize| {
            structure
                .bodies
                .iter()
                .find(|b| b.name == geometry[g].body)
                .and_then(|b| b.segment)
        };
        let spheres: Vec<usize> = surfaces
            .iter()
            .map(|(g, _)| *g)
            .filter(|&g| geometry[g].shape == ContactShape::Sphere)
            .collect();
        for (i, &a) in spheres.iter().enumerate() {
            for &b in &spheres[i + 1..] {
                if segment_of(a) != segment_of(b) {
                    return Err(self.invalid(
                        context,
                        format!(
                            "spheres '{}' and '{}' are on bodies that move relative to each other; sphere–sphere contact is not supported (list them in separate forces)",
                            geometry[a].name, geometry[b].name
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn free_coordinate(&self, context: &str, name: &str) -> Result<Option<usize>, ModelError> {
        let id = self
            .coordinate_ids
            .get(name)
            .ok_or_else(|| self.invalid(context, format!("coordinate '{name}' is not defined")))?;
        Ok(self.coordinates[*id].state_index)
    }

    fn passive_forces(&self) -> Result<(Vec<CoordinateLimit>, Vec<GeneralizedSpring>), ModelError> {
        let mut limits = Vec::new();
        for limit in &self.description.coordinate_limit_forces {
            let context = format!("coordinate limit force '{}'", limit.name);
            let values = [
                limit.upper_limit,
                limit.upper_stiffness,
                limit.lower_limit,
                limit.lower_stiffness,
                limit.damping,
                limit.transition,
            ];
            if !values.iter().all(|v| v.is_finite())
                || limit.upper_stiffness < 0.0
                || limit.lower_stiffness < 0.0
                || limit.damping < 0.0
                || limit.transition < 0.0
            {
                return Err(self.invalid(
                    context,
                    "values must be finite; stiffness, damping and transition ≥ 0",
                ));
            }
            let Some(coordinate) = self.free_coordinate(&context, &limit.coordinate)? else {
                continue;
            };
            limits.push(CoordinateLimit {
                name: limit.name.clone(),
                coordinate,
                upper_limit: limit.upper_limit,
                upper_stiffness: limit.upper_stiffness,
                lower_limit: limit.lower_limit,
                lower_stiffness: limit.lower_stiffness,
                damping: limit.damping,
                transition: limit.transition,
            });
        }
        let mut springs = Vec::new();
        for spring in &self.description.spring_generalized_forces {
            let context = format!("spring '{}'", spring.name);
            if ![spring.stiffness, spring.rest_length, spring.viscosity]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(self.invalid(context, "values must be finite"));
            }
            let Some(coordinate) = self.free_coordinate(&context, &spring.coordinate)? else {
                continue;
            };
            springs.push(GeneralizedSpring {
                name: spring.name.clone(),
                coordinate,
                stiffness: spring.stiffness,
                rest_length: spring.rest_length,
                viscosity: spring.viscosity,
            });
        }
        Ok((limits, springs))
    }

    /// PD actuators, present only in the torque-driven actuation.
    fn actuators(&self) -> Result<Vec<PdActuator>, ModelError> {
        let mut actuators = Vec::new();
        if self.description.default_actuation != Actuation::Torque {
            return Ok(actuators);
        }
        for actuator in &self.description.pd_actuators {
            let context = format!("PD actuator '{}'", actuator.name);
            if actuators
                .iter()
                .any(|a: &PdActuator| a.name == actuator.name)
            {
                return Err(self.invalid(context, "defined twice"));
            }
            let gains = [
                actuator.kp_n_m_per_rad,
                actuator.kd_n_m_s_per_rad,
                actuator.max_torque_n_m,
            ];
            if !gains.iter().all(|v| v.is_finite() && *v >= 0.0) {
                return Err(self.invalid(context, "kp, kd and max_torque must be finite and ≥ 0"));
            }
            let coordinate = self
                .free_coordinate(&context, &actuator.coordinate)?
                .ok_or_else(|| {
                    self.invalid(
                        context.clone(),
                        format!("coordinate '{}' is locked", actuator.coordinate),
                    )
                })?;
            actuators.push(PdActuator {
                name: actuator.name.clone(),
                coordinate,
                coordinate_id: self.coordinate_ids[actuator.coordinate.as_str()],
                kp: actuator.kp_n_m_per_rad,
                kd: actuator.kd_n_m_s_per_rad,
                max_torque: actuator.max_torque_n_m,
                residual: actuator.residual,
            });
        }
        Ok(actuators)
    }
}

impl Compiler<'_> {
    /// Muscles, present only in the muscle-driven actuation.
    fn muscles(&self, structure: &Structure) -> Result<Vec<Muscle>, ModelError> {
        let mut muscles = Vec::new();
        if self.description.default_actuation != Actuation::Muscles {
            return Ok(muscles);
        }
        for description in &self.description.muscles {
            let context = format!("muscle '{}'", description.name);
            if muscles.iter().any(|m: &Muscle| m.name == description.name) {
                return Err(self.invalid(context, "defined twice"));
            }
            let parameters = self.muscle_parameters(&context, description)?;
            let property = |name: &str, default: f64| {
                description.properties.get(name).copied().unwrap_or(default)
            };
            let contraction = match description.model {
                MuscleModel::Millard2012Equilibrium => ContractionModel::Millard(
                    MillardMuscle::new(parameters, &description.properties)
                        .map_err(|e| self.invalid(context.clone(), e.to_string()))?,
                ),
                MuscleModel::Thelen2003 => ContractionModel::Thelen(
                    ThelenMuscle::new(parameters, &description.properties)
                        .map_err(|e| self.invalid(context.clone(), e.to_string()))?,
                ),
            };
            let activation = self.activation_dynamics(&context, description)?;
            let slow_twitch_ratio = property("slow_twitch_ratio", DEFAULT_SLOW_TWITCH_RATIO);
            if !(0.0..=1.0).contains(&slow_twitch_ratio) {
                return Err(self.invalid(
                    context,
                    format!("slow_twitch_ratio must be in [0, 1], got {slow_twitch_ratio}"),
                ));
            }
            let path = self.muscle_path(&context, description, structure)?;
            muscles.push(Muscle {
                name: description.name.clone(),
                activation,
                contraction,
                path,
                metabolics: Wang2012 {
                    mass_kg: muscle_mass_kg(
                        parameters.max_isometric_force_n,
                        parameters.optimal_fiber_length_m,
                    ),
                    slow_twitch_ratio,
                },
                default_activation: activation.clamp(property("default_activation", 0.05)),
            });
        }
        Ok(muscles)
    }

    /// The muscle's Hill-type parameters: force, lengths and velocity > 0, pennation in
    /// [0, π/2) rad.
    fn muscle_parameters(
        &self,
        context: &str,
        description: &MuscleDescription,
    ) -> Result<MuscleParameters, ModelError> {
        let parameters = MuscleParameters {
            max_isometric_force_n: description.max_isometric_force_n,
            optimal_fiber_length_m: description.optimal_fiber_length_m,
            tendon_slack_length_m: description.tendon_slack_length_m,
            pennation_angle_at_optimal_rad: description.pennation_angle_at_optimal_rad,
            max_contraction_velocity_lopt_per_s: description.max_contraction_velocity_lopt_per_s,
        };
        let positive = [
            parameters.max_isometric_force_n,
            parameters.optimal_fiber_length_m,
            parameters.tendon_slack_length_m,
            parameters.max_contraction_velocity_lopt_per_s,
        ];
        if !positive.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(self.invalid(context, "max_isometric_force_n, optimal_fiber_length_m, tendon_slack_length_m and max_contraction_velocity_lopt_per_s must be > 0"));
        }
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&parameters.pennation_angle_at_optimal_rad)
        {
            return Err(self.invalid(
                context,
                "pennation_angle_at_optimal_rad must be in [0, π/2)",
            ));
        }
        Ok(parameters)
    }

    /// Activation dynamics: time constants > 0, s; minimum activation from the properties.
    fn activation_dynamics(
        &self,
        context: &str,
        description: &MuscleDescription,
    ) -> Result<ActivationDynamics, ModelError> {
        let activation = ActivationDynamics {
            activation_time_constant_s: description.activation_time_constant_s,
            deactivation_time_constant_s: description.deactivation_time_constant_s,
            minimum_activation: description
                .properties
                .get("minimum_activation")
                .copied()
                .unwrap_or(0.01),
        };
        if !(activation.activation_time_constant_s > 0.0
            && activation.deactivation_time_constant_s > 0.0)
        {
            return Err(self.invalid(
                context,
                "activation and deactivation time constants must be > 0",
            ));
        }
        Ok(activation)
    }

    /// The muscle's path points, placed in their segments; points never active are left out.
    fn muscle_path(
        &self,
        context: &str,
        description: &MuscleDescription,
        structure: &Structure,
    ) -> Result<MusclePath, ModelError> {
        let mut points = Vec::new();
        for point in &description.path {
            let context = format!("{context} path point '{}'", point.name);
            let body = structure
                .bodies
                .iter()
                .position(|b| b.name == point.body)
                .ok_or_else(|| {
                    self.invalid(
                        context.clone(),
                        format!("body '{}' is not defined", point.body),
                    )
                })?;
            if !point.location_m.iter().all(|v| v.is_finite()) {
                return Err(self.invalid(context, "location_m must be finite"));
            }
            let mut location = Vector3::from(point.location_m);
            let Some(condition) = self.point_condition(&context, point)? else {
                continue;
            };
            let moving = self.moving_components(&context, point, &mut location)?;
            points.push(path_point(
                point.name.clone(),
                body,
                &structure.bodies[body],
                location,
                moving,
                condition,
            ));
        }
        if points.len() < 2 {
            return Err(self.invalid(context, "a path needs at least 2 points"));
        }
        Ok(MusclePath { points })
    }

    /// When a conditional path point is active; `None` when it is never active (its coordinate
    /// is locked outside the range).
    fn point_condition(
        &self,
        context: &str,
        point: &PathPointDescription,
    ) -> Result<Option<Condition>, ModelError> {
        let condition = match (&point.coordinate, point.active_range) {
            (None, None) => Condition::Always,
            (Some(name), Some(range)) => {
                let id = *self.coordinate_ids.get(name.as_str()).ok_or_else(|| {
                    self.invalid(context, format!("coordinate '{name}' is not defined"))
                })?;
                match self.coordinates[id].state_index {
                    Some(coordinate) => Condition::InRange { coordinate, range },
                    None if (range[0]..=range[1]).contains(&self.coordinates[id].default_value) => {
                        Condition::Always
                    }
                    None => return Ok(None),
                }
            }
            _ => {
                return Err(self.invalid(
                    context,
                    "a conditional point needs both 'coordinate' and 'active_range'",
                ));
            }
        };
        Ok(Some(condition))
    }

    /// The coordinate-dependent components of a moving path point; a component at a constant or
    /// at a locked coordinate is written into `location` (m) instead.
    fn moving_components(
        &self,
        context: &str,
        point: &PathPointDescription,
        location: &mut Vector3<f64>,
    ) -> Result<Vec<MovingComponent>, ModelError> {
        let mut moving = Vec::new();
        for (axis, function) in [&point.moving_x, &point.moving_y, &point.moving_z]
            .into_iter()
            .enumerate()
        {
            let Some(function) = function else { continue };
            if function.coordinate.is_none() {
                location[axis] = function.constant.ok_or_else(|| {
                    self.invalid(
                        context,
                        "a moving component needs a coordinate or a constant",
                    )
                })?;
                continue;
            }
            let (coordinate, value) = self.point_function(context, function)?;
            match coordinate {
                Some((coordinate, function)) => moving.push(MovingComponent {
                    axis,
                    coordinate,
                    function,
                }),
                None => location[axis] = value,
            }
        }
        Ok(moving)
    }

    /// A moving point's component: (state index, function) of a free coordinate, or the value at
    /// a locked one.
    fn point_function(
        &self,
        context: &str,
        axis: &AxisFunction,
    ) -> Result<(Option<(usize, CoordinateFunction)>, f64), ModelError> {
        let name = axis.coordinate.as_deref().unwrap_or("");
        let id = *self
            .coordinate_ids
            .get(name)
            .ok_or_else(|| self.invalid(context, format!("coordinate '{name}' is not defined")))?;
        let function = match (&axis.spline, axis.linear) {
            (Some(spline), None) => {
                CoordinateFunction::Spline(self.splines.get(spline.as_str()).cloned().ok_or_else(
                    || self.invalid(context, format!("spline '{spline}' is not defined")),
                )?)
            }
            (None, linear) => {
                let [slope, intercept] = linear.unwrap_or([1.0, 0.0]);
                CoordinateFunction::Linear { slope, intercept }
            }
            (Some(_), Some(_)) => {
                return Err(self.invalid(context, "give either 'linear' or 'spline', not both"));
            }
        };
        let coordinate = &self.coordinates[id];
        Ok(match coordinate.state_index {
            Some(index) => (Some((index, function)), 0.0),
            None => (None, function.eval(coordinate.default_value).value),
        })
    }
}

/// A ground-fixed half-space in the ground frame: a point on it and its unit outward normal, m.
struct GroundPlane<'a> {
    name: &'a str,
    point: Vector2<f64>,
    normal: Vector2<f64>,
}

/// A contact sphere on a moving body: its body, segment, centre in the segment frame and
/// radius, m.
struct SegmentSphere<'a> {
    name: &'a str,
    body: usize,
    segment: usize,
    center_in_segment: Vector2<f64>,
    radius_m: f64,
}

/// `item` as a sphere on a moving segment; `None` for a half-space or a sphere on ground (or
/// on a body welded to it), which can never touch a ground plane.
fn sphere_on_segment<'a>(
    item: &'a ContactGeometryDescription,
    structure: &Structure,
) -> Option<SegmentSphere<'a>> {
    if item.shape != ContactShape::Sphere {
        return None;
    }
    let body = structure.bodies.iter().position(|b| b.name == item.body)?;
    let segment = structure.bodies[body].segment?;
    let center = structure.bodies[body].pose_in_segment
        * Point2::new(item.location_m[0], item.location_m[1]);
    Some(SegmentSphere {
        name: &item.name,
        body,
        segment,
        center_in_segment: center.coords,
        radius_m: item.radius_m.expect("checked in contact_geometry"),
    })
}

/// A path point at `location` (frame of `body`, index `body_index`, m), with the
/// coordinate-dependent components `moving` (which replace those of `location`), placed in the
/// body's segment.
fn path_point(
    name: String,
    body_index: usize,
    body: &Body,
    location: Vector3<f64>,
    moving: Vec<MovingComponent>,
    condition: Condition,
) -> PathPoint {
    let in_segment = (body.pose_in_segment * Point2::new(location.x, location.y)).coords;
    PathPoint {
        name,
        body: body_index,
        location,
        moving,
        condition,
        segment: body.segment,
        body_rotation: body.pose_in_segment.rotation,
        in_segment,
        z_m: body.z_m + location.z,
    }
}

/// Sums the bodies of each segment into one rigid body (mass, centre of mass, I_zz about it).
fn lump_mass_properties(segments: &mut [Segment], bodies: &[Body]) {
    for (s, segment) in segments.iter_mut().enumerate() {
        let members: Vec<(f64, Vector2<f64>, f64)> = bodies
            .iter()
            .filter(|b| b.segment == Some(s))
            .map(|b| {
                let com = b.pose_in_segment * Point2::new(b.mass_center_m.x, b.mass_center_m.y);
                (b.mass_kg, com.coords, b.inertia_zz_kg_m2)
            })
            .collect();
        let mass: f64 = members.iter().map(|m| m.0).sum();
        let center = if mass > 0.0 {
            members.iter().map(|m| m.1 * m.0).sum::<Vector2<f64>>() / mass
        } else {
            Vector2::zeros()
        };
        segment.mass_kg = mass;
        segment.mass_center = center;
        segment.inertia_zz = members
            .iter()
            .map(|(m, c, i)| i + m * (c - center).norm_squared())
            .sum();
    }
}
