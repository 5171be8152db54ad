//! Agreement of sim-core with OpenSim 4.6 on three real model files (issue 2, check 1).
//!
//! Reference values come from `scripts/opensim_reference.py`, run on demand with the Python of
//! the setup step (`GAIT_PYTHON`, default `~/.cache/gait-rl/venv/bin/python`) and cached under
//! `~/.cache/gait-rl/opensim-reference` (`GAIT_CACHE_DIR` moves it) until the script changes.
//! Each model is imported twice, from its OpenSim 3 file and from OpenSim 4.6's conversion of it
//! to the 4.x format, and both must agree. Every test prints its worst case.

mod common;

use std::collections::BTreeMap;
use std::sync::Arc;

use common::{ModelReference, reference};
use nalgebra::Vector3;
use sim_core::dynamics::Dynamics;
use sim_core::kinematics::Kinematics;
use sim_core::{Actuation, Model, Simulator, State};

/// Mass matrix and generalized forces: relative to the largest reference entry (issue 2).
const DYNAMICS_RELATIVE: f64 = 1e-6;
/// Body and centre-of-mass positions (issue 2), m; velocities use the same bound in m/s.
const POSITION_M: f64 = 1e-6;
/// Contact forces and moments, relative to the force (moment) on that body (issue 2).
const CONTACT_RELATIVE: f64 = 0.01;
/// Below this a contact force is compared absolutely (onset of contact), N or N·m.
const CONTACT_FLOOR: f64 = 0.05;
/// RMS over the 0.3 s passive simulation, rotational coordinates (issue 2), rad.
const PASSIVE_RMS_RAD: f64 = 1.0 * std::f64::consts::PI / 180.0;
/// RMS over the 0.3 s passive simulation, pelvis translations (issue 2), m.
const PASSIVE_RMS_M: f64 = 0.002;

/// Integration step of the passive check per model. The default (implicit Euler, 1 ms)
/// passes on Human0914 and the prosthesis model. gait9dof18musc's fall from InitStateGait10 (a
/// state of another model, its feet and contact spheres differ) has a 400 N toe impact with fast
/// sliding at 0.12 s that needs 0.1 ms: at 1 ms implicit Euler is 1.19° RMS off, at 0.5 ms
/// 0.99°, at 0.1 ms 0.25°.
fn passive_step_s(label: &str) -> f64 {
    match label {
        "gait9dof18musc" => 1e-4,
        _ => sim_core::IntegrationParameters::default().max_step_s,
    }
}

fn models(entry: &ModelReference) -> Vec<(String, Model)> {
    [("3.x file", &entry.path), ("4.x file", &entry.path_v4)]
        .into_iter()
        .map(|(kind, path)| {
            let model = Model::load(path).unwrap_or_else(|e| panic!("importing {path}: {e}"));
            (kind.to_string(), model)
        })
        .collect()
}

fn state_of(model: &Model, q: &BTreeMap<String, f64>, u: &BTreeMap<String, f64>) -> State {
    let mut state = model.default_state();
    for (name, &value) in q {
        // Locked coordinates keep their default in OpenSim too (the reference lists the file's
        // value for them but does not apply it).
        match model.coordinate(name) {
            Some(c) => {
                if let Some(i) = c.state_index {
                    state.q[i] = value;
                }
            }
            None => panic!("reference coordinate {name} is not in the imported model"),
        }
    }
    for (name, &value) in u {
        if let Some(i) = model.state_index(name) {
            state.qd[i] = value;
        }
    }
    state
}

#[test]
fn mass_matrix_and_generalized_forces_agree() {
    let reference = reference();
    for (label, entry) in &reference.models {
        for (kind, model) in models(entry) {
            let order: Vec<usize> = entry
                .coordinates
                .iter()
                .map(|n| model.state_index(n).expect("free coordinate"))
                .collect();
            let mut dynamics = Dynamics::new(&model);
            let (mut worst_m, mut worst_h, mut worst_g) = (0.0f64, 0.0f64, 0.0f64);
            for pose in &entry.poses {
                let state = state_of(&model, &pose.q, &pose.u);
                let m = dynamics.mass_matrix(&model, &state.q).clone();
                let scale = pose
                    .mass_matrix
                    .iter()
                    .flatten()
                    .fold(0.0f64, |a, v| a.max(v.abs()));
                for (i, row) in pose.mass_matrix.iter().enumerate() {
                    for (j, &expected) in row.iter().enumerate() {
                        worst_m = worst_m.max((m[(order[i], order[j])] - expected).abs() / scale);
                    }
                }
                let compare = |ours: &nalgebra::DVector<f64>, expected: &[f64]| {
                    let scale = expected.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    expected
                        .iter()
                        .enumerate()
                        .map(|(i, e)| (ours[order[i]] - e).abs() / scale)
                        .fold(0.0, f64::max)
                };
                let h = dynamics
                    .inertial_and_gravity_forces(&model, &state.q, &state.qd)
                    .clone();
                worst_h = worst_h.max(compare(&h, &pose.gravity_minus_coriolis));
                let zero = vec![0.0; model.dof()];
                let g = dynamics
                    .inertial_and_gravity_forces(&model, &state.q, &zero)
                    .clone();
                worst_g = worst_g.max(compare(&g, &pose.gravity));
            }
            println!(
                "{label} ({kind}), {} poses: worst relative error mass matrix {worst_m:.2e}, gravity−Coriolis {worst_h:.2e}, gravity {worst_g:.2e} (bound {DYNAMICS_RELATIVE:.0e})",
                entry.poses.len()
            );
            assert!(
                worst_m <= DYNAMICS_RELATIVE
                    && worst_h <= DYNAMICS_RELATIVE
                    && worst_g <= DYNAMICS_RELATIVE,
                "{label} ({kind})"
            );
        }
    }
}

#[test]
fn body_and_center_of_mass_kinematics_agree() {
    let reference = reference();
    for (label, entry) in &reference.models {
        for (kind, model) in models(entry) {
            let mut kinematics = Kinematics::new(&model);
            let (mut worst_p, mut worst_v, mut where_p) = (0.0f64, 0.0f64, String::new());
            for pose in &entry.poses {
                let state = state_of(&model, &pose.q, &pose.u);
                kinematics.update(&model, &state.q, &state.qd);
                let mut check = |name: &str,
                                 ours: sim_core::kinematics::PointKinematics,
                                 p: &[f64; 3],
                                 v: &[f64; 3]| {
                    let dp = (ours.position - Vector3::from(*p)).abs().max();
                    let dv = (ours.velocity - Vector3::from(*v)).abs().max();
                    if dp > worst_p {
                        worst_p = dp;
                        where_p = name.to_string();
                    }
                    worst_v = worst_v.max(dv);
                };
                for (name, body) in &pose.bodies {
                    let b = model
                        .body_index(name)
                        .unwrap_or_else(|| panic!("body {name} missing in {label}"));
                    check(
                        name,
                        kinematics.body_point(&model, b, Vector3::zeros()),
                        &body.origin,
                        &body.origin_velocity,
                    );
                    let com = model.bodies()[b].mass_center_m;
                    check(
                        &format!("{name} COM"),
                        kinematics.body_point(&model, b, com),
                        &body.com,
                        &body.com_velocity,
                    );
                }
                check(
                    "whole-body COM",
                    kinematics.center_of_mass(&model),
                    &pose.com,
                    &pose.com_velocity,
                );
            }
            println!(
                "{label} ({kind}): worst position error {worst_p:.2e} m ({where_p}), velocity {worst_v:.2e} m/s (bound {POSITION_M:.0e})"
            );
            assert!(
                worst_p <= POSITION_M && worst_v <= POSITION_M,
                "{label} ({kind})"
            );
        }
    }
}

#[test]
fn contact_forces_agree() {
    let reference = reference();
    for (label, entry) in &reference.models {
        for (kind, model) in models(entry) {
            let model = Arc::new(model.with_actuation(Actuation::Passive).unwrap());
            let mut simulator = Simulator::new(model.clone());
            let (mut worst, mut where_worst, mut compared) = (0.0f64, String::new(), 0);
            for (case, contact) in entry.contact.iter().enumerate() {
                let state = state_of(&model, &contact.q, &contact.u);
                let out = simulator.outputs(&state, &[]).unwrap();
                for (force, bodies) in &contact.forces {
                    for (body, expected) in bodies {
                        let b = model.body_index(body).unwrap();
                        let mut ours = [0.0; 3];
                        for (pair, c) in model.contact_pairs().iter().zip(&out.contacts) {
                            if &pair.force_name == force && pair.body == b {
                                ours[0] += c.force_n.x;
                                ours[1] += c.force_n.y;
                                ours[2] += c.torque_about_body_origin_n_m;
                            }
                        }
                        let force_scale = expected[0]
                            .hypot(expected[1])
                            .max(CONTACT_FLOOR / CONTACT_RELATIVE);
                        let torque_scale = expected[2].abs().max(CONTACT_FLOOR / CONTACT_RELATIVE);
                        let error = ((ours[0] - expected[0]).hypot(ours[1] - expected[1])
                            / force_scale)
                            .max((ours[2] - expected[2]).abs() / torque_scale);
                        if expected[0].hypot(expected[1]) > 0.0 {
                            compared += 1;
                        }
                        if error > worst {
                            worst = error;
                            where_worst = format!(
                                "case {case}, {force} on {body}: ours {ours:?}, OpenSim {expected:?}"
                            );
                        }
                    }
                }
            }
            println!(
                "{label} ({kind}): {compared} loaded contacts, worst relative error {worst:.2e} (bound {CONTACT_RELATIVE}) at {where_worst}"
            );
            assert!(worst <= CONTACT_RELATIVE, "{label} ({kind})");
        }
    }
}

#[test]
fn passive_forward_simulation_agrees() {
    let reference = reference();
    for (label, entry) in &reference.models {
        for (kind, model) in models(entry) {
            let model = Arc::new(model.with_actuation(Actuation::Passive).unwrap());
            let parameters = sim_core::IntegrationParameters {
                max_step_s: passive_step_s(label),
                ..Default::default()
            };
            let mut simulator = Simulator::with_parameters(model.clone(), parameters);
            let passive = &entry.passive;
            let mut state = state_of(&model, &passive.init.q, &passive.init.u);
            let mut squared: BTreeMap<&str, f64> = BTreeMap::new();
            for (k, &t) in passive.times.iter().enumerate() {
                if k > 0 {
                    simulator
                        .step(&mut state, &[], t - passive.times[k - 1])
                        .unwrap_or_else(|e| panic!("{label}: {e}"));
                }
                for (name, series) in &passive.q {
                    let i = model.state_index(name).unwrap();
                    *squared.entry(name).or_default() += (state.q[i] - series[k]).powi(2);
                }
            }
            let n = passive.times.len() as f64;
            let mut worst_rot = ("", 0.0f64);
            let mut worst_trans = ("", 0.0f64);
            for (name, sum) in squared {
                let rms = (sum / n).sqrt();
                let rotational =
                    model.coordinate(name).unwrap().motion == sim_core::model::Motion::Rotational;
                let worst = if rotational {
                    &mut worst_rot
                } else {
                    &mut worst_trans
                };
                if rms > worst.1 {
                    *worst = (name, rms);
                }
            }
            let opensim_convergence = passive.convergence.values().fold(0.0f64, |a, &b| a.max(b));
            println!(
                "{label} ({kind}): 0.3 s passive simulation with {:?} at {} ms, worst RMS {:.4}° ({}), {:.3} mm ({}) (bounds 1°, 2 mm); OpenSim accuracy 1e-5 vs 1e-6 differ by ≤ {:.2e}",
                parameters.integrator,
                parameters.max_step_s * 1e3,
                worst_rot.1.to_degrees(),
                worst_rot.0,
                worst_trans.1 * 1e3,
                worst_trans.0,
                opensim_convergence
            );
            assert!(
                worst_rot.1 <= PASSIVE_RMS_RAD && worst_trans.1 <= PASSIVE_RMS_M,
                "{label} ({kind})"
            );
        }
    }
}
