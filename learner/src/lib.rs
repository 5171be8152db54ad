//! Learner of gait-rl: receives trajectories over gRPC, performs PPO and DDPG updates with
//! libtorch (`tch`), broadcasts policy weights, checkpoints and serves remote evaluation.
//!
//! The pieces, in the order data passes them:
//! - [`config`]: the experiment TOML (`[experiment]`, `[network]`, `[ppo]`, `[ddpg]`);
//! - [`run_dir`]: the run directory a run leaves and a resume reads;
//! - [`service`]: the `gait.v1.Learner` gRPC service (with health and reflection), whose
//!   [`wire`] boundary checks every chunk ([`wire::validate`]) and decodes it into a
//!   [`trajectory::Trajectory`], and whose bounded queue feeds
//! - [`training`]: the training loop on its own thread, the owner of the run's counters,
//!   driving an [`algo::Algorithm`], with [`checkpoint_store`], [`metrics`] (Prometheus) and
//!   [`progress`] (stdout, CSV, JSONL), whose disk writes a fault does not stop ([`retry`]),
//!   and [`best`], which judges every checkpoint by the scenario's criterion and keeps the best;
//! - evaluation: deterministic episodes and gait measures, `gait_actor::evaluate` (no
//!   libtorch, so `gait eval` shares it);
//! - [`auth`]: the token check and the refusal to listen beyond loopback without one;
//! - [`bounds`]: the range checks of config keys;
//! - [`limits`]: the service's bounds (`[limits]`);
//! - [`session`]: all of it started and stopped together, what the `gait-learner` binary runs;
//! - [`in_process`]: the actor's rollout and an algorithm in one process, without gRPC (the
//!   learning checks and algorithm tests).

pub mod algo;
pub mod auth;
pub mod best;
pub mod bounds;
pub mod checkpoint_store;
pub mod config;
pub mod dashboard;
pub mod in_process;
pub mod limits;
pub mod metrics;
pub mod progress;
pub mod retry;
pub mod run_dir;
pub mod service;
pub mod session;
pub mod training;
pub mod trajectory;
pub mod wire;
