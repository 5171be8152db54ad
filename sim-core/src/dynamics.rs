//! Equations of motion: mass matrix, inertial and gravity forces, applied forces, and q̈.
//!
//! With the segment Jacobians of [`crate::kinematics`], the mass matrix is
//! `M = Σ_s m_s J_vᵀJ_v + I_s J_ωᵀJ_ω` (J_v of the centre of mass), and the generalized forces are
//! `h = Σ_s J_vᵀ m_s (g − a₀,s) − J_ωᵀ I_s α₀,s + Q_contact + Q_external + Q_limits + Q_springs +
//! Q_actuators`; then `M q̈ = h` is solved by Cholesky factorisation. Each segment only touches
//! the coordinates on its path to ground, so the cost is O(Σ path²) with no allocation.
//! `Q_external = Σ J(x)ᵀ·F` of the [`ExternalLoad`]s set by the caller (e.g. a ball's reaction
//! on the foot, a foot held to the ground), applied at every evaluation until they are changed.

use nalgebra::{DMatrix, DVector, Vector2};

use crate::math::CholeskyFactor;

use crate::kinematics::{Kinematics, perp};
use crate::model::Model;
use crate::muscle::path::{PathForce, PathScratch};
use crate::muscle::{Contraction, PathMotion};
use crate::state::{State, StateView};

/// One muscle at the last evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MuscleSample {
    /// Path length and lengthening speed.
    pub path: PathMotion,
    /// Fibre and tendon.
    pub contraction: Contraction,
    /// Excitation used (clamped to [a_min, 1]).
    pub excitation: f64,
    /// Activation used (clamped to [a_min, 1]).
    pub activation: f64,
    /// da/dt, 1/s.
    pub activation_rate: f64,
    /// ∂(da/dt)/∂a, 1/s.
    pub activation_slope: f64,
    /// Partial derivatives of dl_M/dt.
    pub fiber_velocity_slopes: crate::muscle::FiberVelocitySlopes,
}

/// Contact state of one sphere–plane pair at the last evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactSample {
    /// Penetration depth, m (≤ 0 when apart).
    pub depth_m: f64,
    /// Point of application in ground, m.
    pub point: Vector2<f64>,
    /// Force on the sphere's body in ground, N.
    pub force: Vector2<f64>,
    /// Normal part of the force, N.
    pub normal_force_n: f64,
}

/// A load on a body from outside the model, in ground axes: a given force plus an optional
/// linear spring–damper that pulls the body point towards a ground anchor,
/// `F = f + k·(a − x) − c·ẋ` at the point's ground position x and velocity ẋ. It enters the
/// generalized forces as `J(x)ᵀ·F` (J = ∂x/∂q), and the damper's `−c·JᵀJ` enters D = ∂h/∂q̇, so
/// the linearly implicit integrators treat a stiff damper implicitly (the spring stays explicit).
/// A pure force (k = c = 0) is what an explicit coupling to another body applies; an anchor
/// (f = 0) is a soft weld of a point to ground, like a stiff OpenSim `PointToPointSpring` to
/// ground with a damper. A body welded to ground ignores its loads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalLoad {
    /// Index of the body in [`Model::bodies`].
    pub body: usize,
    /// Point of application in the body frame (x, y), m.
    pub point_in_body_m: Vector2<f64>,
    /// Given force f in ground axes, N.
    pub force_n: Vector2<f64>,
    /// Anchor a of the spring in ground, m (unused when the stiffness is 0).
    pub anchor_m: Vector2<f64>,
    /// Spring stiffness k, N/m (0: no spring).
    pub stiffness_n_per_m: f64,
    /// Damping c of the point's ground velocity, N·s/m (0: no damper).
    pub damping_n_s_per_m: f64,
}

impl ExternalLoad {
    /// A force `force_n` (ground axes, N) at `point_in_body_m` (body frame, m) of `body`.
    pub fn force(body: usize, point_in_body_m: Vector2<f64>, force_n: Vector2<f64>) -> Self {
        Self {
            body,
            point_in_body_m,
            force_n,
            anchor_m: Vector2::zeros(),
            stiffness_n_per_m: 0.0,
            damping_n_s_per_m: 0.0,
        }
    }

    /// A spring (N/m) and damper (N·s/m) from `point_in_body_m` (body frame, m) of `body` to the
    /// ground point `anchor_m` (m).
    pub fn anchor(
        body: usize,
        point_in_body_m: Vector2<f64>,
        anchor_m: Vector2<f64>,
        stiffness_n_per_m: f64,
        damping_n_s_per_m: f64,
    ) -> Self {
        Self {
            body,
            point_in_body_m,
            force_n: Vector2::zeros(),
            anchor_m,
            stiffness_n_per_m,
            damping_n_s_per_m,
        }
    }

    /// The force at the point's ground position `x` (m) and velocity `v` (m/s), N.
    pub fn force_at(&self, x: Vector2<f64>, v: Vector2<f64>) -> Vector2<f64> {
        self.force_n + (self.anchor_m - x) * self.stiffness_n_per_m - v * self.damping_n_s_per_m
    }
}

/// Which generalized forces enter an evaluation (all of them by default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForceSelection {
    /// Hunt–Crossley contact.
    pub contact: bool,
    /// Coordinate limit forces and generalized springs.
    pub passive: bool,
    /// PD actuators.
    pub actuators: bool,
    /// Muscle tensions.
    pub muscles: bool,
}

impl Default for ForceSelection {
    fn default() -> Self {
        Self {
            contact: true,
            passive: true,
            actuators: true,
            muscles: true,
        }
    }
}

impl ForceSelection {
    /// Only gravity and inertia (and contact, limits and springs as chosen): no actuator, no
    /// muscle.
    pub fn unactuated(contact: bool, passive: bool) -> Self {
        Self {
            contact,
            passive,
            actuators: false,
            muscles: false,
        }
    }
}

/// The mass matrix is not positive definite (a coordinate moves no mass).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SingularMassMatrix;

/// Workspace of the equations of motion, sized once for a model.
#[derive(Debug, Clone)]
pub struct Dynamics {
    /// Kinematics at the last evaluated (q, q̇).
    pub kinematics: Kinematics,
    mass: DMatrix<f64>,
    forces: DVector<f64>,
    accelerations: DVector<f64>,
    factor: CholeskyFactor,
    composites: Vec<Composite>,
    damping: DMatrix<f64>,
    with_damping: bool,
    projection: Vec<Vector2<f64>>,
    /// Per contact pair, at the last evaluation.
    pub contacts: Vec<ContactSample>,
    /// Per coordinate limit force, N·m or N, at the last evaluation.
    pub limit_forces: Vec<f64>,
    /// Per PD actuator, N·m, at the last evaluation.
    pub actuator_torques: Vec<f64>,
    /// Per muscle, at the last evaluation with muscles.
    pub muscles: Vec<MuscleSample>,
    paths: Vec<PathScratch>,
    coordinate_forces: Vec<f64>,
    external_loads: Vec<ExternalLoad>,
}

impl Dynamics {
    /// Workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.dof();
        Self {
            kinematics: Kinematics::new(model),
            mass: DMatrix::zeros(n, n),
            forces: DVector::zeros(n),
            accelerations: DVector::zeros(n),
            factor: CholeskyFactor::new(n),
            composites: vec![Composite::default(); model.segments.len()],
            damping: DMatrix::zeros(n, n),
            with_damping: false,
            projection: vec![Vector2::zeros(); n],
            contacts: vec![ContactSample::default(); model.contact_pairs.len()],
            limit_forces: vec![0.0; model.limits.len()],
            actuator_torques: vec![0.0; model.actuators.len()],
            muscles: vec![MuscleSample::default(); model.muscles.len()],
            paths: model
                .muscles
                .iter()
                .map(|m| PathScratch::new(&m.path))
                .collect(),
            coordinate_forces: vec![0.0; n],
            external_loads: Vec::new(),
        }
    }

    /// Replaces the external loads applied at every evaluation (none by default). Reuses its
    /// buffer: allocates only when more loads are set than ever before. Loads whose body index
    /// is out of range are ignored.
    pub fn set_external_loads(&mut self, loads: &[ExternalLoad]) {
        self.external_loads.clear();
        self.external_loads.extend_from_slice(loads);
    }

    /// The external loads applied at every evaluation.
    pub fn external_loads(&self) -> &[ExternalLoad] {
        &self.external_loads
    }

    /// Generalized accelerations q̈ at `state` under `controls` (the PD targets, then the muscle
    /// excitations, in model order); the muscles' state derivatives are left in
    /// [`Self::muscles`].
    pub fn accelerations(
        &mut self,
        model: &Model,
        state: &StateView<'_>,
        controls: &[f64],
        selection: ForceSelection,
    ) -> Result<&[f64], SingularMassMatrix> {
        self.assemble(model, state, controls, selection);
        self.solve()
    }

    /// q̈ of the last [`Self::accelerations`] evaluation, rad/s² or m/s².
    pub fn last_accelerations(&self) -> &[f64] {
        self.accelerations.as_slice()
    }

    /// Assembles, without solving, the mass matrix M and the generalized forces h of the selected
    /// forces at (q, q̇) (and D when called through [`Self::linearize`]); read them with
    /// [`Self::mass`] and [`Self::generalized_forces`], the contacts with [`Self::contacts`].
    pub fn assemble(
        &mut self,
        model: &Model,
        state: &StateView<'_>,
        controls: &[f64],
        selection: ForceSelection,
    ) {
        let (q, qd) = (state.q, state.qd);
        let (targets, excitations) = controls.split_at(model.actuators.len().min(controls.len()));
        self.kinematics.update(model, q, qd);
        self.begin_rigid_body_terms(model);
        if selection.contact {
            self.add_contact_forces(model);
        }
        self.add_external_loads(model);
        self.coordinate_forces.fill(0.0);
        if selection.muscles && !model.muscles.is_empty() {
            self.add_muscle_forces(model, state, excitations);
        }
        self.finish_rigid_body_terms(model);
        for (force, extra) in self.forces.iter_mut().zip(&self.coordinate_forces) {
            *force += extra;
        }
        if selection.passive {
            self.add_passive_forces(model, q, qd);
        }
        if selection.actuators {
            self.add_actuator_forces(model, q, qd, targets);
        }
    }

    /// Muscle paths, contraction and activation dynamics, and the forces of the tensions.
    fn add_muscle_forces(&mut self, model: &Model, state: &StateView<'_>, excitations: &[f64]) {
        for (m, muscle) in model.muscles.iter().enumerate() {
            let path =
                muscle
                    .path
                    .evaluate(&self.kinematics, state.q, state.qd, &mut self.paths[m]);
            let activation = muscle.activation.clamp(state.activation[m]);
            // The previous evaluation's velocity starts the fibre-velocity solve.
            let guess = self.muscles[m].contraction.normalized_fiber_velocity;
            let (contraction, fiber_velocity_slopes) = muscle.contraction.contraction_from_guess(
                activation,
                state.fiber_length[m],
                path,
                guess,
            );
            let excitation = excitations
                .get(m)
                .copied()
                .unwrap_or(muscle.default_activation);
            self.muscles[m] = MuscleSample {
                path,
                contraction,
                excitation: muscle.activation.clamp(excitation),
                activation,
                activation_rate: muscle.activation.rate(state.activation[m], excitation),
                activation_slope: muscle
                    .activation
                    .rate_slope(state.activation[m], excitation),
                fiber_velocity_slopes,
            };
            let (composites, coordinate_forces) =
                (&mut self.composites, &mut self.coordinate_forces);
            muscle
                .path
                .for_each_force(
                    &self.paths[m],
                    contraction.tendon_force_n,
                    |force| match force {
                        PathForce::Point {
                            segment,
                            point,
                            force,
                        } => {
                            let composite = &mut composites[segment];
                            composite.force += force;
                            composite.torque += cross(point, force);
                        }
                        PathForce::Coordinate { coordinate, force } => {
                            coordinate_forces[coordinate] += force
                        }
                    },
                );
        }
    }

    /// Sets every fibre length of `state` to its equilibrium with the tendon at the state's pose,
    /// speeds and activations (OpenSim's `equilibrateMuscles`).
    pub fn equilibrate_muscles(
        &mut self,
        model: &Model,
        state: &mut State,
    ) -> Result<(), crate::muscle::MuscleError> {
        self.kinematics.update(model, &state.q, &state.qd);
        for (m, muscle) in model.muscles.iter().enumerate() {
            let path =
                muscle
                    .path
                    .evaluate(&self.kinematics, &state.q, &state.qd, &mut self.paths[m]);
            state.fiber_length[m] = muscle
                .contraction
                .equilibrium_fiber_length(state.activation[m], path)?;
        }
        Ok(())
    }

    /// Moment arms r = −∂L/∂q of muscle `m` about every free coordinate at the last evaluation
    /// with muscles (written into `out`), m.
    pub fn moment_arms(&self, model: &Model, m: usize, out: &mut [f64]) {
        model.muscles[m]
            .path
            .moment_arms(model, &self.kinematics, &self.paths[m], out);
    }

    /// Assembles, without solving, the mass matrix M, the generalized forces h and their
    /// velocity derivative D = ∂h/∂q̇ of the stiff terms (contact damping and friction, PD and
    /// limit damping, spring viscosity; Coriolis terms are left out), for linearly implicit
    /// integration. Read them with [`Self::mass`], [`Self::generalized_forces`], [`Self::damping`].
    pub fn linearize(
        &mut self,
        model: &Model,
        state: &StateView<'_>,
        controls: &[f64],
        selection: ForceSelection,
    ) {
        self.with_damping = true;
        self.damping.fill(0.0);
        self.assemble(model, state, controls, selection);
        self.with_damping = false;
    }

    /// Mass matrix assembled by the last [`Self::linearize`] or [`Self::mass_matrix`].
    pub fn mass(&self) -> &DMatrix<f64> {
        &self.mass
    }

    /// D = ∂h/∂q̇ assembled by the last [`Self::linearize`].
    pub fn damping(&self) -> &DMatrix<f64> {
        &self.damping
    }

    /// The mass matrix at (q, q̇) (q̇ does not affect it), kg·m² / kg·m / kg.
    pub fn mass_matrix(&mut self, model: &Model, q: &[f64]) -> &DMatrix<f64> {
        let zero = vec![0.0; q.len()];
        self.kinematics.update(model, q, &zero);
        self.begin_rigid_body_terms(model);
        self.finish_rigid_body_terms(model);
        &self.mass
    }

    /// Gravity minus Coriolis/centripetal forces at (q, q̇): `M q̈` with no other force.
    pub fn inertial_and_gravity_forces(
        &mut self,
        model: &Model,
        q: &[f64],
        qd: &[f64],
    ) -> &DVector<f64> {
        self.kinematics.update(model, q, qd);
        self.begin_rigid_body_terms(model);
        self.finish_rigid_body_terms(model);
        &self.forces
    }

    /// Generalized forces assembled by the last evaluation.
    pub fn generalized_forces(&self) -> &DVector<f64> {
        &self.forces
    }

    /// Each segment's own inertia about the ground origin and its gravity and inertial wrench.
    fn begin_rigid_body_terms(&mut self, model: &Model) {
        for (s, segment) in model.segments.iter().enumerate() {
            let motion = &self.kinematics.segments[s];
            let (m, c) = (segment.mass_kg, motion.mass_center);
            let force = (model.gravity - motion.point_acceleration_bias(c)) * m;
            self.composites[s] = Composite {
                mass: m,
                first_moment: c * m,
                inertia_about_origin: segment.inertia_zz + m * c.norm_squared(),
                force,
                torque: -segment.inertia_zz * motion.angular_bias + cross(c, force),
            };
        }
    }

    /// Adds a force (ground, N) acting at ground point `x` of a segment to its wrench.
    fn add_point_force(&mut self, segment: usize, x: Vector2<f64>, force: Vector2<f64>) {
        let composite = &mut self.composites[segment];
        composite.force += force;
        composite.torque += cross(x, force);
    }

    /// Sums inertias and wrenches over subtrees (children first), then projects them on the
    /// coordinate twists: `M_ab = s_aᵀ I_sub(b) s_b` for a on the path of b's segment, and
    /// `h_b = s_bᵀ W_sub(b)` (composite-rigid-body algorithm in planar ground coordinates).
    fn finish_rigid_body_terms(&mut self, model: &Model) {
        for s in (0..model.segments.len()).rev() {
            if let Some(parent) = model.segments[s].parent {
                let child = self.composites[s];
                self.composites[parent].accumulate(&child);
            }
        }
        self.mass.fill(0.0);
        self.forces.fill(0.0);
        for (s, segment) in model.segments.iter().enumerate() {
            let composite = &self.composites[s];
            for &b in &segment.own_coordinates {
                let (omega_b, u_b) = self.kinematics.twists[b].at_origin();
                let moment =
                    composite.inertia_about_origin * omega_b + cross(composite.first_moment, u_b);
                let momentum = u_b * composite.mass + perp(composite.first_moment) * omega_b;
                for &a in &segment.path {
                    let (omega_a, u_a) = self.kinematics.twists[a].at_origin();
                    let entry = omega_a * moment + u_a.dot(&momentum);
                    self.mass[(a, b)] = entry;
                    self.mass[(b, a)] = entry;
                }
                self.forces[b] = omega_b * composite.torque + u_b.dot(&composite.force);
            }
        }
    }

    fn add_contact_forces(&mut self, model: &Model) {
        // OpenSim 4.6 drops the rest of a force's contacts after one separating contact (see
        // `crate::contact`); `ended` is the force whose remaining pairs are skipped.
        let mut ended = None;
        for (i, pair) in model.contact_pairs.iter().enumerate() {
            let motion = self.kinematics.segments[pair.segment];
            let center = (motion.pose * nalgebra::Point2::from(pair.center_in_segment)).coords;
            let height = (center - pair.plane_point).dot(&pair.plane_normal);
            let depth = pair.radius_m - height;
            self.contacts[i] = ContactSample {
                depth_m: depth,
                ..ContactSample::default()
            };
            if depth <= 0.0 || ended == Some(pair.force_index) {
                continue;
            }
            let shift = depth * (0.5 - pair.material.stiffness_share);
            let point =
                center - pair.plane_normal * (height + 0.5 * depth) + pair.plane_normal * shift;
            let Some((force, normal_force)) = pair.material.sphere_force(
                pair.radius_m,
                depth,
                pair.plane_normal,
                motion.point_velocity(point),
            ) else {
                ended = Some(pair.force_index);
                continue;
            };
            self.contacts[i] = ContactSample {
                depth_m: depth,
                point,
                force,
                normal_force_n: normal_force,
            };
            self.add_point_force(pair.segment, point, force);
            if self.with_damping {
                let velocity = motion.point_velocity(point);
                let (along_normal, along_slip) =
                    pair.material
                        .damping(pair.radius_m, depth, pair.plane_normal, velocity);
                let (n, t) = (
                    pair.plane_normal,
                    crate::kinematics::perp(pair.plane_normal),
                );
                // C = c_n·n·nᵀ + c_t·t·tᵀ, the damping of the contact point's velocity.
                let tensor = n * n.transpose() * along_normal + t * t.transpose() * along_slip;
                self.add_point_damping(model, pair.segment, point, &tensor);
            }
        }
    }

    /// Adds every [`ExternalLoad`] to its segment's wrench (and its damper to D).
    fn add_external_loads(&mut self, model: &Model) {
        for i in 0..self.external_loads.len() {
            let load = self.external_loads[i];
            let Some(body) = model.bodies.get(load.body) else {
                continue;
            };
            let Some(segment) = body.segment else {
                continue;
            };
            let motion = &self.kinematics.segments[segment];
            let x =
                (motion.pose * body.pose_in_segment * nalgebra::Point2::from(load.point_in_body_m))
                    .coords;
            let force = load.force_at(x, motion.point_velocity(x));
            self.add_point_force(segment, x, force);
            if self.with_damping && load.damping_n_s_per_m != 0.0 {
                let tensor = nalgebra::Matrix2::identity() * -load.damping_n_s_per_m;
                self.add_point_damping(model, segment, x, &tensor);
            }
        }
    }

    /// Adds `Jᵀ·C·J` to D: a damping `C` (2×2, N·s/m, ground axes) of the velocity of ground
    /// point `x` of a segment, J = ∂ẋ/∂q̇.
    fn add_point_damping(
        &mut self,
        model: &Model,
        segment: usize,
        x: Vector2<f64>,
        tensor: &nalgebra::Matrix2<f64>,
    ) {
        let path = &model.segments[segment].path;
        for (i, &a) in path.iter().enumerate() {
            self.projection[i] = self.kinematics.twists[a].point_jacobian(x);
        }
        let n = self.damping.nrows();
        let damping = self.damping.as_mut_slice();
        for (k, &b) in path.iter().enumerate() {
            let column = tensor * self.projection[k];
            for (i, &a) in path.iter().enumerate() {
                damping[a + b * n] += self.projection[i].dot(&column);
            }
        }
    }

    fn add_passive_forces(&mut self, model: &Model, q: &[f64], qd: &[f64]) {
        for (i, limit) in model.limits.iter().enumerate() {
            let c = limit.coordinate;
            let force = limit.force(q[c], qd[c]);
            self.limit_forces[i] = force;
            self.forces[c] += force;
            if self.with_damping {
                self.damping[(c, c)] += limit.damping_derivative(q[c]);
            }
        }
        for spring in &model.springs {
            let c = spring.coordinate;
            self.forces[c] += spring.force(q[c], qd[c]);
            if self.with_damping {
                self.damping[(c, c)] -= spring.viscosity;
            }
        }
    }

    fn add_actuator_forces(&mut self, model: &Model, q: &[f64], qd: &[f64], targets: &[f64]) {
        for (i, actuator) in model.actuators.iter().enumerate() {
            let c = actuator.coordinate;
            let torque = actuator.torque(targets[i], q[c], qd[c]);
            self.actuator_torques[i] = torque;
            self.forces[c] += torque;
            if self.with_damping && torque.abs() < actuator.max_torque {
                self.damping[(c, c)] -= actuator.kd;
            }
        }
    }

    fn solve(&mut self) -> Result<&[f64], SingularMassMatrix> {
        if !self.factor.factor(&self.mass) {
            return Err(SingularMassMatrix);
        }
        self.accelerations.copy_from(&self.forces);
        self.factor
            .solve_in_place(self.accelerations.as_mut_slice());
        Ok(self.accelerations.as_slice())
    }
}

/// The mass matrix of `model` at `q` (convenience for validation and analysis).
pub fn mass_matrix(model: &Model, q: &[f64]) -> DMatrix<f64> {
    Dynamics::new(model).mass_matrix(model, q).clone()
}

/// Inertia and wrench of a segment or of a subtree, about the ground origin in ground axes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Composite {
    /// Mass, kg.
    mass: f64,
    /// Σ m·c, kg·m.
    first_moment: Vector2<f64>,
    /// Σ (I_c + m|c|²), kg·m².
    inertia_about_origin: f64,
    /// Applied force (gravity, contact) minus m·a₀ of the bias accelerations, N.
    force: Vector2<f64>,
    /// Its moment about the origin, minus I_c·α₀, N·m.
    torque: f64,
}

impl Composite {
    fn accumulate(&mut self, other: &Self) {
        self.mass += other.mass;
        self.first_moment += other.first_moment;
        self.inertia_about_origin += other.inertia_about_origin;
        self.force += other.force;
        self.torque += other.torque;
    }
}

/// z component of the cross product of two in-plane vectors.
#[inline]
fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}
