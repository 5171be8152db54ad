//! Learner of gait-rl: receives trajectories over gRPC, performs PPO and DDPG updates with
//! libtorch (`tch`), broadcasts policy weights, checkpoints and serves remote evaluation.

/// libtorch's CPU/CUDA device choice.
pub fn default_device() -> tch::Device {
    tch::Device::cuda_if_available()
}
