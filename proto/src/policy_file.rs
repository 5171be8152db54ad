//! The published policy as a checkpoint keeps it: two protobuf files, `policy_update.pb` (a
//! `gait.v1.PolicyUpdate`: weights and normaliser) and `policy_architecture.pb` (a
//! `gait.v1.PolicyArchitecture`), which every side reads without libtorch. The learner writes
//! them beside its own checkpoint files; `gait eval --checkpoint` reads them.

use std::path::{Path, PathBuf};

use prost::Message;

use crate::v1::{PolicyArchitecture, PolicyUpdate};

/// The published policy weights (a `gait.v1.PolicyUpdate`).
pub const POLICY_FILE: &str = "policy_update.pb";
/// The policy's architecture (a `gait.v1.PolicyArchitecture`).
pub const ARCHITECTURE_FILE: &str = "policy_architecture.pb";

/// Why a checkpoint's policy files could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PolicyFileError {
    /// A file could not be read.
    #[error("reading {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
    /// A file is not the message it should hold.
    #[error("decoding {}: {source}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The failure.
        #[source]
        source: prost::DecodeError,
    },
    /// The policy holds a NaN or an infinity.
    #[error("{}: {what} holds a non-finite value", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The tensor (or normaliser field) at fault.
        what: String,
    },
}

/// Whether `dir` holds a published policy.
pub fn holds_policy(dir: &Path) -> bool {
    dir.join(POLICY_FILE).is_file()
}

/// Writes both files into `dir`.
pub fn write_policy(
    dir: &Path,
    architecture: &PolicyArchitecture,
    update: &PolicyUpdate,
) -> std::io::Result<()> {
    std::fs::write(dir.join(POLICY_FILE), update.encode_to_vec())?;
    std::fs::write(dir.join(ARCHITECTURE_FILE), architecture.encode_to_vec())
}

/// Reads both files from `dir`, refusing a policy whose weights or normaliser are not all
/// finite; the error names the file (and the tensor).
pub fn read_policy(dir: &Path) -> Result<(PolicyArchitecture, PolicyUpdate), PolicyFileError> {
    fn read<M: Message + Default>(path: PathBuf) -> Result<M, PolicyFileError> {
        let bytes = std::fs::read(&path).map_err(|source| PolicyFileError::Read {
            path: path.clone(),
            source,
        })?;
        M::decode(bytes.as_slice()).map_err(|source| PolicyFileError::Decode { path, source })
    }
    let architecture = read(dir.join(ARCHITECTURE_FILE))?;
    let update: PolicyUpdate = read(dir.join(POLICY_FILE))?;
    if let Some(what) = non_finite(&update) {
        return Err(PolicyFileError::NonFinite {
            path: dir.join(POLICY_FILE),
            what,
        });
    }
    Ok((architecture, update))
}

/// The first tensor or normaliser field of `update` holding a NaN or an infinity.
fn non_finite(update: &PolicyUpdate) -> Option<String> {
    let finite = |values: &[f32]| values.iter().all(|v| v.is_finite());
    if let Some(tensor) = update.weights.iter().find(|t| !finite(&t.data)) {
        return Some(format!("tensor {}", tensor.name));
    }
    let normalizer = update.normalizer.as_ref()?;
    [
        ("the normaliser's mean", finite(&normalizer.mean)),
        ("the normaliser's std", finite(&normalizer.std)),
        ("the normaliser's clip", normalizer.clip.is_finite()),
    ]
    .into_iter()
    .find(|(_, ok)| !ok)
    .map(|(what, _)| what.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::v1::{ObservationNormalizer, Tensor};

    #[test]
    fn a_policy_with_a_non_finite_weight_or_normaliser_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("gait-policy-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let architecture = PolicyArchitecture {
            observation_size: 1,
            action_size: 1,
            ..PolicyArchitecture::default()
        };
        let mut update = PolicyUpdate {
            version: 3,
            weights: vec![Tensor {
                name: "layers.0.weight".into(),
                shape: vec![1, 1],
                data: vec![0.5],
            }],
            normalizer: Some(ObservationNormalizer {
                mean: vec![0.0],
                std: vec![1.0],
                clip: 10.0,
            }),
        };
        write_policy(&dir, &architecture, &update).unwrap();
        assert_eq!(
            read_policy(&dir).unwrap(),
            (architecture.clone(), update.clone())
        );

        update.weights[0].data[0] = f32::NAN;
        write_policy(&dir, &architecture, &update).unwrap();
        let error = read_policy(&dir).unwrap_err().to_string();
        assert!(
            error.contains(POLICY_FILE) && error.contains("tensor layers.0.weight"),
            "{error}"
        );
        update.weights[0].data[0] = 0.5;
        update.normalizer.as_mut().unwrap().std[0] = f32::INFINITY;
        write_policy(&dir, &architecture, &update).unwrap();
        let error = read_policy(&dir).unwrap_err().to_string();
        assert!(error.contains("the normaliser's std"), "{error}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
