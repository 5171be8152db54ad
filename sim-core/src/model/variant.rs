//! Model variants as data: actuation, locked coordinates, mass and height scaling.
//!
//! A variant file is a TOML file with `extends = "<built-in name or path>"` and a `[variant]`
//! table, e.g. the study's locked-knee prosthesis:
//!
//! ```toml
//! extends = "torque"
//! [variant]
//! name = "gait9dof, torque-driven, right knee locked straight"
//! locked_coordinates = { knee_angle_r = 0.0 }
//! ```

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use super::ModelError;
use super::description::{
    Actuation, AxisFunction, ModelDescription, Motion, PdActuatorDescription,
};
use crate::actuation::{
    STUDY_ANKLE_KD_N_M_S_PER_RAD, STUDY_ANKLE_KP_N_M_PER_RAD, STUDY_KD_N_M_S_PER_RAD,
    STUDY_KP_N_M_PER_RAD, STUDY_MAX_TORQUE_N_M,
};

/// Changes applied to a base model, in this order: scaling, locking, actuation.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// New model name.
    #[serde(default)]
    pub name: Option<String>,
    /// Actuation: `torque` (PD actuators; the study's set is generated when the base lists
    /// none), `muscles`, or `passive` (no actuator, no muscle force).
    #[serde(default)]
    pub actuation: Option<Actuation>,
    /// Coordinates to lock, with the value to lock them at (rad or m).
    #[serde(default)]
    pub locked_coordinates: BTreeMap<String, f64>,
    /// Factor on every mass and inertia (inertia also scales with height²).
    #[serde(default)]
    pub mass_scale: Option<f64>,
    /// Factor on every length: body and joint geometry, contact spheres, muscle paths and
    /// fibre/tendon lengths, translational coordinates.
    #[serde(default)]
    pub height_scale: Option<f64>,
    /// Keep residual actuators (the study's pelvis-tilt actuator); default true.
    #[serde(default)]
    pub residual_actuators: Option<bool>,
}

impl Variant {
    /// Applies the variant to `description`; `origin` names the file in errors.
    pub fn apply(
        &self,
        mut description: ModelDescription,
        origin: &str,
    ) -> Result<ModelDescription, ModelError> {
        let invalid = |context: &str, reason: String| ModelError::Invalid {
            path: origin.to_string(),
            context: format!("variant {context}"),
            reason,
        };
        if let Some(name) = &self.name {
            description.name = name.clone();
        }
        let mass_scale = self.mass_scale.unwrap_or(1.0);
        let height_scale = self.height_scale.unwrap_or(1.0);
        for (key, factor) in [("mass_scale", mass_scale), ("height_scale", height_scale)] {
            if !(factor.is_finite() && factor > 0.0) {
                return Err(invalid(
                    key,
                    format!("must be a positive number, got {factor}"),
                ));
            }
        }
        if mass_scale != 1.0 || height_scale != 1.0 {
            scale(&mut description, mass_scale, height_scale)
                .map_err(|reason| invalid("height_scale", reason))?;
        }
        for (name, &value) in &self.locked_coordinates {
            let coordinate = description
                .joints
                .iter_mut()
                .flat_map(|j| j.coordinates.iter_mut())
                .find(|c| &c.name == name)
                .ok_or_else(|| {
                    invalid(
                        "locked_coordinates",
                        format!("coordinate '{name}' is not in the model"),
                    )
                })?;
            if !value.is_finite() {
                return Err(invalid(
                    "locked_coordinates",
                    format!("value for '{name}' must be finite"),
                ));
            }
            coordinate.locked = true;
            coordinate.default_value = value;
            coordinate.default_speed = 0.0;
        }
        if let Some(actuation) = self.actuation {
            description.default_actuation = actuation;
            if actuation == Actuation::Torque && description.pd_actuators.is_empty() {
                description.pd_actuators = study_pd_actuators(&description);
            }
        }
        if self.residual_actuators == Some(false) {
            description.pd_actuators.retain(|a| !a.residual);
        }
        let locked: BTreeSet<&str> = description
            .joints
            .iter()
            .flat_map(|j| &j.coordinates)
            .filter(|c| c.locked)
            .map(|c| c.name.as_str())
            .collect();
        description
            .pd_actuators
            .retain(|a| !locked.contains(a.coordinate.as_str()));
        Ok(description)
    }
}

/// The study's PD actuation for any planar gait model: every free rotational coordinate of a
/// joint below the root gets K_P 100 / K_D 5 N·m(·s)/rad (coordinates named `ankle…` 50 / 2),
/// 200 N·m; each free rotational coordinate of a joint on ground gets the same PD as a residual
/// actuator (the study's pelvis-tilt actuator). Gains: \[THESIS\], `model-params.toml`
/// `[thesis_controller]`.
pub fn study_pd_actuators(description: &ModelDescription) -> Vec<PdActuatorDescription> {
    let mut actuators = Vec::new();
    for joint in &description.joints {
        for c in joint
            .coordinates
            .iter()
            .filter(|c| c.motion == Motion::Rotational && !c.locked)
        {
            let ankle = c.name.starts_with("ankle");
            actuators.push(PdActuatorDescription {
                name: c.name.clone(),
                coordinate: c.name.clone(),
                kp_n_m_per_rad: if ankle {
                    STUDY_ANKLE_KP_N_M_PER_RAD
                } else {
                    STUDY_KP_N_M_PER_RAD
                },
                kd_n_m_s_per_rad: if ankle {
                    STUDY_ANKLE_KD_N_M_S_PER_RAD
                } else {
                    STUDY_KD_N_M_S_PER_RAD
                },
                max_torque_n_m: STUDY_MAX_TORQUE_N_M,
                residual: joint.parent == "ground",
            });
        }
    }
    actuators
}

/// Scales masses by `m`, lengths by `h` and inertias by `m·h²`.
fn scale(description: &mut ModelDescription, m: f64, h: f64) -> Result<(), String> {
    let scale3 = |v: &mut [f64; 3]| v.iter_mut().for_each(|x| *x *= h);
    for body in &mut description.bodies {
        body.mass_kg *= m;
        body.inertia_zz_kg_m2 *= m * h * h;
        scale3(&mut body.mass_center_m);
    }
    let mut length_splines = BTreeSet::new();
    let mut angle_splines = BTreeSet::new();
    let scale_length = |axis: &mut Option<AxisFunction>, splines: &mut BTreeSet<String>| {
        if let Some(axis) = axis {
            if let Some(c) = axis.constant.as_mut() {
                *c *= h;
            }
            if let Some(l) = axis.linear.as_mut() {
                l.iter_mut().for_each(|x| *x *= h);
            }
            if let Some(s) = &axis.spline {
                splines.insert(s.clone());
            }
        }
    };
    for joint in &mut description.joints {
        scale3(&mut joint.location_in_parent_m);
        scale3(&mut joint.location_in_child_m);
        joint.translation_z_m *= h;
        scale_length(&mut joint.translation_x, &mut length_splines);
        scale_length(&mut joint.translation_y, &mut length_splines);
        if let Some(s) = joint.rotation.as_ref().and_then(|r| r.spline.clone()) {
            angle_splines.insert(s);
        }
        for c in joint
            .coordinates
            .iter_mut()
            .filter(|c| c.motion == Motion::Translational)
        {
            c.range.iter_mut().for_each(|x| *x *= h);
            c.default_value *= h;
            c.default_speed *= h;
        }
    }
    for muscle in &mut description.muscles {
        muscle.optimal_fiber_length_m *= h;
        muscle.tendon_slack_length_m *= h;
        for point in &mut muscle.path {
            scale3(&mut point.location_m);
            for axis in [
                &mut point.moving_x,
                &mut point.moving_y,
                &mut point.moving_z,
            ] {
                scale_length(axis, &mut length_splines);
            }
        }
    }
    if let Some(shared) = length_splines.intersection(&angle_splines).next() {
        return Err(format!(
            "spline '{shared}' drives both a rotation and a translation and cannot be scaled"
        ));
    }
    for name in &length_splines {
        if let Some(spline) = description.splines.get_mut(name) {
            spline.y.iter_mut().for_each(|y| *y *= h);
        }
    }
    for geometry in &mut description.contact_geometry {
        scale3(&mut geometry.location_m);
        if let Some(r) = geometry.radius_m.as_mut() {
            *r *= h;
        }
    }
    Ok(())
}
