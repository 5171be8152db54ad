//! The learner's counters and gauges, shared by the gRPC service and the training loop, in
//! the Prometheus text exposition format on `GET /metrics`.

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use crate::trajectory::EpisodeSummary;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpListener;

use crate::checkpoint_store::TrainingState;
use crate::wire::Reason;

/// Finished episodes the mean return is taken over.
pub const RECENT_EPISODES: usize = 100;

/// An f64 gauge in an atomic.
#[derive(Debug, Default)]
pub struct Gauge(AtomicU64);

impl Gauge {
    /// Sets the value.
    pub fn set(&self, value: f64) {
        self.0.store(value.to_bits(), Ordering::Relaxed);
    }

    /// The value.
    pub fn get(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::Relaxed))
    }
}

/// Mean return, overall and per term, over the last [`RECENT_EPISODES`] episodes.
#[derive(Debug, Default)]
pub struct RecentEpisodes {
    episodes: VecDeque<(f64, Vec<f64>)>,
}

impl RecentEpisodes {
    /// Adds a finished episode.
    pub fn push(&mut self, episode: &EpisodeSummary) {
        if self.episodes.len() == RECENT_EPISODES {
            self.episodes.pop_front();
        }
        self.episodes
            .push_back((episode.total_return, episode.term_returns.clone()));
    }

    /// (mean return, mean per term) — NaN and empty before the first episode.
    pub fn means(&self, terms: usize) -> (f64, Vec<f64>) {
        let n = self.episodes.len();
        if n == 0 {
            return (f64::NAN, vec![f64::NAN; terms]);
        }
        let mut per_term = vec![0.0; terms];
        let mut total = 0.0;
        for (r, t) in &self.episodes {
            total += r;
            for (sum, v) in per_term.iter_mut().zip(t) {
                *sum += v;
            }
        }
        per_term.iter_mut().for_each(|s| *s /= n as f64);
        (total / n as f64, per_term)
    }
}

/// Everything counted about the run.
#[derive(Debug)]
pub struct Metrics {
    /// Names of the reward terms.
    pub reward_terms: Vec<String>,
    /// The configured step budget (0: none).
    pub budget_env_steps: u64,
    /// Environment steps received in valid chunks (stale ones included), this run in total.
    pub env_steps: AtomicU64,
    /// Finished episodes reported by actors.
    pub episodes: AtomicU64,
    /// Algorithm updates.
    pub updates: AtomicU64,
    /// Version of the published policy.
    pub policy_version: AtomicU64,
    /// Valid chunks the algorithm used.
    pub accepted_chunks: AtomicU64,
    /// Valid chunks the algorithm dropped as too old.
    pub stale_chunks: AtomicU64,
    /// Calls refused for a missing or wrong token.
    pub unauthenticated: AtomicU64,
    /// Open trajectory streams.
    pub actors: AtomicU32,
    /// Actor registrations since this learner started.
    pub registrations: AtomicU64,
    /// Trajectory streams that ended with a transport error (their chunk in flight dropped).
    pub broken_streams: AtomicU64,
    /// Gradient steps skipped because their loss or gradients were not finite.
    pub skipped_gradient_steps: AtomicU64,
    /// Policies not published because a weight or the normaliser was not finite.
    pub withheld_policies: AtomicU64,
    /// Chunks waiting for the training loop.
    pub queue_depth: AtomicU64,
    /// Checkpoints not written after every retry (disk full, a read-only volume).
    pub checkpoint_write_failures: AtomicU64,
    /// Checkpoints refused because a tensor of the algorithm's state was not finite.
    pub refused_checkpoints: AtomicU64,
    /// Progress reports whose `metrics.csv` or `metrics.jsonl` line was not written after every
    /// retry.
    pub metrics_write_failures: AtomicU64,
    /// Open connections to the gRPC server.
    pub connections: AtomicU64,
    /// Live registrations (actors not expired).
    pub live_actors: AtomicU64,
    /// Open `WatchPolicy` streams.
    pub policy_watches: AtomicU64,
    /// Registrations forgotten after `limits.actor_expiry_s` without a stream or an upload.
    pub expired_actors: AtomicU64,
    /// Evaluations running (0 or 1).
    pub evaluations_running: AtomicU64,
    /// Evaluations stopped before their end (the caller went away or the deadline passed).
    pub evaluations_cancelled: AtomicU64,
    /// Environment steps per second over the last progress interval.
    pub steps_per_second: Gauge,
    /// Mean lag, versions, of the chunks of the last progress interval.
    pub mean_policy_lag: Gauge,
    /// Port of the metrics endpoint and its dashboard (0: none), for `GetStatus`.
    pub dashboard_port: AtomicU32,
    rejected: Mutex<BTreeMap<Reason, u64>>,
    refused_watches: Mutex<BTreeMap<Reason, u64>>,
    limit_refusals: Mutex<BTreeMap<&'static str, u64>>,
    recent: Mutex<RecentEpisodes>,
}

impl Metrics {
    /// Zeroed metrics for a run with these reward terms and step budget.
    pub fn new(reward_terms: Vec<String>, budget_env_steps: u64) -> Self {
        Self {
            reward_terms,
            budget_env_steps,
            env_steps: AtomicU64::new(0),
            episodes: AtomicU64::new(0),
            updates: AtomicU64::new(0),
            policy_version: AtomicU64::new(0),
            accepted_chunks: AtomicU64::new(0),
            stale_chunks: AtomicU64::new(0),
            unauthenticated: AtomicU64::new(0),
            actors: AtomicU32::new(0),
            dashboard_port: AtomicU32::new(0),
            registrations: AtomicU64::new(0),
            broken_streams: AtomicU64::new(0),
            skipped_gradient_steps: AtomicU64::new(0),
            withheld_policies: AtomicU64::new(0),
            queue_depth: AtomicU64::new(0),
            checkpoint_write_failures: AtomicU64::new(0),
            refused_checkpoints: AtomicU64::new(0),
            metrics_write_failures: AtomicU64::new(0),
            connections: AtomicU64::new(0),
            live_actors: AtomicU64::new(0),
            policy_watches: AtomicU64::new(0),
            expired_actors: AtomicU64::new(0),
            evaluations_running: AtomicU64::new(0),
            evaluations_cancelled: AtomicU64::new(0),
            steps_per_second: Gauge::default(),
            mean_policy_lag: Gauge::default(),
            rejected: Mutex::new(BTreeMap::new()),
            refused_watches: Mutex::new(BTreeMap::new()),
            limit_refusals: Mutex::new(BTreeMap::new()),
            recent: Mutex::new(RecentEpisodes::default()),
        }
    }

    /// Sets the counters the training loop keeps (at start and after every change).
    pub fn set_counters(&self, state: &TrainingState) {
        self.env_steps.store(state.env_steps, Ordering::Relaxed);
        self.episodes.store(state.episodes, Ordering::Relaxed);
        self.updates.store(state.updates, Ordering::Relaxed);
        self.policy_version.store(state.version, Ordering::Relaxed);
        self.accepted_chunks
            .store(state.accepted_chunks, Ordering::Relaxed);
        self.stale_chunks
            .store(state.stale_chunks, Ordering::Relaxed);
    }

    /// Counts a rejected chunk.
    pub fn reject(&self, reason: Reason) {
        *lock(&self.rejected).entry(reason).or_default() += 1;
    }

    /// Rejected chunks per reason.
    pub fn rejected(&self) -> BTreeMap<Reason, u64> {
        lock(&self.rejected).clone()
    }

    /// Counts a `WatchPolicy` call refused (unknown actor, missing or wrong secret).
    pub fn refuse_watch(&self, reason: Reason) {
        *lock(&self.refused_watches).entry(reason).or_default() += 1;
    }

    /// Counts a connection, call or stream refused or cut by the limit of config key `limit`
    /// (`limits.max_connections`, ...; `evaluations` for the one evaluation at a time).
    pub fn refuse_by_limit(&self, limit: &'static str) {
        *lock(&self.limit_refusals).entry(limit).or_default() += 1;
    }

    /// Refusals by limit so far.
    pub fn limit_refusals(&self) -> BTreeMap<&'static str, u64> {
        lock(&self.limit_refusals).clone()
    }

    /// Rejected chunks in total.
    pub fn rejected_total(&self) -> u64 {
        lock(&self.rejected).values().sum()
    }

    /// Adds finished episodes to the recent ones the mean returns are taken over (the
    /// `episodes` counter is the training loop's).
    pub fn add_episodes(&self, episodes: &[EpisodeSummary]) {
        if episodes.is_empty() {
            return;
        }
        let mut recent = lock(&self.recent);
        for e in episodes {
            recent.push(e);
        }
    }

    /// Mean return and mean per term over the recent episodes.
    pub fn mean_returns(&self) -> (f64, Vec<f64>) {
        lock(&self.recent).means(self.reward_terms.len())
    }

    /// (name, type, help, value) of each single-valued metric.
    #[allow(
        clippy::too_many_lines,
        reason = "a table of the metrics, one row each"
    )]
    fn samples(&self) -> [(&'static str, &'static str, &'static str, f64); 25] {
        let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let (mean_return, _) = self.mean_returns();
        [
            (
                "env_steps_total",
                "counter",
                "Environment steps received in valid chunks.",
                load(&self.env_steps) as f64,
            ),
            (
                "updates_total",
                "counter",
                "Algorithm updates.",
                load(&self.updates) as f64,
            ),
            (
                "policy_version",
                "gauge",
                "Version of the published policy.",
                load(&self.policy_version) as f64,
            ),
            (
                "episodes_total",
                "counter",
                "Finished episodes reported by actors.",
                load(&self.episodes) as f64,
            ),
            (
                "accepted_chunks_total",
                "counter",
                "Valid chunks the algorithm used.",
                load(&self.accepted_chunks) as f64,
            ),
            (
                "stale_chunks_total",
                "counter",
                "Valid chunks dropped as older than the policy-lag limit.",
                load(&self.stale_chunks) as f64,
            ),
            (
                "unauthenticated_calls_total",
                "counter",
                "Calls refused for a missing or wrong token.",
                load(&self.unauthenticated) as f64,
            ),
            (
                "mean_return",
                "gauge",
                "Mean return of the last 100 finished episodes.",
                mean_return,
            ),
            (
                "steps_per_second",
                "gauge",
                "Environment steps per second over the last progress interval.",
                self.steps_per_second.get(),
            ),
            (
                "mean_policy_lag",
                "gauge",
                "Mean policy lag of recent chunks, versions.",
                self.mean_policy_lag.get(),
            ),
            (
                "queue_depth",
                "gauge",
                "Chunks waiting for the training loop.",
                load(&self.queue_depth) as f64,
            ),
            (
                "actors",
                "gauge",
                "Open trajectory streams.",
                self.actors.load(Ordering::Relaxed) as f64,
            ),
            (
                "registrations_total",
                "counter",
                "Actor registrations since this learner started.",
                load(&self.registrations) as f64,
            ),
            (
                "broken_streams_total",
                "counter",
                "Trajectory streams ended by a transport error; their chunk in flight was dropped.",
                load(&self.broken_streams) as f64,
            ),
            (
                "skipped_gradient_steps_total",
                "counter",
                "Gradient steps skipped because their loss or gradients were not finite.",
                load(&self.skipped_gradient_steps) as f64,
            ),
            (
                "withheld_policies_total",
                "counter",
                "Policies not published because a weight or the normaliser was not finite.",
                load(&self.withheld_policies) as f64,
            ),
            (
                "checkpoint_write_failures_total",
                "counter",
                "Checkpoints not written after every retry (disk full, read-only volume); training went on.",
                load(&self.checkpoint_write_failures) as f64,
            ),
            (
                "checkpoints_refused_total",
                "counter",
                "Checkpoints refused because the policy, normaliser or optimiser state was not finite.",
                load(&self.refused_checkpoints) as f64,
            ),
            (
                "metrics_write_failures_total",
                "counter",
                "Progress reports not written to metrics.csv or metrics.jsonl after every retry.",
                load(&self.metrics_write_failures) as f64,
            ),
            (
                "connections",
                "gauge",
                "Open connections to the gRPC server.",
                load(&self.connections) as f64,
            ),
            (
                "live_actors",
                "gauge",
                "Live registrations (actors not expired).",
                load(&self.live_actors) as f64,
            ),
            (
                "policy_watches",
                "gauge",
                "Open WatchPolicy streams.",
                load(&self.policy_watches) as f64,
            ),
            (
                "expired_actors_total",
                "counter",
                "Registrations forgotten after limits.actor_expiry_s without a stream or upload.",
                load(&self.expired_actors) as f64,
            ),
            (
                "evaluations_running",
                "gauge",
                "Evaluations running (one at a time).",
                load(&self.evaluations_running) as f64,
            ),
            (
                "evaluations_cancelled_total",
                "counter",
                "Evaluations stopped before their end (caller gone or deadline passed).",
                load(&self.evaluations_cancelled) as f64,
            ),
        ]
    }

    /// The Prometheus text exposition (format 0.0.4).
    pub fn render(&self) -> String {
        let mut out = String::new();
        let (_, terms) = self.mean_returns();
        for (name, kind, help, value) in self.samples() {
            let _ = writeln!(out, "# HELP gait_{name} {help}");
            let _ = writeln!(out, "# TYPE gait_{name} {kind}");
            let _ = writeln!(out, "gait_{name} {}", number(value));
        }
        let _ = writeln!(
            out,
            "# HELP gait_mean_term_return Mean return per reward term of the last 100 episodes."
        );
        let _ = writeln!(out, "# TYPE gait_mean_term_return gauge");
        for (name, value) in self.reward_terms.iter().zip(&terms) {
            let _ = writeln!(
                out,
                "gait_mean_term_return{{term=\"{}\"}} {}",
                escape(name),
                number(*value)
            );
        }
        let _ = writeln!(
            out,
            "# HELP gait_rejected_chunks_total Chunks refused by validation, by reason."
        );
        let _ = writeln!(out, "# TYPE gait_rejected_chunks_total counter");
        let rejected = self.rejected();
        for reason in Reason::ALL {
            let _ = writeln!(
                out,
                "gait_rejected_chunks_total{{reason=\"{}\"}} {}",
                reason.label(),
                rejected.get(&reason).copied().unwrap_or(0)
            );
        }
        let _ = writeln!(
            out,
            "# HELP gait_refused_policy_watches_total WatchPolicy calls refused, by reason."
        );
        let _ = writeln!(out, "# TYPE gait_refused_policy_watches_total counter");
        for (reason, count) in lock(&self.refused_watches).iter() {
            let _ = writeln!(
                out,
                "gait_refused_policy_watches_total{{reason=\"{}\"}} {count}",
                reason.label()
            );
        }
        let _ = writeln!(
            out,
            "# HELP gait_limit_refusals_total Connections, calls and streams refused or cut by a \
             limit, by its config key."
        );
        let _ = writeln!(out, "# TYPE gait_limit_refusals_total counter");
        for (limit, count) in self.limit_refusals() {
            let _ = writeln!(
                out,
                "gait_limit_refusals_total{{limit=\"{limit}\"}} {count}"
            );
        }
        out
    }
}

fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A sample value as Prometheus writes it.
fn number(value: f64) -> String {
    if value.is_nan() {
        "NaN".into()
    } else if value.is_infinite() {
        if value > 0.0 { "+Inf" } else { "-Inf" }.into()
    } else {
        value.to_string()
    }
}

fn escape(label: &str) -> String {
    label
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// Serves the metrics port (HTTP/1.1, one request per connection) until `shutdown` resolves:
/// `GET /metrics` (Prometheus), and the live dashboard, `GET /`, `GET /progress.json` and
/// `GET /episode.json` from the run's files and `GET /actors.json` from the registrations
/// ([`crate::dashboard`]).
pub async fn serve_metrics_port(
    listener: TcpListener,
    metrics: std::sync::Arc<Metrics>,
    registry: std::sync::Arc<crate::service::registry::ActorRegistry>,
    files: crate::dashboard::DashboardFiles,
    shutdown: impl std::future::Future<Output = ()>,
) {
    tokio::pin!(shutdown);
    loop {
        let (mut socket, _) = tokio::select! {
            _ = &mut shutdown => return,
            accepted = listener.accept() => match accepted {
                Ok(pair) => pair,
                Err(e) => {
                    tracing::warn!("metrics endpoint: accept: {e}");
                    continue;
                }
            },
        };
        let metrics = std::sync::Arc::clone(&metrics);
        let registry = std::sync::Arc::clone(&registry);
        let files = files.clone();
        tokio::spawn(async move {
            let mut request = Vec::with_capacity(1024);
            let mut buffer = [0u8; 1024];
            // Read the request head (bounded; a slow or huge request is dropped).
            let read = tokio::time::timeout(std::time::Duration::from_secs(5), async {
                while !request.windows(4).any(|w| w == b"\r\n\r\n") && request.len() < 8192 {
                    match socket.read(&mut buffer).await {
                        Ok(0) | Err(_) => return false,
                        Ok(n) => request.extend_from_slice(&buffer[..n]),
                    }
                }
                true
            })
            .await;
            if !matches!(read, Ok(true)) {
                return;
            }
            let line = request.split(|&b| b == b'\r').next().unwrap_or_default();
            let mut parts = line.split(|&b| b == b' ');
            let response = match (parts.next(), parts.next()) {
                (Some(b"GET"), Some(path)) => respond(path, &metrics, &registry, &files).await,
                _ => not_found(),
            };
            let _ = socket.write_all(response.as_bytes()).await;
            let _ = socket.shutdown().await;
        });
    }
}

/// The response to `GET path` on the metrics port.
async fn respond(
    path: &[u8],
    metrics: &Metrics,
    registry: &crate::service::registry::ActorRegistry,
    files: &crate::dashboard::DashboardFiles,
) -> String {
    const JSON: &str = "application/json";
    match path {
        b"/metrics" => ok(
            "text/plain; version=0.0.4; charset=utf-8",
            &metrics.render(),
        ),
        b"/" => ok("text/html; charset=utf-8", crate::dashboard::page()),
        b"/progress.json" => {
            let body = read_run_file(&files.progress_jsonl, crate::dashboard::progress_json);
            ok(JSON, &body.await)
        }
        b"/actors.json" => ok(JSON, &crate::dashboard::actors_json(&registry.activity())),
        b"/episode.json" => {
            let body = read_run_file(&files.latest_episode_json, crate::dashboard::episode_json);
            ok(JSON, &body.await)
        }
        _ => not_found(),
    }
}

/// A run file turned into a response body by `read`, on a blocking thread (the disk may be
/// slow); `null` when that thread fails.
async fn read_run_file(path: &std::path::Path, read: fn(&std::path::Path) -> String) -> String {
    let path = path.to_path_buf();
    tokio::task::spawn_blocking(move || read(&path))
        .await
        .unwrap_or_else(|_| "null".to_string())
}

fn ok(kind: &str, body: &str) -> String {
    format!(
        "HTTP/1.1 200 OK\r\nContent-Type: {kind}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
}

fn not_found() -> String {
    let body = "only GET /, /progress.json, /actors.json, /episode.json and /metrics here";
    format!(
        "HTTP/1.1 404 Not Found\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
}
