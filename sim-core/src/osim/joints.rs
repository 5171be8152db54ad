//! Bodies, joints and coordinates.

use std::collections::HashMap;

use super::dom::Element;
use super::{Format, PLANAR_TOLERANCE, Reader, body_of_path};
use crate::model::description::{
    AxisFunction, BodyDescription, CoordinateDescription, JointDescription, Motion, SplineData,
};
use crate::model::{ModelDescription, ModelError};

/// Joint types that turn about more than one axis.
const SPATIAL_JOINTS: &[&str] = &[
    "BallJoint",
    "FreeJoint",
    "GimbalJoint",
    "UniversalJoint",
    "EllipsoidJoint",
    "ScapulothoracicJoint",
    "ConstantCurvatureJoint",
];

/// A joint as found in either format, before conversion.
struct RawJoint<'e> {
    element: &'e Element,
    parent: String,
    child: String,
    location_in_parent: [f64; 3],
    orientation_in_parent: f64,
    location_in_child: [f64; 3],
    orientation_in_child: f64,
    coordinates: Vec<&'e Element>,
}

/// A transform-axis function read from the file.
#[derive(Clone)]
pub(super) enum RawFunction {
    Constant(f64),
    Linear(f64, f64),
    Spline(Vec<f64>, Vec<f64>),
}

impl RawFunction {
    fn scaled(self, factor: f64) -> Self {
        match self {
            Self::Constant(v) => Self::Constant(v * factor),
            Self::Linear(a, b) => Self::Linear(a * factor, b * factor),
            Self::Spline(x, y) => Self::Spline(x, y.into_iter().map(|v| v * factor).collect()),
        }
    }
}

/// One axis of a joint being assembled: a constant plus at most one coordinate function.
#[derive(Default)]
struct AxisSum {
    constant: f64,
    function: Option<(String, RawFunction)>,
}

/// A CustomJoint's transform axes summed by the planar axis they lie along: rotation about z
/// (rad), translations along x, y (m) and the constant z offset (m).
#[derive(Default)]
struct PlanarAxes {
    rotation: AxisSum,
    x: AxisSum,
    y: AxisSum,
    z: AxisSum,
}

impl Reader<'_> {
    pub(super) fn bodies_and_joints(
        &self,
        model: &Element,
        description: &mut ModelDescription,
    ) -> Result<(), ModelError> {
        let mut raw_joints = Vec::new();
        for body in model.set_objects("BodySet") {
            let name = body.object_name();
            if name == "ground" {
                continue;
            }
            let inertia_zz = match self.format {
                Format::V3 => self.f64_or(body, "inertia_zz", 0.0)?,
                Format::V4 => self
                    .vec_n::<6>(body, "inertia")?
                    .map(|i| i[2])
                    .unwrap_or(0.0),
            };
            description.bodies.push(BodyDescription {
                name: name.to_string(),
                mass_kg: self.f64_or(body, "mass", 0.0)?,
                mass_center_m: self.vec3_or(body, "mass_center", [0.0; 3])?,
                inertia_zz_kg_m2: inertia_zz,
            });
            if self.format == Format::V3
                && let Some(joint) = body.child("Joint").and_then(|j| j.children.first())
            {
                raw_joints.push(self.raw_joint_v3(joint, name)?);
            }
        }
        if self.format == Format::V4 {
            for joint in model.set_objects("JointSet") {
                raw_joints.push(self.raw_joint_v4(joint)?);
            }
        }
        let mut names: HashMap<String, usize> = HashMap::new();
        for raw in raw_joints {
            let mut joint = self.convert_joint(raw, &mut description.splines)?;
            // OpenSim renames repeated joint names on load (`back`, `back_0`, …); so do we.
            if let Some(count) = names.get_mut(&joint.name) {
                let renamed = format!("{}_{}", joint.name, *count - 1);
                *count += 1;
                joint.name = renamed;
            } else {
                names.insert(joint.name.clone(), 1);
            }
            description.joints.push(joint);
        }
        Ok(())
    }

    fn raw_joint_v3<'e>(
        &self,
        joint: &'e Element,
        child: &str,
    ) -> Result<RawJoint<'e>, ModelError> {
        if self.bool_or(joint, "reverse", false)? {
            return Err(self.unsupported(joint, "reversed joints are not supported"));
        }
        Ok(RawJoint {
            element: joint,
            parent: joint.child_text("parent_body").unwrap_or("").to_string(),
            child: child.to_string(),
            location_in_parent: self.vec3_or(joint, "location_in_parent", [0.0; 3])?,
            orientation_in_parent: self.planar_orientation(joint, "orientation_in_parent")?,
            location_in_child: self.vec3_or(joint, "location", [0.0; 3])?,
            orientation_in_child: self.planar_orientation(joint, "orientation")?,
            coordinates: joint.set_objects("CoordinateSet").iter().collect(),
        })
    }

    fn raw_joint_v4<'e>(&self, joint: &'e Element) -> Result<RawJoint<'e>, ModelError> {
        let frame = |socket: &str| -> Result<(String, [f64; 3], f64), ModelError> {
            let target = joint
                .child_text(socket)
                .ok_or_else(|| self.bad(joint, socket, "is missing"))?;
            let offsets = joint
                .child("frames")
                .map(|f| f.children.as_slice())
                .unwrap_or(&[]);
            match offsets.iter().find(|f| f.object_name() == target) {
                Some(offset) => {
                    if offset.name != "PhysicalOffsetFrame" {
                        return Err(self.unsupported(
                            offset,
                            "only PhysicalOffsetFrame joint frames are supported",
                        ));
                    }
                    let parent = offset.child_text("socket_parent").unwrap_or("");
                    if offsets
                        .iter()
                        .any(|f| f.object_name() == body_of_path(parent))
                    {
                        return Err(self.unsupported(
                            offset,
                            "offset frames attached to other offset frames are not supported",
                        ));
                    }
                    Ok((
                        body_of_path(parent).to_string(),
                        self.vec3_or(offset, "translation", [0.0; 3])?,
                        self.planar_orientation(offset, "orientation")?,
                    ))
                }
                None => Ok((body_of_path(target).to_string(), [0.0; 3], 0.0)),
            }
        };
        let (parent, location_in_parent, orientation_in_parent) = frame("socket_parent_frame")?;
        let (child, location_in_child, orientation_in_child) = frame("socket_child_frame")?;
        Ok(RawJoint {
            element: joint,
            parent,
            child,
            location_in_parent,
            orientation_in_parent,
            location_in_child,
            orientation_in_child,
            coordinates: joint
                .child("coordinates")
                .map(|c| c.children.iter().collect())
                .unwrap_or_default(),
        })
    }

    /// A joint of any supported OpenSim type as a planar joint description; CustomJoint
    /// splines are added to `splines`.
    fn convert_joint(
        &self,
        raw: RawJoint<'_>,
        splines: &mut std::collections::BTreeMap<String, SplineData>,
    ) -> Result<JointDescription, ModelError> {
        let element = raw.element;
        let coordinate_names: Vec<String> = raw
            .coordinates
            .iter()
            .map(|c| c.object_name().to_string())
            .collect();
        let mut joint = JointDescription {
            name: element.object_name().to_string(),
            parent: raw.parent,
            child: raw.child,
            location_in_parent_m: raw.location_in_parent,
            orientation_in_parent_rad: raw.orientation_in_parent,
            location_in_child_m: raw.location_in_child,
            orientation_in_child_rad: raw.orientation_in_child,
            coordinates: Vec::new(),
            rotation: None,
            translation_x: None,
            translation_y: None,
            translation_z_m: 0.0,
        };
        let rotational = self.joint_axes(element, &coordinate_names, &mut joint, splines)?;
        for coordinate in &raw.coordinates {
            joint
                .coordinates
                .push(self.coordinate(coordinate, rotational.contains(&coordinate.object_name()))?);
        }
        Ok(joint)
    }

    /// Sets the rotation and translation axes of `joint` by its OpenSim type (`element`'s name)
    /// from its coordinates `coordinate_names`; returns the coordinates that rotate.
    fn joint_axes<'c>(
        &self,
        element: &Element,
        coordinate_names: &'c [String],
        joint: &mut JointDescription,
        splines: &mut std::collections::BTreeMap<String, SplineData>,
    ) -> Result<Vec<&'c str>, ModelError> {
        let kind = element.name.as_str();
        let expect_coordinates = |n: usize| -> Result<(), ModelError> {
            if coordinate_names.len() != n {
                return Err(self.bad(
                    element,
                    "coordinates",
                    format!(
                        "a {kind} has {n} coordinate(s), found {}",
                        coordinate_names.len()
                    ),
                ));
            }
            Ok(())
        };
        let identity = |c: &str| {
            Some(AxisFunction {
                coordinate: Some(c.to_string()),
                ..AxisFunction::default()
            })
        };
        let mut rotational: Vec<&str> = Vec::new();
        match kind {
            "WeldJoint" => expect_coordinates(0)?,
            "PinJoint" => {
                expect_coordinates(1)?;
                joint.rotation = identity(&coordinate_names[0]);
                rotational.push(&coordinate_names[0]);
            }
            "SliderJoint" => {
                expect_coordinates(1)?;
                joint.translation_x = identity(&coordinate_names[0]);
            }
            "PlanarJoint" => {
                expect_coordinates(3)?;
                joint.rotation = identity(&coordinate_names[0]);
                joint.translation_x = identity(&coordinate_names[1]);
                joint.translation_y = identity(&coordinate_names[2]);
                rotational.push(&coordinate_names[0]);
            }
            "CustomJoint" => {
                let transform = element
                    .child("SpatialTransform")
                    .ok_or_else(|| self.bad(element, "SpatialTransform", "is missing"))?;
                rotational =
                    self.spatial_transform(element, transform, coordinate_names, joint, splines)?;
            }
            spatial if SPATIAL_JOINTS.contains(&spatial) => {
                return Err(self.unsupported(element, format!("a {spatial} rotates about more than one axis, which a planar model cannot; supported: WeldJoint, PinJoint, SliderJoint, PlanarJoint, CustomJoint")));
            }
            other => {
                return Err(self.unsupported(element, format!("unknown joint type {other}; supported: WeldJoint, PinJoint, SliderJoint, PlanarJoint, CustomJoint")));
            }
        }
        Ok(rotational)
    }

    fn coordinate(
        &self,
        element: &Element,
        drives_rotation: bool,
    ) -> Result<CoordinateDescription, ModelError> {
        if self.bool_or(element, "prescribed", false)? {
            return Err(self.unsupported(element, "prescribed coordinates are not supported"));
        }
        let motion = match element.child_text("motion_type") {
            Some("rotational") => Motion::Rotational,
            Some("translational") => Motion::Translational,
            Some("coupled") => {
                return Err(self.unsupported(element, "coupled coordinates are not supported"));
            }
            _ if drives_rotation => Motion::Rotational,
            _ => Motion::Translational,
        };
        let range = self
            .vec_n::<2>(element, "range")?
            .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
        Ok(CoordinateDescription {
            name: element.object_name().to_string(),
            motion,
            range,
            default_value: self.f64_or(element, "default_value", 0.0)?,
            default_speed: self.f64_or(element, "default_speed_value", 0.0)?,
            locked: self.bool_or(element, "locked", false)?,
        })
    }

    /// Converts a CustomJoint's six transform axes; returns the coordinates that rotate.
    fn spatial_transform<'c>(
        &self,
        joint_element: &Element,
        transform: &Element,
        coordinates: &'c [String],
        joint: &mut JointDescription,
        splines: &mut std::collections::BTreeMap<String, SplineData>,
    ) -> Result<Vec<&'c str>, ModelError> {
        let mut axes = PlanarAxes::default();
        let mut rotational = Vec::new();
        for axis in transform
            .children
            .iter()
            .filter(|c| c.name == "TransformAxis")
        {
            let coordinate = self.axis_coordinate(joint_element, axis, coordinates)?;
            let function = self.axis_function(joint_element, axis, coordinate.is_some())?;
            let rotates =
                self.add_transform_axis(joint_element, axis, coordinate, function, &mut axes)?;
            if rotates
                && let Some(c) = coordinate
                && let Some(own) = coordinates.iter().find(|own| own.as_str() == c)
            {
                rotational.push(own.as_str());
            }
        }
        let joint_name = joint.name.clone();
        joint.rotation = finish_axis(&joint_name, "rotation", axes.rotation, splines);
        joint.translation_x = finish_axis(&joint_name, "translation_x", axes.x, splines);
        joint.translation_y = finish_axis(&joint_name, "translation_y", axes.y, splines);
        joint.translation_z_m = axes.z.constant;
        Ok(rotational)
    }

    /// The coordinate a TransformAxis depends on (at most one, owned by the joint), if any.
    fn axis_coordinate<'e>(
        &self,
        joint_element: &Element,
        axis: &'e Element,
        coordinates: &[String],
    ) -> Result<Option<&'e str>, ModelError> {
        let axis_name = axis.object_name();
        let names: Vec<&str> = axis
            .child_text("coordinates")
            .unwrap_or("")
            .split_whitespace()
            .collect();
        if names.len() > 1 {
            return Err(self.unsupported(
                joint_element,
                format!(
                    "{axis_name} depends on {} coordinates; one is supported",
                    names.len()
                ),
            ));
        }
        let coordinate = names.first().copied();
        if let Some(c) = coordinate
            && !coordinates.iter().any(|own| own == c)
        {
            return Err(self.bad(
                joint_element,
                "SpatialTransform",
                format!("{axis_name} uses coordinate '{c}', which the joint does not own"),
            ));
        }
        Ok(coordinate)
    }

    /// Adds one TransformAxis to the planar axis it lies along: a rotation about z, or a
    /// translation along x, y or (constant only) z. Returns whether it is a rotation; an axis
    /// whose function is the constant 0 adds nothing.
    fn add_transform_axis(
        &self,
        joint_element: &Element,
        axis: &Element,
        coordinate: Option<&str>,
        function: RawFunction,
        axes: &mut PlanarAxes,
    ) -> Result<bool, ModelError> {
        let axis_name = axis.object_name();
        let [ax, ay, az] = self.vec3_or(axis, "axis", [0.0; 3])?;
        let norm = (ax * ax + ay * ay + az * az).sqrt();
        let is_zero = matches!(function, RawFunction::Constant(v) if v == 0.0);
        if is_zero {
            return Ok(false);
        }
        if norm == 0.0 {
            return Err(self.bad(axis, "axis", "must not be the zero vector"));
        }
        let (ux, uy, uz) = (ax / norm, ay / norm, az / norm);
        let along = |c: f64| (c.abs() - 1.0).abs() <= PLANAR_TOLERANCE;
        let constant = matches!(function, RawFunction::Constant(_));
        if axis_name.starts_with("rotation") {
            if !along(uz) {
                return Err(self.non_planar(joint_element, format!("{axis_name} turns about ({ax} {ay} {az}){}; only rotations about z are planar", coordinate.map(|c| format!(" with coordinate '{c}'")).unwrap_or_default())));
            }
            self.add_to_axis(
                joint_element,
                axis_name,
                &mut axes.rotation,
                coordinate,
                function.scaled(uz.signum()),
            )?;
            return Ok(true);
        }
        if along(ux) {
            self.add_to_axis(
                joint_element,
                axis_name,
                &mut axes.x,
                coordinate,
                function.scaled(ux.signum()),
            )?;
        } else if along(uy) {
            self.add_to_axis(
                joint_element,
                axis_name,
                &mut axes.y,
                coordinate,
                function.scaled(uy.signum()),
            )?;
        } else if along(uz) {
            if !constant {
                return Err(self.non_planar(
                    joint_element,
                    format!("{axis_name} translates along z as a function of a coordinate"),
                ));
            }
            self.add_to_axis(
                joint_element,
                axis_name,
                &mut axes.z,
                None,
                function.scaled(uz.signum()),
            )?;
        } else {
            return Err(self.unsupported(joint_element, format!("{axis_name} translates along ({ax} {ay} {az}); only x, y and z axes are supported")));
        }
        Ok(false)
    }

    fn add_to_axis(
        &self,
        joint: &Element,
        axis_name: &str,
        sum: &mut AxisSum,
        coordinate: Option<&str>,
        function: RawFunction,
    ) -> Result<(), ModelError> {
        match (coordinate, function) {
            (None, RawFunction::Constant(v)) => sum.constant += v,
            (None, _) => {
                return Err(self.bad(
                    joint,
                    "SpatialTransform",
                    format!("{axis_name} has a non-constant function but no coordinate"),
                ));
            }
            (Some(c), f) => {
                if sum.function.is_some() {
                    return Err(self.unsupported(
                        joint,
                        format!("{axis_name}: two coordinate functions act along the same axis"),
                    ));
                }
                sum.function = Some((c.to_string(), f));
            }
        }
        Ok(())
    }

    fn axis_function(
        &self,
        joint: &Element,
        axis: &Element,
        has_coordinate: bool,
    ) -> Result<RawFunction, ModelError> {
        let function = match self.format {
            Format::V3 => axis.child("function").and_then(|f| f.children.first()),
            Format::V4 => axis
                .children
                .iter()
                .find(|c| c.attribute("name") == Some("function")),
        };
        let Some(function) = function else {
            return if has_coordinate {
                Err(self.bad(
                    joint,
                    "SpatialTransform",
                    format!("{} has a coordinate but no function", axis.object_name()),
                ))
            } else {
                Ok(RawFunction::Constant(0.0))
            };
        };
        self.function(function)
    }

    /// Reads a one-argument function element.
    pub(super) fn function(&self, function: &Element) -> Result<RawFunction, ModelError> {
        match function.name.as_str() {
            "Constant" => Ok(RawFunction::Constant(self.f64_or(function, "value", 0.0)?)),
            "LinearFunction" => {
                let c = self.vec_n::<2>(function, "coefficients")?.unwrap_or([1.0, 0.0]);
                Ok(RawFunction::Linear(c[0], c[1]))
            }
            "SimmSpline" => {
                let x = self.numbers(function, "x")?.unwrap_or_default();
                let y = self.numbers(function, "y")?.unwrap_or_default();
                crate::math::SimmSpline::new(&x, &y).map_err(|e| self.bad(function, "x", e.to_string()))?;
                Ok(RawFunction::Spline(x, y))
            }
            other => Err(self.unsupported(function, format!("function type {other} is not supported; use Constant, LinearFunction or SimmSpline"))),
        }
    }
}

/// Folds an axis sum into the description's form, registering spline knots under
/// `<joint>_<axis>`.
fn finish_axis(
    joint: &str,
    axis: &str,
    sum: AxisSum,
    splines: &mut std::collections::BTreeMap<String, SplineData>,
) -> Option<AxisFunction> {
    to_axis_function(
        &format!("{joint}_{axis}"),
        sum.constant,
        sum.function,
        splines,
    )
}

/// `constant + f(coordinate)` as an [`AxisFunction`]; `None` when identically zero.
pub(super) fn to_axis_function(
    spline_name: &str,
    constant: f64,
    function: Option<(String, RawFunction)>,
    splines: &mut std::collections::BTreeMap<String, SplineData>,
) -> Option<AxisFunction> {
    match function {
        None if constant == 0.0 => None,
        None => Some(AxisFunction {
            constant: Some(constant),
            ..AxisFunction::default()
        }),
        Some((_, RawFunction::Constant(v))) => Some(AxisFunction {
            constant: Some(constant + v),
            ..AxisFunction::default()
        }),
        Some((coordinate, RawFunction::Linear(slope, intercept))) => Some(AxisFunction {
            coordinate: Some(coordinate),
            linear: Some([slope, intercept + constant]),
            ..AxisFunction::default()
        }),
        Some((coordinate, RawFunction::Spline(x, y))) => {
            splines.insert(
                spline_name.to_string(),
                SplineData {
                    x,
                    y: y.into_iter().map(|v| v + constant).collect(),
                },
            );
            Some(AxisFunction {
                coordinate: Some(coordinate),
                spline: Some(spline_name.to_string()),
                ..AxisFunction::default()
            })
        }
    }
}
