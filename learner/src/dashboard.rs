//! The live dashboard on the metrics port: `GET /` is one HTML page (served from the binary,
//! nothing fetched from elsewhere) whose script polls `GET /progress.json` every 2 s and draws
//! the run's progress as it trains: env steps, policy version, actors, steps/s, the bottleneck
//! and the ETA, and curves of the mean return, each reward term's mean return and steps/s;
//! with it `GET /actors.json`, each live registration's pace (env steps, env steps/s over the
//! last 10 s, time since its last chunk), drawn as a table.
//! `progress.json` is the run's `metrics.jsonl` (one object per progress report) as a JSON
//! array, thinned to at most [`MAX_ROWS`] rows evenly spread over the run. Every 10 s it also
//! reads `GET /episode.json`, the newest judged checkpoint's deterministic episode
//! (`latest_episode.json`, written by [`crate::best`]), and plays it as an animated stick
//! figure with the report's player ([`gait_actor::evaluate::animation`]).

use std::path::{Path, PathBuf};
use std::sync::LazyLock;

use gait_actor::evaluate::animation::{PLAYER_JS, player_html};

use crate::service::registry::ActorActivity;

/// The run's files the dashboard reads.
#[derive(Debug, Clone)]
pub struct DashboardFiles {
    /// The progress reports, one JSON object per line (`metrics.jsonl`).
    pub progress_jsonl: PathBuf,
    /// The newest judged checkpoint's episode (`latest_episode.json`).
    pub latest_episode_json: PathBuf,
}

/// The page: `dashboard.html` with the stick-figure player's markup and script.
pub fn page() -> &'static str {
    static PAGE: LazyLock<String> = LazyLock::new(|| {
        include_str!("dashboard.html")
            .replace("<!-- player -->", &player_html("latest-episode", true))
            .replace("/* player script */", PLAYER_JS)
    });
    &PAGE
}

/// The newest judged episode (`latest_episode.json`), or `null` before the first judgement.
pub fn episode_json(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|_| "null".to_string())
}

/// The live registrations' pace as a JSON array (`/actors.json`).
pub fn actors_json(activity: &[ActorActivity]) -> String {
    serde_json::to_string(activity).unwrap_or_else(|_| "[]".to_string())
}

/// Most rows `progress.json` holds (the newest always among them).
pub const MAX_ROWS: usize = 600;

/// The progress reports in `jsonl` (the learner's `metrics.jsonl`) as a JSON array: every
/// complete line (a line still being written is left for the next request), at most
/// [`MAX_ROWS`] of them. A missing file is an empty array (no report yet).
pub fn progress_json(jsonl: &Path) -> String {
    let text = std::fs::read_to_string(jsonl).unwrap_or_default();
    let complete = match text.rfind('\n') {
        Some(end) => &text[..end],
        None => "",
    };
    let lines: Vec<&str> = complete
        .lines()
        .filter(|l| l.starts_with('{') && l.ends_with('}'))
        .collect();
    let stride = lines.len().div_ceil(MAX_ROWS).max(1);
    let mut kept: Vec<&str> = lines.iter().copied().step_by(stride).collect();
    if let Some(&last) = lines.last()
        && kept.last() != Some(&last)
    {
        kept.push(last);
    }
    format!("[{}]", kept.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_keeps_complete_lines_thinned_with_the_newest() {
        let dir = std::env::temp_dir().join(format!("gait-dashboard-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("metrics.jsonl");
        assert_eq!(progress_json(&path), "[]");
        let mut text: String = (0..1500)
            .map(|k| format!("{{\"env_steps\":{k}}}\n"))
            .collect();
        text.push_str("{\"env_steps\":15"); // being written
        std::fs::write(&path, text).unwrap();
        let rows: Vec<serde_json::Value> = serde_json::from_str(&progress_json(&path)).unwrap();
        assert!(rows.len() <= MAX_ROWS + 1, "{}", rows.len());
        assert_eq!(rows[0]["env_steps"], 0);
        assert_eq!(rows.last().unwrap()["env_steps"], 1499);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
