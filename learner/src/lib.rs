//! Learner of gait-rl.
//!
//! Scope (arrives with the distributed-service issue): receives trajectories over gRPC, performs
//! PPO and DDPG updates with libtorch (`tch`), broadcasts policy weights, checkpoints and serves
//! remote evaluation. Nothing is implemented here yet; the crate exists so the workspace has the
//! layout of the design (`../shared/design/ARCHITECTURE.md`).
