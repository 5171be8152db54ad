//! One learner on one run directory: reads the config (or the run directory to resume),
//! restores the newest complete checkpoint, starts the gRPC server, the Prometheus endpoint and
//! the training loop, and shuts them down in order when the run ends.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use sim_core::task::Environment;
use tokio::sync::oneshot;
use tonic_health::ServingStatus;

use crate::algo::{self, Algorithm};
use crate::checkpoint_store::{CheckpointStore, TrainingState, fingerprint};
use crate::config::{DeviceChoice, ExperimentConfig, ResolvedScenario};
use crate::metrics::Metrics;
use crate::progress::ProgressWriter;
use crate::run_dir::RunDir;
use crate::service::{self, LearnerService, SERVICE_NAME, ServeOptions, ServiceConfig};
use crate::training::{Budget, Outcome, Schedule, Trainer};
use crate::wire::{self, ChunkShape};
use gait_proto::chunk::ChunkLayout;

/// How long open calls may take to finish once the run is over.
const DRAIN: Duration = Duration::from_secs(10);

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
    /// Print progress lines to stdout.
    pub print_progress: bool,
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
            print_progress: true,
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
}

/// What a run's config, scenario and newest checkpoint give before anything listens.
struct Prepared {
    config: ExperimentConfig,
    algorithm: Box<dyn Algorithm>,
    state: TrainingState,
    resumed_from: Option<PathBuf>,
    store: CheckpointStore,
    metrics: Arc<Metrics>,
    service: ServiceConfig,
    reward_terms: Vec<String>,
}

/// The bound sockets and how the server speaks.
struct Endpoints {
    listener: tokio::net::TcpListener,
    address: SocketAddr,
    metrics_listener: Option<tokio::net::TcpListener>,
    metrics_address: Option<SocketAddr>,
    serve_options: ServeOptions,
}

impl Session {
    /// Starts a learner: a new run from a config, or a resume from a run directory. Three
    /// stages: [`prepare`] (config, scenario, the algorithm restored), [`bind`] (sockets,
    /// TLS), then the service, the training thread and the host task are spawned.
    pub async fn start(options: StartOptions) -> anyhow::Result<Self> {
        let run = open_or_create(&options)?;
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
        };
        let done = spawn_trainer(trainer)?;
        let (address, metrics_address) = (endpoints.address, endpoints.metrics_address);
        let host = Host {
            service,
            health,
            reporter,
            stopping: channels.stopping,
            metrics,
            trainer_stop: Arc::clone(&stop),
        };
        let task = tokio::spawn(host.run(endpoints, done));
        tracing::info!(
            "run directory {}; gRPC on {address}{}",
            run.path().display(),
            metrics_address
                .map(|a| format!(", metrics on http://{a}/metrics"))
                .unwrap_or_default()
        );
        Ok(Self {
            address,
            metrics_address,
            run_dir: run,
            resumed_from,
            stop,
            task,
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

/// Reads the run's config (with the options' overrides), loads the scenario, restores the
/// algorithm from the newest complete checkpoint and describes the service.
fn prepare(run: &RunDir, options: &StartOptions) -> anyhow::Result<Prepared> {
    let config_text = std::fs::read_to_string(run.config_path())?;
    let mut config = ExperimentConfig::read(&run.config_path())?;
    options.apply(&mut config);
    config.validate()?;
    let e = config.experiment.clone();
    let scenario = ResolvedScenario::load(&e.scenario)?;
    let env = scenario.build()?;
    let (observation_size, action_size) = (env.observation_size(), env.action_space().len());
    let reward_terms = env.reward_terms().to_vec();
    let device = e.device.resolve()?;
    let store = CheckpointStore::new(run.checkpoints(), e.keep_checkpoints);
    store.recover().context("tidying the checkpoints")?;
    let hash = fingerprint(&[&config_text, &scenario.text]);
    let algorithm_config = config.algorithm();
    let build = || {
        algo::build(
            algorithm_config.clone(),
            &config.network,
            observation_size,
            action_size,
            e.seed,
            device,
        )
    };
    let (algorithm, state, resumed_from) = restore(&store, &hash, build)?;
    let metrics = Arc::new(Metrics::new(reward_terms.clone(), e.budget_env_steps));
    metrics.set_counters(&state);
    let service = ServiceConfig {
        run_name: run.name(),
        experiment_seed: e.seed,
        envs_per_actor: e.envs_per_actor,
        scenario_toml: scenario.text.clone(),
        scenario_files: scenario.files.clone(),
        scenario: scenario.config.clone(),
        architecture: wire::policy_architecture(&algorithm.architecture()),
        algorithm: wire::algorithm(&algorithm_config),
        exploration: wire::exploration(&algorithm_config),
        shape: ChunkShape {
            layout: ChunkLayout {
                observation_size,
                action_size,
                reward_terms: reward_terms.len(),
                log_probs: algorithm_config.behaviour_log_probs(),
            },
            chunk_steps: e.chunk_steps,
        },
        actor_epoch: run.count_start()?,
    };
    Ok(Prepared {
        config,
        algorithm,
        state,
        resumed_from,
        store,
        metrics,
        service,
        reward_terms,
    })
}

/// Binds the gRPC and Prometheus addresses of the config (the gRPC one written to the run
/// directory) and reads the TLS identity.
async fn bind(config: &ExperimentConfig, run: &RunDir) -> anyhow::Result<Endpoints> {
    let e = &config.experiment;
    let tls = match (&e.tls_cert, &e.tls_key) {
        (Some(cert), Some(key)) => Some((
            std::fs::read(cert).with_context(|| format!("reading {}", cert.display()))?,
            std::fs::read(key).with_context(|| format!("reading {}", key.display()))?,
        )),
        _ => None,
    };
    let (listener, address) = service::bind(e.listen).await?;
    run.write_address(address)?;
    let metrics_listener = match e.metrics_listen {
        Some(address) => Some(
            tokio::net::TcpListener::bind(address)
                .await
                .with_context(|| format!("binding the metrics endpoint {address}"))?,
        ),
        None => None,
    };
    let metrics_address = match &metrics_listener {
        Some(l) => Some(l.local_addr()?),
        None => None,
    };
    Ok(Endpoints {
        listener,
        address,
        metrics_listener,
        metrics_address,
        serve_options: ServeOptions {
            token: config.token(),
            tls,
        },
    })
}

/// What the training loop calls when the run ends, before its final checkpoint: streams end
/// with OK and health says NOT_SERVING.
fn end_of_run(
    reporter: tonic_health::server::HealthReporter,
    stopping: tokio::sync::watch::Sender<bool>,
) -> Box<dyn FnOnce() + Send> {
    let runtime = tokio::runtime::Handle::current();
    Box::new(move || {
        stopping.send_replace(true);
        runtime.spawn(async move {
            reporter
                .set_service_status(SERVICE_NAME, ServingStatus::NotServing)
                .await;
            reporter
                .set_service_status("", ServingStatus::NotServing)
                .await;
        });
    })
}

/// The async side of a running learner: the gRPC server and the Prometheus endpoint, until
/// the training loop ends the run.
struct Host<H: tonic_health::pb::health_server::Health> {
    service: LearnerService,
    health: tonic_health::pb::health_server::HealthServer<H>,
    reporter: tonic_health::server::HealthReporter,
    stopping: tokio::sync::watch::Sender<bool>,
    metrics: Arc<Metrics>,
    trainer_stop: Arc<AtomicBool>,
}

impl<H: tonic_health::pb::health_server::Health> Host<H> {
    /// Serves until the run ends, then drains the open calls (at most [`DRAIN`]); the
    /// training loop's outcome, or why the server failed.
    async fn run(
        self,
        endpoints: Endpoints,
        done: oneshot::Receiver<anyhow::Result<Outcome>>,
    ) -> anyhow::Result<Outcome> {
        let Self {
            service,
            health,
            reporter,
            stopping,
            metrics,
            trainer_stop,
        } = self;
        if let Some(listener) = endpoints.metrics_listener {
            tokio::spawn(crate::metrics::serve_prometheus(
                listener,
                metrics,
                service::stopped(stopping.subscribe()),
            ));
        }
        let server = service::serve(
            endpoints.listener,
            service,
            health,
            endpoints.serve_options,
            service::stopped(stopping.subscribe()),
        );
        tokio::pin!(server);
        tokio::pin!(done);
        let panicked = || Err(anyhow::anyhow!("the training thread panicked"));
        // The server ends by itself only once the training loop has ended the run (then it
        // is still writing the final checkpoint), or when it failed.
        let mut served = None;
        let outcome = tokio::select! {
            result = &mut server => {
                if !*stopping.borrow() {
                    trainer_stop.store(true, Ordering::Relaxed);
                    let _ = (&mut done).await;
                    return Err(match result {
                        Err(e) => e.context("the gRPC server failed"),
                        Ok(()) => anyhow::anyhow!("the gRPC server stopped unexpectedly"),
                    });
                }
                served = Some(result);
                (&mut done).await.unwrap_or_else(|_| panicked())
            }
            outcome = &mut done => outcome.unwrap_or_else(|_| panicked()),
        };
        stopping.send_replace(true);
        reporter
            .set_service_status(SERVICE_NAME, ServingStatus::NotServing)
            .await;
        let served = match served {
            Some(result) => result,
            None => match tokio::time::timeout(DRAIN, &mut server).await {
                Ok(result) => result,
                Err(_) => {
                    tracing::warn!("calls still open {DRAIN:?} after the end: closing");
                    Ok(())
                }
            },
        };
        served?;
        outcome
    }
}

/// Runs the trainer on its thread; the receiver gets its result (an error when it panicked).
fn spawn_trainer(trainer: Trainer) -> anyhow::Result<oneshot::Receiver<anyhow::Result<Outcome>>> {
    let (tx, rx) = oneshot::channel();
    std::thread::Builder::new()
        .name("training".into())
        .spawn(move || {
            let _ = tx.send(trainer.run());
        })
        .context("starting the training thread")?;
    Ok(rx)
}

/// The run directory of `options`: the target itself, or a new one for a config.
fn open_or_create(options: &StartOptions) -> anyhow::Result<RunDir> {
    let target = &options.target;
    if RunDir::is_run_dir(target) {
        if options.run_dir.is_some() {
            bail!(
                "--run-dir applies to a new run, not when resuming {}",
                target.display()
            );
        }
        return RunDir::open(target);
    }
    if target.is_dir() {
        bail!(
            "{}: a directory without {}: not a run directory",
            target.display(),
            crate::run_dir::CONFIG_FILE
        );
    }
    let config = ExperimentConfig::read(target)?;
    if let Some(existing) = options.run_dir.as_deref().filter(|p| RunDir::is_run_dir(p)) {
        return resume_started(existing, target, &config.experiment.name);
    }
    let scenario = ResolvedScenario::load(&config.experiment.scenario)?;
    scenario.build()?;
    let path = match &options.run_dir {
        Some(path) => path.clone(),
        None => {
            std::fs::create_dir_all(&options.runs_root)
                .with_context(|| format!("creating {}", options.runs_root.display()))?;
            RunDir::fresh_path(&options.runs_root, &config.experiment.name)
        }
    };
    RunDir::create(
        &path,
        target,
        &config.experiment.name,
        &scenario,
        &options.persisted(),
    )
}

/// `--run-dir DIR` with a config when DIR already holds a run: the same command restarts a
/// learner in a container (Kubernetes, docker-compose) and resumes. The run keeps the config it
/// started with; one naming another experiment is refused rather than mixed in.
fn resume_started(path: &Path, config_path: &Path, name: &str) -> anyhow::Result<RunDir> {
    let run = RunDir::open(path)?;
    let started = ExperimentConfig::read(&run.config_path())?;
    if started.experiment.name != name {
        bail!(
            "{}: a run of experiment '{}', but {} names experiment '{name}'; give another \
             --run-dir for a new run",
            path.display(),
            started.experiment.name,
            config_path.display()
        );
    }
    tracing::info!(
        "{} already holds run '{name}': resuming it with the config it started with ({} is not \
         re-read)",
        path.display(),
        config_path.display()
    );
    Ok(run)
}

/// The algorithm restored from the newest checkpoint that loads, with its counters, or a fresh
/// one when the run has no complete checkpoint. Checkpoints newer than the one resumed that
/// failed to load are set aside; when complete checkpoints exist but none loads (a config that
/// no longer fits them, say), nothing is renamed and the start fails.
fn restore(
    store: &CheckpointStore,
    hash: &str,
    build: impl Fn() -> Box<dyn Algorithm>,
) -> anyhow::Result<(Box<dyn Algorithm>, TrainingState, Option<PathBuf>)> {
    let mut failed: Vec<(PathBuf, algo::AlgoError)> = Vec::new();
    for checkpoint in store.complete()? {
        let mut algorithm = build();
        match algorithm.load(&checkpoint.path) {
            Ok(()) => {
                if checkpoint.state.config_hash != hash {
                    tracing::warn!(
                        "the run's config or scenario changed since checkpoint {} was written",
                        checkpoint.path.display()
                    );
                }
                tracing::info!(
                    "resuming from {} (policy version {}, {} env steps)",
                    checkpoint.path.display(),
                    algorithm.version(),
                    checkpoint.state.env_steps
                );
                for (path, _) in &failed {
                    store.set_aside(path)?;
                }
                let mut state = checkpoint.state;
                state.version = algorithm.version();
                state.config_hash = hash.to_string();
                return Ok((algorithm, state, Some(checkpoint.path)));
            }
            Err(e) => {
                tracing::warn!("skipping checkpoint {}: {e}", checkpoint.path.display());
                failed.push((checkpoint.path, e));
            }
        }
    }
    if let Some((path, error)) = failed.first() {
        bail!(
            "no checkpoint of this run loads (the newest, {}: {error}); has the config changed?              The checkpoints are left as they are",
            path.display()
        );
    }
    let state = TrainingState {
        config_hash: hash.to_string(),
        ..TrainingState::default()
    };
    Ok((build(), state, None))
}
