//! The record of an evaluation episode, one row per control step (the initial state first):
//! everything `gait sim --outputs` gives of the body, the step's reward terms and the reference
//! at the same instant, so that `gait eval --out` writes a file OpenSim and a spreadsheet open.
//!
//! Columns, SI units in the names (radians for angles):
//! 1. the motion: `time`, then every coordinate of the model (locked ones at their value);
//!    [`Trajectory::motion_columns`] counts these, which alone make an OpenSim motion (`.mot`);
//! 2. the rest of the state ([`columns::state_labels`]): `<coordinate>_speed`, each muscle's
//!    `_activation` and `_fiber_length`;
//! 3. the outputs at that state with the step's controls ([`columns::outputs_labels`], without
//!    its time): accelerations, body and centre-of-mass kinematics, contact forces per sphere,
//!    limit forces, actuator torques and powers, per muscle excitation, activation, lengths,
//!    velocities, forces, moment arms and metabolic rates, muscle moments per coordinate and
//!    the whole-body metabolic rate;
//! 4. per foot (the model's contact forces), the ground reaction force on it
//!    `<foot>_grf_x_n`, `_grf_y_n` and its centre of pressure `<foot>_cop_x_m`, `_cop_y_m`
//!    (the force-weighted mean of the spheres' contact points; 0 while the vertical force is
//!    below [`MIN_COP_FORCE_N`]);
//! 5. `reward_<term>` for each reward term of the step (0 on the initial row);
//! 6. imitation: the reference, `<coordinate>_reference` per free coordinate and
//!    `com_reference_x_m`, `com_reference_y_m`; kick: the ball, `ball_x_m`, `ball_y_m`,
//!    `ball_velocity_x_m_per_s`, `ball_velocity_y_m_per_s`.
//!
//! The pendulum records `time`, `theta`, `theta_dot` and its reward terms.

use gait_proto::v1::Trajectory;
use sim_core::columns;
use sim_core::task::{Environment, TaskEnv};
use sim_core::{Model, Simulator, State};

/// Vertical ground reaction force below which a foot's centre of pressure is reported as 0, N:
/// 1 % of a 75 kg body's weight, where a two-sphere foot's contact points are mere touches.
pub const MIN_COP_FORCE_N: f64 = 7.5;

/// Rows of one episode being recorded.
pub(super) struct EpisodeRecorder {
    columns: Vec<String>,
    motion_columns: usize,
    /// Columns of the outputs (part 3).
    outputs_width: usize,
    values: Vec<f64>,
    /// Contact pairs of each foot (grouped by contact force).
    feet: Vec<Vec<usize>>,
    /// A copy of the environment's simulator, for the outputs of each state.
    simulator: Option<Simulator>,
}

impl EpisodeRecorder {
    pub(super) fn new(env: &TaskEnv) -> Self {
        let terms = env.reward_terms().iter().map(|t| format!("reward_{t}"));
        let Some((model, simulator)) = body(env) else {
            let mut columns = vec!["time".to_string(), "theta".into(), "theta_dot".into()];
            columns.extend(terms);
            return Self {
                columns,
                motion_columns: 3,
                outputs_width: 0,
                values: Vec::new(),
                feet: Vec::new(),
                simulator: None,
            };
        };
        let mut columns = columns::state_labels(model);
        let motion_columns = 1 + model.coordinates().len();
        let outputs = columns::outputs_labels(model);
        let outputs_width = outputs.len() - 1;
        columns.extend(outputs.into_iter().skip(1));
        let feet = model.feet();
        for foot in &feet {
            columns.extend(
                ["grf_x_n", "grf_y_n", "cop_x_m", "cop_y_m"].map(|q| format!("{}_{q}", foot.name)),
            );
        }
        columns.extend(terms);
        match env {
            TaskEnv::Imitation(_) => {
                columns.extend(
                    (0..model.dof())
                        .map(|i| format!("{}_reference", model.free_coordinate(i).name)),
                );
                columns.extend(["com_reference_x_m".into(), "com_reference_y_m".into()]);
            }
            TaskEnv::Kick(_) => columns.extend(
                [
                    "ball_x_m",
                    "ball_y_m",
                    "ball_velocity_x_m_per_s",
                    "ball_velocity_y_m_per_s",
                ]
                .map(String::from),
            ),
            TaskEnv::Pendulum(_) => {}
        }
        Self {
            columns,
            motion_columns,
            outputs_width,
            values: Vec::new(),
            feet: feet.into_iter().map(|f| f.contact_pairs).collect(),
            simulator: Some(simulator.clone()),
        }
    }

    /// Appends the row of the environment's current state at `time_s`, with the reward terms
    /// of the step that led to it (`None` for the initial state: zeros).
    pub(super) fn record(&mut self, env: &TaskEnv, time_s: f64, reward_terms: Option<&[f64]>) {
        let start = self.values.len();
        match env {
            TaskEnv::Pendulum(p) => self.values.extend([time_s, p.angle_rad, p.speed_rad_per_s]),
            TaskEnv::Imitation(e) => self.record_body(e.model(), e.state(), e.controls(), time_s),
            TaskEnv::Kick(e) => {
                // The stance holds and the ball's reactions of the last integration piece.
                if let Some(simulator) = self.simulator.as_mut() {
                    simulator.clone_from(e.simulator());
                }
                self.record_body(e.model(), e.state(), e.controls(), time_s);
            }
        }
        let terms = env.reward_terms().len();
        match reward_terms {
            Some(values) => self.values.extend_from_slice(&values[..terms]),
            None => self.values.extend(std::iter::repeat_n(0.0, terms)),
        }
        match env {
            TaskEnv::Imitation(e) => {
                // The pose with the pelvis advanced by the completed cycles, as the episode
                // started from (a frame's own coordinates are those of its cycle).
                let step = e.start_sample() + e.steps();
                let dof = e.model().dof();
                let (mut q, mut qd) = (vec![0.0; dof], vec![0.0; dof]);
                e.reference().pose(step, &mut q, &mut qd);
                self.values.extend_from_slice(&q);
                let com = e.reference().frame(step).center_of_mass;
                self.values.extend([com.x, com.y]);
            }
            TaskEnv::Kick(e) => {
                let ball = e.ball();
                self.values.extend([
                    ball.position_m.x,
                    ball.position_m.y,
                    ball.velocity_m_per_s.x,
                    ball.velocity_m_per_s.y,
                ]);
            }
            TaskEnv::Pendulum(_) => {}
        }
        debug_assert_eq!(self.values.len() - start, self.columns.len());
    }

    /// State, outputs and feet of a body at `time_s`; a state the simulator refuses (a
    /// diverged last step) is written as NaN outputs.
    fn record_body(&mut self, model: &Model, state: &State, controls: &[f64], time_s: f64) {
        let mut timed = columns::state_row(model, state);
        timed[0] = time_s;
        self.values.extend(timed);
        let outputs = self
            .simulator
            .as_mut()
            .and_then(|s| s.outputs(state, controls).ok());
        let Some(outputs) = outputs else {
            let missing = self.outputs_width + 4 * self.feet.len();
            self.values.extend(std::iter::repeat_n(f64::NAN, missing));
            return;
        };
        self.values
            .extend(columns::outputs_row(&outputs).into_iter().skip(1));
        for pairs in &self.feet {
            let (mut force_x, mut force_y, mut moment_x, mut moment_y) = (0.0, 0.0, 0.0, 0.0);
            for &j in pairs {
                let c = &outputs.contacts[j];
                force_x += c.force_n.x;
                force_y += c.force_n.y;
                moment_x += c.force_n.y * c.point_m.x;
                moment_y += c.force_n.y * c.point_m.y;
            }
            let (cop_x, cop_y) = if force_y >= MIN_COP_FORCE_N {
                (moment_x / force_y, moment_y / force_y)
            } else {
                (0.0, 0.0)
            };
            self.values.extend([force_x, force_y, cop_x, cop_y]);
        }
    }

    pub(super) fn finish(self) -> Trajectory {
        Trajectory {
            columns: self.columns,
            values: self.values,
            motion_columns: self.motion_columns as u32,
        }
    }
}

/// The model and simulator of an environment with a body.
fn body(env: &TaskEnv) -> Option<(&Model, &Simulator)> {
    match env {
        TaskEnv::Imitation(e) => Some((e.model(), e.simulator())),
        TaskEnv::Kick(e) => Some((e.model(), e.simulator())),
        TaskEnv::Pendulum(_) => None,
    }
}
