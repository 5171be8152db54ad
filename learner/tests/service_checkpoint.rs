//! The checkpoint store: atomic writes, the newest K kept, incomplete checkpoints skipped,
//! interrupted saves tidied, the policy readable without libtorch; a flipped byte in any file
//! caught by its checksum, a failed or refused (non-finite) save leaving nothing behind, a
//! non-finite tensor never loaded; the training loop counting a refused or failed checkpoint.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use gait_learner::algo::{
    self, AlgoError, Algorithm, AlgorithmConfig, Ingest, NetworkConfig, PolicyShape,
    PolicySnapshot, PpoConfig, UpdateStats, checkpoint,
};
use gait_learner::best::CheckpointJudge;
use gait_learner::checkpoint_store::{CheckpointStore, STATE_FILE, SaveError, TrainingState};
use gait_learner::metrics::Metrics;
use gait_learner::progress::ProgressWriter;
use gait_learner::training::{Budget, Schedule, Trainer};
use gait_learner::trajectory::Trajectory;
use gait_learner::wire;
use gait_proto::manifest::STATE_DIGEST_FILE;
use gait_proto::policy_file::{ARCHITECTURE_FILE, POLICY_FILE, read_policy};
use gait_proto::v1::PolicyUpdate;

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
    assert!(
        complete[0]
            .state
            .manifest
            .files
            .contains_key("policy.safetensors")
    );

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

fn tiny_ppo() -> Box<dyn Algorithm> {
    let network = NetworkConfig {
        hidden: vec![16, 16],
        ..NetworkConfig::default()
    };
    algo::build(
        AlgorithmConfig::Ppo(PpoConfig::default()),
        &network,
        3,
        1,
        7,
        tch::Device::Cpu,
    )
}

fn state_of(version: u64) -> TrainingState {
    TrainingState {
        version,
        env_steps: 100 * version,
        ..TrainingState::default()
    }
}

#[test]
fn a_flipped_byte_in_any_file_of_the_newest_checkpoint_falls_back_to_the_previous() {
    let dir = scratch("flipped-byte");
    let algorithm = tiny_ppo();
    let store = CheckpointStore::new(dir.clone(), 3);
    store.recover().unwrap();
    store.save(algorithm.as_ref(), false, &state_of(1)).unwrap();
    let newest = store.save(algorithm.as_ref(), false, &state_of(2)).unwrap();
    let mut files: Vec<String> = store.complete().unwrap()[0]
        .state
        .manifest
        .files
        .keys()
        .cloned()
        .collect();
    // Every file the algorithm writes, the published policy, the state file and its digest.
    for file in [
        "policy.safetensors",
        "value.safetensors",
        "optimizer.safetensors",
        "normalizer.safetensors",
        "batch.safetensors",
        "state.json",
        POLICY_FILE,
        ARCHITECTURE_FILE,
    ] {
        assert!(files.iter().any(|f| f == file), "{file} in {files:?}");
    }
    files.extend([STATE_FILE.to_string(), STATE_DIGEST_FILE.to_string()]);
    for file in &files {
        let path = newest.join(file);
        let original = std::fs::read(&path).unwrap();
        let mut damaged = original.clone();
        damaged[original.len() / 2] ^= 0x10;
        std::fs::write(&path, &damaged).unwrap();

        let scan = store.scan().unwrap();
        assert_eq!(scan.complete.len(), 1, "{file}");
        assert_eq!(
            scan.complete[0].state.version, 1,
            "{file}: the previous is next"
        );
        assert_eq!(scan.rejected.len(), 1, "{file}");
        let rejected = &scan.rejected[0];
        assert_eq!(rejected.path, newest);
        let reason = format!("{:#}", rejected.reason);
        assert!(reason.contains(file.as_str()), "{file}: {reason}");
        assert!(!newest.exists(), "{file}: set aside");

        // Repaired and put back, it is complete again.
        std::fs::rename(&rejected.set_aside_as, &newest).unwrap();
        std::fs::write(&path, &original).unwrap();
        assert_eq!(store.complete().unwrap()[0].state.version, 2, "{file}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// A real algorithm whose disk fails: with a fault, its `save` writes the real files and then
/// fails as a full disk does, or writes a policy tensor holding a NaN.
struct FaultyDisk {
    inner: Box<dyn Algorithm>,
    fault: Option<Fault>,
}

#[derive(Clone, Copy)]
enum Fault {
    Full,
    NanPolicy,
}

impl Algorithm for FaultyDisk {
    fn ingest(&mut self, trajectory: Trajectory) -> Ingest {
        self.inner.ingest(trajectory)
    }
    fn ready(&self) -> bool {
        self.inner.ready()
    }
    fn update(&mut self) -> UpdateStats {
        self.inner.update()
    }
    fn version(&self) -> u64 {
        self.inner.version()
    }
    fn policy(&self) -> PolicySnapshot {
        self.inner.policy()
    }
    fn architecture(&self) -> PolicyShape {
        self.inner.architecture()
    }
    fn centre_actions_on(&mut self, normalized: &[f64]) {
        self.inner.centre_actions_on(normalized);
    }
    fn save(&self, dir: &Path, include_replay: bool) -> Result<(), AlgoError> {
        match self.fault {
            None => self.inner.save(dir, include_replay),
            Some(Fault::Full) => {
                self.inner.save(dir, include_replay)?;
                Err(AlgoError::Io {
                    path: dir.join("replay.safetensors"),
                    source: std::io::Error::from(std::io::ErrorKind::StorageFull),
                })
            }
            Some(Fault::NanPolicy) => {
                let weight = tch::Tensor::from_slice(&[0.5f32, f32::NAN]);
                checkpoint::write_tensors(
                    dir,
                    "policy.safetensors",
                    &[("layers.0.weight".to_string(), weight)],
                )
            }
        }
    }
    fn load(&mut self, dir: &Path) -> Result<(), AlgoError> {
        self.inner.load(dir)
    }
}

#[test]
fn a_failed_or_refused_save_leaves_no_partial_checkpoint_and_the_next_one_is_complete() {
    let dir = scratch("failed-save");
    let store = CheckpointStore::new(dir.clone(), 3);
    store.recover().unwrap();
    let mut algorithm = FaultyDisk {
        inner: tiny_ppo(),
        fault: None,
    };
    store.save(&algorithm, false, &state_of(1)).unwrap();
    for fault in [Fault::Full, Fault::NanPolicy] {
        algorithm.fault = Some(fault);
        // A new version, and a replacement of the one on disk: neither leaves anything.
        for version in [2, 1] {
            let error = store
                .save(&algorithm, false, &state_of(version))
                .unwrap_err();
            match (fault, &error) {
                (Fault::Full, SaveError::Write(_)) => {}
                (Fault::NanPolicy, SaveError::NonFinite(_)) => {
                    let text = error.to_string();
                    assert!(
                        text.contains("policy.safetensors") && text.contains("layers.0.weight"),
                        "{text}"
                    );
                }
                _ => panic!("unexpected error: {error}"),
            }
            assert_eq!(names(&dir), ["000000000001"], "{error}");
            let complete = store.complete().unwrap();
            assert_eq!(complete.len(), 1);
            assert_eq!(complete[0].state.env_steps, 100);
        }
    }
    algorithm.fault = None;
    let path = store.save(&algorithm, false, &state_of(2)).unwrap();
    assert_eq!(names(&dir), ["000000000001", "000000000002"]);
    assert_eq!(store.complete().unwrap()[0].path, path);
    tiny_ppo().load(&path).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_checkpoint_holding_a_non_finite_tensor_is_never_loaded() {
    let dir = scratch("non-finite-load");
    let store = CheckpointStore::new(dir.clone(), 3);
    store.recover().unwrap();
    let path = store
        .save(tiny_ppo().as_ref(), false, &state_of(1))
        .unwrap();
    for file in [
        "policy.safetensors",
        "value.safetensors",
        "optimizer.safetensors",
        "normalizer.safetensors",
    ] {
        let original = std::fs::read(path.join(file)).unwrap();
        poison(&path, file);
        let error = tiny_ppo().load(&path).unwrap_err().to_string();
        assert!(
            error.contains(file) && error.contains("non-finite"),
            "{file}: {error}"
        );
        std::fs::write(path.join(file), original).unwrap();
    }
    tiny_ppo().load(&path).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

/// Writes a NaN into the first floating-point tensor of `dir/file` (the file stays valid
/// safetensors of the same names and shapes).
fn poison(dir: &Path, file: &str) {
    let tensors = tch::Tensor::read_safetensors(dir.join(file)).unwrap();
    let (_, first) = tensors
        .iter()
        .find(|(_, t)| t.is_floating_point() && t.numel() > 0)
        .unwrap();
    let mut cell = first.flatten(0, -1).get(0);
    let _ = cell.fill_(f64::NAN);
    tch::Tensor::write_safetensors(&tensors, dir.join(file)).unwrap();
}

#[test]
fn a_refused_or_failing_final_checkpoint_is_counted_and_fails_the_run() {
    type Counter = fn(&Metrics) -> &AtomicU64;
    let refused: Counter = |m| &m.refused_checkpoints;
    let failed: Counter = |m| &m.checkpoint_write_failures;
    for (name, fault, counter) in [
        ("refused", Fault::NanPolicy, refused),
        ("failed", Fault::Full, failed),
    ] {
        let dir = scratch(name);
        // No service: the loop ends at once and writes its final checkpoint.
        let (_, chunks) = tokio::sync::mpsc::channel(1);
        let (policy, _) = tokio::sync::watch::channel(Arc::new(PolicyUpdate::default()));
        let metrics = Arc::new(Metrics::new(Vec::new(), 0));
        let trainer = Trainer {
            algorithm: Box::new(FaultyDisk {
                inner: tiny_ppo(),
                fault: Some(fault),
            }),
            chunks,
            queue_capacity: 1,
            policy,
            metrics: Arc::clone(&metrics),
            store: CheckpointStore::new(dir.join("checkpoints"), 3),
            state: TrainingState::default(),
            budget: Budget::default(),
            schedule: Schedule {
                checkpoint_every_updates: 0,
                checkpoint_every_seconds: 0.0,
                include_replay: false,
                progress_interval: Duration::from_secs(3600),
            },
            progress: ProgressWriter::open(
                &dir.join("metrics.csv"),
                &dir.join("metrics.jsonl"),
                Vec::new(),
                false,
            )
            .unwrap(),
            stop: Arc::new(AtomicBool::new(false)),
            on_end: None,
            judge: CheckpointJudge::new(
                sim_core::task::load_scenario("pendulum").unwrap(),
                dir.join("checkpoints"),
                dir.join("checkpoint_scores.csv"),
                dir.join("latest_episode.json"),
            ),
        };
        let error = trainer.run().unwrap_err().to_string();
        assert!(
            error.contains("the final checkpoint was not written"),
            "{name}: {error}"
        );
        assert_eq!(counter(&metrics).load(Ordering::Relaxed), 1, "{name}");
        assert!(names(&dir.join("checkpoints")).is_empty(), "{name}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
