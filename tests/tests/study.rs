//! `gait study` end to end on the pendulum (seconds per trial): two variants trained by the
//! real learner and actors, the runner killed with SIGKILL while the second trains, then run
//! again: the finished trial is not rerun (its files untouched), the cut one resumes from its
//! checkpoint, and the summary holds both. And `--kubernetes`: one Job per trial that runs the
//! learner on the trial's config with the actors as native sidecars.

mod common;

use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Writes `<dir>/studies/tiny.toml`: the pendulum with two discounts, one seed, `budget`.
fn tiny_study(dir: &Path, budget: &str) -> PathBuf {
    let studies = dir.join("studies");
    std::fs::create_dir_all(&studies).unwrap();
    let path = studies.join("tiny.toml");
    std::fs::write(
        &path,
        format!(
            "title = \"pendulum discounts\"\nconfig = \"{}\"\nbudget = \"{budget}\"\n\
             seeds = [0]\nactors = 1\nthreshold_score = 0.5\n[set]\n\
             \"experiment.checkpoint_every_updates\" = 1\n[grid]\n\"ppo.gamma\" = [0.9, 0.95]\n",
            common::repo_root()
                .join("configs/pendulum_ppo.toml")
                .display()
        ),
    )
    .unwrap();
    path
}

/// Waits up to `limit` for `ready`.
fn wait_for(what: &str, limit: Duration, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

#[test]
fn a_study_killed_by_sigkill_resumes_without_rerunning_a_finished_trial() {
    let dir = common::scratch("study");
    let study = tiny_study(&dir, "15s");
    let out = dir.join("out");
    let gait = common::gait();
    let command = || {
        let mut c = Command::new(&gait);
        c.arg("study")
            .arg(&study)
            .arg("--out")
            .arg(&out)
            .env("GAIT_SHARED_DIR", common::shared_dir())
            .env_remove("GAIT_TOKEN");
        c
    };
    let mut runner = command().stdout(Stdio::piped()).spawn().unwrap();
    let mut lines = BufReader::new(runner.stdout.take().unwrap()).lines();
    let first = out.join("tiny/gamma_0.9/seed-0");
    let second = out.join("tiny/gamma_0.95/seed-0");
    loop {
        let line = lines
            .next()
            .expect("the runner reports the first trial")
            .unwrap();
        println!("{line}");
        if line.contains("[1/2] gamma_0.9 seed-0 finished") {
            break;
        }
    }
    wait_for(
        "the second trial's first judged checkpoint",
        Duration::from_secs(120),
        || second.join("run/checkpoint_scores.csv").exists(),
    );
    runner.kill().unwrap(); // SIGKILL: no handler runs
    runner.wait().unwrap();
    wait_for(
        "the orphaned gait train to checkpoint and stop",
        Duration::from_secs(60),
        || read(&second.join("train.log")).contains("gait train: done"),
    );
    assert!(read(&second.join("train.log")).contains("the process that started it exited"));
    let first_scores = read(&first.join("run/checkpoint_scores.csv"));
    let first_log = read(&first.join("train.log"));
    assert!(!first_scores.is_empty());

    let output = command().output().unwrap();
    let stdout = common::stdout(&output);
    println!("{stdout}");
    assert!(output.status.success(), "{}", common::stderr(&output));
    assert!(stdout.contains("1 finished before, 1 to train"), "{stdout}");
    assert!(stdout.contains("resuming gamma_0.95 seed-0"), "{stdout}");
    assert!(!stdout.contains("starting gamma_0.9 seed-0"), "{stdout}");
    assert_eq!(read(&first.join("run/checkpoint_scores.csv")), first_scores);
    assert_eq!(
        read(&first.join("train.log")),
        first_log,
        "not started again"
    );
    assert!(read(&second.join("run/metrics.csv")).lines().count() > 2);

    let summary = read(&out.join("tiny/summary.md"));
    assert!(
        summary.contains("| ppo.gamma = 0.9 | 1 |") && summary.contains("| ppo.gamma = 0.95 | 1 |"),
        "{summary}"
    );
    let trials = read(&out.join("tiny/trials.csv"));
    assert_eq!(trials.lines().count(), 3, "{trials}");
    assert!(trials.lines().nth(1).unwrap().starts_with("gamma_0.9,0,"));
    for figure in ["return", "return_time", "score"] {
        let svg = read(&out.join(format!("tiny/figures/{figure}.svg")));
        assert_eq!(
            svg.matches("<polyline").count(),
            2,
            "{figure}: a curve per variant"
        );
    }
    assert!(read(&out.join("tiny/index.html")).contains("<figure id=\"score\">"));
}

#[test]
fn kubernetes_jobs_run_each_trial_with_its_config() {
    use yaml_rust2::YamlLoader;
    let dir = common::scratch("study-k8s");
    let study = tiny_study(&dir, "2M");
    let manifests = dir.join("k8s");
    let output = Command::new(common::gait())
        .arg("study")
        .arg(&study)
        .arg("--kubernetes")
        .arg(&manifests)
        .env("GAIT_SHARED_DIR", common::shared_dir())
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", common::stderr(&output));
    let mut names: Vec<String> = std::fs::read_dir(&manifests)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "00-volume.yaml",
            "000-tiny-gamma-0-9-seed-0.yaml",
            "001-tiny-gamma-0-95-seed-0.yaml"
        ]
    );
    let volume = &YamlLoader::load_from_str(&read(&manifests.join(&names[0]))).unwrap()[0];
    assert_eq!(
        volume["spec"]["accessModes"][0].as_str(),
        Some("ReadWriteMany")
    );
    let docs = YamlLoader::load_from_str(&read(&manifests.join(&names[2]))).unwrap();
    let (config_map, job) = (&docs[0], &docs[1]);
    assert_eq!(job["kind"].as_str(), Some("Job"));
    let config: toml::Table =
        toml::from_str(config_map["data"]["config.toml"].as_str().unwrap()).unwrap();
    assert_eq!(config["ppo"]["gamma"].as_float(), Some(0.95));
    assert_eq!(
        config["experiment"]["checkpoint_every_updates"].as_integer(),
        Some(1)
    );
    let pod = &job["spec"]["template"]["spec"];
    let args: Vec<&str> = pod["containers"][0]["args"]
        .as_vec()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert_eq!(
        args,
        [
            "/etc/gait-rl/trial/config.toml",
            "--run-dir",
            "/runs/studies/tiny/gamma_0.95/seed-0/run",
            "--listen",
            "127.0.0.1:50051",
            "--metrics-listen",
            "127.0.0.1:9090",
            "--budget-steps",
            "2000000"
        ]
    );
    let sidecars = pod["initContainers"].as_vec().unwrap();
    assert_eq!(sidecars.len(), 1);
    assert_eq!(sidecars[0]["restartPolicy"].as_str(), Some("Always"));
    assert_eq!(
        pod["volumes"][1]["configMap"]["name"].as_str(),
        config_map["metadata"]["name"].as_str()
    );
}
