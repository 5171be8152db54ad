//! One learner on one run directory: reads the config (or the run directory to resume),
//! restores the newest complete checkpoint, starts the gRPC server, the Prometheus endpoint and
//! the training loop, and shuts them down in order when the run ends. A start has three
//! stages: `prepare` (which run, its config, scenario and restored algorithm), `host`'s
//! binding of the sockets, then the service, the training thread and the host task.

mod host;
mod prepare;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use tokio::sync::oneshot;
use tonic_health::ServingStatus;

use crate::config::{DeviceChoice, ExperimentConfig};
use crate::progress::ProgressWriter;
use crate::run_dir::{RunDir, RunLock};
use crate::service::{LearnerService, SERVICE_NAME};
use crate::training::{Budget, Outcome, Schedule, Trainer};
use crate::wire;
use host::{Host, bind, end_of_run};
use prepare::{Prepared, open_or_create, prepare, refuse_exposure};

/// What to start.
#[derive(Debug, Clone, PartialEq)]
pub struct StartOptions {
    /// An experiment config (a new run) or a run directory (resume).
    pub target: PathBuf,
    /// Where the new run's directory goes (default `<runs_root>/<name>-<timestamp>`).
    pub run_dir: Option<PathBuf>,
    /// Parent of new run directories.
    pub runs_root: PathBuf,
    /// Overrides `experiment.listen`.
    pub listen: Option<SocketAddr>,
    /// Overrides `experiment.metrics_listen`.
    pub metrics_listen: Option<SocketAddr>,
    /// Overrides `experiment.budget_env_steps` (written into a new run's config).
    pub budget_env_steps: Option<u64>,
    /// Overrides `experiment.budget_seconds` (written into a new run's config).
    pub budget_seconds: Option<f64>,
    /// Overrides `experiment.device` (written into a new run's config).
    pub device: Option<DeviceChoice>,
    /// Overrides `experiment.learner_threads` (not written into the run's config: it is about
    /// the machine, e.g. how many of its cores local actors use).
    pub learner_threads: Option<usize>,
    /// Print progress lines to stdout.
    pub print_progress: bool,
    /// Sets `experiment.allow_unauthenticated` (not written into the run's config).
    pub allow_unauthenticated: bool,
    /// Override `experiment.tls_cert`, `tls_key` and `tls_client_ca` (not written into the
    /// run's config).
    pub tls: TlsPaths,
}

/// PEM files of the learner's TLS, as the command line gives them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TlsPaths {
    /// The server's certificate chain.
    pub cert: Option<PathBuf>,
    /// The server's private key.
    pub key: Option<PathBuf>,
    /// The CA of client certificates (mutual TLS).
    pub client_ca: Option<PathBuf>,
}

impl StartOptions {
    /// Options for `target` with nothing overridden, progress printed.
    pub fn new(target: impl Into<PathBuf>) -> Self {
        Self {
            target: target.into(),
            run_dir: None,
            runs_root: PathBuf::from("runs"),
            listen: None,
            metrics_listen: None,
            budget_env_steps: None,
            budget_seconds: None,
            device: None,
            learner_threads: None,
            print_progress: true,
            allow_unauthenticated: false,
            tls: TlsPaths::default(),
        }
    }

    /// The overrides that a new run's config keeps.
    fn persisted(&self) -> toml::Table {
        let mut table = toml::Table::new();
        if let Some(steps) = self.budget_env_steps {
            table.insert(
                "budget_env_steps".into(),
                toml::Value::Integer(i64::try_from(steps).unwrap_or(i64::MAX)),
            );
        }
        if let Some(seconds) = self.budget_seconds {
            table.insert("budget_seconds".into(), seconds.into());
        }
        if let Some(device) = self.device {
            let name = match device {
                DeviceChoice::Auto => "auto",
                DeviceChoice::Cpu => "cpu",
                DeviceChoice::Cuda => "cuda",
            };
            table.insert("device".into(), name.into());
        }
        table
    }

    fn apply(&self, config: &mut ExperimentConfig) {
        let e = &mut config.experiment;
        if let Some(listen) = self.listen {
            e.listen = listen;
        }
        if let Some(listen) = self.metrics_listen {
            e.metrics_listen = Some(listen);
        }
        if let Some(steps) = self.budget_env_steps {
            e.budget_env_steps = steps;
        }
        if let Some(seconds) = self.budget_seconds {
            e.budget_seconds = seconds;
        }
        if let Some(device) = self.device {
            e.device = device;
        }
        if let Some(threads) = self.learner_threads {
            e.learner_threads = threads;
        }
        e.allow_unauthenticated |= self.allow_unauthenticated;
        let tls = [
            (&mut e.tls_cert, &self.tls.cert),
            (&mut e.tls_key, &self.tls.key),
            (&mut e.tls_client_ca, &self.tls.client_ca),
        ];
        for (key, value) in tls {
            if value.is_some() {
                key.clone_from(value);
            }
        }
    }
}

/// A running learner.
pub struct Session {
    address: SocketAddr,
    metrics_address: Option<SocketAddr>,
    run_dir: RunDir,
    resumed_from: Option<PathBuf>,
    stop: Arc<AtomicBool>,
    task: tokio::task::JoinHandle<anyhow::Result<Outcome>>,
    /// Held until the session ends.
    _run_lock: RunLock,
}

impl Session {
    /// Starts a learner: a new run from a config, or a resume from a run directory. Three
    /// stages: `prepare` (config, scenario, the algorithm restored), `bind` (sockets, TLS),
    /// then the service, the training thread and the host task are spawned.
    pub async fn start(options: StartOptions) -> anyhow::Result<Self> {
        refuse_exposure(&options)?;
        let run = open_or_create(&options)?;
        let run_lock = run.lock()?;
        let prepared = prepare(&run, &options)?;
        let endpoints = bind(&prepared.config, &run).await?;
        let Prepared {
            config,
            algorithm,
            state,
            resumed_from,
            store,
            metrics,
            service: service_config,
            reward_terms,
            judge,
        } = prepared;
        let e = &config.experiment;
        let initial = wire::policy_update(&algorithm.policy());
        let (service, channels) = LearnerService::new(
            service_config,
            initial,
            e.max_queue_chunks,
            Arc::clone(&metrics),
        );
        let (reporter, health) = tonic_health::server::health_reporter();
        reporter
            .set_service_status(SERVICE_NAME, ServingStatus::Serving)
            .await;
        let progress = ProgressWriter::open(
            &run.metrics_csv(),
            &run.metrics_jsonl(),
            reward_terms,
            options.print_progress,
        )?;
        let stop = Arc::new(AtomicBool::new(false));
        let on_end = end_of_run(reporter.clone(), channels.stopping.clone());
        let trainer = Trainer {
            algorithm,
            chunks: channels.chunks,
            queue_capacity: e.max_queue_chunks,
            policy: channels.policy,
            metrics: Arc::clone(&metrics),
            store,
            state,
            budget: Budget::of(e),
            schedule: Schedule::of(e),
            progress,
            stop: Arc::clone(&stop),
            on_end: Some(on_end),
            judge,
        };
        let done = spawn_trainer(trainer, e.learner_threads)?;
        let (address, metrics_address) = (endpoints.address, endpoints.metrics_address);
        let host = Host {
            service,
            health,
            reporter,
            stopping: channels.stopping,
            metrics,
            trainer_stop: Arc::clone(&stop),
            dashboard_files: crate::dashboard::DashboardFiles {
                progress_jsonl: run.metrics_jsonl(),
                latest_episode_json: run.latest_episode_json(),
            },
        };
        let task = tokio::spawn(host.run(endpoints, done));
        Ok(Self {
            address,
            metrics_address,
            run_dir: run,
            resumed_from,
            stop,
            task,
            _run_lock: run_lock,
        })
    }

    /// The gRPC service's address.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The Prometheus endpoint's address, when serving one.
    pub fn metrics_address(&self) -> Option<SocketAddr> {
        self.metrics_address
    }

    /// The run directory.
    pub fn run_dir(&self) -> &RunDir {
        &self.run_dir
    }

    /// The checkpoint the run resumed from.
    pub fn resumed_from(&self) -> Option<&Path> {
        self.resumed_from.as_deref()
    }

    /// A handle that asks the run to stop (final checkpoint, clean shutdown).
    pub fn stopper(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    /// Waits for the run to end (budget reached or stop requested) and its server to close.
    pub async fn wait(self) -> anyhow::Result<Outcome> {
        self.task.await.context("the learner task failed")?
    }
}

/// Runs the trainer on its thread with `threads` libtorch intra-op threads (0: libtorch's
/// default; set in that thread, since OpenMP's thread count is per calling thread); the
/// receiver gets its result (an error when it panicked).
fn spawn_trainer(
    trainer: Trainer,
    threads: usize,
) -> anyhow::Result<oneshot::Receiver<anyhow::Result<Outcome>>> {
    let (tx, rx) = oneshot::channel();
    std::thread::Builder::new()
        .name("training".into())
        .spawn(move || {
            if threads > 0 {
                tch::set_num_threads(threads as i32);
            }
            let _ = tx.send(trainer.run());
        })
        .context("starting the training thread")?;
    Ok(rx)
}
