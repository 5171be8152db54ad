//! The manifest of a checkpoint directory, which every side checks without libtorch: the
//! learner's state file `learner_state.json` lists every other file of the checkpoint with its
//! size (`files`) and SHA-256 (`sha256`), and `learner_state.sha256` holds the SHA-256 of the
//! state file itself in `sha256sum` format (`sha256sum -c learner_state.sha256` checks it). The
//! learner writes both with each checkpoint and [`verify`]s them before resuming; `gait eval
//! --checkpoint` verifies them before reading the policy.
//!
//! A checkpoint written before checksums (sizes only, no `learner_state.sha256`) still verifies,
//! as [`Integrity::SizesOnly`], so that a reader can warn that a flipped byte would pass.

use std::collections::BTreeMap;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

/// The learner's state file in a checkpoint (its counters and the [`Manifest`]).
pub const STATE_FILE: &str = "learner_state.json";
/// The SHA-256 of [`STATE_FILE`], as `sha256sum` writes it.
pub const STATE_DIGEST_FILE: &str = "learner_state.sha256";
/// In a run directory (not a checkpoint): the file a learner holds an exclusive lock on
/// (`flock`) while it trains the run, so that two learners never write one run, e.g. a
/// restarted study runner's and the one still checkpointing before it stops.
pub const RUN_LOCK_FILE: &str = "learner.lock";

/// Every file of a checkpoint but [`STATE_FILE`] and [`STATE_DIGEST_FILE`], by path relative
/// to the checkpoint directory; serialised as the `files` and `sha256` keys of the state file.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// Size of each file, bytes.
    #[serde(default)]
    pub files: BTreeMap<String, u64>,
    /// SHA-256 of each file, lowercase hex (empty in checkpoints written before checksums).
    #[serde(default)]
    pub sha256: BTreeMap<String, String>,
}

/// How much of a checkpoint [`verify`] could check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrity {
    /// The state file and every file matched their SHA-256.
    Checksummed,
    /// A checkpoint written before checksums: only the files' presence and sizes were checked.
    SizesOnly,
}

/// A checkpoint's state file, verified with every file its manifest lists.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verified {
    /// The state file's bytes (JSON), for the reader's own fields.
    pub state: Vec<u8>,
    /// What was checked.
    pub integrity: Integrity,
}

/// Why a checkpoint does not verify: the file at fault and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct ManifestError {
    /// The file at fault.
    pub path: PathBuf,
    /// What is wrong, with what was expected.
    pub problem: String,
}

impl ManifestError {
    fn new(dir: &Path, file: &str, problem: impl Into<String>) -> Self {
        Self {
            path: dir.join(file),
            problem: problem.into(),
        }
    }
}

impl Manifest {
    /// The manifest of every file under `dir` (sizes and SHA-256), the state file and its
    /// digest excepted.
    pub fn of(dir: &Path) -> std::io::Result<Self> {
        let mut manifest = Self::default();
        manifest.add(dir, dir)?;
        Ok(manifest)
    }

    fn add(&mut self, root: &Path, dir: &Path) -> std::io::Result<()> {
        for entry in std::fs::read_dir(dir)? {
            let entry = entry?;
            let path = entry.path();
            if entry.file_type()?.is_dir() {
                self.add(root, &path)?;
                continue;
            }
            let relative = path
                .strip_prefix(root)
                .unwrap_or(&path)
                .to_string_lossy()
                .into_owned();
            if relative == STATE_FILE || relative == STATE_DIGEST_FILE {
                continue;
            }
            let (size, digest) = digest_file(&path)?;
            self.files.insert(relative.clone(), size);
            self.sha256.insert(relative, digest);
        }
        Ok(())
    }

    /// Checks every listed file of `dir`: present, of its size and (when the manifest has
    /// checksums) of its SHA-256. The error names the first file that fails.
    pub fn check(&self, dir: &Path) -> Result<(), ManifestError> {
        if self.files.is_empty() {
            return Err(ManifestError::new(dir, STATE_FILE, "lists no files"));
        }
        let checksummed = !self.sha256.is_empty();
        if checksummed && self.sha256.keys().ne(self.files.keys()) {
            return Err(ManifestError::new(
                dir,
                STATE_FILE,
                "`sha256` does not list the same files as `files`",
            ));
        }
        for (file, &size) in &self.files {
            let found = std::fs::metadata(dir.join(file))
                .map_err(|e| ManifestError::new(dir, file, format!("missing or unreadable: {e}")))?
                .len();
            if found != size {
                return Err(ManifestError::new(
                    dir,
                    file,
                    format!("expected {size} bytes, found {found}"),
                ));
            }
        }
        for (file, expected) in &self.sha256 {
            let (_, found) = digest_file(&dir.join(file))
                .map_err(|e| ManifestError::new(dir, file, format!("unreadable: {e}")))?;
            if found != *expected {
                return Err(ManifestError::new(
                    dir,
                    file,
                    format!("SHA-256 {found} does not match the manifest's {expected}"),
                ));
            }
        }
        Ok(())
    }
}

/// Writes the state file `state` (JSON holding a [`Manifest`]) and its digest into `dir`.
pub fn write_state(dir: &Path, state: &[u8]) -> std::io::Result<()> {
    std::fs::write(dir.join(STATE_FILE), state)?;
    std::fs::write(
        dir.join(STATE_DIGEST_FILE),
        format!("{}  {STATE_FILE}\n", hex(&Sha256::digest(state))),
    )
}

/// Reads the state file of the checkpoint `dir`, checks it against its digest and every file
/// against its manifest. The error names the file at fault.
pub fn verify(dir: &Path) -> Result<Verified, ManifestError> {
    let state = std::fs::read(dir.join(STATE_FILE))
        .map_err(|e| ManifestError::new(dir, STATE_FILE, format!("missing or unreadable: {e}")))?;
    let manifest: Manifest = serde_json::from_slice(&state)
        .map_err(|e| ManifestError::new(dir, STATE_FILE, format!("malformed: {e}")))?;
    let integrity = match std::fs::read_to_string(dir.join(STATE_DIGEST_FILE)) {
        Ok(text) => {
            let expected = text.split_whitespace().next().unwrap_or_default();
            let found = hex(&Sha256::digest(&state));
            if found != expected {
                return Err(ManifestError::new(
                    dir,
                    STATE_FILE,
                    format!("SHA-256 {found} does not match {expected:?} in {STATE_DIGEST_FILE}"),
                ));
            }
            if manifest.sha256.is_empty() {
                return Err(ManifestError::new(dir, STATE_FILE, "lists no checksums"));
            }
            Integrity::Checksummed
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && manifest.sha256.is_empty() => {
            Integrity::SizesOnly
        }
        Err(e) => {
            return Err(ManifestError::new(
                dir,
                STATE_DIGEST_FILE,
                format!("missing or unreadable although {STATE_FILE} lists checksums: {e}"),
            ));
        }
    };
    manifest.check(dir)?;
    Ok(Verified { state, integrity })
}

/// Size and SHA-256 (lowercase hex) of a file, read in blocks.
fn digest_file(path: &Path) -> std::io::Result<(u64, String)> {
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 16];
    let mut size = 0u64;
    loop {
        let n = file.read(&mut buffer)?;
        if n == 0 {
            break;
        }
        hasher.update(&buffer[..n]);
        size += n as u64;
    }
    Ok((size, hex(&hasher.finalize())))
}

fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    bytes.iter().fold(String::with_capacity(64), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("gait-manifest-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("a.bin"), b"weights").unwrap();
        std::fs::write(dir.join("sub/b.bin"), b"more weights").unwrap();
        dir
    }

    /// A checkpoint directory with its state file written from its manifest.
    fn checkpoint(name: &str) -> PathBuf {
        let dir = scratch(name);
        let manifest = Manifest::of(&dir).unwrap();
        write_state(&dir, &serde_json::to_vec(&manifest).unwrap()).unwrap();
        dir
    }

    #[test]
    fn the_digest_of_a_known_text() {
        assert_eq!(
            hex(&Sha256::digest(b"abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn a_written_checkpoint_verifies_and_any_flipped_byte_is_named() {
        let dir = checkpoint("flip");
        let verified = verify(&dir).unwrap();
        assert_eq!(verified.integrity, Integrity::Checksummed);
        let manifest: Manifest = serde_json::from_slice(&verified.state).unwrap();
        assert_eq!(
            manifest.files.keys().collect::<Vec<_>>(),
            ["a.bin", "sub/b.bin"]
        );
        for file in ["a.bin", "sub/b.bin", STATE_FILE, STATE_DIGEST_FILE] {
            let path = dir.join(file);
            let original = std::fs::read(&path).unwrap();
            let mut damaged = original.clone();
            damaged[3] ^= 0x01;
            std::fs::write(&path, &damaged).unwrap();
            let error = verify(&dir).unwrap_err();
            // The digest file's damage shows as a state file that no longer matches it.
            let named = if file == STATE_DIGEST_FILE {
                STATE_FILE
            } else {
                file
            };
            assert_eq!(error.path, dir.join(named), "{file}: {error}");
            std::fs::write(&path, &original).unwrap();
            verify(&dir).unwrap();
        }
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn missing_and_resized_files_are_named() {
        let dir = checkpoint("missing");
        std::fs::write(dir.join("a.bin"), b"weight").unwrap();
        let error = verify(&dir).unwrap_err();
        assert_eq!(error.path, dir.join("a.bin"));
        assert!(
            error.problem.contains("expected 7 bytes, found 6"),
            "{error}"
        );
        std::fs::remove_file(dir.join("a.bin")).unwrap();
        assert_eq!(verify(&dir).unwrap_err().path, dir.join("a.bin"));
        std::fs::remove_file(dir.join(STATE_DIGEST_FILE)).unwrap();
        let error = verify(&dir).unwrap_err();
        assert_eq!(error.path, dir.join(STATE_DIGEST_FILE), "{error}");
        std::fs::remove_file(dir.join(STATE_FILE)).unwrap();
        assert_eq!(verify(&dir).unwrap_err().path, dir.join(STATE_FILE));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_checkpoint_from_before_checksums_verifies_by_sizes_only() {
        let dir = scratch("sizes");
        let state = r#"{"version": 3, "files": {"a.bin": 7, "sub/b.bin": 12}}"#;
        std::fs::write(dir.join(STATE_FILE), state).unwrap();
        assert_eq!(verify(&dir).unwrap().integrity, Integrity::SizesOnly);
        std::fs::write(dir.join("a.bin"), b"weights and more").unwrap();
        assert_eq!(verify(&dir).unwrap_err().path, dir.join("a.bin"));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
