//! The actor against an in-process fake learner: registration, policy, streaming with the
//! registration's secret, a learner restart on the same port, a learner that rejects every
//! chunk, one that forgot the registration, SIGTERM on the binary.

mod common;

use std::collections::{HashMap, HashSet};
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{ppo_spec, random_update};
use gait_actor::ActorOptions;
use gait_proto::v1::learner_server::{Learner, LearnerServer};
use gait_proto::v1::{
    EvaluateRequest, EvaluateResponse, ExperimentSpec, PolicyUpdate, RegisterRequest, Status,
    StatusRequest, StreamSummary, TrajectoryChunk, WatchPolicyRequest,
};
use tokio_stream::Stream;
use tonic::codec::CompressionEncoding;
use tonic::{Request, Response};

/// The identifiers of an accepted chunk.
#[derive(Debug, Clone, Copy)]
struct Received {
    actor_id: u64,
    run_id: u64,
    sequence: u64,
    policy_version: u64,
}

/// What a fake learner saw.
#[derive(Debug, Default)]
struct Seen {
    registrations: Mutex<Vec<Instant>>,
    /// (actor_name, requested_envs) of every registration.
    requests: Mutex<Vec<(String, u32)>>,
    authorization: Mutex<Vec<Option<String>>>,
    /// Every accepted chunk's identifiers.
    chunks: Mutex<Vec<Received>>,
    /// Streams that ended with the actor closing them.
    closed_streams: AtomicU64,
    /// Calls of the actor's streams whose `x-gait-actor-secret` was not its actor's.
    wrong_secrets: AtomicU64,
}

impl Seen {
    fn chunk_count(&self) -> usize {
        self.chunks.lock().unwrap().len()
    }
}

/// How a fake learner behaves.
#[derive(Clone)]
struct Behaviour {
    spec: ExperimentSpec,
    /// Sent on every WatchPolicy after the given delays (from the call).
    policies: Vec<(Duration, PolicyUpdate)>,
    /// Rejects every chunk.
    reject: bool,
    /// Reads one chunk per this interval.
    read_interval: Duration,
    /// Refuses the first trajectory stream as the learner refuses a registration it forgot.
    forget_first: bool,
}

impl Behaviour {
    /// `spec` with one policy (version 3) at once.
    fn new(spec: ExperimentSpec) -> Self {
        let policy = random_update(spec.policy.as_ref().unwrap(), 3, 11);
        Self {
            spec,
            policies: vec![(Duration::ZERO, policy)],
            reject: false,
            read_interval: Duration::ZERO,
            forget_first: false,
        }
    }
}

struct FakeLearner {
    behaviour: Behaviour,
    seen: Arc<Seen>,
    next_actor: AtomicU64,
    streams: AtomicU64,
}

/// The secret the fake learner hands actor `actor_id`.
fn secret_of(actor_id: u64) -> String {
    format!("{actor_id:064x}")
}

impl FakeLearner {
    /// Counts a call whose secret is not `actor_id`'s.
    fn check_secret(&self, metadata: &tonic::metadata::MetadataMap, actor_id: u64) {
        if gait_proto::credential::presented_secret(metadata) != Some(secret_of(actor_id).as_str())
        {
            self.seen.wrong_secrets.fetch_add(1, Ordering::SeqCst);
        }
    }
}

/// The spec of most tests: two pendulums, 16-step chunks, a small PPO network.
fn pendulum() -> ExperimentSpec {
    ppo_spec("pendulum", 3, 1, &[8, 8], 2, 16)
}

#[tonic::async_trait]
impl Learner for FakeLearner {
    async fn register(
        &self,
        request: Request<RegisterRequest>,
    ) -> Result<Response<ExperimentSpec>, tonic::Status> {
        let token = request
            .metadata()
            .get("authorization")
            .map(|v| v.to_str().unwrap().to_string());
        self.seen.authorization.lock().unwrap().push(token);
        self.seen.registrations.lock().unwrap().push(Instant::now());
        let r = request.get_ref();
        assert_eq!(r.protocol_version, gait_proto::PROTOCOL_VERSION);
        self.seen
            .requests
            .lock()
            .unwrap()
            .push((r.actor_name.clone(), r.requested_envs));
        let mut spec = self.behaviour.spec.clone();
        spec.actor_id = self.next_actor.fetch_add(1, Ordering::SeqCst);
        spec.actor_secret = secret_of(spec.actor_id);
        Ok(Response::new(spec))
    }

    type WatchPolicyStream =
        Pin<Box<dyn Stream<Item = Result<PolicyUpdate, tonic::Status>> + Send + 'static>>;

    async fn watch_policy(
        &self,
        request: Request<WatchPolicyRequest>,
    ) -> Result<Response<Self::WatchPolicyStream>, tonic::Status> {
        self.check_secret(request.metadata(), request.get_ref().actor_id);
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        let script = self.behaviour.policies.clone();
        tokio::spawn(async move {
            let start = tokio::time::Instant::now();
            for (at, update) in script {
                tokio::time::sleep_until(start + at).await;
                if tx.send(Ok(update)).await.is_err() {
                    return;
                }
            }
            // The stream stays open.
            tx.closed().await;
        });
        Ok(Response::new(Box::pin(
            tokio_stream::wrappers::ReceiverStream::new(rx),
        )))
    }

    async fn stream_trajectories(
        &self,
        request: Request<tonic::Streaming<TrajectoryChunk>>,
    ) -> Result<Response<StreamSummary>, tonic::Status> {
        let metadata = request.metadata().clone();
        let mut stream = request.into_inner();
        let (mut chunks, mut steps) = (0, 0);
        let first = self.streams.fetch_add(1, Ordering::SeqCst) == 0;
        while let Some(c) = stream.message().await? {
            self.check_secret(&metadata, c.actor_id);
            if first && self.behaviour.forget_first {
                return Err(gait_proto::credential::register_again(
                    tonic::Status::failed_precondition("test: actor expired"),
                ));
            }
            tokio::time::sleep(self.behaviour.read_interval).await;
            if self.behaviour.reject {
                return Err(tonic::Status::invalid_argument(
                    "test: every chunk is rejected",
                ));
            }
            let obs = self
                .behaviour
                .spec
                .policy
                .as_ref()
                .unwrap()
                .observation_size;
            assert_eq!(c.observations.len() as u32, (c.steps + 1) * obs);
            self.seen.chunks.lock().unwrap().push(Received {
                actor_id: c.actor_id,
                run_id: c.run_id,
                sequence: c.sequence,
                policy_version: c.policy_version,
            });
            chunks += 1;
            steps += u64::from(c.steps);
        }
        self.seen.closed_streams.fetch_add(1, Ordering::SeqCst);
        Ok(Response::new(StreamSummary {
            accepted_chunks: chunks,
            accepted_steps: steps,
        }))
    }

    async fn evaluate(
        &self,
        _request: Request<EvaluateRequest>,
    ) -> Result<Response<EvaluateResponse>, tonic::Status> {
        Err(tonic::Status::unimplemented("fake learner"))
    }

    async fn get_status(
        &self,
        _request: Request<StatusRequest>,
    ) -> Result<Response<Status>, tonic::Status> {
        Err(tonic::Status::unimplemented("fake learner"))
    }
}

/// A fake learner on its own runtime (dropping the runtime kills it, connections included),
/// on `port` (0: any free one).
struct Server {
    runtime: tokio::runtime::Runtime,
    port: u16,
    seen: Arc<Seen>,
}

fn start_server(port: u16, first_actor: u64, behaviour: Behaviour) -> Server {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    // The port of a killed server may linger for a moment.
    let deadline = Instant::now() + Duration::from_secs(10);
    let listener = loop {
        match std::net::TcpListener::bind(("127.0.0.1", port)) {
            Ok(l) => break l,
            Err(e) if Instant::now() < deadline => {
                eprintln!("bind {port}: {e}; retrying");
                std::thread::sleep(Duration::from_millis(100));
            }
            Err(e) => panic!("bind {port}: {e}"),
        }
    };
    listener.set_nonblocking(true).unwrap();
    let port = listener.local_addr().unwrap().port();
    let seen = Arc::new(Seen::default());
    let learner = FakeLearner {
        behaviour,
        seen: Arc::clone(&seen),
        next_actor: AtomicU64::new(first_actor),
        streams: AtomicU64::new(0),
    };
    runtime.spawn(async move {
        let listener = tokio::net::TcpListener::from_std(listener).unwrap();
        let service = LearnerServer::new(learner)
            .accept_compressed(CompressionEncoding::Gzip)
            .send_compressed(CompressionEncoding::Gzip)
            .max_decoding_message_size(gait_proto::MAX_MESSAGE_BYTES);
        tonic::transport::Server::builder()
            .add_service(service)
            .serve_with_incoming(tokio_stream::wrappers::TcpListenerStream::new(listener))
            .await
            .unwrap();
    });
    Server {
        runtime,
        port,
        seen,
    }
}

fn wait_until(what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !done() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The actor on its own runtime, with a shutdown switch.
struct Actor {
    runtime: tokio::runtime::Runtime,
    stop: tokio::sync::watch::Sender<bool>,
    task: tokio::task::JoinHandle<anyhow::Result<()>>,
}

fn start_actor(options: ActorOptions) -> Actor {
    // The actor's logs, shown for failing tests (and with --nocapture).
    let _ = tracing_subscriber::fmt().with_test_writer().try_init();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let (stop, stopped) = tokio::sync::watch::channel(false);
    let task = runtime.spawn(gait_actor::run(options, stopped));
    Actor {
        runtime,
        stop,
        task,
    }
}

impl Actor {
    /// Signals shutdown and returns run's result, which must come within `timeout`.
    fn stop(self, timeout: Duration) -> anyhow::Result<()> {
        self.stop.send(true).unwrap();
        let task = self.task;
        self.runtime.block_on(async {
            tokio::time::timeout(timeout, task)
                .await
                .expect("the actor stops in time")
                .unwrap()
        })
    }
}

/// Per run_id, the sequence numbers are 0, 1, 2, ... in arrival order.
fn check_sequences(chunks: &[Received]) -> HashSet<u64> {
    let mut next: HashMap<u64, u64> = HashMap::new();
    for c in chunks {
        let expected = next.entry(c.run_id).or_insert(0);
        assert_eq!(c.sequence, *expected, "run {:x}", c.run_id);
        *expected += 1;
    }
    next.keys().copied().collect()
}

#[test]
fn streams_and_reconnects_by_itself_after_a_learner_restart() {
    let first = start_server(0, 1, Behaviour::new(pendulum()));
    let port = first.port;
    let mut options = ActorOptions::new(format!("http://127.0.0.1:{port}"));
    options.token = Some("s3cret".into());
    options.name = "test-actor".into();
    let actor = start_actor(options);
    let seen_first = Arc::clone(&first.seen);
    wait_until("50 chunks", Duration::from_secs(60), || {
        seen_first.chunk_count() >= 50
    });
    assert_eq!(
        seen_first.authorization.lock().unwrap()[0].as_deref(),
        Some("Bearer s3cret")
    );
    // The learner dies with its connections.
    drop(first.runtime);
    std::thread::sleep(Duration::from_millis(300));
    let second = start_server(port, 100, Behaviour::new(pendulum()));
    let seen_second = Arc::clone(&second.seen);
    wait_until(
        "50 chunks after the restart",
        Duration::from_secs(60),
        || seen_second.chunk_count() >= 50,
    );
    let before = seen_first.chunks.lock().unwrap().clone();
    let after = seen_second.chunks.lock().unwrap().clone();
    let runs_before = check_sequences(&before);
    let runs_after = check_sequences(&after);
    assert_eq!(
        runs_before.len(),
        2,
        "one session of two envs before the restart"
    );
    assert!(
        runs_before.is_disjoint(&runs_after),
        "new run_ids after the restart"
    );
    assert!(
        before
            .iter()
            .all(|c| c.actor_id == 1 && c.policy_version == 3)
    );
    assert!(
        after
            .iter()
            .all(|c| c.actor_id >= 100 && c.policy_version == 3),
        "a new actor_id"
    );
    // Shutdown: the stream is closed, not cut.
    actor.stop(Duration::from_secs(20)).unwrap();
    assert_eq!(seen_second.closed_streams.load(Ordering::SeqCst), 1);
    for seen in [&seen_first, &seen_second] {
        assert_eq!(
            seen.wrong_secrets.load(Ordering::SeqCst),
            0,
            "every stream carries its registration's secret"
        );
    }
    drop(second.runtime);
}

#[test]
fn an_actor_the_learner_forgot_registers_again_and_goes_on() {
    let server = start_server(
        0,
        1,
        Behaviour {
            forget_first: true,
            ..Behaviour::new(pendulum())
        },
    );
    let actor = start_actor(ActorOptions::new(format!(
        "http://127.0.0.1:{}",
        server.port
    )));
    let seen = Arc::clone(&server.seen);
    wait_until(
        "20 chunks of a new registration",
        Duration::from_secs(60),
        || {
            seen.chunks
                .lock()
                .unwrap()
                .iter()
                .filter(|c| c.actor_id == 2)
                .count()
                >= 20
        },
    );
    assert_eq!(seen.registrations.lock().unwrap().len(), 2);
    let chunks = seen.chunks.lock().unwrap().clone();
    assert!(
        chunks.iter().all(|c| c.actor_id == 2),
        "the forgotten id is not used again"
    );
    check_sequences(&chunks);
    assert_eq!(seen.wrong_secrets.load(Ordering::SeqCst), 0);
    actor.stop(Duration::from_secs(20)).unwrap();
    drop(server.runtime);
}

#[test]
fn a_learner_rejecting_every_chunk_is_retried_with_backoff() {
    let server = start_server(
        0,
        1,
        Behaviour {
            reject: true,
            ..Behaviour::new(pendulum())
        },
    );
    let actor = start_actor(ActorOptions::new(format!(
        "http://127.0.0.1:{}",
        server.port
    )));
    let window = Duration::from_secs(4);
    std::thread::sleep(window);
    let attempts = server.seen.registrations.lock().unwrap().len();
    // Full-jitter delays bounded by 0.2, 0.4, 0.8, 1.6, 3.2 s, ... average 3.1 s over the
    // first five: about six attempts in 4 s; a busy loop would make thousands.
    assert!(
        (2..=12).contains(&attempts),
        "{attempts} registrations in {window:?}"
    );
    assert_eq!(server.seen.chunk_count(), 0);
    actor.stop(Duration::from_secs(20)).unwrap();
    drop(server.runtime);
}

#[test]
fn newer_policies_take_over_and_bad_or_older_ones_are_ignored() {
    let spec = pendulum();
    let arch = spec.policy.clone().unwrap();
    let mut bad = random_update(&arch, 6, 1);
    bad.weights[0].shape = vec![1, 1];
    let at = Duration::from_millis;
    let behaviour = Behaviour {
        policies: vec![
            (at(0), random_update(&arch, 3, 1)),
            (at(300), random_update(&arch, 5, 2)),
            (at(400), random_update(&arch, 4, 3)),
            (at(500), bad),
        ],
        // Slow reads keep the run short of millions of chunks.
        read_interval: at(1),
        ..Behaviour::new(spec)
    };
    let server = start_server(0, 1, behaviour);
    let actor = start_actor(ActorOptions::new(format!(
        "http://127.0.0.1:{}",
        server.port
    )));
    std::thread::sleep(Duration::from_secs(2));
    actor.stop(Duration::from_secs(20)).unwrap();
    let chunks = server.seen.chunks.lock().unwrap().clone();
    check_sequences(&chunks);
    let versions: Vec<u64> = chunks.iter().map(|c| c.policy_version).collect();
    assert_eq!(versions[0], 3);
    assert_eq!(
        *versions.last().unwrap(),
        5,
        "5 stays: 4 is older, 6 does not fit"
    );
    assert!(versions.windows(2).all(|w| w[0] <= w[1]));
    assert!(versions.iter().all(|v| [3, 5].contains(v)));
    drop(server.runtime);
}

#[test]
fn a_slow_learner_throttles_the_rollout() {
    // 2 envs of 16-step chunks: unthrottled, the pendulum makes ~10⁵ chunks in 3 s.
    let behaviour = Behaviour {
        read_interval: Duration::from_millis(20),
        ..Behaviour::new(pendulum())
    };
    let server = start_server(0, 1, behaviour);
    let actor = start_actor(ActorOptions::new(format!(
        "http://127.0.0.1:{}",
        server.port
    )));
    std::thread::sleep(Duration::from_secs(3));
    let read = server.seen.chunk_count();
    assert!(
        (20..=150).contains(&read),
        "{read} chunks read at one per 20 ms in 3 s"
    );
    // Shutdown drains what the actor produced: the queue and the transport's buffers only.
    actor.stop(Duration::from_secs(30)).unwrap();
    let produced = server.seen.chunk_count();
    eprintln!("{read} chunks read in 3 s, {produced} produced");
    assert!(
        produced < read + 1000,
        "{produced} chunks produced, {read} read"
    );
    drop(server.runtime);
}

#[test]
fn the_binary_streams_and_exits_cleanly_on_sigterm() {
    let server = start_server(0, 1, Behaviour::new(pendulum()));
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_gait-actor"))
        .args(["--learner", &format!("http://127.0.0.1:{}", server.port)])
        .args(["--envs", "2", "--name", "sigterm-test"])
        .env("GAIT_TOKEN", "from-env")
        .spawn()
        .unwrap();
    let seen = Arc::clone(&server.seen);
    wait_until("chunks from the binary", Duration::from_secs(60), || {
        seen.chunk_count() >= 10
    });
    assert_eq!(
        seen.authorization.lock().unwrap()[0].as_deref(),
        Some("Bearer from-env")
    );
    assert_eq!(seen.requests.lock().unwrap()[0], ("sigterm-test".into(), 2));
    let kill = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "the actor did not stop after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "exit status {status}");
    assert_eq!(seen.closed_streams.load(Ordering::SeqCst), 1);
    drop(server.runtime);
}

#[test]
fn unusable_options_are_errors() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let (_stop, stopped) = tokio::sync::watch::channel(false);
    for (url, ca, expected) in [
        ("https://127.0.0.1:1", None, "--ca-cert"),
        ("http://127.0.0.1:1", Some(b"pem".to_vec()), "not https"),
        ("not a url", None, "learner URL"),
    ] {
        let mut options = ActorOptions::new(url);
        options.tls.ca_certificate = ca;
        let error = runtime
            .block_on(gait_actor::run(options, stopped.clone()))
            .unwrap_err();
        assert!(format!("{error:#}").contains(expected), "{error:#}");
    }
    let mut options = ActorOptions::new("http://127.0.0.1:1");
    options.token = Some("line\nbreak".into());
    assert!(runtime.block_on(gait_actor::run(options, stopped)).is_err());
}

/// End to end on loopback: the actor's env steps/s on `walk_torque` with 2×256 tanh networks,
/// gzip and the (fake) learner included, as the learner counts them.
#[test]
#[ignore = "a measurement: run in release with --ignored --nocapture"]
fn walk_torque_end_to_end_steps_per_second() {
    let probe =
        sim_core::task::TaskEnv::new(&sim_core::task::load_scenario("walk_torque").unwrap())
            .unwrap();
    use sim_core::task::Environment;
    let (obs, act) = (
        probe.observation_size() as u32,
        probe.action_space().len() as u32,
    );
    let spec = ppo_spec("walk_torque", obs, act, &[256, 256], 16, 64);
    let server = start_server(0, 1, Behaviour::new(spec));
    let actor = start_actor(ActorOptions::new(format!(
        "http://127.0.0.1:{}",
        server.port
    )));
    let seen = Arc::clone(&server.seen);
    wait_until("the first chunks", Duration::from_secs(60), || {
        seen.chunk_count() > 0
    });
    let (start, chunks) = (Instant::now(), seen.chunk_count());
    std::thread::sleep(Duration::from_secs(10));
    let steps = (seen.chunk_count() - chunks) * 64;
    println!(
        "walk_torque 2x256, 16 envs, end to end: {:.0} env steps/s",
        steps as f64 / start.elapsed().as_secs_f64()
    );
    actor.stop(Duration::from_secs(20)).unwrap();
    drop(server.runtime);
}
