//! `gait scenario`: the built-in scenarios, and what one holds: its configuration, observation
//! layout (every index named), actions and reward terms.

use sim_core::task::scenario::builtin_scenario_text;
use sim_core::task::{Environment, TaskEnv, builtin_scenarios, load_scenario};

/// One line per built-in scenario.
pub fn list() -> anyhow::Result<()> {
    for name in builtin_scenarios() {
        let config = load_scenario(name)?;
        println!("{name:<20} {}", config.description);
    }
    Ok(())
}

/// Prints the configuration of `source` (built-in name or file) and the environment it builds.
pub fn show(source: &str) -> anyhow::Result<()> {
    let config = load_scenario(source)?;
    if let Some(text) = builtin_scenario_text(source) {
        println!("# built-in scenario '{source}' (defaults apply to every key not set)\n{text}");
    }
    let env = TaskEnv::new(&config)?;
    println!(
        "control interval: {} s, horizon: {} steps",
        env.control_interval_s(),
        config.episode.horizon_steps
    );
    let imitation = match &env {
        TaskEnv::Imitation(imitation) => Some(imitation),
        TaskEnv::Kick(_) | TaskEnv::Pendulum(_) => None,
    };
    if let Some(imitation) = imitation {
        let reference = imitation.reference();
        println!(
            "reference: {} ({} samples, {:.3} s clip, {}, {:.2} m/s)",
            reference.name(),
            reference.samples(),
            reference.clip_duration_s(),
            if reference.is_cyclic() {
                "cyclic"
            } else {
                "one-off"
            },
            reference.speed_m_per_s()
        );
        println!("observation ({} values):", env.observation_size());
        for (i, name) in imitation.observation_layout().names().iter().enumerate() {
            println!("  {i:>4}  {name}");
        }
    } else {
        println!("observation: {} values", env.observation_size());
    }
    let space = env.action_space();
    println!("actions ({}):", space.len());
    for (i, name) in space.names.iter().enumerate() {
        println!("  {i:>4}  {name:<18} [{}, {}]", space.low[i], space.high[i]);
    }
    println!("reward terms: {}", env.reward_terms().join(", "));
    Ok(())
}
