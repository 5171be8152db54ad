//! `gait bench ingest` against a real `gait-learner` process (loopback gRPC, a token): it
//! records chunks with the actor's rollout, replays them from two registrations for a few
//! seconds while the learner updates and publishes new versions, and reports what the learner
//! took in by its own counters. Every replayed chunk must be accepted (the replay restamps
//! actor, run, sequence and policy version honestly), and the learner must have taken env
//! steps in the window. One stream more than the learner's `limits.max_upload_streams` stops
//! the benchmark with an error naming that limit.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

const TOKEN: &str = "ingest-test-token";

/// A walk with a small network and short chunks, so that the learner updates (and the replay
/// must follow new policy versions) within the few seconds of the test; two upload streams at
/// most.
fn config(dir: &Path) -> PathBuf {
    let path = dir.join("ingest.toml");
    std::fs::write(
        &path,
        "[experiment]\nscenario = \"walk_torque\"\nenvs_per_actor = 4\nchunk_steps = 32\n\
         device = \"cpu\"\ncheckpoint_every_updates = 0\ncheckpoint_every_seconds = 0\n\n\
         [network]\nhidden = [32, 32]\n\n[ppo]\nbatch_steps = 1024\nminibatch_size = 256\nepochs = 1\n\n\
         [limits]\nmax_upload_streams = 2\n",
    )
    .unwrap();
    path
}

/// The value of `key=` in the report's last line.
fn value(report: &str, key: &str) -> f64 {
    let line = report.lines().last().unwrap_or_default();
    line.split_whitespace()
        .find_map(|field| field.strip_prefix(&format!("{key}=")))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {key}= in the last line of:\n{report}"))
}

#[test]
fn replayed_chunks_are_all_accepted_and_measured_by_the_learners_counters() {
    let dir = common::scratch("ingest");
    let run = dir.join("run");
    let (mut learner, url) =
        common::start_learner(&config(&dir), &run, &dir.join("learner.log"), TOKEN);
    let bench = |streams: &str, seconds: &str| {
        Command::new(common::gait())
            .args(["bench", "ingest", "--learner", &url, "--streams", streams])
            .args(["--seconds", seconds, "--warmup", "1", "--progress", "2"])
            .args(["--record-chunks", "8"])
            .env("GAIT_TOKEN", TOKEN)
            .output()
            .expect("gait bench ingest runs")
    };
    let over_limit = bench("3", "2");
    let bench = bench("2", "4");
    let _ = learner.kill();
    let _ = learner.wait();
    let report = common::stdout(&bench);
    let log = || std::fs::read_to_string(dir.join("learner.log")).unwrap_or_default();
    eprintln!("{report}{}", common::stderr(&bench));
    assert!(
        bench.status.success(),
        "gait bench ingest failed:\n{report}{}\nlearner log:\n{}",
        common::stderr(&bench),
        log()
    );
    assert!(value(&report, "ingest_env_steps_per_s") > 0.0, "{report}");
    assert_eq!(value(&report, "rejected_chunks"), 0.0, "{report}");
    assert!(
        value(&report, "updates_per_s") > 0.0,
        "the learner updated: {report}"
    );
    assert!(value(&report, "actors_per_learner") > 0.0, "{report}");
    let refusal = common::stderr(&over_limit);
    assert!(
        !over_limit.status.success() && refusal.contains("limits.max_upload_streams"),
        "3 streams against a limit of 2: the error names the limit:\n{refusal}"
    );
    assert!(
        !log().contains("rejected a chunk"),
        "the learner rejected a replayed chunk:\n{}",
        log()
    );
    let _ = std::fs::remove_dir_all(dir);
}
