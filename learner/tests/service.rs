//! The learner service end to end over gRPC, with raw tonic clients: registration, the policy
//! stream, honest and malformed chunks (while an honest actor keeps streaming and the learner
//! keeps updating), health and reflection, evaluation, back-pressure, the end of a run, and a
//! kill −9 of the learner binary followed by a resume.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use gait_actor::{PolicyNetwork, Rollout};
use gait_learner::algo::{Activation, AlgorithmConfig, NetworkConfig, PpoConfig};
use gait_learner::checkpoint_store::CheckpointStore;
use gait_learner::limits::LimitsConfig;
use gait_learner::metrics::Metrics;
use gait_learner::service::{self, LearnerService, ServeOptions, ServiceConfig};
use gait_learner::session::{Session, StartOptions};
use gait_learner::training::StopReason;
use gait_learner::wire::{self, ChunkShape, ChunkSpec};
use gait_proto::chunk::ChunkLayout;
use gait_proto::credential::{ACTOR_SECRET_METADATA, asks_to_register_again};
use gait_proto::policy_file::read_policy;
use gait_proto::v1::learner_client::LearnerClient;
use gait_proto::v1::{
    EvaluateRequest, ExperimentSpec, PolicyUpdate, RegisterRequest, StatusRequest, StreamSummary,
    TrajectoryChunk, WatchPolicyRequest,
};
use gait_proto::{MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use sim_core::task::{Environment, ScenarioConfig, TaskEnv};
use tonic::codec::CompressionEncoding;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;
use tonic::{Code, Request, Status};

const TOKEN: &str = "test-token";

/// A fresh empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-learner-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A tiny pendulum PPO experiment (2 × 16 network, 256-step batches) on a free port.
fn tiny_config(dir: &Path, extra_experiment: &str) -> PathBuf {
    small_config(dir, "pendulum", extra_experiment, "")
}

/// A small PPO config of `scenario` (4 envs per actor, chunks of 32 steps, a 2 × 16 network)
/// with extra `[experiment]` and `[network]` lines.
fn small_config(
    dir: &Path,
    scenario: &str,
    extra_experiment: &str,
    extra_network: &str,
) -> PathBuf {
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        format!(
            "[experiment]\nscenario = \"{scenario}\"\nalgorithm = \"ppo\"\nenvs_per_actor = 4\n\
             chunk_steps = 32\nlisten = \"127.0.0.1:0\"\ndevice = \"cpu\"\ntoken = \"{TOKEN}\"\n\
             progress_interval_s = 0.25\ncheckpoint_every_seconds = 0.0\n{extra_experiment}\n\
             [network]\nhidden = [16, 16]\n{extra_network}\n[ppo]\nbatch_steps = 256\n\
             minibatch_size = 64\nepochs = 2\nmax_policy_lag = 8\n"
        ),
    )
    .unwrap();
    path
}

fn options(config: &Path, dir: &Path) -> StartOptions {
    StartOptions {
        run_dir: Some(dir.join("run")),
        print_progress: false,
        ..StartOptions::new(config)
    }
}

/// Adds `authorization: Bearer <token>` when it has a token, and `x-gait-actor-secret` when
/// it has an actor's secret.
#[derive(Clone)]
struct Bearer {
    token: Option<String>,
    secret: Option<String>,
}

impl tonic::service::Interceptor for Bearer {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(token) = &self.token {
            request
                .metadata_mut()
                .insert("authorization", format!("Bearer {token}").parse().unwrap());
        }
        if let Some(secret) = &self.secret {
            request
                .metadata_mut()
                .insert(ACTOR_SECRET_METADATA, secret.parse().unwrap());
        }
        Ok(request)
    }
}

type Client = LearnerClient<InterceptedService<Channel, Bearer>>;

async fn channel(address: std::net::SocketAddr) -> Channel {
    Channel::from_shared(format!("http://{address}"))
        .unwrap()
        .connect()
        .await
        .unwrap()
}

async fn client(address: std::net::SocketAddr, token: Option<&str>) -> Client {
    client_with_secret(address, token, None).await
}

/// A client of the actor registered as `spec`: it presents the spec's secret.
async fn actor_client(
    address: std::net::SocketAddr,
    token: Option<&str>,
    spec: &ExperimentSpec,
) -> Client {
    client_with_secret(address, token, Some(&spec.actor_secret)).await
}

async fn client_with_secret(
    address: std::net::SocketAddr,
    token: Option<&str>,
    secret: Option<&str>,
) -> Client {
    let bearer = Bearer {
        token: token.map(String::from),
        secret: secret.map(String::from),
    };
    LearnerClient::with_interceptor(channel(address).await, bearer)
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(usize::MAX)
        .send_compressed(CompressionEncoding::Gzip)
        .accept_compressed(CompressionEncoding::Gzip)
}

async fn register(client: &mut Client, name: &str) -> ExperimentSpec {
    client
        .register(RegisterRequest {
            actor_name: name.into(),
            requested_envs: 0,
            protocol_version: PROTOCOL_VERSION,
        })
        .await
        .unwrap()
        .into_inner()
}

/// The first policy the learner broadcasts to `actor_id`.
async fn first_policy(client: &mut Client, actor_id: u64) -> PolicyUpdate {
    let mut watch = client
        .watch_policy(WatchPolicyRequest { actor_id })
        .await
        .unwrap()
        .into_inner();
    watch.message().await.unwrap().unwrap()
}

/// The actor's own rollout of a spec (`gait_actor::Rollout`, what every `gait-actor` runs),
/// acting with `policy`.
fn actor_rollout(spec: &ExperimentSpec, policy: &PolicyUpdate) -> Rollout {
    let network = PolicyNetwork::from_update(spec.policy.as_ref().unwrap(), policy).unwrap();
    Rollout::new(spec, spec.envs as usize, network).unwrap()
}

/// One chunk per environment of `rollout`.
fn chunks(rollout: &mut Rollout) -> Vec<TrajectoryChunk> {
    let mut chunks = Vec::with_capacity(rollout.envs());
    while chunks.len() < rollout.envs() {
        rollout.step(&mut chunks);
    }
    chunks
}

/// What an honest actor saw.
struct HonestReport {
    summary: Result<StreamSummary, Status>,
    versions_seen: u64,
    watch_ended_ok: bool,
}

/// Registers, follows the policy and streams honest chunks until `stop` or the learner ends
/// the stream.
async fn honest_actor(address: std::net::SocketAddr, stop: Arc<AtomicBool>) -> HonestReport {
    let spec = register(&mut client(address, Some(TOKEN)).await, "honest").await;
    let mut client = actor_client(address, Some(TOKEN), &spec).await;
    let latest = Arc::new(std::sync::Mutex::new(None::<PolicyUpdate>));
    let seen = Arc::new(AtomicU64::new(0));
    let mut watch = client
        .watch_policy(WatchPolicyRequest {
            actor_id: spec.actor_id,
        })
        .await
        .unwrap()
        .into_inner();
    let first = watch.message().await.unwrap().unwrap();
    seen.fetch_add(1, Ordering::Relaxed);
    let (v, s) = (Arc::clone(&latest), Arc::clone(&seen));
    let watcher = tokio::spawn(async move {
        loop {
            match watch.message().await {
                Ok(Some(update)) => {
                    *v.lock().unwrap() = Some(update);
                    s.fetch_add(1, Ordering::Relaxed);
                }
                Ok(None) => return true,
                Err(_) => return false,
            }
        }
    });
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let mut uploader = client.clone();
    let call = tokio::spawn(async move {
        uploader
            .stream_trajectories(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .map(|r| r.into_inner())
    });
    let mut rollout = actor_rollout(&spec, &first);
    'outer: while !stop.load(Ordering::Relaxed) {
        if let Some(update) = latest.lock().unwrap().take() {
            let network = PolicyNetwork::from_update(spec.policy.as_ref().unwrap(), &update);
            rollout.set_policy(network.unwrap()).unwrap();
        }
        for chunk in chunks(&mut rollout) {
            if tx.send(chunk).await.is_err() {
                break 'outer;
            }
        }
        tokio::task::yield_now().await;
    }
    drop(tx);
    let summary = call.await.unwrap();
    let watch_ended_ok = if stop.load(Ordering::Relaxed) {
        watcher.abort();
        false
    } else {
        tokio::time::timeout(Duration::from_secs(20), watcher)
            .await
            .map(|r| r.unwrap_or(false))
            .unwrap_or(false)
    };
    HonestReport {
        summary,
        versions_seen: seen.load(Ordering::Relaxed),
        watch_ended_ok,
    }
}

async fn status(client: &mut Client) -> gait_proto::v1::Status {
    client
        .get_status(StatusRequest {})
        .await
        .unwrap()
        .into_inner()
}

/// Polls the status until `done` holds (panics after `timeout`).
async fn wait_for(
    client: &mut Client,
    timeout: Duration,
    what: &str,
    done: impl Fn(&gait_proto::v1::Status) -> bool,
) -> gait_proto::v1::Status {
    let start = Instant::now();
    loop {
        let s = status(client).await;
        if done(&s) {
            return s;
        }
        assert!(
            start.elapsed() < timeout,
            "timed out waiting for {what}: {s:?}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Sends one chunk on a new stream and returns the status it ended with.
async fn send_one(client: &mut Client, chunk: TrajectoryChunk) -> Status {
    match client
        .stream_trajectories(tokio_stream::iter(vec![chunk]))
        .await
    {
        Ok(summary) => panic!("accepted: {:?}", summary.into_inner()),
        Err(status) => status,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn register_returns_a_spec_that_builds_and_the_policy_starts_at_version_zero() {
    let dir = scratch("register");
    let config = tiny_config(&dir, "");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let mut client = client(session.address(), Some(TOKEN)).await;
    let spec = register(&mut client, "first").await;
    assert_eq!(spec.protocol_version, PROTOCOL_VERSION);
    assert_eq!(spec.run_name, "run");
    assert_eq!((spec.envs, spec.chunk_steps), (4, 32));
    assert_eq!(spec.algorithm, gait_proto::v1::Algorithm::Ppo as i32);
    assert!(matches!(
        spec.exploration.and_then(|e| e.noise),
        Some(gait_proto::v1::exploration::Noise::Gaussian(_))
    ));
    let architecture = spec.policy.clone().unwrap();
    assert_eq!(
        (
            architecture.observation_size,
            architecture.action_size,
            architecture.hidden.clone()
        ),
        (3, 1, vec![16, 16])
    );
    let scenario = ScenarioConfig::parse(&spec.scenario_toml, "spec").unwrap();
    let env = TaskEnv::new(&scenario).unwrap();
    assert_eq!(env.observation_size(), 3);
    let second = register(&mut client, "second").await;
    assert_ne!(
        second.actor_id, spec.actor_id,
        "every registration gets its own id"
    );
    let asked = client
        .register(RegisterRequest {
            actor_name: "big".into(),
            requested_envs: 7,
            protocol_version: PROTOCOL_VERSION,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(asked.envs, 7);

    assert_eq!(spec.actor_secret.len(), 64, "256 bits in hex");
    assert_ne!(spec.actor_secret, second.actor_secret);
    let mut client = actor_client(session.address(), Some(TOKEN), &spec).await;
    let mut watch = client
        .watch_policy(WatchPolicyRequest {
            actor_id: spec.actor_id,
        })
        .await
        .unwrap()
        .into_inner();
    let first = watch.message().await.unwrap().unwrap();
    assert_eq!(first.version, 0);
    gait_actor::policy::PolicyNetwork::from_update(&architecture, &first).unwrap();

    // A protocol version other than ours is refused, naming both.
    let refused = client
        .register(RegisterRequest {
            actor_name: "old".into(),
            requested_envs: 0,
            protocol_version: PROTOCOL_VERSION + 1,
        })
        .await
        .unwrap_err();
    assert_eq!(refused.code(), Code::FailedPrecondition);
    assert!(refused.message().contains(&PROTOCOL_VERSION.to_string()));
    assert!(
        refused
            .message()
            .contains(&(PROTOCOL_VERSION + 1).to_string())
    );
    // Watching for an id this learner never handed out is refused.
    let unknown = client
        .watch_policy(WatchPolicyRequest { actor_id: 12345 })
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), Code::FailedPrecondition);

    session.stopper().store(true, Ordering::Relaxed);
    let outcome = session.wait().await.unwrap();
    assert_eq!(outcome.reason, StopReason::Requested);
    assert!(outcome.checkpoint.is_dir());
    std::fs::remove_dir_all(dir).unwrap();
}

/// The excitations of the first policy a learner of `walk_muscle` broadcasts, from the
/// scenario's reset observation, with `network.start_at_rest` as given.
async fn untrained_excitations(start_at_rest: bool) -> Vec<f64> {
    let dir = scratch(&format!("rest-{start_at_rest}"));
    let network = format!("start_at_rest = {start_at_rest}\n");
    let config = small_config(&dir, "walk_muscle", "", &network);
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let mut client = client(session.address(), Some(TOKEN)).await;
    let spec = register(&mut client, "rest").await;
    let mut client = actor_client(session.address(), Some(TOKEN), &spec).await;
    let policy = first_policy(&mut client, spec.actor_id).await;
    let mut network = PolicyNetwork::from_update(spec.policy.as_ref().unwrap(), &policy).unwrap();
    let mut env =
        TaskEnv::new(&ScenarioConfig::parse(&spec.scenario_toml, "spec").unwrap()).unwrap();
    let mut observation = vec![0.0; env.observation_size()];
    env.reset(1, &mut observation);
    let observation: Vec<f32> = observation.iter().map(|&o| o as f32).collect();
    let mut normalized = vec![0.0f32; network.action_size()];
    network.forward(&observation, 1, &mut normalized);
    let mut excitations = vec![0.0; normalized.len()];
    env.action_space()
        .from_normalized(&normalized, &mut excitations);
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
    excitations
}

/// An untrained muscle policy excites every muscle at the episode's initial activation (0.05),
/// where a mid-range output (`start_at_rest = false`) co-contracts them all at 0.5.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_untrained_muscle_policy_starts_at_rest() {
    for (start_at_rest, rest) in [(true, 0.05), (false, 0.5)] {
        let excitations = untrained_excitations(start_at_rest).await;
        assert_eq!(excitations.len(), 14, "one excitation per muscle");
        assert!(
            excitations.iter().all(|u| (u - rest).abs() < 0.02),
            "start_at_rest = {start_at_rest}: {excitations:?}, expected about {rest}"
        );
    }
}

/// A learner of the tiny config (with a metrics endpoint) that has made its first update,
/// fed by an honest actor until `stop` is set.
struct LiveLearner {
    dir: PathBuf,
    session: Session,
    address: std::net::SocketAddr,
    stop: Arc<AtomicBool>,
    honest: tokio::task::JoinHandle<HonestReport>,
    client: Client,
    before: gait_proto::v1::Status,
}

async fn live_learner_with_an_honest_actor(name: &str) -> LiveLearner {
    let dir = scratch(name);
    let config = tiny_config(&dir, "metrics_listen = \"127.0.0.1:0\"\n");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let address = session.address();
    let stop = Arc::new(AtomicBool::new(false));
    let honest = tokio::spawn(honest_actor(address, Arc::clone(&stop)));
    let mut client = client(address, Some(TOKEN)).await;
    let before = wait_for(
        &mut client,
        Duration::from_secs(60),
        "a first update",
        |s| s.updates >= 1,
    )
    .await;
    LiveLearner {
        dir,
        session,
        address,
        stop,
        honest,
        client,
        before,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(
    clippy::too_many_lines,
    reason = "a table of malformed chunks, one case per row, against one live learner"
)]
async fn malformed_chunks_are_rejected_while_an_honest_actor_keeps_training() {
    let LiveLearner {
        dir,
        session,
        address,
        stop,
        honest,
        mut client,
        before,
    } = live_learner_with_an_honest_actor("malformed").await;

    // A second actor whose chunks go wrong in one way each.
    let spec = register(&mut client, "raw").await;
    let mut raw = actor_client(address, Some(TOKEN), &spec).await;
    let policy = first_policy(&mut raw, spec.actor_id).await;
    let mut rollout = actor_rollout(&spec, &policy);
    let mut template = chunks(&mut rollout).remove(0);
    // The corruptions below are of a chunk of policy version 0.
    template.policy_version = 0;
    let oversized_len = MAX_MESSAGE_BYTES / 4 + 1024;
    type Corrupt = Box<dyn Fn(&mut TrajectoryChunk)>;
    let cases: Vec<(&str, Corrupt, Code, &str)> = vec![
        (
            "NaN observation",
            Box::new(|c| c.observations[4] = f32::NAN),
            Code::InvalidArgument,
            "observations[4]: expected a finite number, got NaN",
        ),
        (
            "wrong dimensions",
            Box::new(|c| {
                c.actions.pop();
            }),
            Code::InvalidArgument,
            "actions: expected 32 values",
        ),
        (
            "unknown actor",
            Box::new(|c| c.actor_id = 987_654_321),
            Code::FailedPrecondition,
            "actor_id",
        ),
        (
            "unknown run",
            Box::new(|c| c.sequence = 5),
            Code::FailedPrecondition,
            "unknown to this learner",
        ),
        (
            "future policy version",
            Box::new(|c| c.policy_version = 1_000_000),
            Code::FailedPrecondition,
            "policy_version: expected at most the learner's current version",
        ),
        (
            "too many steps",
            Box::new(|c| c.steps = 33),
            Code::InvalidArgument,
            "steps: expected 1..=32, got 33",
        ),
    ];
    let count = cases.len();
    for (name, corrupt, code, needle) in cases {
        let mut chunk = template.clone();
        corrupt(&mut chunk);
        let status = send_one(&mut raw, chunk).await;
        assert_eq!(status.code(), code, "{name}: {status:?}");
        assert!(
            status.message().contains(needle),
            "{name}: {}",
            status.message()
        );
    }
    // Larger than MAX_MESSAGE_BYTES: refused by tonic's limit before it is decoded.
    let mut huge = template.clone();
    huge.observations = vec![0.5; oversized_len];
    let status = send_one(&mut raw, huge).await;
    assert!(
        matches!(status.code(), Code::OutOfRange | Code::ResourceExhausted),
        "oversized: {status:?}"
    );
    // Wrong or missing token.
    for token in [Some("wrong"), None] {
        let mut stranger = self::client(address, token).await;
        let status = send_one(&mut stranger, template.clone()).await;
        assert_eq!(
            status.code(),
            Code::Unauthenticated,
            "{token:?}: {status:?}"
        );
        assert!(status.message().contains("token") || status.message().contains("authorization"));
        let status = stranger.get_status(StatusRequest {}).await.unwrap_err();
        assert_eq!(status.code(), Code::Unauthenticated);
    }
    // The template itself is fine (its run is new: none of the chunks above was accepted).
    let accepted = raw
        .stream_trajectories(tokio_stream::iter(vec![template.clone()]))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(accepted.accepted_chunks, 1);

    // The honest actor went on streaming and the learner on updating.
    let after = wait_for(&mut client, Duration::from_secs(60), "more updates", |s| {
        s.updates >= before.updates + 2 && s.env_steps > before.env_steps + 512 && s.episodes > 0
    })
    .await;
    assert_eq!(after.rejected_chunks, count as u64 + 1);
    assert!(after.episodes > 0 && after.mean_return.is_finite());
    assert_eq!(after.reward_terms, ["angle", "speed", "torque"]);
    stop.store(true, Ordering::Relaxed);
    let report = honest.await.unwrap();
    let summary = report.summary.unwrap();
    assert!(summary.accepted_chunks > 16, "{summary:?}");
    assert!(
        report.versions_seen >= 2,
        "the policy stream sent new versions"
    );

    // Prometheus counts the rejections by reason.
    let metrics = http_get(session.metrics_address().unwrap(), "/metrics").await;
    for line in [
        "gait_rejected_chunks_total{reason=\"non_finite\"} 1",
        "gait_rejected_chunks_total{reason=\"shape\"} 1",
        "gait_rejected_chunks_total{reason=\"unknown_actor\"} 1",
        "gait_rejected_chunks_total{reason=\"unknown_run\"} 1",
        "gait_rejected_chunks_total{reason=\"future_version\"} 1",
        "gait_rejected_chunks_total{reason=\"steps\"} 1",
        "gait_rejected_chunks_total{reason=\"decode\"} 1",
        "gait_unauthenticated_calls_total 4",
        // Rejections end their streams cleanly; none of them broke.
        "gait_broken_streams_total 0",
    ] {
        assert!(metrics.contains(line), "{line} in\n{metrics}");
    }
    for name in [
        "gait_env_steps_total",
        "gait_updates_total",
        "gait_policy_version",
        "gait_episodes_total",
        "gait_mean_return",
        "gait_steps_per_second",
        "gait_queue_depth",
        "gait_stale_chunks_total",
    ] {
        assert!(
            metrics.contains(&format!("\n{name} ")),
            "{name} in\n{metrics}"
        );
    }
    assert!(
        http_get(session.metrics_address().unwrap(), "/other")
            .await
            .starts_with("HTTP/1.1 404")
    );

    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    let csv = std::fs::read_to_string(dir.join("run/metrics.csv")).unwrap();
    assert!(csv.starts_with("time_s,env_steps,"), "{csv}");
    assert!(csv.lines().count() >= 2);
    let jsonl = std::fs::read_to_string(dir.join("run/metrics.jsonl")).unwrap();
    let last: serde_json::Value = serde_json::from_str(jsonl.lines().last().unwrap()).unwrap();
    assert!(last["env_steps"].as_u64().unwrap() > 0);
    assert!(last["losses"]["policy_loss"].is_number(), "{last}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(
    clippy::too_many_lines,
    reason = "a table of absurd chunks, one case per row, against one live learner"
)]
async fn finite_but_absurd_chunks_are_refused_by_reason_and_the_policy_stays_finite() {
    let LiveLearner {
        dir,
        session,
        address,
        stop,
        honest,
        mut client,
        before,
    } = live_learner_with_an_honest_actor("absurd").await;

    // A hostile actor with the token: the actor's own chunks, then altered.
    let spec = register(&mut client, "hostile").await;
    let mut client = actor_client(address, Some(TOKEN), &spec).await;
    let policy = first_policy(&mut client, spec.actor_id).await;
    let mut rollout = actor_rollout(&spec, &policy);
    // A chunk that ends an episode (pendulum episodes are 200 steps, chunks 32), as the first
    // of its run in a new stream.
    let mut template = loop {
        if let Some(chunk) = chunks(&mut rollout)
            .into_iter()
            .find(|c| !c.episodes.is_empty())
        {
            break chunk;
        }
    };
    template.sequence = 0;
    type Corrupt = Box<dyn Fn(&mut TrajectoryChunk)>;
    let cases: Vec<(&str, Corrupt, &str)> = vec![
        (
            "a reward of 3e38",
            Box::new(|c| c.rewards[0] = 3e38),
            "rewards[0]: expected the scenario's combination of reward_terms[0..3]",
        ),
        (
            "a reward term of 3e38",
            Box::new(|c| c.reward_terms[1] = 3e38),
            "reward_terms[1] (step 0, term 1): expected a value in [-6.4",
        ),
        (
            "an observation of 3e38",
            Box::new(|c| c.observations[4] = 3e38),
            "observations[4]: expected |value| ≤ 1e6",
        ),
        (
            "an action out of bounds",
            Box::new(|c| c.actions[3] = 1e3),
            "actions[3]: expected |value| ≤ 173.89",
        ),
        (
            "a log-prob of 1e30",
            Box::new(|c| c.log_probs[2] = 1e30),
            "log_probs[2]: expected a Gaussian log-density",
        ),
        (
            "a log-prob of -1e30",
            Box::new(|c| c.log_probs[2] = -1e30),
            "got -1e30",
        ),
        (
            "a reward inconsistent with its terms",
            Box::new(|c| c.rewards[5] += 0.5),
            "rewards[5]",
        ),
        (
            "a fake episode return",
            Box::new(|c| c.episodes[0].total_return = 5e299),
            "episodes[0].total_return: expected length 200 × the reward's range",
        ),
        (
            "an end of 60 bytes",
            Box::new(|c| c.episodes[0].end = "x".repeat(60)),
            "episodes[0].end: expected \"truncated\"",
        ),
    ];
    let count = cases.len() + 1;
    // A megabyte `end` is over the message bound the spec implies: refused before decoding.
    let mut giant = template.clone();
    giant.episodes[0].end = "x".repeat(1 << 20);
    let status = send_one(&mut client, giant).await;
    assert!(
        matches!(status.code(), Code::OutOfRange | Code::ResourceExhausted),
        "a megabyte end: {status:?}"
    );
    for (name, corrupt, needle) in cases {
        let mut chunk = template.clone();
        corrupt(&mut chunk);
        let status = send_one(&mut client, chunk).await;
        assert_eq!(status.code(), Code::InvalidArgument, "{name}: {status:?}");
        assert!(
            status.message().contains(needle),
            "{name}: {needle:?} in {}",
            status.message()
        );
        assert!(status.message().len() < 400, "{name}: {}", status.message());
    }
    // The template itself is the actor's, and accepted.
    let accepted = client
        .stream_trajectories(tokio_stream::iter(vec![template]))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(accepted.accepted_chunks, 1);

    // Training went on, every policy finite.
    let after = wait_for(&mut client, Duration::from_secs(60), "more updates", |s| {
        s.updates >= before.updates + 2
    })
    .await;
    assert_eq!(after.rejected_chunks, count as u64);
    assert_eq!(
        (after.skipped_gradient_steps, after.withheld_policies),
        (0, 0)
    );
    assert!(after.mean_return.is_finite() && after.mean_return > -200.0 * 16.3);
    let latest = first_policy(&mut client, spec.actor_id).await;
    assert!(latest.version >= after.policy_version);
    let normalizer = latest.normalizer.unwrap();
    assert!(
        latest
            .weights
            .iter()
            .flat_map(|t| &t.data)
            .chain(&normalizer.mean)
            .chain(&normalizer.std)
            .all(|v| v.is_finite())
    );
    stop.store(true, Ordering::Relaxed);
    honest.await.unwrap().summary.unwrap();

    let metrics = http_get(session.metrics_address().unwrap(), "/metrics").await;
    for line in [
        "gait_rejected_chunks_total{reason=\"reward_mismatch\"} 2",
        "gait_rejected_chunks_total{reason=\"reward_term_bound\"} 1",
        "gait_rejected_chunks_total{reason=\"observation_bound\"} 1",
        "gait_rejected_chunks_total{reason=\"action_bound\"} 1",
        "gait_rejected_chunks_total{reason=\"log_prob_bound\"} 2",
        "gait_rejected_chunks_total{reason=\"episode_return\"} 1",
        "gait_rejected_chunks_total{reason=\"episode_end\"} 1",
        "gait_rejected_chunks_total{reason=\"decode\"} 1",
        "gait_skipped_gradient_steps_total 0",
        "gait_withheld_policies_total 0",
    ] {
        assert!(metrics.contains(line), "{line} in\n{metrics}");
    }
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

/// A TCP relay to `target` for one connection; aborting the task cuts both sockets, as a
/// dead host or a torn-down network would (no HTTP/2 goodbye, no end of stream).
async fn relay(
    target: std::net::SocketAddr,
) -> (std::net::SocketAddr, tokio::task::JoinHandle<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let address = listener.local_addr().unwrap();
    let task = tokio::spawn(async move {
        let (mut inbound, _) = listener.accept().await.unwrap();
        let mut outbound = tokio::net::TcpStream::connect(target).await.unwrap();
        let _ = tokio::io::copy_bidirectional(&mut inbound, &mut outbound).await;
    });
    (address, task)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_upload_cut_mid_stream_counts_as_broken_and_keeps_its_accepted_chunks() {
    let dir = scratch("broken");
    let config = tiny_config(&dir, "");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let mut client = client(session.address(), Some(TOKEN)).await;
    let spec = register(&mut client, "cut").await;
    let policy = first_policy(
        &mut actor_client(session.address(), Some(TOKEN), &spec).await,
        spec.actor_id,
    )
    .await;
    let chunks = chunks(&mut actor_rollout(&spec, &policy));
    let steps: u64 = chunks.iter().map(|c| u64::from(c.steps)).sum();
    let (tx, rx) = tokio::sync::mpsc::channel(chunks.len());
    for chunk in chunks {
        tx.send(chunk).await.unwrap();
    }
    // The upload goes through the relay and stays open (its sender lives) until the relay is
    // cut.
    let (address, cut) = relay(session.address()).await;
    let mut uploader = actor_client(address, Some(TOKEN), &spec).await;
    let call = tokio::spawn(async move {
        uploader
            .stream_trajectories(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
    });
    wait_for(
        &mut client,
        Duration::from_secs(20),
        "the chunks accepted",
        |s| s.env_steps >= steps && s.actors == 1,
    )
    .await;
    cut.abort();
    let after = wait_for(
        &mut client,
        Duration::from_secs(20),
        "the broken stream",
        |s| s.broken_streams == 1 && s.actors == 0,
    )
    .await;
    assert_eq!(after.env_steps, steps, "the accepted chunks stay");
    assert_eq!(after.rejected_chunks, 0);
    assert_eq!(after.registrations, 1);
    assert!(call.await.unwrap().is_err(), "the actor's call fails too");
    drop(tx);
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

/// A plain HTTP/1.1 GET; the whole response.
async fn http_get(address: std::net::SocketAddr, path: &str) -> String {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut socket = tokio::net::TcpStream::connect(address).await.unwrap();
    socket
        .write_all(format!("GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").as_bytes())
        .await
        .unwrap();
    let mut response = String::new();
    socket.read_to_string(&mut response).await.unwrap();
    response
}

/// The JSON body of an HTTP response.
fn json_body(response: &str) -> serde_json::Value {
    let (_, body) = response.split_once("\r\n\r\n").expect("a head and a body");
    serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {body}"))
}

/// `/actors.json` and `GetStatus` show the one honest actor, streaming, its steps counted as
/// they arrive (before the training loop's count of the same chunks).
async fn the_honest_actors_pace_is_counted(metrics: std::net::SocketAddr, client: &mut Client) {
    let trained = status(client).await;
    let actors = json_body(&http_get(metrics, "/actors.json").await);
    let [actor] = actors.as_array().unwrap().as_slice() else {
        panic!("one actor expected: {actors}");
    };
    assert_eq!(actor["name"], "honest", "{actor}");
    assert_eq!(
        (actor["envs"].as_u64(), actor["uploads"].as_u64()),
        (Some(4), Some(1))
    );
    assert!(
        actor["env_steps"].as_u64().unwrap() >= trained.env_steps,
        "{actor} {trained:?}"
    );
    assert!(actor["env_steps_per_s"].as_f64().unwrap() > 0.0, "{actor}");
    assert!(
        actor["since_last_chunk_s"].as_f64().unwrap() < 10.0,
        "{actor}"
    );
    let reported = status(client).await.actor_activity;
    assert_eq!(reported.len(), 1, "{reported:?}");
    assert_eq!(
        reported[0].actor_id.to_string(),
        actor["actor_id"].as_str().unwrap()
    );
    assert!(reported[0].env_steps >= actor["env_steps"].as_u64().unwrap());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_shows_the_progress_as_the_learner_trains() {
    let LiveLearner {
        session,
        stop,
        honest,
        mut client,
        ..
    } = live_learner_with_an_honest_actor("dashboard").await;
    let metrics = session.metrics_address().unwrap();
    let page = http_get(metrics, "/").await;
    assert!(
        page.starts_with("HTTP/1.1 200 OK") && page.contains("Content-Type: text/html"),
        "{page}"
    );
    // Self-contained: no address but the SVG namespace's.
    let fetched = page.replace("http://www.w3.org/2000/svg", "");
    assert!(page.contains("fetch(\"progress.json\"") && !fetched.contains("http"));
    // The stick-figure player, and no judged episode for a pendulum.
    assert!(page.contains("function mountStickPlayer") && page.contains("id=\"latest-episode\""));
    assert!(json_body(&http_get(metrics, "/episode.json").await).is_null());
    assert_eq!(
        status(&mut client).await.dashboard_port,
        u32::from(metrics.port())
    );
    let last_steps = |rows: &serde_json::Value| {
        rows.as_array()
            .and_then(|r| r.last())
            .and_then(|r| r["env_steps"].as_u64())
    };
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    let first = loop {
        let rows = json_body(&http_get(metrics, "/progress.json").await);
        if let Some(steps) = last_steps(&rows) {
            let row = &rows.as_array().unwrap()[0];
            assert!(
                row["mean_return"].is_number() && row["mean_terms"].is_object(),
                "{row}"
            );
            break steps;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "no progress report in 60 s"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    loop {
        let rows = json_body(&http_get(metrics, "/progress.json").await);
        if last_steps(&rows).is_some_and(|steps| steps > first) {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the progress did not advance"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    the_honest_actors_pace_is_counted(metrics, &mut client).await;
    assert!(page.contains("fetch(\"actors.json\""));
    stop.store(true, Ordering::Relaxed);
    honest.await.unwrap();
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_serves_and_reflection_lists_the_learner_without_a_token() {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;

    let dir = scratch("health");
    let config = tiny_config(&dir, "");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let channel = channel(session.address()).await;
    let health = HealthClient::new(channel.clone())
        .check(HealthCheckRequest {
            service: "gait.v1.Learner".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(health.status(), ServingStatus::Serving);

    let mut reflection = ServerReflectionClient::new(channel);
    let request = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut responses = reflection
        .server_reflection_info(tokio_stream::iter(vec![request]))
        .await
        .unwrap()
        .into_inner();
    let response = responses.message().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = response.message_response else {
        panic!("{response:?}");
    };
    let names: Vec<&str> = list.service.iter().map(|s| s.name.as_str()).collect();
    assert!(names.contains(&"gait.v1.Learner"), "{names:?}");
    assert!(names.contains(&"grpc.health.v1.Health"), "{names:?}");

    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn evaluate_runs_deterministic_episodes_of_the_current_policy() {
    let dir = scratch("evaluate");
    let config = tiny_config(&dir, "");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let mut client = client(session.address(), Some(TOKEN)).await;
    let request = EvaluateRequest {
        episodes: 2,
        duration_s: 5.0,
        seed: 3,
        trajectory: true,
        initial_phase: 0.0,
        by_criterion: false,
    };
    let response = client.evaluate(request).await.unwrap().into_inner();
    assert_eq!(response.policy_version, 0);
    assert_eq!(response.reward_terms, ["angle", "speed", "torque"]);
    assert_eq!(response.episodes.len(), 2);
    for e in &response.episodes {
        assert_eq!(
            (e.length, e.end.as_str(), e.fell),
            (100, "truncated", false)
        );
        assert!((e.duration_s - 5.0).abs() < 1e-9);
        assert!(e.total_return < 0.0 && e.total_return.is_finite());
        let sum: f64 = e.term_returns.iter().sum();
        assert!(sum.is_finite());
    }
    assert_ne!(
        response.episodes[0].total_return, response.episodes[1].total_return,
        "episodes start from their own seeds"
    );
    let again = client.evaluate(request).await.unwrap().into_inner();
    assert_eq!(again.episodes, response.episodes, "deterministic");
    let trajectory = response.trajectory.unwrap();
    assert_eq!(
        trajectory.columns,
        [
            "time",
            "theta",
            "theta_dot",
            "reward_angle",
            "reward_speed",
            "reward_torque"
        ]
    );
    assert_eq!(trajectory.motion_columns, 3);
    assert_eq!(trajectory.values.len(), 101 * 6);
    // The pendulum's terms are signed costs of weight 1: each step's sum to the return.
    let recorded: f64 = trajectory
        .values
        .chunks(6)
        .map(|row| row[3..].iter().sum::<f64>())
        .sum();
    assert!(
        (recorded - response.episodes[0].total_return).abs() < 1e-6 * recorded.abs().max(1.0),
        "recorded terms {recorded}, return {}",
        response.episodes[0].total_return
    );
    let refused = client
        .evaluate(EvaluateRequest {
            episodes: 100_000,
            ..request
        })
        .await
        .unwrap_err();
    assert_eq!(refused.code(), Code::InvalidArgument);
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn evaluate_by_criterion_runs_the_criterions_episodes_and_returns_the_scenario() {
    let dir = scratch("evaluate-criterion");
    let config = tiny_config(&dir, "");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let mut client = client(session.address(), Some(TOKEN)).await;
    let request = EvaluateRequest {
        episodes: 0,
        duration_s: 0.0,
        seed: 3,
        trajectory: false,
        initial_phase: 0.0,
        by_criterion: true,
    };
    let judged = client.evaluate(request).await.unwrap().into_inner();
    let scenario = ScenarioConfig::parse(&judged.scenario_toml, "the response").unwrap();
    assert_eq!(scenario.name, "pendulum");
    assert_eq!(judged.episodes.len(), scenario.criterion.episodes as usize);
    // The pendulum keeps its own horizon (Gymnasium's 200 steps).
    let horizon = sim_core::task::pendulum::Pendulum::new().horizon_steps() as u32;
    assert!(judged.episodes.iter().all(|e| e.length == horizon));
    // Without it, 0 episodes are one.
    let plain = EvaluateRequest {
        by_criterion: false,
        ..request
    };
    let one = client.evaluate(plain).await.unwrap().into_inner();
    assert_eq!(one.episodes.len(), 1);
    assert_eq!(
        one.episodes[0], judged.episodes[0],
        "the same first episode"
    );
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

/// A zero network for `scenario`: every action is the middle of its range.
fn zero_policy(scenario: &ScenarioConfig, version: u64) -> gait_actor::policy::PolicyNetwork {
    constant_policy(scenario, version, 0.0)
}

/// A policy whose every normalised action is `action`, whatever it observes.
fn constant_policy(
    scenario: &ScenarioConfig,
    version: u64,
    action: f32,
) -> gait_actor::policy::PolicyNetwork {
    let env = TaskEnv::new(scenario).unwrap();
    let (obs, act) = (env.observation_size(), env.action_space().len());
    let architecture = gait_proto::v1::PolicyArchitecture {
        observation_size: obs as u32,
        action_size: act as u32,
        hidden: vec![4],
        activation: gait_proto::v1::Activation::Tanh as i32,
        tanh_output: false,
    };
    let tensor = |name: &str, shape: Vec<u32>| gait_proto::v1::Tensor {
        name: name.into(),
        data: vec![0.0; shape.iter().product::<u32>() as usize],
        shape,
    };
    let update = PolicyUpdate {
        version,
        weights: vec![
            tensor("layers.0.weight", vec![4, obs as u32]),
            tensor("layers.0.bias", vec![4]),
            tensor("layers.1.weight", vec![act as u32, 4]),
            gait_proto::v1::Tensor {
                name: "layers.1.bias".into(),
                data: vec![action; act],
                shape: vec![act as u32],
            },
        ],
        normalizer: None,
    };
    gait_actor::policy::PolicyNetwork::from_update(&architecture, &update).unwrap()
}

#[test]
fn the_kick_and_the_muscle_walk_are_recorded_whole() {
    use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
    let options = EvaluateOptions {
        episodes: 1,
        duration_s: 0.2,
        seed: 0,
        trajectory: true,
        initial_phase: 0.0,
    };
    for (name, columns) in [
        (
            "kick",
            &["ball_x_m", "ball_velocity_y_m_per_s", "reward_approach_m"][..],
        ),
        (
            "walk_muscle",
            &[
                "soleus_r_activation",
                "soleus_r_metabolic_total_w",
                "ankle_angle_r_muscle_moment_n_m",
                "metabolic_rate_w",
                "ankle_angle_r_reference",
            ][..],
        ),
    ] {
        let scenario = sim_core::task::load_scenario(name).unwrap();
        let response =
            evaluate_policy(&scenario, &mut zero_policy(&scenario, 1), &options).unwrap();
        let trajectory = response.trajectory.unwrap();
        let width = trajectory.columns.len();
        let rows = response.episodes[0].length as usize + 1;
        assert_eq!(trajectory.values.len(), rows * width, "{name}");
        for column in columns {
            assert!(
                trajectory.columns.iter().any(|c| c == column),
                "{name}: no column {column}"
            );
        }
        assert!(
            trajectory.values.iter().all(|v| v.is_finite()),
            "{name}: every recorded value is finite"
        );
        // The animated stick figure of the record: 0.2 s at 25 frames per second.
        let env = TaskEnv::new(&scenario).unwrap();
        let animation =
            gait_actor::evaluate::animation::Animation::of_episode(&env, &trajectory, 10.0)
                .unwrap();
        let json: serde_json::Value = serde_json::from_str(&animation.to_json()).unwrap();
        let frames = json["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 6, "{name}");
        let policy = &frames[0][0];
        assert!(
            policy["b"].as_array().unwrap().len() >= 8,
            "{name}: bones {policy}"
        );
        assert_eq!(policy["f"].as_array().unwrap().len(), 2, "{name}: two feet");
        if name == "kick" {
            assert_eq!(json["ball"].as_array().unwrap().len(), 6);
            assert!(frames[0][1].is_null(), "the kick has no reference");
        } else {
            assert_eq!(
                policy["m"].as_array().unwrap().len(),
                14,
                "the muscles drawn"
            );
            assert!(
                !frames[0][1]["b"].as_array().unwrap().is_empty(),
                "the reference"
            );
            assert!(json["ball"].is_null());
        }
    }
}

#[test]
fn gait_measures_of_a_walking_scenario() {
    use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
    let scenario = sim_core::task::load_scenario("walk_torque").unwrap();
    let mut policy = zero_policy(&scenario, 7);
    let options = EvaluateOptions {
        episodes: 1,
        duration_s: 0.5,
        seed: 0,
        trajectory: true,
        initial_phase: 0.0,
    };
    let response = evaluate_policy(&scenario, &mut policy, &options).unwrap();
    assert_eq!(response.policy_version, 7);
    let e = &response.episodes[0];
    assert!(e.length >= 1 && e.length <= 50, "{e:?}");
    assert_eq!(e.fell, e.end != "truncated", "{e:?}");
    let names: Vec<&str> = e.joint_rmse.iter().map(|c| c.coordinate.as_str()).collect();
    for name in ["hip_flexion_r", "knee_angle_r", "ankle_angle_l"] {
        assert!(names.contains(&name), "{names:?}");
    }
    assert!(
        !names.contains(&"pelvis_tx"),
        "translations are not joint angles"
    );
    for c in &e.joint_rmse {
        assert!(c.rmse_deg.is_finite() && c.rmse_deg >= 0.0, "{c:?}");
    }
    for v in [
        e.center_of_mass_rmse_m,
        e.cost_of_transport,
        e.distance_m,
        e.cadence_steps_per_min,
        e.step_length_m,
    ] {
        assert!(v.is_finite(), "{e:?}");
    }
    assert_eq!(e.mean_metabolic_rate_w, 0.0, "no muscles");
    let trajectory = response.trajectory.as_ref().unwrap();
    assert_eq!(trajectory.columns[0], "time");
    assert_eq!(
        trajectory.values.len(),
        (e.length as usize + 1) * trajectory.columns.len()
    );
    // The reference pose at phase 0 starts the episode: the first row matches it exactly.
    let TaskEnv::Imitation(env) = TaskEnv::new(&scenario).unwrap() else {
        panic!("walk_torque is an imitation scenario");
    };
    let frame = env.reference().frame(0);
    let hip = env.model().state_index("hip_flexion_r").unwrap();
    let column = trajectory
        .columns
        .iter()
        .position(|c| c == "hip_flexion_r")
        .unwrap();
    assert!((trajectory.values[column] - frame.q[hip]).abs() < 1e-9);
    full_record_is_consistent(trajectory, &env, e);
}

#[test]
fn a_jump_that_falls_early_is_judged_against_the_whole_reference_rise() {
    use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
    let scenario = sim_core::task::load_scenario("high_jump").unwrap();
    let options = EvaluateOptions {
        episodes: 1,
        duration_s: 3.0,
        seed: 0,
        trajectory: false,
        initial_phase: 0.0,
    };
    // Every joint driven to one end of its range: the body folds long before the take-off.
    let mut folding = constant_policy(&scenario, 1, -1.0);
    let response = evaluate_policy(&scenario, &mut folding, &options).unwrap();
    let e = &response.episodes[0];
    let TaskEnv::Imitation(env) = TaskEnv::new(&scenario).unwrap() else {
        panic!("high_jump is an imitation scenario");
    };
    let reference = env.reference();
    let steps = (3.0 / env.control_interval_s()).round() as usize;
    let start_y = reference.frame(0).center_of_mass.y;
    let peak_y = (0..=steps)
        .map(|step| reference.frame(step).center_of_mass.y)
        .fold(f64::NEG_INFINITY, f64::max);
    let rise_until_the_fall = (0..=e.length as usize)
        .map(|step| reference.frame(step).center_of_mass.y)
        .fold(f64::NEG_INFINITY, f64::max)
        - start_y;
    assert!(
        (e.length as usize) < steps,
        "a folding body does not last the jump: {e:?}"
    );
    assert!(
        rise_until_the_fall < 0.5 * (peak_y - start_y),
        "the fall at {} s comes before the reference's peak",
        e.duration_s
    );
    assert!(
        (e.reference_peak_com_rise_m - (peak_y - start_y)).abs() < 1e-6,
        "reference rise {} m, its whole rise {} m",
        e.reference_peak_com_rise_m,
        peak_y - start_y
    );
}

#[test]
fn the_recorded_reference_walks_on_across_its_cycles() {
    use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
    let scenario = sim_core::task::load_scenario("walk_torque").unwrap();
    // Started at 95 % of the 1.1 s cycle, the episode crosses into the next cycle at once.
    let options = EvaluateOptions {
        episodes: 1,
        duration_s: 0.3,
        seed: 0,
        trajectory: true,
        initial_phase: 0.95,
    };
    let response = evaluate_policy(&scenario, &mut zero_policy(&scenario, 1), &options).unwrap();
    let trajectory = response.trajectory.unwrap();
    let width = trajectory.columns.len();
    let at = |name: &str| trajectory.columns.iter().position(|c| c == name).unwrap();
    let TaskEnv::Imitation(env) = TaskEnv::new(&scenario).unwrap() else {
        panic!("walk_torque is an imitation scenario");
    };
    let reference = env.reference();
    let start = (0.95 * reference.samples() as f64) as usize;
    let rows: Vec<&[f64]> = trajectory.values.chunks(width).collect();
    assert!(
        start + rows.len() > reference.samples(),
        "{} rows from sample {start} of {}",
        rows.len(),
        reference.samples()
    );
    let tx = env.model().state_index("pelvis_tx").unwrap();
    let dof = env.model().dof();
    let (mut q, mut qd) = (vec![0.0; dof], vec![0.0; dof]);
    for (k, row) in rows.iter().enumerate() {
        reference.pose(start + k, &mut q, &mut qd);
        assert!(
            (row[at("pelvis_tx_reference")] - q[tx]).abs() < 1e-12,
            "row {k}"
        );
        if k > 0 {
            assert!(
                row[at("pelvis_tx_reference")] > rows[k - 1][at("pelvis_tx_reference")],
                "the reference's pelvis goes on forward at row {k}"
            );
        }
    }
}

/// Per foot of a recorded walk (`rows`, columns by `at`): its vertical force is the sum of its
/// spheres', its centre of pressure between them (the spheres' bodies' origins, give or take a
/// sphere's reach).
fn feet_are_consistent(rows: &[&[f64]], at: &dyn Fn(&str) -> usize, model: &sim_core::Model) {
    let mut feet: Vec<(&str, Vec<&str>, Vec<&str>)> = Vec::new();
    for pair in model.contact_pairs() {
        let body = model.bodies()[pair.body].name.as_str();
        match feet.iter_mut().find(|(f, _, _)| *f == pair.force_name) {
            Some((_, spheres, bodies)) => {
                spheres.push(&pair.sphere_name);
                bodies.push(body);
            }
            None => feet.push((&pair.force_name, vec![&pair.sphere_name], vec![body])),
        }
    }
    assert_eq!(feet.len(), 2, "two feet");
    let mut loaded = 0;
    for row in rows {
        for (foot, spheres, bodies) in &feet {
            let total: f64 = spheres
                .iter()
                .map(|s| row[at(&format!("{s}_force_y_n"))])
                .sum();
            let grf = row[at(&format!("{foot}_grf_y_n"))];
            assert!((grf - total).abs() < 1e-9 * total.abs().max(1.0), "{foot}");
            if grf > 100.0 {
                loaded += 1;
                let xs: Vec<f64> = bodies
                    .iter()
                    .map(|b| row[at(&format!("{b}_pos_x_m"))])
                    .collect();
                let (low, high) = xs
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                        (l.min(x), h.max(x))
                    });
                let cop = row[at(&format!("{foot}_cop_x_m"))];
                assert!(
                    cop > low - 0.15 && cop < high + 0.15,
                    "{foot} CoP {cop} m, its bodies at {xs:?} m"
                );
            }
        }
    }
    assert!(loaded > 0, "a foot carried the body");
}

/// The record of `gait eval --out` (`gait_actor::evaluate::recording`) of a torque walk: each
/// group of columns there, the feet's forces the sum of their spheres', the reward terms
/// summing to the return, and the reference the task's.
fn full_record_is_consistent(
    trajectory: &gait_proto::v1::Trajectory,
    env: &sim_core::task::ImitationEnv,
    episode: &gait_proto::v1::EpisodeEvaluation,
) {
    let width = trajectory.columns.len();
    let at = |name: &str| {
        trajectory
            .columns
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", trajectory.columns))
    };
    let model = env.model();
    assert_eq!(
        trajectory.motion_columns as usize,
        1 + model.coordinates().len()
    );
    for name in [
        "hip_flexion_r_speed",
        "hip_flexion_r_acceleration",
        "com_pos_x_m",
        "hip_flexion_r_torque_n_m",
        "reward_imitation",
        "hip_flexion_r_reference",
        "com_reference_x_m",
    ] {
        at(name);
    }
    let rows: Vec<&[f64]> = trajectory.values.chunks(width).collect();
    feet_are_consistent(&rows, &at, model);
    // The reward terms of each step, weighted, sum to the episode's return.
    let spec = env.reward_spec();
    let terms: Vec<usize> = env
        .reward_terms()
        .iter()
        .map(|t| at(&format!("reward_{t}")))
        .collect();
    let recorded: f64 = rows[1..]
        .iter()
        .map(|row| spec.total(&terms.iter().map(|&j| row[j]).collect::<Vec<_>>()))
        .sum();
    assert!(
        (recorded - episode.total_return).abs() < 1e-6 * episode.total_return.abs().max(1.0),
        "recorded {recorded}, return {}",
        episode.total_return
    );
    // The reference columns are the reference at each step.
    let hip = model.state_index("hip_flexion_r").unwrap();
    for (k, row) in rows.iter().enumerate() {
        let frame = env.reference().frame(k);
        assert!((row[at("hip_flexion_r_reference")] - frame.q[hip]).abs() < 1e-12);
        assert!((row[at("com_reference_y_m")] - frame.center_of_mass.y).abs() < 1e-12);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(
    clippy::too_many_lines,
    reason = "one scripted scenario: a stalled learner, a flood, and the checks of what was pulled"
)]
async fn a_full_queue_stops_the_service_reading_instead_of_growing_memory() {
    let metrics = Arc::new(Metrics::new(
        vec!["angle".into(), "speed".into(), "torque".into()],
        0,
    ));
    let ppo = AlgorithmConfig::Ppo(PpoConfig::default());
    let spec = ChunkSpec::new(&sim_core::task::pendulum::Pendulum::new(), &ppo, 512);
    let network = NetworkConfig {
        hidden: vec![16],
        activation: Activation::Tanh,
        ..NetworkConfig::default()
    };
    let algorithm = gait_learner::algo::build(ppo.clone(), &network, 3, 1, 0, tch::Device::Cpu);
    let initial = wire::policy_update(&algorithm.policy());
    let config = ServiceConfig {
        run_name: "backpressure".into(),
        experiment_seed: 0,
        envs_per_actor: 1,
        scenario_toml: sim_core::task::scenario::builtin_scenario_text("pendulum")
            .unwrap()
            .into(),
        scenario_files: Vec::new(),
        scenario: sim_core::task::load_scenario("pendulum").unwrap(),
        architecture: wire::policy_architecture(&algorithm.architecture()),
        algorithm: wire::algorithm(&ppo),
        exploration: wire::exploration(&ppo),
        chunks: spec,
        actor_epoch: 1,
        limits: LimitsConfig::default(),
    };
    // A queue of one chunk and no training loop reading it: a stalled learner.
    let (service, mut channels) =
        LearnerService::new(config, initial.clone(), 1, Arc::clone(&metrics));
    let (listener, address) = service::bind("127.0.0.1:0".parse().unwrap()).await.unwrap();
    let (_reporter, health) = tonic_health::server::health_reporter();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(service::serve(
        listener,
        service,
        health,
        ServeOptions::default(),
        async {
            let _ = stop_rx.await;
        },
    ));
    let spec = register(&mut client(address, None).await, "flood").await;
    let client = actor_client(address, None, &spec).await;
    let template = chunks(&mut actor_rollout(&spec, &initial)).remove(0);
    let bytes = prost::Message::encoded_len(&template);
    let pulled = Arc::new(AtomicUsize::new(0));
    let counter = Arc::clone(&pulled);
    const OFFERED: usize = 2000;
    let flood = tokio_stream::StreamExt::map(tokio_stream::iter(0..OFFERED), move |k| {
        counter.fetch_add(1, Ordering::Relaxed);
        let mut chunk = template.clone();
        chunk.sequence = k as u64;
        chunk
    });
    let mut uploader = client.clone();
    let call = tokio::spawn(async move { uploader.stream_trajectories(flood).await });
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let stalled = pulled.load(Ordering::Relaxed);
    tokio::time::sleep(Duration::from_millis(1000)).await;
    assert_eq!(
        pulled.load(Ordering::Relaxed),
        stalled,
        "the client is held back"
    );
    // What is in flight is bounded by the queue and the HTTP/2 flow-control windows.
    assert!(
        stalled * bytes < 8 * 1024 * 1024 && stalled < OFFERED / 4,
        "{stalled} chunks of {bytes} bytes taken"
    );
    assert_eq!(channels.chunks.len(), 1, "the queue holds its one chunk");
    // Reading the queue lets the stream move on.
    for _ in 0..20 {
        channels.chunks.recv().await.unwrap();
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(pulled.load(Ordering::Relaxed) > stalled);
    call.abort();
    let _ = stop_tx.send(());
    let _ = tokio::time::timeout(Duration::from_secs(5), server).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reaching_the_budget_checkpoints_and_ends_the_actors_streams_cleanly() {
    let dir = scratch("budget");
    let config = tiny_config(&dir, "budget_env_steps = 1500\n");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let report = honest_actor(session.address(), Arc::new(AtomicBool::new(false))).await;
    let outcome = session.wait().await.unwrap();
    assert_eq!(outcome.reason, StopReason::StepBudget);
    assert!(outcome.state.env_steps >= 1500);
    let summary = report.summary.expect("the upload ends with OK");
    assert!(summary.accepted_steps >= 1500);
    assert!(report.watch_ended_ok, "the policy stream ends with OK");
    let store = CheckpointStore::new(dir.join("run/checkpoints"), 3);
    let newest = store.complete().unwrap().remove(0);
    assert_eq!(newest.path, outcome.checkpoint);
    assert_eq!(newest.state.env_steps, outcome.state.env_steps);
    assert_eq!(newest.state.version, outcome.state.version);
    assert!(outcome.state.version >= 5, "{:?}", outcome.state);

    // Resuming a finished run: restored, and over at once (the budget is spent).
    let resume = StartOptions {
        print_progress: false,
        ..StartOptions::new(dir.join("run"))
    };
    let session = Session::start(resume.clone()).await.unwrap();
    assert_eq!(session.resumed_from(), Some(newest.path.as_path()));
    let again = session.wait().await.unwrap();
    assert_eq!(again.reason, StopReason::StepBudget);
    assert_eq!(again.state.version, outcome.state.version);
    assert_eq!(again.state.env_steps, outcome.state.env_steps);
    // So does the command that started it (a container's fixed command line); a config of
    // another experiment is refused on that directory.
    let session = Session::start(options(&config, &dir)).await.unwrap();
    assert_eq!(session.resumed_from(), Some(newest.path.as_path()));
    assert_eq!(
        session.wait().await.unwrap().state.version,
        outcome.state.version
    );
    let other = dir.join("other.toml");
    std::fs::copy(&config, &other).unwrap();
    let error = Session::start(options(&other, &dir))
        .await
        .err()
        .unwrap()
        .to_string();
    assert!(
        error.contains("a run of experiment 'tiny'") && error.contains("'other'"),
        "{error}"
    );
    // A config that no longer fits the checkpoints refuses to start and leaves them alone.
    let config = dir.join("run/config.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        text.replace("hidden = [16, 16]", "hidden = [8, 8]"),
    )
    .unwrap();
    let error = Session::start(resume).await.err().unwrap().to_string();
    assert!(error.contains("no checkpoint of this run loads"), "{error}");
    assert_eq!(store.complete().unwrap().len(), 1);
    std::fs::remove_dir_all(dir).unwrap();
}

/// The learner binary on a config or run directory, its address read from `learner.addr`.
fn spawn_learner(
    args: &[&std::ffi::OsStr],
    run: &Path,
) -> (std::process::Child, std::net::SocketAddr) {
    let _ = std::fs::remove_file(run.join("learner.addr"));
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(run.with_extension("log"))
        .unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_gait-learner"))
        .args(args)
        .arg("--quiet")
        .stdout(std::process::Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(run.join("learner.addr"))
            && let Ok(address) = text.trim().parse()
        {
            return (child, address);
        }
        if start.elapsed() > Duration::from_secs(60) || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "the learner did not start: see {}",
                run.with_extension("log").display()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_learner_resumes_from_its_newest_complete_checkpoint() {
    let dir = scratch("resume");
    let config = tiny_config(&dir, "checkpoint_every_updates = 1\nkeep_checkpoints = 3\n");
    let run = dir.join("run");
    let (mut child, address) = spawn_learner(
        &[config.as_os_str(), "--run-dir".as_ref(), run.as_os_str()],
        &run,
    );
    let stop = Arc::new(AtomicBool::new(false));
    let honest = tokio::spawn(honest_actor(address, Arc::clone(&stop)));
    let mut client = client(address, Some(TOKEN)).await;
    wait_for(&mut client, Duration::from_secs(60), "four updates", |s| {
        s.updates >= 4
    })
    .await;
    stop.store(true, Ordering::Relaxed);
    let _ = honest.await;
    // kill −9: no final checkpoint.
    child.kill().unwrap();
    child.wait().unwrap();
    let store = CheckpointStore::new(run.join("checkpoints"), 3);
    let complete = store.complete().unwrap();
    assert!(complete.len() >= 2, "{complete:?}");
    // The newest is damaged: resuming must skip it and take the one before.
    let (newest, previous) = (&complete[0], complete[1].clone());
    std::fs::remove_file(newest.path.join("policy.safetensors")).unwrap();

    let (child, address) = spawn_learner(&[run.as_os_str()], &run);
    let mut client = self::client(address, Some(TOKEN)).await;
    let resumed = status(&mut client).await;
    assert_eq!(resumed.policy_version, previous.state.version);
    assert_eq!(resumed.env_steps, previous.state.env_steps);
    assert_eq!(resumed.updates, previous.state.updates);
    assert_eq!(resumed.episodes, previous.state.episodes);
    assert!(
        run.join("checkpoints")
            .join(format!(
                ".corrupt-{}",
                newest.path.file_name().unwrap().to_string_lossy()
            ))
            .is_dir()
    );
    // The same weights as the checkpoint (and a new id space for actors).
    let spec = register(&mut client, "after").await;
    assert_eq!(spec.actor_id >> 32, 2, "second start of the run directory");
    let first = actor_client(address, Some(TOKEN), &spec)
        .await
        .watch_policy(WatchPolicyRequest {
            actor_id: spec.actor_id,
        })
        .await
        .unwrap()
        .into_inner()
        .message()
        .await
        .unwrap()
        .unwrap();
    let (_, saved) = read_policy(&previous.path).unwrap();
    assert_eq!(first, saved);

    // SIGTERM: a final checkpoint and a clean exit.
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let mut child = child;
    let exit = child.wait().unwrap();
    assert!(exit.success(), "{exit:?}");
    let last = store.complete().unwrap().remove(0);
    assert_eq!(last.state.version, previous.state.version);
    assert!(last.state.wall_time_s > previous.state.wall_time_s);
    std::fs::remove_dir_all(dir).unwrap();
}

/// A CA and a certificate for localhost/127.0.0.1 signed by it, made with the `openssl`
/// command; None when it is not installed.
fn certificates(dir: &Path) -> Option<(PathBuf, PathBuf, PathBuf)> {
    let openssl = |args: &[&str]| {
        std::process::Command::new("openssl")
            .args(args)
            .current_dir(dir)
            .stderr(std::process::Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false)
    };
    let ec = [
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
    ];
    let mut ca = vec!["req", "-x509"];
    ca.extend(ec);
    ca.extend([
        "-keyout",
        "ca.key",
        "-out",
        "ca.pem",
        "-days",
        "2",
        "-subj",
        "/CN=gait-test-ca",
    ]);
    let mut leaf = vec!["req"];
    leaf.extend(ec);
    leaf.extend([
        "-keyout",
        "key.pem",
        "-out",
        "leaf.csr",
        "-subj",
        "/CN=localhost",
    ]);
    std::fs::write(
        dir.join("ext.cnf"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n",
    )
    .ok()?;
    let sign = [
        "x509",
        "-req",
        "-in",
        "leaf.csr",
        "-CA",
        "ca.pem",
        "-CAkey",
        "ca.key",
        "-CAcreateserial",
        "-out",
        "cert.pem",
        "-days",
        "2",
        "-extfile",
        "ext.cnf",
    ];
    (openssl(&ca) && openssl(&leaf) && openssl(&sign)).then(|| {
        (
            dir.join("ca.pem"),
            dir.join("cert.pem"),
            dir.join("key.pem"),
        )
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_a_certificate_the_service_speaks_tls() {
    let dir = scratch("tls");
    let Some((ca, cert, key)) = certificates(&dir) else {
        eprintln!("skipped: no openssl command to make certificates");
        return;
    };
    let config = tiny_config(
        &dir,
        &format!(
            "tls_cert = \"{}\"\ntls_key = \"{}\"\n",
            cert.display(),
            key.display()
        ),
    );
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let port = session.address().port();
    let tls = tonic::transport::ClientTlsConfig::new()
        .ca_certificate(tonic::transport::Certificate::from_pem(
            std::fs::read(&ca).unwrap(),
        ))
        .domain_name("localhost");
    let channel = Channel::from_shared(format!("https://localhost:{port}"))
        .unwrap()
        .tls_config(tls)
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut secure = LearnerClient::with_interceptor(
        channel,
        Bearer {
            token: Some(TOKEN.into()),
            secret: None,
        },
    );
    let spec = secure
        .register(RegisterRequest {
            actor_name: "tls".into(),
            requested_envs: 0,
            protocol_version: PROTOCOL_VERSION,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(spec.envs, 4);
    // Plain text gets nowhere.
    let plain = Channel::from_shared(format!("http://127.0.0.1:{port}"))
        .unwrap()
        .connect()
        .await;
    if let Ok(plain) = plain {
        let mut plain = LearnerClient::with_interceptor(
            plain,
            Bearer {
                token: Some(TOKEN.into()),
                secret: None,
            },
        );
        assert!(plain.get_status(StatusRequest {}).await.is_err());
    }
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

// ---- identity, replay and bounded resources ---------------------------------------------------

/// `tiny_config` with a `[limits]` section.
fn limited_config(dir: &Path, extra_experiment: &str, limits: &str) -> PathBuf {
    let path = tiny_config(dir, extra_experiment);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, format!("{text}\n[limits]\n{limits}\n")).unwrap();
    path
}

/// The value of the Prometheus sample `line` (name and labels) at `address`, 0 when absent.
async fn sample(address: std::net::SocketAddr, line: &str) -> f64 {
    let text = http_get(address, "/metrics").await;
    text.lines()
        .find_map(|l| l.strip_prefix(line)?.strip_prefix(' ')?.parse().ok())
        .unwrap_or(0.0)
}

/// Polls the Prometheus sample `line` until `done` holds (panics after a minute).
async fn wait_for_sample(address: std::net::SocketAddr, line: &str, done: impl Fn(f64) -> bool) {
    let start = Instant::now();
    loop {
        let value = sample(address, line).await;
        if done(value) {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "timed out waiting on {line}: {value}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Sends `chunks` on one new stream and returns how it ended.
async fn upload(
    client: &mut Client,
    chunks: Vec<TrajectoryChunk>,
) -> Result<StreamSummary, Status> {
    client
        .stream_trajectories(tokio_stream::iter(chunks))
        .await
        .map(|r| r.into_inner())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(
    clippy::too_many_lines,
    reason = "one live learner, the hostile cases one after another"
)]
async fn replayed_gapped_foreign_and_unsigned_chunks_are_refused_across_streams() {
    let dir = scratch("identity");
    let config = tiny_config(&dir, "metrics_listen = \"127.0.0.1:0\"\n");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let (address, metrics) = (session.address(), session.metrics_address().unwrap());
    let mut plain = client(address, Some(TOKEN)).await;
    let a = register(&mut plain, "a").await;
    let b = register(&mut plain, "b").await;
    let mut as_a = actor_client(address, Some(TOKEN), &a).await;
    let mut as_b = actor_client(address, Some(TOKEN), &b).await;
    let policy = first_policy(&mut as_a, a.actor_id).await;
    let mut rollout = actor_rollout(&a, &policy);
    // Three rounds of env 0's run: sequences 0, 1, 2.
    let [first, second, third] = [(); 3].map(|()| chunks(&mut rollout).remove(0));
    assert_eq!((first.sequence, third.sequence), (0, 2));
    assert_eq!(
        upload(&mut as_a, vec![first.clone()])
            .await
            .unwrap()
            .accepted_chunks,
        1
    );

    // The same chunk again, on a new stream: a replay.
    let status = upload(&mut as_a, vec![first.clone()]).await.unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition, "{status:?}");
    assert!(
        status.message().contains("expected 1, got 0"),
        "{}",
        status.message()
    );
    // Sequence 2 before 1: a gap.
    let status = upload(&mut as_a, vec![third.clone()]).await.unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition, "{status:?}");
    assert!(
        status.message().contains("1 chunks missing"),
        "{}",
        status.message()
    );
    // A's chunk under B's secret, under no secret, under a made-up one.
    let status = upload(&mut as_b, vec![second.clone()]).await.unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status:?}");
    assert!(
        status.message().contains("is not the secret of actor"),
        "{}",
        status.message()
    );
    let status = upload(&mut plain, vec![second.clone()]).await.unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status:?}");
    assert!(
        status
            .message()
            .contains("x-gait-actor-secret metadata is missing")
    );
    let forged = "0".repeat(64);
    let mut forger = client_with_secret(address, Some(TOKEN), Some(&forged)).await;
    let status = upload(&mut forger, vec![second.clone()]).await.unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status:?}");
    // B's stream carrying A's chunk after one of B's own.
    let b_policy = first_policy(&mut as_b, b.actor_id).await;
    let b_chunk = chunks(&mut actor_rollout(&b, &b_policy)).remove(0);
    let status = upload(&mut as_b, vec![b_chunk, second.clone()])
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::PermissionDenied, "{status:?}");
    assert!(
        status
            .message()
            .contains(&format!("expected {}", b.actor_id))
    );
    // A's policy stream under B's secret.
    let status = as_b
        .watch_policy(WatchPolicyRequest {
            actor_id: a.actor_id,
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status:?}");
    // The run goes on where it was: 1, then 2, each on its own stream.
    for chunk in [second, third] {
        assert_eq!(
            upload(&mut as_a, vec![chunk])
                .await
                .unwrap()
                .accepted_chunks,
            1
        );
    }
    for (line, count) in [
        ("gait_rejected_chunks_total{reason=\"replayed\"}", 1.0),
        ("gait_rejected_chunks_total{reason=\"sequence_gap\"}", 1.0),
        ("gait_rejected_chunks_total{reason=\"actor_secret\"}", 3.0),
        ("gait_rejected_chunks_total{reason=\"actor_mismatch\"}", 1.0),
        (
            "gait_refused_policy_watches_total{reason=\"actor_secret\"}",
            1.0,
        ),
        ("gait_live_actors", 2.0),
    ] {
        assert_eq!(sample(metrics, line).await, count, "{line}");
    }
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

/// A TCP relay to `target` for any number of connections; `cut` drops the open ones at once,
/// as a network loss would, and later connections are relayed again.
struct Relay {
    address: std::net::SocketAddr,
    connections: Arc<std::sync::Mutex<tokio::task::JoinSet<()>>>,
    accept: tokio::task::JoinHandle<()>,
}

impl Relay {
    async fn start(target: std::net::SocketAddr) -> Self {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let address = listener.local_addr().unwrap();
        let connections = Arc::new(std::sync::Mutex::new(tokio::task::JoinSet::new()));
        let open = Arc::clone(&connections);
        let accept = tokio::spawn(async move {
            while let Ok((mut inbound, _)) = listener.accept().await {
                open.lock().unwrap().spawn(async move {
                    if let Ok(mut outbound) = tokio::net::TcpStream::connect(target).await {
                        let _ = tokio::io::copy_bidirectional(&mut inbound, &mut outbound).await;
                    }
                });
            }
        });
        Self {
            address,
            connections,
            accept,
        }
    }

    fn cut(&self) {
        self.connections.lock().unwrap().abort_all();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_expired_actor_must_register_again_and_the_actor_client_does_so_and_goes_on() {
    let dir = scratch("expiry");
    let config = limited_config(
        &dir,
        "metrics_listen = \"127.0.0.1:0\"\n",
        "actor_expiry_s = 1.0\n",
    );
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let (address, metrics) = (session.address(), session.metrics_address().unwrap());
    let mut plain = client(address, Some(TOKEN)).await;
    // A registration with no stream and no upload is forgotten.
    let idle = register(&mut plain, "idle").await;
    wait_for_sample(metrics, "gait_expired_actors_total", |v| v == 1.0).await;
    let mut as_idle = actor_client(address, Some(TOKEN), &idle).await;
    let status = as_idle
        .watch_policy(WatchPolicyRequest {
            actor_id: idle.actor_id,
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition, "{status:?}");
    assert!(asks_to_register_again(&status), "{status:?}");
    assert!(
        status.message().contains("register again"),
        "{}",
        status.message()
    );

    // The actor client: streaming keeps it live; when its connection is lost, its
    // registration expires, and it registers again by itself and goes on.
    let relay = Relay::start(address).await;
    let mut options = gait_actor::ActorOptions::new(format!("http://{}", relay.address));
    options.token = Some(TOKEN.into());
    let (stop, stopped) = tokio::sync::watch::channel(false);
    let actor = tokio::spawn(gait_actor::run(options, stopped));
    let streaming = wait_for(&mut plain, Duration::from_secs(60), "two updates", |s| {
        s.updates >= 2 && s.actors == 1
    })
    .await;
    assert_eq!(sample(metrics, "gait_expired_actors_total").await, 1.0);
    relay.cut();
    let again = wait_for(&mut plain, Duration::from_secs(60), "a new session", |s| {
        s.registrations == 3 && s.actors == 1 && s.env_steps > streaming.env_steps + 512
    })
    .await;
    wait_for_sample(metrics, "gait_expired_actors_total", |v| v == 2.0).await;
    assert_eq!(again.rejected_chunks, 0);
    assert_eq!(sample(metrics, "gait_live_actors").await, 1.0);
    stop.send(true).unwrap();
    actor.await.unwrap().unwrap();
    relay.accept.abort();
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(
    clippy::too_many_lines,
    reason = "one scripted scenario: three actors filling each limit in turn"
)]
async fn registrations_and_streams_are_bounded() {
    let dir = scratch("bounded");
    let config = limited_config(
        &dir,
        "metrics_listen = \"127.0.0.1:0\"\n",
        "max_actors = 3\nmax_upload_streams = 2\nmax_streams_per_actor = 1\n",
    );
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let (address, metrics) = (session.address(), session.metrics_address().unwrap());
    let mut plain = client(address, Some(TOKEN)).await;
    let specs = [
        register(&mut plain, "a").await,
        register(&mut plain, "b").await,
        register(&mut plain, "c").await,
    ];
    let refused = plain
        .register(RegisterRequest {
            actor_name: "d".into(),
            requested_envs: 0,
            protocol_version: PROTOCOL_VERSION,
        })
        .await
        .unwrap_err();
    assert_eq!(refused.code(), Code::ResourceExhausted, "{refused:?}");
    assert!(
        refused.message().contains("limit of 3") && refused.message().contains("limits.max_actors")
    );
    let mut clients = Vec::new();
    let mut rounds = Vec::new();
    for spec in &specs {
        let mut client = actor_client(address, Some(TOKEN), spec).await;
        let policy = first_policy(&mut client, spec.actor_id).await;
        rounds.push(chunks(&mut actor_rollout(spec, &policy)));
        clients.push(client);
    }
    // A's and B's streams stay open, each after one accepted chunk.
    let mut open = Vec::new();
    for k in 0..2 {
        let (tx, rx) = tokio::sync::mpsc::channel(1);
        tx.send(rounds[k][0].clone()).await.unwrap();
        let mut uploader = clients[k].clone();
        let call = tokio::spawn(async move {
            uploader
                .stream_trajectories(tokio_stream::wrappers::ReceiverStream::new(rx))
                .await
        });
        open.push((tx, call));
        if k == 0 {
            wait_for(&mut plain, Duration::from_secs(20), "A's chunk", |s| {
                s.env_steps == 32
            })
            .await;
            // A second stream of A.
            let status = upload(&mut clients[0], vec![rounds[0][1].clone()])
                .await
                .unwrap_err();
            assert_eq!(status.code(), Code::ResourceExhausted, "{status:?}");
            assert!(
                status.message().contains("limits.max_streams_per_actor"),
                "{}",
                status.message()
            );
        }
    }
    wait_for(&mut plain, Duration::from_secs(20), "B's chunk", |s| {
        s.env_steps == 64
    })
    .await;
    // A third stream in all.
    let status = upload(&mut clients[2], vec![rounds[2][0].clone()])
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::ResourceExhausted, "{status:?}");
    assert!(
        status.message().contains("limit of 2")
            && status.message().contains("limits.max_upload_streams")
    );
    for (tx, call) in open {
        drop(tx);
        assert_eq!(call.await.unwrap().unwrap().into_inner().accepted_chunks, 1);
    }
    // C's honest chunk passes now that the streams are closed.
    assert_eq!(
        upload(&mut clients[2], vec![rounds[2][0].clone()])
            .await
            .unwrap()
            .accepted_chunks,
        1
    );
    for (line, count) in [
        (
            "gait_limit_refusals_total{limit=\"limits.max_actors\"}",
            1.0,
        ),
        (
            "gait_limit_refusals_total{limit=\"limits.max_streams_per_actor\"}",
            1.0,
        ),
        (
            "gait_limit_refusals_total{limit=\"limits.max_upload_streams\"}",
            1.0,
        ),
    ] {
        assert_eq!(sample(metrics, line).await, count, "{line}");
    }
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_message_over_the_bound_derived_from_the_spec_is_refused() {
    let dir = scratch("oversized");
    let config = tiny_config(&dir, "metrics_listen = \"127.0.0.1:0\"\n");
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let (address, metrics) = (session.address(), session.metrics_address().unwrap());
    let spec = register(&mut client(address, Some(TOKEN)).await, "big").await;
    let mut actor = actor_client(address, Some(TOKEN), &spec).await;
    let policy = first_policy(&mut actor, spec.actor_id).await;
    let honest = chunks(&mut actor_rollout(&spec, &policy)).remove(0);
    let architecture = spec.policy.as_ref().unwrap();
    let limit = service::max_request_bytes(&ChunkShape {
        layout: ChunkLayout {
            observation_size: architecture.observation_size as usize,
            action_size: architecture.action_size as usize,
            reward_terms: 3,
            log_probs: true,
        },
        chunk_steps: spec.chunk_steps,
    });
    assert_eq!(limit, 9597, "32-step pendulum chunks");
    // Far below 64 MiB, above the largest legal chunk.
    let mut oversized = honest.clone();
    oversized.observations = vec![0.5; limit / 4 + 16];
    let status = upload(&mut actor, vec![oversized]).await.unwrap_err();
    assert!(
        matches!(status.code(), Code::OutOfRange | Code::ResourceExhausted),
        "{status:?}"
    );
    assert!(
        status.message().contains(&limit.to_string()),
        "{}",
        status.message()
    );
    assert_eq!(
        sample(metrics, "gait_rejected_chunks_total{reason=\"decode\"}").await,
        1.0
    );
    assert_eq!(
        upload(&mut actor, vec![honest])
            .await
            .unwrap()
            .accepted_chunks,
        1
    );
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_streams_are_ended_and_connections_beyond_the_limit_closed() {
    let dir = scratch("idle");
    let config = limited_config(
        &dir,
        "metrics_listen = \"127.0.0.1:0\"\n",
        "idle_stream_timeout_s = 0.5\nmax_connections = 2\n",
    );
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let (address, metrics) = (session.address(), session.metrics_address().unwrap());
    let mut plain = client(address, Some(TOKEN)).await;
    let spec = register(&mut plain, "silent").await;
    // A stream that never sends: ended by the learner, not left open.
    let (tx, rx) = tokio::sync::mpsc::channel::<TrajectoryChunk>(1);
    let mut silent = actor_client(address, Some(TOKEN), &spec).await;
    let ended = silent
        .stream_trajectories(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap_err();
    assert_eq!(ended.code(), Code::DeadlineExceeded, "{ended:?}");
    assert!(
        ended.message().contains("limits.idle_stream_timeout_s"),
        "{}",
        ended.message()
    );
    drop((tx, silent));
    // Connections: `plain`'s and one more; a third is closed as soon as it is accepted.
    wait_for_sample(metrics, "gait_connections", |v| v == 1.0).await;
    let second = tokio::net::TcpStream::connect(address).await.unwrap();
    wait_for_sample(metrics, "gait_connections", |v| v == 2.0).await;
    let mut third = tokio::net::TcpStream::connect(address).await.unwrap();
    let mut buffer = [0u8; 16];
    let read = tokio::io::AsyncReadExt::read(&mut third, &mut buffer).await;
    assert!(matches!(read, Ok(0) | Err(_)), "{read:?}");
    drop(second);
    wait_for_sample(metrics, "gait_connections", |v| v == 1.0).await;
    status(&mut client(address, Some(TOKEN)).await).await;
    for (line, count) in [
        (
            "gait_limit_refusals_total{limit=\"limits.idle_stream_timeout_s\"}",
            1.0,
        ),
        (
            "gait_limit_refusals_total{limit=\"limits.max_connections\"}",
            1.0,
        ),
    ] {
        assert_eq!(sample(metrics, line).await, count, "{line}");
    }
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_evaluation_runs_one_at_a_time_and_stops_when_its_caller_goes_away() {
    let dir = scratch("evaluation");
    let config = limited_config(
        &dir,
        "metrics_listen = \"127.0.0.1:0\"\n",
        "evaluation_timeout_s = 3.0\n",
    );
    // A large network: 1000 evaluation episodes take minutes.
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        text.replace("hidden = [16, 16]", "hidden = [1024, 1024]"),
    )
    .unwrap();
    let session = Session::start(options(&config, &dir)).await.unwrap();
    let (address, metrics) = (session.address(), session.metrics_address().unwrap());
    let long = EvaluateRequest {
        episodes: 1000,
        duration_s: 0.0,
        seed: 1,
        trajectory: false,
        initial_phase: 0.0,
        by_criterion: false,
    };
    let mut caller = client(address, Some(TOKEN)).await;
    let first = tokio::spawn(async move { caller.evaluate(long).await });
    wait_for_sample(metrics, "gait_evaluations_running", |v| v == 1.0).await;
    let mut other = client(address, Some(TOKEN)).await;
    let busy = other.evaluate(long).await.unwrap_err();
    assert_eq!(busy.code(), Code::ResourceExhausted, "{busy:?}");
    assert!(
        busy.message().contains("one at a time"),
        "{}",
        busy.message()
    );
    // The caller goes away: the evaluation stops, and the slot is free again.
    first.abort();
    wait_for_sample(metrics, "gait_evaluations_cancelled_total", |v| v == 1.0).await;
    wait_for_sample(metrics, "gait_evaluations_running", |v| v == 0.0).await;
    let short = EvaluateRequest {
        episodes: 1,
        duration_s: 0.5,
        ..long
    };
    assert_eq!(
        other
            .evaluate(short)
            .await
            .unwrap()
            .into_inner()
            .episodes
            .len(),
        1
    );
    // Past limits.evaluation_timeout_s: ended and stopped.
    let late = other.evaluate(long).await.unwrap_err();
    assert_eq!(late.code(), Code::DeadlineExceeded, "{late:?}");
    assert!(
        late.message().contains("limits.evaluation_timeout_s"),
        "{}",
        late.message()
    );
    wait_for_sample(metrics, "gait_evaluations_cancelled_total", |v| v == 2.0).await;
    for (line, count) in [
        ("gait_limit_refusals_total{limit=\"evaluations\"}", 1.0),
        (
            "gait_limit_refusals_total{limit=\"limits.evaluation_timeout_s\"}",
            1.0,
        ),
    ] {
        assert_eq!(sample(metrics, line).await, count, "{line}");
    }
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}
