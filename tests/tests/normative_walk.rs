//! The built-in walk and the recorded walker against published normative data (issue 4,
//! check 1): the mean curves of Schwartz, Rozumalski & Trost (2008), "The effect of walking
//! speed on the gait of typically developing children", J. Biomech. 41(8):1639–1650, at their
//! five speed groups (`scripts/normative_gait.py` fetches the paper's spreadsheet).
//!
//! The measure is the issue's: cycle-shape RMSE of hip, knee and ankle (time-normalised from
//! heel strike, each joint's mean removed, one best circular shift for the joints of a side).
//! It shows two things:
//! * the built-in walk, authored from Winter's normative curves, is a faithful normative walk:
//!   within the issue's 5° of the published free-speed mean on every joint;
//! * the recorded walker (`subject01_walk_IK`) is itself more than 5° from every published
//!   speed group's mean at the knee, so no normative curve meets "≤ 5° on every joint" against
//!   that recording; the built-in is as close to the recording as the best published group.

mod common;

use std::collections::BTreeMap;

use serde::Deserialize;
use sim_core::storage::Table;
use sim_core::task::reference::builtin::builtin_motion;
use sim_core::task::reference::shape::{cut_cycle, cycle_shape_rmse_joint};

/// Samples per time-normalised cycle.
const N: usize = 200;
/// The issue's bound on the cycle-shape RMSE of each joint in walking, degrees.
const WALKING_BOUND_DEG: f64 = 5.0;
const JOINTS: [&str; 3] = ["hip_flexion", "knee_angle", "ankle_angle"];

/// One speed group of the spreadsheet (means at 0, 2, …, 100 % of the cycle, clinical signs).
#[derive(Deserialize)]
struct Group {
    hip_flexion_deg: Vec<f64>,
    knee_flexion_deg: Vec<f64>,
    ankle_dorsiflexion_deg: Vec<f64>,
}

impl Group {
    /// One cycle of each joint of [`JOINTS`] in the model's signs (knee_angle is minus the
    /// knee flexion), degrees; the 100 % point (the next cycle's start) is left out.
    fn cycles(&self) -> Vec<Vec<f64>> {
        let cycle = |values: &[f64], sign: f64| -> Vec<f64> {
            values[..values.len() - 1]
                .iter()
                .map(|v| sign * v)
                .collect()
        };
        vec![
            cycle(&self.hip_flexion_deg, 1.0),
            cycle(&self.knee_flexion_deg, -1.0),
            cycle(&self.ankle_dorsiflexion_deg, 1.0),
        ]
    }
}

/// The five speed groups, from very slow to very fast.
fn normative() -> Vec<(String, Group)> {
    let text = common::run_python(&["scripts/normative_gait.py"]);
    let groups: BTreeMap<String, Group> =
        serde_json::from_str(&text).expect("normative_gait.py prints its groups as JSON");
    let mut ordered: Vec<(String, Group)> = groups.into_iter().collect();
    let rank = |name: &str| {
        ["very_slow", "slow", "free", "fast", "very_fast"]
            .iter()
            .position(|g| *g == name)
            .unwrap_or_else(|| panic!("unexpected speed group {name}"))
    };
    ordered.sort_by_key(|(name, _)| rank(name));
    assert_eq!(ordered.len(), 5, "five speed groups");
    ordered
}

/// subject01's right and left strides, from each side's heel strikes on the force plates
/// (`shared/data/gaits/README.md` §1), joints of [`JOINTS`] in degrees.
fn recorded_strides() -> Vec<(&'static str, Vec<Vec<f64>>)> {
    let path = common::shared_dir().join("data/gaits/subject01_walk_IK.csv");
    let table = Table::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let times: Vec<f64> = table.times().collect();
    [("r", 0.623, 1.857), ("l", 0.003, 1.250)]
        .into_iter()
        .map(|(side, start, end)| {
            let cycles = JOINTS
                .iter()
                .map(|joint| {
                    let label = format!("{joint}_{side}_rad");
                    let c = table
                        .column(&label)
                        .unwrap_or_else(|| panic!("{}: no column {label}", path.display()));
                    let degrees: Vec<f64> = table.rows.iter().map(|r| r[c].to_degrees()).collect();
                    cut_cycle(&times, &degrees, start, end - start, N)
                })
                .collect();
            (side, cycles)
        })
        .collect()
}

/// One cycle of the built-in walk's right leg, joints of [`JOINTS`] in degrees.
fn builtin_walk() -> Vec<Vec<f64>> {
    let walk = builtin_motion("walk").unwrap();
    JOINTS
        .iter()
        .map(|joint| {
            (0..N)
                .map(|i| {
                    let phase = walk.period_s * i as f64 / N as f64;
                    walk.value(&format!("{joint}_r"), phase)
                        .unwrap()
                        .to_degrees()
                })
                .collect()
        })
        .collect()
}

/// Per-joint cycle-shape RMSE (degrees; the inputs are in degrees) with one common shift.
fn rmse(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<f64> {
    let a: Vec<&[f64]> = a.iter().map(Vec::as_slice).collect();
    let b: Vec<&[f64]> = b.iter().map(Vec::as_slice).collect();
    cycle_shape_rmse_joint(&a, &b).rmse_rad
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

fn row(label: &str, errors: &[f64]) {
    let cells: Vec<String> = errors.iter().map(|e| format!("{e:6.2}°")).collect();
    println!("  {label:<26} {}", cells.join(" "));
}

#[test]
fn builtin_walk_is_within_the_bound_of_the_published_free_speed_mean() {
    let builtin = builtin_walk();
    println!(
        "built-in walk vs Schwartz et al. 2008 means: {}",
        JOINTS.join(", ")
    );
    let mut free = None;
    for (name, group) in normative() {
        let errors = rmse(&builtin, &group.cycles());
        row(&name, &errors);
        if name == "free" {
            free = Some(errors);
        }
    }
    let free = free.expect("a free-speed group");
    for (joint, e) in JOINTS.iter().zip(&free) {
        assert!(
            *e <= WALKING_BOUND_DEG,
            "built-in {joint}: {e:.2}° from the published free-speed mean (bound {WALKING_BOUND_DEG}°)"
        );
    }
}

#[test]
fn builtin_walk_is_as_close_to_the_recording_as_the_published_means() {
    let builtin = builtin_walk();
    let groups = normative();
    let strides = recorded_strides();
    println!("vs subject01_walk_IK ({} per side)", JOINTS.join(", "));
    let mut builtin_errors = Vec::new();
    let mut group_means = Vec::new();
    for (name, group) in &groups {
        let mut errors = Vec::new();
        for (side, stride) in &strides {
            let e = rmse(stride, &group.cycles());
            row(&format!("Schwartz {name} ({side})"), &e);
            errors.extend(e);
        }
        let worst_knee = errors[1].max(errors[4]);
        println!(
            "    mean {:.2}°; ≤ {WALKING_BOUND_DEG}° on every joint: {}",
            mean(&errors),
            if errors.iter().all(|&e| e <= WALKING_BOUND_DEG) {
                "yes".to_string()
            } else {
                format!("no (knee {worst_knee:.2}°)")
            }
        );
        group_means.push((name.as_str(), mean(&errors)));
    }
    for (side, stride) in &strides {
        let e = rmse(stride, &builtin);
        row(&format!("built-in walk ({side})"), &e);
        builtin_errors.extend(e);
    }
    let builtin_mean = mean(&builtin_errors);
    let (best_name, best_mean) = group_means
        .iter()
        .copied()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    println!(
        "    mean {builtin_mean:.2}°; the closest published group: {best_name}, mean {best_mean:.2}°"
    );
    assert!(
        builtin_mean <= best_mean,
        "the built-in walk (mean {builtin_mean:.2}°) is further from the recording than the published {best_name} mean ({best_mean:.2}°)"
    );
}
