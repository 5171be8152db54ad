//! The progress report: one line to stdout every interval, and the same numbers as a row of
//! the run's `metrics.csv` and an object of its `metrics.jsonl` (which also carries the last
//! update's losses). Each file grows by whole lines: a failed append is cut back and retried
//! ([`METRICS_RETRY`]), so a passing disk fault neither tears a row nor writes one twice.

use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::retry::Retry;

/// Tries of one metrics line: three, 20 ms then 40 ms apart (a lasting fault costs the
/// training loop 60 ms per file and report).
pub const METRICS_RETRY: Retry = Retry {
    attempts: 3,
    first_delay: Duration::from_millis(20),
};

/// The numbers of one report.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgressRow {
    /// Training wall time of the run (all starts), s.
    pub time_s: f64,
    /// Environment steps received.
    pub env_steps: u64,
    /// Share of the step budget done (None: no step budget).
    pub budget_fraction: Option<f64>,
    /// Environment steps per second over the interval.
    pub steps_per_s: f64,
    /// Finished episodes.
    pub episodes: u64,
    /// Mean return of the recent episodes (NaN before any).
    pub mean_return: f64,
    /// Mean return per reward term of the recent episodes.
    pub mean_terms: Vec<f64>,
    /// Published policy version.
    pub policy_version: u64,
    /// Mean lag of the interval's chunks, versions.
    pub mean_policy_lag: f64,
    /// Algorithm updates.
    pub updates: u64,
    /// Seconds of the interval spent ingesting and updating.
    pub busy_s: f64,
    /// Seconds of the interval spent waiting for chunks.
    pub wait_s: f64,
    /// "learner-bound", "actor-bound" or "balanced".
    pub bottleneck: &'static str,
    /// Seconds to the nearer budget (None: no budget, or no rate yet).
    pub eta_s: Option<f64>,
    /// Chunks waiting in the queue.
    pub queue_depth: u64,
    /// The queue's capacity.
    pub queue_capacity: u64,
    /// Open trajectory streams.
    pub actors: u32,
    /// Chunks rejected by validation.
    pub rejected_chunks: u64,
    /// Chunks dropped as stale.
    pub stale_chunks: u64,
    /// The last update's diagnostics.
    pub losses: Vec<(&'static str, f64)>,
}

/// Which side limits the rate: the learner when the queue is at least half full, the actors
/// when the training loop waited for chunks a quarter of the interval or more.
pub fn bottleneck(queue_depth: u64, queue_capacity: u64, busy_s: f64, wait_s: f64) -> &'static str {
    let total = busy_s + wait_s;
    if queue_capacity > 0 && 2 * queue_depth >= queue_capacity {
        "learner-bound"
    } else if total > 0.0 && wait_s / total >= 0.25 {
        "actor-bound"
    } else {
        "balanced"
    }
}

/// A file opened for appending that grows by whole lines.
struct LineFile {
    path: PathBuf,
    file: File,
}

impl LineFile {
    fn open(path: &Path) -> std::io::Result<Self> {
        Ok(Self {
            path: path.to_path_buf(),
            file: OpenOptions::new().create(true).append(true).open(path)?,
        })
    }

    /// Appends `line` (with its newline), retried ([`METRICS_RETRY`]); a failed try is cut
    /// back to where it began. The error names the file.
    fn append(&mut self, line: &str) -> std::io::Result<()> {
        let what = format!("appending to {}", self.path.display());
        METRICS_RETRY
            .run(
                &what,
                |_| true,
                || {
                    let start = self.file.metadata()?.len();
                    let written = self.file.write_all(line.as_bytes());
                    if written.is_err() {
                        // Best effort: a device such as /dev/full cannot be truncated.
                        let _ = self.file.set_len(start);
                    }
                    written
                },
            )
            .map_err(|e| std::io::Error::new(e.kind(), format!("{what}: {e}")))
    }
}

/// Writes the reports.
pub struct ProgressWriter {
    terms: Vec<String>,
    csv: LineFile,
    jsonl: LineFile,
    print: bool,
}

impl ProgressWriter {
    /// Opens (appending, as a resumed run does) `csv` and `jsonl`; the CSV header is written
    /// when the file is new.
    pub fn open(
        csv: &Path,
        jsonl: &Path,
        terms: Vec<String>,
        print: bool,
    ) -> std::io::Result<Self> {
        let fresh = std::fs::metadata(csv).map(|m| m.len() == 0).unwrap_or(true);
        let mut writer = Self {
            terms,
            csv: LineFile::open(csv)?,
            jsonl: LineFile::open(jsonl)?,
            print,
        };
        if fresh {
            writer.write_header()?;
        }
        Ok(writer)
    }

    fn write_header(&mut self) -> std::io::Result<()> {
        let mut header = vec![
            "time_s",
            "env_steps",
            "budget_fraction",
            "steps_per_s",
            "episodes",
            "mean_return",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        header.extend(self.terms.iter().map(|t| format!("term_{t}")));
        header.extend(
            [
                "policy_version",
                "mean_policy_lag",
                "updates",
                "busy_s",
                "wait_s",
                "bottleneck",
                "eta_s",
                "queue_depth",
                "actors",
                "rejected_chunks",
                "stale_chunks",
            ]
            .map(String::from),
        );
        self.csv.append(&format!("{}\n", header.join(",")))
    }

    /// Reports one row: the line, the CSV row and the JSON object, each appended whole (or
    /// not at all). Both files are tried; the error is the first file's that failed.
    pub fn write(&mut self, row: &ProgressRow) -> std::io::Result<()> {
        if self.print {
            self.print_line(&line(row, &self.terms));
        }
        let csv = self.csv.append(&csv_row(row));
        let jsonl = self.jsonl.append(&json_object(row, &self.terms));
        csv.and(jsonl)
    }
}

impl ProgressWriter {
    /// Prints a progress line on stdout. A stdout that closed (`gait-learner … | head -1`)
    /// ends the printing, with a warning, not the run: the rows still go to the files.
    fn print_line(&mut self, text: &str) {
        let mut stdout = std::io::stdout().lock();
        if let Err(e) = writeln!(stdout, "{text}").and_then(|()| stdout.flush()) {
            tracing::warn!(
                "stdout: {e}: no more progress lines (metrics.csv and metrics.jsonl keep them)"
            );
            self.print = false;
        }
    }
}

/// The CSV row of `row`, with its newline.
fn csv_row(row: &ProgressRow) -> String {
    let optional = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    let mut cells = vec![
        format!("{:.3}", row.time_s),
        row.env_steps.to_string(),
        optional(row.budget_fraction),
        format!("{:.1}", row.steps_per_s),
        row.episodes.to_string(),
        row.mean_return.to_string(),
    ];
    cells.extend(row.mean_terms.iter().map(f64::to_string));
    cells.extend([
        row.policy_version.to_string(),
        format!("{:.3}", row.mean_policy_lag),
        row.updates.to_string(),
        format!("{:.3}", row.busy_s),
        format!("{:.3}", row.wait_s),
        row.bottleneck.to_string(),
        optional(row.eta_s),
        row.queue_depth.to_string(),
        row.actors.to_string(),
        row.rejected_chunks.to_string(),
        row.stale_chunks.to_string(),
    ]);
    format!("{}\n", cells.join(","))
}

/// The JSON object of `row`, on one line with its newline.
fn json_object(row: &ProgressRow, terms: &[String]) -> String {
    let finite = |v: f64| {
        if v.is_finite() {
            serde_json::Value::from(v)
        } else {
            serde_json::Value::Null
        }
    };
    let mut object = serde_json::Map::new();
    object.insert("time_s".into(), finite(row.time_s));
    object.insert("env_steps".into(), row.env_steps.into());
    object.insert(
        "budget_fraction".into(),
        row.budget_fraction.map(finite).unwrap_or_default(),
    );
    object.insert("steps_per_s".into(), finite(row.steps_per_s));
    object.insert("episodes".into(), row.episodes.into());
    object.insert("mean_return".into(), finite(row.mean_return));
    object.insert(
        "mean_terms".into(),
        terms
            .iter()
            .zip(&row.mean_terms)
            .map(|(t, v)| (t.clone(), finite(*v)))
            .collect::<serde_json::Map<_, _>>()
            .into(),
    );
    object.insert("policy_version".into(), row.policy_version.into());
    object.insert("mean_policy_lag".into(), finite(row.mean_policy_lag));
    object.insert("updates".into(), row.updates.into());
    object.insert("busy_s".into(), finite(row.busy_s));
    object.insert("wait_s".into(), finite(row.wait_s));
    object.insert("bottleneck".into(), row.bottleneck.into());
    object.insert("eta_s".into(), row.eta_s.map(finite).unwrap_or_default());
    object.insert("queue_depth".into(), row.queue_depth.into());
    object.insert("actors".into(), row.actors.into());
    object.insert("rejected_chunks".into(), row.rejected_chunks.into());
    object.insert("stale_chunks".into(), row.stale_chunks.into());
    object.insert(
        "losses".into(),
        row.losses
            .iter()
            .map(|(k, v)| (k.to_string(), finite(*v)))
            .collect::<serde_json::Map<_, _>>()
            .into(),
    );
    format!("{}\n", serde_json::Value::Object(object))
}

/// The progress line, e.g. `[  2m04s] steps 1.23M (12.3%) 10.2k/s | episodes 1234 | return
/// -850.1 (angle -700.2, speed -120.0, torque -30.0) | policy v45 lag 0.8 | updates 45 |
/// learner busy 70% actor-bound | queue 3/64, 2 actors | ETA 14m05s`.
pub fn line(row: &ProgressRow, terms: &[String]) -> String {
    let budget = row
        .budget_fraction
        .map(|f| format!(" ({:.1}%)", 100.0 * f))
        .unwrap_or_default();
    let returns = if row.mean_return.is_finite() {
        let parts: Vec<String> = terms
            .iter()
            .zip(&row.mean_terms)
            .map(|(t, v)| format!("{t} {}", short(*v)))
            .collect();
        format!("return {} ({})", short(row.mean_return), parts.join(", "))
    } else {
        "return -".into()
    };
    let total = row.busy_s + row.wait_s;
    let busy = if total > 0.0 {
        100.0 * row.busy_s / total
    } else {
        0.0
    };
    let eta = row
        .eta_s
        .map(|s| format!(" | ETA {}", duration(s)))
        .unwrap_or_default();
    let problems = if row.rejected_chunks + row.stale_chunks > 0 {
        format!(
            " | rejected {} stale {}",
            row.rejected_chunks, row.stale_chunks
        )
    } else {
        String::new()
    };
    format!(
        "[{:>7}] steps {}{budget} {}/s | episodes {} | {returns} | policy v{} lag {:.1} | updates \
         {} | learner busy {busy:.0}% {} | queue {}/{}, {} actors{problems}{eta}",
        duration(row.time_s),
        count(row.env_steps as f64),
        count(row.steps_per_s),
        row.episodes,
        row.policy_version,
        row.mean_policy_lag,
        row.updates,
        row.bottleneck,
        row.queue_depth,
        row.queue_capacity,
        row.actors,
    )
}

/// 1234567 → "1.23M".
fn count(value: f64) -> String {
    match value.abs() {
        v if v >= 1e9 => format!("{:.2}G", value / 1e9),
        v if v >= 1e6 => format!("{:.2}M", value / 1e6),
        v if v >= 1e4 => format!("{:.1}k", value / 1e3),
        _ => format!("{value:.0}"),
    }
}

/// A number in about four significant digits.
fn short(value: f64) -> String {
    match value.abs() {
        v if v >= 1e4 || (v < 1e-3 && v > 0.0) => format!("{value:.3e}"),
        v if v >= 100.0 => format!("{value:.1}"),
        _ => format!("{value:.3}"),
    }
}

/// 3725 → "1h02m05s".
fn duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, s) => format!("{h}h{m:02}m{s:02}s"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row() -> ProgressRow {
        ProgressRow {
            time_s: 124.0,
            env_steps: 1_234_567,
            budget_fraction: Some(0.123),
            steps_per_s: 10_200.0,
            episodes: 1234,
            mean_return: -850.1,
            mean_terms: vec![-700.2, -120.0],
            policy_version: 45,
            mean_policy_lag: 0.8,
            updates: 45,
            busy_s: 1.4,
            wait_s: 0.6,
            bottleneck: "actor-bound",
            eta_s: Some(845.0),
            queue_depth: 3,
            queue_capacity: 64,
            actors: 2,
            rejected_chunks: 0,
            stale_chunks: 0,
            losses: vec![],
        }
    }

    #[test]
    fn the_line_reads_well() {
        let row = row();
        let text = line(&row, &["angle".into(), "speed".into()]);
        assert_eq!(
            text,
            "[  2m04s] steps 1.23M (12.3%) 10.2k/s | episodes 1234 | return -850.1 (angle \
             -700.2, speed -120.0) | policy v45 lag 0.8 | updates 45 | learner busy 70% \
             actor-bound | queue 3/64, 2 actors | ETA 14m05s"
        );
    }

    #[test]
    fn bottlenecks() {
        assert_eq!(bottleneck(60, 64, 2.0, 0.0), "learner-bound");
        assert_eq!(bottleneck(0, 64, 1.0, 1.0), "actor-bound");
        assert_eq!(bottleneck(1, 64, 1.9, 0.1), "balanced");
    }

    #[test]
    fn a_file_that_cannot_be_written_is_an_error_naming_it_and_the_other_still_gets_its_row() {
        let dir = std::env::temp_dir().join(format!("gait-progress-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("metrics.csv");
        let _ = std::fs::remove_file(&csv);
        // /dev/full fails every write with ENOSPC, as a full disk does (root included).
        let full = Path::new("/dev/full");
        let terms = vec!["angle".to_string(), "speed".to_string()];
        let mut writer = ProgressWriter::open(&csv, full, terms, false).unwrap();
        let error = writer.write(&row()).unwrap_err();
        assert_eq!(error.kind(), std::io::ErrorKind::StorageFull);
        assert!(error.to_string().contains("/dev/full"), "{error}");
        writer.write(&row()).unwrap_err();
        let text = std::fs::read_to_string(&csv).unwrap();
        assert_eq!(
            text.lines().count(),
            3,
            "the header and two whole rows:\n{text}"
        );
        assert!(text.lines().all(|l| l.split(',').count() == 19), "{text}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
