//! Experiment configs and run directories: defaults, unknown keys, every shipped config, and
//! scenarios whose files travel with them.

use std::path::{Path, PathBuf};

use gait_learner::config::{
    AlgorithmKind, ConfigError, DeviceChoice, ExperimentConfig, ResolvedScenario,
};
use gait_learner::run_dir::RunDir;

/// A fresh empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-learner-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn an_empty_config_takes_every_default() {
    let dir = scratch("defaults");
    let path = dir.join("my_experiment.toml");
    std::fs::write(&path, "").unwrap();
    let config = ExperimentConfig::read(&path).unwrap();
    let e = &config.experiment;
    assert_eq!(
        e.name, "my_experiment",
        "the name defaults to the file's stem"
    );
    assert_eq!(e.scenario, "walk_torque");
    assert_eq!(e.algorithm, AlgorithmKind::Ppo);
    assert_eq!(e.device, DeviceChoice::Auto);
    assert_eq!(e.listen.to_string(), "127.0.0.1:50051");
    assert_eq!((e.envs_per_actor, e.chunk_steps), (16, 128));
    assert_eq!((e.budget_env_steps, e.budget_seconds), (0, 0.0));
    assert_eq!(e.keep_checkpoints, 3);
    assert_eq!(e.max_queue_chunks, 16);
    assert!(e.token.is_empty() && e.tls_cert.is_none() && e.metrics_listen.is_none());
    assert_eq!(config.network.hidden, vec![512, 512]);
    assert_eq!(config.ppo.gamma, 0.995);
    assert_eq!(config.ddpg.replay_capacity, 50_000);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn unknown_keys_are_errors_naming_the_key_and_the_file() {
    let dir = scratch("unknown");
    for (text, key) in [
        ("[experiment]\nbudget = 5\n", "budget"),
        ("[ppo]\nlearning_rate = 0.1\n", "learning_rate"),
        ("[experimnet]\nseed = 1\n", "experimnet"),
        ("[network]\nwidth = 64\n", "width"),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let error = ExperimentConfig::read(&path).unwrap_err();
        assert!(matches!(error, ConfigError::Parse { .. }), "{error}");
        let message = error.to_string();
        assert!(message.contains(key), "{message}");
        assert!(message.contains("bad.toml"), "{message}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn out_of_range_values_name_their_key() {
    let dir = scratch("ranges");
    for (text, key) in [
        (
            "[experiment]\nkeep_checkpoints = 0\n",
            "experiment.keep_checkpoints",
        ),
        ("[experiment]\nchunk_steps = 0\n", "experiment.chunk_steps"),
        ("[experiment]\ntls_cert = \"a.pem\"\n", "tls_key"),
        ("[ppo]\ngamma = 1.5\n", "ppo.gamma"),
    ] {
        let path = dir.join("range.toml");
        std::fs::write(&path, text).unwrap();
        let message = ExperimentConfig::read(&path).unwrap_err().to_string();
        assert!(message.contains(key), "{message}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn every_shipped_config_parses_and_its_scenario_builds() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(workspace().join("configs")).unwrap() {
        let path = entry.unwrap().path();
        // Every experiment; `results.toml` is the suite of `gait results`.
        if path.extension().is_some_and(|e| e == "toml") && !path.ends_with("results.toml") {
            let config =
                ExperimentConfig::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let scenario = ResolvedScenario::load(&config.experiment.scenario)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            scenario
                .build()
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            names.push(config.experiment.name);
        }
    }
    names.sort();
    // PPO and DDPG for every scenario the task defines.
    for scenario in sim_core::task::builtin_scenarios() {
        for algorithm in ["ppo", "ddpg"] {
            let expected = format!("{scenario}_{algorithm}");
            assert!(
                names.contains(&expected),
                "configs/{expected}.toml is missing"
            );
        }
    }
}

#[test]
fn scenario_files_travel_with_the_spec_and_the_run_directory() {
    let dir = scratch("files");
    std::fs::create_dir_all(dir.join("scenarios/body")).unwrap();
    std::fs::copy(
        workspace().join("sim-core/models/gait9dof_torque.toml"),
        dir.join("scenarios/body/torque.toml"),
    )
    .unwrap();
    std::fs::write(
        dir.join("scenarios/walk.toml"),
        "name = \"walk_file\"\n[model]\nsource = \"body/torque.toml\"\n[reference]\nmotion = \
         \"walk\"\nground_every_sample = true\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("experiment.toml"),
        "[experiment]\nscenario = \"scenarios/walk.toml\"\n",
    )
    .unwrap();
    let config = ExperimentConfig::read(&dir.join("experiment.toml")).unwrap();
    let scenario = ResolvedScenario::load(&config.experiment.scenario).unwrap();
    assert_eq!(scenario.files.len(), 1);
    assert_eq!(
        scenario.files[0].0, "body/torque.toml",
        "the path as written"
    );
    scenario.build().unwrap();

    // The run directory keeps the scenario and its file, and its config points at them.
    let run = RunDir::create(
        &dir.join("run"),
        &dir.join("experiment.toml"),
        "walk_file",
        &scenario,
        &toml::Table::new(),
    )
    .unwrap();
    assert!(run.path().join("body/torque.toml").is_file());
    let resumed = ExperimentConfig::read(&run.config_path()).unwrap();
    let again = ResolvedScenario::load(&resumed.experiment.scenario).unwrap();
    assert_eq!(again.text, scenario.text);
    assert_eq!(again.files, scenario.files);
    again.build().unwrap();
    assert!(
        RunDir::create(
            &dir.join("run"),
            &dir.join("experiment.toml"),
            "walk_file",
            &scenario,
            &toml::Table::new()
        )
        .unwrap_err()
        .to_string()
        .contains("already a run directory")
    );

    // Files outside the scenario's directory are refused (actors could not place them).
    std::fs::write(
        dir.join("scenarios/outside.toml"),
        "name = \"outside\"\n[model]\nsource = \"../torque.toml\"\n",
    )
    .unwrap();
    let error = ResolvedScenario::load(&dir.join("scenarios/outside.toml").display().to_string())
        .unwrap_err()
        .to_string();
    assert!(error.contains("../torque.toml"), "{error}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Config texts with one numeric key out of its range, and that key.
const OUT_OF_RANGE: &[(&str, &str)] = &[
    (
        "[experiment]\nprogress_interval_s = 1e30\n",
        "experiment.progress_interval_s",
    ),
    (
        "[experiment]\nprogress_interval_s = 0.0\n",
        "experiment.progress_interval_s",
    ),
    (
        "[experiment]\nenvs_per_actor = 5000\n",
        "experiment.envs_per_actor",
    ),
    ("[experiment]\nchunk_steps = 0\n", "experiment.chunk_steps"),
    (
        "[experiment]\nbudget_seconds = inf\n",
        "experiment.budget_seconds",
    ),
    (
        "[experiment]\nbudget_seconds = -1.0\n",
        "experiment.budget_seconds",
    ),
    (
        "[experiment]\ncheckpoint_every_seconds = 0.5\n",
        "experiment.checkpoint_every_seconds",
    ),
    (
        "[experiment]\nkeep_checkpoints = 100000\n",
        "experiment.keep_checkpoints",
    ),
    (
        "[experiment]\nmax_queue_chunks = 0\n",
        "experiment.max_queue_chunks",
    ),
    (
        "[experiment]\nmax_queue_chunks = 1000000000\n",
        "experiment.max_queue_chunks",
    ),
    ("[network]\nhidden = [0]\n", "network.hidden"),
    ("[network]\nhidden = [100000000]\n", "network.hidden"),
    ("[ppo]\ngamma = -0.1\n", "ppo.gamma"),
    ("[ppo]\ngae_lambda = nan\n", "ppo.gae_lambda"),
    ("[ppo]\nclip = 0.0\n", "ppo.clip"),
    ("[ppo]\npolicy_lr = inf\n", "ppo.policy_lr"),
    ("[ppo]\nvalue_lr = 2.0\n", "ppo.value_lr"),
    ("[ppo]\nepochs = 0\n", "ppo.epochs"),
    ("[ppo]\nminibatch_size = 0\n", "ppo.minibatch_size"),
    ("[ppo]\nbatch_steps = 100000000000\n", "ppo.batch_steps"),
    ("[ppo]\nentropy_coef = 1e30\n", "ppo.entropy_coef"),
    ("[ppo]\nvalue_coef = -1.0\n", "ppo.value_coef"),
    ("[ppo]\nmax_grad_norm = 0.0\n", "ppo.max_grad_norm"),
    ("[ppo]\nmax_policy_lag = 100000000\n", "ppo.max_policy_lag"),
    ("[ppo]\ninitial_log_std = 100.0\n", "ppo.initial_log_std"),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\ngamma = 2.0\n",
        "ddpg.gamma",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\nactor_lr = 0.0\n",
        "ddpg.actor_lr",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\ncritic_lr = nan\n",
        "ddpg.critic_lr",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\ntau = 1.5\n",
        "ddpg.tau",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\nbatch_size = 0\n",
        "ddpg.batch_size",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\nreplay_capacity = 10000000000\n",
        "ddpg.replay_capacity",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\nupdates_per_step = 1e9\n",
        "ddpg.updates_per_step",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\nou_theta = -1.0\n",
        "ddpg.ou_theta",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\nou_sigma = inf\n",
        "ddpg.ou_sigma",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\ncritic_hidden = [0]\n",
        "ddpg.critic_hidden",
    ),
    (
        "[experiment]\nalgorithm = \"ddpg\"\n[ddpg]\nreplay_capacity = 10\nlearning_starts = 20\n",
        "ddpg.learning_starts",
    ),
];

/// Every numeric key, out of its range, is an error naming the key, its value and the range
/// (`progress_interval_s = 1e30` used to panic the training thread on its `Duration`).
#[test]
fn every_numeric_key_out_of_range_is_an_error_naming_it() {
    let dir = scratch("every-range");
    for (text, key) in OUT_OF_RANGE {
        let path = dir.join("range.toml");
        std::fs::write(&path, text).unwrap();
        let message = ExperimentConfig::read(&path).unwrap_err().to_string();
        assert!(
            message.contains(&format!("{key} = ")) && message.contains("expected"),
            "{text}: the error names {key}, its value and its range: {message}"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}
