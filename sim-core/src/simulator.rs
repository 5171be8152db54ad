//! The step API: `(state, controls, dt) → state`, and the quantities reported per step.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use thiserror::Error;

use crate::dynamics::{Dynamics, ForceSelection};
use crate::integrator::{IntegrationParameters, Integrator};
use crate::kinematics::PointKinematics;
use crate::model::Model;

/// Simulation state: time and the free coordinates with their speeds (state order of
/// [`Model::free_coordinate`]; rad, m, rad/s, m/s).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Time, s.
    pub time_s: f64,
    /// Coordinate values q.
    pub q: Vec<f64>,
    /// Coordinate speeds q̇.
    pub qd: Vec<f64>,
}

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
#[derive(Debug, Clone)]
pub struct Simulator {
    model: Arc<Model>,
    parameters: IntegrationParameters,
    forces: ForceSelection,
    dynamics: Dynamics,
    start_q: Vec<f64>,
    start_qd: Vec<f64>,
    stage_q: Vec<f64>,
    stage_qd: Vec<f64>,
    sum_qd: Vec<f64>,
    sum_qdd: Vec<f64>,
    rosenbrock: Rosenbrock,
}

/// Workspace of the ROS2 step.
#[derive(Debug, Clone)]
struct Rosenbrock {
    mass: DMatrix<f64>,
    iteration: DMatrix<f64>,
    k1_q: DVector<f64>,
    k1_v: DVector<f64>,
    k2_q: DVector<f64>,
    k2_v: DVector<f64>,
    rhs: DVector<f64>,
}

impl Rosenbrock {
    fn new(n: usize) -> Self {
        Self {
            mass: DMatrix::zeros(n, n),
            iteration: DMatrix::zeros(n, n),
            k1_q: DVector::zeros(n),
            k1_v: DVector::zeros(n),
            k2_q: DVector::zeros(n),
            k2_v: DVector::zeros(n),
            rhs: DVector::zeros(n),
        }
    }
}

impl Simulator {
    /// A simulator with the default integration parameters.
    pub fn new(model: Arc<Model>) -> Self {
        Self::with_parameters(model, IntegrationParameters::default())
    }

    /// A simulator with the given integration parameters.
    pub fn with_parameters(model: Arc<Model>, parameters: IntegrationParameters) -> Self {
        let n = model.dof();
        Self {
            dynamics: Dynamics::new(&model),
            model,
            parameters,
            forces: ForceSelection::default(),
            start_q: vec![0.0; n],
            start_qd: vec![0.0; n],
            stage_q: vec![0.0; n],
            stage_qd: vec![0.0; n],
            sum_qd: vec![0.0; n],
            sum_qdd: vec![0.0; n],
            rosenbrock: Rosenbrock::new(n),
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

    /// Advances `state` by `dt_s` seconds with `controls` held constant (one per actuator: the
    /// PD target, rad or m). Never panics: invalid input and divergence come back as errors,
    /// and then `state` is unchanged.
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
        self.start_q.copy_from_slice(&state.q);
        self.start_qd.copy_from_slice(&state.qd);
        let start_time = state.time_s;
        let substeps = self.parameters.substeps(dt_s);
        let h = dt_s / substeps as f64;
        for i in 0..substeps {
            let t = start_time + i as f64 * h;
            let result = match self.parameters.integrator {
                Integrator::Rk4 => self.rk4_step(state, controls, h),
                Integrator::SemiImplicitEuler => self.euler_step(state, controls, h),
                Integrator::Ros2 => self.ros2_step(state, controls, h),
            }
            .map_err(|_| StepError::SingularMassMatrix { time_s: t })
            .and_then(|()| self.check_finite(state, t));
            if let Err(error) = result {
                state.q.copy_from_slice(&self.start_q);
                state.qd.copy_from_slice(&self.start_qd);
                state.time_s = start_time;
                return Err(error);
            }
        }
        state.time_s = start_time + dt_s;
        Ok(())
    }

    fn check_inputs(&self, state: &State, controls: &[f64]) -> Result<(), StepError> {
        let model = &self.model;
        if controls.len() != model.actuators.len() {
            return Err(StepError::ControlCount {
                expected: model.actuators.len(),
                got: controls.len(),
            });
        }
        if let Some((actuator, &value)) = model
            .actuators
            .iter()
            .zip(controls)
            .find(|(_, c)| !c.is_finite())
        {
            return Err(StepError::InvalidControl {
                actuator: actuator.name.clone(),
                value,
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
        Ok(())
    }

    fn check_finite(&self, state: &State, time_s: f64) -> Result<(), StepError> {
        let limit = self.parameters.divergence_speed;
        for i in 0..state.q.len() {
            if !(state.q[i].is_finite() && state.qd[i].is_finite()) {
                return Err(StepError::NonFinite {
                    time_s,
                    coordinate: self.model.free_coordinate(i).name.clone(),
                });
            }
            if state.qd[i].abs() > limit {
                return Err(StepError::Diverged {
                    time_s,
                    coordinate: self.model.free_coordinate(i).name.clone(),
                    speed: state.qd[i],
                    limit,
                });
            }
        }
        Ok(())
    }

    fn euler_step(
        &mut self,
        state: &mut State,
        controls: &[f64],
        h: f64,
    ) -> Result<(), crate::dynamics::SingularMassMatrix> {
        let qdd =
            self.dynamics
                .accelerations(&self.model, &state.q, &state.qd, controls, self.forces)?;
        for i in 0..state.q.len() {
            state.qd[i] += h * qdd[i];
            state.q[i] += h * state.qd[i];
        }
        Ok(())
    }

    fn rk4_step(
        &mut self,
        state: &mut State,
        controls: &[f64],
        h: f64,
    ) -> Result<(), crate::dynamics::SingularMassMatrix> {
        // Stage i is evaluated at yₙ + cᵢ·h·kᵢ₋₁ and weighted by wᵢ/6.
        const NEXT_STAGE: [f64; 3] = [0.5, 0.5, 1.0];
        const WEIGHT: [f64; 4] = [1.0, 2.0, 2.0, 1.0];
        let n = state.q.len();
        self.stage_q.copy_from_slice(&state.q);
        self.stage_qd.copy_from_slice(&state.qd);
        self.sum_qd.fill(0.0);
        self.sum_qdd.fill(0.0);
        for (stage, weight) in WEIGHT.into_iter().enumerate() {
            let a = self.dynamics.accelerations(
                &self.model,
                &self.stage_q,
                &self.stage_qd,
                controls,
                self.forces,
            )?;
            for i in 0..n {
                self.sum_qd[i] += weight * self.stage_qd[i];
                self.sum_qdd[i] += weight * a[i];
                if let Some(c) = NEXT_STAGE.get(stage) {
                    self.stage_q[i] = state.q[i] + c * h * self.stage_qd[i];
                    self.stage_qd[i] = state.qd[i] + c * h * a[i];
                }
            }
        }
        for i in 0..n {
            state.q[i] += h / 6.0 * self.sum_qd[i];
            state.qd[i] += h / 6.0 * self.sum_qdd[i];
        }
        Ok(())
    }

    /// One ROS2 step for y = (q, q̇), f = (q̇, M⁻¹h), with the approximate Jacobian
    /// J = [[0, I], [0, M⁻¹D]] (D = ∂h/∂q̇ of the stiff terms):
    /// W k₁ = f(yₙ), W k₂ = f(yₙ + h·k₁) − 2k₁, yₙ₊₁ = yₙ + h·(3/2·k₁ + 1/2·k₂), W = I − γhJ,
    /// γ = 1 + 1/√2. With this J, W k = r is solved as k_v = (M − γhD)⁻¹ M r_v,
    /// k_q = r_q + γh·k_v; M − γhD is symmetric positive definite (D ≼ 0) and factored once.
    fn ros2_step(
        &mut self,
        state: &mut State,
        controls: &[f64],
        h: f64,
    ) -> Result<(), crate::dynamics::SingularMassMatrix> {
        const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
        let n = state.q.len();
        let model = &self.model;
        let ws = &mut self.rosenbrock;
        self.dynamics
            .linearize(model, &state.q, &state.qd, controls, self.forces);
        ws.mass.copy_from(self.dynamics.mass());
        ws.iteration
            .zip_zip_apply(&ws.mass, self.dynamics.damping(), |w, m, d| {
                *w = m - GAMMA * h * d
            });
        let matrix = std::mem::replace(&mut ws.iteration, DMatrix::zeros(0, 0));
        let Some(factor) = nalgebra::Cholesky::new(matrix) else {
            ws.iteration = DMatrix::zeros(n, n);
            return Err(crate::dynamics::SingularMassMatrix);
        };
        ws.k1_v.copy_from(self.dynamics.generalized_forces());
        factor.solve_mut(&mut ws.k1_v);
        for i in 0..n {
            ws.k1_q[i] = state.qd[i] + GAMMA * h * ws.k1_v[i];
            self.stage_q[i] = state.q[i] + h * ws.k1_q[i];
            self.stage_qd[i] = state.qd[i] + h * ws.k1_v[i];
        }
        let stage = self.dynamics.accelerations(
            model,
            &self.stage_q,
            &self.stage_qd,
            controls,
            self.forces,
        );
        let stage = match stage {
            Ok(a) => a,
            Err(e) => {
                ws.iteration = factor.unpack_dirty();
                return Err(e);
            }
        };
        for i in 0..n {
            ws.k2_v[i] = stage[i] - 2.0 * ws.k1_v[i];
        }
        ws.mass.mul_to(&ws.k2_v, &mut ws.rhs);
        ws.k2_v.copy_from(&ws.rhs);
        factor.solve_mut(&mut ws.k2_v);
        ws.iteration = factor.unpack_dirty();
        for i in 0..n {
            ws.k2_q[i] = self.stage_qd[i] - 2.0 * ws.k1_q[i] + GAMMA * h * ws.k2_v[i];
            state.q[i] += h * (1.5 * ws.k1_q[i] + 0.5 * ws.k2_q[i]);
            state.qd[i] += h * (1.5 * ws.k1_v[i] + 0.5 * ws.k2_v[i]);
        }
        Ok(())
    }

    /// Everything reported about `state` under `controls`: accelerations, body and centre-of-mass
    /// kinematics, contact wrenches, limit forces, actuator torques and powers.
    pub fn outputs(&mut self, state: &State, controls: &[f64]) -> Result<Outputs, StepError> {
        self.check_inputs(state, controls)?;
        let model = Arc::clone(&self.model);
        let qdd = self
            .dynamics
            .accelerations(&model, &state.q, &state.qd, controls, self.forces)
            .map_err(|_| StepError::SingularMassMatrix {
                time_s: state.time_s,
            })?
            .to_vec();
        let kinematics = &self.dynamics.kinematics;
        let bodies: Vec<BodyOutput> = (0..model.bodies.len())
            .map(|b| {
                let pose = kinematics.body_pose(&model, b);
                BodyOutput {
                    origin: kinematics.body_point(&model, b, Vector3::zeros()),
                    mass_center: kinematics.body_point(&model, b, model.bodies[b].mass_center_m),
                    angle_rad: pose.rotation.angle(),
                    angular_velocity_rad_per_s: kinematics.body_angular_velocity(&model, b),
                }
            })
            .collect();
        let contacts = model
            .contact_pairs
            .iter()
            .zip(&self.dynamics.contacts)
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
            .collect();
        let actuator_powers_w = model
            .actuators
            .iter()
            .zip(&self.dynamics.actuator_torques)
            .map(|(a, tau)| tau * state.qd[a.coordinate])
            .collect();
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
        })
    }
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
}

impl Outputs {
    /// `point` relative to the root body's origin (position and velocity differences, ground
    /// axes), as the study's observations use them.
    pub fn relative_to_root(&self, point: &PointKinematics) -> PointKinematics {
        PointKinematics {
            position: point.position - self.root.position,
            velocity: point.velocity - self.root.velocity,
        }
    }
}
