//! `gait-actor --learner URL [--envs N] [--token T] [--ca-cert FILE] [--name NAME]`: a rollout
//! actor. Everything else (scenario, networks, exploration, seeds) comes from the learner.
//! SIGTERM or SIGINT stops it cleanly (exit 0); a second signal exits at once.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use gait_actor::ActorOptions;
use tokio::signal::unix::{SignalKind, signal};
use tracing::info;

/// A gait-rl rollout actor.
#[derive(Debug, Parser)]
#[command(name = "gait-actor", version, about)]
struct Args {
    /// The learner's URL: http://host:port, or https://host:port with --ca-cert.
    #[arg(long, env = "GAIT_LEARNER")]
    learner: String,
    /// Environments to run (0 or absent: the learner's default).
    #[arg(long, env = "GAIT_ENVS", default_value_t = 0)]
    envs: u32,
    /// Bearer token for the learner.
    #[arg(long, env = "GAIT_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// PEM file of the CA that signed the learner's certificate (https).
    #[arg(long)]
    ca_cert: Option<PathBuf>,
    /// Name in the learner's logs (default: the host name).
    #[arg(long)]
    name: Option<String>,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let args = Args::parse();
    let mut options = ActorOptions::new(args.learner);
    options.envs = args.envs;
    options.token = args.token.filter(|t| !t.is_empty());
    if let Some(path) = &args.ca_cert {
        options.ca_certificate = Some(
            std::fs::read(path).with_context(|| format!("CA certificate {}", path.display()))?,
        );
    }
    options.name = args.name.unwrap_or_else(host_name);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut terminate = signal(SignalKind::terminate()).context("SIGTERM handler")?;
    let mut interrupt = signal(SignalKind::interrupt()).context("SIGINT handler")?;
    tokio::spawn(async move {
        tokio::select! {
            _ = terminate.recv() => info!("SIGTERM: stopping"),
            _ = interrupt.recv() => info!("SIGINT: stopping"),
        }
        let _ = stop_tx.send(true);
        tokio::select! {
            _ = terminate.recv() => {}
            _ = interrupt.recv() => {}
        }
        info!("second signal: exiting now");
        std::process::exit(1);
    });
    gait_actor::run(options, stop_rx).await
}

/// The host name (the pod's name in Kubernetes), or `gait-actor-<pid>`.
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| format!("gait-actor-{}", std::process::id()))
}
