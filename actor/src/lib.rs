//! Rollout actor of gait-rl.
//!
//! Scope (arrives with the distributed-service issue): a stateless process that registers with
//! the learner, runs N `sim-core` environments with a plain-Rust policy forward pass and streams
//! trajectory chunks over gRPC. Nothing is implemented here yet; the crate exists so the
//! workspace has the layout of the design (`../shared/design/ARCHITECTURE.md`).
