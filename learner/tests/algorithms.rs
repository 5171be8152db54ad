//! The learning algorithms (`gait_learner::algo`): GAE, PPO's log-probability and surrogate,
//! the observation normaliser, stale-chunk handling, exact resumption from checkpoints, and
//! (ignored by default, run in release) learning checks on Gymnasium's Pendulum-v1. Data
//! comes from the actor's own rollout (`gait_actor::Rollout`) through the wire boundary, in
//! one process (`gait_learner::in_process`):
//!
//! ```text
//! cargo test -p gait-learner --release --test algorithms -- --ignored --nocapture
//! ```

use std::path::{Path, PathBuf};

use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
use gait_actor::exploration;
use gait_learner::algo::normalizer::{ObservationNormalizer, RunningStats};
use gait_learner::algo::ppo::{ChunkValues, clipped_surrogate, gae, gaussian_log_prob, vtrace_gae};
use gait_learner::algo::{
    Activation, Algorithm, AlgorithmConfig, DdpgConfig, Ingest, Losses, NetworkConfig, PpoConfig,
    build,
};
use gait_learner::checkpoint_store::TrainingState;
use gait_learner::config::{ExperimentConfig, ResolvedScenario};
use gait_learner::in_process::{InProcess, InProcessOptions, policy_network};
use gait_learner::trajectory::Trajectory;
use gait_learner::wire;
use tch::{Device, Kind, Tensor};

fn close(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance * (1.0 + a.abs().max(b.abs()))
}

/// An empty scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-algo-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// An actor of `envs` Pendulum-v1 environments acting with `algorithm`'s policy.
fn pendulum_actor(
    config: &AlgorithmConfig,
    algorithm: &dyn Algorithm,
    envs: u32,
    chunk_steps: u32,
    seed: u64,
) -> InProcess {
    let options = InProcessOptions {
        scenario: "pendulum".into(),
        envs,
        chunk_steps,
        seed,
    };
    InProcess::new(&options, config, algorithm).unwrap()
}

/// One chunk per env of the algorithm's current policy.
fn collect(algorithm: &dyn Algorithm, actor: &mut InProcess) -> Vec<Trajectory> {
    actor.follow(algorithm).unwrap();
    actor.collect()
}

fn small_network() -> NetworkConfig {
    NetworkConfig {
        hidden: vec![16, 16],
        activation: Activation::Tanh,
        ..NetworkConfig::default()
    }
}

fn small_ppo() -> AlgorithmConfig {
    AlgorithmConfig::Ppo(PpoConfig {
        batch_steps: 64,
        minibatch_size: 16,
        epochs: 2,
        ..PpoConfig::default()
    })
}

/// [`small_ddpg`] with all three of TD3's changes.
fn small_td3() -> AlgorithmConfig {
    let AlgorithmConfig::Ddpg(ddpg) = small_ddpg() else {
        unreachable!()
    };
    AlgorithmConfig::Ddpg(DdpgConfig {
        twin_critics: true,
        target_policy_noise: 0.2,
        target_noise_clip: 0.5,
        policy_delay: 2,
        ..ddpg
    })
}

fn small_ddpg() -> AlgorithmConfig {
    AlgorithmConfig::Ddpg(DdpgConfig {
        batch_size: 16,
        replay_capacity: 100,
        learning_starts: 32,
        random_steps: 8,
        ..DdpgConfig::default()
    })
}

#[test]
fn gae_matches_a_hand_computed_example() {
    // γ 0.9, λ 0.8 (γλ = 0.72). Step 1 terminates (no bootstrap), step 2 is truncated
    // (bootstrap from its cut state, V = 10), step 3 bootstraps from V(observations[4]) = 2.5.
    let rewards = [1.0, 2.0, 3.0, 4.0];
    let values = [0.5, 1.0, 1.5, 2.0, 2.5];
    let terminated = [false, true, false, false];
    let truncated = [false, false, true, false];
    let chunk = ChunkValues {
        rewards: &rewards,
        values: &values,
        terminated: &terminated,
        truncated: &truncated,
        truncated_values: &[10.0],
    };
    let (advantages, returns) = gae(chunk, 0.9, 0.8);
    // δ = [1 + 0.9·1 − 0.5, 2 − 1, 3 + 0.9·10 − 1.5, 4 + 0.9·2.5 − 2] = [1.4, 1, 10.5, 4.25];
    // the recursion is cut after steps 1 and 2: A = [1.4 + 0.72·1, 1, 10.5, 4.25].
    let expected = [2.12, 1.0, 10.5, 4.25];
    for t in 0..4 {
        assert!(
            close(advantages[t].into(), expected[t], 1e-6),
            "A[{t}] = {}",
            advantages[t]
        );
        assert!(close(
            returns[t].into(),
            expected[t] + f64::from(values[t]),
            1e-6
        ));
    }
    // Without the truncation, step 2 bootstraps from values[3] and continues the recursion:
    // A₂ = 3 + 0.9·2 − 1.5 + 0.72·4.25 = 6.36.
    let uncut = ChunkValues {
        truncated: &[false; 4],
        truncated_values: &[],
        ..chunk
    };
    let (advantages, _) = gae(uncut, 0.9, 0.8);
    assert!(close(advantages[2].into(), 6.36, 1e-6), "{advantages:?}");
    assert!(close(advantages[1].into(), 1.0, 1e-6));
}

#[test]
fn vtrace_truncates_the_traces_and_is_gae_on_policy() {
    // γ 0.9, λ 0.8, ρ̄ = c̄ = 1, three steps, no episode end; V = [1, 2, 3, 4] (last bootstraps),
    // r = [1, 1, 1]: δ = [1 + 1.8 − 1, 1 + 2.7 − 2, 1 + 3.6 − 3] = [1.8, 1.7, 1.6].
    let rewards = [1.0, 1.0, 1.0];
    let values = [1.0, 2.0, 3.0, 4.0];
    let chunk = ChunkValues {
        rewards: &rewards,
        values: &values,
        terminated: &[false; 3],
        truncated: &[false; 3],
        truncated_values: &[],
    };
    // Importance weights w = [2, 0.5, 1]: ρ = [1, 0.5, 1], c = λ·[1, 0.5, 1] = [0.8, 0.4, 0.8].
    let log_ratios = [2f32.ln(), 0.5f32.ln(), 0.0];
    let (advantages, targets) = vtrace_gae(chunk, &log_ratios, 0.9, 0.8, (1.0, 1.0));
    // Â₂ = 1.6; Â₁ = 0.5·1.7 + 0.9·0.4·1.6 = 1.426; Â₀ = 1.8 + 0.9·0.8·1.426 = 2.82672.
    // A₂ = 1.6; A₁ = 1.7 + 0.576 = 2.276; A₀ = 1.8 + 0.9·0.8·1.426 = 2.82672.
    let expected_targets = [1.0 + 2.82672, 2.0 + 1.426, 3.0 + 1.6];
    let expected_advantages = [2.82672, 2.276, 1.6];
    for t in 0..3 {
        assert!(
            close(targets[t].into(), expected_targets[t], 1e-6),
            "{targets:?}"
        );
        assert!(
            close(advantages[t].into(), expected_advantages[t], 1e-6),
            "{advantages:?}"
        );
    }
    // On-policy it is GAE: Â = A = δ + γλ·A_next.
    let (advantages, targets) = vtrace_gae(chunk, &[0.0; 3], 0.9, 0.8, (1.0, 1.0));
    let (gae_advantages, gae_returns) = gae(chunk, 0.9, 0.8);
    assert_eq!(advantages, gae_advantages);
    assert_eq!(targets, gae_returns);
    assert!(close(
        advantages[0].into(),
        1.8 + 0.72 * (1.7 + 0.72 * 1.6),
        1e-6
    ));
}

#[test]
fn log_prob_of_the_wire_formula_equals_the_learners() {
    tch::set_num_threads(1);
    let (batch, actions) = (5usize, 3usize);
    let values = |k: usize, scale: f32| -> Vec<f32> {
        (0..k)
            .map(|i| scale * ((i as f32 * 0.731).sin() + 0.1))
            .collect()
    };
    let a = values(batch * actions, 1.7);
    let mean = values(batch * actions, -0.6);
    let log_std = vec![-0.5f32, 0.2, -1.3];
    let to = |v: &[f32]| Tensor::from_slice(v).view([batch as i64, actions as i64]);
    let learner = gaussian_log_prob(&to(&a), &to(&mean), &Tensor::from_slice(&log_std));
    let learner = Vec::<f32>::try_from(&learner).unwrap();
    for b in 0..batch {
        let row = b * actions..(b + 1) * actions;
        let wire = exploration::gaussian_log_prob(&a[row.clone()], &mean[row.clone()], &log_std);
        // The same formula in f64.
        let exact: f64 = (0..actions)
            .map(|i| {
                let s = f64::from(log_std[i]);
                let z = (f64::from(a[row.start + i]) - f64::from(mean[row.start + i])) / s.exp();
                -0.5 * z * z - s - 0.5 * (2.0 * std::f64::consts::PI).ln()
            })
            .sum();
        assert!(
            close(learner[b].into(), exact, 1e-6),
            "{} vs {exact}",
            learner[b]
        );
        assert!(close(wire, exact, 1e-6), "{wire} vs {exact}");
    }
}

#[test]
fn clipped_objective_is_the_policy_gradient_at_ratio_one() {
    tch::set_num_threads(1);
    let mean = Tensor::from_slice(&[0.3f32, -0.2, 0.5, 0.1, -0.7, 0.9])
        .view([3, 2])
        .set_requires_grad(true);
    let log_std = Tensor::from_slice(&[-0.4f32, 0.1]).set_requires_grad(true);
    let actions = Tensor::from_slice(&[0.5f32, 0.1, -0.3, 0.4, 0.0, 1.2]).view([3, 2]);
    let advantages = Tensor::from_slice(&[1.5f32, -0.7, 0.3]);
    let gradients = |loss: &Tensor| {
        let g = Tensor::run_backward(&[loss], &[&mean, &log_std], false, false);
        (
            Vec::<f32>::try_from(&g[0].reshape([-1])).unwrap(),
            Vec::<f32>::try_from(&g[1]).unwrap(),
        )
    };
    let log_prob = gaussian_log_prob(&actions, &mean, &log_std);
    let surrogate = clipped_surrogate(&log_prob, &log_prob.detach(), &advantages, 0.2);
    // At ratio 1 the loss is −mean(A) and its gradient is −mean(A ∇log π).
    assert!(close(
        surrogate.double_value(&[]),
        -(1.5 - 0.7 + 0.3) / 3.0,
        1e-6
    ));
    let (clipped_mean, clipped_std) = gradients(&surrogate);
    let log_prob = gaussian_log_prob(&actions, &mean, &log_std);
    let policy_gradient = -(&advantages * log_prob).mean(Kind::Float);
    let (pg_mean, pg_std) = gradients(&policy_gradient);
    for (x, y) in clipped_mean
        .iter()
        .chain(&clipped_std)
        .zip(pg_mean.iter().chain(&pg_std))
    {
        assert!(close((*x).into(), (*y).into(), 1e-6), "{x} vs {y}");
    }
    // Beyond the clip the positive-advantage sample stops pulling: zero gradient.
    let old = gaussian_log_prob(&actions, &mean, &log_std).detach() - 1.0; // ratio e > 1.2
    let surrogate = clipped_surrogate(
        &gaussian_log_prob(&actions, &mean, &log_std),
        &old,
        &advantages.ones_like(),
        0.2,
    );
    let (g_mean, _) = gradients(&surrogate);
    assert!(g_mean.iter().all(|&g| g == 0.0), "{g_mean:?}");
}

#[test]
fn normalizer_statistics_merge_like_one_batch() {
    let rows: Vec<f32> = (0..60)
        .map(|i| ((i * 37 % 11) as f32) * 0.5 - 2.0 + (i % 3) as f32 * 100.0)
        .collect();
    let mut whole = RunningStats::new(3);
    whole.add_rows(&rows);
    let mut parts = RunningStats::new(3);
    for piece in rows.chunks(3 * 7) {
        parts.add_rows(piece);
    }
    assert_eq!(whole.count, 20);
    assert_eq!(parts.count, 20);
    for c in 0..3 {
        let column: Vec<f64> = rows
            .iter()
            .skip(c)
            .step_by(3)
            .map(|&x| f64::from(x))
            .collect();
        let mean = column.iter().sum::<f64>() / 20.0;
        let variance = column.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 20.0;
        for stats in [&whole, &parts] {
            assert!(close(stats.mean[c], mean, 1e-12));
            assert!(close(stats.variance()[c], variance, 1e-12));
        }
    }
}

#[test]
fn one_outlier_moves_the_normalizer_little_and_a_shift_is_followed() {
    // 1000 rows of a component of spread ~1 around 2.
    let honest = |k: usize| 2.0 + ((k * 37 % 101) as f32 / 50.0 - 1.0);
    let rows: Vec<f32> = (0..1000).map(honest).collect();
    let mut normalizer = ObservationNormalizer::new(1, true, Device::Cpu);
    normalizer.observe(&rows);
    normalizer.commit();
    let before = normalizer.snapshot();
    // One observation at the validation bound among 255 honest ones.
    let mut poisoned: Vec<f32> = (0..255).map(honest).collect();
    poisoned.push(1e6);
    normalizer.observe(&poisoned);
    normalizer.commit();
    let after = normalizer.snapshot();
    assert!(after.std[0] < 1.2 * before.std[0], "{before:?} → {after:?}");
    assert!((after.mean[0] - before.mean[0]).abs() < 0.1, "{after:?}");
    // A genuine change of scale (×100) is followed within a few commits.
    for _ in 0..6 {
        let shifted: Vec<f32> = (0..4000).map(|k| 100.0 * honest(k)).collect();
        normalizer.observe(&shifted);
        normalizer.commit();
    }
    let followed = normalizer.snapshot();
    assert!(followed.std[0] > 20.0, "{followed:?}");
    // Statistics that would not be finite are not committed.
    normalizer.observe(&[f32::NAN]);
    normalizer.commit();
    assert_eq!(normalizer.snapshot(), followed);
    assert!(followed.is_finite());
}

/// The actor's own chunks (`gait_actor::Rollout`) of every built-in scenario, under PPO's
/// Gaussian and DDPG's Ornstein–Uhlenbeck exploration, pass every bound of the wire boundary,
/// episode ends included.
#[test]
fn honest_chunks_of_every_builtin_scenario_pass_the_wire_boundary() {
    for scenario in sim_core::task::builtin_scenarios() {
        for config in [small_ppo(), small_ddpg()] {
            let options = InProcessOptions {
                scenario: scenario.into(),
                envs: 1,
                chunk_steps: 64,
                seed: 5,
            };
            let env = ResolvedScenario::load(scenario).unwrap().build().unwrap();
            let algorithm = build(
                config.clone(),
                &small_network(),
                sim_core::task::Environment::observation_size(&env),
                sim_core::task::Environment::action_space(&env).len(),
                3,
                Device::Cpu,
            );
            let mut actor = InProcess::new(&options, &config, algorithm.as_ref()).unwrap();
            let mut episodes = 0;
            for _ in 0..4 {
                for chunk in actor.collect_chunks() {
                    episodes += chunk.episodes.len();
                    if let Err(rejection) = actor.decode(chunk) {
                        panic!("{scenario}, {config:?}: {}", rejection.message);
                    }
                }
            }
            let algorithm = wire::algorithm(&config);
            println!("{scenario}, {algorithm:?}: {episodes} episodes ended in 256 honest steps");
            assert!(episodes > 0, "{scenario}: the episode checks are exercised");
        }
    }
}

#[test]
fn configuration_defaults_are_the_studys_and_toml_is_strict() {
    let parsed = ExperimentConfig::parse("[ppo]\ngamma = 0.9\n", "test").unwrap();
    let AlgorithmConfig::Ppo(c) = &parsed.algorithm() else {
        panic!("expected PPO")
    };
    assert_eq!((c.gamma, c.gae_lambda, c.clip), (0.9, 0.95, 0.2));
    assert_eq!((c.policy_lr, c.value_lr), (3e-4, 1e-3));
    assert_eq!(parsed.network.hidden, vec![512, 512]);
    assert_eq!(parsed.network.activation, Activation::Tanh);
    assert!(
        !parsed.network.start_at_rest,
        "untrained excitations mid-range"
    );
    let parsed = ExperimentConfig::parse(
        "[experiment]\nalgorithm = \"ddpg\"\n[network]\nhidden = [64]\nactivation = \"relu\"\n",
        "test",
    )
    .unwrap();
    let AlgorithmConfig::Ddpg(c) = &parsed.algorithm() else {
        panic!("expected DDPG")
    };
    assert_eq!(
        (c.gamma, c.actor_lr, c.critic_lr, c.tau),
        (0.99, 3e-4, 3e-3, 0.001)
    );
    assert_eq!((c.batch_size, c.replay_capacity), (128, 50_000));
    // TD3's remedies are off: the study's DDPG.
    assert!(!c.twin_critics && c.target_policy_noise == 0.0 && c.policy_delay == 1);
    assert_eq!(parsed.network.activation, Activation::Relu);
    assert!(ExperimentConfig::parse("[ppo]\ngama = 0.9\n", "test").is_err());
    assert!(ExperimentConfig::parse("[experiment]\nalgorithm = \"sac\"\n", "test").is_err());
    let bad = AlgorithmConfig::Ppo(PpoConfig {
        gamma: 1.5,
        ..PpoConfig::default()
    });
    let message = bad
        .validate(&NetworkConfig::default())
        .unwrap_err()
        .to_string();
    assert!(message.contains("ppo.gamma"), "{message}");
    let bad = AlgorithmConfig::Ddpg(DdpgConfig {
        policy_delay: 0,
        ..DdpgConfig::default()
    });
    let message = bad
        .validate(&NetworkConfig::default())
        .unwrap_err()
        .to_string();
    assert!(message.contains("ddpg.policy_delay"), "{message}");
}

#[test]
fn policy_broadcast_has_the_wire_names_and_the_actor_reproduces_it() {
    tch::set_num_threads(1);
    let network = NetworkConfig {
        hidden: vec![8, 4],
        activation: Activation::Tanh,
        ..NetworkConfig::default()
    };
    let algorithm = build(small_ppo(), &network, 3, 2, 5, Device::Cpu);
    let update = wire::policy_update(&algorithm.policy());
    let shapes: Vec<(String, Vec<u32>)> = update
        .weights
        .iter()
        .map(|t| (t.name.clone(), t.shape.clone()))
        .collect();
    let expected = [
        ("layers.0.weight", vec![8, 3]),
        ("layers.0.bias", vec![8]),
        ("layers.1.weight", vec![4, 8]),
        ("layers.1.bias", vec![4]),
        ("layers.2.weight", vec![2, 4]),
        ("layers.2.bias", vec![2]),
        ("log_std", vec![2]),
    ];
    assert_eq!(shapes, expected.map(|(n, s)| (n.to_string(), s)).to_vec());
    let architecture = wire::policy_architecture(&algorithm.architecture());
    assert!(!architecture.tanh_output);
    assert_eq!(architecture.hidden, vec![8, 4]);
    // Plain-Rust forward pass against tch on the broadcast weights.
    let tensor = |name: &str| {
        let t = update.weights.iter().find(|t| t.name == name).unwrap();
        Tensor::from_slice(&t.data).reshape(t.shape.iter().map(|&d| d as i64).collect::<Vec<_>>())
    };
    let observation = [0.3f32, -0.8, 2.0];
    let mut x = Tensor::from_slice(&observation).view([1, 3]);
    for i in 0..3 {
        x = x.linear(
            &tensor(&format!("layers.{i}.weight")),
            Some(tensor(&format!("layers.{i}.bias"))),
        );
        if i < 2 {
            x = x.tanh();
        }
    }
    let expected = Vec::<f32>::try_from(&x.reshape([-1])).unwrap();
    let mut actor = policy_network(algorithm.as_ref()).unwrap();
    let mut action = [0.0f32; 2];
    actor.forward(&observation, 1, &mut action);
    for (a, e) in action.iter().zip(&expected) {
        assert!(close((*a).into(), (*e).into(), 1e-5), "{a} vs {e}");
    }
    // DDPG's actor is a tanh MLP without log_std.
    let ddpg = build(small_ddpg(), &network, 3, 2, 5, Device::Cpu);
    assert!(ddpg.architecture().tanh_output);
    assert!(ddpg.policy().tensors.iter().all(|t| t.name != "log_std"));
}

/// The actions of `algorithm`'s broadcast policy for 64 observations in ±2, observation-major.
fn policy_actions(algorithm: &dyn Algorithm) -> Vec<f64> {
    let mut network = policy_network(algorithm).unwrap();
    let (observations, actions) = (network.observation_size(), network.action_size());
    let inputs: Vec<f32> = (0..64 * observations)
        .map(|i| ((i * 37 % 101) as f32 / 25.0) - 2.0)
        .collect();
    let mut out = vec![0.0f32; 64 * actions];
    network.forward(&inputs, 64, &mut out);
    out.into_iter().map(f64::from).collect()
}

#[test]
fn centred_actions_are_the_untrained_policys_mean() {
    tch::set_num_threads(1);
    let centre = [-0.9, 0.5];
    let mut ppo = build(small_ppo(), &small_network(), 3, 2, 5, Device::Cpu);
    ppo.centre_actions_on(&centre);
    for (i, a) in policy_actions(ppo.as_ref()).iter().enumerate() {
        assert!(
            close(*a, centre[i % 2], 0.02),
            "PPO: {a} vs {}",
            centre[i % 2]
        );
    }
    // DDPG's tanh actor has PyTorch's default initialisation, whose output is not near 0: the
    // centring adds atanh(centre) before the tanh of every output.
    let mut ddpg = build(small_ddpg(), &small_network(), 3, 2, 5, Device::Cpu);
    let before = policy_actions(ddpg.as_ref());
    ddpg.centre_actions_on(&centre);
    let after = policy_actions(ddpg.as_ref());
    for (i, (b, a)) in before.iter().zip(&after).enumerate() {
        let shift = a.atanh() - b.atanh();
        let expected = f64::atanh(centre[i % 2]);
        assert!(close(shift, expected, 1e-3), "DDPG: {b} → {a}");
    }
}

#[test]
fn stale_chunks_are_dropped_and_counted() {
    tch::set_num_threads(1);
    let config = AlgorithmConfig::Ppo(PpoConfig {
        batch_steps: 32,
        minibatch_size: 32,
        epochs: 1,
        max_policy_lag: 1,
        ..PpoConfig::default()
    });
    let mut algorithm = build(config.clone(), &small_network(), 3, 1, 1, Device::Cpu);
    let mut actor = pendulum_actor(&config, algorithm.as_ref(), 1, 32, 2);
    // The training loop's counters, fed with what the algorithm says it did.
    let mut counters = TrainingState::default();
    for _ in 0..3 {
        for trajectory in collect(algorithm.as_ref(), &mut actor) {
            let ingest = algorithm.ingest(trajectory);
            assert_eq!(ingest, Ingest::Accepted { steps: 32, lag: 0 });
            counters.count(ingest, 0);
        }
        assert!(algorithm.ready());
        algorithm.update();
    }
    assert_eq!(algorithm.version(), 3);
    actor.follow(algorithm.as_ref()).unwrap();
    let mut chunk = actor.collect_chunks().remove(0);
    chunk.policy_version = 1;
    let ingest = algorithm.ingest(actor.decode(chunk.clone()).unwrap());
    assert_eq!(ingest, Ingest::Stale { steps: 32, lag: 2 });
    counters.count(ingest, 0);
    assert!(
        !algorithm.ready(),
        "a stale chunk adds nothing to the batch"
    );
    chunk.policy_version = 2;
    let ingest = algorithm.ingest(actor.decode(chunk.clone()).unwrap());
    assert_eq!(ingest, Ingest::Accepted { steps: 32, lag: 1 });
    counters.count(ingest, 0);
    assert_eq!(counters.stale_chunks, 1);
    assert_eq!(counters.stale_steps, 32);
    assert_eq!(counters.accepted_chunks, 4);
    assert_eq!(counters.env_steps - counters.stale_steps, 128);
    assert!(close(counters.mean_policy_lag(), 0.25, 1e-12));
    // DDPG is off-policy: old chunks are kept.
    let mut ddpg = build(small_ddpg(), &small_network(), 3, 1, 1, Device::Cpu);
    for _ in 0..3 {
        ddpg.ingest(actor.decode(chunk.clone()).unwrap());
        ddpg.update();
    }
    chunk.policy_version = 0;
    let ingest = ddpg.ingest(actor.decode(chunk).unwrap());
    assert_eq!(
        ingest,
        Ingest::Accepted { steps: 32, lag: 3 },
        "never stale"
    );
}

/// The approximate KL and the behaviour KL of one PPO update.
fn kl_of(stats: &gait_learner::algo::UpdateStats) -> (f64, f64, f64) {
    match stats.losses {
        Losses::Ppo {
            approx_kl,
            behaviour_kl,
            stopped_at_target_kl,
            ..
        } => (approx_kl, behaviour_kl, stopped_at_target_kl),
        Losses::Ddpg { .. } => panic!("a PPO update"),
    }
}

#[test]
fn ppo_measures_kl_against_its_own_policy_and_stops_at_target_kl() {
    tch::set_num_threads(1);
    // One gradient step per update: its KL is measured before the step, so against the
    // learner's own policy it is 0 and against an older behaviour policy it is the lag's
    // (without observation normalisation, whose statistics would move the policy too).
    let one_step = AlgorithmConfig::Ppo(PpoConfig {
        batch_steps: 64,
        minibatch_size: 64,
        epochs: 1,
        policy_lr: 3e-2,
        normalize_observations: false,
        ..PpoConfig::default()
    });
    let mut algorithm = build(one_step.clone(), &small_network(), 3, 1, 5, Device::Cpu);
    let mut actor = pendulum_actor(&one_step, algorithm.as_ref(), 2, 32, 6);
    let first = collect(algorithm.as_ref(), &mut actor);
    let lagging = collect(algorithm.as_ref(), &mut actor); // acted by version 0 too
    first.into_iter().for_each(|t| {
        algorithm.ingest(t);
    });
    let (approx_kl, behaviour_kl, stopped) = kl_of(&algorithm.update());
    assert!(approx_kl.abs() < 1e-5, "fresh data: approx KL {approx_kl}");
    assert!(
        (behaviour_kl - approx_kl).abs() < 1e-5,
        "fresh data: {behaviour_kl}"
    );
    assert_eq!(stopped, 0.0);
    lagging.into_iter().for_each(|t| {
        assert_eq!(algorithm.ingest(t), Ingest::Accepted { steps: 32, lag: 1 });
    });
    let (approx_kl, behaviour_kl, _) = kl_of(&algorithm.update());
    assert!(approx_kl.abs() < 1e-5, "lag-1 data: approx KL {approx_kl}");
    assert!(
        behaviour_kl > 1e-3,
        "lag-1 data: behaviour KL {behaviour_kl}"
    );

    // Many epochs at a high learning rate: with `target_kl` the update stops once the policy
    // has moved 1.5 × target_kl from where it started, and says so.
    let many_epochs = |target_kl| {
        AlgorithmConfig::Ppo(PpoConfig {
            batch_steps: 64,
            minibatch_size: 16,
            epochs: 50,
            policy_lr: 1e-2,
            target_kl,
            ..PpoConfig::default()
        })
    };
    let full_steps = 50 * 64 / 16;
    for (target_kl, stops) in [(None, false), (Some(1e-3), true)] {
        let config = many_epochs(target_kl);
        let mut algorithm = build(config.clone(), &small_network(), 3, 1, 7, Device::Cpu);
        let mut actor = pendulum_actor(&config, algorithm.as_ref(), 2, 32, 8);
        collect(algorithm.as_ref(), &mut actor)
            .into_iter()
            .for_each(|t| {
                algorithm.ingest(t);
            });
        let stats = algorithm.update();
        let (_, _, stopped) = kl_of(&stats);
        assert_eq!(stopped == 1.0, stops, "target_kl {target_kl:?}");
        if stops {
            assert!(
                (1..full_steps).contains(&stats.gradient_steps),
                "stopped after {} of {full_steps} steps",
                stats.gradient_steps
            );
            assert_eq!(
                algorithm.version(),
                1,
                "a stopped update is still an update"
            );
        } else {
            assert_eq!(stats.gradient_steps, full_steps);
        }
    }
}

/// Every file of two checkpoint directories, byte for byte.
fn assert_same_checkpoints(a: &Path, b: &Path) {
    let mut names: Vec<_> = std::fs::read_dir(a)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    let mut other: Vec<_> = std::fs::read_dir(b)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    other.sort();
    assert_eq!(names, other);
    for name in names {
        let (x, y) = (
            std::fs::read(a.join(&name)).unwrap(),
            std::fs::read(b.join(&name)).unwrap(),
        );
        assert!(x == y, "{name:?} differs");
    }
}

/// Runs `updates` updates, saves (with a partial batch or replay pending), restores into a
/// learner built from another seed, then feeds both the same data: weights, optimiser state,
/// normaliser, generator and counters must stay bit-identical.
fn resumes_exactly(config: AlgorithmConfig, envs: u32, chunk: u32, name: &str) {
    tch::set_num_threads(1);
    let network = small_network();
    let mut original = build(config.clone(), &network, 3, 1, 11, Device::Cpu);
    let mut actor = pendulum_actor(&config, original.as_ref(), envs, chunk, 12);
    let mut updates = 0;
    while updates < 3 {
        for trajectory in collect(original.as_ref(), &mut actor) {
            original.ingest(trajectory);
        }
        while original.ready() {
            original.update();
            updates += 1;
        }
    }
    // Some data past the last update, so pending batch / normaliser state is checkpointed too.
    let extra = collect(original.as_ref(), &mut actor).remove(0);
    original.ingest(extra);
    let dir = scratch(name);
    let saved = dir.join("saved");
    std::fs::create_dir(&saved).unwrap();
    original.save(&saved, true).unwrap();
    let mut resumed = build(config, &network, 3, 1, 99, Device::Cpu);
    assert_ne!(resumed.policy(), original.policy());
    resumed.load(&saved).unwrap();
    assert_eq!(resumed.policy(), original.policy());
    assert_eq!(resumed.version(), original.version());
    for _ in 0..2 {
        for trajectory in collect(original.as_ref(), &mut actor) {
            assert_eq!(
                original.ingest(trajectory.clone()),
                resumed.ingest(trajectory)
            );
        }
        while original.ready() {
            assert!(resumed.ready());
            let (a, b) = (original.update(), resumed.update());
            assert_eq!(
                (a.version, a.samples, &a.losses),
                (b.version, b.samples, &b.losses)
            );
        }
        assert!(!resumed.ready());
    }
    assert!(original.version() > 3);
    assert_eq!(resumed.policy(), original.policy());
    let (a, b) = (dir.join("a"), dir.join("b"));
    std::fs::create_dir(&a).unwrap();
    std::fs::create_dir(&b).unwrap();
    original.save(&a, true).unwrap();
    resumed.save(&b, true).unwrap();
    assert_same_checkpoints(&a, &b);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ppo_resumes_exactly_from_a_checkpoint() {
    resumes_exactly(small_ppo(), 4, 16, "ppo");
}

#[test]
fn ddpg_resumes_exactly_from_a_checkpoint() {
    // A 100-transition replay overflows during the run, so the ring position matters.
    resumes_exactly(small_ddpg(), 1, 24, "ddpg");
}

#[test]
fn td3_resumes_exactly_from_a_checkpoint() {
    // The second critic, the target-noise draws and the delay's count all carry over.
    resumes_exactly(small_td3(), 1, 24, "td3");
}

/// TD3's delayed policy updates: with a delay longer than an update's gradient steps the actor
/// (the broadcast policy) does not move while the critics learn; without it, it does. A twin
/// checkpoint holds the second critic and loads only into a twin learner.
#[test]
fn td3_delays_the_actor_and_keeps_its_second_critic() {
    tch::set_num_threads(1);
    let network = small_network();
    let updated = |config: AlgorithmConfig| {
        let mut algorithm = build(config.clone(), &network, 3, 1, 5, Device::Cpu);
        let before = algorithm.policy();
        let mut actor = pendulum_actor(&config, algorithm.as_ref(), 1, 24, 6);
        let mut critic_losses = Vec::new();
        while critic_losses.is_empty() {
            for trajectory in collect(algorithm.as_ref(), &mut actor) {
                algorithm.ingest(trajectory);
            }
            while algorithm.ready() {
                let stats = algorithm.update();
                assert!(stats.gradient_steps > 0 && stats.gradient_steps < 1000);
                let Losses::Ddpg { critic_loss, .. } = stats.losses else {
                    panic!("DDPG losses")
                };
                critic_losses.push(critic_loss);
            }
        }
        (algorithm, before, critic_losses)
    };
    let AlgorithmConfig::Ddpg(td3) = small_td3() else {
        unreachable!()
    };
    let (held, before, losses) = updated(AlgorithmConfig::Ddpg(DdpgConfig {
        policy_delay: 1000,
        ..td3.clone()
    }));
    assert_eq!(held.policy().tensors, before.tensors, "the actor waited");
    assert!(
        losses.iter().all(|l| l.is_finite() && *l > 0.0),
        "{losses:?}"
    );
    let (moved, before, _) = updated(AlgorithmConfig::Ddpg(td3));
    assert_ne!(moved.policy().tensors, before.tensors, "the actor stepped");

    let dir = scratch("td3_twin");
    moved.save(&dir, false).unwrap();
    for file in ["critic2.safetensors", "target_critic2.safetensors"] {
        assert!(dir.join(file).exists(), "{file}");
    }
    let mut single = build(small_ddpg(), &network, 3, 1, 2, Device::Cpu);
    let message = single.load(&dir).unwrap_err().to_string();
    assert!(message.contains("twin_critics"), "{message}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn checkpoint_errors_name_the_file_and_the_problem() {
    tch::set_num_threads(1);
    let dir = scratch("errors");
    let ddpg = build(small_ddpg(), &small_network(), 3, 1, 1, Device::Cpu);
    ddpg.save(&dir, false).unwrap();
    assert!(!dir.join("replay.safetensors").exists());
    // Saved without its replay: loads with an empty buffer, waiting for learning_starts again.
    let mut other = build(small_ddpg(), &small_network(), 3, 1, 2, Device::Cpu);
    other.load(&dir).unwrap();
    assert!(!other.ready());
    // Another network width.
    let wider = NetworkConfig {
        hidden: vec![16, 32],
        ..small_network()
    };
    let mut other = build(small_ddpg(), &wider, 3, 1, 2, Device::Cpu);
    let message = other.load(&dir).unwrap_err().to_string();
    assert!(
        message.contains("state.json") && message.contains("hidden"),
        "{message}"
    );
    // Another algorithm.
    let mut other = build(small_ppo(), &small_network(), 3, 1, 2, Device::Cpu);
    let message = other.load(&dir).unwrap_err().to_string();
    assert!(message.contains("algorithm"), "{message}");
    // A missing file.
    std::fs::remove_file(dir.join("critic.safetensors")).unwrap();
    let mut other = build(small_ddpg(), &small_network(), 3, 1, 2, Device::Cpu);
    let message = other.load(&dir).unwrap_err().to_string();
    assert!(
        message.contains("critic.safetensors") && message.contains("missing"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Mean return of 100 deterministic Pendulum-v1 episodes of the algorithm's current policy.
fn evaluate_pendulum(algorithm: &dyn Algorithm) -> f64 {
    let mut policy = policy_network(algorithm).unwrap();
    let scenario = ResolvedScenario::load("pendulum").unwrap().config;
    let options = EvaluateOptions {
        episodes: 100,
        duration_s: 0.0,
        seed: 1_000_000,
        trajectory: false,
        initial_phase: 0.0,
    };
    let response = evaluate_policy(&scenario, &mut policy, &options).unwrap();
    let returns: Vec<f64> = response.episodes.iter().map(|e| e.total_return).collect();
    returns.iter().sum::<f64>() / returns.len() as f64
}

/// Trains on Pendulum-v1, printing the learning curve (training episodes' mean return per
/// update, and every tenth of the run the 100-episode deterministic evaluation); returns the
/// final evaluation.
fn learn_pendulum(
    config: AlgorithmConfig,
    network: NetworkConfig,
    envs: u32,
    chunk_steps: u32,
    env_steps: u64,
) -> f64 {
    tch::set_num_threads(1);
    let mut algorithm = build(config.clone(), &network, 3, 1, 1, Device::Cpu);
    let mut actor = pendulum_actor(&config, algorithm.as_ref(), envs, chunk_steps, 2);
    let start = std::time::Instant::now();
    let (report_every, evaluate_every) = (env_steps / 40, env_steps / 10);
    let (mut next_report, mut next_evaluation) = (0, evaluate_every);
    actor
        .train(algorithm.as_mut(), env_steps, |progress, algorithm| {
            if progress.env_steps >= next_report {
                next_report = (progress.env_steps / report_every + 1) * report_every;
                let metrics: Vec<String> = progress
                    .update
                    .metrics()
                    .iter()
                    .skip(4)
                    .map(|(k, v)| format!("{k} {v:.3}"))
                    .collect();
                eprintln!(
                    "{:>8} steps {:>7.1} s  training return {:>8.1}  {}",
                    progress.env_steps,
                    progress.elapsed_s,
                    progress.mean_return.unwrap_or(f64::NAN),
                    metrics.join("  ")
                );
            }
            if progress.env_steps >= next_evaluation {
                next_evaluation = (progress.env_steps / evaluate_every + 1) * evaluate_every;
                eprintln!(
                    "{:>8} steps {:>7.1} s  EVALUATION mean return {:.1}",
                    progress.env_steps,
                    progress.elapsed_s,
                    evaluate_pendulum(algorithm)
                );
            }
        })
        .unwrap();
    let mean = evaluate_pendulum(algorithm.as_ref());
    eprintln!(
        "{env_steps} steps in {:.1} s; evaluation over 100 episodes: mean return {mean:.1}",
        start.elapsed().as_secs_f64()
    );
    mean
}

// The learning checks' hyper-parameters are the ones `configs/pendulum_ppo.toml` and
// `configs/pendulum_ddpg.toml` use for the distributed runs.

#[test]
#[ignore = "learning check, about a minute in release: cargo test --release -- --ignored"]
fn ppo_learns_pendulum() {
    // Stable-Baselines3 zoo's Pendulum-v1 PPO (4 envs × 1024 steps, 10 epochs, λ 0.95, clip
    // 0.2, no entropy bonus) without its state-dependent exploration, for which γ 0.95 (zoo
    // 0.9), lr 3e-4 (zoo 1e-3) and minibatches of 64 learn most steadily: −200 by about 100k
    // steps, about −178 from 150k on (seeds 1–3).
    let config = AlgorithmConfig::Ppo(PpoConfig {
        gamma: 0.95,
        gae_lambda: 0.95,
        clip: 0.2,
        policy_lr: 3e-4,
        value_lr: 1e-3,
        epochs: 10,
        minibatch_size: 64,
        batch_steps: 4096,
        entropy_coef: 0.0,
        initial_log_std: 0.0,
        ..PpoConfig::default()
    });
    let network = NetworkConfig {
        hidden: vec![64, 64],
        activation: Activation::Tanh,
        ..NetworkConfig::default()
    };
    let mean = learn_pendulum(config, network, 4, 1024, 300_000);
    assert!(mean >= -200.0, "mean return {mean}");
}

#[test]
#[ignore = "learning check, minutes in release: cargo test --release -- --ignored"]
fn ddpg_learns_pendulum() {
    let (config, network) = pendulum_ddpg();
    let mean = learn_pendulum(AlgorithmConfig::Ddpg(config), network, 1, 10, 30_000);
    assert!(mean >= -200.0, "mean return {mean}");
}

/// Stable-Baselines3 zoo's Pendulum-v1 DDPG (γ 0.98, lr 1e-3, [400, 300] ReLU,
/// learning_starts 10,000, one gradient step per environment step) with SB3's default τ
/// 0.005 and Ornstein–Uhlenbeck noise σ 0.1 in place of the zoo's Gaussian 0.1.
fn pendulum_ddpg() -> (DdpgConfig, NetworkConfig) {
    let config = DdpgConfig {
        gamma: 0.98,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        tau: 0.005,
        batch_size: 128,
        replay_capacity: 50_000,
        learning_starts: 10_000,
        updates_per_step: 1.0,
        ou_theta: 0.15,
        ou_sigma: 0.1,
        random_steps: 0,
        ..DdpgConfig::default()
    };
    let network = NetworkConfig {
        hidden: vec![400, 300],
        activation: Activation::Relu,
        ..NetworkConfig::default()
    };
    (config, network)
}

#[test]
#[ignore = "learning check, minutes in release: cargo test --release -- --ignored"]
fn td3_learns_pendulum() {
    // The DDPG check above with TD3's three changes at Fujimoto et al. 2018's values (twin
    // critics, target noise 0.2 clipped at 0.5, the actor every second critic step), as
    // Stable-Baselines3 zoo's Pendulum-v1 TD3 (γ 0.98, lr 1e-3, [400, 300] ReLU).
    let (ddpg, network) = pendulum_ddpg();
    let config = AlgorithmConfig::Ddpg(DdpgConfig {
        twin_critics: true,
        target_policy_noise: 0.2,
        target_noise_clip: 0.5,
        policy_delay: 2,
        ..ddpg
    });
    let mean = learn_pendulum(config, network, 1, 10, 30_000);
    assert!(mean >= -200.0, "mean return {mean}");
}
