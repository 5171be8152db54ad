//! `gait train | head -1` with the real processes: the reader of gait's standard output goes
//! away after one line. No process may panic; the learner writes its final checkpoint, the
//! learner and the actor stop, and `gait train` exits with failure (the run was cut short).

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn a_closed_stdout_cuts_the_run_with_a_final_checkpoint_and_a_failure_exit() {
    let dir = common::scratch("pipe");
    let config = dir.join("pipe.toml");
    std::fs::write(
        &config,
        "[experiment]\nscenario = \"pendulum\"\nenvs_per_actor = 2\nchunk_steps = 32\n\
         device = \"cpu\"\nprogress_interval_s = 0.2\ncheckpoint_every_seconds = 0.0\n\n\
         [network]\nhidden = [8]\n\n[ppo]\nbatch_steps = 128\nminibatch_size = 64\nepochs = 1\n",
    )
    .unwrap();
    let run = dir.join("run");
    let log = dir.join("stderr.log");
    let mut gait = Command::new(common::gait())
        .arg("train")
        .arg(&config)
        .args(["--actors", "1", "--budget", "10m", "--run-dir"])
        .arg(&run)
        .env_remove("GAIT_TOKEN")
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(gait.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(
        first.starts_with("gait-learner:") || first.starts_with("gait train:"),
        "{first}"
    );
    // The pipe is closed here (`head -1` exits).
    let start = Instant::now();
    let status = loop {
        if let Some(status) = gait.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = gait.kill();
            panic!(
                "gait train did not end after its stdout closed:\n{}",
                std::fs::read_to_string(&log).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("standard output closed"), "{stderr}");
    let checkpoints: Vec<_> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name() != "best" && e.path().join("learner_state.json").is_file())
        .collect();
    assert_eq!(checkpoints.len(), 1, "the final checkpoint: {stderr}");
    // Judged by the scenario's criterion, it is also the best so far.
    assert!(
        run.join("checkpoints/best/evaluation.json").is_file(),
        "{stderr}"
    );
    // The learner stopped (its port is closed) and so did the actor.
    let address = std::fs::read_to_string(run.join("learner.addr")).unwrap();
    assert!(std::net::TcpStream::connect(address.trim()).is_err());
    let actor_log = std::fs::read_to_string(run.join("actor-0.log")).unwrap();
    assert!(actor_log.contains("actor stopped"), "{actor_log}");
    let _ = std::fs::remove_dir_all(dir);
}
