//! Checkpoints on disk: `checkpoints/<version, 12 digits>/` holding the algorithm's files
//! (weights as safetensors, optimiser, normaliser, RNG, optionally the replay buffer), the
//! published policy (`policy_update.pb`, `policy_architecture.pb`: protobuf, readable without
//! libtorch; [`gait_proto::policy_file`]) and `learner_state.json` (the learner's counters and a manifest of every file with its
//! size).
//!
//! A checkpoint is written into `checkpoints/.tmp-<version>`, every file and the directory are
//! fsynced, it is renamed into place and the parent directory fsynced; the newest K are kept.
//! One whose `learner_state.json` is missing or unreadable, or whose files do not match the
//! manifest, is incomplete: it is set aside (`.corrupt-<version>`) with a warning and never
//! loaded.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use crate::algo::{Algorithm, Ingest};
use crate::run_dir::sync_dir;
use crate::wire;

/// The learner's own state file in a checkpoint.
pub const STATE_FILE: &str = "learner_state.json";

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
    /// Every other file of the checkpoint (relative path) with its size, bytes.
    #[serde(default)]
    pub files: BTreeMap<String, u64>,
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
    /// then removes all but the newest K. Returns its directory.
    pub fn save(
        &self,
        algorithm: &dyn Algorithm,
        include_replay: bool,
        state: &TrainingState,
    ) -> anyhow::Result<PathBuf> {
        let version = state.version;
        let temporary = self.dir.join(format!(".tmp-{version:012}"));
        if temporary.exists() {
            std::fs::remove_dir_all(&temporary)?;
        }
        std::fs::create_dir_all(&temporary)
            .with_context(|| format!("creating {}", temporary.display()))?;
        algorithm.save(&temporary, include_replay).map_err(|e| {
            anyhow::anyhow!("saving the algorithm into {}: {e}", temporary.display())
        })?;
        gait_proto::policy_file::write_policy(
            &temporary,
            &wire::policy_architecture(&algorithm.architecture()),
            &wire::policy_update(&algorithm.policy()),
        )?;
        let mut state = state.clone();
        state.files = BTreeMap::new();
        manifest(&temporary, &temporary, &mut state.files)?;
        std::fs::write(
            temporary.join(STATE_FILE),
            serde_json::to_vec_pretty(&state)?,
        )?;
        sync_tree(&temporary)?;
        let target = self.path_of(version);
        if target.exists() {
            // A checkpoint of the same version (no update since): replace it.
            let aside = self.dir.join(format!(".replaced-{version:012}"));
            std::fs::rename(&target, &aside)?;
            std::fs::rename(&temporary, &target)?;
            sync_dir(&self.dir)?;
            std::fs::remove_dir_all(&aside)?;
        } else {
            std::fs::rename(&temporary, &target)?;
        }
        sync_dir(&self.dir)?;
        self.prune()?;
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

    /// The complete checkpoints, newest first. Incomplete ones are set aside (renamed
    /// `.corrupt-<version>`, kept for inspection) with a warning, so they never count among
    /// the K kept nor collide with a later checkpoint of their version.
    pub fn complete(&self) -> std::io::Result<Vec<Checkpoint>> {
        let mut complete = Vec::new();
        for (_, path) in self.versions()? {
            match check(&path) {
                Ok(state) => complete.push(Checkpoint { path, state }),
                Err(e) => {
                    tracing::warn!("skipping checkpoint {}: {e:#}", path.display());
                    self.set_aside(&path)?;
                }
            }
        }
        Ok(complete)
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

/// Reads a checkpoint's state and checks its files against the manifest.
fn check(path: &Path) -> anyhow::Result<TrainingState> {
    let text = std::fs::read(path.join(STATE_FILE))
        .with_context(|| format!("{STATE_FILE} is missing or unreadable"))?;
    let state: TrainingState =
        serde_json::from_slice(&text).with_context(|| format!("{STATE_FILE} is malformed"))?;
    if state.files.is_empty() {
        bail!("{STATE_FILE} lists no files");
    }
    for (file, size) in &state.files {
        let found = std::fs::metadata(path.join(file))
            .with_context(|| format!("{file} is missing"))?
            .len();
        if found != *size {
            bail!("{file}: expected {size} bytes, found {found}");
        }
    }
    Ok(state)
}

/// Every file under `dir` (relative to `root`) with its size.
fn manifest(root: &Path, dir: &Path, files: &mut BTreeMap<String, u64>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            manifest(root, &path, files)?;
        } else {
            let relative = path.strip_prefix(root).unwrap_or(&path);
            files.insert(
                relative.to_string_lossy().into_owned(),
                entry.metadata()?.len(),
            );
        }
    }
    Ok(())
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
