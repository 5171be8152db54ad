//! Checkpoints on disk: `checkpoints/<version, 12 digits>/` holding the algorithm's files
//! (weights as safetensors, optimiser, normaliser, RNG, optionally the replay buffer), the
//! published policy (`policy_update.pb`, `policy_architecture.pb`: protobuf, readable without
//! libtorch; [`gait_proto::policy_file`]), `learner_state.json` (the learner's counters and a
//! manifest of every file with its size and SHA-256) and `learner_state.sha256` (the SHA-256 of
//! the state file; [`gait_proto::manifest`]).
//!
//! A checkpoint is written into `checkpoints/.tmp-<version>`, every file and the directory are
//! fsynced, it is renamed into place and the parent directory fsynced; the newest K are kept.
//! A save that fails (disk full, a read-only volume, a tensor that is not finite) removes its
//! temporary directory and leaves the checkpoints before it as they were.
//! One whose state file is missing or fails its digest, or whose files do not match the
//! manifest (missing, another size, another SHA-256), is incomplete: it is set aside
//! (`.corrupt-<version>`) with an error naming the file, and never loaded. A checkpoint written
//! before checksums (sizes only) is still read, with a warning.

use std::path::{Path, PathBuf};

use anyhow::Context;
pub use gait_proto::manifest::STATE_FILE;
use gait_proto::manifest::{self, Integrity, Manifest};
use serde::{Deserialize, Serialize};

use crate::algo::{AlgoError, Algorithm, Ingest};
use crate::run_dir::sync_dir;
use crate::wire;

/// What the learner counts besides the algorithm's state, restored on resume.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingState {
    /// Policy version of the checkpoint.
    pub version: u64,
    /// Environment steps received.
    pub env_steps: u64,
    /// Finished episodes.
    pub episodes: u64,
    /// Algorithm updates.
    pub updates: u64,
    /// Training wall time, s, summed over the run's starts.
    pub wall_time_s: f64,
    /// Chunks the algorithm used.
    pub accepted_chunks: u64,
    /// Chunks dropped as stale.
    pub stale_chunks: u64,
    /// Environment steps of the stale chunks.
    #[serde(default)]
    pub stale_steps: u64,
    /// Σ policy lag of the accepted chunks, versions (the mean is
    /// [`Self::mean_policy_lag`]).
    #[serde(default)]
    pub policy_lag_sum: u64,
    /// FNV-1a hash of the run's config and scenario text when the checkpoint was written.
    pub config_hash: String,
    /// Every other file of the checkpoint with its size and SHA-256 (the state file's `files`
    /// and `sha256` keys).
    #[serde(flatten)]
    pub manifest: Manifest,
}

impl TrainingState {
    /// Counts what the algorithm did with one trajectory of `episodes` finished episodes.
    pub fn count(&mut self, ingest: Ingest, episodes: usize) {
        self.episodes += episodes as u64;
        match ingest {
            Ingest::Accepted { steps, lag } => {
                self.env_steps += steps as u64;
                self.accepted_chunks += 1;
                self.policy_lag_sum += lag;
            }
            Ingest::Stale { steps, .. } => {
                self.env_steps += steps as u64;
                self.stale_chunks += 1;
                self.stale_steps += steps as u64;
            }
        }
    }

    /// Mean policy lag of the accepted chunks, versions (0 before any).
    pub fn mean_policy_lag(&self) -> f64 {
        if self.accepted_chunks == 0 {
            0.0
        } else {
            self.policy_lag_sum as f64 / self.accepted_chunks as f64
        }
    }
}

/// A complete checkpoint found on disk.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// Its directory.
    pub path: PathBuf,
    /// Its state file.
    pub state: TrainingState,
}

/// A checkpoint found on disk that cannot be used.
#[derive(Debug)]
pub struct Rejected {
    /// Its directory as found.
    pub path: PathBuf,
    /// Where it was set aside (`.corrupt-<version>`).
    pub set_aside_as: PathBuf,
    /// Why: the file at fault and what is wrong with it.
    pub reason: anyhow::Error,
}

/// The checkpoints of a run as [`CheckpointStore::scan`] found them.
#[derive(Debug, Default)]
pub struct Scan {
    /// The complete ones, newest first.
    pub complete: Vec<Checkpoint>,
    /// The incomplete or corrupt ones, newest first, now set aside.
    pub rejected: Vec<Rejected>,
}

/// Why [`CheckpointStore::save`] wrote no checkpoint; either way its temporary directory is
/// gone and the checkpoints before it are untouched.
#[derive(Debug, thiserror::Error)]
pub enum SaveError {
    /// A tensor of the algorithm's state (policy, value or critic, optimiser, normaliser)
    /// holds a NaN or an infinity: a checkpoint that would resume a diverged run is refused.
    #[error("refused: {0}")]
    NonFinite(AlgoError),
    /// Writing failed (disk full, a read-only volume, a path that is not a directory).
    #[error("{0:#}")]
    Write(anyhow::Error),
}

/// The checkpoints directory of a run.
#[derive(Debug, Clone)]
pub struct CheckpointStore {
    dir: PathBuf,
    keep: usize,
}

impl CheckpointStore {
    /// The store in `dir`, keeping the newest `keep` (≥ 1) checkpoints.
    pub fn new(dir: PathBuf, keep: usize) -> Self {
        Self {
            dir,
            keep: keep.max(1),
        }
    }

    /// The checkpoints directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The directory of the checkpoint of `version`.
    pub fn path_of(&self, version: u64) -> PathBuf {
        self.dir.join(format!("{version:012}"))
    }

    /// Tidies what an interrupted save left: temporary directories are removed, and a
    /// checkpoint moved aside to be replaced is put back when its replacement never arrived.
    pub fn recover(&self) -> std::io::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        for entry in std::fs::read_dir(&self.dir)? {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(".tmp-") {
                tracing::warn!(
                    "removing the interrupted checkpoint {}",
                    entry.path().display()
                );
                std::fs::remove_dir_all(entry.path())?;
            } else if let Some(version) = name.strip_prefix(".replaced-") {
                let target = self.dir.join(version);
                if target.exists() {
                    std::fs::remove_dir_all(entry.path())?;
                } else {
                    std::fs::rename(entry.path(), target)?;
                }
            }
        }
        sync_dir(&self.dir)
    }

    /// Writes a checkpoint of `algorithm` with `state` (its manifest is filled in), atomically,
    /// then removes all but the newest K. Returns its directory. On error nothing of it is
    /// left: its temporary directory is removed, and a checkpoint of the same version it was to
    /// replace is put back.
    pub fn save(
        &self,
        algorithm: &dyn Algorithm,
        include_replay: bool,
        state: &TrainingState,
    ) -> Result<PathBuf, SaveError> {
        let version = state.version;
        let temporary = self.dir.join(format!(".tmp-{version:012}"));
        let saved = write_temporary(&temporary, algorithm, include_replay, state).and_then(|()| {
            self.install(&temporary, version)
                .map_err(|e| SaveError::Write(e.into()))
        });
        match saved {
            Ok(target) => {
                if let Err(e) = self.prune() {
                    tracing::warn!("removing old checkpoints in {}: {e}", self.dir.display());
                }
                Ok(target)
            }
            Err(e) => {
                if temporary.is_dir()
                    && let Err(removing) = std::fs::remove_dir_all(&temporary)
                {
                    tracing::warn!(
                        "removing the partial checkpoint {}: {removing}",
                        temporary.display()
                    );
                }
                Err(e)
            }
        }
    }

    /// Renames the written `temporary` into place as the checkpoint of `version`.
    fn install(&self, temporary: &Path, version: u64) -> std::io::Result<PathBuf> {
        let target = self.path_of(version);
        if target.exists() {
            // A checkpoint of the same version (no update since): replace it.
            let aside = self.dir.join(format!(".replaced-{version:012}"));
            std::fs::rename(&target, &aside)?;
            if let Err(e) = std::fs::rename(temporary, &target) {
                std::fs::rename(&aside, &target)?;
                return Err(e);
            }
            sync_dir(&self.dir)?;
            std::fs::remove_dir_all(&aside)?;
        } else {
            std::fs::rename(temporary, &target)?;
        }
        sync_dir(&self.dir)?;
        Ok(target)
    }

    /// Checkpoint directories by version, newest first (complete or not).
    fn versions(&self) -> std::io::Result<Vec<(u64, PathBuf)>> {
        let mut found = Vec::new();
        if !self.dir.exists() {
            return Ok(found);
        }
        for entry in std::fs::read_dir(&self.dir)? {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.len() == 12
                && name.bytes().all(|b| b.is_ascii_digit())
                && let Ok(version) = name.parse::<u64>()
            {
                found.push((version, entry.path()));
            }
        }
        found.sort_by_key(|(version, _)| std::cmp::Reverse(*version));
        Ok(found)
    }

    /// The complete checkpoints, newest first (see [`Self::scan`]).
    pub fn complete(&self) -> std::io::Result<Vec<Checkpoint>> {
        Ok(self.scan()?.complete)
    }

    /// The complete checkpoints, newest first, and those that are not: incomplete or corrupt
    /// ones are set aside (renamed `.corrupt-<version>`, kept for inspection) with an error
    /// naming the file at fault, so they never count among the K kept nor collide with a later
    /// checkpoint of their version.
    pub fn scan(&self) -> std::io::Result<Scan> {
        let mut scan = Scan::default();
        for (_, path) in self.versions()? {
            match check(&path) {
                Ok(state) => scan.complete.push(Checkpoint { path, state }),
                Err(reason) => {
                    tracing::error!("checkpoint {} is not used: {reason:#}", path.display());
                    let set_aside_as = self.set_aside(&path)?;
                    scan.rejected.push(Rejected {
                        path,
                        set_aside_as,
                        reason,
                    });
                }
            }
        }
        Ok(scan)
    }

    /// Renames a checkpoint that cannot be used to `.corrupt-<version>`.
    pub fn set_aside(&self, path: &Path) -> std::io::Result<PathBuf> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut aside = self.dir.join(format!(".corrupt-{name}"));
        let mut k = 2;
        while aside.exists() {
            aside = self.dir.join(format!(".corrupt-{name}-{k}"));
            k += 1;
        }
        std::fs::rename(path, &aside)?;
        sync_dir(&self.dir)?;
        tracing::warn!("set {} aside as {}", path.display(), aside.display());
        Ok(aside)
    }

    /// Removes all but the newest K checkpoints.
    fn prune(&self) -> std::io::Result<()> {
        for (_, path) in self.versions()?.into_iter().skip(self.keep) {
            std::fs::remove_dir_all(&path)?;
        }
        sync_dir(&self.dir)
    }
}

/// Writes the checkpoint into the empty directory `temporary`: the algorithm's files, the
/// published policy, then the state file with the manifest of them all; everything fsynced.
fn write_temporary(
    temporary: &Path,
    algorithm: &dyn Algorithm,
    include_replay: bool,
    state: &TrainingState,
) -> Result<(), SaveError> {
    if temporary.exists() {
        std::fs::remove_dir_all(temporary)
            .with_context(|| format!("removing {}", temporary.display()))
            .map_err(SaveError::Write)?;
    }
    std::fs::create_dir_all(temporary)
        .with_context(|| format!("creating {}", temporary.display()))
        .map_err(SaveError::Write)?;
    algorithm
        .save(temporary, include_replay)
        .map_err(|e| match e {
            AlgoError::NonFinite { .. } => SaveError::NonFinite(e),
            e => SaveError::Write(anyhow::Error::new(e).context("saving the algorithm")),
        })?;
    write_policy_and_state(temporary, algorithm, state)
        .map_err(|e| SaveError::Write(e.context(format!("in {}", temporary.display()))))
}

/// Writes the published policy and the state file with the manifest of every file, then
/// fsyncs them all.
fn write_policy_and_state(
    temporary: &Path,
    algorithm: &dyn Algorithm,
    state: &TrainingState,
) -> anyhow::Result<()> {
    gait_proto::policy_file::write_policy(
        temporary,
        &wire::policy_architecture(&algorithm.architecture()),
        &wire::policy_update(&algorithm.policy()),
    )
    .context("writing the published policy")?;
    let mut state = state.clone();
    state.manifest = Manifest::of(temporary).context("reading back the written files")?;
    manifest::write_state(temporary, &serde_json::to_vec_pretty(&state)?)
        .with_context(|| format!("writing {STATE_FILE}"))?;
    sync_tree(temporary).context("syncing the files")
}

/// Reads a checkpoint's state and checks it and its files against their checksums.
fn check(path: &Path) -> anyhow::Result<TrainingState> {
    let verified = manifest::verify(path)?;
    if verified.integrity == Integrity::SizesOnly {
        tracing::warn!(
            "checkpoint {} was written before checksums: only its files' sizes are checked",
            path.display()
        );
    }
    serde_json::from_slice(&verified.state)
        .with_context(|| format!("{}: malformed", path.join(STATE_FILE).display()))
}

/// fsync of every file and directory under `dir`, then `dir` itself.
fn sync_tree(dir: &Path) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        if entry.file_type()?.is_dir() {
            sync_tree(&entry.path())?;
        } else {
            std::fs::File::open(entry.path())?.sync_all()?;
        }
    }
    sync_dir(dir)
}

/// FNV-1a (64 bit) of some texts, as hex: a cheap fingerprint of a run's config.
pub fn fingerprint(texts: &[&str]) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for text in texts {
        for byte in text.bytes().chain(std::iter::once(0)) {
            hash ^= u64::from(byte);
            hash = hash.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{hash:016x}")
}
