//! # sim-core — the native gait simulator of gait-rl
//!
//! Planar (sagittal) musculoskeletal models in reduced coordinates: OpenSim model import, rigid
//! multibody dynamics with gravity, Hunt–Crossley foot contact with friction, coordinate limit
//! forces, generalized springs and PD torque actuation, integrated with a fixed step.
//! Everything follows OpenSim's conventions (SI units, radians, x forward, y up, z right) and is
//! checked against OpenSim 4.6 by the repository's reference tests.
//!
//! ```no_run
//! use sim_core::{Actuation, Model, Simulator};
//! let model = Model::load_default()?.with_actuation(Actuation::Torque)?;
//! let mut sim = Simulator::new(model.into());
//! let mut state = sim.model().default_state();
//! let targets = sim.model().default_controls();
//! sim.step(&mut state, &targets, 0.01)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod actuation;
pub mod analysis;
pub mod columns;
pub mod contact;
pub mod dynamics;
pub mod integrator;
pub mod kinematics;
pub mod loader;
pub mod math;
pub mod model;
pub mod muscle;
pub mod osim;
pub mod passive_forces;
pub mod simulator;
pub mod skeleton;
pub mod state;
pub mod state_file;
pub mod storage;
pub mod task;

pub use integrator::{IntegrationParameters, Integrator};
pub use model::{Actuation, Model, ModelDescription, ModelError, Variant};
pub use simulator::{MuscleOutput, Outputs, Simulator, StepError};
pub use state::State;
pub use storage::{Table, TableError};
