//! The honest replay: a pool of real chunks recorded once with the actor's own rollout, then
//! sent again and again by registrations of their own, each chunk restamped as the next chunk
//! of its registration.
//!
//! Why a recorded chunk may be replayed: the learner checks a chunk's contents on their own
//! (`learner/src/wire/validate.rs`: shapes, finite values, bounds, each reward as the
//! combination of its terms, one episode summary per ended step with its `end` the step's, a
//! length within the horizon and at least the chunk's steps up to it, returns within length ×
//! their range), so contents that passed once pass anywhere. What ties a chunk to its sender is
//! restamped: the actor id of the registration that sends it (whose secret the stream
//! carries), one random run id per environment index and registration, that run's next
//! sequence number (0 first, then one more each chunk, across the registration's streams) and
//! the newest policy version the registration's own WatchPolicy stream delivered, so that a
//! chunk is stale only when the learner itself falls behind. The behaviour log-probabilities
//! stay the recording policy's: the learner does all its work on them, but what it learns
//! from a replay is meaningless (a measurement, not a training run).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Context, anyhow, bail};
use gait_actor::rollout::RolloutSpec;
use gait_actor::{PolicyNetwork, Rollout};
use gait_proto::PROTOCOL_VERSION;
use gait_proto::v1::learner_client::LearnerClient;
use gait_proto::v1::{
    ExperimentSpec, PolicyUpdate, RegisterRequest, StreamSummary, TrajectoryChunk,
    WatchPolicyRequest,
};
use prost::Message;
use rand::RngExt;
use tonic::codec::CompressionEncoding;
use tonic::transport::Channel;

use crate::remote;

/// A client of the learner's service.
pub type Client = LearnerClient<Channel>;

/// The chunk pool and what the rollout that recorded it measured.
pub struct Recording {
    /// The recorded chunks, whole rounds of the environments in env order.
    pub chunks: Vec<TrajectoryChunk>,
    /// The spec of the recording registration (the replaying ones ask for as many envs).
    pub spec: ExperimentSpec,
    /// Mean encoded size (prost `encoded_len`) of the pool per env step, bytes.
    pub bytes_per_step: f64,
    /// Steps per chunk (T): every recorded chunk has the spec's full length.
    pub chunk_steps: u64,
    /// Env steps per second of the rollout on one core, policy inference included.
    pub env_steps_per_s: f64,
}

impl Recording {
    /// Mean encoded size of a chunk, bytes.
    pub fn bytes_per_chunk(&self) -> f64 {
        self.bytes_per_step * self.chunk_steps as f64
    }
}

/// What the chunks sent by every replaying registration add up to, as they are handed to
/// the transport.
#[derive(Debug, Default)]
pub struct Sent {
    /// Chunks.
    pub chunks: AtomicU64,
    /// Env steps.
    pub steps: AtomicU64,
    /// Encoded bytes (prost `encoded_len`).
    pub bytes: AtomicU64,
}

/// What every replaying registration shares.
pub struct Replay {
    /// The recorded chunks.
    pub recording: Recording,
    /// The learner's token.
    pub token: Option<String>,
    /// Set to end every stream after the chunk in hand.
    pub stop: AtomicBool,
    /// The sums of what was sent.
    pub sent: Sent,
}

/// The error of a call that ended with `status`: a limit of the learner's `[limits]` named as
/// such, a transport failure with the connection limit that may explain it.
pub fn refusal(call: &str, status: &tonic::Status) -> anyhow::Error {
    let message = status.message();
    if message.contains("limits.") {
        return anyhow!(
            "{call}: a limit of the learner stops the measurement: {message} ({:?}); use fewer \
             --streams or raise it in the learner's [limits]",
            status.code()
        );
    }
    let hint = match status.code() {
        tonic::Code::Unavailable | tonic::Code::Unknown => {
            "; a learner closes connections beyond limits.max_connections (64 by default), and \
             this generator opens one per stream and one more"
        }
        _ => "",
    };
    anyhow!("{call}: {message} ({:?}){hint}", status.code())
}

/// Registers as `name` asking for `envs` environments (0: the learner's default); the spec,
/// checked to speak this protocol.
pub async fn register(
    client: &mut Client,
    token: Option<&str>,
    name: &str,
    envs: u32,
) -> anyhow::Result<ExperimentSpec> {
    let request = RegisterRequest {
        actor_name: name.into(),
        requested_envs: envs,
        protocol_version: PROTOCOL_VERSION,
    };
    let spec = client
        .register(remote::authorized(request, token)?)
        .await
        .map_err(|s| refusal("Register", &s))?
        .into_inner();
    if spec.protocol_version != PROTOCOL_VERSION {
        bail!(
            "the learner speaks protocol {}, this client {PROTOCOL_VERSION}",
            spec.protocol_version
        );
    }
    Ok(spec)
}

/// The registration's WatchPolicy stream and its first policy (the learner's current one).
async fn watch(
    client: &mut Client,
    token: Option<&str>,
    spec: &ExperimentSpec,
) -> anyhow::Result<(PolicyUpdate, tonic::Streaming<PolicyUpdate>)> {
    let request = WatchPolicyRequest {
        actor_id: spec.actor_id,
    };
    let request = remote::as_actor(request, token, &spec.actor_secret)?;
    let mut stream = client
        .watch_policy(request)
        .await
        .map_err(|s| refusal("WatchPolicy", &s))?
        .into_inner();
    let first = stream
        .message()
        .await
        .map_err(|s| refusal("WatchPolicy", &s))?
        .context("WatchPolicy ended before the first policy: the run is over")?;
    Ok((first, stream))
}

/// Registers once, takes the current policy and records at least `wanted` chunks (whole
/// rounds of the spec's environments) with the actor's own rollout on one core: the only
/// simulation of the benchmark.
pub async fn record(
    client: &mut Client,
    token: Option<&str>,
    envs: u32,
    wanted: usize,
) -> anyhow::Result<Recording> {
    let spec = register(client, token, "gait-bench-ingest-record", envs).await?;
    let checked = RolloutSpec::from_spec(&spec)?;
    let (policy, _stream) = watch(client, token, &spec).await?;
    let network = PolicyNetwork::from_update(&checked.architecture, &policy)?;
    tokio::task::spawn_blocking(move || record_rollout(spec, network, wanted))
        .await
        .context("the recording thread")?
}

/// The rollout of [`record`], timed.
fn record_rollout(
    spec: ExperimentSpec,
    network: PolicyNetwork,
    wanted: usize,
) -> anyhow::Result<Recording> {
    if spec.envs == 0 {
        bail!("the learner granted no environments to the recording registration");
    }
    let envs = spec.envs as usize;
    let mut rollout = Rollout::new(&spec, envs, network).context("the recording rollout")?;
    let mut chunks = Vec::with_capacity(wanted + envs);
    let mut env_steps = 0u64;
    let start = Instant::now();
    while chunks.len() < wanted {
        rollout.step(&mut chunks);
        env_steps += envs as u64;
    }
    let seconds = start.elapsed().as_secs_f64();
    let steps: u64 = chunks.iter().map(|c| u64::from(c.steps)).sum();
    let bytes: usize = chunks.iter().map(Message::encoded_len).sum();
    Ok(Recording {
        bytes_per_step: bytes as f64 / steps as f64,
        chunk_steps: u64::from(spec.chunk_steps),
        env_steps_per_s: env_steps as f64 / seconds,
        chunks,
        spec,
    })
}

/// The pool's chunks in a loop, each restamped as the next chunk of one registration, until
/// the replay stops.
struct Restamped {
    replay: Arc<Replay>,
    actor_id: u64,
    /// Environments granted to the registration.
    granted: u32,
    /// Per environment index: its run id and the run's next sequence number.
    runs: Vec<(u64, u64)>,
    /// The next chunk of the pool.
    next: usize,
    /// The newest policy version the registration's WatchPolicy stream delivered.
    version: Arc<AtomicU64>,
}

impl Restamped {
    fn new(replay: Arc<Replay>, spec: &ExperimentSpec, version: Arc<AtomicU64>) -> Self {
        let granted = spec.envs.max(1);
        let mut rng = rand::rng();
        Self {
            replay,
            actor_id: spec.actor_id,
            granted,
            runs: (0..granted).map(|_| (rng.random(), 0)).collect(),
            next: 0,
            version,
        }
    }
}

impl Iterator for Restamped {
    type Item = TrajectoryChunk;

    fn next(&mut self) -> Option<TrajectoryChunk> {
        if self.replay.stop.load(Ordering::Relaxed) {
            return None;
        }
        let pool = &self.replay.recording.chunks;
        let mut chunk = pool[self.next % pool.len()].clone();
        self.next += 1;
        let env = chunk.env_index % self.granted;
        let (run_id, sequence) = &mut self.runs[env as usize];
        chunk.actor_id = self.actor_id;
        chunk.env_index = env;
        chunk.run_id = *run_id;
        chunk.sequence = *sequence;
        *sequence += 1;
        chunk.policy_version = self.version.load(Ordering::Relaxed);
        let sent = &self.replay.sent;
        sent.chunks.fetch_add(1, Ordering::Relaxed);
        sent.steps
            .fetch_add(u64::from(chunk.steps), Ordering::Relaxed);
        sent.bytes
            .fetch_add(chunk.encoded_len() as u64, Ordering::Relaxed);
        Some(chunk)
    }
}

/// Follows the policy stream, keeping the newest version in `version`; why it ended.
async fn follow(
    mut policies: tonic::Streaming<PolicyUpdate>,
    version: &AtomicU64,
) -> anyhow::Error {
    loop {
        match policies.message().await {
            Ok(Some(update)) => {
                version.fetch_max(update.version, Ordering::Relaxed);
            }
            Ok(None) => return anyhow!("the learner ended the policy stream: the run is over"),
            Err(status) => return refusal("WatchPolicy", &status),
        }
    }
}

/// Replaying registration `k` on `channel` (a connection of its own, as an actor has): it
/// registers, follows its WatchPolicy stream (accepting gzip, as `gait-actor` does) and
/// streams the pool in a loop until the replay stops; the learner's summary of the stream.
pub async fn stream(
    k: usize,
    channel: Channel,
    replay: Arc<Replay>,
) -> anyhow::Result<StreamSummary> {
    let mut client = remote::learner(channel).accept_compressed(CompressionEncoding::Gzip);
    let token = replay.token.clone();
    let envs = replay.recording.spec.envs;
    let name = format!("gait-bench-ingest-{k}");
    let spec = register(&mut client, token.as_deref(), &name, envs)
        .await
        .with_context(|| format!("stream {k}"))?;
    let (first, policies) = watch(&mut client, token.as_deref(), &spec)
        .await
        .with_context(|| format!("stream {k} (actor {})", spec.actor_id))?;
    let version = Arc::new(AtomicU64::new(first.version));
    let chunks = Restamped::new(replay, &spec, Arc::clone(&version));
    let request = remote::as_actor(
        tokio_stream::iter(chunks),
        token.as_deref(),
        &spec.actor_secret,
    )?;
    let answer = tokio::select! {
        answer = client.stream_trajectories(request) => answer
            .map(tonic::Response::into_inner)
            .map_err(|s| refusal("StreamTrajectories", &s)),
        error = follow(policies, &version) => Err(error),
    };
    answer.with_context(|| format!("stream {k} (actor {})", spec.actor_id))
}
