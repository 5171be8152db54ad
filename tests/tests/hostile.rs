//! A hostile client against a real `gait-learner` process (loopback gRPC, a token): the
//! `gait-hostile` binary sends every case of issue 13 — finite but absurd chunks, rewards that
//! are not their terms, fake episode statistics, a 1 MB string, a replay in a new stream, a
//! sequence gap, another actor's id, missing and wrong secrets, a 16 MB chunk, stalled streams,
//! a registration flood, cancelled evaluations — while an honest `gait-actor` trains. Every case
//! must be refused, the published policy must stay finite, and the honest actor's chunks must
//! keep being accepted.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const TOKEN: &str = "hostile-test-token";

fn binary(name: &str) -> PathBuf {
    common::gait().with_file_name(name)
}

/// A walk with a small network, short stream and registration limits so that the stalled
/// streams and the flood reach them within seconds.
fn config(dir: &Path) -> PathBuf {
    let path = dir.join("hostile.toml");
    std::fs::write(
        &path,
        "[experiment]\nscenario = \"walk_torque\"\nenvs_per_actor = 2\nchunk_steps = 32\n\
         checkpoint_every_updates = 0\ncheckpoint_every_seconds = 0\n\n\
         [network]\nhidden = [32, 32]\n\n[ppo]\nbatch_steps = 512\nminibatch_size = 128\nepochs = 2\n\n\
         [limits]\nmax_actors = 24\nidle_stream_timeout_s = 3\n",
    )
    .unwrap();
    path
}

/// The environment steps of the newest metrics row.
fn env_steps(run: &Path) -> u64 {
    let Ok(text) = std::fs::read_to_string(run.join("metrics.csv")) else {
        return 0;
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let Some(column) = header.iter().position(|h| *h == "env_steps") else {
        return 0;
    };
    lines
        .last()
        .and_then(|row| row.split(',').nth(column)?.parse().ok())
        .unwrap_or(0)
}

#[test]
fn a_hostile_client_with_the_token_cannot_poison_flood_or_impersonate() {
    let dir = common::scratch("hostile");
    let run = dir.join("run");
    let (mut learner, url) =
        common::start_learner(&config(&dir), &run, &dir.join("learner.log"), TOKEN);
    let mut honest = Command::new(binary("gait-actor"))
        .args(["--learner", &url, "--name", "honest"])
        .env("GAIT_TOKEN", TOKEN)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join("actor.log")).unwrap())
        .spawn()
        .expect("gait-actor starts");
    let hostile = Command::new(env!("CARGO_BIN_EXE_gait-hostile"))
        .args(["--learner", &url, "--rounds", "1", "--pause-s", "0"])
        .args(["--flood-registrations", "40", "--stalled-streams", "4"])
        .env("GAIT_TOKEN", TOKEN)
        .output()
        .expect("gait-hostile runs");
    let report = String::from_utf8_lossy(&hostile.stdout);
    eprintln!("{report}{}", String::from_utf8_lossy(&hostile.stderr));
    let steps_during = env_steps(&run);
    std::thread::sleep(Duration::from_secs(5));
    let steps_after = env_steps(&run);
    let _ = honest.kill();
    let _ = learner.kill();
    let _ = honest.wait();
    let _ = learner.wait();
    assert!(
        hostile.status.success(),
        "a hostile case got through:\n{report}\nlearner log:\n{}",
        std::fs::read_to_string(dir.join("learner.log")).unwrap_or_default()
    );
    assert!(
        report.lines().filter(|l| l.contains("| held")).count() == 21,
        "every case ran:\n{report}"
    );
    assert!(
        steps_after > steps_during,
        "the honest actor trains on after the attack: {steps_during} env steps, then {steps_after}"
    );
}
