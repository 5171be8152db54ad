//! The step API: `(state, controls, dt) → state`, and the quantities reported per step.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use thiserror::Error;

use crate::dynamics::{Dynamics, ExternalLoad, ForceSelection, SingularMassMatrix};
use crate::integrator::{IntegrationParameters, Integrator};
use crate::kinematics::{Kinematics, PointKinematics};
use crate::math::CholeskyFactor;
use crate::model::Model;
use crate::muscle::metabolics::BASAL_W_PER_KG;
use crate::muscle::{Contraction, MetabolicRate, PathMotion};
use crate::state::{State, StateView};

/// Why a step was refused or stopped. The state is left as it was before the step.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StepError {
    /// The number of controls differs from the number of actuators.
    #[error("expected {expected} controls (one per actuator), got {got}")]
    ControlCount {
        /// Actuators of the model.
        expected: usize,
        /// Controls given.
        got: usize,
    },
    /// A control is NaN or infinite.
    #[error("control of actuator '{actuator}' is not finite: {value}")]
    InvalidControl {
        /// Actuator name.
        actuator: String,
        /// The value given.
        value: f64,
    },
    /// The state does not fit the model or holds a non-finite number.
    #[error("invalid state: {0}")]
    InvalidState(String),
    /// The step length is not a positive finite number.
    #[error("step length must be positive and finite, got {0} s")]
    InvalidStep(f64),
    /// The integration produced NaN or infinity.
    #[error("simulation became non-finite at t = {time_s:.6} s in coordinate '{coordinate}'")]
    NonFinite {
        /// Time of the failing integration step, s.
        time_s: f64,
        /// First non-finite coordinate.
        coordinate: String,
    },
    /// A speed grew beyond the divergence limit.
    #[error(
        "simulation diverged at t = {time_s:.6} s: speed of '{coordinate}' is {speed:.3e} (limit {limit})"
    )]
    Diverged {
        /// Time of the failing integration step, s.
        time_s: f64,
        /// Coordinate with the excessive speed.
        coordinate: String,
        /// Its speed, rad/s or m/s.
        speed: f64,
        /// The limit in [`IntegrationParameters::divergence_speed`].
        limit: f64,
    },
    /// The mass matrix lost positive definiteness (non-finite pose).
    #[error("mass matrix is singular at t = {time_s:.6} s")]
    SingularMassMatrix {
        /// Time, s.
        time_s: f64,
    },
}

/// A simulator: one model, one integrator, and the workspace they need (no allocation per step).
///
/// Internally the state is one vector y = [q | q̇ | a | l_M] (coordinates, speeds, muscle
/// activations, fibre lengths) with dy/dt = [q̇ | q̈ | da/dt | dl_M/dt].
#[derive(Debug, Clone)]
pub struct Simulator {
    model: Arc<Model>,
    parameters: IntegrationParameters,
    forces: ForceSelection,
    dynamics: Dynamics,
    start: Vec<f64>,
    y: Vec<f64>,
    stage: Vec<f64>,
    slope: Vec<f64>,
    sum: Vec<f64>,
    rosenbrock: Rosenbrock,
}

/// Workspace of the ROS2 step.
#[derive(Debug, Clone)]
struct Rosenbrock {
    mass: DMatrix<f64>,
    /// Cholesky factor of M − c·D.
    factor: CholeskyFactor,
    k1: Vec<f64>,
    k2: Vec<f64>,
    velocity: DVector<f64>,
    rhs: DVector<f64>,
    /// Diagonal Jacobian of the muscle states: ∂(da/dt)/∂a, then ∂(dl_M/dt)/∂l_M.
    muscle_slopes: Vec<f64>,
    /// Per muscle, ∂(dl_M/dt)/∂L · dL/dt: how fast the fibre velocity changes as the path
    /// moves at its current speed (m/s²), the coupling of the fibre to the skeleton's motion.
    path_coupling: Vec<f64>,
}

/// Sizes of the parts of y.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layout {
    dof: usize,
    muscles: usize,
}

impl Layout {
    fn of(model: &Model) -> Self {
        Self {
            dof: model.dof(),
            muscles: model.muscles.len(),
        }
    }

    fn len(&self) -> usize {
        2 * self.dof + 2 * self.muscles
    }

    /// (q, q̇, a, l_M) slices of a state vector.
    fn split<'a>(&self, y: &'a [f64]) -> (&'a [f64], &'a [f64], &'a [f64], &'a [f64]) {
        let (q, rest) = y.split_at(self.dof);
        let (qd, rest) = rest.split_at(self.dof);
        let (a, l) = rest.split_at(self.muscles);
        (q, qd, a, l)
    }
}

/// dy/dt at `y` into `out`.
fn derivative(
    model: &Model,
    dynamics: &mut Dynamics,
    forces: ForceSelection,
    y: &[f64],
    controls: &[f64],
    out: &mut [f64],
) -> Result<(), SingularMassMatrix> {
    let layout = Layout::of(model);
    let (q, qd, activation, fiber_length) = layout.split(y);
    let view = StateView {
        q,
        qd,
        activation,
        fiber_length,
    };
    let qdd = dynamics.accelerations(model, &view, controls, forces)?;
    let (n, m) = (layout.dof, layout.muscles);
    out[..n].copy_from_slice(qd);
    out[n..2 * n].copy_from_slice(qdd);
    write_muscle_rates(model, dynamics, forces, &mut out[2 * n..2 * n + 2 * m]);
    Ok(())
}

/// da/dt and dl_M/dt of every muscle from the last evaluation (zero when muscles are off or
/// the tendon is rigid).
fn write_muscle_rates(model: &Model, dynamics: &Dynamics, forces: ForceSelection, out: &mut [f64]) {
    let m = model.muscles.len();
    for (i, (muscle, sample)) in model.muscles.iter().zip(&dynamics.muscles).enumerate() {
        let active = forces.muscles;
        out[i] = if active { sample.activation_rate } else { 0.0 };
        out[m + i] = if active && muscle.contraction.has_fiber_length_state() {
            sample.contraction.fiber_velocity_m_per_s
        } else {
            0.0
        };
    }
}

impl Simulator {
    /// A simulator with the default integration parameters.
    pub fn new(model: Arc<Model>) -> Self {
        Self::with_parameters(model, IntegrationParameters::default())
    }

    /// A simulator with the given integration parameters.
    pub fn with_parameters(model: Arc<Model>, parameters: IntegrationParameters) -> Self {
        let layout = Layout::of(&model);
        let (n, size) = (layout.dof, layout.len());
        Self {
            dynamics: Dynamics::new(&model),
            parameters,
            forces: ForceSelection::default(),
            start: vec![0.0; size],
            y: vec![0.0; size],
            stage: vec![0.0; size],
            slope: vec![0.0; size],
            sum: vec![0.0; size],
            rosenbrock: Rosenbrock {
                mass: DMatrix::zeros(n, n),
                factor: CholeskyFactor::new(n),
                k1: vec![0.0; size],
                k2: vec![0.0; size],
                velocity: DVector::zeros(n),
                rhs: DVector::zeros(n),
                muscle_slopes: vec![0.0; 2 * layout.muscles],
                path_coupling: vec![0.0; layout.muscles],
            },
            model,
        }
    }

    /// The model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The integration parameters.
    pub fn parameters(&self) -> &IntegrationParameters {
        &self.parameters
    }

    /// Chooses which forces act (all by default); for validation against references.
    pub fn set_force_selection(&mut self, forces: ForceSelection) {
        self.forces = forces;
    }

    /// Sets the loads from outside the model (ground axes, see [`ExternalLoad`]) that act in every
    /// evaluation of [`Self::step`], [`Self::evaluate`] and [`Self::outputs`] until they are set
    /// again; an empty slice removes them. Allocates only when more loads are set than ever
    /// before. Loads on a body index outside [`Model::bodies`] are ignored.
    pub fn set_external_loads(&mut self, loads: &[ExternalLoad]) {
        self.dynamics.set_external_loads(loads);
    }

    /// The external loads in effect.
    pub fn external_loads(&self) -> &[ExternalLoad] {
        self.dynamics.external_loads()
    }

    /// The equations-of-motion workspace after the last evaluation (per-muscle samples, contact
    /// samples, kinematics).
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    /// Sets the fibre lengths of `state` to equilibrium with their tendons (OpenSim's
    /// `equilibrateMuscles`).
    pub fn equilibrate_muscles(
        &mut self,
        state: &mut State,
    ) -> Result<(), crate::muscle::MuscleError> {
        let model = Arc::clone(&self.model);
        self.dynamics.equilibrate_muscles(&model, state)
    }

    /// Advances `state` by `dt_s` seconds with `controls` held constant (the PD targets, rad or
    /// m, then the muscle excitations, in the order of [`Model::control_names`]). Never panics:
    /// invalid input and divergence come back as errors, and then `state` is unchanged.
    pub fn step(
        &mut self,
        state: &mut State,
        controls: &[f64],
        dt_s: f64,
    ) -> Result<(), StepError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(StepError::InvalidStep(dt_s));
        }
        self.check_inputs(state, controls)?;
        let layout = Layout::of(&self.model);
        let n = layout.dof;
        let m = layout.muscles;
        let load = |y: &mut Vec<f64>| {
            y[..n].copy_from_slice(&state.q);
            y[n..2 * n].copy_from_slice(&state.qd);
            y[2 * n..2 * n + m].copy_from_slice(&state.activation);
            y[2 * n + m..].copy_from_slice(&state.fiber_length);
        };
        load(&mut self.y);
        self.start.copy_from_slice(&self.y);
        let start_time = state.time_s;
        let substeps = self.parameters.substeps(dt_s);
        let h = dt_s / substeps as f64;
        for i in 0..substeps {
            let t = start_time + i as f64 * h;
            match self.parameters.integrator {
                Integrator::Rk4 => self.rk4_step(controls, h),
                Integrator::SemiImplicitEuler => self.euler_step(controls, h),
                Integrator::Ros2 => self.ros2_step(controls, h),
                Integrator::ImplicitEuler => self.implicit_euler_step(controls, h),
            }
            .map_err(|_| StepError::SingularMassMatrix { time_s: t })
            .and_then(|()| self.check_finite(t))?;
        }
        let (q, qd, a, l) = layout.split(&self.y);
        state.q.copy_from_slice(q);
        state.qd.copy_from_slice(qd);
        state.activation.copy_from_slice(a);
        state.fiber_length.copy_from_slice(l);
        state.time_s = start_time + dt_s;
        Ok(())
    }

    fn check_inputs(&self, state: &State, controls: &[f64]) -> Result<(), StepError> {
        let model = &self.model;
        let expected = model.actuators.len() + model.muscles.len();
        if controls.len() != expected {
            return Err(StepError::ControlCount {
                expected,
                got: controls.len(),
            });
        }
        if let Some(i) = controls.iter().position(|c| !c.is_finite()) {
            return Err(StepError::InvalidControl {
                actuator: model.control_names()[i].to_string(),
                value: controls[i],
            });
        }
        if state.q.len() != model.dof() || state.qd.len() != model.dof() {
            return Err(StepError::InvalidState(format!(
                "model has {} free coordinates, state has {} values and {} speeds",
                model.dof(),
                state.q.len(),
                state.qd.len()
            )));
        }
        if state.activation.len() != model.muscles.len()
            || state.fiber_length.len() != model.muscles.len()
        {
            return Err(StepError::InvalidState(format!(
                "model has {} muscles, state has {} activations and {} fibre lengths",
                model.muscles.len(),
                state.activation.len(),
                state.fiber_length.len()
            )));
        }
        if !state.time_s.is_finite() {
            return Err(StepError::InvalidState(format!("time is {}", state.time_s)));
        }
        for i in 0..model.dof() {
            if !(state.q[i].is_finite() && state.qd[i].is_finite()) {
                return Err(StepError::InvalidState(format!(
                    "coordinate '{}' is {} with speed {}",
                    model.free_coordinate(i).name,
                    state.q[i],
                    state.qd[i]
                )));
            }
        }
        for (i, muscle) in model.muscles.iter().enumerate() {
            if !(state.activation[i].is_finite() && state.fiber_length[i].is_finite()) {
                return Err(StepError::InvalidState(format!(
                    "muscle '{}' has activation {} and fibre length {}",
                    muscle.name, state.activation[i], state.fiber_length[i]
                )));
            }
        }
        Ok(())
    }

    /// Checks y after an integration step; restores the step's start on failure.
    fn check_finite(&mut self, time_s: f64) -> Result<(), StepError> {
        let layout = Layout::of(&self.model);
        let n = layout.dof;
        let limit = self.parameters.divergence_speed;
        let name = |i: usize| -> String {
            if i < 2 * n {
                self.model.free_coordinate(i % n).name.clone()
            } else {
                let m = (i - 2 * n) % layout.muscles.max(1);
                format!("{} (muscle state)", self.model.muscles[m].name)
            }
        };
        let error = if let Some(i) = self.y.iter().position(|v| !v.is_finite()) {
            Some(StepError::NonFinite {
                time_s,
                coordinate: name(i),
            })
        } else {
            (n..2 * n)
                .find(|&i| self.y[i].abs() > limit)
                .map(|i| StepError::Diverged {
                    time_s,
                    coordinate: name(i),
                    speed: self.y[i],
                    limit,
                })
        };
        match error {
            Some(error) => {
                self.y.copy_from_slice(&self.start);
                Err(error)
            }
            None => Ok(()),
        }
    }

    /// Semi-implicit Euler: speeds and muscle states first, then coordinates with the new speeds.
    fn euler_step(&mut self, controls: &[f64], h: f64) -> Result<(), SingularMassMatrix> {
        derivative(
            &self.model,
            &mut self.dynamics,
            self.forces,
            &self.y,
            controls,
            &mut self.slope,
        )?;
        let n = self.model.dof();
        for i in n..self.y.len() {
            self.y[i] += h * self.slope[i];
        }
        for i in 0..n {
            self.y[i] += h * self.y[n + i];
        }
        Ok(())
    }

    fn rk4_step(&mut self, controls: &[f64], h: f64) -> Result<(), SingularMassMatrix> {
        // Stage i is evaluated at yₙ + cᵢ·h·kᵢ₋₁ and weighted by wᵢ/6.
        const NEXT_STAGE: [f64; 3] = [0.5, 0.5, 1.0];
        const WEIGHT: [f64; 4] = [1.0, 2.0, 2.0, 1.0];
        self.stage.copy_from_slice(&self.y);
        self.sum.fill(0.0);
        for (stage, weight) in WEIGHT.into_iter().enumerate() {
            derivative(
                &self.model,
                &mut self.dynamics,
                self.forces,
                &self.stage,
                controls,
                &mut self.slope,
            )?;
            for i in 0..self.y.len() {
                self.sum[i] += weight * self.slope[i];
                if let Some(c) = NEXT_STAGE.get(stage) {
                    self.stage[i] = self.y[i] + c * h * self.slope[i];
                }
            }
        }
        for i in 0..self.y.len() {
            self.y[i] += h / 6.0 * self.sum[i];
        }
        Ok(())
    }

    /// Linearizes at y, fills the diagonal muscle-state slopes and factors M − c·D.
    fn linearize_and_factor(&mut self, controls: &[f64], c: f64) -> Result<(), SingularMassMatrix> {
        let model = &self.model;
        let layout = Layout::of(model);
        let (n, m) = (layout.dof, layout.muscles);
        let ws = &mut self.rosenbrock;
        {
            let (q, qd, activation, fiber_length) = layout.split(&self.y);
            let view = StateView {
                q,
                qd,
                activation,
                fiber_length,
            };
            self.dynamics.linearize(model, &view, controls, self.forces);
        }
        write_muscle_rates(model, &self.dynamics, self.forces, &mut self.slope[2 * n..]);
        for (i, (muscle, sample)) in model.muscles.iter().zip(&self.dynamics.muscles).enumerate() {
            let active = self.forces.muscles;
            let fiber = active && muscle.contraction.has_fiber_length_state();
            let slopes = sample.fiber_velocity_slopes;
            ws.muscle_slopes[i] = if active { sample.activation_slope } else { 0.0 };
            ws.muscle_slopes[m + i] = if fiber {
                slopes.per_fiber_length.min(0.0)
            } else {
                0.0
            };
            ws.path_coupling[i] = if fiber {
                slopes.per_path_length * sample.path.lengthening_speed_m_per_s
            } else {
                0.0
            };
        }
        let (mass, damping) = (
            self.dynamics.mass().as_slice(),
            self.dynamics.damping().as_slice(),
        );
        let size = layout.dof;
        if ws
            .factor
            .factor_with(|i, j| mass[i + j * size] - c * damping[i + j * size])
        {
            Ok(())
        } else {
            Err(SingularMassMatrix)
        }
    }

    /// One linearly implicit Euler step (MuJoCo's "implicitfast" scheme extended to the muscle
    /// states): (M − hD)·Δq̇ = h·h(q, q̇), q̇ ← q̇ + Δq̇, q ← q + h·q̇ (semi-implicit in position);
    /// each muscle state x ← x + h·ẋ/(1 − h·∂ẋ/∂x). One evaluation per step.
    fn implicit_euler_step(&mut self, controls: &[f64], h: f64) -> Result<(), SingularMassMatrix> {
        self.linearize_and_factor(controls, h)?;
        let n = self.model.dof();
        let ws = &mut self.rosenbrock;
        ws.velocity.copy_from(self.dynamics.generalized_forces());
        ws.factor.solve_in_place(ws.velocity.as_mut_slice());
        for i in 0..n {
            self.y[n + i] += h * ws.velocity[i];
            self.y[i] += h * self.y[n + i];
        }
        let m = self.model.muscles.len();
        for (j, slope) in ws.muscle_slopes.iter().enumerate() {
            // Fibre lengths also follow the path as it moves over the step.
            let coupling = if j >= m {
                h * ws.path_coupling[j - m]
            } else {
                0.0
            };
            self.y[2 * n + j] += h * (self.slope[2 * n + j] + coupling) / (1.0 - h * slope);
        }
        Ok(())
    }

    /// One ROS2 step for y = (q, q̇, a, l_M) with the approximate Jacobian
    /// J = diag([[0, I], [0, M⁻¹D]], J_a, J_l) (D = ∂h/∂q̇ of the stiff terms; J_a, J_l the
    /// diagonal slopes of the muscle state rates):
    /// W k₁ = f(yₙ), W k₂ = f(yₙ + h·k₁) − 2k₁, yₙ₊₁ = yₙ + h·(3/2·k₁ + 1/2·k₂), W = I − γhJ,
    /// γ = 1 + 1/√2. For the mechanical part W k = r is solved as k_v = (M − γhD)⁻¹ M r_v,
    /// k_q = r_q + γh·k_v (M − γhD is symmetric positive definite, D ≼ 0, factored once); each
    /// muscle state divides by 1 − γh·J.
    fn ros2_step(&mut self, controls: &[f64], h: f64) -> Result<(), SingularMassMatrix> {
        const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
        self.linearize_and_factor(controls, GAMMA * h)?;
        let model = &self.model;
        let (n, m) = (model.dof(), model.muscles.len());
        let ws = &mut self.rosenbrock;
        // The second evaluation overwrites the dynamics' mass matrix; k₂ needs Mₙ.
        ws.mass.copy_from(self.dynamics.mass());
        ws.velocity.copy_from(self.dynamics.generalized_forces());
        ws.factor.solve_in_place(ws.velocity.as_mut_slice());
        for i in 0..n {
            ws.k1[n + i] = ws.velocity[i];
            ws.k1[i] = self.y[n + i] + GAMMA * h * ws.velocity[i];
        }
        for j in 0..2 * m {
            let coupling = if j >= m {
                GAMMA * h * ws.path_coupling[j - m]
            } else {
                0.0
            };
            ws.k1[2 * n + j] =
                (self.slope[2 * n + j] + coupling) / (1.0 - GAMMA * h * ws.muscle_slopes[j]);
        }
        for i in 0..self.y.len() {
            self.stage[i] = self.y[i] + h * ws.k1[i];
        }
        derivative(
            model,
            &mut self.dynamics,
            self.forces,
            &self.stage,
            controls,
            &mut self.slope,
        )?;
        for i in 0..n {
            ws.velocity[i] = self.slope[n + i] - 2.0 * ws.k1[n + i];
        }
        ws.mass.mul_to(&ws.velocity, &mut ws.rhs);
        ws.factor.solve_in_place(ws.rhs.as_mut_slice());
        for i in 0..n {
            ws.k2[n + i] = ws.rhs[i];
            ws.k2[i] = self.slope[i] - 2.0 * ws.k1[i] + GAMMA * h * ws.rhs[i];
        }
        for j in 0..2 * m {
            // The mechanical part of k₂ is −q̇ₙ to first order, so the path moves at −dL/dt.
            let coupling = if j >= m {
                GAMMA * h * ws.path_coupling[j - m]
            } else {
                0.0
            };
            let r = self.slope[2 * n + j] - 2.0 * ws.k1[2 * n + j] - coupling;
            ws.k2[2 * n + j] = r / (1.0 - GAMMA * h * ws.muscle_slopes[j]);
        }
        for i in 0..self.y.len() {
            self.y[i] += h * (1.5 * ws.k1[i] + 0.5 * ws.k2[i]);
        }
        Ok(())
    }

    /// Evaluates the equations of motion at `state` under `controls` without allocating, and
    /// returns the workspace holding what they computed: q̈
    /// ([`Dynamics::last_accelerations`]), body and centre-of-mass kinematics, contact samples,
    /// limit forces, actuator torques and muscle samples. The allocation-free counterpart of
    /// [`Self::outputs`], for observations and rewards in the training loop.
    pub fn evaluate(&mut self, state: &State, controls: &[f64]) -> Result<&Dynamics, StepError> {
        self.check_inputs(state, controls)?;
        let model = Arc::clone(&self.model);
        if self
            .dynamics
            .accelerations(&model, &state.view(), controls, self.forces)
            .is_err()
        {
            return Err(StepError::SingularMassMatrix {
                time_s: state.time_s,
            });
        }
        Ok(&self.dynamics)
    }

    /// Everything reported about `state` under `controls`: accelerations, body and centre-of-mass
    /// kinematics, contact wrenches, limit forces, actuator torques and powers.
    pub fn outputs(&mut self, state: &State, controls: &[f64]) -> Result<Outputs, StepError> {
        self.check_inputs(state, controls)?;
        let model = Arc::clone(&self.model);
        let qdd = self
            .dynamics
            .accelerations(&model, &state.view(), controls, self.forces)
            .map_err(|_| StepError::SingularMassMatrix {
                time_s: state.time_s,
            })?
            .to_vec();
        let kinematics = &self.dynamics.kinematics;
        let bodies = body_outputs(&model, kinematics);
        let contacts = contact_outputs(&model, &self.dynamics, &bodies);
        let actuator_powers_w = model
            .actuators
            .iter()
            .zip(&self.dynamics.actuator_torques)
            .map(|(a, tau)| tau * state.qd[a.coordinate])
            .collect();
        let mut muscle_moments_n_m = vec![0.0; model.dof()];
        let muscles = if self.forces.muscles {
            muscle_outputs(&model, &self.dynamics, &mut muscle_moments_n_m)
        } else {
            Vec::new()
        };
        Ok(Outputs {
            time_s: state.time_s,
            q: state.q.clone(),
            qd: state.qd.clone(),
            qdd,
            center_of_mass: kinematics.center_of_mass(&model),
            root: bodies[model.root_body].origin,
            bodies,
            contacts,
            coordinate_limit_forces: self.dynamics.limit_forces.clone(),
            actuator_torques_n_m: self.dynamics.actuator_torques.clone(),
            actuator_powers_w,
            muscles,
            muscle_moments_n_m,
            basal_metabolic_rate_w: BASAL_W_PER_KG * model.total_mass_kg(),
        })
    }
}

/// Each body's origin, centre of mass, angle and angular velocity at `kinematics`.
fn body_outputs(model: &Model, kinematics: &Kinematics) -> Vec<BodyOutput> {
    (0..model.bodies.len())
        .map(|b| {
            let pose = kinematics.body_pose(model, b);
            BodyOutput {
                origin: kinematics.body_point(model, b, Vector3::zeros()),
                mass_center: kinematics.body_point(model, b, model.bodies[b].mass_center_m),
                angle_rad: pose.rotation.angle(),
                angular_velocity_rad_per_s: kinematics.body_angular_velocity(model, b),
            }
        })
        .collect()
}

/// Each contact pair's depth, force and its torque about the origin of the sphere's body.
fn contact_outputs(
    model: &Model,
    dynamics: &Dynamics,
    bodies: &[BodyOutput],
) -> Vec<ContactOutput> {
    model
        .contact_pairs
        .iter()
        .zip(&dynamics.contacts)
        .map(|(pair, sample)| {
            let origin = bodies[pair.body].origin.position.xy();
            let arm = sample.point - origin;
            ContactOutput {
                depth_m: sample.depth_m,
                point_m: sample.point,
                force_n: sample.force,
                normal_force_n: sample.normal_force_n,
                torque_about_body_origin_n_m: arm.x * sample.force.y - arm.y * sample.force.x,
            }
        })
        .collect()
}

/// Each muscle's state, moment arms (m) and metabolic rate; adds each muscle's moments
/// (moment arm × tendon force, N·m) to `muscle_moments_n_m`, muscle by muscle.
fn muscle_outputs(
    model: &Model,
    dynamics: &Dynamics,
    muscle_moments_n_m: &mut [f64],
) -> Vec<MuscleOutput> {
    (0..model.muscles.len())
        .map(|m| {
            let sample = &dynamics.muscles[m];
            let mut moment_arms_m = vec![0.0; model.dof()];
            dynamics.moment_arms(model, m, &mut moment_arms_m);
            for (moment, arm) in muscle_moments_n_m.iter_mut().zip(&moment_arms_m) {
                *moment += arm * sample.contraction.tendon_force_n;
            }
            MuscleOutput {
                excitation: sample.excitation,
                activation: sample.activation,
                path: sample.path,
                contraction: sample.contraction,
                moment_arms_m,
                metabolic_rate: model.muscles[m].metabolics.rate(
                    sample.excitation,
                    sample.activation,
                    &sample.contraction,
                ),
            }
        })
        .collect()
}

/// Kinematics of one body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyOutput {
    /// Body frame origin in ground.
    pub origin: PointKinematics,
    /// Body centre of mass in ground.
    pub mass_center: PointKinematics,
    /// Orientation of the body frame about +z, rad, in (−π, π].
    pub angle_rad: f64,
    /// Angular velocity about +z, rad/s.
    pub angular_velocity_rad_per_s: f64,
}

/// Contact wrench of one sphere–plane pair (ground axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactOutput {
    /// Penetration, m (≤ 0 when apart).
    pub depth_m: f64,
    /// Point of application, m.
    pub point_m: Vector2<f64>,
    /// Force on the sphere's body, N.
    pub force_n: Vector2<f64>,
    /// Its normal part, N.
    pub normal_force_n: f64,
    /// Moment of the force about the body's origin (about +z), N·m.
    pub torque_about_body_origin_n_m: f64,
}

/// What is reported about one state (see [`Simulator::outputs`]). Vectors follow the model's
/// orders: free coordinates, [`Model::bodies`], [`Model::contact_pairs`],
/// [`Model::coordinate_limits`], [`Model::actuators`].
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// Time, s.
    pub time_s: f64,
    /// Coordinates, rad or m.
    pub q: Vec<f64>,
    /// Speeds, rad/s or m/s.
    pub qd: Vec<f64>,
    /// Accelerations, rad/s² or m/s².
    pub qdd: Vec<f64>,
    /// Per body.
    pub bodies: Vec<BodyOutput>,
    /// Whole-body centre of mass.
    pub center_of_mass: PointKinematics,
    /// Origin of the root body (pelvis).
    pub root: PointKinematics,
    /// Per contact pair.
    pub contacts: Vec<ContactOutput>,
    /// Per coordinate limit force, N·m or N.
    pub coordinate_limit_forces: Vec<f64>,
    /// Per PD actuator, N·m.
    pub actuator_torques_n_m: Vec<f64>,
    /// Per PD actuator, τ·q̇, W.
    pub actuator_powers_w: Vec<f64>,
    /// Per muscle ([`Model::muscles`]; empty when muscle forces are off).
    pub muscles: Vec<MuscleOutput>,
    /// Per free coordinate, the generalized force of all muscle tensions Σ r·F_T, N·m or N.
    pub muscle_moments_n_m: Vec<f64>,
    /// The whole body's basal metabolic rate, 1.51 W/kg × body mass (Wang et al. 2012), W.
    pub basal_metabolic_rate_w: f64,
}

/// What is reported about one muscle (see [`Outputs::muscles`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleOutput {
    /// Excitation used, clamped to [a_min, 1].
    pub excitation: f64,
    /// Activation used, clamped to [a_min, 1].
    pub activation: f64,
    /// Path length and lengthening speed.
    pub path: PathMotion,
    /// Fibre and tendon: lengths, fibre velocity, tendon (= muscle–tendon) force, active and
    /// passive fibre forces, pennation, curve multipliers.
    pub contraction: Contraction,
    /// Moment arm about each free coordinate, r = −∂L/∂q, m (dimensionless for translations).
    pub moment_arms_m: Vec<f64>,
    /// Wang et al. 2012 metabolic rate in its four parts, W.
    pub metabolic_rate: MetabolicRate,
}

impl Outputs {
    /// Whole-body metabolic rate: basal rate plus every muscle's four parts, W.
    pub fn metabolic_rate_w(&self) -> f64 {
        self.basal_metabolic_rate_w
            + self
                .muscles
                .iter()
                .map(|m| m.metabolic_rate.total_w())
                .sum::<f64>()
    }

    /// `point` relative to the root body's origin (position and velocity differences, ground
    /// axes), as the study's observations use them.
    pub fn relative_to_root(&self, point: &PointKinematics) -> PointKinematics {
        PointKinematics {
            position: point.position - self.root.position,
            velocity: point.velocity - self.root.velocity,
        }
    }
}

impl Model {
    /// The default state: every free coordinate at its default value and speed, every muscle at
    /// its default activation with its fibre in equilibrium with its tendon, time 0. (Defined
    /// here, above the dynamics it runs; the model itself is data.)
    pub fn default_state(&self) -> State {
        let activation: Vec<f64> = self.muscles.iter().map(|m| m.default_activation).collect();
        let mut state = State {
            time_s: 0.0,
            q: self.default_q(),
            qd: self.default_qd(),
            activation,
            fiber_length: vec![0.0; self.muscles.len()],
        };
        // A default state with an unbalanced fibre would start with a force transient; fibres in
        // equilibrium with their tendons are what OpenSim's equilibrateMuscles gives. A muscle
        // that cannot be balanced keeps its optimal fibre length.
        let mut dynamics = Dynamics::new(self);
        if dynamics.equilibrate_muscles(self, &mut state).is_err() {
            for (length, muscle) in state.fiber_length.iter_mut().zip(&self.muscles) {
                *length = muscle.contraction.parameters().optimal_fiber_length_m;
            }
        }
        state
    }
}
