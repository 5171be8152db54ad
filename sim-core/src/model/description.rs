//! The model file: a plain-data description of a planar musculoskeletal model.
//!
//! This is what a gait-rl model file (TOML) holds and what the OpenSim importer produces; it is
//! turned into a runnable [`Model`](super::Model) by [`Model::from_description`](super::Model::from_description).
//! Conventions (OpenSim's): SI units, radians; x forward, y up, z to the subject's right; every
//! joint turns about +z. Points keep their z coordinate because muscle path lengths are 3-D
//! distances and observations report z; z never changes during a planar motion.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// A complete model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelDescription {
    /// Model name, shown by `gait model inspect` and written into outputs.
    pub name: String,
    /// Provenance and credits (free text).
    #[serde(default)]
    pub credits: String,
    /// Gravitational acceleration in ground (x, y), m/s².
    pub gravity_m_per_s2: [f64; 2],
    /// Which actuators drive the model when no variant overrides it.
    #[serde(default)]
    pub default_actuation: Actuation,
    /// Named splines referenced by joint axes and moving path points.
    #[serde(default)]
    pub splines: BTreeMap<String, SplineData>,
    /// Rigid bodies (ground is implicit and named `ground`).
    pub bodies: Vec<BodyDescription>,
    /// Joints; each body except ground is the child of exactly one joint.
    pub joints: Vec<JointDescription>,
    /// Contact spheres and half-spaces.
    #[serde(default)]
    pub contact_geometry: Vec<ContactGeometryDescription>,
    /// Hunt–Crossley contact forces between listed geometry.
    #[serde(default)]
    pub hunt_crossley_forces: Vec<HuntCrossleyDescription>,
    /// OpenSim `CoordinateLimitForce`s.
    #[serde(default)]
    pub coordinate_limit_forces: Vec<CoordinateLimitDescription>,
    /// OpenSim `SpringGeneralizedForce`s.
    #[serde(default)]
    pub spring_generalized_forces: Vec<SpringDescription>,
    /// PD target-angle actuators of the torque-driven variant.
    #[serde(default)]
    pub pd_actuators: Vec<PdActuatorDescription>,
    /// Muscle–tendon units (parsed and kept; muscle dynamics are added by sim-core part 2).
    #[serde(default)]
    pub muscles: Vec<MuscleDescription>,
}

/// What drives the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actuation {
    /// Muscle–tendon units driven by excitations (PD actuators removed).
    #[default]
    Muscles,
    /// PD target-angle actuators (muscles removed).
    Torque,
    /// No actuator and no muscle force.
    Passive,
}

/// Knots of a named spline (OpenSim `SimmSpline`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplineData {
    /// Abscissae, strictly increasing (rad or m of the argument coordinate).
    pub x: Vec<f64>,
    /// Ordinates (unit of the driven quantity).
    pub y: Vec<f64>,
}

/// A rigid body. Only the in-plane inertia matters for planar motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyDescription {
    /// Unique name (OpenSim body name).
    pub name: String,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the body frame, m.
    pub mass_center_m: [f64; 3],
    /// Moment of inertia about the z axis through the centre of mass, kg·m².
    pub inertia_zz_kg_m2: f64,
}

/// A joint between a parent body (or `ground`) and a child body.
///
/// The joint frame F is fixed in the parent at `location_in_parent_m`, turned by
/// `orientation_in_parent_rad` about z; the frame M is fixed in the child at
/// `location_in_child_m`, turned by `orientation_in_child_rad`. Relative to F, M turns by the
/// `rotation` function and its origin sits at (`translation_x`, `translation_y`,
/// `translation_z_m`) in F axes, exactly as OpenSim's `CustomJoint` spatial transform. A joint with
/// no axis functions is a weld.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDescription {
    /// Joint name.
    pub name: String,
    /// Parent body name (`ground` for the root).
    pub parent: String,
    /// Child body name.
    pub child: String,
    /// Origin of F in the parent frame, m.
    #[serde(default)]
    pub location_in_parent_m: [f64; 3],
    /// Rotation of F about the parent's z axis, rad.
    #[serde(default)]
    pub orientation_in_parent_rad: f64,
    /// Origin of M in the child frame, m.
    #[serde(default)]
    pub location_in_child_m: [f64; 3],
    /// Rotation of M about the child's z axis, rad.
    #[serde(default)]
    pub orientation_in_child_rad: f64,
    /// Generalized coordinates this joint owns.
    #[serde(default)]
    pub coordinates: Vec<CoordinateDescription>,
    /// Rotation of M relative to F about +z, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<AxisFunction>,
    /// Position of M's origin along F's x axis, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translation_x: Option<AxisFunction>,
    /// Position of M's origin along F's y axis, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translation_y: Option<AxisFunction>,
    /// Constant offset of M's origin along F's z axis, m.
    #[serde(default)]
    pub translation_z_m: f64,
}

/// One axis of a joint's transform: a constant, or a function of one coordinate.
///
/// `{ coordinate = "knee_angle_r" }` is the identity; `linear = [slope, intercept]` or
/// `spline = "name"` shape it; `{ constant = 0.02 }` fixes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct AxisFunction {
    /// Argument coordinate; absent for a constant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate: Option<String>,
    /// `[slope, intercept]` of a linear function (default `[1, 0]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear: Option<[f64; 2]>,
    /// Name of a spline in the model's `splines` table.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spline: Option<String>,
    /// Constant value (rad or m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constant: Option<f64>,
}

/// Whether a coordinate is an angle or a length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// An angle, rad.
    Rotational,
    /// A length, m.
    Translational,
}

/// A generalized coordinate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordinateDescription {
    /// Unique name (OpenSim coordinate name, e.g. `knee_angle_r`).
    pub name: String,
    /// Angle or length.
    pub motion: Motion,
    /// Nominal range `[min, max]` (rad or m). Not enforced, as in OpenSim with `clamped=false`;
    /// it scales actions and bounds random poses.
    pub range: [f64; 2],
    /// Default value (rad or m).
    #[serde(default)]
    pub default_value: f64,
    /// Default speed (rad/s or m/s).
    #[serde(default)]
    pub default_speed: f64,
    /// Locked coordinates keep `default_value` and are not part of the state.
    #[serde(default)]
    pub locked: bool,
}

/// Contact geometry fixed to a body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactGeometryDescription {
    /// Unique name.
    pub name: String,
    /// Body it is fixed to (`ground` allowed).
    pub body: String,
    /// Its shape.
    pub shape: ContactShape,
    /// Centre (sphere) or a point on the surface (half-space) in the body frame, m.
    pub location_m: [f64; 3],
    /// Sphere radius, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// Half-space outward surface normal in the body frame (x, y); the solid lies opposite.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outward_normal: Option<[f64; 2]>,
}

/// Contact shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactShape {
    /// OpenSim `ContactSphere`.
    Sphere,
    /// OpenSim `ContactHalfSpace`.
    HalfSpace,
}

/// OpenSim `HuntCrossleyForce`: contact between every sphere and half-space it lists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HuntCrossleyDescription {
    /// Force name.
    pub name: String,
    /// Slip speed below which friction is scaled down, m/s.
    pub transition_velocity_m_per_s: f64,
    /// Material parameters per group of geometry.
    pub parameters: Vec<ContactParameters>,
}

/// Hunt–Crossley material parameters of the listed geometry (OpenSim `ContactParameters`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParameters {
    /// Geometry these parameters apply to.
    pub geometry: Vec<String>,
    /// OpenSim's stiffness property, N/m² (raised to the power 2/3 before use, as Simbody does).
    pub stiffness: f64,
    /// Hunt–Crossley dissipation, s/m.
    pub dissipation_s_per_m: f64,
    /// Static friction coefficient.
    pub static_friction: f64,
    /// Dynamic friction coefficient.
    pub dynamic_friction: f64,
    /// Viscous friction coefficient, s/m.
    pub viscous_friction_s_per_m: f64,
}

/// OpenSim `CoordinateLimitForce`, in SI units of its coordinate (rad or m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordinateLimitDescription {
    /// Force name.
    pub name: String,
    /// Limited coordinate.
    pub coordinate: String,
    /// Upper limit, rad or m.
    pub upper_limit: f64,
    /// Stiffness above the upper limit, N·m/rad or N/m.
    pub upper_stiffness: f64,
    /// Lower limit, rad or m.
    pub lower_limit: f64,
    /// Stiffness below the lower limit, N·m/rad or N/m.
    pub lower_stiffness: f64,
    /// Damping beyond the limits, N·m·s/rad or N·s/m.
    pub damping: f64,
    /// Width over which stiffness and damping rise, rad or m.
    pub transition: f64,
}

/// OpenSim `SpringGeneralizedForce`: `τ = −stiffness·(q − rest_length) − viscosity·q̇`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringDescription {
    /// Force name.
    pub name: String,
    /// Coordinate it acts on.
    pub coordinate: String,
    /// Stiffness, N·m/rad or N/m.
    pub stiffness: f64,
    /// Rest value, rad or m.
    pub rest_length: f64,
    /// Viscosity, N·m·s/rad or N·s/m.
    pub viscosity: f64,
}

/// A PD target-angle actuator: `τ = clamp(kp·(q_target − q) − kd·q̇, ±max_torque)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdActuatorDescription {
    /// Actuator name; its control is the target of `coordinate` (rad or m).
    pub name: String,
    /// Driven coordinate.
    pub coordinate: String,
    /// Proportional gain, N·m/rad.
    pub kp_n_m_per_rad: f64,
    /// Derivative gain, N·m·s/rad.
    pub kd_n_m_s_per_rad: f64,
    /// Torque limit, N·m.
    pub max_torque_n_m: f64,
    /// A residual actuator acts between ground and the root body (the study's pelvis-tilt
    /// actuator): not a joint of the body, reported separately, switchable.
    #[serde(default)]
    pub residual: bool,
}

/// A muscle–tendon unit as read from a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleDescription {
    /// Muscle name (e.g. `vasti_r`).
    pub name: String,
    /// Contraction model.
    pub model: MuscleModel,
    /// Maximum isometric force, N.
    pub max_isometric_force_n: f64,
    /// Optimal fibre length, m.
    pub optimal_fiber_length_m: f64,
    /// Tendon slack length, m.
    pub tendon_slack_length_m: f64,
    /// Pennation angle at optimal fibre length, rad.
    pub pennation_angle_at_optimal_rad: f64,
    /// Maximum contraction velocity, optimal fibre lengths per second.
    pub max_contraction_velocity_lopt_per_s: f64,
    /// Activation time constant, s.
    pub activation_time_constant_s: f64,
    /// Deactivation time constant, s.
    pub deactivation_time_constant_s: f64,
    /// Model-specific properties by OpenSim name (e.g. `FmaxTendonStrain`, `fiber_damping`).
    #[serde(default)]
    pub properties: BTreeMap<String, f64>,
    /// Path points from origin to insertion.
    pub path: Vec<PathPointDescription>,
}

/// Muscle contraction models that can be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MuscleModel {
    /// OpenSim `Millard2012EquilibriumMuscle`.
    Millard2012Equilibrium,
    /// OpenSim `Thelen2003Muscle`.
    Thelen2003,
}

/// A point of a muscle path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathPointDescription {
    /// Point name.
    pub name: String,
    /// Body the point is fixed to.
    pub body: String,
    /// Location in the body frame, m (for a moving point: its value where no function is given).
    pub location_m: [f64; 3],
    /// Conditional point: active only while `coordinate` lies in `active_range` (rad or m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active_range: Option<[f64; 2]>,
    /// Coordinate of a conditional point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate: Option<String>,
    /// Moving point: x of the location as a function of a coordinate, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving_x: Option<AxisFunction>,
    /// Moving point: y of the location as a function of a coordinate, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving_y: Option<AxisFunction>,
    /// Moving point: z of the location as a function of a coordinate, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving_z: Option<AxisFunction>,
}
