//! Models as data: the file format ([`ModelDescription`]), built-in models, variants, and the
//! runnable [`Model`] that the dynamics evaluate. This module depends on nothing above it (the
//! force elements and muscles it is compiled into); loading from files, which reaches the
//! OpenSim import and the dynamics, is [`crate::loader`]'s, and the equilibrated default state
//! [`crate::simulator`]'s (`tests/module_layers.rs` checks the layering).
//!
//! A model is loaded from a gait-rl TOML file, from an OpenSim `.osim` file (through
//! [`crate::osim`]) or from a built-in name (`default`), optionally changed by a
//! [`Variant`] (actuation, locked coordinates, mass and height scaling, removed muscles or
//! actuators, body mass overrides, added passive forces), and then compiled: welded
//! and locked bodies are merged into rigid *segments*, every joint axis becomes a function of one
//! free coordinate, and contact pairs get their combined Hunt–Crossley material.

pub(crate) mod builtin;
mod compile;
pub mod description;
mod error;
pub mod variant;

use nalgebra::{Isometry2, Vector2, Vector3};

pub use description::{Actuation, ModelDescription, Motion};
pub use error::ModelError;
pub use variant::Variant;

pub(crate) use compile::compile;

use crate::actuation::PdActuator;
use crate::contact::ContactPair;
use crate::math::CoordinateFunction;
use crate::passive_forces::{CoordinateLimit, GeneralizedSpring};

/// A generalized coordinate of a compiled model.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinate {
    /// OpenSim name, e.g. `knee_angle_r`.
    pub name: String,
    /// Angle (rad) or length (m).
    pub motion: Motion,
    /// Nominal range `[min, max]`, rad or m (not enforced).
    pub range: [f64; 2],
    /// Default value, rad or m.
    pub default_value: f64,
    /// Default speed, rad/s or m/s.
    pub default_speed: f64,
    /// Index in the state vectors, or `None` when locked at `default_value`.
    pub state_index: Option<usize>,
    /// Name of the joint that owns it.
    pub joint: String,
}

/// A body of a compiled model, attached rigidly to a segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// OpenSim name, e.g. `calcn_r`.
    pub name: String,
    /// Segment it moves with.
    pub(crate) segment: Option<usize>,
    /// Pose of the body frame in the segment frame (ground frame when `segment` is `None`).
    pub(crate) pose_in_segment: Isometry2<f64>,
    /// z of the body origin in ground, m (constant for planar motion).
    pub z_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the body frame, m.
    pub mass_center_m: Vector3<f64>,
    /// Moment of inertia about z through the centre of mass, kg·m².
    pub inertia_zz_kg_m2: f64,
}

/// Which transform axis of a joint a [`JointTerm`] drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JointAxis {
    /// Rotation about +z, rad.
    Rotation,
    /// Translation along the joint frame's x axis, m.
    TranslationX,
    /// Translation along the joint frame's y axis, m.
    TranslationY,
}

/// One coordinate-dependent part of a joint transform.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct JointTerm {
    /// State index of the argument coordinate.
    pub coordinate: usize,
    /// The function of that coordinate.
    pub function: CoordinateFunction,
    /// The axis it drives.
    pub axis: JointAxis,
}

/// A rigid group of bodies that moves as one, below a joint with at least one free coordinate.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Segment {
    /// Name of the body whose frame is the segment frame.
    pub name: String,
    /// Parent segment, `None` for ground.
    pub parent: Option<usize>,
    /// Joint frame F in the parent segment frame.
    pub parent_offset: Isometry2<f64>,
    /// Segment frame relative to the joint's moving frame M (inverse of M in the body).
    pub child_offset_inverse: Isometry2<f64>,
    /// Constant part of the joint rotation, rad.
    pub rotation_constant: f64,
    /// Constant part of the joint translation in F, m.
    pub translation_constant: Vector2<f64>,
    /// Coordinate-dependent parts of the transform.
    pub terms: Vec<JointTerm>,
    /// State indices of the coordinates this joint owns.
    pub own_coordinates: Vec<usize>,
    /// State indices of every coordinate from the root to this segment, root first.
    pub path: Vec<usize>,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the segment frame, m.
    pub mass_center: Vector2<f64>,
    /// Moment of inertia about z through the centre of mass, kg·m².
    pub inertia_zz: f64,
}

/// A foot: the contact force its spheres belong to and the indices of its pairs in
/// [`Model::contact_pairs`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Foot {
    /// The contact force's name, e.g. `foot_r` (OpenSim's `HuntCrossleyForce`).
    pub name: String,
    /// Its contact pairs.
    pub contact_pairs: Vec<usize>,
}

/// A compiled, runnable planar model. Immutable; share it between simulators with `Arc`.
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) origin: String,
    pub(crate) description: ModelDescription,
    pub(crate) gravity: Vector2<f64>,
    pub(crate) coordinates: Vec<Coordinate>,
    pub(crate) free_coordinates: Vec<usize>,
    pub(crate) bodies: Vec<Body>,
    pub(crate) segments: Vec<Segment>,
    pub(crate) contact_pairs: Vec<ContactPair>,
    pub(crate) limits: Vec<CoordinateLimit>,
    pub(crate) springs: Vec<GeneralizedSpring>,
    pub(crate) actuators: Vec<PdActuator>,
    pub(crate) muscles: Vec<crate::muscle::Muscle>,
    pub(crate) root_body: usize,
}

impl Model {
    /// (name, one-line summary) of every built-in model.
    pub fn builtin_models() -> Vec<(&'static str, &'static str)> {
        builtin::summaries()
    }

    /// Where the model came from (path or built-in name).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The description it was compiled from.
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// Model name.
    pub fn name(&self) -> &str {
        &self.description.name
    }

    /// Gravity in ground (x, y), m/s².
    pub fn gravity(&self) -> Vector2<f64> {
        self.gravity
    }

    /// Every coordinate, locked ones included, in file order.
    pub fn coordinates(&self) -> &[Coordinate] {
        &self.coordinates
    }

    /// Number of free coordinates (the length of `q` and `q̇`).
    pub fn dof(&self) -> usize {
        self.free_coordinates.len()
    }

    /// The free coordinate at state index `i`.
    pub fn free_coordinate(&self, i: usize) -> &Coordinate {
        &self.coordinates[self.free_coordinates[i]]
    }

    /// State index of the coordinate called `name`, if it exists and is free.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.coordinates
            .iter()
            .find(|c| c.name == name)
            .and_then(|c| c.state_index)
    }

    /// The coordinate called `name`.
    pub fn coordinate(&self, name: &str) -> Option<&Coordinate> {
        self.coordinates.iter().find(|c| c.name == name)
    }

    /// Every body except ground.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Index of the body called `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// The root body (child of the first joint on ground, the pelvis of gait models).
    pub fn root_body(&self) -> &Body {
        &self.bodies[self.root_body]
    }

    /// Total mass, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass_kg).sum()
    }

    /// Contact pairs (sphere against half-space).
    pub fn contact_pairs(&self) -> &[ContactPair] {
        &self.contact_pairs
    }

    /// The feet: the contact pairs grouped by the contact force they belong to (one
    /// `HuntCrossleyForce` per foot in OpenSim's models), in the order of each one's first pair.
    pub fn feet(&self) -> Vec<Foot> {
        let mut feet: Vec<Foot> = Vec::new();
        for (j, pair) in self.contact_pairs.iter().enumerate() {
            match feet.iter_mut().find(|f| f.name == pair.force_name) {
                Some(foot) => foot.contact_pairs.push(j),
                None => feet.push(Foot {
                    name: pair.force_name.clone(),
                    contact_pairs: vec![j],
                }),
            }
        }
        feet
    }

    /// Coordinate limit forces.
    pub fn coordinate_limits(&self) -> &[CoordinateLimit] {
        &self.limits
    }

    /// Generalized springs.
    pub fn springs(&self) -> &[GeneralizedSpring] {
        &self.springs
    }

    /// PD actuators; the controls of a step are their targets, in this order.
    pub fn actuators(&self) -> &[PdActuator] {
        &self.actuators
    }

    /// Muscles of the active actuation (empty unless it is `muscles`); the controls of a step
    /// after the PD targets are their excitations, in this order.
    pub fn muscles(&self) -> &[crate::muscle::Muscle] {
        &self.muscles
    }

    /// Index of the muscle called `name`.
    pub fn muscle_index(&self, name: &str) -> Option<usize> {
        self.muscles.iter().position(|m| m.name == name)
    }

    /// Names of the controls of a step: PD actuators (targets), then muscles (excitations).
    pub fn control_names(&self) -> Vec<&str> {
        self.actuators
            .iter()
            .map(|a| a.name.as_str())
            .chain(self.muscles.iter().map(|m| m.name.as_str()))
            .collect()
    }

    /// Default value of every free coordinate, state order (rad or m).
    pub(crate) fn default_q(&self) -> Vec<f64> {
        self.free_coordinates
            .iter()
            .map(|&c| self.coordinates[c].default_value)
            .collect()
    }

    /// Default speed of every free coordinate, state order (rad/s or m/s).
    pub(crate) fn default_qd(&self) -> Vec<f64> {
        self.free_coordinates
            .iter()
            .map(|&c| self.coordinates[c].default_speed)
            .collect()
    }

    /// Default controls (see [`Self::control_names`]): each PD actuator targets its
    /// coordinate's default value; each muscle is excited at its default activation, so that
    /// its activation stays where `Model::default_state` (in [`crate::simulator`]) puts it.
    pub fn default_controls(&self) -> Vec<f64> {
        self.actuators
            .iter()
            .map(|a| self.coordinates[a.coordinate_id].default_value)
            .chain(self.muscles.iter().map(|m| m.default_activation))
            .collect()
    }

    /// Number of segments (rigid groups with their own joint).
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }
}
