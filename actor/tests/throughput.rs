//! Env steps per second of one actor core on `walk_torque`, inference included (ignored by
//! default; run in release):
//!
//! ```text
//! cargo test -p gait-actor --release --test throughput -- --ignored --nocapture
//! ```
//!
//! Prints, for 2×256 and 2×512 tanh networks: the environments alone with random actions, the
//! forward pass alone, and the whole rollout step (forward, Gaussian sampling, action mapping,
//! environment step, chunk assembly).

mod common;

use std::time::Instant;

use common::{ppo_spec, random_update};
use gait_actor::rollout::build_environments;
use gait_actor::{PolicyNetwork, Rollout};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_core::task::{Environment, VectorEnv};

const ENVS: usize = 16;
const STEPS: usize = 1500;

#[test]
#[ignore = "a measurement: run in release with --ignored --nocapture"]
fn walk_torque_steps_per_second() {
    let probe = ppo_spec("walk_torque", 1, 1, &[1], 1, 1);
    let envs = build_environments(&probe, ENVS).unwrap();
    let (obs, act) = (envs[0].observation_size(), envs[0].action_space().len());
    let space = envs[0].action_space().clone();
    // The environments alone, uniform random actions.
    let mut batch = VectorEnv::new(envs, 1, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut actions = vec![0.0; ENVS * act];
    let start = Instant::now();
    for _ in 0..STEPS {
        for (k, a) in actions.iter_mut().enumerate() {
            let i = k % act;
            *a = rng.random_range(space.low[i]..=space.high[i]);
        }
        batch.step(&actions);
    }
    let env_rate = (STEPS * ENVS) as f64 / start.elapsed().as_secs_f64();
    println!("walk_torque: {obs} observations, {act} actions, {ENVS} envs");
    println!("environments alone: {env_rate:.0} env steps/s");
    for hidden in [[256u32, 256], [512, 512]] {
        let spec = ppo_spec(
            "walk_torque",
            obs as u32,
            act as u32,
            &hidden,
            ENVS as u32,
            64,
        );
        let arch = spec.policy.clone().unwrap();
        let update = random_update(&arch, 1, 5);
        let mut net = PolicyNetwork::from_update(&arch, &update).unwrap();
        let input: Vec<f32> = (0..ENVS * obs).map(|k| (k % 17) as f32 * 0.1).collect();
        let mut out = vec![0.0; ENVS * act];
        let reps = 3000;
        net.forward(&input, ENVS, &mut out);
        let start = Instant::now();
        for _ in 0..reps {
            net.forward(&input, ENVS, &mut out);
        }
        let per_row = start.elapsed().as_secs_f64() / (reps * ENVS) as f64;
        let macs =
            obs * hidden[0] as usize + (hidden[0] * hidden[1]) as usize + hidden[1] as usize * act;
        println!(
            "{}x{} tanh: forward {:.2} µs per env ({:.1} GFLOP/s)",
            hidden[0],
            hidden[1],
            per_row * 1e6,
            2.0 * macs as f64 / per_row * 1e-9
        );
        let mut rollout = Rollout::new(&spec, ENVS, net).unwrap();
        let mut chunks = Vec::new();
        for _ in 0..64 {
            rollout.step(&mut chunks);
        }
        let start = Instant::now();
        for _ in 0..STEPS {
            rollout.step(&mut chunks);
        }
        let rate = (STEPS * ENVS) as f64 / start.elapsed().as_secs_f64();
        println!(
            "{}x{} tanh: rollout {rate:.0} env steps/s ({:.1} µs per env step; {} chunks)",
            hidden[0],
            hidden[1],
            1e6 / rate,
            chunks.len()
        );
    }
}
