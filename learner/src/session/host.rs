//! The async side of a running learner: the bound sockets, the gRPC server with health and
//! reflection, the Prometheus endpoint, and the shutdown in order when the run ends.

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use tokio::sync::oneshot;
use tonic_health::ServingStatus;

use crate::config::{ExperimentConfig, ExperimentSection};
use crate::metrics::Metrics;
use crate::run_dir::RunDir;
use crate::service::{self, LearnerService, SERVICE_NAME, ServeOptions, ServerTls};
use crate::training::Outcome;

/// How long open calls may take to finish once the run is over.
const DRAIN: Duration = Duration::from_secs(10);

/// The bound sockets and how the server speaks.
pub(super) struct Endpoints {
    pub(super) listener: tokio::net::TcpListener,
    pub(super) address: SocketAddr,
    pub(super) metrics_listener: Option<tokio::net::TcpListener>,
    pub(super) metrics_address: Option<SocketAddr>,
    pub(super) serve_options: ServeOptions,
}

/// Binds the gRPC and Prometheus addresses of the config (the gRPC one written to the run
/// directory) and reads the token and the TLS files.
pub(super) async fn bind(config: &ExperimentConfig, run: &RunDir) -> anyhow::Result<Endpoints> {
    let e = &config.experiment;
    let token = config.token_digest()?;
    let tls = server_tls(e)?;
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
        serve_options: ServeOptions { token, tls },
    })
}

/// The TLS files of `[experiment]`, read; none without `tls_cert`.
fn server_tls(e: &ExperimentSection) -> anyhow::Result<Option<ServerTls>> {
    let read =
        |path: &Path| std::fs::read(path).with_context(|| format!("reading {}", path.display()));
    let (Some(cert), Some(key)) = (&e.tls_cert, &e.tls_key) else {
        return Ok(None);
    };
    Ok(Some(ServerTls {
        certificate: read(cert)?,
        key: read(key)?,
        client_ca: e.tls_client_ca.as_deref().map(read).transpose()?,
    }))
}

/// What the training loop calls when the run ends, before its final checkpoint: streams end
/// with OK and health says NOT_SERVING.
pub(super) fn end_of_run(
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
pub(super) struct Host<H: tonic_health::pb::health_server::Health> {
    pub(super) service: LearnerService,
    pub(super) health: tonic_health::pb::health_server::HealthServer<H>,
    pub(super) reporter: tonic_health::server::HealthReporter,
    pub(super) stopping: tokio::sync::watch::Sender<bool>,
    pub(super) metrics: Arc<Metrics>,
    pub(super) trainer_stop: Arc<AtomicBool>,
    /// The run's `metrics.jsonl`, which the dashboard shows.
    pub(super) dashboard_files: crate::dashboard::DashboardFiles,
}

impl<H: tonic_health::pb::health_server::Health> Host<H> {
    /// Serves until the run ends, then drains the open calls (at most [`DRAIN`]); the
    /// training loop's outcome, or why the server failed.
    pub(super) async fn run(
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
            dashboard_files,
        } = self;
        if let Some(listener) = endpoints.metrics_listener {
            if let Some(address) = endpoints.metrics_address {
                metrics
                    .dashboard_port
                    .store(u32::from(address.port()), Ordering::Relaxed);
            }
            tokio::spawn(crate::metrics::serve_metrics_port(
                listener,
                metrics,
                service.registry(),
                dashboard_files,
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
