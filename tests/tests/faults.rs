//! Faults of the distributed service on real processes (the `gait-learner` and `gait-actor`
//! binaries over loopback gRPC): an actor killed with SIGKILL mid-run (the learner keeps
//! training, a new actor joins), and the learner killed with SIGKILL and restarted on its run
//! directory (it resumes from its newest checkpoint at the same address, and the surviving actors
//! reconnect by themselves); and `gait eval --checkpoint` on a run whose newest checkpoint is
//! corrupt (it takes the previous one and says so). Malformed chunks from a raw client are in
//! `learner/tests/service.rs`, disk faults of a running learner in
//! `learner/tests/checkpoint_faults.rs`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn binary(name: &str) -> PathBuf {
    common::gait().with_file_name(name)
}

/// The last row of metrics.csv as (column → value).
fn last_metrics(run: &Path) -> Option<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let last: Vec<&str> = lines.last()?.split(',').collect();
    Some(
        header
            .iter()
            .zip(last)
            .map(|(h, v)| (h.to_string(), v.to_string()))
            .collect(),
    )
}

fn metric(run: &Path, name: &str) -> f64 {
    last_metrics(run)
        .and_then(|m| m.get(name).and_then(|v| v.parse().ok()))
        .unwrap_or(0.0)
}

/// Waits until `condition` holds, polling; panics with `what` after `limit`.
fn wait_for(what: &str, limit: Duration, mut condition: impl FnMut() -> bool) {
    let start = Instant::now();
    while !condition() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn start_learner(target: &Path, run: &Path, listen: &str) -> Child {
    let mut command = Command::new(binary("gait-learner"));
    command.arg(target);
    if target != run {
        command.arg("--run-dir").arg(run);
    }
    command
        .args(["--listen", listen, "--quiet"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(run.with_extension("learner.log")).unwrap())
        .spawn()
        .expect("gait-learner starts")
}

fn start_actor(url: &str, log: &Path) -> Child {
    Command::new(binary("gait-actor"))
        .args(["--learner", url])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("gait-actor starts")
}

fn address(run: &Path) -> String {
    let file = run.join("learner.addr");
    wait_for("learner.addr", Duration::from_secs(60), || {
        std::fs::read_to_string(&file).is_ok_and(|t| !t.trim().is_empty())
    });
    std::fs::read_to_string(file).unwrap().trim().to_string()
}

fn newest_checkpoint(run: &Path) -> u64 {
    std::fs::read_dir(run.join("checkpoints"))
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .filter_map(|e| e.file_name().to_str()?.parse::<u64>().ok())
                .max()
                .unwrap_or(0)
        })
        .unwrap_or(0)
}

#[test]
fn killed_actors_and_a_killed_learner_do_not_stop_the_run() {
    let dir = common::scratch("faults");
    let config = dir.join("pendulum.toml");
    std::fs::write(
        &config,
        r#"[experiment]
name = "faults"
scenario = "pendulum"
algorithm = "ppo"
envs_per_actor = 2
chunk_steps = 64
checkpoint_every_updates = 1
keep_checkpoints = 2
max_queue_chunks = 4
progress_interval_s = 0.5

[network]
hidden = [16, 16]

[ppo]
batch_steps = 512
minibatch_size = 128
epochs = 2
max_policy_lag = 4
"#,
    )
    .unwrap();
    let run = dir.join("run");
    let mut learner = start_learner(&config, &run, "127.0.0.1:0");
    let addr = address(&run);
    let url = format!("http://{addr}");
    let mut first = start_actor(&url, &dir.join("actor-0.log"));
    let mut second = start_actor(&url, &dir.join("actor-1.log"));
    wait_for("three updates", Duration::from_secs(120), || {
        metric(&run, "updates") >= 3.0
    });

    // An actor dies without warning: training goes on with the other, and a new one joins.
    first.kill().unwrap();
    first.wait().unwrap();
    let updates = metric(&run, "updates");
    wait_for(
        "updates with one actor left",
        Duration::from_secs(120),
        || metric(&run, "updates") >= updates + 2.0,
    );
    let mut third = start_actor(&url, &dir.join("actor-2.log"));
    wait_for("the new actor counted", Duration::from_secs(60), || {
        metric(&run, "actors") >= 2.0
    });

    // The learner dies without warning and restarts on its run directory at the same address.
    wait_for("a checkpoint", Duration::from_secs(60), || {
        newest_checkpoint(&run) >= 3
    });
    learner.kill().unwrap();
    learner.wait().unwrap();
    let saved = newest_checkpoint(&run);
    let mut learner = start_learner(&run, &run, &addr);
    wait_for(
        "training after the restart",
        Duration::from_secs(120),
        || metric(&run, "policy_version") >= saved as f64 + 2.0,
    );
    // Resumed, not restarted: versions continue from the checkpoint.
    assert!(metric(&run, "policy_version") > saved as f64);
    let starts = std::fs::read_to_string(run.join("learner.starts")).unwrap();
    assert_eq!(
        starts.trim(),
        "2",
        "the learner started twice on one run directory"
    );
    // Both surviving actors reconnected by themselves.
    wait_for("both actors back", Duration::from_secs(60), || {
        metric(&run, "actors") >= 2.0
    });
    for child in [&mut second, &mut third, &mut learner] {
        let _ = terminate(child);
    }
}

/// A pendulum run trained to its small budget by the learner binary and one actor, checkpointing
/// after every update (three kept).
fn trained_run(dir: &Path) -> PathBuf {
    let config = dir.join("pendulum.toml");
    std::fs::write(
        &config,
        r#"[experiment]
name = "eval-corrupt"
scenario = "pendulum"
algorithm = "ppo"
envs_per_actor = 2
chunk_steps = 64
checkpoint_every_updates = 1
keep_checkpoints = 3
budget_env_steps = 1536
progress_interval_s = 0.5

[network]
hidden = [16, 16]

[ppo]
batch_steps = 256
minibatch_size = 64
epochs = 2
max_policy_lag = 4
"#,
    )
    .unwrap();
    let run = dir.join("run");
    let mut learner = start_learner(&config, &run, "127.0.0.1:0");
    let url = format!("http://{}", address(&run));
    let mut actor = start_actor(&url, &dir.join("actor.log"));
    wait_for("the budget", Duration::from_secs(120), || {
        learner.try_wait().unwrap().is_some()
    });
    let _ = terminate(&mut actor);
    assert!(
        learner.wait().unwrap().success(),
        "the learner ends cleanly"
    );
    run
}

/// `gait eval --checkpoint TARGET [ARGS]` for one short episode.
fn eval(target: &Path, args: &[&str]) -> std::process::Output {
    Command::new(common::gait())
        .arg("eval")
        .arg("--checkpoint")
        .arg(target)
        .args(["--episodes", "1", "--duration", "1"])
        .args(args)
        .output()
        .expect("gait eval runs")
}

#[test]
fn gait_eval_takes_the_best_or_skips_a_corrupt_newest_checkpoint_and_says_which_it_used() {
    let dir = common::scratch("eval-corrupt");
    let run = trained_run(&dir);
    let newest = newest_checkpoint(&run);
    let newest_dir = run.join("checkpoints").join(format!("{newest:012}"));
    let mut older: Vec<u64> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u64>().ok())
        .filter(|&v| v < newest)
        .collect();
    older.sort();
    let previous = *older.last().expect("at least two checkpoints");

    // By default the run's best checkpoint, which the learner judged and said so.
    let output = eval(&run, &[]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert!(
        stdout.contains(&format!(
            "using the best checkpoint {}",
            run.join("checkpoints/best").display()
        )) && stdout.contains("criterion of scenario 'pendulum'")
            && stdout.contains("mean return"),
        "{stdout}"
    );

    // One flipped byte in the newest's published policy.
    let policy = newest_dir.join("policy_update.pb");
    let mut bytes = std::fs::read(&policy).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x01;
    std::fs::write(&policy, bytes).unwrap();
    let output = eval(&run, &["--newest"]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr),
    );
    assert!(output.status.success(), "{stdout}\n{stderr}");
    assert!(
        stderr.contains(&format!("skipping checkpoint {}", newest_dir.display()))
            && stderr.contains("policy_update.pb: SHA-256"),
        "{stderr}"
    );
    let previous_dir = run.join("checkpoints").join(format!("{previous:012}"));
    assert!(
        stdout.contains(&format!(
            "using {}, the newest valid checkpoint (1 newer skipped)",
            previous_dir.display()
        )) && stdout.contains(&format!("policy version {previous}")),
        "{stdout}"
    );
    // Named directly, the corrupt checkpoint is refused with the file at fault.
    let output = eval(&newest_dir, &[]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("policy_update.pb"), "{stderr}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Ends a child: SIGTERM through `kill`, then SIGKILL after a grace period.
fn terminate(child: &mut Child) -> std::io::Result<()> {
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        if child.try_wait()?.is_some() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    child.kill()?;
    child.wait().map(|_| ())
}
