//! The `gait.v1.Learner` gRPC service: registration, the policy broadcast, trajectory upload
//! with validation and back-pressure, evaluation and status; and the server that hosts it
//! with the standard health and reflection services on one port.
//!
//! The service never touches libtorch: accepted chunks go through a bounded queue to the
//! training loop (a thread of its own), and policies come back through a watch channel.
//!
//! How a run ends, as actors see it: the health status of `gait.v1.Learner` turns
//! NOT_SERVING, `WatchPolicy` streams end with OK, `StreamTrajectories` calls return OK with
//! their summary, and the server closes its connections. A learner that died instead leaves
//! transport errors (UNAVAILABLE).

use std::collections::HashMap;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use gait_proto::v1::learner_server::{Learner, LearnerServer};
use gait_proto::v1::{
    EvaluateRequest, EvaluateResponse, ExperimentSpec, Exploration, FileContents,
    PolicyArchitecture, PolicyUpdate, RegisterRequest, StatusRequest, StreamSummary,
    TrajectoryChunk, WatchPolicyRequest,
};
use gait_proto::{MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use sim_core::task::ScenarioConfig;
use tokio::sync::{Semaphore, mpsc, watch};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::codec::CompressionEncoding;
use tonic::service::interceptor::InterceptedService;
use tonic::{Code, Request, Response, Status, Streaming};

use crate::auth::{TokenCheck, TokenDigest};
use crate::config::MAX_ENVS_PER_ACTOR;
use crate::metrics::Metrics;
use crate::trajectory::Trajectory;
use crate::wire::{self, ChunkSpec, Reason, ServiceError, StreamRuns, validate};
use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};

/// HTTP/2 flow-control window of each trajectory stream and connection, bytes.
const TRANSPORT_WINDOW_BYTES: u32 = 64 * 1024;

/// HTTP/2 ping interval and timeout: a stream whose actor vanished silently (network cut,
/// powered-off node) is dropped and counted within ~20 s.
const KEEP_ALIVE_INTERVAL: std::time::Duration = std::time::Duration::from_secs(10);
const KEEP_ALIVE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// The fully qualified name of the service (its health-check name).
pub const SERVICE_NAME: &str = "gait.v1.Learner";

/// Most episodes one `Evaluate` call may ask for.
pub const MAX_EVALUATION_EPISODES: u32 = 1000;

/// Longest evaluation episode, s.
pub const MAX_EVALUATION_SECONDS: f64 = 3600.0;

/// What the service tells actors and checks their chunks against.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// The run's name.
    pub run_name: String,
    /// The experiment seed.
    pub experiment_seed: u64,
    /// Environments of an actor that asks for none.
    pub envs_per_actor: u32,
    /// The scenario as TOML, as actors rebuild it.
    pub scenario_toml: String,
    /// Files the scenario names, by the path written in it, with their text.
    pub scenario_files: Vec<(String, String)>,
    /// The parsed scenario (for evaluation).
    pub scenario: ScenarioConfig,
    /// The policy network's shape.
    pub architecture: PolicyArchitecture,
    /// Which algorithm learns (the spec's wire enum).
    pub algorithm: gait_proto::v1::Algorithm,
    /// The actors' exploration.
    pub exploration: Exploration,
    /// What chunks look like and what their numbers may be.
    pub chunks: ChunkSpec,
    /// High 32 bits of the actor ids of this learner start (ids of different starts on one run
    /// directory never collide).
    pub actor_epoch: u64,
}

impl ServiceConfig {
    /// The experiment spec `Register` hands actor `actor_id` with `envs` environments:
    /// everything it needs to run the experiment's rollouts.
    pub fn spec(&self, actor_id: u64, envs: u32) -> ExperimentSpec {
        ExperimentSpec {
            protocol_version: PROTOCOL_VERSION,
            run_name: self.run_name.clone(),
            actor_id,
            experiment_seed: self.experiment_seed,
            envs,
            scenario_toml: self.scenario_toml.clone(),
            files: self
                .scenario_files
                .iter()
                .map(|(path, text)| FileContents {
                    path: path.clone(),
                    text: text.clone(),
                })
                .collect(),
            policy: Some(self.architecture.clone()),
            algorithm: self.algorithm as i32,
            chunk_steps: self.chunks.shape.chunk_steps,
            exploration: Some(self.exploration),
        }
    }
}

/// A registered actor.
#[derive(Debug, Clone)]
struct Registered {
    envs: u32,
}

struct Inner {
    config: ServiceConfig,
    actors: Mutex<HashMap<u64, Registered>>,
    next_actor: AtomicU64,
    policy: watch::Receiver<Arc<PolicyUpdate>>,
    chunks: mpsc::Sender<Trajectory>,
    stopping: watch::Receiver<bool>,
    metrics: Arc<Metrics>,
    evaluations: Semaphore,
}

/// The service (cheap to clone: shared state).
#[derive(Clone)]
pub struct LearnerService {
    inner: Arc<Inner>,
}

/// The training loop's and the host's ends of the service's channels.
pub struct ServiceChannels {
    /// Checked trajectories, in arrival order (bounded: a full queue holds actors back).
    pub chunks: mpsc::Receiver<Trajectory>,
    /// The published policy: every `WatchPolicy` stream sends each new value.
    pub policy: watch::Sender<Arc<PolicyUpdate>>,
    /// Set to true to end every open stream (the run is over).
    pub stopping: watch::Sender<bool>,
}

impl LearnerService {
    /// The service of `config`, broadcasting `initial` until the training loop publishes
    /// another, with a queue of `queue_chunks` chunks to the training loop.
    pub fn new(
        config: ServiceConfig,
        initial: PolicyUpdate,
        queue_chunks: usize,
        metrics: Arc<Metrics>,
    ) -> (Self, ServiceChannels) {
        let (chunk_tx, chunk_rx) = mpsc::channel(queue_chunks.max(1));
        let (policy_tx, policy_rx) = watch::channel(Arc::new(initial));
        let (stop_tx, stop_rx) = watch::channel(false);
        let service = Self {
            inner: Arc::new(Inner {
                config,
                actors: Mutex::new(HashMap::new()),
                next_actor: AtomicU64::new(1),
                policy: policy_rx,
                chunks: chunk_tx,
                stopping: stop_rx,
                metrics,
                evaluations: Semaphore::new(1),
            }),
        };
        (
            service,
            ServiceChannels {
                chunks: chunk_rx,
                policy: policy_tx,
                stopping: stop_tx,
            },
        )
    }

    fn registered_envs(&self, actor_id: u64) -> Option<u32> {
        lock(&self.inner.actors).get(&actor_id).map(|a| a.envs)
    }

    fn current_version(&self) -> u64 {
        self.inner.policy.borrow().version
    }

    /// Validates one chunk of a stream and decodes it; on success its run is recorded.
    fn admit(
        &self,
        runs: &mut StreamRuns,
        chunk: TrajectoryChunk,
    ) -> Result<Trajectory, wire::Rejection> {
        let envs = self
            .registered_envs(chunk.actor_id)
            .ok_or_else(|| validate::unknown_actor(chunk.actor_id))?;
        validate::check_env_index(&chunk, envs)?;
        let trajectory = wire::decode_trajectory(chunk, &self.inner.config.chunks)?;
        let origin = trajectory.origin();
        validate::check_version(&origin, self.current_version())?;
        runs.check(&origin)?;
        runs.record(&origin);
        Ok(trajectory)
    }
}

fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Watches one trajectory upload: counts it among the open streams while it lives, and as
/// broken when it ends without a clean end (the actor's end of stream, a rejection, the run's
/// end): a transport error (a connection cut or timed out by keep-alive), or a connection that
/// died under it, when tonic drops the call unfinished. Either way the chunk in flight is lost
/// and the chunks accepted before it stay. (A call the actor cancels reads as an end of stream:
/// hyper treats an HTTP/2 CANCEL like END_STREAM.)
struct UploadWatch<'a> {
    metrics: &'a Metrics,
    actor: Option<u64>,
    accepted_chunks: u64,
    clean: bool,
}

impl<'a> UploadWatch<'a> {
    fn new(metrics: &'a Metrics) -> Self {
        metrics.actors.fetch_add(1, Ordering::Relaxed);
        Self {
            metrics,
            actor: None,
            accepted_chunks: 0,
            clean: false,
        }
    }

    /// `result`, after marking the upload as ended cleanly.
    fn finish<T>(&mut self, result: T) -> T {
        self.clean = true;
        result
    }
}

impl Drop for UploadWatch<'_> {
    fn drop(&mut self) {
        self.metrics.actors.fetch_sub(1, Ordering::Relaxed);
        if !self.clean {
            self.metrics.broken_streams.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(
                "the trajectory stream of actor {} broke after {} accepted chunks: the chunk in \
                 flight is dropped",
                self.actor.map_or("?".into(), |id| id.to_string()),
                self.accepted_chunks
            );
        }
    }
}

/// Resolves when the run is over (`stopping` turns true, or its sender is dropped).
pub(crate) async fn stopped(mut stopping: watch::Receiver<bool>) {
    // An error means the host dropped its end: over as well.
    let _ = stopping.wait_for(|&s| s).await;
}

type PolicyStream = Pin<Box<dyn Stream<Item = Result<PolicyUpdate, Status>> + Send>>;

#[tonic::async_trait]
impl Learner for LearnerService {
    async fn register(
        &self,
        request: Request<RegisterRequest>,
    ) -> Result<Response<ExperimentSpec>, Status> {
        let request = request.into_inner();
        if request.protocol_version != PROTOCOL_VERSION {
            return Err(ServiceError::ProtocolVersion {
                ours: PROTOCOL_VERSION,
                theirs: request.protocol_version,
            }
            .into());
        }
        if *self.inner.stopping.borrow() {
            return Err(
                ServiceError::Unavailable("the run is over: the learner is shutting down").into(),
            );
        }
        let config = &self.inner.config;
        let envs = match request.requested_envs {
            0 => config.envs_per_actor,
            n => n.min(MAX_ENVS_PER_ACTOR),
        };
        let serial = self.inner.next_actor.fetch_add(1, Ordering::Relaxed);
        let actor_id = (config.actor_epoch << 32) | (serial & 0xFFFF_FFFF);
        lock(&self.inner.actors).insert(actor_id, Registered { envs });
        self.inner
            .metrics
            .registrations
            .fetch_add(1, Ordering::Relaxed);
        tracing::info!(
            "registered actor {actor_id} ('{}') with {envs} environments",
            request.actor_name
        );
        Ok(Response::new(config.spec(actor_id, envs)))
    }

    type WatchPolicyStream = PolicyStream;

    async fn watch_policy(
        &self,
        request: Request<WatchPolicyRequest>,
    ) -> Result<Response<Self::WatchPolicyStream>, Status> {
        let actor_id = request.into_inner().actor_id;
        if actor_id != 0 && self.registered_envs(actor_id).is_none() {
            return Err(ServiceError::from(validate::unknown_actor(actor_id)).into());
        }
        let mut policy = self.inner.policy.clone();
        let stopping = self.inner.stopping.clone();
        let (tx, rx) = mpsc::channel(1);
        tokio::spawn(async move {
            let stop = stopped(stopping);
            tokio::pin!(stop);
            loop {
                let update = Arc::clone(&policy.borrow_and_update());
                tokio::select! {
                    _ = &mut stop => return,
                    sent = tx.send(Ok((*update).clone())) => if sent.is_err() { return },
                }
                tokio::select! {
                    _ = &mut stop => return,
                    changed = policy.changed() => if changed.is_err() { return },
                    _ = tx.closed() => return,
                }
            }
        });
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    async fn stream_trajectories(
        &self,
        request: Request<Streaming<TrajectoryChunk>>,
    ) -> Result<Response<StreamSummary>, Status> {
        let metrics = &self.inner.metrics;
        let mut watch = UploadWatch::new(metrics);
        let mut stream = request.into_inner();
        let mut runs = StreamRuns::default();
        let mut summary = StreamSummary::default();
        let stop = stopped(self.inner.stopping.clone());
        tokio::pin!(stop);
        loop {
            let next = tokio::select! {
                _ = &mut stop => return watch.finish(Ok(Response::new(summary))),
                next = stream.message() => next,
            };
            let chunk = match next {
                Ok(Some(chunk)) => chunk,
                Ok(None) => return watch.finish(Ok(Response::new(summary))),
                Err(status) if is_decode_failure(&status) => {
                    metrics.reject(Reason::Decode);
                    tracing::warn!("rejected a chunk: {}", status.message());
                    return watch.finish(Err(status));
                }
                // A broken transport: the watch counts it when dropped.
                Err(status) => return Err(status),
            };
            let actor_id = chunk.actor_id;
            watch.actor = Some(actor_id);
            let trajectory = match self.admit(&mut runs, chunk) {
                Ok(trajectory) => trajectory,
                Err(rejection) => {
                    metrics.reject(rejection.reason);
                    tracing::warn!(
                        "rejected a chunk of actor {actor_id} ({}): {}",
                        rejection.reason.label(),
                        rejection.message
                    );
                    return watch.finish(Err(ServiceError::from(rejection).into()));
                }
            };
            let steps = trajectory.steps() as u64;
            // Back-pressure: with the queue full this waits, and the stream is not read on.
            tokio::select! {
                _ = &mut stop => return watch.finish(Ok(Response::new(summary))),
                sent = self.inner.chunks.send(trajectory) => if sent.is_err() {
                    return watch.finish(Err(
                        ServiceError::Unavailable("the training loop has stopped").into(),
                    ));
                },
            }
            summary.accepted_chunks += 1;
            summary.accepted_steps += steps;
            watch.accepted_chunks = summary.accepted_chunks;
        }
    }

    async fn evaluate(
        &self,
        request: Request<EvaluateRequest>,
    ) -> Result<Response<EvaluateResponse>, Status> {
        let request = request.into_inner();
        if request.episodes > MAX_EVALUATION_EPISODES {
            return Err(ServiceError::InvalidRequest {
                field: "episodes",
                message: format!(
                    "expected at most {MAX_EVALUATION_EPISODES}, got {}",
                    request.episodes
                ),
            }
            .into());
        }
        if !(request.duration_s.is_finite()
            && (0.0..=MAX_EVALUATION_SECONDS).contains(&request.duration_s))
        {
            return Err(ServiceError::InvalidRequest {
                field: "duration_s",
                message: format!(
                    "expected 0 (the horizon) to {MAX_EVALUATION_SECONDS} s, got {}",
                    request.duration_s
                ),
            }
            .into());
        }
        let _permit = self
            .inner
            .evaluations
            .acquire()
            .await
            .map_err(|_| ServiceError::Unavailable("the learner is shutting down"))?;
        let update = Arc::clone(&self.inner.policy.borrow());
        let architecture = self.inner.config.architecture.clone();
        let scenario = self.inner.config.scenario.clone();
        let options = EvaluateOptions {
            episodes: request.episodes.max(1),
            duration_s: request.duration_s,
            seed: request.seed,
            trajectory: request.trajectory,
        };
        let response = tokio::task::spawn_blocking(move || {
            let mut policy = gait_actor::policy::PolicyNetwork::from_update(&architecture, &update)
                .map_err(|e| ServiceError::Evaluation(format!("the current policy: {e}")))?;
            evaluate_policy(&scenario, &mut policy, &options)
                .map_err(|e| ServiceError::Evaluation(format!("evaluation: {e}")))
        })
        .await
        .map_err(|e| ServiceError::Evaluation(format!("evaluation failed: {e}")))??;
        Ok(Response::new(response))
    }

    async fn get_status(
        &self,
        _request: Request<StatusRequest>,
    ) -> Result<Response<gait_proto::v1::Status>, Status> {
        let m = &self.inner.metrics;
        let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let (mean_return, mean_term_returns) = m.mean_returns();
        Ok(Response::new(gait_proto::v1::Status {
            run_name: self.inner.config.run_name.clone(),
            policy_version: self.current_version(),
            env_steps: load(&m.env_steps),
            updates: load(&m.updates),
            episodes: load(&m.episodes),
            actors: m.actors.load(Ordering::Relaxed),
            env_steps_per_s: m.steps_per_second.get(),
            mean_return,
            reward_terms: m.reward_terms.clone(),
            mean_term_returns,
            rejected_chunks: m.rejected_total(),
            stale_chunks: load(&m.stale_chunks),
            mean_policy_lag: m.mean_policy_lag.get(),
            budget_env_steps: m.budget_env_steps,
            registrations: load(&m.registrations),
            broken_streams: load(&m.broken_streams),
            skipped_gradient_steps: load(&m.skipped_gradient_steps),
            withheld_policies: load(&m.withheld_policies),
            checkpoint_write_failures: load(&m.checkpoint_write_failures),
            metrics_write_failures: load(&m.metrics_write_failures),
            refused_checkpoints: load(&m.refused_checkpoints),
        }))
    }
}

/// Whether a stream error is a message that failed to decode (oversized or malformed: the
/// sender's fault, a rejection) rather than a broken transport (reset, keep-alive timeout).
/// tonic builds decode errors without a source; transport errors carry the h2 or I/O error.
fn is_decode_failure(status: &Status) -> bool {
    match status.code() {
        Code::OutOfRange | Code::ResourceExhausted => true,
        Code::Internal => std::error::Error::source(status).is_none(),
        _ => false,
    }
}

/// How the server is reached.
#[derive(Debug, Clone, Default)]
pub struct ServeOptions {
    /// The digest of the token calls to the `Learner` service must carry (none: no
    /// authentication).
    pub token: Option<TokenDigest>,
    /// The server's certificate and, optionally, the CA its clients' certificates must be
    /// signed by: TLS when given.
    pub tls: Option<ServerTls>,
}

/// The PEM files of a TLS server.
#[derive(Debug, Clone)]
pub struct ServerTls {
    /// Certificate chain of the server.
    pub certificate: Vec<u8>,
    /// Private key of the server.
    pub key: Vec<u8>,
    /// CA certificate of the clients: with it, a client without a certificate signed by this
    /// CA is refused during the handshake (mutual TLS).
    pub client_ca: Option<Vec<u8>>,
}

impl ServerTls {
    /// tonic's configuration of it.
    fn config(self) -> tonic::transport::ServerTlsConfig {
        let identity = tonic::transport::Identity::from_pem(self.certificate, self.key);
        let config = tonic::transport::ServerTlsConfig::new().identity(identity);
        match self.client_ca {
            Some(ca) => config.client_ca_root(tonic::transport::Certificate::from_pem(ca)),
            None => config,
        }
    }
}

/// Serves `service` with the health service (`health`, whose reporter the caller keeps) and
/// reflection on `listener` until `shutdown` resolves, then finishes the open calls.
pub async fn serve<H>(
    listener: tokio::net::TcpListener,
    service: LearnerService,
    health: tonic_health::pb::health_server::HealthServer<H>,
    options: ServeOptions,
    shutdown: impl std::future::Future<Output = ()> + Send,
) -> anyhow::Result<()>
where
    H: tonic_health::pb::health_server::Health,
{
    let metrics = Arc::clone(&service.inner.metrics);
    let learner = LearnerServer::new(service)
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
        .accept_compressed(CompressionEncoding::Gzip)
        .send_compressed(CompressionEncoding::Gzip);
    let learner = InterceptedService::new(learner, TokenCheck::new(options.token, metrics));
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(gait_proto::v1::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    // Small HTTP/2 receive windows: trajectory data waits in the actors (which then block and
    // follow the newest policy) instead of piling up in transport buffers, where it would go
    // stale. 64 KiB (HTTP/2's default) holds two chunks of the muscle model; larger messages still
    // pass (the window only paces them).
    let mut builder = tonic::transport::Server::builder()
        .initial_stream_window_size(Some(TRANSPORT_WINDOW_BYTES))
        .initial_connection_window_size(Some(TRANSPORT_WINDOW_BYTES))
        .http2_keepalive_interval(Some(KEEP_ALIVE_INTERVAL))
        .http2_keepalive_timeout(Some(KEEP_ALIVE_TIMEOUT));
    if let Some(tls) = options.tls {
        builder = builder.tls_config(tls.config())?;
    }
    let incoming = tokio_stream::StreamExt::map(
        tokio_stream::wrappers::TcpListenerStream::new(listener),
        |connection| {
            if let Ok(stream) = &connection {
                // Small chunks and policy updates should not wait for Nagle's algorithm.
                let _ = stream.set_nodelay(true);
            }
            connection
        },
    );
    builder
        .add_service(health)
        .add_service(reflection)
        .add_service(learner)
        .serve_with_incoming_shutdown(incoming, shutdown)
        .await?;
    Ok(())
}

/// Binds the service's address (port 0: a free port) and says which it got.
pub async fn bind(address: SocketAddr) -> anyhow::Result<(tokio::net::TcpListener, SocketAddr)> {
    let listener = tokio::net::TcpListener::bind(address)
        .await
        .map_err(|e| anyhow::anyhow!("binding {address}: {e}"))?;
    let bound = listener.local_addr()?;
    Ok((listener, bound))
}
