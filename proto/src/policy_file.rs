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

/// Reads both files from `dir`; the error names the file.
pub fn read_policy(dir: &Path) -> Result<(PolicyArchitecture, PolicyUpdate), PolicyFileError> {
    fn read<M: Message + Default>(path: PathBuf) -> Result<M, PolicyFileError> {
        let bytes = std::fs::read(&path).map_err(|source| PolicyFileError::Read {
            path: path.clone(),
            source,
        })?;
        M::decode(bytes.as_slice()).map_err(|source| PolicyFileError::Decode { path, source })
    }
    Ok((
        read(dir.join(ARCHITECTURE_FILE))?,
        read(dir.join(POLICY_FILE))?,
    ))
}
