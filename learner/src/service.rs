//! The `gait.v1.Learner` gRPC service: registration, the policy broadcast, trajectory upload
//! with validation and back-pressure, evaluation and status; and the server that hosts it
//! with the standard health and reflection services on one port.
//!
//! The service never touches libtorch: accepted chunks go through a bounded queue to the
//! training loop (a thread of its own), and policies come back through a watch channel.
//!
//! Every resource a client can take is bounded ([`crate::limits`]): connections
//! ([`connections`]), calls per connection, live registrations, environments and streams per
//! actor ([`registry`]), upload streams in total, message size (the experiment's largest legal
//! chunk: [`max_request_bytes`]), idle streams, unary deadlines ([`deadlines`]) and one
//! evaluation at a time ([`evaluation`]).
//!
//! How a run ends, as actors see it: the health status of `gait.v1.Learner` turns
//! NOT_SERVING, `WatchPolicy` streams end with OK, `StreamTrajectories` calls return OK with
//! their summary, and the server closes its connections. A learner that died instead leaves
//! transport errors (UNAVAILABLE).

use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use gait_proto::credential::presented_secret;
use gait_proto::v1::learner_server::{Learner, LearnerServer};
use gait_proto::v1::{
    EvaluateRequest, EvaluateResponse, ExperimentSpec, Exploration, FileContents,
    PolicyArchitecture, PolicyUpdate, RegisterRequest, StatusRequest, StreamSummary,
    TrajectoryChunk, WatchPolicyRequest,
};
use gait_proto::{MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use prost::Message;
use sim_core::task::ScenarioConfig;
use tokio::sync::{OwnedSemaphorePermit, Semaphore, mpsc, watch};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::codec::CompressionEncoding;
use tonic::service::interceptor::InterceptedService;
use tonic::{Code, Request, Response, Status, Streaming};

use crate::auth::{TokenCheck, TokenDigest};
use crate::limits::LimitsConfig;
use crate::metrics::Metrics;
use crate::trajectory::Trajectory;
use crate::wire::{self, ChunkShape, ChunkSpec, Reason, ServiceError, validate};
use deadlines::{UnaryDeadlines, WithDeadlines};
use evaluation::{EvaluationJob, Evaluator};
use gait_actor::criteria;
use gait_actor::evaluate::EvaluateOptions;
use registry::{ActorRegistry, Registration, RegistryLimits, StreamKind, StreamLease};

pub mod connections;
pub mod deadlines;
pub mod evaluation;
pub mod registry;
pub mod throughput;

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

/// How often registrations are checked for expiry.
const EXPIRY_SWEEP_INTERVAL: std::time::Duration = std::time::Duration::from_secs(1);

/// The largest message the service accepts for chunks of `shape`, bytes: the largest legal
/// chunk ([`gait_proto::chunk::ChunkLayout::max_encoded_len`]) with a margin of 1/16 and
/// 4 KiB (every other request the service takes is smaller).
pub fn max_request_bytes(shape: &ChunkShape) -> usize {
    let chunk = shape.layout.max_encoded_len(shape.chunk_steps as usize);
    chunk + chunk / 16 + 4096
}

/// The largest message the service sends, bytes: the policy update of `initial`'s network
/// (at the widest version number) with the margin of [`max_request_bytes`], or the protocol's
/// [`MAX_MESSAGE_BYTES`] for evaluation responses when that is larger.
fn max_response_bytes(initial: &PolicyUpdate) -> usize {
    let widest = PolicyUpdate {
        version: u64::MAX,
        ..initial.clone()
    };
    let policy = widest.encoded_len();
    (policy + policy / 16 + 4096).max(MAX_MESSAGE_BYTES)
}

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
    /// The bounds on what clients take of the service.
    pub limits: LimitsConfig,
}

impl ServiceConfig {
    /// The experiment spec `Register` hands a registration with `envs` environments:
    /// everything it needs to run the experiment's rollouts, and its secret.
    pub fn spec(&self, registration: &Registration, envs: u32) -> ExperimentSpec {
        ExperimentSpec {
            protocol_version: PROTOCOL_VERSION,
            run_name: self.run_name.clone(),
            actor_id: registration.actor_id,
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
            actor_secret: registration.secret.clone(),
        }
    }
}

struct Inner {
    config: ServiceConfig,
    registry: Arc<ActorRegistry>,
    /// One permit per trajectory stream that may be open (`limits.max_upload_streams`).
    upload_streams: Arc<Semaphore>,
    /// Bytes of the largest message accepted and sent.
    message_bytes: (usize, usize),
    policy: watch::Receiver<Arc<PolicyUpdate>>,
    chunks: mpsc::Sender<Trajectory>,
    stopping: watch::Receiver<bool>,
    metrics: Arc<Metrics>,
    evaluator: Evaluator,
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
        let message_bytes = (
            max_request_bytes(&config.chunks.shape),
            max_response_bytes(&initial),
        );
        let (policy_tx, policy_rx) = watch::channel(Arc::new(initial));
        let (stop_tx, stop_rx) = watch::channel(false);
        let limits = &config.limits;
        let registry = ActorRegistry::new(
            RegistryLimits {
                max_actors: limits.max_actors,
                max_streams_per_actor: limits.max_streams_per_actor,
                expiry: limits.actor_expiry(),
            },
            config.actor_epoch,
            Arc::clone(&metrics),
        );
        let service = Self {
            inner: Arc::new(Inner {
                upload_streams: Arc::new(Semaphore::new(limits.max_upload_streams)),
                registry: Arc::new(registry),
                message_bytes,
                config,
                policy: policy_rx,
                chunks: chunk_tx,
                stopping: stop_rx,
                evaluator: Evaluator::new(Arc::clone(&metrics)),
                metrics,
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

    /// The live registrations (the dashboard's `/actors.json` reads their pace).
    pub fn registry(&self) -> Arc<ActorRegistry> {
        Arc::clone(&self.inner.registry)
    }

    fn current_version(&self) -> u64 {
        self.inner.policy.borrow().version
    }

    /// Bytes of the largest message the service accepts (from the experiment's chunk shape)
    /// and sends.
    pub fn message_limits(&self) -> (usize, usize) {
        self.inner.message_bytes
    }

    /// Validates one chunk of the stream `lease` holds and decodes it; on success its run is
    /// recorded.
    fn admit(
        &self,
        lease: &StreamLease,
        chunk: TrajectoryChunk,
    ) -> Result<Trajectory, wire::Rejection> {
        let stream_actor = lease.actor_id();
        if chunk.actor_id != stream_actor {
            return Err(if self.inner.registry.is_live(chunk.actor_id) {
                validate::actor_mismatch(stream_actor, chunk.actor_id)
            } else {
                validate::unknown_actor(chunk.actor_id)
            });
        }
        validate::check_env_index(&chunk, lease.envs())?;
        let trajectory = wire::decode_trajectory(chunk, &self.inner.config.chunks)?;
        let origin = trajectory.origin();
        validate::check_version(&origin, self.current_version())?;
        self.inner
            .registry
            .record_chunk(lease, &origin, trajectory.steps() as u64)?;
        Ok(trajectory)
    }

    /// The lease of the stream whose first chunk is `chunk`, for the secret it `presented`.
    fn open_upload(
        &self,
        chunk: &TrajectoryChunk,
        presented: Option<&str>,
    ) -> Result<StreamLease, ServiceError> {
        let opened = self
            .inner
            .registry
            .open(chunk.actor_id, presented, StreamKind::Upload);
        if let Err(error) = &opened {
            match error {
                ServiceError::Rejected(rejection) => self.inner.metrics.reject(rejection.reason),
                ServiceError::Limit { key, .. } => self.inner.metrics.refuse_by_limit(key),
                _ => {}
            }
        }
        opened
    }

    /// The environments granted to an actor that asked for `requested` (0: the default).
    fn granted_envs(&self, requested: u32) -> u32 {
        let config = &self.inner.config;
        let max = config.limits.max_envs_per_actor;
        match requested {
            0 => config.envs_per_actor,
            n if n > max => {
                self.inner
                    .metrics
                    .refuse_by_limit("limits.max_envs_per_actor");
                tracing::warn!(
                    "an actor asked for {n} environments: granted {max} (limits.max_envs_per_actor)"
                );
                max
            }
            n => n,
        }
    }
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
        let envs = self.granted_envs(request.requested_envs);
        let registration = self
            .inner
            .registry
            .register(&request.actor_name, envs)
            .inspect_err(|e| {
                if let ServiceError::Limit { key, .. } = e {
                    self.inner.metrics.refuse_by_limit(key);
                }
                tracing::warn!("refused to register '{}': {e}", request.actor_name);
            })?;
        self.inner
            .metrics
            .registrations
            .fetch_add(1, Ordering::Relaxed);
        tracing::info!(
            "registered actor {} ('{}') with {envs} environments",
            registration.actor_id,
            request.actor_name
        );
        Ok(Response::new(self.inner.config.spec(&registration, envs)))
    }

    type WatchPolicyStream = PolicyStream;

    async fn watch_policy(
        &self,
        request: Request<WatchPolicyRequest>,
    ) -> Result<Response<Self::WatchPolicyStream>, Status> {
        let presented = presented_secret(request.metadata()).map(str::to_owned);
        let actor_id = request.into_inner().actor_id;
        let metrics = Arc::clone(&self.inner.metrics);
        let lease = self
            .inner
            .registry
            .open(actor_id, presented.as_deref(), StreamKind::Watch)
            .inspect_err(|e| match e {
                ServiceError::Rejected(rejection) => metrics.refuse_watch(rejection.reason),
                ServiceError::Limit { key, .. } => metrics.refuse_by_limit(key),
                _ => {}
            })?;
        let policy = self.inner.policy.clone();
        let stopping = self.inner.stopping.clone();
        let (tx, rx) = mpsc::channel(1);
        tokio::spawn(async move {
            metrics.policy_watches.fetch_add(1, Ordering::Relaxed);
            follow_policy(policy, stopping, tx).await;
            metrics.policy_watches.fetch_sub(1, Ordering::Relaxed);
            drop(lease);
        });
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    async fn stream_trajectories(
        &self,
        request: Request<Streaming<TrajectoryChunk>>,
    ) -> Result<Response<StreamSummary>, Status> {
        let metrics = &self.inner.metrics;
        let mut watch = UploadWatch::new(metrics);
        let Ok(slot) = Arc::clone(&self.inner.upload_streams).try_acquire_owned() else {
            metrics.refuse_by_limit("limits.max_upload_streams");
            return watch.finish(Err(ServiceError::Limit {
                what: "open trajectory streams",
                limit: self.inner.config.limits.max_upload_streams as u64,
                key: "limits.max_upload_streams",
            }
            .into()));
        };
        let presented = presented_secret(request.metadata()).map(str::to_owned);
        let upload = Upload {
            stream: request.into_inner(),
            presented,
            lease: None,
            _slot: slot,
        };
        self.receive(upload, &mut watch).await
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
        if !(0.0..1.0).contains(&request.initial_phase) {
            return Err(ServiceError::InvalidRequest {
                field: "initial_phase",
                message: format!("expected a phase in [0, 1), got {}", request.initial_phase),
            }
            .into());
        }
        let scenario = &self.inner.config.scenario;
        let by_criterion = |requested: bool| request.by_criterion && requested;
        let job = EvaluationJob {
            scenario: scenario.clone(),
            architecture: self.inner.config.architecture.clone(),
            update: Arc::clone(&self.inner.policy.borrow()),
            options: EvaluateOptions {
                episodes: if by_criterion(request.episodes == 0) {
                    scenario.criterion.episodes
                } else {
                    request.episodes.max(1)
                },
                duration_s: if by_criterion(request.duration_s == 0.0) {
                    criteria::evaluation_duration_s(scenario)
                } else {
                    request.duration_s
                },
                seed: request.seed,
                trajectory: request.trajectory,
                initial_phase: request.initial_phase,
            },
        };
        let mut response = self.inner.evaluator.run(job).await?;
        response.scenario_toml = self.inner.config.scenario_toml.clone();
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
            dashboard_port: m.dashboard_port.load(Ordering::Relaxed),
            actor_activity: self
                .inner
                .registry
                .activity()
                .into_iter()
                .map(|a| gait_proto::v1::ActorActivity {
                    actor_id: a.actor_id,
                    name: a.name,
                    envs: a.envs,
                    env_steps: a.env_steps,
                    env_steps_per_s: a.env_steps_per_s,
                    since_last_chunk_s: a.since_last_chunk_s.unwrap_or(-1.0),
                    registered_s: a.registered_s,
                    uploads: u32::try_from(a.uploads).unwrap_or(u32::MAX),
                })
                .collect(),
        }))
    }
}

/// One trajectory upload in progress: its stream, the secret its call presented, the lease
/// taken at its first chunk, and its place among the open streams.
struct Upload {
    stream: Streaming<TrajectoryChunk>,
    presented: Option<String>,
    lease: Option<StreamLease>,
    _slot: OwnedSemaphorePermit,
}

impl LearnerService {
    /// Reads an upload's chunks into the training queue until it ends, is refused, idles
    /// past `limits.idle_stream_timeout_s`, or the run ends.
    async fn receive(
        &self,
        mut upload: Upload,
        watch: &mut UploadWatch<'_>,
    ) -> Result<Response<StreamSummary>, Status> {
        let metrics = &self.inner.metrics;
        let idle = self.inner.config.limits.idle_stream_timeout();
        let mut summary = StreamSummary::default();
        let stop = stopped(self.inner.stopping.clone());
        tokio::pin!(stop);
        loop {
            let next = tokio::select! {
                _ = &mut stop => return watch.finish(Ok(Response::new(summary))),
                next = tokio::time::timeout(idle, upload.stream.message()) => next,
            };
            let chunk = match next {
                Ok(Ok(Some(chunk))) => chunk,
                Ok(Ok(None)) => return watch.finish(Ok(Response::new(summary))),
                Ok(Err(status)) if is_decode_failure(&status) => {
                    metrics.reject(Reason::Decode);
                    tracing::warn!("rejected a chunk: {}", status.message());
                    return watch.finish(Err(status));
                }
                // A broken transport: the watch counts it when dropped.
                Ok(Err(status)) => return Err(status),
                Err(_) => {
                    metrics.refuse_by_limit("limits.idle_stream_timeout_s");
                    let error = ServiceError::IdleStream {
                        seconds: idle.as_secs_f64(),
                    };
                    tracing::warn!(
                        "closed the trajectory stream of actor {:?}: {error}",
                        watch.actor
                    );
                    return watch.finish(Err(error.into()));
                }
            };
            let actor_id = chunk.actor_id;
            watch.actor = Some(actor_id);
            let lease = match &mut upload.lease {
                Some(lease) => lease,
                None => match self.open_upload(&chunk, upload.presented.as_deref()) {
                    Ok(lease) => upload.lease.insert(lease),
                    Err(error) => {
                        tracing::warn!(
                            "refused the trajectory stream of actor {actor_id}: {error}"
                        );
                        return watch.finish(Err(error.into()));
                    }
                },
            };
            let trajectory = match self.admit(lease, chunk) {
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
}

/// Sends the current policy to `tx`, then every new version, until the run ends or the
/// caller goes away.
async fn follow_policy(
    mut policy: watch::Receiver<Arc<PolicyUpdate>>,
    stopping: watch::Receiver<bool>,
    tx: mpsc::Sender<Result<PolicyUpdate, Status>>,
) {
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
    let limits = service.inner.config.limits.clone();
    let (request_bytes, response_bytes) = service.message_limits();
    tracing::info!(
        "messages: at most {request_bytes} bytes accepted (the experiment's largest chunk), \
         {response_bytes} sent"
    );
    tokio::spawn(sweep_expired(
        Arc::clone(&service.inner.registry),
        stopped(service.inner.stopping.clone()),
    ));
    let learner = LearnerServer::new(service)
        .max_decoding_message_size(request_bytes)
        .max_encoding_message_size(response_bytes)
        .accept_compressed(CompressionEncoding::Gzip)
        .send_compressed(CompressionEncoding::Gzip);
    let deadlines = UnaryDeadlines {
        request: limits.request_timeout(),
        evaluation: limits.evaluation_timeout(),
    };
    let learner = WithDeadlines::new(learner, deadlines, Arc::clone(&metrics));
    let learner = InterceptedService::new(
        learner,
        TokenCheck::new(options.token, Arc::clone(&metrics)),
    );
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
        .http2_keepalive_timeout(Some(KEEP_ALIVE_TIMEOUT))
        .concurrency_limit_per_connection(limits.max_calls_per_connection);
    if let Some(tls) = options.tls {
        builder = builder.tls_config(tls.config())?;
    }
    let incoming = connections::bounded(listener, limits.max_connections, metrics);
    builder
        .add_service(health)
        .add_service(reflection)
        .add_service(learner)
        .serve_with_incoming_shutdown(incoming, shutdown)
        .await?;
    Ok(())
}

/// Forgets expired registrations every [`EXPIRY_SWEEP_INTERVAL`] until `shutdown` resolves
/// (an expired actor is refused at once anyway: this frees its place and its memory).
async fn sweep_expired(
    registry: Arc<ActorRegistry>,
    shutdown: impl std::future::Future<Output = ()>,
) {
    tokio::pin!(shutdown);
    let mut ticker = tokio::time::interval(EXPIRY_SWEEP_INTERVAL);
    loop {
        tokio::select! {
            _ = &mut shutdown => return,
            _ = ticker.tick() => { registry.sweep(); }
        }
    }
}

/// Binds the service's address (port 0: a free port) and says which it got.
pub async fn bind(address: SocketAddr) -> anyhow::Result<(tokio::net::TcpListener, SocketAddr)> {
    let listener = tokio::net::TcpListener::bind(address)
        .await
        .map_err(|e| anyhow::anyhow!("binding {address}: {e}"))?;
    let bound = listener.local_addr()?;
    Ok((listener, bound))
}
