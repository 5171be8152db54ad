//! The best checkpoint (`checkpoints/best/`): every checkpoint is judged by the scenario's
//! criterion, the best by score (then mean return) is kept beside the newest K and survives
//! their pruning, each judgement is a row of `checkpoint_scores.csv`, and a resumed run's judge
//! starts from the best on disk.

use std::path::PathBuf;

use gait_actor::criteria::{BEST_DIR, BestEvaluation, EVALUATION_FILE};
use gait_learner::algo::{self, Algorithm, AlgorithmConfig, NetworkConfig, PpoConfig};
use gait_learner::best::CheckpointJudge;
use gait_learner::checkpoint_store::{CheckpointStore, TrainingState};
use gait_proto::manifest;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-best-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// An untrained Pendulum policy (3 observations, 1 action) from `seed`.
fn pendulum_ppo(seed: u64) -> Box<dyn Algorithm> {
    let network = NetworkConfig {
        hidden: vec![16, 16],
        ..NetworkConfig::default()
    };
    algo::build(
        AlgorithmConfig::Ppo(PpoConfig::default()),
        &network,
        3,
        1,
        seed,
        tch::Device::Cpu,
    )
}

#[test]
fn the_best_of_the_judged_checkpoints_is_kept_beside_the_newest() {
    let dir = scratch("kept");
    let checkpoints = dir.join("checkpoints");
    let scores = dir.join("checkpoint_scores.csv");
    let scenario = sim_core::task::load_scenario("pendulum").unwrap();
    let store = CheckpointStore::new(checkpoints.clone(), 1);
    store.recover().unwrap();
    let episode = dir.join("latest_episode.json");
    let mut judge = CheckpointJudge::new(
        scenario.clone(),
        checkpoints.clone(),
        scores.clone(),
        episode.clone(),
    );
    let mut judged = Vec::new();
    for (version, seed) in [(1, 11), (2, 12), (3, 13), (4, 14)] {
        let state = TrainingState {
            version,
            env_steps: 1000 * version,
            ..TrainingState::default()
        };
        let path = store
            .save(pendulum_ppo(seed).as_ref(), false, &state)
            .unwrap();
        let (verdict, better) = judge.judge(&path, &state).unwrap();
        assert_eq!(
            verdict.checks.len(),
            1,
            "the pendulum's mean return: {verdict:?}"
        );
        let (_, policy) = gait_proto::policy_file::read_policy(&path).unwrap();
        judged.push((version, verdict, better, policy));
    }
    // The first is the best at first; each later one replaced it only when it ranked higher.
    assert!(judged[0].2);
    let mut best = &judged[0];
    for entry in &judged[1..] {
        assert_eq!(entry.2, entry.1.is_better_than(&best.1), "{entry:?}");
        if entry.2 {
            best = entry;
        }
    }
    let best_dir = checkpoints.join(BEST_DIR);
    let evaluation: BestEvaluation =
        serde_json::from_slice(&std::fs::read(best_dir.join(EVALUATION_FILE)).unwrap()).unwrap();
    assert_eq!(evaluation.version, best.0);
    assert_eq!(evaluation.verdict, best.1);
    assert_eq!(evaluation.env_steps, 1000 * best.0);
    // It is a complete checkpoint of its own (the newest K = 1 pruned the others).
    manifest::verify(&best_dir).unwrap();
    let (_, policy) = gait_proto::policy_file::read_policy(&best_dir).unwrap();
    assert_eq!(policy, best.3, "best/ holds the best checkpoint's policy");
    assert_eq!(store.complete().unwrap().len(), 1);
    // One CSV row per judgement, after the header.
    let csv = std::fs::read_to_string(&scores).unwrap();
    assert_eq!(csv.lines().count(), 1 + judged.len(), "{csv}");
    assert!(csv.starts_with("version,env_steps,wall_time_s,score,pass,mean_return,"));
    // A resumed run's judge knows the best; nothing is left half-installed.
    let resumed = CheckpointJudge::new(scenario, checkpoints.clone(), scores, episode.clone());
    // The pendulum has no body to animate.
    assert!(!episode.exists());
    assert_eq!(resumed.best().unwrap().version, best.0);
    let leftovers: Vec<_> = std::fs::read_dir(&checkpoints)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir_all(dir).unwrap();
}
