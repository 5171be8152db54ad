//! Import of planar OpenSim models (`.osim`, OpenSim 3 and 4 document formats).
//!
//! Read: bodies; `WeldJoint`, `PinJoint`, `SliderJoint`, `PlanarJoint` and `CustomJoint` (with
//! `Constant`, `LinearFunction` and `SimmSpline` transform-axis functions, as in the coupled
//! planar knee); locked coordinates; `ContactSphere` and `ContactHalfSpace` with
//! `HuntCrossleyForce`; `CoordinateLimitForce`; `SpringGeneralizedForce`; and the muscles
//! (`Millard2012EquilibriumMuscle`, `Thelen2003Muscle`; `PathPoint`, `ConditionalPathPoint`,
//! `MovingPathPoint`). Non-dynamic parts (display geometry, markers, probes, controllers) are
//! skipped. Anything that would move out of the x–y plane, or that gait-rl cannot simulate, is
//! refused with an error naming the file, line, element, its name and the reason.
//!
//! Units are converted to SI where OpenSim uses degree-based ones (`CoordinateLimitForce`).

mod dom;
mod forces;
mod joints;
mod muscles;

use std::path::Path;

use crate::model::{ModelDescription, ModelError};
use dom::Element;

/// Reads an OpenSim model file into a model description.
pub fn import_file(path: &Path) -> Result<ModelDescription, ModelError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        path: origin.clone(),
        source,
    })?;
    import_str(&text, &origin)
}

/// Reads an OpenSim model document; `origin` names it in error messages.
pub fn import_str(text: &str, origin: &str) -> Result<ModelDescription, ModelError> {
    let root = dom::parse(text).map_err(|(line, message)| ModelError::Xml {
        path: origin.to_string(),
        line,
        message,
    })?;
    let not_a_model = |reason: &str| ModelError::NotAModel {
        path: origin.to_string(),
        reason: reason.to_string(),
    };
    if root.name != "OpenSimDocument" {
        return Err(not_a_model(&format!(
            "not an OpenSim model: the root element is <{}>, expected <OpenSimDocument>",
            root.name
        )));
    }
    let version: u32 = root
        .attribute("Version")
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| not_a_model("<OpenSimDocument> has no numeric Version attribute"))?;
    let model = root
        .child("Model")
        .ok_or_else(|| not_a_model("<OpenSimDocument> contains no <Model>"))?;
    let reader = Reader {
        origin,
        format: if version < 40000 {
            Format::V3
        } else {
            Format::V4
        },
    };
    reader.model(model)
}

/// OpenSim document generation: 3.x nests joints in bodies; 4.x uses a JointSet and sockets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    V3,
    V4,
}

/// Import context: the file being read and its format.
struct Reader<'a> {
    origin: &'a str,
    format: Format,
}

impl Reader<'_> {
    fn model(&self, model: &Element) -> Result<ModelDescription, ModelError> {
        let gravity = self.vec3_or(model, "gravity", [0.0, -9.80665, 0.0])?;
        if gravity[2] != 0.0 {
            return Err(self.non_planar(model, format!("gravity {gravity:?} has a z component")));
        }
        self.refuse_constraints(model)?;
        let mut description = ModelDescription {
            name: model.object_name().to_string(),
            credits: model.child_text("credits").unwrap_or("").to_string(),
            gravity_m_per_s2: [gravity[0], gravity[1]],
            default_actuation: crate::model::Actuation::Passive,
            splines: Default::default(),
            bodies: Vec::new(),
            joints: Vec::new(),
            contact_geometry: Vec::new(),
            hunt_crossley_forces: Vec::new(),
            coordinate_limit_forces: Vec::new(),
            spring_generalized_forces: Vec::new(),
            pd_actuators: Vec::new(),
            muscles: Vec::new(),
        };
        self.bodies_and_joints(model, &mut description)?;
        self.contact_geometry(model, &mut description)?;
        self.forces(model, &mut description)?;
        if !description.muscles.is_empty() {
            description.default_actuation = crate::model::Actuation::Muscles;
        }
        Ok(description)
    }

    fn refuse_constraints(&self, model: &Element) -> Result<(), ModelError> {
        for constraint in model.set_objects("ConstraintSet") {
            let disabled = match self.format {
                Format::V3 => self.bool_or(constraint, "isDisabled", false)?,
                Format::V4 => !self.bool_or(constraint, "isEnforced", true)?,
            };
            if !disabled {
                return Err(self.unsupported(
                    constraint,
                    "kinematic constraints are not supported (gait-rl simulates trees of joints)",
                ));
            }
        }
        Ok(())
    }

    // ----- errors --------------------------------------------------------------------------

    fn unsupported(&self, element: &Element, reason: impl Into<String>) -> ModelError {
        ModelError::Unsupported {
            path: self.origin.to_string(),
            line: element.line,
            element: element.name.clone(),
            name: element.object_name().to_string(),
            reason: reason.into(),
        }
    }

    fn non_planar(&self, element: &Element, reason: impl Into<String>) -> ModelError {
        ModelError::NonPlanar {
            path: self.origin.to_string(),
            line: element.line,
            element: element.name.clone(),
            name: element.object_name().to_string(),
            reason: reason.into(),
        }
    }

    fn bad(&self, element: &Element, field: &str, problem: impl Into<String>) -> ModelError {
        ModelError::BadProperty {
            path: self.origin.to_string(),
            line: element.child(field).map(|c| c.line).unwrap_or(element.line),
            element: element.name.clone(),
            name: element.object_name().to_string(),
            field: field.to_string(),
            problem: problem.into(),
        }
    }

    // ----- property readers -----------------------------------------------------------------

    fn numbers(&self, element: &Element, field: &str) -> Result<Option<Vec<f64>>, ModelError> {
        let Some(text) = element.child_text(field) else {
            return Ok(None);
        };
        text.split_whitespace()
            .map(|token| {
                token
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        self.bad(
                            element,
                            field,
                            format!("must hold finite numbers, found '{token}'"),
                        )
                    })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    fn f64_or(&self, element: &Element, field: &str, default: f64) -> Result<f64, ModelError> {
        match self.numbers(element, field)? {
            None => Ok(default),
            Some(v) if v.len() == 1 => Ok(v[0]),
            Some(v) => Err(self.bad(
                element,
                field,
                format!("must be one number, found {}", v.len()),
            )),
        }
    }

    fn f64(&self, element: &Element, field: &str) -> Result<f64, ModelError> {
        match self.numbers(element, field)? {
            Some(v) if v.len() == 1 => Ok(v[0]),
            Some(v) => Err(self.bad(
                element,
                field,
                format!("must be one number, found {}", v.len()),
            )),
            None => Err(self.bad(element, field, "is missing")),
        }
    }

    fn vec_n<const N: usize>(
        &self,
        element: &Element,
        field: &str,
    ) -> Result<Option<[f64; N]>, ModelError> {
        match self.numbers(element, field)? {
            None => Ok(None),
            Some(v) => v.try_into().map(Some).map_err(|v: Vec<f64>| {
                self.bad(
                    element,
                    field,
                    format!("must be {N} numbers, found {}", v.len()),
                )
            }),
        }
    }

    fn vec3_or(
        &self,
        element: &Element,
        field: &str,
        default: [f64; 3],
    ) -> Result<[f64; 3], ModelError> {
        Ok(self.vec_n::<3>(element, field)?.unwrap_or(default))
    }

    fn bool_or(&self, element: &Element, field: &str, default: bool) -> Result<bool, ModelError> {
        match element.child_text(field) {
            None | Some("") => Ok(default),
            Some("true") | Some("1") => Ok(true),
            Some("false") | Some("0") => Ok(false),
            Some(other) => Err(self.bad(
                element,
                field,
                format!("must be true or false, found '{other}'"),
            )),
        }
    }

    /// Whether a force is switched off (`isDisabled` in 3.x, `appliesForce` in 4.x).
    fn force_disabled(&self, element: &Element) -> Result<bool, ModelError> {
        match self.format {
            Format::V3 => self.bool_or(element, "isDisabled", false),
            Format::V4 => Ok(!self.bool_or(element, "appliesForce", true)?),
        }
    }

    /// A planar orientation (body-fixed x-y-z angles) as its z angle, refusing x/y rotations.
    fn planar_orientation(&self, element: &Element, field: &str) -> Result<f64, ModelError> {
        let [x, y, z] = self.vec3_or(element, field, [0.0; 3])?;
        if x.abs() > PLANAR_TOLERANCE || y.abs() > PLANAR_TOLERANCE {
            return Err(self.non_planar(
                element,
                format!("<{field}> {x} {y} {z} rotates about x or y"),
            ));
        }
        Ok(z)
    }
}

/// Largest out-of-plane angle (rad) or axis component accepted as planar (rounding in files).
const PLANAR_TOLERANCE: f64 = 1e-9;

/// Body name of a frame path (`/bodyset/pelvis`, `../pelvis`, `pelvis`, `/ground`).
fn body_of_path(path: &str) -> &str {
    path.trim().rsplit('/').next().unwrap_or("")
}
