//! The imitation task: reference motions, observations, rewards, terminations, episodes and the
//! scenarios of the study, as environments with `reset` and `step` (one or a batch).
//!
//! ```no_run
//! use sim_core::task::{Environment, TaskEnv, load_scenario};
//! let config = load_scenario("walk_torque")?;
//! let mut env = TaskEnv::new(&config)?;
//! let mut observation = vec![0.0; env.observation_size()];
//! let mut terms = vec![0.0; env.reward_terms().len()];
//! env.reset(1, &mut observation);
//! let action = vec![0.0; env.action_space().len()];
//! let result = env.step(&action, &mut observation, &mut terms);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod action;
pub mod config;
pub mod criterion;
pub mod environment;
pub mod episode;
pub mod error;
pub mod imitation;
pub mod kick;
pub mod observation;
pub mod pendulum;
pub mod reference;
pub mod reward;
pub mod scenario;
pub mod termination;
pub mod vector;

pub use config::{ConfigError, ScenarioConfig, ScenarioKind};
pub use criterion::CriterionConfig;
pub use environment::{ActionSpace, Environment, EpisodeStatus, StepResult, Termination};
pub use error::ScenarioError;
pub use imitation::ImitationEnv;
pub use scenario::{DEFAULT_SCENARIO, TaskEnv, builtin_scenarios, load_scenario};
pub use vector::{VectorEnv, episode_seed};
