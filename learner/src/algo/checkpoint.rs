//! Files of a checkpoint directory: safetensors (readable from Python with
//! `safetensors.torch.load_file`) and a `state.json` of counters and generator state.
//!
//! | file | contents |
//! |---|---|
//! | `policy.safetensors` | the behaviour policy as broadcast: `layers.<i>.weight` [out, in], `layers.<i>.bias` \[out\] (f32), PPO also `log_std` \[actions\] |
//! | `value.safetensors` | PPO: the value network, `layers.<i>.*` |
//! | `critic.safetensors`, `target_policy.safetensors`, `target_critic.safetensors` | DDPG: critic and target networks, `layers.<i>.*` |
//! | `optimizer.safetensors` | Adam state per optimiser: `<opt>.<parameter>.exp_avg`, `<opt>.<parameter>.exp_avg_sq`, `<opt>.step` (f64); `<opt>` is `policy`/`value` (PPO) or `actor`/`critic` (DDPG) |
//! | `normalizer.safetensors` | observation statistics (f64): `count`, `mean`, `m2` (Σ squared deviations) and the not yet merged `pending.count`, `pending.mean`, `pending.m2` |
//! | `state.json` | format, algorithm, sizes, policy version, generator state, algorithm-specific state (DDPG: gradient-step budget, replay length and position) |
//! | `batch.safetensors` | PPO: the partly filled batch, its trajectories concatenated: `steps` (i64, one per trajectory), `observations`, `actions`, `log_probs`, `rewards`, `terminated`, `truncated` (0/1), `truncated_observations` (f32) |
//! | `replay.safetensors` | DDPG, when saved with the replay: `observations`, `actions`, `rewards`, `terminated` (0/1), `next_observations` (f32, rows in storage order) |
//!
//! Every floating-point tensor must be finite: [`write_tensors`] refuses to write, and
//! [`read_tensors`] to restore, one holding a NaN or an infinity ([`AlgoError::NonFinite`]), so a
//! diverged policy is neither checkpointed nor resumed.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use tch::{Device, Tensor};

use super::AlgoError;

/// Version of the checkpoint layout written into `state.json` (2: the PPO batch as
/// safetensors, the counters in the learner's own state file).
pub const FORMAT_VERSION: u32 = 2;

/// An error about `file` in `dir`.
pub fn error(dir: &Path, file: &str, message: impl Into<String>) -> AlgoError {
    AlgoError::Checkpoint {
        path: dir.join(file),
        message: message.into(),
    }
}

fn io_error(path: PathBuf, source: std::io::Error) -> AlgoError {
    AlgoError::Io { path, source }
}

/// Writes named tensors (moved to the CPU, made contiguous) to `dir/file`; refuses, writing
/// nothing, when a floating-point tensor holds a NaN or an infinity.
pub fn write_tensors(
    dir: &Path,
    file: &str,
    tensors: &[(String, Tensor)],
) -> Result<(), AlgoError> {
    if let Some(name) = first_non_finite(tensors.iter().map(|(n, t)| (n.as_str(), t))) {
        return Err(non_finite(dir, file, name));
    }
    let cpu: Vec<(&str, Tensor)> = tensors
        .iter()
        .map(|(name, t)| {
            (
                name.as_str(),
                t.detach().to_device(Device::Cpu).contiguous(),
            )
        })
        .collect();
    Tensor::write_safetensors(&cpu, dir.join(file)).map_err(|e| error(dir, file, e.to_string()))
}

/// Reads every tensor of `dir/file` onto `device`; refuses a file whose floating-point tensors
/// are not all finite (a checkpoint of a diverged policy is never restored).
pub fn read_tensors(
    dir: &Path,
    file: &str,
    device: Device,
) -> Result<HashMap<String, Tensor>, AlgoError> {
    let path = dir.join(file);
    if !path.is_file() {
        return Err(error(dir, file, "file is missing"));
    }
    let tensors = Tensor::read_safetensors(&path).map_err(|e| error(dir, file, e.to_string()))?;
    if let Some(name) = first_non_finite(tensors.iter().map(|(n, t)| (n.as_str(), t))) {
        return Err(non_finite(dir, file, name));
    }
    Ok(tensors
        .into_iter()
        .map(|(name, t)| (name, t.to_device(device)))
        .collect())
}

/// The name of the first floating-point tensor holding a NaN or an infinity.
fn first_non_finite<'a>(
    mut tensors: impl Iterator<Item = (&'a str, &'a Tensor)>,
) -> Option<&'a str> {
    tensors
        .find(|(_, t)| t.is_floating_point() && t.isfinite().all().int64_value(&[]) == 0)
        .map(|(name, _)| name)
}

fn non_finite(dir: &Path, file: &str, tensor: &str) -> AlgoError {
    AlgoError::NonFinite {
        path: dir.join(file),
        tensor: tensor.to_string(),
    }
}

/// Writes `value` as pretty JSON to `dir/file`.
pub fn write_json<T: Serialize>(dir: &Path, file: &str, value: &T) -> Result<(), AlgoError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| error(dir, file, e.to_string()))?;
    std::fs::write(dir.join(file), text).map_err(|e| io_error(dir.join(file), e))
}

/// Reads JSON from `dir/file`.
pub fn read_json<T: DeserializeOwned>(dir: &Path, file: &str) -> Result<T, AlgoError> {
    let text = std::fs::read_to_string(dir.join(file)).map_err(|e| io_error(dir.join(file), e))?;
    serde_json::from_str(&text).map_err(|e| error(dir, file, e.to_string()))
}

/// Checks that a saved value equals the configured one.
pub fn expect_equal<T: PartialEq + std::fmt::Debug>(
    dir: &Path,
    key: &str,
    saved: &T,
    configured: &T,
) -> Result<(), AlgoError> {
    if saved == configured {
        Ok(())
    } else {
        Err(error(
            dir,
            "state.json",
            format!("{key} is {saved:?} in the checkpoint but {configured:?} in the configuration"),
        ))
    }
}
