//! Contact geometry and forces: Hunt–Crossley contact, coordinate limits, generalized springs;
//! muscles are handed to [`super::muscles`].

use super::dom::Element;
use super::{Format, PLANAR_TOLERANCE, Reader, body_of_path};
use crate::model::description::{
    ContactGeometryDescription, ContactParameters, ContactShape, CoordinateLimitDescription,
    HuntCrossleyDescription, Motion, SpringDescription,
};
use crate::model::{ModelDescription, ModelError};

impl Reader<'_> {
    /// The body a component is attached to (`body_name` in 3.x, `socket_frame` in 4.x).
    fn attached_body(&self, element: &Element, v3_field: &str) -> Result<String, ModelError> {
        let field = match self.format {
            Format::V3 => v3_field,
            Format::V4 => "socket_frame",
        };
        element
            .child_text(field)
            .map(|p| body_of_path(p).to_string())
            .filter(|b| !b.is_empty())
            .ok_or_else(|| self.bad(element, field, "is missing"))
    }

    pub(super) fn contact_geometry(
        &self,
        model: &Element,
        description: &mut ModelDescription,
    ) -> Result<(), ModelError> {
        for geometry in model.set_objects("ContactGeometrySet") {
            let body = self.attached_body(geometry, "body_name")?;
            let location_m = self.vec3_or(geometry, "location", [0.0; 3])?;
            let item = match geometry.name.as_str() {
                "ContactSphere" => ContactGeometryDescription {
                    name: geometry.object_name().to_string(),
                    body,
                    shape: ContactShape::Sphere,
                    location_m,
                    radius_m: Some(self.f64(geometry, "radius")?),
                    outward_normal: None,
                },
                "ContactHalfSpace" => {
                    // Simbody's half-space fills x > 0 of its frame; the outward normal is −x.
                    let [a, b, c] = self.vec3_or(geometry, "orientation", [0.0; 3])?;
                    let normal = body_fixed_xyz(a, b, c, [-1.0, 0.0, 0.0]);
                    if normal[2].abs() > PLANAR_TOLERANCE {
                        return Err(self.non_planar(
                            geometry,
                            format!("its surface normal {normal:?} is not in the x–y plane"),
                        ));
                    }
                    ContactGeometryDescription {
                        name: geometry.object_name().to_string(),
                        body,
                        shape: ContactShape::HalfSpace,
                        location_m,
                        radius_m: None,
                        outward_normal: Some([normal[0], normal[1]]),
                    }
                }
                other => {
                    return Err(self.unsupported(geometry, format!("contact geometry {other} is not supported; use ContactSphere or ContactHalfSpace")));
                }
            };
            description.contact_geometry.push(item);
        }
        Ok(())
    }

    pub(super) fn forces(
        &self,
        model: &Element,
        description: &mut ModelDescription,
    ) -> Result<(), ModelError> {
        for force in model.set_objects("ForceSet") {
            if self.force_disabled(force)? {
                continue;
            }
            match force.name.as_str() {
                "HuntCrossleyForce" => description
                    .hunt_crossley_forces
                    .push(self.hunt_crossley(force)?),
                "CoordinateLimitForce" => description
                    .coordinate_limit_forces
                    .push(self.coordinate_limit(force, description)?),
                "SpringGeneralizedForce" => {
                    description
                        .spring_generalized_forces
                        .push(SpringDescription {
                            name: force.object_name().to_string(),
                            coordinate: self.coordinate_name(force, description)?,
                            stiffness: self.f64_or(force, "stiffness", 0.0)?,
                            rest_length: self.f64_or(force, "rest_length", 0.0)?,
                            viscosity: self.f64_or(force, "viscosity", 0.0)?,
                        })
                }
                "Millard2012EquilibriumMuscle" | "Thelen2003Muscle" => {
                    let muscle = self.muscle(force, &mut description.splines)?;
                    description.muscles.push(muscle);
                }
                other => {
                    return Err(self.unsupported(force, format!("force type {other} is not supported (supported: HuntCrossleyForce, CoordinateLimitForce, SpringGeneralizedForce, Millard2012EquilibriumMuscle, Thelen2003Muscle)")));
                }
            }
        }
        Ok(())
    }

    fn hunt_crossley(&self, force: &Element) -> Result<HuntCrossleyDescription, ModelError> {
        let mut parameters = Vec::new();
        for set in force.set_objects("HuntCrossleyForce::ContactParametersSet") {
            parameters.push(ContactParameters {
                geometry: set
                    .child_text("geometry")
                    .unwrap_or("")
                    .split_whitespace()
                    .map(str::to_string)
                    .collect(),
                stiffness: self.f64(set, "stiffness")?,
                dissipation_s_per_m: self.f64(set, "dissipation")?,
                static_friction: self.f64_or(set, "static_friction", 0.0)?,
                dynamic_friction: self.f64_or(set, "dynamic_friction", 0.0)?,
                viscous_friction_s_per_m: self.f64_or(set, "viscous_friction", 0.0)?,
            });
        }
        Ok(HuntCrossleyDescription {
            name: force.object_name().to_string(),
            // OpenSim's default transition velocity, HuntCrossleyForce.cpp [OSC].
            transition_velocity_m_per_s: self.f64_or(force, "transition_velocity", 0.01)?,
            parameters,
        })
    }

    fn coordinate_name(
        &self,
        force: &Element,
        description: &ModelDescription,
    ) -> Result<String, ModelError> {
        let name = force
            .child_text("coordinate")
            .map(body_of_path)
            .unwrap_or("");
        if find_motion(description, name).is_none() {
            return Err(self.bad(
                force,
                "coordinate",
                format!("names coordinate '{name}', which the model does not have"),
            ));
        }
        Ok(name.to_string())
    }

    /// OpenSim gives rotational limits in degrees and N·m/deg; SI here (`model-spec.md` §7).
    fn coordinate_limit(
        &self,
        force: &Element,
        description: &ModelDescription,
    ) -> Result<CoordinateLimitDescription, ModelError> {
        let coordinate = self.coordinate_name(force, description)?;
        let to_si = match find_motion(description, &coordinate) {
            Some(Motion::Rotational) => std::f64::consts::PI / 180.0,
            _ => 1.0,
        };
        // Defaults of CoordinateLimitForce::constructProperties [OSC].
        Ok(CoordinateLimitDescription {
            name: force.object_name().to_string(),
            coordinate,
            upper_limit: self.f64_or(force, "upper_limit", 0.0)? * to_si,
            upper_stiffness: self.f64_or(force, "upper_stiffness", 1.0)? / to_si,
            lower_limit: self.f64_or(force, "lower_limit", 0.0)? * to_si,
            lower_stiffness: self.f64_or(force, "lower_stiffness", 1.0)? / to_si,
            damping: self.f64_or(force, "damping", 0.001)? / to_si,
            transition: self.f64_or(force, "transition", 0.1)? * to_si,
        })
    }
}

fn find_motion(description: &ModelDescription, coordinate: &str) -> Option<Motion> {
    description
        .joints
        .iter()
        .flat_map(|j| &j.coordinates)
        .find(|c| c.name == coordinate)
        .map(|c| c.motion)
}

/// `R·v` for OpenSim's body-fixed x-y-z orientation angles (R = Rx(a)·Ry(b)·Rz(c)).
fn body_fixed_xyz(a: f64, b: f64, c: f64, v: [f64; 3]) -> [f64; 3] {
    let rz = [
        c.cos() * v[0] - c.sin() * v[1],
        c.sin() * v[0] + c.cos() * v[1],
        v[2],
    ];
    let ry = [
        b.cos() * rz[0] + b.sin() * rz[2],
        rz[1],
        -b.sin() * rz[0] + b.cos() * rz[2],
    ];
    [
        ry[0],
        a.cos() * ry[1] - a.sin() * ry[2],
        a.sin() * ry[1] + a.cos() * ry[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::body_fixed_xyz;

    #[test]
    fn the_gait_models_ground_faces_up() {
        let n = body_fixed_xyz(0.0, 0.0, -std::f64::consts::FRAC_PI_2, [-1.0, 0.0, 0.0]);
        assert!(
            n[0].abs() < 1e-12 && (n[1] - 1.0).abs() < 1e-12 && n[2].abs() < 1e-12,
            "{n:?}"
        );
    }
}
