//! The training loop, on a thread of its own (libtorch work never blocks the async runtime):
//! validated chunks from the service's queue → the algorithm → updates while it is ready →
//! the new policy to every `WatchPolicy` stream → metrics and progress → checkpoints on
//! schedule → at the budget or a stop request, a final checkpoint.
//!
//! A disk fault does not end the run: a checkpoint or metrics write that still fails after its
//! retries ([`CHECKPOINT_RETRY`], [`crate::progress::METRICS_RETRY`]) is logged as an error and
//! counted (`checkpoint_write_failures_total`, `metrics_write_failures_total`), and training
//! goes on; the next checkpoint is tried on schedule. A checkpoint whose state is not finite is
//! refused the same way (`checkpoints_refused_total`). Only the final checkpoint's failure
//! fails the run.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use gait_proto::v1::PolicyUpdate;
use tokio::sync::{mpsc, watch};

use crate::algo::{Algorithm, PolicySnapshot, UpdateStats};
use crate::best::CheckpointJudge;
use crate::checkpoint_store::{CheckpointStore, SaveError, TrainingState};
use crate::config::ExperimentSection;
use crate::metrics::Metrics;
use crate::progress::{ProgressRow, ProgressWriter, bottleneck};
use crate::retry::Retry;
use crate::trajectory::Trajectory;
use crate::wire;

/// Longest wait for a chunk before the loop looks at its clocks.
const POLL: Duration = Duration::from_millis(50);

/// Tries of one checkpoint write: three, 0.2 s then 0.4 s apart (a lasting fault holds the
/// training loop 0.6 s per scheduled checkpoint).
pub const CHECKPOINT_RETRY: Retry = Retry {
    attempts: 3,
    first_delay: Duration::from_millis(200),
};

/// When the run ends.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Budget {
    /// Environment steps in total (0: no limit).
    pub env_steps: u64,
    /// Training wall time in total, s (0: no limit).
    pub seconds: f64,
}

impl Budget {
    /// The budget of `[experiment]`.
    pub fn of(experiment: &ExperimentSection) -> Self {
        Self {
            env_steps: experiment.budget_env_steps,
            seconds: experiment.budget_seconds,
        }
    }
}

/// When to checkpoint and report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    /// Every this many updates (0: not by updates).
    pub checkpoint_every_updates: u64,
    /// Every this many seconds (0: not by time).
    pub checkpoint_every_seconds: f64,
    /// Include the replay buffer (DDPG).
    pub include_replay: bool,
    /// Between progress reports.
    pub progress_interval: Duration,
}

impl Schedule {
    /// The schedule of `[experiment]`.
    pub fn of(experiment: &ExperimentSection) -> Self {
        Self {
            checkpoint_every_updates: experiment.checkpoint_every_updates,
            checkpoint_every_seconds: experiment.checkpoint_every_seconds,
            include_replay: experiment.save_replay,
            progress_interval: Duration::from_secs_f64(experiment.progress_interval_s),
        }
    }
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The step budget was reached.
    StepBudget,
    /// The time budget was reached.
    TimeBudget,
    /// A stop was requested (SIGTERM, SIGINT, the host).
    Requested,
    /// The service went away.
    ServiceGone,
}

impl StopReason {
    /// For logs.
    pub fn describe(self) -> &'static str {
        match self {
            Self::StepBudget => "the step budget is reached",
            Self::TimeBudget => "the time budget is reached",
            Self::Requested => "a stop was requested",
            Self::ServiceGone => "the service stopped",
        }
    }
}

/// What the loop leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Why it ended.
    pub reason: StopReason,
    /// The counters at the end.
    pub state: TrainingState,
    /// The final checkpoint.
    pub checkpoint: PathBuf,
}

/// Everything the training loop owns.
pub struct Trainer {
    /// The algorithm (restored or fresh).
    pub algorithm: Box<dyn Algorithm>,
    /// Checked trajectories from the service.
    pub chunks: mpsc::Receiver<Trajectory>,
    /// Capacity of that queue.
    pub queue_capacity: usize,
    /// Where new policies are published.
    pub policy: watch::Sender<Arc<PolicyUpdate>>,
    /// Shared counters.
    pub metrics: Arc<Metrics>,
    /// The run's checkpoints.
    pub store: CheckpointStore,
    /// The run's counters, restored from the checkpoint (default for a fresh run); the loop
    /// is their one owner.
    pub state: TrainingState,
    /// When to stop.
    pub budget: Budget,
    /// When to checkpoint and report.
    pub schedule: Schedule,
    /// The reports.
    pub progress: ProgressWriter,
    /// Set to stop (a final checkpoint is written).
    pub stop: Arc<AtomicBool>,
    /// Called once when the loop ends, before the final checkpoint (ends the service's
    /// streams).
    pub on_end: Option<Box<dyn FnOnce() + Send>>,
    /// Judges every checkpoint written and keeps the best.
    pub judge: CheckpointJudge,
}

/// Sends `policy` to every `WatchPolicy` stream if it is finite
/// ([`PolicySnapshot::is_finite`]); a policy that is not is withheld (the previous one stays
/// published), counted and logged as an error. Returns whether it was sent.
fn publish(
    sender: &watch::Sender<Arc<PolicyUpdate>>,
    metrics: &Metrics,
    policy: &PolicySnapshot,
) -> bool {
    if policy.is_finite() {
        sender.send_replace(Arc::new(wire::policy_update(policy)));
        return true;
    }
    metrics.withheld_policies.fetch_add(1, Ordering::Relaxed);
    tracing::error!(
        "policy version {} is not finite (weights or normaliser): withheld, the actors keep \
         version {}",
        policy.version,
        sender.borrow().version
    );
    false
}

/// Counts of one progress interval.
struct Window {
    start: Instant,
    env_steps: u64,
    busy: Duration,
    wait: Duration,
    lag_sum: u64,
    chunks: u64,
}

impl Window {
    fn new(env_steps: u64) -> Self {
        Self {
            start: Instant::now(),
            env_steps,
            busy: Duration::ZERO,
            wait: Duration::ZERO,
            lag_sum: 0,
            chunks: 0,
        }
    }
}

impl Trainer {
    /// Runs the loop to its end and writes the final checkpoint.
    pub fn run(mut self) -> anyhow::Result<Outcome> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()?;
        let started = Instant::now();
        let wall_before = self.state.wall_time_s;
        let mut last_checkpoint = Instant::now();
        let mut updates_at_checkpoint = self.state.updates;
        let mut window = Window::new(self.state.env_steps);
        let mut losses = Vec::new();
        self.publish_counters();
        let reason = loop {
            self.state.wall_time_s = wall_before + started.elapsed().as_secs_f64();
            if let Some(reason) = self.finished() {
                break reason;
            }
            let waited = Instant::now();
            let chunks = &mut self.chunks;
            let next = runtime.block_on(async { tokio::time::timeout(POLL, chunks.recv()).await });
            window.wait += waited.elapsed();
            let busy = Instant::now();
            match next {
                Err(_) => {}
                Ok(None) => break StopReason::ServiceGone,
                Ok(Some(trajectory)) => self.ingest(trajectory, &mut window),
            }
            while self.algorithm.ready() && self.finished().is_none() {
                let stats = self.algorithm.update();
                self.state.updates += 1;
                self.state.version = self.algorithm.version();
                self.count_skipped(&stats);
                publish(&self.policy, &self.metrics, &self.algorithm.policy());
                self.publish_counters();
                losses = stats.metrics();
                let every = self.schedule.checkpoint_every_updates;
                if every > 0 && self.state.updates - updates_at_checkpoint >= every {
                    // A checkpoint not written is logged and counted; the next is on schedule.
                    self.checkpoint();
                    updates_at_checkpoint = self.state.updates;
                    last_checkpoint = Instant::now();
                }
            }
            window.busy += busy.elapsed();
            let every = self.schedule.checkpoint_every_seconds;
            if every > 0.0 && last_checkpoint.elapsed().as_secs_f64() >= every {
                self.checkpoint();
                updates_at_checkpoint = self.state.updates;
                last_checkpoint = Instant::now();
            }
            if window.start.elapsed() >= self.schedule.progress_interval {
                self.report(&window, &losses);
                window = Window::new(self.state.env_steps);
            }
        };
        self.state.wall_time_s = wall_before + started.elapsed().as_secs_f64();
        tracing::info!("training ends: {}", reason.describe());
        if let Some(on_end) = self.on_end.take() {
            on_end();
        }
        self.report(&window, &losses);
        let checkpoint = self.checkpoint().ok_or_else(|| {
            anyhow::anyhow!(
                "the final checkpoint was not written (see the error above); the newest \
                 complete one in {} is what a resume starts from",
                self.store.dir().display()
            )
        })?;
        Ok(Outcome {
            reason,
            state: self.state,
            checkpoint,
        })
    }

    /// Why the loop should end now, if it should.
    fn finished(&self) -> Option<StopReason> {
        if self.stop.load(Ordering::Relaxed) {
            return Some(StopReason::Requested);
        }
        if self.budget.env_steps > 0 && self.state.env_steps >= self.budget.env_steps {
            return Some(StopReason::StepBudget);
        }
        if self.budget.seconds > 0.0 && self.state.wall_time_s >= self.budget.seconds {
            return Some(StopReason::TimeBudget);
        }
        None
    }

    fn ingest(&mut self, trajectory: Trajectory, window: &mut Window) {
        self.metrics.add_episodes(trajectory.episodes());
        let episodes = trajectory.episodes().len();
        let ingest = self.algorithm.ingest(trajectory);
        window.lag_sum += ingest.lag();
        window.chunks += 1;
        self.state.count(ingest, episodes);
        self.publish_counters();
    }

    /// Counts the update's skipped gradient steps; any is an error in the log.
    fn count_skipped(&self, stats: &UpdateStats) {
        let skipped = stats.skipped_gradient_steps;
        if skipped > 0 {
            self.metrics
                .skipped_gradient_steps
                .fetch_add(skipped as u64, Ordering::Relaxed);
            tracing::error!(
                "update to policy version {}: {skipped} of {} gradient steps skipped, their \
                 loss or gradients were not finite",
                stats.version,
                skipped + stats.gradient_steps
            );
        }
    }

    /// Copies the counters into the shared metrics.
    fn publish_counters(&mut self) {
        self.state.version = self.algorithm.version();
        self.metrics.set_counters(&self.state);
        self.metrics
            .queue_depth
            .store(self.chunks.len() as u64, Ordering::Relaxed);
    }

    /// Writes a checkpoint, retrying a failed write ([`CHECKPOINT_RETRY`]). One not written
    /// (refused as not finite, or failed on every try) is logged as an error and counted;
    /// `None` then.
    fn checkpoint(&mut self) -> Option<PathBuf> {
        self.state.version = self.algorithm.version();
        let started = Instant::now();
        let saved = CHECKPOINT_RETRY.run(
            "writing a checkpoint",
            |e| matches!(e, SaveError::Write(_)),
            || {
                self.store.save(
                    self.algorithm.as_ref(),
                    self.schedule.include_replay,
                    &self.state,
                )
            },
        );
        match saved {
            Ok(path) => {
                tracing::info!(
                    "checkpoint {} ({} env steps) in {:.2} s",
                    path.display(),
                    self.state.env_steps,
                    started.elapsed().as_secs_f64()
                );
                self.judge_checkpoint(&path);
                Some(path)
            }
            Err(e) => {
                let counter = match e {
                    SaveError::NonFinite(_) => &self.metrics.refused_checkpoints,
                    SaveError::Write(_) => &self.metrics.checkpoint_write_failures,
                };
                counter.fetch_add(1, Ordering::Relaxed);
                tracing::error!(
                    "checkpoint of policy version {} not written: {e}; training goes on",
                    self.state.version
                );
                None
            }
        }
    }

    /// Judges the checkpoint just written by the scenario's criterion (the best is kept as
    /// `checkpoints/best/`); a judgement that fails is logged and training goes on.
    fn judge_checkpoint(&mut self, path: &std::path::Path) {
        let started = Instant::now();
        match self.judge.judge(path, &self.state) {
            Ok((verdict, better)) => {
                let best = self.judge.best().map_or(0, |b| b.version);
                tracing::info!(
                    "checkpoint v{} judged in {:.2} s: score {:.3}, {}{}",
                    self.state.version,
                    started.elapsed().as_secs_f64(),
                    verdict.score,
                    if verdict.pass { "PASS" } else { "FAIL" },
                    if better {
                        " (the new best)".to_string()
                    } else {
                        format!(" (best stays v{best})")
                    }
                );
            }
            Err(e) => tracing::warn!(
                "checkpoint {} could not be judged: {e:#}; training goes on",
                path.display()
            ),
        }
    }

    /// Reports the window (stdout, metrics files); a line not written is logged as an error
    /// and counted.
    fn report(&mut self, window: &Window, losses: &[(&'static str, f64)]) {
        let seconds = window.start.elapsed().as_secs_f64();
        let steps = self.state.env_steps - window.env_steps;
        let rate = if seconds > 0.0 {
            steps as f64 / seconds
        } else {
            0.0
        };
        let lag = if window.chunks > 0 {
            window.lag_sum as f64 / window.chunks as f64
        } else {
            0.0
        };
        let m = &self.metrics;
        m.steps_per_second.set(rate);
        m.mean_policy_lag.set(lag);
        let queue_depth = self.chunks.len() as u64;
        m.queue_depth.store(queue_depth, Ordering::Relaxed);
        let mut eta: Option<f64> = None;
        if self.budget.env_steps > 0 && rate > 0.0 {
            let left = self.budget.env_steps.saturating_sub(self.state.env_steps);
            eta = Some(left as f64 / rate);
        }
        if self.budget.seconds > 0.0 {
            let left = (self.budget.seconds - self.state.wall_time_s).max(0.0);
            eta = Some(eta.map_or(left, |e| e.min(left)));
        }
        let (mean_return, mean_terms) = m.mean_returns();
        let (busy_s, wait_s) = (window.busy.as_secs_f64(), window.wait.as_secs_f64());
        let row = ProgressRow {
            time_s: self.state.wall_time_s,
            env_steps: self.state.env_steps,
            budget_fraction: (self.budget.env_steps > 0)
                .then(|| self.state.env_steps as f64 / self.budget.env_steps as f64),
            steps_per_s: rate,
            episodes: self.state.episodes,
            mean_return,
            mean_terms,
            policy_version: self.algorithm.version(),
            mean_policy_lag: lag,
            updates: self.state.updates,
            busy_s,
            wait_s,
            bottleneck: bottleneck(queue_depth, self.queue_capacity as u64, busy_s, wait_s),
            eta_s: eta,
            queue_depth,
            queue_capacity: self.queue_capacity as u64,
            actors: m.actors.load(Ordering::Relaxed),
            rejected_chunks: m.rejected_total(),
            stale_chunks: self.state.stale_chunks,
            losses: losses.to_vec(),
        };
        if let Err(e) = self.progress.write(&row) {
            self.metrics
                .metrics_write_failures
                .fetch_add(1, Ordering::Relaxed);
            tracing::error!("progress report not written: {e}; training goes on");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::{NamedTensor, NormalizerSnapshot};

    #[test]
    fn a_policy_that_is_not_finite_is_withheld_and_counted() {
        let metrics = Metrics::new(Vec::new(), 0);
        let good = PolicySnapshot {
            version: 1,
            tensors: vec![NamedTensor {
                name: "layers.0.bias".into(),
                shape: vec![2],
                data: vec![0.1, 0.2],
            }],
            normalizer: NormalizerSnapshot {
                mean: vec![0.0],
                std: vec![1.0],
                clip: 10.0,
            },
        };
        let (sender, receiver) = watch::channel(Arc::new(wire::policy_update(&good)));
        let mut weights = good.clone();
        weights.version = 2;
        weights.tensors[0].data[1] = f32::NAN;
        let mut normalizer = good.clone();
        normalizer.version = 3;
        normalizer.normalizer.std[0] = 0.0;
        for bad in [weights, normalizer] {
            assert!(!publish(&sender, &metrics, &bad));
            assert_eq!(receiver.borrow().version, 1);
        }
        assert_eq!(metrics.withheld_policies.load(Ordering::Relaxed), 2);
        let mut next = good;
        next.version = 4;
        assert!(publish(&sender, &metrics, &next));
        assert_eq!(receiver.borrow().version, 4);
    }
}
