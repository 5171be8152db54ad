//! The actor's life against a learner: connect (http, or https with a CA certificate), Register
//! for the experiment spec, WatchPolicy for the newest weights, and StreamTrajectories fed by
//! the rollout thread through a bounded queue.
//!
//! - Compression: gzip is accepted on responses (the policy broadcast); chunks are sent
//!   uncompressed, because a walk_torque chunk shrinks by only 24 % under gzip (f32 data) at
//!   about 0.9 ms of CPU per 64-step chunk: most of a core at 50,000 env steps/s (measured on
//!   loopback, 2×256 networks: 52,000 env steps/s uncompressed, 21,000 with gzip; the ignored
//!   test `walk_torque_end_to_end_steps_per_second` in `actor/tests/client.rs`).
//! - Back-pressure: the queue holds one round of chunks (one per environment); when the
//!   learner reads slower than the environments produce, the rollout thread blocks on it.
//! - Resilience: any end of a session (learner restart, network loss, a chunk the learner
//!   rejects, a policy stream that ends) is logged and followed by a reconnection after a
//!   [`Backoff`] delay; every session registers anew (a new actor_id and secret) and builds
//!   its environments afresh (new run_ids). A refusal marked register-again (the learner
//!   forgot the registration: it expired, or the learner restarted) is the expected end of a
//!   registration, logged as such rather than as a failure.
//! - Identity: the secret of the registration goes as `x-gait-actor-secret` metadata on the
//!   policy and trajectory streams ([`gait_proto::credential`]).
//! - Shutdown: when the `shutdown` signal fires, the rollout stops, the chunks already queued
//!   are sent, the stream is closed (the learner's summary is logged) and [`run`] returns.
//! - Progress: env steps/s, chunks sent, the acting policy version and its lag behind the
//!   newest version received are logged every [`PROGRESS_INTERVAL`].

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use gait_proto::credential::{ACTOR_SECRET_METADATA, asks_to_register_again, secret_value};
use gait_proto::v1::learner_client::LearnerClient;
use gait_proto::v1::{
    ExperimentSpec, PolicyArchitecture, PolicyUpdate, RegisterRequest, TrajectoryChunk,
    WatchPolicyRequest,
};
use gait_proto::{MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use tokio::sync::{mpsc, watch};
use tokio_stream::wrappers::ReceiverStream;
use tonic::codec::CompressionEncoding;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::Interceptor;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Channel, Endpoint};
use tracing::{debug, error, info, warn};

use crate::backoff::{Backoff, BackoffConfig};
use crate::credentials::ClientTls;
use crate::policy::PolicyNetwork;
use crate::rollout::{Rollout, RolloutError, RolloutSpec};

/// How often progress is logged.
pub const PROGRESS_INTERVAL: Duration = Duration::from_secs(5);
/// How long a stopping actor waits for the learner to take the queued chunks.
const DRAIN_TIMEOUT: Duration = Duration::from_secs(10);
/// Connection timeout.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);
/// How long Register may take (the streams have no deadline; keep-alive pings watch them).
const REGISTER_TIMEOUT: Duration = Duration::from_secs(30);
/// HTTP/2 ping interval and timeout: a silent network loss ends the session within ~15 s.
const KEEP_ALIVE_INTERVAL: Duration = Duration::from_secs(5);
const KEEP_ALIVE_TIMEOUT: Duration = Duration::from_secs(10);

/// What the actor is told on its command line; everything else comes from the learner.
#[derive(Debug, Clone)]
pub struct ActorOptions {
    /// The learner's URL, `http://host:port` or `https://host:port`.
    pub learner: String,
    /// Environments to ask for (0: the learner's default).
    pub envs: u32,
    /// Bearer token sent as `authorization: Bearer <token>` on every call.
    pub token: Option<String>,
    /// The CA that signed the learner's certificate (needed for https) and the client
    /// certificate of mutual TLS.
    pub tls: ClientTls,
    /// Name in the learner's logs.
    pub name: String,
    /// Reconnection delays.
    pub backoff: BackoffConfig,
}

impl ActorOptions {
    /// Options for `learner` with the defaults: the learner's env count, no token, no TLS
    /// material, the name `gait-actor`, the default backoff.
    pub fn new(learner: impl Into<String>) -> Self {
        Self {
            learner: learner.into(),
            envs: 0,
            token: None,
            tls: ClientTls::default(),
            name: "gait-actor".into(),
            backoff: BackoffConfig::default(),
        }
    }
}

/// Adds `authorization: Bearer <token>` to every call when a token is set, and the
/// registration's secret once registered.
#[derive(Debug, Clone)]
struct Auth {
    bearer: Option<MetadataValue<Ascii>>,
    secret: Option<MetadataValue<Ascii>>,
}

impl Interceptor for Auth {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        let metadata = request.metadata_mut();
        if let Some(value) = &self.bearer {
            metadata.insert("authorization", value.clone());
        }
        if let Some(value) = &self.secret {
            metadata.insert(ACTOR_SECRET_METADATA, value.clone());
        }
        Ok(request)
    }
}

/// The learner no longer knows the registration: a refusal marked register-again.
#[derive(Debug, thiserror::Error)]
#[error("the learner no longer knows actor {actor_id} ({message}); registering again")]
struct Forgotten {
    actor_id: u64,
    message: String,
}

/// The error of a session ended by `status`, in `what` (a stream's name).
fn session_error(what: &str, actor_id: u64, status: &tonic::Status) -> anyhow::Error {
    if asks_to_register_again(status) {
        return Forgotten {
            actor_id,
            message: status.message().to_string(),
        }
        .into();
    }
    anyhow!("{what}: {} ({:?})", status.message(), status.code())
}

/// A client of `channel` with the service's message limits and compression.
fn learner_client(channel: Channel, auth: Auth) -> Client {
    LearnerClient::with_interceptor(channel, auth)
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
        .accept_compressed(CompressionEncoding::Gzip)
}

type Client = LearnerClient<InterceptedService<Channel, Auth>>;

/// Counters shared by the rollout thread and the progress log.
#[derive(Debug, Default)]
struct Progress {
    env_steps: AtomicU64,
    chunks: AtomicU64,
    acting_version: AtomicU64,
    newest_version: AtomicU64,
}

/// Why a session ended.
enum SessionEnd {
    /// The shutdown signal fired.
    Shutdown,
    /// The learner or the network failed the session; reconnect.
    Failed(anyhow::Error),
}

/// Resolves when `shutdown` turns true (never, if its sender is gone).
async fn stopped(shutdown: &mut watch::Receiver<bool>) {
    if shutdown.wait_for(|&stop| stop).await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// The endpoint of `options.learner`, with TLS for https.
fn endpoint(options: &ActorOptions) -> anyhow::Result<Endpoint> {
    let endpoint = Endpoint::from_shared(options.learner.clone())
        .with_context(|| format!("learner URL '{}'", options.learner))?
        .connect_timeout(CONNECT_TIMEOUT)
        .tcp_nodelay(true)
        .http2_keep_alive_interval(KEEP_ALIVE_INTERVAL)
        .keep_alive_timeout(KEEP_ALIVE_TIMEOUT)
        .keep_alive_while_idle(true);
    options.tls.apply(endpoint, &options.learner)
}

/// Runs the actor until `shutdown` turns true: sessions with the learner, reconnecting after
/// every failure. Errors only for unusable options (URL, token, TLS); everything the learner
/// or the network does is retried.
pub async fn run(options: ActorOptions, mut shutdown: watch::Receiver<bool>) -> anyhow::Result<()> {
    let endpoint = endpoint(&options)?;
    let auth = Auth {
        bearer: options
            .token
            .as_ref()
            .map(|t| MetadataValue::try_from(format!("Bearer {t}")))
            .transpose()
            .context("the token must be printable ASCII")?,
        secret: None,
    };
    let progress = Arc::new(Progress::default());
    let reporter = tokio::spawn(report_progress(Arc::clone(&progress)));
    let mut backoff = Backoff::new(options.backoff);
    loop {
        let started = Instant::now();
        match session(&endpoint, &auth, &options, &progress, &mut shutdown).await {
            SessionEnd::Shutdown => break,
            SessionEnd::Failed(e) => {
                let delay = backoff.next_delay(started.elapsed());
                if e.is::<Forgotten>() {
                    info!("{e} in {:.2} s", delay.as_secs_f64());
                } else {
                    warn!(
                        "session with {} ended: {e:#}; reconnecting in {:.2} s",
                        options.learner,
                        delay.as_secs_f64()
                    );
                }
                tokio::select! {
                    () = tokio::time::sleep(delay) => {}
                    () = stopped(&mut shutdown) => break,
                }
            }
        }
    }
    reporter.abort();
    info!("actor stopped");
    Ok(())
}

/// One registration: connect, register, then serve until something ends it.
async fn session(
    endpoint: &Endpoint,
    auth: &Auth,
    options: &ActorOptions,
    progress: &Arc<Progress>,
    shutdown: &mut watch::Receiver<bool>,
) -> SessionEnd {
    let setup = async {
        let channel = endpoint.connect().await.context("connect")?;
        let mut client = learner_client(channel.clone(), auth.clone());
        let request = RegisterRequest {
            actor_name: options.name.clone(),
            requested_envs: options.envs,
            protocol_version: PROTOCOL_VERSION,
        };
        let spec = tokio::time::timeout(REGISTER_TIMEOUT, client.register(request))
            .await
            .map_err(|_| anyhow!("register: no answer in {REGISTER_TIMEOUT:?}"))?
            .map_err(|s| anyhow!("register: {} ({:?})", s.message(), s.code()))?
            .into_inner();
        let secret = secret_value(&spec.actor_secret).context("the learner's spec")?;
        let registered = Auth {
            secret: Some(secret),
            ..auth.clone()
        };
        anyhow::Ok((learner_client(channel, registered), spec))
    };
    let (client, spec) = tokio::select! {
        setup = setup => match setup {
            Ok(v) => v,
            Err(e) => return SessionEnd::Failed(e),
        },
        () = stopped(shutdown) => return SessionEnd::Shutdown,
    };
    match serve(client, spec, options, progress, shutdown).await {
        Ok(()) => SessionEnd::Shutdown,
        Err(e) => SessionEnd::Failed(e),
    }
}

/// The number of environments to run: the spec's (the learner decides, normally granting the
/// request), or the request when the spec names none.
fn env_count(spec: &ExperimentSpec, requested: u32) -> anyhow::Result<usize> {
    match (spec.envs, requested) {
        (0, 0) => bail!("the spec names no environments and none were requested"),
        (0, r) => Ok(r as usize),
        (s, r) => {
            if r != 0 && r != s {
                warn!(
                    requested = r,
                    granted = s,
                    "the learner granted another number of environments"
                );
            }
            Ok(s as usize)
        }
    }
}

/// Aborts a task when dropped.
struct AbortOnDrop<T>(tokio::task::JoinHandle<T>);

impl<T> Drop for AbortOnDrop<T> {
    fn drop(&mut self) {
        self.0.abort();
    }
}

/// What ended the streaming phase.
enum Event {
    Stream(Result<tonic::Response<gait_proto::v1::StreamSummary>, tonic::Status>),
    Policy(anyhow::Error),
    Rollout(anyhow::Error),
    Shutdown,
}

/// What ended a session means: Ok after a shutdown (once the learner has taken the queued
/// chunks, or [`DRAIN_TIMEOUT`] has passed), Err for anything that calls for a reconnection.
async fn conclude<F>(
    event: Event,
    actor_id: u64,
    stream: std::pin::Pin<&mut F>,
) -> anyhow::Result<()>
where
    F: std::future::Future<
            Output = Result<tonic::Response<gait_proto::v1::StreamSummary>, tonic::Status>,
        >,
{
    match event {
        Event::Shutdown => {
            // The rollout stops, drops its sender, and the stream ends after the queued chunks.
            match tokio::time::timeout(DRAIN_TIMEOUT, stream).await {
                Ok(Ok(summary)) => {
                    let s = summary.into_inner();
                    info!(
                        accepted_chunks = s.accepted_chunks,
                        accepted_steps = s.accepted_steps,
                        "trajectory stream closed"
                    );
                }
                Ok(Err(status)) => warn!(
                    "the learner ended the trajectory stream at shutdown: {} ({:?})",
                    status.message(),
                    status.code()
                ),
                Err(_) => warn!("the learner did not take the queued chunks in time"),
            }
            Ok(())
        }
        Event::Stream(Ok(summary)) => Err(anyhow!(
            "the learner closed the trajectory stream ({} chunks accepted)",
            summary.into_inner().accepted_chunks
        )),
        Event::Stream(Err(status)) => Err(session_error("trajectory stream", actor_id, &status)),
        Event::Policy(e) | Event::Rollout(e) => Err(e),
    }
}

/// A registered session: the policy watch, the rollout thread and the trajectory stream.
/// Returns Ok after a shutdown, Err for anything that calls for a reconnection.
async fn serve(
    mut client: Client,
    spec: ExperimentSpec,
    options: &ActorOptions,
    progress: &Arc<Progress>,
    shutdown: &mut watch::Receiver<bool>,
) -> anyhow::Result<()> {
    if spec.protocol_version != PROTOCOL_VERSION {
        bail!(
            "the learner speaks protocol {}, this actor {PROTOCOL_VERSION}",
            spec.protocol_version
        );
    }
    let envs = env_count(&spec, options.envs)?;
    let actor_id = spec.actor_id;
    let checked = RolloutSpec::from_spec(&spec)?;
    info!(
        actor_id = spec.actor_id,
        run = %spec.run_name,
        envs,
        chunk_steps = checked.chunk_steps,
        "registered"
    );
    let (policy_tx, mut policy_rx) = watch::channel(None);
    let mut watcher = AbortOnDrop(tokio::spawn(watch_policies(
        client.clone(),
        spec.actor_id,
        policy_tx,
        Arc::clone(progress),
    )));
    // The rollout starts with the first policy.
    let first = tokio::select! {
        first = policy_rx.wait_for(Option::is_some) => first.ok().and_then(|p| p.clone()),
        () = stopped(shutdown) => return Ok(()),
    };
    let Some(first) = first else {
        return Err(match (&mut watcher.0).await {
            Ok(e) => e,
            Err(e) => anyhow!("policy stream task: {e}"),
        });
    };
    policy_rx.mark_unchanged();
    // One round of chunks (one per env) waits here at most: more would only go stale.
    let (chunk_tx, chunk_rx) = mpsc::channel(envs);
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut rollout = tokio::task::spawn_blocking({
        let progress = Arc::clone(progress);
        let handle = tokio::runtime::Handle::current();
        move || {
            let thread = RolloutThread {
                spec,
                envs,
                architecture: checked.architecture,
                policies: policy_rx,
                chunks: chunk_tx,
                stop: stop_rx,
                progress,
                handle,
            };
            thread.run(&first)
        }
    });
    let mut stream = Box::pin(client.stream_trajectories(ReceiverStream::new(chunk_rx)));
    let event = tokio::select! {
        r = &mut stream => Event::Stream(r),
        r = &mut watcher.0 => Event::Policy(r.unwrap_or_else(|e| anyhow!("policy stream task: {e}"))),
        r = &mut rollout => Event::Rollout(match r {
            Ok(Ok(())) => anyhow!("the rollout stopped"),
            Ok(Err(e)) => anyhow::Error::new(e).context("rollout"),
            Err(e) => anyhow!("rollout thread: {e}"),
        }),
        () = stopped(shutdown) => Event::Shutdown,
    };
    let _ = stop_tx.send(true);
    let rollout_awaited = matches!(event, Event::Rollout(_));
    let result = conclude(event, actor_id, stream.as_mut()).await;
    drop(stream);
    if !rollout_awaited {
        // The thread ends now (stopped, or its queue is gone): wait for it, so two rollouts
        // never run at once.
        match rollout.await {
            Ok(Err(e)) => error!("rollout: {e}"),
            Err(e) => error!("rollout thread: {e}"),
            Ok(Ok(())) => {}
        }
    }
    result
}

/// Follows WatchPolicy, keeping the newest version in `policies`; returns why it ended.
async fn watch_policies(
    mut client: Client,
    actor_id: u64,
    policies: watch::Sender<Option<Arc<PolicyUpdate>>>,
    progress: Arc<Progress>,
) -> anyhow::Error {
    let status = |s: tonic::Status| session_error("policy stream", actor_id, &s);
    let mut stream = match client.watch_policy(WatchPolicyRequest { actor_id }).await {
        Ok(response) => response.into_inner(),
        Err(s) => return status(s),
    };
    loop {
        match stream.message().await {
            Ok(Some(update)) => {
                let newer = policies
                    .borrow()
                    .as_ref()
                    .is_none_or(|p| update.version > p.version);
                if newer {
                    debug!(version = update.version, "policy received");
                    progress
                        .newest_version
                        .store(update.version, Ordering::Relaxed);
                    policies.send_replace(Some(Arc::new(update)));
                } else {
                    debug!(version = update.version, "older policy ignored");
                }
            }
            Ok(None) => return anyhow!("the learner ended the policy stream"),
            Err(s) => return status(s),
        }
    }
}

/// The rollout on its blocking thread.
struct RolloutThread {
    spec: ExperimentSpec,
    envs: usize,
    architecture: PolicyArchitecture,
    policies: watch::Receiver<Option<Arc<PolicyUpdate>>>,
    chunks: mpsc::Sender<TrajectoryChunk>,
    stop: watch::Receiver<bool>,
    progress: Arc<Progress>,
    handle: tokio::runtime::Handle,
}

impl RolloutThread {
    /// Steps until stopped or until the stream is gone; Err when the rollout cannot be built.
    fn run(mut self, first: &PolicyUpdate) -> Result<(), RolloutError> {
        let policy = PolicyNetwork::from_update(&self.architecture, first)?;
        let mut rollout = Rollout::new(&self.spec, self.envs, policy)?;
        info!(
            envs = self.envs,
            policy_version = rollout.policy_version(),
            "rollout started"
        );
        let mut out = Vec::with_capacity(self.envs);
        let mut non_finite = 0;
        loop {
            if *self.stop.borrow() {
                return Ok(());
            }
            if self.policies.has_changed().unwrap_or(false) {
                let update = self.policies.borrow_and_update().clone();
                if let Some(update) = update {
                    let adopted = PolicyNetwork::from_update(&self.architecture, &update)
                        .map_err(RolloutError::from)
                        .and_then(|p| rollout.set_policy(p));
                    if let Err(e) = adopted {
                        error!("policy version {} not used: {e}", update.version);
                    }
                }
            }
            rollout.step(&mut out);
            let p = &self.progress;
            p.env_steps.fetch_add(self.envs as u64, Ordering::Relaxed);
            p.acting_version
                .store(rollout.policy_version(), Ordering::Relaxed);
            if out.is_empty() {
                continue;
            }
            if rollout.non_finite_observations() > non_finite {
                non_finite = rollout.non_finite_observations();
                warn!(non_finite, "non-finite observation values recorded as 0");
            }
            for chunk in out.drain(..) {
                if !self.send(chunk) {
                    return Ok(());
                }
                self.progress.chunks.fetch_add(1, Ordering::Relaxed);
            }
            if !self.wait_until_taken() {
                return Ok(());
            }
        }
    }

    /// Back-pressure: waits until the stream has taken every queued chunk, so a learner that
    /// is behind holds the actor before it acts the next round (with the newest policy) rather
    /// than after, and a surplus actor idles instead of acting chunks that would queue and go
    /// stale. False when the stream is gone or the rollout is stopped meanwhile.
    fn wait_until_taken(&mut self) -> bool {
        let (chunks, stop) = (&self.chunks, &mut self.stop);
        let queue = chunks.max_capacity();
        if chunks.capacity() == queue {
            return true;
        }
        self.handle.block_on(async {
            tokio::select! {
                // Every slot free means the queue is empty; the permits are released at once.
                permits = chunks.reserve_many(queue) => permits.is_ok(),
                () = stopped(stop) => false,
            }
        })
    }

    /// Queues a chunk, blocking while the queue is full; false when the stream is gone or the
    /// rollout is stopped meanwhile.
    fn send(&mut self, chunk: TrajectoryChunk) -> bool {
        match self.chunks.try_send(chunk) {
            Ok(()) => true,
            Err(mpsc::error::TrySendError::Closed(_)) => false,
            Err(mpsc::error::TrySendError::Full(chunk)) => {
                let (chunks, stop) = (&self.chunks, &mut self.stop);
                self.handle.block_on(async {
                    tokio::select! {
                        sent = chunks.send(chunk) => sent.is_ok(),
                        () = stopped(stop) => false,
                    }
                })
            }
        }
    }
}

/// Logs progress every [`PROGRESS_INTERVAL`] while environments are stepping.
async fn report_progress(progress: Arc<Progress>) {
    let mut ticker = tokio::time::interval(PROGRESS_INTERVAL);
    ticker.tick().await;
    let mut last = (Instant::now(), 0u64);
    loop {
        ticker.tick().await;
        let steps = progress.env_steps.load(Ordering::Relaxed);
        let now = Instant::now();
        let rate = (steps - last.1) as f64 / (now - last.0).as_secs_f64();
        let had_steps = steps > last.1;
        last = (now, steps);
        if !had_steps {
            continue;
        }
        let acting = progress.acting_version.load(Ordering::Relaxed);
        let newest = progress.newest_version.load(Ordering::Relaxed);
        info!(
            env_steps_per_s = format!("{rate:.0}"),
            env_steps = steps,
            chunks_sent = progress.chunks.load(Ordering::Relaxed),
            policy_version = acting,
            policy_lag = newest.saturating_sub(acting),
            "progress"
        );
    }
}
