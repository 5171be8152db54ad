//! Auth that is safe by default, on a real learner: beyond loopback a learner without a token
//! refuses to start (unless told it may, with a warning); tokens come from files and the run
//! directory keeps only their digest; with a client CA, a client without a certificate is
//! refused during the TLS handshake while one with a certificate of the CA is served; and a
//! learner whose stdout closes keeps training and ends with its final checkpoint.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use gait_learner::checkpoint_store::CheckpointStore;
use gait_learner::session::{Session, StartOptions};
use gait_proto::PROTOCOL_VERSION;
use gait_proto::v1::RegisterRequest;
use gait_proto::v1::learner_client::LearnerClient;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Identity};

const TOKEN: &str = "auth-test-token";

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-auth-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A tiny pendulum PPO experiment with `experiment` lines of its own (listen, token, TLS).
fn config(dir: &Path, experiment: &str) -> PathBuf {
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        format!(
            "[experiment]\nscenario = \"pendulum\"\nenvs_per_actor = 2\nchunk_steps = 32\n\
             device = \"cpu\"\nprogress_interval_s = 0.2\ncheckpoint_every_seconds = 0.0\n\
             {experiment}\n[network]\nhidden = [8]\n\n[ppo]\nbatch_steps = 128\n\
             minibatch_size = 64\nepochs = 1\n"
        ),
    )
    .unwrap();
    path
}

/// The learner binary on `args`, with no token in its environment.
fn learner(args: &[&std::ffi::OsStr], stdout: Stdio) -> Child {
    Command::new(env!("CARGO_BIN_EXE_gait-learner"))
        .args(args)
        .env_remove("GAIT_TOKEN")
        .env_remove("GAIT_TOKEN_FILE")
        .env("RUST_LOG", "info")
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for `run/learner.addr`; panics with the learner's stderr when it exits first.
fn wait_listening(child: &mut Child, run: &Path) {
    let start = Instant::now();
    while !run.join("learner.addr").is_file() {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
            panic!("the learner exited ({status}):\n{stderr}");
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no learner.addr");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// SIGTERM, then the exit status and everything on stderr.
fn terminate(child: Child) -> (std::process::ExitStatus, String) {
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let output = child.wait_with_output().unwrap();
    (
        output.status,
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn beyond_loopback_without_a_token_the_learner_refuses_to_start_unless_allowed() {
    let dir = scratch("exposed");
    let config = config(&dir, "listen = \"0.0.0.0:0\"\n");
    let run = dir.join("run");
    let args = [config.as_os_str(), "--run-dir".as_ref(), run.as_os_str()];
    let output = learner(&args, Stdio::null()).wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{stderr}");
    assert!(
        stderr.contains("0.0.0.0:0")
            && stderr.contains("GAIT_TOKEN")
            && stderr.contains("token_file")
            && stderr.contains("allow_unauthenticated"),
        "the refusal names the address, how to set a token and the way out:\n{stderr}"
    );
    assert!(!run.exists(), "a refused start creates no run directory");

    let mut allowed = args.to_vec();
    allowed.push("--allow-unauthenticated".as_ref());
    let mut child = learner(&allowed, Stdio::null());
    wait_listening(&mut child, &run);
    let (status, stderr) = terminate(child);
    assert!(status.success(), "{stderr}");
    assert!(stderr.contains("INSECURE"), "a loud warning:\n{stderr}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// The certificates of `deploy/make-certs.sh` in `dir`; None when openssl is missing.
fn make_certs(dir: &Path) -> Option<PathBuf> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/make-certs.sh");
    let certs = dir.join("certs");
    let made = Command::new(script)
        .arg(&certs)
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    made.then_some(certs)
}

async fn register(channel: Channel) -> Result<u32, tonic::Status> {
    let mut client = LearnerClient::new(channel);
    let mut request = tonic::Request::new(RegisterRequest {
        actor_name: "auth".into(),
        requested_envs: 0,
        protocol_version: PROTOCOL_VERSION,
    });
    let bearer = format!("Bearer {TOKEN}").parse().unwrap();
    request.metadata_mut().insert("authorization", bearer);
    client.register(request).await.map(|r| r.into_inner().envs)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_a_client_ca_only_clients_with_a_certificate_of_it_are_served() {
    let dir = scratch("mtls");
    let Some(certs) = make_certs(&dir) else {
        eprintln!("skipped: no openssl command to make certificates");
        return;
    };
    std::fs::write(dir.join("token"), format!("{TOKEN}\n")).unwrap();
    let config = config(
        &dir,
        &format!(
            "listen = \"127.0.0.1:0\"\ntoken_file = \"token\"\ntls_cert = \"{0}/server.crt\"\n\
             tls_key = \"{0}/server.key\"\ntls_client_ca = \"{0}/ca.crt\"\n",
            certs.display()
        ),
    );
    let options = StartOptions {
        run_dir: Some(dir.join("run")),
        print_progress: false,
        ..StartOptions::new(&config)
    };
    let session = Session::start(options).await.unwrap();
    let url = format!("https://localhost:{}", session.address().port());
    let read = |name: &str| std::fs::read(certs.join(name)).unwrap();
    let trust = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(read("ca.crt")));
    let connect = |tls: ClientTlsConfig| {
        let url = url.clone();
        async move {
            Channel::from_shared(url)
                .unwrap()
                .tls_config(tls)
                .unwrap()
                .connect()
                .await
        }
    };
    // No client certificate: the handshake fails, or the first call does.
    let anonymous = match connect(trust.clone()).await {
        Ok(channel) => register(channel).await.is_err(),
        Err(_) => true,
    };
    assert!(anonymous, "a client without a certificate must be refused");
    let identity = Identity::from_pem(read("client.crt"), read("client.key"));
    let channel = connect(trust.identity(identity)).await.unwrap();
    assert_eq!(register(channel).await.unwrap(), 2);
    session.stopper().store(true, Ordering::Relaxed);
    session.wait().await.unwrap();
    // The run's config names the token file, never the token.
    let copy = std::fs::read_to_string(dir.join("run/config.toml")).unwrap();
    assert!(
        copy.contains("token_file") && !copy.contains(TOKEN),
        "{copy}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_token_in_the_config_stays_out_of_the_run_directory_and_the_resumed_run_still_checks_it() {
    let dir = scratch("redact");
    let config = config(
        &dir,
        &format!("listen = \"127.0.0.1:0\"\ntoken = \"{TOKEN}\"\n"),
    );
    let run = dir.join("run");
    let mut child = learner(
        &[config.as_os_str(), "--run-dir".as_ref(), run.as_os_str()],
        Stdio::null(),
    );
    wait_listening(&mut child, &run);
    let (status, stderr) = terminate(child);
    assert!(status.success(), "{stderr}");
    for entry in walk(&run) {
        let bytes = std::fs::read(&entry).unwrap();
        assert!(
            !bytes.windows(TOKEN.len()).any(|w| w == TOKEN.as_bytes()),
            "{} holds the token",
            entry.display()
        );
    }
    let copy = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(copy.contains("token_sha256"), "{copy}");
    // Resumed from the directory alone, the learner still requires the token.
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let session = runtime
        .block_on(Session::start(StartOptions {
            print_progress: false,
            ..StartOptions::new(&run)
        }))
        .unwrap();
    let url = format!("http://{}", session.address());
    let refused = runtime.block_on(async {
        let channel = Channel::from_shared(url).unwrap().connect().await.unwrap();
        LearnerClient::new(channel)
            .register(RegisterRequest {
                actor_name: "no token".into(),
                requested_envs: 0,
                protocol_version: PROTOCOL_VERSION,
            })
            .await
            .unwrap_err()
    });
    assert_eq!(refused.code(), tonic::Code::Unauthenticated);
    session.stopper().store(true, Ordering::Relaxed);
    runtime.block_on(session.wait()).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

/// Every file under `dir`.
fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(walk(&path));
        } else {
            files.push(path);
        }
    }
    files
}

#[test]
fn a_closed_stdout_ends_the_progress_lines_not_the_run() {
    let dir = scratch("stdout");
    let config = config(
        &dir,
        &format!("listen = \"127.0.0.1:0\"\ntoken = \"{TOKEN}\"\n"),
    );
    let run = dir.join("run");
    let mut child = learner(
        &[config.as_os_str(), "--run-dir".as_ref(), run.as_os_str()],
        Stdio::piped(),
    );
    // `gait-learner … | head -1`: one line read, then the pipe closed.
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.contains("listening on"), "{first}");
    // Several progress intervals (0.2 s) with nobody reading.
    std::thread::sleep(Duration::from_secs(2));
    assert!(child.try_wait().unwrap().is_none(), "the learner runs on");
    let (status, stderr) = terminate(child);
    assert!(status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("no more progress lines"), "{stderr}");
    let store = CheckpointStore::new(run.join("checkpoints"), 3);
    assert_eq!(store.complete().unwrap().len(), 1, "the final checkpoint");
    std::fs::remove_dir_all(dir).unwrap();
}
