//! Model variants as data: removed muscles and actuators, body mass overrides, added passive
//! forces, actuation, locked coordinates, mass and height scaling.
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
//!
//! or a transtibial amputation with a passive prosthetic ankle (the built-in `transtibial`,
//! `models/gait9dof_transtibial.toml`):
//!
//! ```toml
//! extends = "default"
//! [variant]
//! remove_muscles = ["gastroc_r", "soleus_r", "tib_ant_r"]
//! remove_pd_actuators = ["ankle_angle_r"]
//! body_overrides.tibia_r = { mass_kg = 1.85375, inertia_zz_kg_m2 = 0.02555 }
//! [[variant.add_spring_generalized_forces]]
//! name = "ankleSpring"
//! coordinate = "ankle_angle_r"
//! stiffness = 225.0
//! rest_length = 0.0
//! viscosity = 1.0
//! ```

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use super::ModelError;
use super::description::{
    Actuation, AxisFunction, CoordinateLimitDescription, ModelDescription, Motion,
    PdActuatorDescription, SpringDescription,
};
use crate::actuation::{
    STUDY_ANKLE_KD_N_M_S_PER_RAD, STUDY_ANKLE_KP_N_M_PER_RAD, STUDY_KD_N_M_S_PER_RAD,
    STUDY_KP_N_M_PER_RAD, STUDY_MAX_TORQUE_N_M,
};

/// Changes applied to a base model, in this order: the model edits (removed muscles and PD
/// actuators, body overrides, added passive forces), then scaling, locking, actuation. The edits
/// come first, so that a variant that scales or locks a model behaves the same whether the edits
/// are in its own table or in the model it extends.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// New model name.
    #[serde(default)]
    pub name: Option<String>,
    /// Muscles to remove, by name (e.g. a transtibial amputation's `gastroc_r`, `soleus_r`,
    /// `tib_ant_r`); each must be a muscle of the base model.
    #[serde(default)]
    pub remove_muscles: Vec<String>,
    /// PD actuators to remove, by name (e.g. `ankle_angle_r` of a passive prosthetic ankle, so
    /// that the torque actuation leaves it passive too); each must be in the base model.
    #[serde(default)]
    pub remove_pd_actuators: Vec<String>,
    /// New mass properties of bodies, by body name (e.g. a prosthetic shank and foot); fields left
    /// out keep the base model's values.
    #[serde(default)]
    pub body_overrides: BTreeMap<String, BodyOverride>,
    /// OpenSim `SpringGeneralizedForce`s to add (e.g. a prosthetic ankle's spring), SI units.
    #[serde(default)]
    pub add_spring_generalized_forces: Vec<SpringDescription>,
    /// OpenSim `CoordinateLimitForce`s to add (e.g. a prosthetic ankle's stops), SI units (rad,
    /// N·m/rad, N·m·s/rad; not OpenSim's degrees).
    #[serde(default)]
    pub add_coordinate_limit_forces: Vec<CoordinateLimitDescription>,
    /// Actuation: `torque` (PD actuators; the study's set is generated when the base lists
    /// none), `muscles`, or `passive` (no actuator, no muscle force).
    #[serde(default)]
    pub actuation: Option<Actuation>,
    /// Coordinates to lock, with the value to lock them at (rad or m).
    #[serde(default)]
    pub locked_coordinates: BTreeMap<String, f64>,
    /// Factor on every body mass and inertia (inertia also scales with height²). Muscle
    /// strengths (`max_isometric_force_n`), limit and spring stiffnesses, PD gains and contact
    /// stiffness are not scaled: like OpenSim's ScaleTool, which leaves F_max unchanged.
    #[serde(default)]
    pub mass_scale: Option<f64>,
    /// Factor on every length: body and joint geometry, contact spheres, muscle path points,
    /// optimal fibre and tendon slack lengths, translational coordinates. Every muscle path
    /// length then scales by the factor too, and l_opt and l_s with it, as OpenSim's ScaleTool
    /// scales them for a uniform scale. Angles, and so rotational limits and springs, are
    /// unchanged.
    #[serde(default)]
    pub height_scale: Option<f64>,
    /// Keep residual actuators (the study's pelvis-tilt actuator); default true.
    #[serde(default)]
    pub residual_actuators: Option<bool>,
}

/// New mass properties of one body; a field left out keeps the base model's value.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyOverride {
    /// Mass, kg (≥ 0; 0 leaves a massless frame, e.g. for contact spheres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_kg: Option<f64>,
    /// Centre of mass in the body frame, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_center_m: Option<[f64; 3]>,
    /// Moment of inertia about the z axis through the centre of mass, kg·m² (≥ 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_zz_kg_m2: Option<f64>,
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
        remove_named(
            &mut description.muscles,
            &self.remove_muscles,
            "muscle",
            |m| &m.name,
        )
        .map_err(|reason| invalid("remove_muscles", reason))?;
        remove_named(
            &mut description.pd_actuators,
            &self.remove_pd_actuators,
            "PD actuator",
            |a| &a.name,
        )
        .map_err(|reason| invalid("remove_pd_actuators", reason))?;
        for (name, values) in &self.body_overrides {
            override_body(&mut description, name, values)
                .map_err(|reason| invalid(&format!("body_overrides.{name}"), reason))?;
        }
        self.add_passive_forces(&mut description, &invalid)?;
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
        self.lock_coordinates(&mut description, &invalid)?;
        self.select_actuators(&mut description);
        Ok(description)
    }

    /// Locks the coordinates of `locked_coordinates` at their values (rad or m), at rest.
    fn lock_coordinates(
        &self,
        description: &mut ModelDescription,
        invalid: &impl Fn(&str, String) -> ModelError,
    ) -> Result<(), ModelError> {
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
        Ok(())
    }

    /// Sets the actuation and its PD actuators: the study's when a torque actuation has none,
    /// without residual actuators if asked, and none on a locked coordinate.
    fn select_actuators(&self, description: &mut ModelDescription) {
        if let Some(actuation) = self.actuation {
            description.default_actuation = actuation;
            if actuation == Actuation::Torque && description.pd_actuators.is_empty() {
                description.pd_actuators = study_pd_actuators(description);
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
    }

    /// Appends the added springs and limit forces after checking that each names an existing
    /// coordinate, no force of the model has its name, and its values are usable.
    fn add_passive_forces(
        &self,
        description: &mut ModelDescription,
        invalid: &impl Fn(&str, String) -> ModelError,
    ) -> Result<(), ModelError> {
        let mut targets = PassiveForceTargets::of(description);
        for spring in &self.add_spring_generalized_forces {
            let context = targets.check(
                "add_spring_generalized_forces",
                &spring.name,
                &spring.coordinate,
                invalid,
            )?;
            if ![spring.stiffness, spring.rest_length, spring.viscosity]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(invalid(
                    &context,
                    "stiffness, rest_length and viscosity must be finite".into(),
                ));
            }
            description.spring_generalized_forces.push(spring.clone());
        }
        for limit in &self.add_coordinate_limit_forces {
            let context = targets.check(
                "add_coordinate_limit_forces",
                &limit.name,
                &limit.coordinate,
                invalid,
            )?;
            let non_negative = [
                limit.upper_stiffness,
                limit.lower_stiffness,
                limit.damping,
                limit.transition,
            ];
            if !(non_negative.iter().all(|v| v.is_finite() && *v >= 0.0)
                && limit.lower_limit.is_finite()
                && limit.upper_limit.is_finite()
                && limit.lower_limit <= limit.upper_limit)
            {
                return Err(invalid(
                    &context,
                    format!(
                        "expected finite lower_limit ≤ upper_limit (got {} and {}) and stiffnesses, damping and transition ≥ 0 (SI units: rad, N·m/rad, N·m·s/rad)",
                        limit.lower_limit, limit.upper_limit
                    ),
                ));
            }
            description.coordinate_limit_forces.push(limit.clone());
        }
        Ok(())
    }
}

/// What an added passive force may act on and be called: the model's coordinates and the
/// names its passive forces already use.
struct PassiveForceTargets {
    coordinates: Vec<String>,
    force_names: BTreeSet<String>,
}

impl PassiveForceTargets {
    /// The coordinates and passive-force names of `description`.
    fn of(description: &ModelDescription) -> Self {
        let coordinates: Vec<String> = description
            .joints
            .iter()
            .flat_map(|j| &j.coordinates)
            .map(|c| c.name.clone())
            .collect();
        let force_names: BTreeSet<String> = description
            .coordinate_limit_forces
            .iter()
            .map(|f| f.name.clone())
            .chain(
                description
                    .spring_generalized_forces
                    .iter()
                    .map(|f| f.name.clone()),
            )
            .collect();
        Self {
            coordinates,
            force_names,
        }
    }

    /// Takes the name `name` for a force listed under `key` on `coordinate`; refuses a name
    /// already used and an unknown coordinate. Returns the force's context for messages.
    fn check(
        &mut self,
        key: &str,
        name: &str,
        coordinate: &str,
        invalid: &impl Fn(&str, String) -> ModelError,
    ) -> Result<String, ModelError> {
        let context = format!("{key} '{name}'");
        if !self.force_names.insert(name.to_string()) {
            return Err(invalid(
                &context,
                format!("a passive force named '{name}' is already in the model"),
            ));
        }
        if !self.coordinates.iter().any(|c| c == coordinate) {
            return Err(invalid(
                &context,
                format!(
                    "coordinate '{coordinate}' is not in the model (expected one of: {})",
                    self.coordinates.join(", ")
                ),
            ));
        }
        Ok(context)
    }
}

/// Removes from `items` those named in `names` (`name_of` gives an item's name); every name must
/// be listed once and be in `items`. `kind` names the items in messages.
fn remove_named<T>(
    items: &mut Vec<T>,
    names: &[String],
    kind: &str,
    name_of: impl Fn(&T) -> &str,
) -> Result<(), String> {
    let mut removed = BTreeSet::new();
    for name in names {
        if !removed.insert(name.as_str()) {
            return Err(format!("{kind} '{name}' is listed twice"));
        }
        if !items.iter().any(|item| name_of(item) == name) {
            let valid: Vec<&str> = items.iter().map(&name_of).collect();
            return Err(if valid.is_empty() {
                format!("{kind} '{name}' is not in the model, which has none")
            } else {
                format!(
                    "{kind} '{name}' is not in the model (expected one of: {})",
                    valid.join(", ")
                )
            });
        }
    }
    items.retain(|item| !removed.contains(name_of(item)));
    Ok(())
}

/// Sets the mass properties of body `name` that `values` gives.
fn override_body(
    description: &mut ModelDescription,
    name: &str,
    values: &BodyOverride,
) -> Result<(), String> {
    let Some(body) = description.bodies.iter().position(|b| b.name == name) else {
        let valid: Vec<&str> = description.bodies.iter().map(|b| b.name.as_str()).collect();
        return Err(format!(
            "body '{name}' is not in the model (expected one of: {})",
            valid.join(", ")
        ));
    };
    let body = &mut description.bodies[body];
    if values == &BodyOverride::default() {
        return Err("sets nothing: give mass_kg, mass_center_m or inertia_zz_kg_m2".into());
    }
    let non_negative = |key: &str, value: f64| {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(format!("{key} must be a finite number ≥ 0, got {value}"))
        }
    };
    if let Some(mass) = values.mass_kg {
        body.mass_kg = non_negative("mass_kg", mass)?;
    }
    if let Some(inertia) = values.inertia_zz_kg_m2 {
        body.inertia_zz_kg_m2 = non_negative("inertia_zz_kg_m2", inertia)?;
    }
    if let Some(center) = values.mass_center_m {
        if !center.iter().all(|v| v.is_finite()) {
            return Err(format!("mass_center_m must be finite, got {center:?}"));
        }
        body.mass_center_m = center;
    }
    Ok(())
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
