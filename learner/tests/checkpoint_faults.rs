//! Disk faults and damaged checkpoints on a running learner, with a real actor over gRPC
//! (`gait_actor::client::run`): a checkpoint write that fails mid-run (the checkpoints
//! directory replaced by a regular file, which stops root too, unlike a read-only mode) is
//! counted and training goes on, and once the fault is gone the next checkpoint is complete and
//! resumes; a metrics file that cannot be written (`/dev/full`, a full disk for root too) is
//! counted and training goes on; a newest checkpoint that is corrupt or holds a NaN is never
//! resumed, the previous one is.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use gait_actor::client::ActorOptions;
use gait_learner::checkpoint_store::{CheckpointStore, TrainingState};
use gait_learner::session::{Session, StartOptions};
use gait_proto::manifest::{self, Manifest};
use gait_proto::v1::learner_client::LearnerClient;
use gait_proto::v1::{Status, StatusRequest};
use tokio::sync::watch;
use tonic::transport::Channel;

const TOKEN: &str = "test-token";

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-faults-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A tiny pendulum PPO experiment (2 × 16 network, 256-step batches), checkpointing after
/// every update, on free ports.
fn tiny_config(dir: &Path, extra_experiment: &str) -> PathBuf {
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        format!(
            "[experiment]\nscenario = \"pendulum\"\nalgorithm = \"ppo\"\nenvs_per_actor = 4\n\
             chunk_steps = 32\nlisten = \"127.0.0.1:0\"\nmetrics_listen = \"127.0.0.1:0\"\n\
             device = \"cpu\"\ntoken = \"{TOKEN}\"\nprogress_interval_s = 0.25\n\
             checkpoint_every_seconds = 0.0\ncheckpoint_every_updates = 1\n\
             keep_checkpoints = 3\n{extra_experiment}\n\
             [network]\nhidden = [16, 16]\n\n[ppo]\nbatch_steps = 256\nminibatch_size = 64\n\
             epochs = 2\nmax_policy_lag = 8\n"
        ),
    )
    .unwrap();
    path
}

fn options(target: &Path) -> StartOptions {
    StartOptions {
        print_progress: false,
        ..StartOptions::new(target)
    }
}

/// The real actor against `address` until the sender is set to true.
fn spawn_actor(address: SocketAddr) -> (watch::Sender<bool>, tokio::task::JoinHandle<()>) {
    let (stop, shutdown) = watch::channel(false);
    let options = ActorOptions {
        token: Some(TOKEN.into()),
        ..ActorOptions::new(format!("http://{address}"))
    };
    let task = tokio::spawn(async move {
        gait_actor::client::run(options, shutdown).await.unwrap();
    });
    (stop, task)
}

async fn stop_actor(actor: (watch::Sender<bool>, tokio::task::JoinHandle<()>)) {
    actor.0.send_replace(true);
    tokio::time::timeout(Duration::from_secs(30), actor.1)
        .await
        .expect("the actor stops")
        .unwrap();
}

type Client = LearnerClient<tonic::service::interceptor::InterceptedService<Channel, Bearer>>;

#[derive(Clone)]
struct Bearer;

impl tonic::service::Interceptor for Bearer {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        request
            .metadata_mut()
            .insert("authorization", format!("Bearer {TOKEN}").parse().unwrap());
        Ok(request)
    }
}

async fn client(address: SocketAddr) -> Client {
    let channel = Channel::from_shared(format!("http://{address}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    LearnerClient::with_interceptor(channel, Bearer)
}

/// Polls `GetStatus` until `done` holds (panics after a minute).
async fn wait_for(client: &mut Client, what: &str, done: impl Fn(&Status) -> bool) -> Status {
    let start = Instant::now();
    loop {
        let status = client
            .get_status(StatusRequest {})
            .await
            .unwrap()
            .into_inner();
        if done(&status) {
            return status;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}: {status:?}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The newest checkpoint version under its final name in `checkpoints`, read without touching
/// anything (the learner may be writing).
fn newest_on_disk(checkpoints: &Path) -> Option<u64> {
    std::fs::read_dir(checkpoints)
        .ok()?
        .filter_map(Result::ok)
        .filter_map(|e| {
            let name = e.file_name().to_str()?.to_string();
            (name.len() == 12).then(|| name.parse::<u64>().ok())?
        })
        .max()
}

/// `GET /metrics` of the Prometheus endpoint: the value of `name`.
async fn prometheus(address: SocketAddr, name: &str) -> f64 {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut socket = tokio::net::TcpStream::connect(address).await.unwrap();
    socket
        .write_all(b"GET /metrics HTTP/1.1\r\nHost: test\r\n\r\n")
        .await
        .unwrap();
    let mut text = String::new();
    socket.read_to_string(&mut text).await.unwrap();
    text.lines()
        .find_map(|line| line.strip_prefix(&format!("gait_{name} ")))
        .unwrap_or_else(|| panic!("no gait_{name} in\n{text}"))
        .parse()
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_checkpoint_write_failing_mid_run_is_counted_and_training_goes_on() {
    let dir = scratch("checkpoint-write");
    let config = tiny_config(&dir, "");
    let run = dir.join("run");
    let session = Session::start(StartOptions {
        run_dir: Some(run.clone()),
        ..options(&config)
    })
    .await
    .unwrap();
    let actor = spawn_actor(session.address());
    let mut client = client(session.address()).await;
    let checkpoints = run.join("checkpoints");
    let start = Instant::now();
    while newest_on_disk(&checkpoints).is_none() {
        assert!(start.elapsed() < Duration::from_secs(60), "no checkpoint");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    // The fault: the checkpoints directory becomes a regular file.
    let away = run.join("checkpoints.away");
    std::fs::rename(&checkpoints, &away).unwrap();
    std::fs::write(&checkpoints, b"not a directory").unwrap();
    let faulty = wait_for(&mut client, "a failed checkpoint", |s| {
        s.checkpoint_write_failures >= 1
    })
    .await;
    let during = wait_for(&mut client, "training on through the fault", |s| {
        s.updates >= faulty.updates + 2 && s.checkpoint_write_failures >= 2
    })
    .await;
    let metrics = session.metrics_address().unwrap();
    assert!(prometheus(metrics, "checkpoint_write_failures_total").await >= 2.0);
    assert_eq!(during.refused_checkpoints, 0);

    // The fault removed: the next checkpoint is written, complete.
    std::fs::remove_file(&checkpoints).unwrap();
    std::fs::rename(&away, &checkpoints).unwrap();
    let repaired = wait_for(&mut client, "updates after the repair", |s| {
        s.updates >= during.updates + 2
    })
    .await;
    stop_actor(actor).await;
    session
        .stopper()
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let outcome = session.wait().await.unwrap();
    assert!(outcome.state.version >= repaired.updates);
    assert!(outcome.checkpoint.is_dir());
    let store = CheckpointStore::new(checkpoints.clone(), 3);
    let newest = store.complete().unwrap().remove(0);
    assert_eq!(newest.path, outcome.checkpoint);
    assert!(newest.state.version > during.updates, "{:?}", newest.state);

    // It resumes.
    let session = Session::start(options(&run)).await.unwrap();
    assert_eq!(session.resumed_from(), Some(newest.path.as_path()));
    session
        .stopper()
        .store(true, std::sync::atomic::Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_metrics_file_that_cannot_be_written_is_counted_and_training_goes_on() {
    let dir = scratch("metrics-write");
    let config = tiny_config(&dir, "");
    let run = dir.join("run");
    // A run directory, then its metrics.jsonl made a full disk before the learner resumes.
    let session = Session::start(StartOptions {
        run_dir: Some(run.clone()),
        ..options(&config)
    })
    .await
    .unwrap();
    session
        .stopper()
        .store(true, std::sync::atomic::Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_file(run.join("metrics.jsonl")).unwrap();
    std::os::unix::fs::symlink("/dev/full", run.join("metrics.jsonl")).unwrap();
    let rows_before = std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .count();

    let session = Session::start(options(&run)).await.unwrap();
    let actor = spawn_actor(session.address());
    let mut client = client(session.address()).await;
    let status = wait_for(&mut client, "failed metrics lines and updates", |s| {
        s.metrics_write_failures >= 2 && s.updates >= 3
    })
    .await;
    assert_eq!(status.checkpoint_write_failures, 0);
    let metrics = session.metrics_address().unwrap();
    assert!(prometheus(metrics, "metrics_write_failures_total").await >= 2.0);
    stop_actor(actor).await;
    session
        .stopper()
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let outcome = session.wait().await.unwrap();
    assert!(outcome.checkpoint.is_dir());
    // The CSV, on a working disk, kept its rows.
    let rows = std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(rows >= rows_before + 2, "{rows_before} → {rows} rows");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Writes a NaN into the first element of tensor `name` of `dir/file`, then renews the
/// checkpoint's manifest so that its checksums hold: what a learner without the finite check
/// would have written after its policy diverged.
fn poison_with_valid_checksums(dir: &Path, file: &str, name: &str) {
    let tensors = tch::Tensor::read_safetensors(dir.join(file)).unwrap();
    let (_, tensor) = tensors.iter().find(|(n, _)| n == name).unwrap();
    let _ = tensor.flatten(0, -1).get(0).fill_(f64::NAN);
    tch::Tensor::write_safetensors(&tensors, dir.join(file)).unwrap();
    let verified = manifest::verify(dir).unwrap_err();
    assert!(verified.path.ends_with(file), "{verified}");
    let mut state: TrainingState =
        serde_json::from_slice(&std::fs::read(dir.join(manifest::STATE_FILE)).unwrap()).unwrap();
    state.manifest = Manifest::of(dir).unwrap();
    manifest::write_state(dir, &serde_json::to_vec_pretty(&state).unwrap()).unwrap();
    manifest::verify(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_corrupt_or_non_finite_newest_checkpoint_is_never_resumed_the_previous_is() {
    let dir = scratch("resume-previous");
    let config = tiny_config(&dir, "budget_env_steps = 1500\n");
    let run = dir.join("run");
    let session = Session::start(StartOptions {
        run_dir: Some(run.clone()),
        ..options(&config)
    })
    .await
    .unwrap();
    let actor = spawn_actor(session.address());
    let outcome = session.wait().await.unwrap();
    stop_actor(actor).await;
    let store = CheckpointStore::new(run.join("checkpoints"), 3);
    let complete = store.complete().unwrap();
    assert_eq!(complete.len(), 3, "{complete:?}");
    assert_eq!(complete[0].path, outcome.checkpoint);
    let aside = |c: &gait_learner::checkpoint_store::Checkpoint| {
        run.join("checkpoints").join(format!(
            ".corrupt-{}",
            c.path.file_name().unwrap().to_string_lossy()
        ))
    };

    // One flipped byte in the newest's normaliser: its checksum fails.
    let normalizer = complete[0].path.join("normalizer.safetensors");
    let mut bytes = std::fs::read(&normalizer).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x04;
    std::fs::write(&normalizer, bytes).unwrap();
    let session = Session::start(options(&run)).await.unwrap();
    assert_eq!(session.resumed_from(), Some(complete[1].path.as_path()));
    assert!(aside(&complete[0]).is_dir());
    session
        .stopper()
        .store(true, std::sync::atomic::Ordering::Relaxed);
    session.wait().await.unwrap();

    // A NaN in the (now) newest's policy weights, its checksums renewed: never resumed.
    poison_with_valid_checksums(&complete[1].path, "policy.safetensors", "layers.0.weight");
    let session = Session::start(options(&run)).await.unwrap();
    assert_eq!(session.resumed_from(), Some(complete[2].path.as_path()));
    assert!(aside(&complete[1]).is_dir());
    session
        .stopper()
        .store(true, std::sync::atomic::Ordering::Relaxed);
    session.wait().await.unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}
