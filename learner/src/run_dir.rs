//! The run directory: everything one training run leaves behind, and what resuming reads.
//!
//! ```text
//! runs/<name>-<YYYYMMDD-HHMMSS>/
//!   config.toml      the experiment config (scenario = "scenario.toml", paths absolute, the
//!                    token replaced by its SHA-256 digest)
//!   scenario.toml    the scenario as sent to actors, plus any model/motion files it names
//!   checkpoints/     <version, 12 digits>/ (see checkpoint_store)
//!   metrics.csv      one row per progress interval
//!   metrics.jsonl    the same rows as JSON objects
//!   learner.addr     host:port the gRPC service listens on
//!   learner.starts   how many times a learner started on this directory
//! ```

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, bail};
use gait_proto::manifest::RUN_LOCK_FILE;

use crate::auth::TokenDigest;
use crate::config::ResolvedScenario;

/// The run's config file name.
pub const CONFIG_FILE: &str = "config.toml";
/// The run's scenario file name.
pub const SCENARIO_FILE: &str = "scenario.toml";

/// A learner's hold on its run directory ([`RUN_LOCK_FILE`]: two learners never write one
/// run), released when dropped or however the process ends.
#[derive(Debug)]
pub struct RunLock {
    _file: std::fs::File,
}

/// A run directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// Whether `path` is a run directory (a directory with a `config.toml`).
    pub fn is_run_dir(path: &Path) -> bool {
        path.join(CONFIG_FILE).is_file()
    }

    /// Opens an existing run directory.
    pub fn open(path: &Path) -> anyhow::Result<Self> {
        if !Self::is_run_dir(path) {
            bail!("{}: not a run directory (no {CONFIG_FILE})", path.display());
        }
        Ok(Self {
            path: path.to_path_buf(),
        })
    }

    /// Creates a run directory at `path` (which must not exist, or be empty) for the config
    /// file `config_path` and its resolved scenario; `overrides` replace keys of
    /// `[experiment]` in the run's copy of the config.
    pub fn create(
        path: &Path,
        config_path: &Path,
        name: &str,
        scenario: &ResolvedScenario,
        overrides: &toml::Table,
    ) -> anyhow::Result<Self> {
        if Self::is_run_dir(path) {
            bail!(
                "{}: already a run directory (resume it with `gait-learner {}`)",
                path.display(),
                path.display()
            );
        }
        if path.exists() && std::fs::read_dir(path)?.next().is_some() {
            bail!("{}: exists and is not empty", path.display());
        }
        std::fs::create_dir_all(path.join("checkpoints"))
            .with_context(|| format!("creating {}", path.display()))?;
        let text = std::fs::read_to_string(config_path)
            .with_context(|| format!("reading {}", config_path.display()))?;
        let copy = rewrite_config(&text, config_path, name, overrides)?;
        for (written, contents) in &scenario.files {
            let target = Path::new(written);
            if target.is_relative() {
                let target = path.join(target);
                if let Some(parent) = target.parent() {
                    std::fs::create_dir_all(parent)?;
                }
                std::fs::write(&target, contents)
                    .with_context(|| format!("writing {}", target.display()))?;
            }
        }
        std::fs::write(path.join(SCENARIO_FILE), &scenario.text)?;
        // The config last: a directory with config.toml is a run directory.
        write_atomically(&path.join(CONFIG_FILE), copy.as_bytes())?;
        Ok(Self {
            path: path.to_path_buf(),
        })
    }

    /// A fresh run directory path under `parent`: `<name>-<UTC timestamp>`, with `-2`, `-3`,
    /// ... when that exists.
    pub fn fresh_path(parent: &Path, name: &str) -> PathBuf {
        let stem = format!("{name}-{}", timestamp(SystemTime::now()));
        let mut path = parent.join(&stem);
        let mut k = 2;
        while path.exists() {
            path = parent.join(format!("{stem}-{k}"));
            k += 1;
        }
        path
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Takes the run's [`RUN_LOCK_FILE`]; fails at once when another process holds it.
    pub fn lock(&self) -> anyhow::Result<RunLock> {
        let path = self.path.join(RUN_LOCK_FILE);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        match file.try_lock() {
            Ok(()) => Ok(RunLock { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => bail!(
                "{}: another learner is training this run (it holds {RUN_LOCK_FILE}); stop it \
                 first, or wait for it to finish its checkpoint",
                self.path.display()
            ),
            Err(std::fs::TryLockError::Error(e)) => {
                Err(e).with_context(|| format!("locking {}", path.display()))
            }
        }
    }

    /// The run's name (the directory's).
    pub fn name(&self) -> String {
        self.path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into())
    }

    /// The experiment config.
    pub fn config_path(&self) -> PathBuf {
        self.path.join(CONFIG_FILE)
    }

    /// The checkpoints directory.
    pub fn checkpoints(&self) -> PathBuf {
        self.path.join("checkpoints")
    }

    /// The verdict of every checkpoint by the scenario's criterion ([`crate::best`]).
    pub fn checkpoint_scores_csv(&self) -> PathBuf {
        self.path.join("checkpoint_scores.csv")
    }

    /// The newest judged checkpoint's episode as the dashboard animates it ([`crate::best`]).
    pub fn latest_episode_json(&self) -> PathBuf {
        self.path.join("latest_episode.json")
    }

    /// The CSV metrics file.
    pub fn metrics_csv(&self) -> PathBuf {
        self.path.join("metrics.csv")
    }

    /// The JSON-lines metrics file.
    pub fn metrics_jsonl(&self) -> PathBuf {
        self.path.join("metrics.jsonl")
    }

    /// The file holding the service's bound address.
    pub fn address_path(&self) -> PathBuf {
        self.path.join("learner.addr")
    }

    /// Writes the bound address (atomically, so readers never see half of it).
    pub fn write_address(&self, address: std::net::SocketAddr) -> anyhow::Result<()> {
        write_atomically(&self.address_path(), format!("{address}\n").as_bytes())
    }

    /// Counts a learner start on this directory and returns its number (1 for the first):
    /// actor ids carry it, so ids of one start never collide with those of an earlier one.
    pub fn count_start(&self) -> anyhow::Result<u64> {
        let path = self.path.join("learner.starts");
        let previous = match std::fs::read_to_string(&path) {
            Ok(text) => text.trim().parse::<u64>().unwrap_or(0),
            Err(_) => 0,
        };
        let start = previous + 1;
        write_atomically(&path, format!("{start}\n").as_bytes())?;
        Ok(start)
    }
}

/// The config copy of a run: the original's keys with `experiment.name` set,
/// `experiment.scenario` pointing at the run's `scenario.toml`, the token replaced by its
/// digest, TLS and token-file paths absolute and the overrides applied.
fn rewrite_config(
    text: &str,
    origin: &Path,
    name: &str,
    overrides: &toml::Table,
) -> anyhow::Result<String> {
    let mut table: toml::Table =
        toml::from_str(text).with_context(|| format!("parsing {}", origin.display()))?;
    let base = origin
        .parent()
        .map(|p| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()))
        .unwrap_or_default();
    let experiment = table
        .entry("experiment")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(experiment) = experiment.as_table_mut() else {
        bail!("{}: `experiment` must be a table", origin.display());
    };
    experiment.insert("name".into(), name.into());
    experiment.insert("scenario".into(), SCENARIO_FILE.into());
    for (key, value) in overrides {
        experiment.insert(key.clone(), value.clone());
    }
    redact_token(experiment);
    for key in ["tls_cert", "tls_key", "tls_client_ca", "token_file"] {
        if let Some(toml::Value::String(path)) = experiment.get_mut(key)
            && Path::new(path.as_str()).is_relative()
        {
            *path = base.join(&*path).display().to_string();
        }
    }
    Ok(format!(
        "# The experiment config of this run, from {} (the scenario is this directory's \
         scenario.toml).\n# Edit the budget here and restart `gait-learner <this directory>` to \
         train on.\n{}",
        origin.display(),
        toml::to_string(&table)?
    ))
}

/// Replaces `token` of `[experiment]` by `token_sha256`: a run directory is shared (copied,
/// archived, read by anyone who evaluates its checkpoints), so it keeps no secret, and the
/// learner that resumes it checks calls against the digest.
fn redact_token(experiment: &mut toml::Table) {
    if let Some(toml::Value::String(token)) = experiment.remove("token")
        && !token.is_empty()
    {
        let digest = TokenDigest::of(&token).to_hex();
        experiment.insert("token_sha256".into(), digest.into());
    }
}

/// Writes `bytes` to `path` through a temporary file, fsync and rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let temporary = path.with_extension("tmp");
    {
        use std::io::Write as _;
        let mut file = std::fs::File::create(&temporary)
            .with_context(|| format!("creating {}", temporary.display()))?;
        file.write_all(bytes)?;
        file.sync_all()?;
    }
    std::fs::rename(&temporary, path)
        .with_context(|| format!("renaming {} to {}", temporary.display(), path.display()))?;
    if let Some(parent) = path.parent() {
        sync_dir(parent)?;
    }
    Ok(())
}

/// fsync of a directory (its entries).
pub fn sync_dir(path: &Path) -> std::io::Result<()> {
    std::fs::File::open(path)?.sync_all()
}

/// `YYYYMMDD-HHMMSS` in UTC.
pub fn timestamp(time: SystemTime) -> String {
    let seconds = time
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rest) = (seconds / 86_400, seconds % 86_400);
    let (year, month, day) = civil_from_days(days as i64);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rest / 3600,
        rest % 3600 / 60,
        rest % 60
    )
}

/// Gregorian date of a day count since 1970-01-01 (Howard Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_run_keeps_the_digest_of_the_token_not_the_token() {
        let text = "[experiment]\ntoken = \"s3cret-token\"\nseed = 3\n";
        let copy = rewrite_config(text, Path::new("/x/e.toml"), "e", &toml::Table::new()).unwrap();
        assert!(!copy.contains("s3cret-token"), "{copy}");
        let config = crate::config::ExperimentConfig::parse(&copy, "copy").unwrap();
        assert!(config.experiment.token.is_empty());
        assert_eq!(
            config.token_digest().unwrap(),
            Some(TokenDigest::of("s3cret-token"))
        );
        assert_eq!(config.experiment.seed, 3);
    }

    #[test]
    fn one_learner_at_a_time_holds_a_run() {
        let dir = std::env::temp_dir().join(format!("gait-run-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(CONFIG_FILE), "").unwrap();
        let run = RunDir::open(&dir).unwrap();
        let held = run.lock().unwrap();
        let refused = run.lock().unwrap_err().to_string();
        assert!(refused.contains("another learner") && refused.contains(RUN_LOCK_FILE));
        drop(held);
        run.lock().expect("free once the first is dropped");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn timestamps_are_utc_dates() {
        assert_eq!(timestamp(UNIX_EPOCH), "19700101-000000");
        let t = UNIX_EPOCH + std::time::Duration::from_secs(1_709_210_096); // 2024-02-29 12:34:56
        assert_eq!(timestamp(t), "20240229-123456");
    }
}
