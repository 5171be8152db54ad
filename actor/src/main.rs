//! `gait-actor --learner URL [--envs N] [--token T | --token-file FILE] [--ca-cert FILE]
//! [--client-cert FILE --client-key FILE] [--name NAME]`: a rollout actor. Everything else (scenario, networks, exploration, seeds) comes from the learner.
//! SIGTERM or SIGINT stops it cleanly (exit 0); a second signal exits at once.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use gait_actor::ActorOptions;
use gait_actor::credentials::{ClientTls, read_token};
use tokio::signal::unix::{SignalKind, signal};
use tracing::info;

/// A gait-rl rollout actor.
#[derive(Debug, Parser)]
#[command(name = "gait-actor", version, about)]
struct Args {
    /// The learner's URL: http://host:port, or https://host:port with --ca-cert.
    #[arg(long, env = "GAIT_LEARNER")]
    learner: String,
    /// Environments to run, at most 4096 (0 or absent: the learner's default).
    #[arg(long, env = "GAIT_ENVS", default_value_t = 0, value_parser = clap::value_parser!(u32).range(..=4096))]
    envs: u32,
    /// Bearer token for the learner.
    #[arg(long, env = "GAIT_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// File holding the bearer token (used when --token / GAIT_TOKEN is empty or unset).
    #[arg(long, env = "GAIT_TOKEN_FILE", value_name = "FILE")]
    token_file: Option<PathBuf>,
    /// PEM file of the CA that signed the learner's certificate (https).
    #[arg(long, env = "GAIT_CA_CERT", value_name = "FILE")]
    ca_cert: Option<PathBuf>,
    /// PEM client certificate, for a learner that requires one (mutual TLS).
    #[arg(long, env = "GAIT_CLIENT_CERT", value_name = "FILE")]
    client_cert: Option<PathBuf>,
    /// PEM private key of --client-cert.
    #[arg(long, env = "GAIT_CLIENT_KEY", value_name = "FILE")]
    client_key: Option<PathBuf>,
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
    options.token = read_token(args.token, args.token_file.as_deref())?;
    options.tls = ClientTls::read(
        args.ca_cert.as_deref(),
        args.client_cert.as_deref(),
        args.client_key.as_deref(),
    )?;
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
