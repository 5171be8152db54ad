//! Rollout actor of gait-rl: a stateless process that registers with the learner, runs the
//! spec's `sim-core` environments with a plain-Rust policy forward pass, and streams trajectory
//! chunks over gRPC (`gait.v1`).
//!
//! - [`policy`]: the MLP forward pass over a batch, from a `PolicyUpdate`.
//! - [`exploration`]: PPO's Gaussian sampling and log-probabilities, DDPG's Ornstein–Uhlenbeck
//!   noise and warm-up steps.
//! - [`rollout`]: the environments of a spec stepped together and cut into chunks.
//! - [`backoff`]: reconnection delays.
//! - [`credentials`]: the token (or its file) and the TLS material a client presents.
//! - [`client`]: registration, policy watch, trajectory stream, reconnection, shutdown.
//! - [`evaluate`]: deterministic episodes of a policy and their gait measures (what the
//!   learner's `Evaluate` returns and `gait eval --checkpoint` computes locally).
//! - [`criteria`]: a scenario's criterion applied to those measures: PASS/FAIL per check and the
//!   score the learner keeps its best checkpoint by.

pub mod backoff;
pub mod client;
pub mod credentials;
pub mod criteria;
pub mod evaluate;
pub mod exploration;
pub mod policy;
pub mod rollout;

pub use backoff::BackoffConfig;
pub use client::{ActorOptions, run};
pub use policy::{PolicyError, PolicyNetwork};
pub use rollout::{Rollout, RolloutError};
