//! sim-core's Pendulum-v1 against Gymnasium's, step for step
//! (`scripts/gymnasium_pendulum_reference.py`).

mod common;

use std::io::Write;
use std::process::{Command, Stdio};

use serde::Deserialize;
use sim_core::task::pendulum::Pendulum;
use sim_core::task::{Environment, EpisodeStatus};

#[derive(Deserialize)]
struct Reference {
    gymnasium: String,
    cases: Vec<Vec<Step>>,
}

#[derive(Deserialize)]
struct Step {
    angle: f64,
    speed: f64,
    observation: Vec<f64>,
    reward: f64,
    truncated: bool,
}

/// Starts (θ, θ̇) and torque sequences: hanging, near upright, spinning past the speed clip;
/// smooth, saturating and out-of-range torques.
fn cases() -> Vec<(f64, f64, Vec<f64>)> {
    let smooth = (0..200).map(|k| 2.0 * (k as f64 * 0.1).sin()).collect();
    let bang = (0..200)
        .map(|k| if (k / 15) % 2 == 0 { 5.0 } else { -5.0 })
        .collect();
    let small = (0..200).map(|k| 0.3 * (k as f64 * 0.37).cos()).collect();
    vec![
        (std::f64::consts::PI, 0.0, bang),
        (0.05, -0.2, small),
        (-2.0, 7.5, smooth),
    ]
}

#[test]
fn pendulum_matches_gymnasium_step_for_step() {
    let cases = cases();
    let input: Vec<serde_json::Value> = cases
        .iter()
        .map(|(angle, speed, torques)| {
            serde_json::json!({"angle": angle, "speed": speed, "torques": torques})
        })
        .collect();
    let mut child = Command::new(common::python())
        .arg("scripts/gymnasium_pendulum_reference.py")
        .current_dir(common::repo_root())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&input).unwrap().as_bytes())
        .unwrap();
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let reference: Reference = serde_json::from_slice(&output.stdout).unwrap();

    let mut worst_state: f64 = 0.0;
    let mut worst_reward: f64 = 0.0;
    for ((angle, speed, torques), expected) in cases.iter().zip(&reference.cases) {
        let mut env = Pendulum::new();
        let (mut obs, mut terms) = ([0.0; 3], [0.0; 3]);
        env.reset(0, &mut obs);
        env.angle_rad = *angle;
        env.speed_rad_per_s = *speed;
        for (u, step) in torques.iter().zip(expected) {
            let result = env.step(&[*u], &mut obs, &mut terms);
            worst_state = worst_state
                .max((env.angle_rad - step.angle).abs())
                .max((env.speed_rad_per_s - step.speed).abs());
            worst_reward = worst_reward.max((result.reward - step.reward).abs());
            for (ours, theirs) in obs.iter().zip(&step.observation) {
                // Gymnasium returns float32 observations.
                assert!((ours - theirs).abs() < 1e-6, "{ours} vs {theirs}");
            }
            assert_eq!(result.status == EpisodeStatus::Truncated, step.truncated);
        }
    }
    println!(
        "Pendulum-v1 vs Gymnasium {}: 3 × 200 steps, worst state error {worst_state:.1e}, reward {worst_reward:.1e}",
        reference.gymnasium
    );
    assert!(worst_state < 1e-12 && worst_reward < 1e-12);
}
