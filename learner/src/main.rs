//! `gait-learner CONFIG | RUN_DIR`: trains an experiment, serving the `gait.v1.Learner` gRPC
//! service that actors connect to. A config file starts a new run in
//! `runs/<name>-<timestamp>/` (or `--run-dir`); a run directory resumes from its newest
//! complete checkpoint, and so does a config whose `--run-dir` already holds its run. SIGTERM
//! or SIGINT writes a checkpoint and exits cleanly; so does reaching the budget.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::Parser;
use gait_learner::config::DeviceChoice;
use gait_learner::session::{Session, StartOptions, TlsPaths};
use tokio::signal::unix::{SignalKind, signal};

/// Trains a gait-rl experiment: the learner of the actor–learner service.
#[derive(Debug, Parser)]
#[command(name = "gait-learner", version)]
struct Cli {
    /// An experiment config (.toml) to start a new run, or a run directory to resume.
    target: PathBuf,
    /// Directory of the new run (default: RUNS/<name>-<UTC timestamp>). When it already holds
    /// a run of the same experiment, that run resumes: one command starts and restarts a
    /// learner in a container.
    #[arg(long, value_name = "DIR")]
    run_dir: Option<PathBuf>,
    /// Parent directory of new runs.
    #[arg(long, value_name = "RUNS", default_value = "runs")]
    runs: PathBuf,
    /// gRPC address (overrides experiment.listen; port 0 picks a free port).
    #[arg(long, value_name = "HOST:PORT")]
    listen: Option<SocketAddr>,
    /// Prometheus address (overrides experiment.metrics_listen).
    #[arg(long, value_name = "HOST:PORT")]
    metrics_listen: Option<SocketAddr>,
    /// Environment-step budget, 0 for none (overrides experiment.budget_env_steps; kept by a
    /// new run).
    #[arg(long, value_name = "STEPS", value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64))]
    budget_steps: Option<u64>,
    /// Wall-time budget, s (overrides experiment.budget_seconds; kept by a new run).
    #[arg(long, value_name = "SECONDS")]
    budget_seconds: Option<f64>,
    /// auto, cpu or cuda (overrides experiment.device; kept by a new run).
    #[arg(long, value_parser = parse_device)]
    device: Option<DeviceChoice>,
    /// libtorch intra-op threads of the training loop, 0 for libtorch's default (overrides
    /// experiment.learner_threads; not kept by the run).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16))]
    threads: Option<u16>,
    /// No progress lines on stdout.
    #[arg(long)]
    quiet: bool,
    /// Listen beyond loopback without a token (sets experiment.allow_unauthenticated; a
    /// warning is logged). Without it, such a start is refused.
    #[arg(long)]
    allow_unauthenticated: bool,
    /// PEM certificate chain of the service: TLS (overrides experiment.tls_cert).
    #[arg(long, env = "GAIT_TLS_CERT", value_name = "FILE", requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// PEM private key of the service (overrides experiment.tls_key).
    #[arg(long, env = "GAIT_TLS_KEY", value_name = "FILE", requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// PEM certificate of the CA that signs client certificates: clients without one are
    /// refused (mutual TLS; overrides experiment.tls_client_ca).
    #[arg(long, env = "GAIT_TLS_CLIENT_CA", value_name = "FILE")]
    tls_client_ca: Option<PathBuf>,
}

fn parse_device(text: &str) -> Result<DeviceChoice, String> {
    match text {
        "auto" => Ok(DeviceChoice::Auto),
        "cpu" => Ok(DeviceChoice::Cpu),
        "cuda" => Ok(DeviceChoice::Cuda),
        other => Err(format!("expected auto, cpu or cuda, got '{other}'")),
    }
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(e) => {
            eprintln!("gait-learner: starting the runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(cli)) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gait-learner: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

async fn run(cli: Cli) -> anyhow::Result<()> {
    let options = StartOptions {
        target: cli.target,
        run_dir: cli.run_dir,
        runs_root: cli.runs,
        listen: cli.listen,
        metrics_listen: cli.metrics_listen,
        budget_env_steps: cli.budget_steps,
        budget_seconds: cli.budget_seconds,
        device: cli.device,
        learner_threads: cli.threads.map(usize::from),
        print_progress: !cli.quiet,
        allow_unauthenticated: cli.allow_unauthenticated,
        tls: TlsPaths {
            cert: cli.tls_cert,
            key: cli.tls_key,
            client_ca: cli.tls_client_ca,
        },
    };
    // Installed before the start: a SIGTERM while it loads (libtorch, a checkpoint) or as soon
    // as `learner.addr` appears stops the run cleanly once started, instead of killing it.
    let mut terminate = signal(SignalKind::terminate())?;
    let mut interrupt = signal(SignalKind::interrupt())?;
    let session = Session::start(options).await?;
    announce(&format!(
        "gait-learner: run directory {}; listening on {}{}{}",
        session.run_dir().path().display(),
        session.address(),
        session
            .metrics_address()
            .map(|a| format!("; live dashboard http://{a}/"))
            .unwrap_or_default(),
        session
            .resumed_from()
            .map(|p| format!("; resumed from {}", p.display()))
            .unwrap_or_default()
    ));
    let stop = session.stopper();
    let signals = tokio::spawn(async move {
        tokio::select! {
            _ = interrupt.recv() => tracing::info!("SIGINT: checkpointing and stopping"),
            _ = terminate.recv() => tracing::info!("SIGTERM: checkpointing and stopping"),
        }
        stop.store(true, Ordering::Relaxed);
    });
    let outcome = session.wait().await;
    signals.abort();
    let outcome = outcome?;
    announce(&format!(
        "gait-learner: {} after {} env steps, policy version {}; checkpoint {}",
        outcome.reason.describe(),
        outcome.state.env_steps,
        outcome.state.version,
        outcome.checkpoint.display()
    ));
    Ok(())
}

/// Prints `line` on stdout; a closed stdout (`gait-learner … | head -1`) is no reason to stop
/// training, so a failed write is only logged (the same news is in the log on stderr).
fn announce(line: &str) {
    use std::io::Write as _;
    if let Err(e) = writeln!(std::io::stdout(), "{line}") {
        tracing::debug!("stdout: {e}");
    }
}
