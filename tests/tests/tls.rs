//! TLS end to end with the certificates of `deploy/make-certs.sh` and the real binaries: a
//! learner that requires client certificates (`--tls-client-ca`), a `gait-actor` that trusts
//! the local CA and presents the client certificate, and `gait status --ca-cert
//! --client-cert` from outside, which sees the actor's samples arrive; without the client
//! certificate `gait status` is refused. Needs the `openssl` command (as make-certs.sh does);
//! where it is missing the test says so and passes.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const TOKEN: &str = "tls-test-token";

/// A binary built beside `gait`.
fn sibling(name: &str) -> PathBuf {
    common::gait().with_file_name(name)
}

/// A child process that is killed when dropped (a failed assertion leaves nothing running).
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `gait status --json` against `url` with `tls` flags; the output.
fn status(url: &str, tls: &[String]) -> Output {
    Command::new(common::gait())
        .args(["status", "--json", "--learner", url])
        .args(tls)
        .env("GAIT_TOKEN", TOKEN)
        .output()
        .expect("gait runs")
}

#[test]
fn actors_and_gait_status_reach_a_mutual_tls_learner_with_the_generated_ca() {
    let dir = common::scratch("tls");
    let certs = dir.join("certs");
    let made = Command::new(common::repo_root().join("deploy/make-certs.sh"))
        .arg(&certs)
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        eprintln!("SKIPPED: deploy/make-certs.sh failed (no openssl?)");
        return;
    }
    let cert = |name: &str| certs.join(name).display().to_string();
    let (learner, address) = start_learner(&dir, &certs);
    let url = format!("https://localhost:{}", address.rsplit(':').next().unwrap());
    let _actor = start_actor(&dir, &certs, &url);
    let tls = [
        "--ca-cert".to_string(),
        cert("ca.crt"),
        "--client-cert".into(),
        cert("client.crt"),
        "--client-key".into(),
        cert("client.key"),
    ];
    let start = Instant::now();
    let seen = loop {
        let output = status(&url, &tls);
        if output.status.success() {
            let status: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
            if status["env_steps"].as_u64() > Some(0) {
                break status;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "no samples from the actor over TLS; last gait status: {}{}\nactor log:\n{}",
            common::stdout(&output),
            common::stderr(&output),
            std::fs::read_to_string(dir.join("actor.log")).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(500));
    };
    assert_eq!(seen["health"], "SERVING", "{seen}");

    // Only the CA, no client certificate: refused.
    let anonymous = status(&url, &tls[..2]);
    assert!(
        !anonymous.status.success(),
        "{}",
        common::stdout(&anonymous)
    );
    // Plain http to the TLS port: refused.
    let plain = status(&format!("http://{address}"), &[]);
    assert!(!plain.status.success());
    for output in [&anonymous, &plain] {
        assert!(!common::stderr(output).contains("panicked"));
    }
    drop(learner);
    let _ = std::fs::remove_dir_all(dir);
}

/// The learner binary requiring client certificates of the CA in `certs`, with its address.
fn start_learner(dir: &Path, certs: &Path) -> (Running, String) {
    let cert = |name: &str| certs.join(name).display().to_string();
    let config = dir.join("tls.toml");
    std::fs::write(
        &config,
        "[experiment]\nscenario = \"pendulum\"\nenvs_per_actor = 2\nchunk_steps = 32\n\
         device = \"cpu\"\n\n[network]\nhidden = [8]\n\n[ppo]\nbatch_steps = 128\n\
         minibatch_size = 64\nepochs = 1\n",
    )
    .unwrap();
    let run = dir.join("run");
    let learner = Running(
        Command::new(sibling("gait-learner"))
            .arg(&config)
            .arg("--run-dir")
            .arg(&run)
            .args(["--listen", "127.0.0.1:0", "--quiet"])
            .args([
                "--tls-cert",
                &cert("server.crt"),
                "--tls-key",
                &cert("server.key"),
            ])
            .args(["--tls-client-ca", &cert("ca.crt")])
            .env("GAIT_TOKEN", TOKEN)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join("learner.log")).unwrap())
            .spawn()
            .unwrap(),
    );
    let address = wait_for_address(&run, &dir.join("learner.log"));
    (learner, address)
}

/// A `gait-actor` on `url` trusting the CA in `certs` and presenting its client certificate.
fn start_actor(dir: &Path, certs: &Path, url: &str) -> Running {
    let cert = |name: &str| certs.join(name).display().to_string();
    Running(
        Command::new(sibling("gait-actor"))
            .args(["--learner", url, "--name", "tls-actor"])
            .args(["--ca-cert", &cert("ca.crt")])
            .args(["--client-cert", &cert("client.crt")])
            .args(["--client-key", &cert("client.key")])
            .env("GAIT_TOKEN", TOKEN)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join("actor.log")).unwrap())
            .spawn()
            .unwrap(),
    )
}

/// The address the learner writes to its run directory.
fn wait_for_address(run: &Path, log: &Path) -> String {
    let start = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(run.join("learner.addr"))
            && !text.trim().is_empty()
        {
            return text.trim().to_string();
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the learner did not start:\n{}",
            std::fs::read_to_string(log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}
