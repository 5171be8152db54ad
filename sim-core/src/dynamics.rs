//! Equations of motion: mass matrix, inertial and gravity forces, applied forces, and q̈.
//!
//! With the segment Jacobians of [`crate::kinematics`], the mass matrix is
//! `M = Σ_s m_s J_vᵀJ_v + I_s J_ωᵀJ_ω` (J_v of the centre of mass), and the generalized forces are
//! `h = Σ_s J_vᵀ m_s (g − a₀,s) − J_ωᵀ I_s α₀,s + Q_contact + Q_limits + Q_springs + Q_actuators`;
//! then `M q̈ = h` is solved by Cholesky factorisation. Each segment only touches the
//! coordinates on its path to ground, so the cost is O(Σ path²) with no allocation.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Vector2};

use crate::kinematics::{Kinematics, perp};
use crate::model::Model;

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

/// Which generalized forces enter an evaluation (all of them by default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForceSelection {
    /// Hunt–Crossley contact.
    pub contact: bool,
    /// Coordinate limit forces and generalized springs.
    pub passive: bool,
    /// PD actuators.
    pub actuators: bool,
}

impl Default for ForceSelection {
    fn default() -> Self {
        Self {
            contact: true,
            passive: true,
            actuators: true,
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
    composites: Vec<Composite>,
    damping: DMatrix<f64>,
    with_damping: bool,
    projection: Vec<f64>,
    /// Per contact pair, at the last evaluation.
    pub contacts: Vec<ContactSample>,
    /// Per coordinate limit force, N·m or N, at the last evaluation.
    pub limit_forces: Vec<f64>,
    /// Per PD actuator, N·m, at the last evaluation.
    pub actuator_torques: Vec<f64>,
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
            composites: vec![Composite::default(); model.segments.len()],
            damping: DMatrix::zeros(n, n),
            with_damping: false,
            projection: vec![0.0; n],
            contacts: vec![ContactSample::default(); model.contact_pairs.len()],
            limit_forces: vec![0.0; model.limits.len()],
            actuator_torques: vec![0.0; model.actuators.len()],
        }
    }

    /// Generalized accelerations q̈ at (q, q̇) with PD `targets` (one per actuator).
    pub fn accelerations(
        &mut self,
        model: &Model,
        q: &[f64],
        qd: &[f64],
        targets: &[f64],
        selection: ForceSelection,
    ) -> Result<&[f64], SingularMassMatrix> {
        self.assemble(model, q, qd, targets, selection);
        self.solve()
    }

    /// Kinematics, then M and h with the selected forces (and D when `with_damping` is set).
    fn assemble(
        &mut self,
        model: &Model,
        q: &[f64],
        qd: &[f64],
        targets: &[f64],
        selection: ForceSelection,
    ) {
        self.kinematics.update(model, q, qd);
        self.begin_rigid_body_terms(model);
        if selection.contact {
            self.add_contact_forces(model);
        }
        self.finish_rigid_body_terms(model);
        if selection.passive {
            self.add_passive_forces(model, q, qd);
        }
        if selection.actuators {
            self.add_actuator_forces(model, q, qd, targets);
        }
    }

    /// Assembles, without solving, the mass matrix M, the generalized forces h and their
    /// velocity derivative D = ∂h/∂q̇ of the stiff terms (contact damping and friction, PD and
    /// limit damping, spring viscosity; Coriolis terms are left out), for linearly implicit
    /// integration. Read them with [`Self::mass`], [`Self::generalized_forces`], [`Self::damping`].
    pub fn linearize(
        &mut self,
        model: &Model,
        q: &[f64],
        qd: &[f64],
        targets: &[f64],
        selection: ForceSelection,
    ) {
        self.with_damping = true;
        self.damping.fill(0.0);
        self.assemble(model, q, qd, targets, selection);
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
                let tangent = crate::kinematics::perp(pair.plane_normal);
                self.add_point_damping(model, pair.segment, point, pair.plane_normal, along_normal);
                self.add_point_damping(model, pair.segment, point, tangent, along_slip);
            }
        }
    }

    /// Adds `c·(Jᵀu)(Jᵀu)ᵀ` to D: a damping `c` (N·s/m) of the velocity along unit `u` of ground
    /// point `x` of a segment.
    fn add_point_damping(
        &mut self,
        model: &Model,
        segment: usize,
        x: Vector2<f64>,
        u: Vector2<f64>,
        c: f64,
    ) {
        if c == 0.0 {
            return;
        }
        let path = &model.segments[segment].path;
        for (i, &a) in path.iter().enumerate() {
            self.projection[i] = self.kinematics.twists[a].point_jacobian(x).dot(&u);
        }
        for (i, &a) in path.iter().enumerate() {
            for (k, &b) in path.iter().enumerate() {
                self.damping[(a, b)] += c * self.projection[i] * self.projection[k];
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
        let n = self.mass.nrows();
        let matrix = std::mem::replace(&mut self.mass, DMatrix::zeros(0, 0));
        let Some(cholesky) = Cholesky::<f64, Dyn>::new(matrix) else {
            self.mass = DMatrix::zeros(n, n);
            return Err(SingularMassMatrix);
        };
        self.accelerations.copy_from(&self.forces);
        cholesky.solve_mut(&mut self.accelerations);
        self.mass = cholesky.unpack_dirty();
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
