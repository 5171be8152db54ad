//! The built-in `transtibial` variant against osim-rl's prosthesis model (issue 3):
//! `gait9dof18musc_pros_20180507.osim` and its intact sibling `gait9dof18musc.osim` (osim-rl
//! 3.0.11, fetched by `scripts/opensim_reference.py`), both imported by sim-core. Their importer
//! agreement with OpenSim 4.6 is checked in `opensim_agreement.rs`; the prosthetic ankle's
//! moments here are also compared with OpenSim's own values.
//!
//! The built-in model's own checks come first (moved from sim-core's tests, so that the
//! transtibial model is tested in one place; they need no reference data):
//! the built-in transtibial prosthesis (`sim-core/models/gait9dof_transtibial.toml`, issue 3): its
//! muscles, passive ankle and masses; the variant keys it uses and their error messages; and
//! the scaling and locking keys on the muscle-driven model.

mod common;

use std::collections::BTreeSet;
use std::sync::Arc;

use common::osim_rl_models;
use sim_core::dynamics::{Dynamics, ForceSelection};
use sim_core::{Actuation, Model, Simulator, State, Variant};

// The built-in model: muscles, passive ankle, masses, variant keys.

/// The muscles a transtibial amputation removes from the right leg.
const REMOVED: [&str; 3] = ["gastroc_r", "soleus_r", "tib_ant_r"];
/// The prosthetic ankle (gait9dof_transtibial.toml, from osim-rl's ankleSpring and
/// AnkleLimit_r): N·m/rad, N·m·s/rad, rad.
const SPRING_STIFFNESS: f64 = 225.0;
const SPRING_VISCOSITY: f64 = 1.0;
const STOP_STIFFNESS: f64 = 20.0 * 180.0 / std::f64::consts::PI;
const STOP_DAMPING: f64 = 0.25 * 180.0 / std::f64::consts::PI;
const LOWER_STOP: f64 = -40.0 * std::f64::consts::PI / 180.0;
const UPPER_STOP: f64 = 20.0 * std::f64::consts::PI / 180.0;
const STOP_TRANSITION: f64 = 10.0 * std::f64::consts::PI / 180.0;

fn transtibial() -> Model {
    Model::load("transtibial").unwrap()
}

/// Bodies of the right foot (below the ankle) and of the right shank.
const FOOT_R: [&str; 3] = ["talus_r", "calcn_r", "toes_r"];

#[test]
fn eleven_muscles_and_none_below_the_right_knee() {
    let default = Model::load("default").unwrap();
    let model = transtibial();
    assert_eq!(model.muscles().len(), 11);
    let names: BTreeSet<&str> = model.muscles().iter().map(|m| m.name.as_str()).collect();
    let all: BTreeSet<&str> = default.muscles().iter().map(|m| m.name.as_str()).collect();
    let removed: Vec<&str> = all.difference(&names).copied().collect();
    assert_eq!(removed, REMOVED);
    assert_eq!(names.iter().filter(|n| n.ends_with("_l")).count(), 7);
    // The removed ones are exactly the default's muscles that reach the right foot, and what is
    // left touching the right shank also reaches above the knee (hamstrings_r, vasti_r).
    let bodies_of = |m: &sim_core::model::description::MuscleDescription| -> BTreeSet<String> {
        m.path.iter().map(|p| p.body.clone()).collect()
    };
    let reaching_foot: Vec<&str> = default
        .description()
        .muscles
        .iter()
        .filter(|m| bodies_of(m).iter().any(|b| FOOT_R.contains(&b.as_str())))
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(reaching_foot, REMOVED);
    for muscle in &model.description().muscles {
        let bodies = bodies_of(muscle);
        assert!(
            bodies.iter().all(|b| !FOOT_R.contains(&b.as_str())),
            "{} reaches the prosthetic foot",
            muscle.name
        );
        if bodies.contains("tibia_r") {
            assert!(
                bodies.iter().any(|b| b == "femur_r" || b == "pelvis"),
                "{} lies wholly below the right knee",
                muscle.name
            );
        }
    }
    // No moment arm about the prosthetic ankle at any of these poses.
    let mut dynamics = Dynamics::new(&model);
    let mut arms = vec![0.0; model.dof()];
    let ankle = model.state_index("ankle_angle_r").unwrap();
    let knee = model.state_index("knee_angle_r").unwrap();
    for (knee_angle, ankle_angle) in [(0.0, 0.0), (-1.2, 0.4), (-0.4, -0.6)] {
        let mut state = model.default_state();
        state.q[knee] = knee_angle;
        state.q[ankle] = ankle_angle;
        dynamics.assemble(
            &model,
            &state.view(),
            &model.default_controls(),
            ForceSelection::default(),
        );
        for m in 0..model.muscles().len() {
            dynamics.moment_arms(&model, m, &mut arms);
            assert_eq!(arms[ankle], 0.0, "{}", model.muscles()[m].name);
        }
    }
}

/// OpenSim's `SpringGeneralizedForce` plus `CoordinateLimitForce` in closed form, valid away
/// from the stops' 10° transitions (there the stiffness ramps along a C2 step).
fn prosthetic_ankle_moment(q: f64, qd: f64) -> f64 {
    let spring = -SPRING_STIFFNESS * q - SPRING_VISCOSITY * qd;
    let stop = if q <= LOWER_STOP - STOP_TRANSITION {
        STOP_STIFFNESS * (LOWER_STOP - q) - STOP_DAMPING * qd
    } else if q >= UPPER_STOP + STOP_TRANSITION {
        -STOP_STIFFNESS * (q - UPPER_STOP) - STOP_DAMPING * qd
    } else {
        assert!(
            (LOWER_STOP..=UPPER_STOP).contains(&q),
            "q = {q} in a transition"
        );
        0.0
    };
    spring + stop
}

/// The generalized force on every coordinate from the selected forces, less gravity and
/// inertia (contact off; the pelvis is lifted clear of the ground anyway).
fn applied_forces(model: &Model, state: &State, controls: &[f64], muscles: bool) -> Vec<f64> {
    let mut dynamics = Dynamics::new(model);
    let all = ForceSelection {
        contact: false,
        passive: true,
        actuators: true,
        muscles,
    };
    dynamics.assemble(model, &state.view(), controls, all);
    let with: Vec<f64> = dynamics.generalized_forces().iter().copied().collect();
    dynamics.assemble(
        model,
        &state.view(),
        controls,
        ForceSelection::unactuated(false, false),
    );
    with.iter()
        .zip(dynamics.generalized_forces().iter())
        .map(|(a, b)| a - b)
        .collect()
}

#[test]
fn the_right_ankle_is_driven_by_the_passive_prosthesis_alone() {
    let model = transtibial();
    assert_eq!(model.springs().len(), 1);
    assert_eq!(model.springs()[0].name, "ankleSpring");
    let limits: Vec<&str> = model
        .coordinate_limits()
        .iter()
        .map(|l| l.name.as_str())
        .collect();
    assert_eq!(limits, ["KneeLimit_r", "KneeLimit_l", "AnkleLimit_r"]);
    assert!(model.actuators().is_empty());
    let ankle = model.state_index("ankle_angle_r").unwrap();
    let ty = model.state_index("pelvis_ty").unwrap();
    // Every muscle fully active, in equilibrium with its tendon: still only the prosthesis
    // acts on the ankle.
    let excitations = vec![1.0; model.muscles().len()];
    let mut worst: f64 = 0.0;
    for degrees in [
        -70.0, -55.0, -40.0, -25.0, -10.0, 0.0, 7.5, 20.0, 30.0, 45.0,
    ] {
        for qd in [0.0, -1.5, 2.0] {
            let mut state = model.default_state();
            state.q[ty] += 1.0;
            state.q[ankle] = f64::to_radians(degrees);
            state.qd[ankle] = qd;
            state.activation.fill(1.0);
            Dynamics::new(&model)
                .equilibrate_muscles(&model, &mut state)
                .unwrap();
            let tau = applied_forces(&model, &state, &excitations, true)[ankle];
            let expected = prosthetic_ankle_moment(state.q[ankle], qd);
            worst = worst.max((tau - expected).abs());
            assert!(
                (tau - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                "{degrees}°, {qd} rad/s: {tau} vs {expected} N·m"
            );
        }
    }
    println!("prosthetic ankle moment: worst difference from the closed form {worst:.2e} N·m");
    // 225 N·m/rad: 10° of dorsiflexion at rest give −39.27 N·m (OpenSim's value for osim-rl).
    let mut state = model.default_state();
    state.q[ankle] = 10f64.to_radians();
    state.qd[ankle] = 0.0;
    let tau = applied_forces(&model, &state, &excitations, true)[ankle];
    assert!((tau + 39.269908169872416).abs() < 1e-9, "{tau}");
    // With the torque actuation the prosthetic ankle stays passive: no PD actuator on it.
    let torque = model.with_actuation(Actuation::Torque).unwrap();
    assert!(torque.muscles().is_empty());
    let actuated: Vec<&str> = torque.actuators().iter().map(|a| a.name.as_str()).collect();
    assert_eq!(
        actuated,
        [
            "pelvis_tilt",
            "hip_flexion_r",
            "knee_angle_r",
            "hip_flexion_l",
            "knee_angle_l",
            "ankle_angle_l"
        ]
    );
    let mut state = torque.default_state();
    state.q[ankle] = -0.2;
    let mut targets = torque.default_controls();
    targets.iter_mut().for_each(|t| *t += 0.5);
    let tau = applied_forces(&torque, &state, &targets, false)[ankle];
    let expected = prosthetic_ankle_moment(-0.2, state.qd[ankle]);
    assert!((tau - expected).abs() < 1e-9, "{tau} vs {expected}");
}

#[test]
fn masses_are_the_prosthesis_values() {
    let default = Model::load("default").unwrap();
    let model = transtibial();
    let body = |m: &Model, name: &str| m.bodies()[m.body_index(name).unwrap()].clone();
    let expected = [
        ("tibia_r", 1.85375, [0.0, -0.1867], 0.02555),
        ("talus_r", 0.426, [0.05123, -0.01195], 0.0014),
        ("calcn_r", 0.0, [0.1, 0.03], 0.0),
        ("toes_r", 0.0, [0.0346, 0.006], 0.0),
    ];
    for (name, mass, center, inertia) in expected {
        let b = body(&model, name);
        assert_eq!(b.mass_kg, mass, "{name}");
        assert_eq!([b.mass_center_m.x, b.mass_center_m.y], center, "{name}");
        assert_eq!(b.inertia_zz_kg_m2, inertia, "{name}");
    }
    for name in [
        "pelvis", "femur_r", "femur_l", "tibia_l", "calcn_l", "torso",
    ] {
        assert_eq!(body(&model, name), body(&default, name), "{name}");
    }
    // 75.1646 − (3.7075 + 0.1 + 1.25 + 0.2166) + (1.85375 + 0.426) kg, osim-rl's pros total.
    assert!(
        (model.total_mass_kg() - 72.17025).abs() < 1e-9,
        "{}",
        model.total_mass_kg()
    );
    assert_eq!(model.dof(), 9);
    assert_eq!(model.segment_count(), default.segment_count());
}

/// Sum of the normal contact forces of the Hunt–Crossley force `force` (`foot_r`, `foot_l`), N.
fn foot_load(model: &Model, outputs: &sim_core::Outputs, force: &str) -> f64 {
    model
        .contact_pairs()
        .iter()
        .zip(&outputs.contacts)
        .filter(|(pair, _)| pair.force_name == force)
        .map(|(_, contact)| contact.normal_force_n)
        .sum()
}

/// 1 s with every muscle at a constant 0.2 excitation. Free, from the study's initial state:
/// no error and a finite state (with no controller it falls, as the default model does).
/// Standing upright with the pelvis held against tilting and sliding (a harness; pelvis_ty,
/// hips, knees and ankles free): it stands, both feet carry it, the prosthesis about 0.4 body
/// weights.
#[test]
fn simulates_and_stands_for_one_second_with_constant_excitation() {
    let free = Arc::new(transtibial());
    let excitations = vec![0.2; free.muscles().len()];
    let mut sim = Simulator::new(free.clone());
    let mut state = free.default_state();
    for step in 0..100 {
        sim.step(&mut state, &excitations, 0.01)
            .unwrap_or_else(|e| panic!("free, step {step}: {e}"));
        assert!(state.q.iter().chain(&state.qd).all(|v| v.is_finite()));
    }
    assert!((state.time_s - 1.0).abs() < 1e-9);

    let harness = Variant {
        locked_coordinates: [
            ("pelvis_tilt".to_string(), 0.0),
            ("pelvis_tx".to_string(), 0.0),
        ]
        .into(),
        ..Variant::default()
    };
    let model = Arc::new(transtibial().with_variant(&harness).unwrap());
    let mut sim = Simulator::new(model.clone());
    let mut state = model.default_state();
    state.q.fill(0.0);
    state.qd.fill(0.0);
    let ty = model.state_index("pelvis_ty").unwrap();
    // The heel spheres reach 0.95387 m below the pelvis origin at the zero pose: 4 mm deep.
    state.q[ty] = 0.95;
    state.activation.fill(0.2);
    Dynamics::new(&model)
        .equilibrate_muscles(&model, &mut state)
        .unwrap();
    let mut lowest = f64::INFINITY;
    for step in 0..100 {
        sim.step(&mut state, &excitations, 0.01)
            .unwrap_or_else(|e| panic!("standing, step {step}: {e}"));
        lowest = lowest.min(state.q[ty]);
    }
    let outputs = sim.outputs(&state, &excitations).unwrap();
    let weight = model.total_mass_kg() * 9.80665;
    let (right, left) = (
        foot_load(&model, &outputs, "foot_r"),
        foot_load(&model, &outputs, "foot_l"),
    );
    let ankle = state.q[model.state_index("ankle_angle_r").unwrap()];
    println!(
        "standing 1 s at excitation 0.2: lowest pelvis_ty {lowest:.4} m; feet carry {:.3} (prosthesis) + {:.3} (intact) body weights; prosthetic ankle {:.2}°",
        right / weight,
        left / weight,
        ankle.to_degrees()
    );
    assert!(lowest > 0.93, "pelvis sank to {lowest} m");
    assert!(
        ((right + left) / weight - 1.0).abs() < 0.02,
        "{right} + {left} N vs {weight} N"
    );
    assert!(
        right > 0.3 * weight && left > 0.3 * weight,
        "{right}, {left} N"
    );
}

/// Writes a variant file extending `extends` with the `[variant]` table `body`; returns the
/// error message of loading it.
fn load_error(file: &str, extends: &str, body: &str) -> String {
    let dir = std::env::temp_dir().join(format!("gait-transtibial-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(file);
    std::fs::write(&path, format!("extends = \"{extends}\"\n[variant]\n{body}")).unwrap();
    let message = Model::load(path.to_str().unwrap()).unwrap_err().to_string();
    assert!(
        message.contains(file),
        "the message names the file: {message}"
    );
    message
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "a table of bad variant files, one case per row"
)]
fn bad_variant_keys_are_reported_with_file_key_and_expectation() {
    let cases = [
        (
            "muscle.toml",
            "default",
            "remove_muscles = [\"gastrocnemius_r\"]\n",
            vec![
                "variant remove_muscles",
                "muscle 'gastrocnemius_r' is not in the model",
                "expected one of: hamstrings_r, glut_max_r",
                "tib_ant_l",
            ],
        ),
        (
            "twice.toml",
            "default",
            "remove_muscles = [\"soleus_r\", \"soleus_r\"]\n",
            vec!["remove_muscles", "muscle 'soleus_r' is listed twice"],
        ),
        (
            "removed.toml",
            "transtibial",
            "remove_muscles = [\"soleus_r\"]\n",
            vec!["muscle 'soleus_r' is not in the model", "vasti_r"],
        ),
        (
            "actuator.toml",
            "transtibial",
            "remove_pd_actuators = [\"ankle_angle_r\"]\n",
            vec![
                "variant remove_pd_actuators",
                "PD actuator 'ankle_angle_r' is not in the model",
                "ankle_angle_l",
            ],
        ),
        (
            "body.toml",
            "default",
            "body_overrides.shank_r = { mass_kg = 1.0 }\n",
            vec![
                "variant body_overrides.shank_r",
                "body 'shank_r' is not in the model",
                "expected one of: pelvis, femur_r, tibia_r",
            ],
        ),
        (
            "mass.toml",
            "default",
            "body_overrides.tibia_r = { mass_kg = -1.0 }\n",
            vec![
                "variant body_overrides.tibia_r",
                "mass_kg must be a finite number ≥ 0, got -1",
            ],
        ),
        (
            "inertia.toml",
            "default",
            "body_overrides.tibia_r = { inertia_zz_kg_m2 = nan }\n",
            vec!["inertia_zz_kg_m2 must be a finite number ≥ 0, got NaN"],
        ),
        (
            "empty.toml",
            "default",
            "body_overrides.tibia_r = {}\n",
            vec!["body_overrides.tibia_r", "sets nothing"],
        ),
        (
            "field.toml",
            "default",
            "body_overrides.tibia_r = { mass = 1.0 }\n",
            vec!["unknown field `mass`", "mass_kg"],
        ),
        (
            "spring.toml",
            "default",
            "add_spring_generalized_forces = [{ name = \"s\", coordinate = \"ankle_r\", stiffness = 1.0, rest_length = 0.0, viscosity = 0.0 }]\n",
            vec![
                "variant add_spring_generalized_forces 's'",
                "coordinate 'ankle_r' is not in the model",
                "expected one of: pelvis_tilt",
                "ankle_angle_r",
            ],
        ),
        (
            "stiffness.toml",
            "default",
            "add_spring_generalized_forces = [{ name = \"s\", coordinate = \"ankle_angle_r\", stiffness = inf, rest_length = 0.0, viscosity = 0.0 }]\n",
            vec!["stiffness, rest_length and viscosity must be finite"],
        ),
        (
            "missing.toml",
            "default",
            "add_spring_generalized_forces = [{ name = \"s\", coordinate = \"ankle_angle_r\", stiffness = 1.0 }]\n",
            vec!["missing field `rest_length`"],
        ),
        (
            "limit_name.toml",
            "transtibial",
            "add_coordinate_limit_forces = [{ name = \"AnkleLimit_r\", coordinate = \"ankle_angle_r\", upper_limit = 0.3, upper_stiffness = 1.0, lower_limit = -0.3, lower_stiffness = 1.0, damping = 0.0, transition = 0.1 }]\n",
            vec![
                "variant add_coordinate_limit_forces 'AnkleLimit_r'",
                "a passive force named 'AnkleLimit_r' is already in the model",
            ],
        ),
        (
            "limit_range.toml",
            "default",
            "add_coordinate_limit_forces = [{ name = \"stop\", coordinate = \"ankle_angle_r\", upper_limit = -0.3, upper_stiffness = 1.0, lower_limit = 0.3, lower_stiffness = 1.0, damping = 0.0, transition = 0.1 }]\n",
            vec![
                "variant add_coordinate_limit_forces 'stop'",
                "lower_limit ≤ upper_limit (got 0.3 and -0.3)",
            ],
        ),
        (
            "limit_damping.toml",
            "default",
            "add_coordinate_limit_forces = [{ name = \"stop\", coordinate = \"ankle_angle_r\", upper_limit = 0.3, upper_stiffness = 1.0, lower_limit = -0.3, lower_stiffness = 1.0, damping = -2.0, transition = 0.1 }]\n",
            vec!["damping and transition ≥ 0"],
        ),
    ];
    for (file, extends, body, expected) in cases {
        let message = load_error(file, extends, body);
        for part in expected {
            assert!(message.contains(part), "{file}: '{part}' not in: {message}");
        }
    }
    // Massless everywhere below the hip: the compiled model is refused, naming the file.
    let message = load_error(
        "massless.toml",
        "default",
        "body_overrides.tibia_r = { mass_kg = 0.0, inertia_zz_kg_m2 = 0.0 }\nbody_overrides.talus_r = { mass_kg = 0.0, inertia_zz_kg_m2 = 0.0 }\nbody_overrides.calcn_r = { mass_kg = 0.0, inertia_zz_kg_m2 = 0.0 }\nbody_overrides.toes_r = { mass_kg = 0.0, inertia_zz_kg_m2 = 0.0 }\n",
    );
    assert!(message.contains("mass matrix"), "{message}");
}

/// mass_scale and height_scale on the muscle-driven models: masses × m, every muscle's optimal
/// fibre and tendon slack length × h, F_max unchanged (as OpenSim's ScaleTool), every path
/// length and moment arm × h at any pose; the prosthetic ankle's spring is an angle law and
/// keeps its stiffness.
#[test]
fn scaling_applies_to_muscles_and_the_prosthesis() {
    let (m, h) = (1.2, 1.1);
    for name in ["default", "transtibial"] {
        let base = Model::load(name).unwrap();
        let scaled = base
            .with_variant(&Variant {
                mass_scale: Some(m),
                height_scale: Some(h),
                ..Variant::default()
            })
            .unwrap();
        assert!((scaled.total_mass_kg() - m * base.total_mass_kg()).abs() < 1e-9);
        assert_eq!(scaled.muscles().len(), base.muscles().len());
        for (a, b) in base.muscles().iter().zip(scaled.muscles()) {
            let (pa, pb) = (a.contraction.parameters(), b.contraction.parameters());
            assert_eq!(
                pb.max_isometric_force_n, pa.max_isometric_force_n,
                "{}",
                a.name
            );
            assert!((pb.optimal_fiber_length_m - h * pa.optimal_fiber_length_m).abs() < 1e-15);
            assert!((pb.tendon_slack_length_m - h * pa.tendon_slack_length_m).abs() < 1e-15);
            assert_eq!(
                pb.pennation_angle_at_optimal_rad,
                pa.pennation_angle_at_optimal_rad
            );
        }
        assert_eq!(scaled.springs(), base.springs());
        let (mut da, mut db) = (Dynamics::new(&base), Dynamics::new(&scaled));
        let (mut arms_a, mut arms_b) = (vec![0.0; base.dof()], vec![0.0; base.dof()]);
        let hip = base.state_index("hip_flexion_r").unwrap();
        let knee = base.state_index("knee_angle_r").unwrap();
        for (hip_angle, knee_angle) in [(0.0, 0.0), (0.6, -1.6), (-0.3, -0.2)] {
            let mut state = base.default_state();
            state.q[hip] = hip_angle;
            state.q[knee] = knee_angle;
            let mut scaled_state = state.clone();
            for i in 0..scaled.dof() {
                if scaled.free_coordinate(i).motion == sim_core::model::Motion::Translational {
                    scaled_state.q[i] *= h;
                    scaled_state.qd[i] *= h;
                }
            }
            let controls = base.default_controls();
            da.assemble(&base, &state.view(), &controls, ForceSelection::default());
            db.assemble(
                &scaled,
                &scaled_state.view(),
                &controls,
                ForceSelection::default(),
            );
            for muscle in 0..base.muscles().len() {
                let (la, lb) = (
                    da.muscles[muscle].path.length_m,
                    db.muscles[muscle].path.length_m,
                );
                assert!(
                    (lb - h * la).abs() < 1e-12,
                    "{name} muscle {muscle}: {lb} vs {la}"
                );
                da.moment_arms(&base, muscle, &mut arms_a);
                db.moment_arms(&scaled, muscle, &mut arms_b);
                for (ra, rb) in arms_a.iter().zip(&arms_b) {
                    assert!((rb - h * ra).abs() < 1e-12);
                }
            }
        }
    }
}

/// locked_coordinates and actuation on the prosthesis: locking its ankle drops the spring and
/// the stop with the coordinate and keeps the 11 muscles; the passive actuation has none.
#[test]
fn locking_and_actuation_apply_to_the_prosthesis() {
    let base = transtibial();
    let locked = base
        .with_variant(&Variant {
            locked_coordinates: [("ankle_angle_r".to_string(), 0.1)].into(),
            ..Variant::default()
        })
        .unwrap();
    assert_eq!(locked.dof(), 8);
    assert_eq!(locked.muscles().len(), 11);
    assert!(locked.springs().is_empty());
    assert!(
        locked
            .coordinate_limits()
            .iter()
            .all(|l| l.name != "AnkleLimit_r")
    );
    // Locking the right knee as well (the vasti's moving insertion and the hamstrings' path
    // then depend on a constant): the right leg's two knee muscles stay and compile.
    let knee_locked = base
        .with_variant(&Variant {
            locked_coordinates: [("knee_angle_r".to_string(), -0.3)].into(),
            ..Variant::default()
        })
        .unwrap();
    assert_eq!(knee_locked.muscles().len(), 11);
    let vasti = knee_locked.muscle_index("vasti_r").unwrap();
    let mut dynamics = Dynamics::new(&knee_locked);
    let state = knee_locked.default_state();
    dynamics.assemble(
        &knee_locked,
        &state.view(),
        &knee_locked.default_controls(),
        ForceSelection::default(),
    );
    let locked_length = dynamics.muscles[vasti].path.length_m;
    let mut free_state = base.default_state();
    free_state.q[base.state_index("knee_angle_r").unwrap()] = -0.3;
    let mut free = Dynamics::new(&base);
    free.assemble(
        &base,
        &free_state.view(),
        &base.default_controls(),
        ForceSelection::default(),
    );
    let free_length = free.muscles[base.muscle_index("vasti_r").unwrap()]
        .path
        .length_m;
    assert!((locked_length - free_length).abs() < 1e-12);
    let passive = base.with_actuation(Actuation::Passive).unwrap();
    assert!(passive.muscles().is_empty() && passive.actuators().is_empty());
    assert_eq!(passive.springs().len(), 1);
}

// Against osim-rl's prosthesis model.

/// Same laws and parameters (the importer converts OpenSim's degrees): agreement to rounding,
/// N·m (relative to 1 + |τ|).
const MOMENT_RELATIVE: f64 = 1e-9;
/// Mass matrix entries of the right leg, kg·m².
const MASS_MATRIX: f64 = 1e-12;

/// OpenSim 4.6 on gait9dof18musc_pros_20180507.osim, every other coordinate at its default:
/// (ankle_angle_r °, its speed rad/s, the record values of ankleSpring + AnkleLimit_r, N·m).
/// From `realizeDynamics` and `getRecordValues` of the two forces (a one-off script).
const OPENSIM_ANKLE: [(f64, f64, f64); 17] = [
    (-60.0, 0.0, 635.6194490192345),
    (-50.0, 0.0, 396.34954084936214),
    (-45.0, 0.0, 226.71458676442586),
    (-40.0, 0.0, 157.07963267948966),
    (-30.0, 0.0, 117.80972450961724),
    (-10.0, 0.0, 39.269908169872416),
    (0.0, 0.0, 0.0),
    (10.0, 0.0, -39.269908169872416),
    (20.0, 0.0, -78.53981633974483),
    (25.0, 0.0, -148.17477042468107),
    (30.0, 0.0, -317.80972450961724),
    (40.0, 0.0, -557.0796326794897),
    (-55.0, 1.0, 500.6605500560278),
    (-45.0, -2.0, 243.03853164269646),
    (-10.0, 1.5, 37.769908169872416),
    (27.0, 0.5, -229.69155003241661),
    (45.0, -1.0, -661.3906418861552),
];

fn osim_rl(file: &str) -> Model {
    let path = osim_rl_models().join(file);
    Model::load_path(&path).unwrap_or_else(|e| panic!("importing {}: {e}", path.display()))
}

fn muscle_names(model: &Model) -> BTreeSet<String> {
    model.muscles().iter().map(|m| m.name.clone()).collect()
}

#[test]
fn the_same_muscles_are_removed_as_in_osim_rl() {
    let intact = osim_rl("gait9dof18musc.osim");
    let pros = osim_rl("gait9dof18musc_pros_20180507.osim");
    let default = Model::load("default").unwrap();
    let transtibial = Model::load("transtibial").unwrap();
    assert_eq!((intact.muscles().len(), pros.muscles().len()), (18, 15));
    let removed_there: BTreeSet<String> = muscle_names(&intact)
        .difference(&muscle_names(&pros))
        .cloned()
        .collect();
    let removed_here: BTreeSet<String> = muscle_names(&default)
        .difference(&muscle_names(&transtibial))
        .cloned()
        .collect();
    println!("osim-rl pros removes {removed_there:?}; transtibial removes {removed_here:?}");
    assert_eq!(removed_here, removed_there);
    // What osim-rl keeps and Human0914 has, the variant keeps too.
    for name in muscle_names(&default).intersection(&muscle_names(&pros)) {
        assert!(transtibial.muscle_index(name).is_some(), "{name}");
    }
}

/// Generalized force of the limit and spring forces on `coordinate` at a contact-free pose:
/// every coordinate 0 except the pelvis 2 m up and the swept one, contact off.
fn passive_moment(model: &Model, coordinate: &str, q: f64, qd: f64) -> f64 {
    let mut state = model.default_state();
    state.q.fill(0.0);
    state.qd.fill(0.0);
    state.q[model.state_index("pelvis_ty").unwrap()] = 2.0;
    let i = model.state_index(coordinate).unwrap();
    state.q[i] = q;
    state.qd[i] = qd;
    let mut dynamics = Dynamics::new(model);
    let controls = model.default_controls();
    dynamics.assemble(
        model,
        &state.view(),
        &controls,
        ForceSelection::unactuated(false, true),
    );
    let with = dynamics.generalized_forces()[i];
    dynamics.assemble(
        model,
        &state.view(),
        &controls,
        ForceSelection::unactuated(false, false),
    );
    with - dynamics.generalized_forces()[i]
}

#[test]
fn the_passive_ankle_moment_matches_osim_rl() {
    let pros = osim_rl("gait9dof18musc_pros_20180507.osim");
    let transtibial = Model::load("transtibial").unwrap();
    let mut worst = (0.0f64, String::new());
    let mut compared = 0;
    // −70° … 50° in 1° steps (both stops and their 10° transitions), at rest and moving.
    for degrees in -70..=50 {
        for qd in [0.0, 0.8, -1.3] {
            let q = f64::from(degrees).to_radians();
            let ours = passive_moment(&transtibial, "ankle_angle_r", q, qd);
            let theirs = passive_moment(&pros, "ankle_angle_r", q, qd);
            let error = (ours - theirs).abs() / (1.0 + theirs.abs());
            if error >= worst.0 {
                worst = (
                    error,
                    format!("{degrees}°, {qd} rad/s: {ours} vs {theirs} N·m"),
                );
            }
            compared += 1;
        }
    }
    println!(
        "prosthetic ankle vs osim-rl pros (imported), {compared} states: worst relative difference {:.1e} ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= MOMENT_RELATIVE, "{}", worst.1);
    let mut worst = (0.0f64, String::new());
    for (degrees, qd, expected) in OPENSIM_ANKLE {
        let ours = passive_moment(&transtibial, "ankle_angle_r", degrees.to_radians(), qd);
        let error = (ours - expected).abs() / (1.0 + expected.abs());
        if error >= worst.0 {
            worst = (
                error,
                format!("{degrees}°, {qd} rad/s: {ours} vs {expected} N·m"),
            );
        }
    }
    println!(
        "prosthetic ankle vs OpenSim 4.6: worst relative difference {:.1e} ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= MOMENT_RELATIVE, "{}", worst.1);
}

/// The prosthetic leg's mass distribution: the right leg's block of the mass matrix (hip, knee,
/// ankle) equals osim-rl's at any pose of that leg, and so does the total mass.
#[test]
fn the_prosthetic_leg_moves_like_osim_rls() {
    let pros = osim_rl("gait9dof18musc_pros_20180507.osim");
    let transtibial = Model::load("transtibial").unwrap();
    assert!(
        (transtibial.total_mass_kg() - pros.total_mass_kg()).abs() < 1e-9,
        "{} vs {} kg",
        transtibial.total_mass_kg(),
        pros.total_mass_kg()
    );
    let leg = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"];
    let mut worst: f64 = 0.0;
    for pose in [[0.0, 0.0, 0.0], [0.7, -1.4, 0.3], [-0.3, -0.1, -0.6]] {
        let matrix = |model: &Model| {
            let mut q = vec![0.0; model.dof()];
            for (name, value) in leg.iter().zip(pose) {
                q[model.state_index(name).unwrap()] = value;
            }
            let m = sim_core::dynamics::mass_matrix(model, &q);
            let index: Vec<usize> = leg.iter().map(|n| model.state_index(n).unwrap()).collect();
            index
                .iter()
                .flat_map(|&i| index.iter().map(move |&j| (i, j)))
                .map(|(i, j)| m[(i, j)])
                .collect::<Vec<f64>>()
        };
        for (a, b) in matrix(&transtibial).iter().zip(matrix(&pros)) {
            worst = worst.max((a - b).abs());
        }
    }
    println!("right-leg mass matrix vs osim-rl pros: worst difference {worst:.1e} kg·m²");
    assert!(worst <= MASS_MATRIX);
}
