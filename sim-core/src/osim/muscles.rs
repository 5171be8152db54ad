//! Muscles and their paths (kept in the description; their dynamics come with sim-core part 2).

use std::collections::BTreeMap;

use super::dom::Element;
use super::joints::{RawFunction, to_axis_function};
use super::{Format, Reader, body_of_path};
use crate::model::ModelError;
use crate::model::description::{MuscleDescription, MuscleModel, PathPointDescription, SplineData};

/// Properties read into named fields; every other numeric property is kept by name.
const MAIN_PROPERTIES: &[&str] = &[
    "max_isometric_force",
    "optimal_fiber_length",
    "tendon_slack_length",
    "pennation_angle_at_optimal",
    "max_contraction_velocity",
    "activation_time_constant",
    "deactivation_time_constant",
];

/// Properties with no bearing on the dynamics.
const NON_DYNAMIC: &[&str] = &[
    "isDisabled",
    "appliesForce",
    "min_control",
    "max_control",
    "optimal_force",
];

impl Reader<'_> {
    pub(super) fn muscle(
        &self,
        muscle: &Element,
        splines: &mut BTreeMap<String, SplineData>,
    ) -> Result<MuscleDescription, ModelError> {
        let model = match muscle.name.as_str() {
            "Thelen2003Muscle" => MuscleModel::Thelen2003,
            _ => MuscleModel::Millard2012Equilibrium,
        };
        let path = muscle
            .child("GeometryPath")
            .ok_or_else(|| self.bad(muscle, "GeometryPath", "is missing"))?;
        if let Some(wrap) = path.set_objects("PathWrapSet").first() {
            return Err(self.unsupported(
                wrap,
                format!(
                    "path wrapping (muscle '{}') is not supported",
                    muscle.object_name()
                ),
            ));
        }
        let mut points = Vec::new();
        for point in path.set_objects("PathPointSet") {
            points.push(self.path_point(muscle.object_name(), point, splines)?);
        }
        if points.len() < 2 {
            return Err(self.bad(
                muscle,
                "GeometryPath",
                format!("needs at least 2 path points, found {}", points.len()),
            ));
        }
        let mut properties = BTreeMap::new();
        self.collect_properties(muscle, "", &mut properties);
        // Millard's activation dynamics may be nested (OpenSim 3.3 `MuscleFirstOrderActivationDynamicModel`).
        let time_constant = |name: &str, default: f64| -> Result<f64, ModelError> {
            match muscle.child(name) {
                Some(_) => self.f64(muscle, name),
                None => Ok(properties
                    .get(&format!("MuscleFirstOrderActivationDynamicModel.{name}"))
                    .copied()
                    .unwrap_or(default)),
            }
        };
        Ok(MuscleDescription {
            name: muscle.object_name().to_string(),
            model,
            max_isometric_force_n: self.f64(muscle, "max_isometric_force")?,
            optimal_fiber_length_m: self.f64(muscle, "optimal_fiber_length")?,
            tendon_slack_length_m: self.f64(muscle, "tendon_slack_length")?,
            pennation_angle_at_optimal_rad: self.f64_or(
                muscle,
                "pennation_angle_at_optimal",
                0.0,
            )?,
            max_contraction_velocity_lopt_per_s: self.f64_or(
                muscle,
                "max_contraction_velocity",
                10.0,
            )?,
            // OpenSim's defaults for both muscle models.
            activation_time_constant_s: time_constant("activation_time_constant", 0.01)?,
            deactivation_time_constant_s: time_constant("deactivation_time_constant", 0.04)?,
            properties,
            path: points,
        })
    }

    /// Numeric leaf properties, nested curve parameters as `Curve.property`.
    fn collect_properties(&self, element: &Element, prefix: &str, out: &mut BTreeMap<String, f64>) {
        for child in &element.children {
            if child.name == "GeometryPath"
                || (prefix.is_empty()
                    && (MAIN_PROPERTIES.contains(&child.name.as_str())
                        || NON_DYNAMIC.contains(&child.name.as_str())))
            {
                continue;
            }
            if child.children.is_empty() {
                let value = match child.text.as_str() {
                    "true" => Some(1.0),
                    "false" => Some(0.0),
                    text => text.parse::<f64>().ok(),
                };
                if let Some(value) = value {
                    out.insert(format!("{prefix}{}", child.name), value);
                }
            } else {
                self.collect_properties(child, &format!("{prefix}{}.", child.name), out);
            }
        }
    }

    fn path_point(
        &self,
        muscle: &str,
        point: &Element,
        splines: &mut BTreeMap<String, SplineData>,
    ) -> Result<PathPointDescription, ModelError> {
        let body_field = match self.format {
            Format::V3 => "body",
            Format::V4 => "socket_parent_frame",
        };
        let body = point
            .child_text(body_field)
            .map(|p| body_of_path(p).to_string())
            .ok_or_else(|| self.bad(point, body_field, "is missing"))?;
        let mut description = PathPointDescription {
            name: point.object_name().to_string(),
            body,
            location_m: self.vec3_or(point, "location", [0.0; 3])?,
            active_range: None,
            coordinate: None,
            moving_x: None,
            moving_y: None,
            moving_z: None,
        };
        match point.name.as_str() {
            "PathPoint" => {}
            "ConditionalPathPoint" => {
                let field = if self.format == Format::V3 {
                    "coordinate"
                } else {
                    "socket_coordinate"
                };
                description.coordinate = Some(
                    point
                        .child_text(field)
                        .map(|c| body_of_path(c).to_string())
                        .ok_or_else(|| self.bad(point, field, "is missing"))?,
                );
                description.active_range = Some(
                    self.vec_n::<2>(point, "range")?
                        .ok_or_else(|| self.bad(point, "range", "is missing"))?,
                );
            }
            "MovingPathPoint" => {
                for axis in ["x", "y", "z"] {
                    let coordinate_field = if self.format == Format::V3 {
                        format!("{axis}_coordinate")
                    } else {
                        format!("socket_{axis}_coordinate")
                    };
                    let Some(function) = point
                        .child(&format!("{axis}_location"))
                        .and_then(|l| l.children.first())
                    else {
                        continue;
                    };
                    let function = self.function(function)?;
                    let coordinate = point
                        .child_text(&coordinate_field)
                        .map(|c| body_of_path(c).to_string());
                    let spline_name = format!("{muscle}_{}_{axis}", point.object_name());
                    let axis_function = match (coordinate, function) {
                        (_, RawFunction::Constant(v)) => {
                            to_axis_function(&spline_name, v, None, splines)
                        }
                        (Some(c), f) => to_axis_function(&spline_name, 0.0, Some((c, f)), splines),
                        (None, _) => return Err(self.bad(point, &coordinate_field, "is missing")),
                    };
                    match axis {
                        "x" => description.moving_x = axis_function,
                        "y" => description.moving_y = axis_function,
                        _ => description.moving_z = axis_function,
                    }
                }
            }
            other => {
                return Err(
                    self.unsupported(point, format!("path point type {other} is not supported"))
                );
            }
        }
        Ok(description)
    }
}
