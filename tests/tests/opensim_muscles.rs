//! Agreement of sim-core's muscles with OpenSim 4.6 (issue 3, check 1): path lengths and moment
//! arms, Millard2012 fibre and tendon states (compliant, rigid and undamped tendon
//! formulations), equilibrium fibre lengths, and a 0.3 s simulation
//! with every excitation at 0.05. Reference values: `scripts/opensim_muscle_reference.py`. Every
//! test prints its worst case.

mod common;

use std::collections::BTreeMap;
use std::sync::Arc;

use common::{ContractionState, muscle_reference};
use sim_core::dynamics::{Dynamics, ForceSelection};
use sim_core::muscle::millard::MillardMuscle;
use sim_core::muscle::{ContractionModel, PathMotion};
use sim_core::{IntegrationParameters, Model, Simulator, State};

/// Path lengths and moment arms (issue 3), m.
const GEOMETRY_M: f64 = 1e-4;
/// Lengthening speed, m/s (same tolerance on the time derivative).
const SPEED_M_PER_S: f64 = 1e-4;
/// Fibre and tendon forces and fibre velocity, relative (issue 3).
const CONTRACTION_RELATIVE: f64 = 0.01;
/// Equilibrium fibre length, m.
const EQUILIBRIUM_M: f64 = 1e-6;
/// RMS over the 0.3 s simulation: rotational coordinates (1°) and pelvis translations (2 mm).
const FORWARD_RMS_RAD: f64 = std::f64::consts::PI / 180.0;
const FORWARD_RMS_M: f64 = 0.002;
/// Largest activation difference over the simulation (issue 3).
const FORWARD_ACTIVATION: f64 = 0.01;
/// The integration step `scripts/speed_vs_opensim.py` times Human0914 at, s.
const SPEED_CHECK_STEP_S: f64 = 0.002;

fn state_with(model: &Model, q: &BTreeMap<String, f64>, u: &BTreeMap<String, f64>) -> State {
    let mut state = model.default_state();
    for (name, value) in q {
        if let Some(i) = model.state_index(name) {
            state.q[i] = *value;
        }
    }
    for (name, value) in u {
        if let Some(i) = model.state_index(name) {
            state.qd[i] = *value;
        }
    }
    state
}

#[test]
fn path_lengths_speeds_and_moment_arms_agree() {
    for (label, entry) in &muscle_reference().models {
        let model = Model::load(&entry.path).unwrap();
        let mut dynamics = Dynamics::new(&model);
        let mut arms = vec![0.0; model.dof()];
        let (mut worst_length, mut worst_speed, mut worst_arm) =
            (0.0f64, 0.0f64, (0.0f64, String::new()));
        let mut compared = 0;
        for pose in &entry.geometry {
            let state = state_with(&model, &pose.q, &pose.u);
            let controls = model.default_controls();
            dynamics.assemble(&model, &state.view(), &controls, ForceSelection::default());
            for (name, expected) in &pose.muscles {
                let m = model
                    .muscle_index(name)
                    .unwrap_or_else(|| panic!("{label}: no muscle {name}"));
                let sample = &dynamics.muscles[m];
                worst_length = worst_length.max((sample.path.length_m - expected.length).abs());
                worst_speed = worst_speed.max(
                    (sample.path.lengthening_speed_m_per_s - expected.lengthening_speed).abs(),
                );
                dynamics.moment_arms(&model, m, &mut arms);
                for i in 0..model.dof() {
                    let coordinate = &model.free_coordinate(i).name;
                    let reference = expected.moment_arms.get(coordinate).copied().unwrap_or(0.0);
                    let error = (arms[i] - reference).abs();
                    compared += 1;
                    if error > worst_arm.0 {
                        worst_arm = (
                            error,
                            format!("{name} about {coordinate}: {} vs {reference}", arms[i]),
                        );
                    }
                }
            }
        }
        println!(
            "{label}: {} poses, {compared} moment arms: worst length error {:.2e} m, lengthening speed {:.2e} m/s, moment arm {:.2e} m ({}) (bound 1e-4)",
            entry.geometry.len(),
            worst_length,
            worst_speed,
            worst_arm.0,
            worst_arm.1
        );
        assert!(
            worst_length <= GEOMETRY_M && worst_arm.0 <= GEOMETRY_M && worst_speed <= SPEED_M_PER_S,
            "{label}"
        );
    }
}

/// Worst relative error per quantity over the samples, with where it occurred.
type Worst = BTreeMap<&'static str, (f64, String)>;

/// Compares `contraction(a, l_M state, path)` of each sampled muscle with OpenSim's; forces
/// below 0.1 % of F_max and velocities below 0.1 % of v_max are compared absolutely at that
/// scale.
fn compare_contractions(
    states: &[ContractionState],
    muscle: impl Fn(&str) -> ContractionModel,
) -> Worst {
    let mut worst = Worst::new();
    let mut note = |quantity: &'static str, ours: f64, theirs: f64, floor: f64, context: &str| {
        let error = (ours - theirs).abs() / theirs.abs().max(floor);
        let slot = worst.entry(quantity).or_insert((0.0, String::new()));
        if error > slot.0 {
            *slot = (error, format!("{context}: {ours} vs {theirs}"));
        }
    };
    for (k, state) in states.iter().enumerate() {
        for (name, sample) in &state.muscles {
            let contraction = muscle(name);
            let p = contraction.parameters();
            let path = PathMotion {
                length_m: sample.path_length,
                lengthening_speed_m_per_s: sample.lengthening_speed,
            };
            let (c, _) = contraction.contraction_and_slope(
                sample.activation,
                sample.fiber_length_state,
                path,
            );
            let context = format!("state {k} {name}");
            let force_floor = 1e-3 * p.max_isometric_force_n / CONTRACTION_RELATIVE;
            let velocity_floor =
                1e-3 * p.optimal_fiber_length_m * p.max_contraction_velocity_lopt_per_s
                    / CONTRACTION_RELATIVE;
            for (quantity, ours, theirs, floor) in [
                (
                    "fiber velocity",
                    c.fiber_velocity_m_per_s,
                    sample.fiber_velocity,
                    velocity_floor,
                ),
                (
                    "tendon force",
                    c.tendon_force_n,
                    sample.tendon_force,
                    force_floor,
                ),
                (
                    "fiber force",
                    c.fiber_force_n,
                    sample.fiber_force,
                    force_floor,
                ),
                (
                    "active fiber force",
                    c.active_fiber_force_n,
                    sample.active_fiber_force,
                    force_floor,
                ),
                (
                    "passive fiber force",
                    c.passive_fiber_force_n,
                    sample.passive_fiber_force,
                    force_floor,
                ),
                (
                    "fiber length",
                    c.fiber_length_m,
                    sample.fiber_length,
                    1e-3 * p.optimal_fiber_length_m / CONTRACTION_RELATIVE,
                ),
                (
                    "pennation angle",
                    c.pennation_angle_rad,
                    sample.pennation_angle,
                    1e-3 / CONTRACTION_RELATIVE,
                ),
            ] {
                note(quantity, ours, theirs, floor, &context);
            }
        }
    }
    worst
}

fn print_worst(label: &str, states: usize, worst: &Worst) {
    for (quantity, (error, context)) in worst {
        println!(
            "{label}, {states} states × 14 muscles: worst relative {quantity} error {error:.2e} ({context}) (bound 1 %)"
        );
    }
}

#[test]
fn millard_fibre_and_tendon_states_agree() {
    let reference = muscle_reference();
    let entry = &reference.models["Human0914"];
    let millard = entry
        .millard
        .as_ref()
        .expect("Human0914 has Millard samples");
    let model = Model::load(&entry.path).unwrap();
    let muscle = |name: &str| {
        model.muscles()[model.muscle_index(name).unwrap()]
            .contraction
            .clone()
    };
    let worst = compare_contractions(&millard.states, muscle);
    let mut worst_equilibrium = (0.0f64, String::new());
    for (k, state) in millard.equilibrium.iter().enumerate() {
        for (name, &[length, speed]) in &state.path {
            let path = PathMotion {
                length_m: length,
                lengthening_speed_m_per_s: speed,
            };
            let ours = muscle(name)
                .equilibrium_fiber_length(state.activation[name], path)
                .unwrap();
            let error = (ours - state.fiber_length[name]).abs();
            if error > worst_equilibrium.0 {
                worst_equilibrium = (
                    error,
                    format!("state {k} {name}: {ours} vs {}", state.fiber_length[name]),
                );
            }
        }
    }
    print_worst("Human0914 Millard2012", millard.states.len(), &worst);
    println!(
        "Human0914 Millard2012 equilibrium fibre length, {} states × 14 muscles: worst error {:.2e} m ({}) (bound 1e-6 m)",
        millard.equilibrium.len(),
        worst_equilibrium.0,
        worst_equilibrium.1
    );
    assert!(
        worst.values().all(|(e, _)| *e <= CONTRACTION_RELATIVE),
        "contraction"
    );
    assert!(worst_equilibrium.0 <= EQUILIBRIUM_M, "equilibrium");
}

/// Human0914's muscles with one property changed, as the reference script changed them in
/// OpenSim before `initSystem`.
fn with_property(model: &Model, name: &str, property: &str, value: f64) -> ContractionModel {
    let description = model
        .description()
        .muscles
        .iter()
        .find(|m| m.name == name)
        .unwrap_or_else(|| panic!("no muscle {name}"));
    let mut properties = description.properties.clone();
    properties.insert(property.to_string(), value);
    let parameters = *model.muscles()[model.muscle_index(name).unwrap()]
        .contraction
        .parameters();
    ContractionModel::Millard(MillardMuscle::new(parameters, &properties).unwrap())
}

#[test]
fn rigid_tendon_and_undamped_millard_agree() {
    let reference = muscle_reference();
    let entry = &reference.models["Human0914"];
    let model = Model::load(&entry.path).unwrap();
    for (label, samples, property, value) in [
        (
            "Human0914 Millard2012, rigid tendon",
            &entry.millard_rigid_tendon,
            "ignore_tendon_compliance",
            1.0,
        ),
        (
            "Human0914 Millard2012, no fibre damping",
            &entry.millard_undamped,
            "fiber_damping",
            0.0,
        ),
    ] {
        let samples = samples.as_ref().expect("Human0914 has the variant samples");
        let worst = compare_contractions(&samples.states, |name| {
            with_property(&model, name, property, value)
        });
        print_worst(label, samples.states.len(), &worst);
        assert!(
            worst.values().all(|(e, _)| *e <= CONTRACTION_RELATIVE),
            "{label}"
        );
    }
}

#[test]
fn forward_simulation_with_constant_excitation_agrees() {
    let reference = muscle_reference();
    let default = IntegrationParameters::default();
    let study = "Human0914".to_string();
    // Every model at the default step, and Human0914 also at the 2 ms step that
    // scripts/speed_vs_opensim.py times (the largest passing step on the study's model).
    let runs = reference
        .models
        .iter()
        .map(|(label, entry)| (label, entry, default))
        .chain(std::iter::once((
            &study,
            &reference.models["Human0914"],
            IntegrationParameters {
                max_step_s: SPEED_CHECK_STEP_S,
                ..default
            },
        )))
        .collect::<Vec<_>>();
    for (label, entry, parameters) in runs {
        let model = Arc::new(Model::load(&entry.path).unwrap());
        let forward = &entry.forward;
        let mut state = state_with(&model, &forward.init.q, &forward.init.u);
        for (m, muscle) in model.muscles().iter().enumerate() {
            state.activation[m] = forward.init.activation[&muscle.name];
            state.fiber_length[m] = forward.init.fiber_length[&muscle.name];
        }
        let controls: Vec<f64> = vec![reference.excitation; model.muscles().len()];
        let mut simulator = Simulator::with_parameters(model.clone(), parameters);
        let mut squared: BTreeMap<&str, f64> = BTreeMap::new();
        let mut worst_activation = (0.0f64, String::new());
        for (k, &t) in forward.times.iter().enumerate() {
            if k > 0 {
                simulator
                    .step(&mut state, &controls, t - forward.times[k - 1])
                    .unwrap_or_else(|e| panic!("{label}: {e}"));
            }
            for (name, series) in &forward.q {
                let i = model.state_index(name).unwrap();
                *squared.entry(name).or_default() += (state.q[i] - series[k]).powi(2);
            }
            for (m, muscle) in model.muscles().iter().enumerate() {
                let error = (state.activation[m] - forward.activation[&muscle.name][k]).abs();
                if error > worst_activation.0 {
                    worst_activation = (error, format!("{} at {t:.2} s", muscle.name));
                }
            }
        }
        let n = forward.times.len() as f64;
        let (mut worst_rotation, mut worst_translation) = (("", 0.0f64), ("", 0.0f64));
        for (name, sum) in squared {
            let rms = (sum / n).sqrt();
            let rotational =
                model.coordinate(name).unwrap().motion == sim_core::model::Motion::Rotational;
            let slot = if rotational {
                &mut worst_rotation
            } else {
                &mut worst_translation
            };
            if rms > slot.1 {
                *slot = (name, rms);
            }
        }
        println!(
            "{label}: 0.3 s with excitation {} by {:?} at {} ms: worst RMS {:.4}° ({}), {:.3} mm ({}), activation {:.2e} ({}) (bounds 1°, 2 mm, 0.01); OpenSim 1e-5 vs 1e-6: {:.1e} rad",
            reference.excitation,
            simulator.parameters().integrator,
            simulator.parameters().max_step_s * 1e3,
            worst_rotation.1.to_degrees(),
            worst_rotation.0,
            worst_translation.1 * 1e3,
            worst_translation.0,
            worst_activation.0,
            worst_activation.1,
            forward.convergence.q
        );
        assert!(
            worst_rotation.1 <= FORWARD_RMS_RAD
                && worst_translation.1 <= FORWARD_RMS_M
                && worst_activation.0 <= FORWARD_ACTIVATION,
            "{label}"
        );
    }
}
