//! Observations: named groups of values, laid out once per model and written without allocation.
//!
//! The `seed` preset reproduces the study's layout (`../shared/design/TASK.md`, Observations):
//! on the torque model 91 values, on the muscle model 133:
//!
//! | index | values |
//! |---|---|
//! | 0 | gait phase ∈ [0, 1) |
//! | 1–7 | positions of pelvis_tilt, hip_flexion_r, knee_angle_r, ankle_angle_r, hip_flexion_l, knee_angle_l, ankle_angle_l (rad) |
//! | 8–14 | their speeds (rad/s) |
//! | 15–21 | their accelerations (rad/s²) |
//! | 22–54 | x, y, z of femur_r, tibia_r, talus_r, calcn_r, toes_r, femur_l, tibia_l, talus_l, calcn_l, toes_l origins and the whole-body centre of mass, minus the pelvis origin (ground axes, m) |
//! | 55–90 | x, y, z velocities of the pelvis (absolute), the same 10 bodies and the centre of mass (relative to the pelvis), m/s |
//! | 91–104 | muscle activations (hamstrings, glut_max, iliopsoas, vasti, gastroc, soleus, tib_ant; right then left) |
//! | 105–118 | fibre lengths of the same muscles, m |
//! | 119–132 | fibre velocities, m/s |
//!
//! The study's table numbers the velocities 55–90 (36 values = 12 entries), so its velocity list
//! has one entry more than the position list: the pelvis itself (decision in TASK.md). Its
//! velocity relative to itself would be zero, so the pelvis entry is its ground velocity. Contact
//! wrenches are an optional group, off in the preset (the study kept them out): per
//! Hunt–Crossley force (foot) Fx and Fy divided by body weight, and the moment about the ground
//! origin divided by body weight × height, as the seed normalised them.
//! [`ObservationLayout::names`] gives the name of every index.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::dynamics::Dynamics;
use crate::model::{Model, Motion};
use crate::state::State;

/// A group of observation values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservationGroup {
    /// Gait phase of the reference, in [0, 1).
    Phase,
    /// Observed coordinates' values, rad (or m).
    CoordinatePositions,
    /// Observed coordinates' speeds.
    CoordinateVelocities,
    /// Observed coordinates' accelerations.
    CoordinateAccelerations,
    /// Body origins and centre of mass relative to the pelvis, m.
    BodyPositions,
    /// Pelvis velocity, then body and centre-of-mass velocities relative to the pelvis, m/s.
    BodyVelocities,
    /// Muscle activations.
    MuscleActivations,
    /// Muscle fibre lengths, m.
    MuscleFiberLengths,
    /// Muscle fibre velocities, m/s.
    MuscleFiberVelocities,
    /// Ground reaction force (per body weight) and moment (per weight × height) per foot.
    ContactWrenches,
}

/// Which values an observation holds.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationConfig {
    /// `seed` (the study's layout) or `custom` (the groups below).
    #[serde(default)]
    pub preset: ObservationPreset,
    /// Groups, in order, for the `custom` preset.
    #[serde(default)]
    pub groups: Vec<ObservationGroup>,
    /// Append the contact wrenches to the preset (off in the study).
    #[serde(default)]
    pub contact_wrenches: bool,
    /// Observed coordinates (default: every rotational free coordinate, in state order).
    #[serde(default)]
    pub coordinates: Option<Vec<String>>,
    /// Bodies whose positions and velocities are observed (default: the seed's ten).
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            preset: ObservationPreset::Seed,
            groups: Vec::new(),
            contact_wrenches: false,
            coordinates: None,
            bodies: None,
        }
    }
}

/// A named set of groups.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservationPreset {
    /// The study's layout: phase, coordinates, their speeds and accelerations, bodies and centre
    /// of mass, and for muscle models activations, fibre lengths and velocities.
    #[default]
    Seed,
    /// Exactly the configured `groups`.
    Custom,
}

/// The seed's observed bodies, in its order.
pub const SEED_BODIES: [&str; 10] = [
    "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r", "femur_l", "tibia_l", "talus_l",
    "calcn_l", "toes_l",
];

/// Why an observation layout could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObservationError {
    /// A configured coordinate is not a free coordinate of the model.
    #[error("observation coordinate '{0}' is not a free coordinate of the model")]
    UnknownCoordinate(String),
    /// A configured body is not in the model.
    #[error("observation body '{0}' is not a body of the model")]
    UnknownBody(String),
    /// The custom preset lists no group.
    #[error("observation preset 'custom' needs a non-empty 'groups' list")]
    NoGroups,
}

/// The observation layout for one model.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationLayout {
    groups: Vec<ObservationGroup>,
    coordinates: Vec<usize>,
    bodies: Vec<usize>,
    root: usize,
    /// Per Hunt–Crossley force: the contact pairs it sums.
    feet: Vec<(String, Vec<usize>)>,
    muscles: usize,
    weight_n: f64,
    height_m: f64,
    names: Vec<String>,
}

/// What the observation is computed from, after a step.
pub struct ObservationInput<'a> {
    /// The state.
    pub state: &'a State,
    /// The equations of motion evaluated at the state (kinematics, q̈, contacts, muscles).
    pub dynamics: &'a Dynamics,
    /// Gait phase of the reference, in [0, 1).
    pub phase: f64,
}

impl ObservationLayout {
    /// Lays out `config` for `model` (`height_m`: the body height used to normalise moments).
    pub fn new(
        model: &Model,
        config: &ObservationConfig,
        height_m: f64,
    ) -> Result<Self, ObservationError> {
        use ObservationGroup::*;
        let mut groups = match config.preset {
            ObservationPreset::Seed => {
                let mut groups = vec![
                    Phase,
                    CoordinatePositions,
                    CoordinateVelocities,
                    CoordinateAccelerations,
                    BodyPositions,
                    BodyVelocities,
                ];
                if !model.muscles().is_empty() {
                    groups.extend([MuscleActivations, MuscleFiberLengths, MuscleFiberVelocities]);
                }
                groups
            }
            ObservationPreset::Custom if config.groups.is_empty() => {
                return Err(ObservationError::NoGroups);
            }
            ObservationPreset::Custom => config.groups.clone(),
        };
        if config.contact_wrenches && !groups.contains(&ContactWrenches) {
            groups.push(ContactWrenches);
        }
        let coordinates = match &config.coordinates {
            Some(names) => names
                .iter()
                .map(|n| {
                    model
                        .state_index(n)
                        .ok_or_else(|| ObservationError::UnknownCoordinate(n.clone()))
                })
                .collect::<Result<_, _>>()?,
            None => (0..model.dof())
                .filter(|&i| model.free_coordinate(i).motion == Motion::Rotational)
                .collect(),
        };
        let body_names: Vec<String> = match &config.bodies {
            Some(names) => names.clone(),
            None => SEED_BODIES.map(String::from).to_vec(),
        };
        let bodies = body_names
            .iter()
            .map(|n| {
                model
                    .body_index(n)
                    .ok_or_else(|| ObservationError::UnknownBody(n.clone()))
            })
            .collect::<Result<_, _>>()?;
        let feet = model
            .feet()
            .into_iter()
            .map(|f| (f.name, f.contact_pairs))
            .collect();
        let weight_n = model.total_mass_kg() * model.gravity().norm();
        let mut layout = Self {
            groups,
            coordinates,
            bodies,
            root: model.root_body,
            feet,
            muscles: model.muscles().len(),
            weight_n,
            height_m,
            names: Vec::new(),
        };
        layout.names = layout.index_names(model);
        Ok(layout)
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the observation is empty.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The groups, in order.
    pub fn groups(&self) -> &[ObservationGroup] {
        &self.groups
    }

    /// The name of every index, e.g. `phase`, `q/knee_angle_r`, `position/calcn_r/x`.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    fn index_names(&self, model: &Model) -> Vec<String> {
        let coordinate = |i: usize| model.free_coordinate(i).name.clone();
        let body = |b: usize| model.bodies()[b].name.clone();
        let xyz = |prefix: &str, entry: &str| -> Vec<String> {
            ["x", "y", "z"]
                .iter()
                .map(|axis| format!("{prefix}/{entry}/{axis}"))
                .collect()
        };
        let muscle = |m: usize| model.muscles()[m].name.clone();
        let mut names = Vec::new();
        for group in &self.groups {
            match group {
                ObservationGroup::Phase => names.push("phase".into()),
                ObservationGroup::CoordinatePositions => names.extend(
                    self.coordinates
                        .iter()
                        .map(|&i| format!("q/{}", coordinate(i))),
                ),
                ObservationGroup::CoordinateVelocities => names.extend(
                    self.coordinates
                        .iter()
                        .map(|&i| format!("qd/{}", coordinate(i))),
                ),
                ObservationGroup::CoordinateAccelerations => names.extend(
                    self.coordinates
                        .iter()
                        .map(|&i| format!("qdd/{}", coordinate(i))),
                ),
                ObservationGroup::BodyPositions => {
                    for &b in &self.bodies {
                        names.extend(xyz("position", &body(b)));
                    }
                    names.extend(xyz("position", "center_of_mass"));
                }
                ObservationGroup::BodyVelocities => {
                    names.extend(xyz("velocity", &body(self.root)));
                    for &b in &self.bodies {
                        names.extend(xyz("velocity", &body(b)));
                    }
                    names.extend(xyz("velocity", "center_of_mass"));
                }
                ObservationGroup::MuscleActivations => {
                    names.extend((0..self.muscles).map(|m| format!("activation/{}", muscle(m))))
                }
                ObservationGroup::MuscleFiberLengths => {
                    names.extend((0..self.muscles).map(|m| format!("fiber_length/{}", muscle(m))))
                }
                ObservationGroup::MuscleFiberVelocities => {
                    names.extend((0..self.muscles).map(|m| format!("fiber_velocity/{}", muscle(m))))
                }
                ObservationGroup::ContactWrenches => {
                    for (foot, _) in &self.feet {
                        for part in ["fx_per_weight", "fy_per_weight", "mz_per_weight_height"] {
                            names.push(format!("contact/{foot}/{part}"));
                        }
                    }
                }
            }
        }
        names
    }

    /// Writes the observation into `out` (length [`Self::len`]).
    pub fn write(&self, model: &Model, input: &ObservationInput<'_>, out: &mut [f64]) {
        let kinematics = &input.dynamics.kinematics;
        let state = input.state;
        let qdd = input.dynamics.last_accelerations();
        let pelvis = kinematics.body_point(model, self.root, Vector3::zeros());
        let mut k = 0;
        let mut push = |value: f64| {
            out[k] = value;
            k += 1;
        };
        for group in &self.groups {
            match group {
                ObservationGroup::Phase => push(input.phase),
                ObservationGroup::CoordinatePositions => {
                    self.coordinates.iter().for_each(|&i| push(state.q[i]))
                }
                ObservationGroup::CoordinateVelocities => {
                    self.coordinates.iter().for_each(|&i| push(state.qd[i]))
                }
                ObservationGroup::CoordinateAccelerations => {
                    self.coordinates.iter().for_each(|&i| push(qdd[i]))
                }
                ObservationGroup::BodyPositions => {
                    for &b in &self.bodies {
                        let p = kinematics.body_point(model, b, Vector3::zeros()).position
                            - pelvis.position;
                        p.iter().for_each(|&v| push(v));
                    }
                    let com = kinematics.center_of_mass(model).position - pelvis.position;
                    com.iter().for_each(|&v| push(v));
                }
                ObservationGroup::BodyVelocities => {
                    pelvis.velocity.iter().for_each(|&v| push(v));
                    for &b in &self.bodies {
                        let v = kinematics.body_point(model, b, Vector3::zeros()).velocity
                            - pelvis.velocity;
                        v.iter().for_each(|&x| push(x));
                    }
                    let com = kinematics.center_of_mass(model).velocity - pelvis.velocity;
                    com.iter().for_each(|&v| push(v));
                }
                ObservationGroup::MuscleActivations => {
                    state.activation.iter().for_each(|&a| push(a))
                }
                ObservationGroup::MuscleFiberLengths => input
                    .dynamics
                    .muscles
                    .iter()
                    .for_each(|m| push(m.contraction.fiber_length_m)),
                ObservationGroup::MuscleFiberVelocities => input
                    .dynamics
                    .muscles
                    .iter()
                    .for_each(|m| push(m.contraction.fiber_velocity_m_per_s)),
                ObservationGroup::ContactWrenches => {
                    for (_, pairs) in &self.feet {
                        let (mut fx, mut fy, mut mz) = (0.0, 0.0, 0.0);
                        for &p in pairs {
                            let sample = &input.dynamics.contacts[p];
                            fx += sample.force.x;
                            fy += sample.force.y;
                            mz += sample.point.x * sample.force.y - sample.point.y * sample.force.x;
                        }
                        push(fx / self.weight_n);
                        push(fy / self.weight_n);
                        push(mz / (self.weight_n * self.height_m));
                    }
                }
            }
        }
    }
}
