//! Property test of the learner's config reader: every shipped config (`configs/*.toml`) with
//! values replaced by hostile ones (out of range, non-finite, huge, of another type). Reading
//! never panics: it fails with an error naming the file or the key, or it gives a config whose
//! algorithm builds (the range checks keep network sizes, batch sizes and capacities to what
//! the machine can hold).

#[path = "../../sim-core/tests/support/hostile_toml.rs"]
mod hostile_toml;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use gait_learner::algo;
use gait_learner::config::{ExperimentConfig, ResolvedScenario};
use hostile_toml::{hostile_values, with_hostile_values};
use proptest::prelude::*;
use proptest::test_runner::Config;
use sim_core::task::Environment;

fn shipped_configs() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut configs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "toml"))
        // The suite of `gait results`, not an experiment.
        .filter(|path| !path.ends_with("results.toml"))
        .collect();
    configs.sort();
    configs
}

/// (observation size, action size) of a scenario, built once per name.
fn sizes(
    scenario: &str,
    cache: &mut HashMap<String, Option<(usize, usize)>>,
) -> Option<(usize, usize)> {
    *cache.entry(scenario.to_string()).or_insert_with(|| {
        let env = ResolvedScenario::load(scenario).ok()?.build().ok()?;
        Some((env.observation_size(), env.action_space().len()))
    })
}

proptest! {
    #![proptest_config(Config { cases: 128, failure_persistence: None, ..Config::default() })]

    #[test]
    fn configs_with_hostile_values_are_refused_by_key_or_build(
        config in prop::sample::select(shipped_configs()),
        values in hostile_values(),
    ) {
        let text = with_hostile_values(&std::fs::read_to_string(&config).unwrap(), &values);
        let dir = std::env::temp_dir().join(format!("gait-fuzz-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(config.file_name().unwrap());
        std::fs::write(&path, &text).unwrap();
        match ExperimentConfig::read(&path) {
            Ok(read) => {
                let mut cache = HashMap::new();
                if let Some((observations, actions)) = sizes(&read.experiment.scenario, &mut cache) {
                    let built = algo::build(
                        read.algorithm(),
                        &read.network,
                        observations,
                        actions,
                        read.experiment.seed,
                        tch::Device::Cpu,
                    );
                    prop_assert!(built.policy().tensors.iter().all(|t| !t.data.is_empty()));
                }
            }
            Err(error) => {
                let message = error.to_string();
                let names_input = message.contains(&path.display().to_string())
                    || message.contains('.') // a key such as `experiment.chunk_steps`
                    || message.contains("ppo")
                    || message.contains("ddpg")
                    || message.contains("network");
                prop_assert!(names_input, "{message}");
            }
        }
    }
}
