//! The docker-compose deployment on real containers, with faults injected (the deploy issue's
//! five checks). It builds the images with `deploy/build_images.sh`, starts
//! `deploy/docker-compose.yml` as its own compose project (a small, quickly checkpointing
//! variant of the torque walk, mounted over the default config; host ports picked free), and
//! watches the learner from the host with `gait status --json` on the published port:
//!
//! 1. actors started before the learner wait, and join when it comes up;
//! 2. with 3 actors the policy version and the sample count rise; `gait eval` from the host
//!    returns gait measures, and the Prometheus port answers;
//! 3. `docker kill` of an actor: training goes on with the others and the learner logs no
//!    error; `docker-compose up` brings it back and it rejoins. Docker counts `docker kill` as a
//!    deliberate stop, which no restart policy overrides (measured on Docker 28), so the restart
//!    policy is shown on a crash: a SIGKILL of an actor's process from the host, as the OOM
//!    killer would send, and the actor comes back by itself;
//! 4. `docker kill` of the learner and a restart: it resumes from its newest checkpoint on the
//!    volume (version not reset) and the actors reconnect by themselves;
//! 5. an actor cut off the network for 30 s (`docker network disconnect`): the learner drops
//!    its broken stream and counts it; reconnected, the actor rejoins.
//!
//! Needs Docker Engine and docker-compose. Where there are none, set
//! `GAIT_SKIP_CONTAINER_TESTS=1` to skip it (it says so); otherwise a missing docker fails.

mod common;

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The token of the test's learner and actors.
const TOKEN: &str = "container-test-token";

/// The experiment the test runs: the torque walk of `configs/walk_torque_ppo.toml` with small
/// networks and batches, so that a 2-core machine publishes a policy every few seconds and
/// checkpoints every other update.
const EXPERIMENT: &str = r#"
[experiment]
scenario = "walk_torque"
algorithm = "ppo"
seed = 7
envs_per_actor = 4
chunk_steps = 64
budget_seconds = 1200.0
checkpoint_every_updates = 2
keep_checkpoints = 3

[network]
hidden = [64, 64]

[ppo]
batch_steps = 768
minibatch_size = 256
epochs = 2
max_policy_lag = 4
"#;

/// The experiment's name (its config's file stem) and so its run directory on the volume.
const EXPERIMENT_NAME: &str = "container_test";

/// One compose project of the test, taken down (volume included) when dropped.
struct Project {
    name: String,
    dir: PathBuf,
    port: u16,
    metrics_port: u16,
}

impl Project {
    fn new() -> Self {
        let name = format!("gait-rl-test-{}", std::process::id());
        let dir = std::env::temp_dir().join(&name);
        std::fs::create_dir_all(&dir).unwrap();
        let config = dir.join(format!("{EXPERIMENT_NAME}.toml"));
        std::fs::write(&config, EXPERIMENT).unwrap();
        std::fs::write(
            dir.join("override.yml"),
            format!(
                "services:\n  learner:\n    volumes:\n      - {}:/etc/gait-rl/configs/{EXPERIMENT_NAME}.toml:ro\n",
                config.display()
            ),
        )
        .unwrap();
        Self {
            name,
            dir,
            port: free_port(),
            metrics_port: free_port(),
        }
    }

    /// `docker-compose` on this project with `args`; panics with its output on failure.
    fn compose(&self, args: &[&str]) -> String {
        let output = Command::new("docker-compose")
            .arg("-f")
            .arg(common::repo_root().join("deploy/docker-compose.yml"))
            .arg("-f")
            .arg(self.dir.join("override.yml"))
            .args(["-p", &self.name])
            .args(args)
            .env("GAIT_CONFIG", EXPERIMENT_NAME)
            .env("GAIT_TOKEN", TOKEN)
            .env("GAIT_PORT", self.port.to_string())
            .env("GAIT_METRICS_PORT", self.metrics_port.to_string())
            .output()
            .expect("docker-compose runs");
        checked("docker-compose", args, output)
    }

    /// The container ids of `service`.
    fn containers(&self, service: &str) -> Vec<String> {
        self.compose(&["ps", "-q", service])
            .lines()
            .map(str::to_string)
            .filter(|l| !l.is_empty())
            .collect()
    }

    fn learner_url(&self) -> String {
        format!("http://127.0.0.1:{}", self.port)
    }

    /// The learner's status from the host, or `None` while it does not answer.
    fn status(&self) -> Option<serde_json::Value> {
        let output = Command::new(common::gait())
            .args(["status", "--json", "--learner", &self.learner_url()])
            .env("GAIT_TOKEN", TOKEN)
            .output()
            .expect("gait runs");
        if !output.status.success() {
            return None;
        }
        serde_json::from_slice(&output.stdout).ok()
    }

    /// A number of the status (0 while the learner does not answer).
    fn number(&self, field: &str) -> u64 {
        self.status().and_then(|s| s[field].as_u64()).unwrap_or(0)
    }

    /// Waits until the status satisfies `condition`; panics after `limit` with the last one.
    fn wait_status(
        &self,
        what: &str,
        limit: Duration,
        condition: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let start = Instant::now();
        let mut last = None;
        loop {
            if let Some(status) = self.status() {
                if condition(&status) {
                    eprintln!(
                        "   {what} after {:.1} s: version {}, {} env steps, {} actors streaming, \
                         {} registrations, {} broken streams, {} rejected",
                        start.elapsed().as_secs_f64(),
                        status["policy_version"],
                        status["env_steps"],
                        status["actors"],
                        status["registrations"],
                        status["broken_streams"],
                        status["rejected_chunks"],
                    );
                    return status;
                }
                last = Some(status);
            }
            assert!(
                start.elapsed() < limit,
                "timed out after {limit:?} waiting for {what}; last status: {last:?}\nlearner log:\n{}",
                self.logs("learner")
            );
            std::thread::sleep(Duration::from_secs(1));
        }
    }

    fn logs(&self, service: &str) -> String {
        let output = Command::new("docker-compose")
            .arg("-f")
            .arg(common::repo_root().join("deploy/docker-compose.yml"))
            .args(["-p", &self.name, "logs", "--no-color", service])
            .output()
            .expect("docker-compose runs");
        String::from_utf8_lossy(&output.stdout).into_owned()
    }

    /// The versions of the complete checkpoints on the volume, read through `learner` (a
    /// container, running or not) as `docker cp` streams them: a tar, listed by `tar -t`.
    /// `None` when the archive was torn: `docker cp` of a running learner races its checkpoint
    /// writer (a `.tmp-*` directory renamed while it streams), so the caller polls again.
    fn checkpoints(&self, learner: &str) -> Option<Vec<u64>> {
        let source = format!("{learner}:/runs/{EXPERIMENT_NAME}/checkpoints");
        let archive = Command::new("docker")
            .args(["cp", &source, "-"])
            .output()
            .expect("docker runs");
        if !archive.status.success() {
            return Some(Vec::new()); // no checkpoint directory yet
        }
        let mut tar = Command::new("tar")
            .arg("-t")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("tar runs");
        tar.stdin
            .take()
            .unwrap()
            .write_all(&archive.stdout)
            .unwrap();
        let listed = tar.wait_with_output().unwrap();
        if !listed.status.success() {
            eprintln!(
                "   a torn checkpoint archive (tar: {}); reading it again",
                String::from_utf8_lossy(&listed.stderr).trim()
            );
            return None;
        }
        let listing = String::from_utf8_lossy(&listed.stdout);
        // A checkpoint is complete once its state file is in place.
        let mut versions: Vec<u64> = listing
            .lines()
            .filter_map(|name| {
                let rest = name.strip_prefix("checkpoints/")?;
                let (version, file) = rest.split_once('/')?;
                (file == "learner_state.json" && version.len() == 12)
                    .then(|| version.parse().ok())
                    .flatten()
            })
            .collect();
        versions.sort_unstable();
        Some(versions)
    }
}

impl Drop for Project {
    fn drop(&mut self) {
        if std::env::var_os("GAIT_KEEP_CONTAINERS").is_none() {
            let _ = Command::new("docker-compose")
                .arg("-f")
                .arg(common::repo_root().join("deploy/docker-compose.yml"))
                .args([
                    "-p",
                    &self.name,
                    "down",
                    "-v",
                    "--remove-orphans",
                    "-t",
                    "5",
                ])
                .output();
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A command's standard output, or a panic with everything it printed.
fn checked(program: &str, args: &[&str], output: Output) -> String {
    assert!(
        output.status.success(),
        "{program} {args:?} failed ({}):\n{}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn docker(args: &[&str]) -> String {
    let output = Command::new("docker")
        .args(args)
        .output()
        .expect("docker runs");
    checked("docker", args, output)
}

/// A field of `docker inspect` of `container` (a Go template such as `{{.RestartCount}}`).
fn inspect(container: &str, template: &str) -> String {
    docker(&["inspect", "-f", template, container])
        .trim()
        .to_string()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Waits until `condition` holds, polling each second; panics with `what` after `limit`.
fn wait_for(what: &str, limit: Duration, mut condition: impl FnMut() -> bool) {
    let start = Instant::now();
    while !condition() {
        assert!(
            start.elapsed() < limit,
            "timed out after {limit:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// Whether docker and docker-compose answer; `false` only when skipping was asked for.
fn docker_available() -> bool {
    let works = |program: &str, arg: &str| {
        Command::new(program)
            .arg(arg)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    let present = works("docker", "info") && works("docker-compose", "version");
    if !present {
        assert!(
            std::env::var_os("GAIT_SKIP_CONTAINER_TESTS").is_some(),
            "the container tests need Docker Engine and docker-compose (`docker info` and \
             `docker-compose version` must work); set GAIT_SKIP_CONTAINER_TESTS=1 to skip them"
        );
        eprintln!("SKIPPED: no docker here and GAIT_SKIP_CONTAINER_TESTS is set");
    }
    present
}

/// Error lines of a log (tracing's level column).
fn errors(log: &str) -> Vec<&str> {
    log.lines().filter(|l| l.contains(" ERROR ")).collect()
}

/// Prints how long a phase took.
struct Phase(&'static str, Instant);

impl Phase {
    fn start(name: &'static str) -> Self {
        eprintln!("-- {name}");
        Self(name, Instant::now())
    }
}

impl Drop for Phase {
    fn drop(&mut self) {
        eprintln!("   {} took {:.1} s", self.0, self.1.elapsed().as_secs_f64());
    }
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "one scripted fault scenario on real containers, read top to bottom"
)]
fn compose_deployment_trains_and_survives_faults() {
    if !docker_available() {
        return;
    }
    let suite = Instant::now();
    {
        let _phase = Phase::start("building the images (deploy/build_images.sh)");
        let output = Command::new(common::repo_root().join("deploy/build_images.sh"))
            .output()
            .expect("build_images.sh runs");
        eprint!("{}", checked("deploy/build_images.sh", &[], output));
    }
    let project = Project::new();
    let url = project.learner_url();

    // 5 first: actors that start before the learner wait for it.
    {
        let _phase = Phase::start("actors started before the learner");
        project.compose(&["up", "-d", "--no-deps", "--scale", "actor=3", "actor"]);
        std::thread::sleep(Duration::from_secs(8));
        let actors = project.containers("actor");
        assert_eq!(actors.len(), 3, "three actor containers");
        for actor in &actors {
            assert_eq!(
                inspect(actor, "{{.State.Status}}"),
                "running",
                "actor {actor} waits"
            );
            assert_eq!(
                inspect(actor, "{{.RestartCount}}"),
                "0",
                "actor {actor} did not crash"
            );
        }
        project.compose(&["up", "-d", "--scale", "actor=3"]);
        project.wait_status("3 actors streaming", Duration::from_secs(180), |s| {
            s["actors"] == 3 && s["registrations"].as_u64() >= Some(3)
        });
    }

    // 1: training makes progress; evaluation from the host works.
    {
        let _phase = Phase::start("training with 3 actors; gait eval from the host");
        let first = project.wait_status("policy version 2", Duration::from_secs(180), |s| {
            s["policy_version"].as_u64() >= Some(2)
        });
        let (version, steps) = (
            first["policy_version"].as_u64(),
            first["env_steps"].as_u64(),
        );
        project.wait_status(
            "version and samples rising",
            Duration::from_secs(120),
            |s| s["policy_version"].as_u64() > version && s["env_steps"].as_u64() > steps,
        );
        let eval = Command::new(common::gait())
            .args([
                "eval",
                "--learner",
                &url,
                "--episodes",
                "1",
                "--duration",
                "2",
            ])
            .env("GAIT_TOKEN", TOKEN)
            .output()
            .expect("gait eval runs");
        let report = checked("gait eval", &[], eval);
        assert!(
            report.contains("RMSE") && report.contains("verdict: "),
            "gait eval prints joint RMSE and the scenario criterion's verdict:\n{report}"
        );
        eprintln!("   gait eval from the host:\n{report}");
        let metrics = http_get(project.metrics_port, "/metrics");
        assert!(
            metrics.contains("gait_policy_version"),
            "the published metrics port serves Prometheus text:\n{metrics}"
        );
    }

    // 2: one actor killed; then one crashed.
    {
        let _phase = Phase::start("docker kill of an actor; a crashed actor");
        let actors = project.containers("actor");
        docker(&["kill", &actors[0]]);
        let version = project.number("policy_version");
        project.wait_status("training on with 2 actors", Duration::from_secs(120), |s| {
            s["actors"] == 2
                && s["policy_version"].as_u64() > Some(version + 1)
                && s["broken_streams"].as_u64() >= Some(1)
        });
        let learner = &project.containers("learner")[0];
        assert_eq!(inspect(learner, "{{.State.Status}}"), "running");
        assert_eq!(errors(&project.logs("learner")), Vec::<&str>::new());

        let registered = project.number("registrations");
        project.compose(&["up", "-d", "--scale", "actor=3"]);
        project.wait_status("the killed actor rejoined", Duration::from_secs(120), |s| {
            s["actors"] == 3 && s["registrations"].as_u64() > Some(registered)
        });

        let crashed = &actors[1];
        let pid = inspect(crashed, "{{.State.Pid}}");
        let registered = project.number("registrations");
        let status = Command::new("kill").args(["-9", &pid]).status().unwrap();
        assert!(status.success(), "kill -9 of the actor's process {pid}");
        wait_for(
            "the restart policy restarting the actor",
            Duration::from_secs(60),
            || {
                inspect(crashed, "{{.RestartCount}}") != "0"
                    && inspect(crashed, "{{.State.Status}}") == "running"
            },
        );
        project.wait_status(
            "the crashed actor rejoined",
            Duration::from_secs(120),
            |s| s["actors"] == 3 && s["registrations"].as_u64() > Some(registered),
        );
    }

    // 3: the learner killed and restarted resumes from its checkpoint on the volume.
    {
        let _phase = Phase::start("docker kill of the learner; restart from the volume");
        let learner = project.containers("learner")[0].clone();
        let mut checkpoints = Vec::new();
        wait_for(
            "a checkpoint on the volume",
            Duration::from_secs(120),
            || {
                project.checkpoints(&learner).is_some_and(|versions| {
                    checkpoints = versions;
                    checkpoints.last().is_some_and(|&v| v >= 2)
                })
            },
        );
        docker(&["kill", &learner]);
        let newest = *project
            .checkpoints_after_kill(&learner, &checkpoints)
            .last()
            .unwrap();
        eprintln!("   learner killed; newest complete checkpoint on the volume: version {newest}");
        project.compose(&["up", "-d", "--scale", "actor=3"]);
        let resumed = project.wait_status("the learner back", Duration::from_secs(180), |_| true);
        assert!(
            resumed["policy_version"].as_u64() >= Some(newest),
            "the version resumes from checkpoint {newest}, not 0: {resumed}"
        );
        assert!(
            project.logs("learner").contains("resumed from"),
            "the learner says it resumed"
        );
        project.wait_status("the actors reconnected", Duration::from_secs(180), |s| {
            s["actors"] == 3 && s["policy_version"].as_u64() > Some(newest)
        });
    }

    // 4: an actor cut off the network for 30 s.
    {
        let _phase = Phase::start("an actor off the network for 30 s");
        let actor = project.containers("actor")[2].clone();
        let network = inspect(
            &actor,
            "{{range $name, $_ := .NetworkSettings.Networks}}{{$name}}{{end}}",
        );
        let broken = project.number("broken_streams");
        docker(&["network", "disconnect", &network, &actor]);
        std::thread::sleep(Duration::from_secs(30));
        let during = project.status().expect("the learner answers");
        docker(&["network", "connect", &network, &actor]);
        assert!(
            during["broken_streams"].as_u64() > Some(broken),
            "within 30 s the learner dropped the cut-off actor's stream and counted it: {during}"
        );
        let registered = during["registrations"].as_u64().unwrap_or(0);
        project.wait_status(
            "the actor back on the network rejoined",
            Duration::from_secs(120),
            |s| s["actors"] == 3 && s["registrations"].as_u64() > Some(registered),
        );
        assert_eq!(errors(&project.logs("learner")), Vec::<&str>::new());
    }
    eprintln!(
        "container suite: {:.0} s in all",
        suite.elapsed().as_secs_f64()
    );
}

impl Project {
    /// The checkpoints once the learner is down: read from the stopped container (its volume).
    fn checkpoints_after_kill(&self, learner: &str, before: &[u64]) -> Vec<u64> {
        wait_for("the learner stopped", Duration::from_secs(30), || {
            inspect(learner, "{{.State.Status}}") != "running"
        });
        let after = self
            .checkpoints(learner)
            .expect("a stopped learner's checkpoints list whole");
        assert!(
            after.len() >= before.len().min(1),
            "checkpoints survive the kill: before {before:?}, after {after:?}"
        );
        after
    }
}

/// The body of `GET path` on 127.0.0.1:`port` (HTTP/1.0, for the metrics endpoint).
fn http_get(port: u16, path: &str) -> String {
    use std::io::Read;
    let mut stream = std::net::TcpStream::connect(("127.0.0.1", port)).expect("metrics port");
    write!(stream, "GET {path} HTTP/1.0\r\nHost: localhost\r\n\r\n").unwrap();
    let mut response = String::new();
    stream.read_to_string(&mut response).unwrap();
    response
}
