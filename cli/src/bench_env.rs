//! `gait bench env`: environment steps per second on one core, with observation and reward,
//! against the bare simulator step of the same model in the same process.

use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_core::Simulator;
use sim_core::task::{Environment, TaskEnv, VectorEnv, load_scenario};

use crate::args::BenchEnvArgs;

/// Runs `--envs` environments of the scenario for `--steps` batch steps with uniform random
/// actions (episodes end and reset as in training), then the bare simulator for as many control
/// steps, and prints both rates and their ratio.
pub fn run(args: &BenchEnvArgs) -> anyhow::Result<()> {
    let config = load_scenario(&args.scenario)?;
    let envs = TaskEnv::batch(&config, args.envs)?;
    let mut batch = VectorEnv::new(envs, 1, 0);
    let space = batch.envs()[0].action_space().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut actions = vec![0.0; batch.len() * space.len()];
    let mut episodes = 0usize;
    let start = Instant::now();
    for _ in 0..args.steps {
        for (k, a) in actions.iter_mut().enumerate() {
            let i = k % space.len();
            *a = rng.random_range(space.low[i]..=space.high[i]);
        }
        batch.step(&actions);
        episodes += batch
            .steps
            .iter()
            .filter(|s| s.result.status.is_done())
            .count();
    }
    let env_wall = start.elapsed().as_secs_f64();
    let env_steps = (args.steps * batch.len()) as f64;
    let env_rate = env_steps / env_wall;
    println!(
        "scenario={} envs={} observations={} actions={} steps={} episodes_ended={episodes}",
        config.name,
        batch.len(),
        batch.observation_size(),
        space.len(),
        env_steps
    );
    println!(
        "env: {env_rate:.0} steps/s ({:.1} µs per step, {:.0}× real time)",
        1e6 / env_rate,
        env_rate * batch.envs()[0].control_interval_s()
    );
    // Baseline: the bare simulator step of the same model at the default state, same controls
    // interval, no observation or reward.
    // The kick's body–ball coupling and the pendulum have no bare-simulator equivalent.
    let imitation = match &batch.envs()[0] {
        TaskEnv::Imitation(env) => Some(env),
        TaskEnv::Kick(_) | TaskEnv::Pendulum(_) => None,
    };
    if let Some(env) = imitation {
        let model = env.model().clone();
        let dt = env.control_interval_s();
        let mut sim = Simulator::new(model.clone());
        let initial = env.state().clone();
        let mut state = initial.clone();
        let controls = model.default_controls();
        let start = Instant::now();
        let steps = args.steps * batch.len();
        for _ in 0..steps {
            if sim.step(&mut state, &controls, dt).is_err() || state.time_s > 2.0 {
                state = initial.clone();
            }
        }
        let sim_rate = steps as f64 / start.elapsed().as_secs_f64();
        println!("simulator alone: {sim_rate:.0} steps/s");
        println!(
            "env_steps_per_s={env_rate:.0} ratio_to_simulator={:.2}",
            env_rate / sim_rate
        );
    } else {
        println!("env_steps_per_s={env_rate:.0}");
    }
    Ok(())
}
