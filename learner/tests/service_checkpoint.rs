//! The checkpoint store: atomic writes, the newest K kept, incomplete checkpoints skipped,
//! interrupted saves tidied, the policy readable without libtorch.

use std::path::PathBuf;

use gait_learner::algo::{self, AlgorithmConfig, NetworkConfig, PpoConfig};
use gait_learner::checkpoint_store::{CheckpointStore, STATE_FILE, TrainingState};
use gait_learner::wire;
use gait_proto::policy_file::{POLICY_FILE, read_policy};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-learner-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn names(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "one scripted sequence of saves, damage and recoveries on one store"
)]
fn checkpoints_are_atomic_the_newest_k_are_kept_and_incomplete_ones_skipped() {
    let dir = scratch("checkpoints");
    let network = NetworkConfig {
        hidden: vec![16, 16],
        ..NetworkConfig::default()
    };
    let algorithm = algo::build(
        AlgorithmConfig::Ppo(PpoConfig::default()),
        &network,
        3,
        1,
        7,
        tch::Device::Cpu,
    );
    let store = CheckpointStore::new(dir.clone(), 2);
    store.recover().unwrap();
    for version in 1..=3 {
        let state = TrainingState {
            version,
            env_steps: 100 * version,
            episodes: version,
            ..TrainingState::default()
        };
        let path = store.save(algorithm.as_ref(), false, &state).unwrap();
        assert_eq!(path, dir.join(format!("{version:012}")));
    }
    // Only the newest two, no temporary directory.
    assert_eq!(names(&dir), ["000000000002", "000000000003"]);
    let complete = store.complete().unwrap();
    assert_eq!(complete.len(), 2);
    assert_eq!(complete[0].state.version, 3);
    assert_eq!(complete[0].state.env_steps, 300);
    assert!(complete[0].state.manifest.files.contains_key(POLICY_FILE));
    assert!(complete[0].state.manifest.files.contains_key("policy.safetensors"));

    // Saving the same version again replaces it.
    let state = TrainingState {
        version: 3,
        env_steps: 350,
        ..TrainingState::default()
    };
    store.save(algorithm.as_ref(), false, &state).unwrap();
    assert_eq!(store.complete().unwrap()[0].state.env_steps, 350);
    assert_eq!(names(&dir), ["000000000002", "000000000003"]);

    // The policy reads back without libtorch.
    let (architecture, update) = read_policy(&dir.join("000000000003")).unwrap();
    assert_eq!(
        architecture,
        wire::policy_architecture(&algorithm.architecture())
    );
    assert_eq!(update, wire::policy_update(&algorithm.policy()));

    // A missing file makes the newest incomplete: skipped, the older one is next.
    std::fs::remove_file(dir.join("000000000003/policy.safetensors")).unwrap();
    let complete = store.complete().unwrap();
    assert_eq!(complete.len(), 1);
    assert_eq!(complete[0].state.version, 2);
    assert_eq!(names(&dir), [".corrupt-000000000003", "000000000002"]);
    // A truncated file, or a missing state file, too.
    let state = TrainingState {
        version: 4,
        ..TrainingState::default()
    };
    store.save(algorithm.as_ref(), false, &state).unwrap();
    let policy = dir.join("000000000004").join(POLICY_FILE);
    let bytes = std::fs::read(&policy).unwrap();
    std::fs::write(&policy, &bytes[..bytes.len() / 2]).unwrap();
    assert!(
        store
            .complete()
            .unwrap()
            .iter()
            .all(|c| c.state.version != 4)
    );
    assert!(dir.join(".corrupt-000000000004").exists());
    let state = TrainingState {
        version: 5,
        ..TrainingState::default()
    };
    store.save(algorithm.as_ref(), false, &state).unwrap();
    std::fs::remove_file(dir.join("000000000005").join(STATE_FILE)).unwrap();
    assert!(
        store
            .complete()
            .unwrap()
            .iter()
            .all(|c| c.state.version != 5)
    );

    // An interrupted save leaves a temporary directory: tidied, never listed.
    std::fs::create_dir_all(dir.join(".tmp-000000000009")).unwrap();
    std::fs::write(dir.join(".tmp-000000000009/policy.safetensors"), b"half").unwrap();
    store.recover().unwrap();
    assert!(!dir.join(".tmp-000000000009").exists());
    std::fs::remove_dir_all(dir).unwrap();
}
