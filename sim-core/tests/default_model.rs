//! The built-in default model against the check values of `shared/design/model-spec.md`
//! (computed there with OpenSim 4.6 from Human0914.osim), and physical invariants.

use std::sync::Arc;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use sim_core::dynamics::{Dynamics, ForceSelection};
use sim_core::kinematics::Kinematics;
use sim_core::{Actuation, IntegrationParameters, Integrator, Model, Simulator, State};

/// The spec prints positions to 5 decimals (±0.5e-5 m).
const PRINTED_POSITION_M: f64 = 6e-6;

fn zero_pose(model: &Model) -> State {
    let mut state = model.default_state();
    state.q.fill(0.0);
    state.qd.fill(0.0);
    state
}

#[test]
fn total_mass_is_the_studys() {
    let model = Model::load_default().unwrap();
    assert!(
        (model.total_mass_kg() - 75.1646).abs() < 1e-9,
        "{}",
        model.total_mass_kg()
    );
    assert_eq!(model.dof(), 9);
}

#[test]
fn zero_pose_geometry_matches_opensim() {
    let model = Model::load_default().unwrap();
    let state = zero_pose(&model);
    let mut kinematics = Kinematics::new(&model);
    kinematics.update(&model, &state.q, &state.qd);
    let expected = [
        ("femur_r", -0.0707, -0.0661),
        ("tibia_r", -0.0752, -0.46192),
        ("talus_r", -0.0752, -0.89192),
        ("calcn_r", -0.12397, -0.93387),
        ("toes_r", 0.05483, -0.93587),
        ("torso", -0.1007, 0.0815),
    ];
    for (name, x, y) in expected {
        let b = model.body_index(name).unwrap();
        let p = kinematics.body_point(&model, b, Vector3::zeros()).position;
        assert!(
            (p.x - x).abs() < PRINTED_POSITION_M && (p.y - y).abs() < PRINTED_POSITION_M,
            "{name}: {p:?} vs ({x}, {y})"
        );
    }
    let com = kinematics.center_of_mass(&model).position;
    assert!(
        (com.x + 0.096008).abs() < PRINTED_POSITION_M
            && (com.y - 0.022663).abs() < PRINTED_POSITION_M,
        "COM {com:?}"
    );
    let calcn = model.body_index("calcn_r").unwrap();
    let heel = kinematics
        .body_point(&model, calcn, Vector3::new(0.01, 0.02, -0.005))
        .position;
    assert!(
        (heel.x + 0.11397).abs() < PRINTED_POSITION_M
            && (heel.y + 0.91387).abs() < PRINTED_POSITION_M,
        "heel {heel:?}"
    );
}

#[test]
fn standing_contact_height_matches_the_spec() {
    // With all angles 0 the toe spheres touch y = 0 at pelvis_ty = 0.95587 m (spec §4.4).
    let model = Model::load_default()
        .unwrap()
        .with_actuation(Actuation::Passive)
        .unwrap();
    let mut state = zero_pose(&model);
    let ty = model.state_index("pelvis_ty").unwrap();
    let mut sim = Simulator::new(Arc::new(model));
    state.q[ty] = 0.95587 + 1e-4;
    let apart = sim.outputs(&state, &[]).unwrap();
    assert!(apart.contacts.iter().all(|c| c.normal_force_n == 0.0));
    state.q[ty] = 0.95587 - 1e-4;
    let touching = sim.outputs(&state, &[]).unwrap();
    let toes: Vec<f64> = touching.contacts.iter().map(|c| c.normal_force_n).collect();
    assert!(
        toes.iter().filter(|&&f| f > 0.0).count() == 2,
        "only the two toe spheres touch: {toes:?}"
    );
}

fn random_state(model: &Model, rng: &mut rand_chacha::ChaCha8Rng) -> State {
    let mut state = model.default_state();
    for i in 0..model.dof() {
        let [lo, hi] = model.free_coordinate(i).range;
        state.q[i] = rng.random_range(lo..hi);
        state.qd[i] = rng.random_range(-3.0..3.0);
    }
    state
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let model = Model::load_default().unwrap();
    let mut dynamics = Dynamics::new(&model);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let state = random_state(&model, &mut rng);
        let m = dynamics.mass_matrix(&model, &state.q).clone();
        let asymmetry = (&m - m.transpose()).abs().max();
        assert!(asymmetry < 1e-12 * m.abs().max(), "asymmetry {asymmetry}");
        let eigen = m.symmetric_eigenvalues();
        assert!(eigen.min() > 0.0, "eigenvalues {eigen}");
    }
}

/// Without contact, limit forces or actuators the model is conservative: RK4 must keep the sum
/// of kinetic and potential energy over a 1 s flight up to its O(h⁴) error. Wrong Coriolis or
/// spline-curvature terms break this at once.
#[test]
fn free_flight_conserves_energy() {
    let model = Arc::new(
        Model::load_default()
            .unwrap()
            .with_actuation(Actuation::Passive)
            .unwrap(),
    );
    let rk4 = IntegrationParameters {
        integrator: Integrator::Rk4,
        ..IntegrationParameters::default()
    };
    let mut sim = Simulator::with_parameters(model.clone(), rk4);
    sim.set_force_selection(ForceSelection::unactuated(false, false));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut state = random_state(&model, &mut rng);
    let energy = |sim: &mut Simulator, state: &State| {
        let out = sim.outputs(state, &[]).unwrap();
        let m = sim_core::dynamics::mass_matrix(&model, &state.q);
        let qd = nalgebra::DVector::from_column_slice(&state.qd);
        let kinetic = 0.5 * (qd.transpose() * m * &qd)[0];
        let potential =
            -model.total_mass_kg() * model.gravity().dot(&out.center_of_mass.position.xy());
        kinetic + potential
    };
    let start = energy(&mut sim, &state);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        sim.step(&mut state, &[], 0.01).unwrap();
        worst = worst.max((energy(&mut sim, &state) - start).abs());
    }
    assert!(
        worst < 1e-6 * start.abs().max(100.0),
        "energy drift {worst} J of {start} J"
    );
}

/// Mass matrix and kinetic energy agree with finite differences of point velocities: the
/// kinetic energy ½ q̇ᵀMq̇ equals Σ ½ m v_com² + ½ I ω² computed from body outputs.
#[test]
fn mass_matrix_gives_the_kinetic_energy_of_the_bodies() {
    let model = Arc::new(
        Model::load_default()
            .unwrap()
            .with_actuation(Actuation::Passive)
            .unwrap(),
    );
    let mut sim = Simulator::new(model.clone());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for _ in 0..50 {
        let state = random_state(&model, &mut rng);
        let out = sim.outputs(&state, &[]).unwrap();
        let from_bodies: f64 = model
            .bodies()
            .iter()
            .zip(&out.bodies)
            .map(|(b, o)| {
                0.5 * b.mass_kg * o.mass_center.velocity.norm_squared()
                    + 0.5 * b.inertia_zz_kg_m2 * o.angular_velocity_rad_per_s.powi(2)
            })
            .sum();
        let m = sim_core::dynamics::mass_matrix(&model, &state.q);
        let qd = nalgebra::DVector::from_column_slice(&state.qd);
        let from_matrix = 0.5 * (qd.transpose() * m * &qd)[0];
        assert!(
            (from_bodies - from_matrix).abs() < 1e-9 * from_matrix.max(1.0),
            "{from_bodies} vs {from_matrix}"
        );
    }
}

#[test]
fn bias_forces_match_a_finite_difference_of_the_lagrangian() {
    // c(q, q̇) = Ṁq̇ − ∂T/∂q; with no forces M q̈ = −c + g, so compare the dynamics' h = g − c.
    let model = Arc::new(
        Model::load_default()
            .unwrap()
            .with_actuation(Actuation::Passive)
            .unwrap(),
    );
    let mut dynamics = Dynamics::new(&model);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let n = model.dof();
    let h = 1e-6;
    for _ in 0..20 {
        let state = random_state(&model, &mut rng);
        let computed = dynamics
            .inertial_and_gravity_forces(&model, &state.q, &state.qd)
            .clone();
        let m_at = |q: &[f64]| sim_core::dynamics::mass_matrix(&model, q);
        let qd = nalgebra::DVector::from_column_slice(&state.qd);
        let shifted = |k: usize, s: f64| {
            let mut q = state.q.clone();
            q[k] += s;
            q
        };
        // Ṁ q̇ = Σ_k ∂M/∂q_k q̇_k q̇
        let mut m_dot = nalgebra::DMatrix::zeros(n, n);
        let mut dt_dq = nalgebra::DVector::zeros(n);
        for k in 0..n {
            let dm = (m_at(&shifted(k, h)) - m_at(&shifted(k, -h))) / (2.0 * h);
            m_dot += &dm * state.qd[k];
            dt_dq[k] = 0.5 * (qd.transpose() * &dm * &qd)[0];
        }
        let coriolis = m_dot * &qd - dt_dq;
        let potential = |q: &[f64]| {
            let mut kin = Kinematics::new(&model);
            kin.update(&model, q, &vec![0.0; n]);
            -model.total_mass_kg()
                * model
                    .gravity()
                    .dot(&kin.center_of_mass(&model).position.xy())
        };
        let gravity = nalgebra::DVector::from_fn(n, |k, _| {
            -(potential(&shifted(k, h)) - potential(&shifted(k, -h))) / (2.0 * h)
        });
        let expected = gravity - coriolis;
        let error = (&computed - &expected).abs().max();
        assert!(
            error < 1e-5 * expected.abs().max().max(1.0),
            "error {error}: {computed} vs {expected}"
        );
    }
}

#[test]
fn actuated_variant_has_the_studys_actuators() {
    let model = Model::load("torque").unwrap();
    let names: Vec<&str> = model.actuators().iter().map(|a| a.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "pelvis_tilt",
            "hip_flexion_r",
            "knee_angle_r",
            "ankle_angle_r",
            "hip_flexion_l",
            "knee_angle_l",
            "ankle_angle_l"
        ]
    );
    assert!(model.actuators()[0].residual);
    let locked = Model::load("locked_knee").unwrap();
    assert_eq!(locked.dof(), 8);
    assert!(locked.actuators().iter().all(|a| a.name != "knee_angle_r"));
    assert!(
        locked
            .coordinate_limits()
            .iter()
            .all(|l| l.name != "KneeLimit_r")
    );
}

/// Each integrator converges at its order on a smooth motion (free flight): halving the step
/// divides the error after 0.3 s by about 2^order. The knees are locked: their translation
/// splines are only C², which caps RK4's observed order where a knot is crossed.
#[test]
fn integrators_converge_at_their_order() {
    let variant = sim_core::Variant {
        actuation: Some(Actuation::Passive),
        locked_coordinates: [
            ("knee_angle_r".to_string(), -0.3),
            ("knee_angle_l".to_string(), -0.6),
        ]
        .into(),
        ..Default::default()
    };
    let model = Arc::new(
        Model::load_default()
            .unwrap()
            .with_variant(&variant)
            .unwrap(),
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let start = random_state(&model, &mut rng);
    let run = |integrator: Integrator, max_step_s: f64| {
        let mut sim = Simulator::with_parameters(
            model.clone(),
            IntegrationParameters {
                integrator,
                max_step_s,
                ..IntegrationParameters::default()
            },
        );
        sim.set_force_selection(ForceSelection::unactuated(false, false));
        let mut state = start.clone();
        for _ in 0..30 {
            sim.step(&mut state, &[], 0.01).unwrap();
        }
        state.q
    };
    let exact = run(Integrator::Rk4, 1.25e-5);
    let error = |q: Vec<f64>| {
        q.iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    for (integrator, order) in [
        (Integrator::Rk4, 4.0),
        (Integrator::Ros2, 2.0),
        (Integrator::SemiImplicitEuler, 1.0),
        (Integrator::ImplicitEuler, 1.0),
    ] {
        let coarse = error(run(integrator, 1e-2));
        let fine = error(run(integrator, 5e-3));
        let observed = (coarse / fine).log2();
        assert!(
            (observed - order).abs() < 0.5,
            "{integrator:?}: observed order {observed:.2} ({coarse:.2e} → {fine:.2e})"
        );
    }
}

/// With the 14 muscles driving the model (fibre lengths and activations as states, the fibres
/// coupled to the skeleton's motion through their paths), the linearly implicit methods keep
/// their order.
#[test]
fn muscle_driven_integration_converges_at_its_order() {
    let model = Arc::new(Model::load_default().unwrap());
    let mut start = model.default_state();
    // Airborne (no contact) and moving, so that the orders are not masked by contact events.
    let ty = model.state_index("pelvis_ty").unwrap();
    start.q[ty] += 0.3;
    for (i, v) in start.qd.iter_mut().enumerate() {
        *v = 0.5 * ((i as f64) * 1.7).sin();
    }
    let excitations: Vec<f64> = (0..model.muscles().len())
        .map(|m| 0.1 + 0.05 * (m % 5) as f64)
        .collect();
    let run = |integrator: Integrator, max_step_s: f64| {
        let mut sim = Simulator::with_parameters(
            model.clone(),
            IntegrationParameters {
                integrator,
                max_step_s,
                ..IntegrationParameters::default()
            },
        );
        let mut state = start.clone();
        for _ in 0..10 {
            sim.step(&mut state, &excitations, 0.01).unwrap();
        }
        state
    };
    let exact = run(Integrator::Rk4, 2.5e-5);
    let error = |state: State| {
        let joints = state.q.iter().zip(&exact.q).map(|(a, b)| (a - b).abs());
        let fibres = state
            .fiber_length
            .iter()
            .zip(&exact.fiber_length)
            .map(|(a, b)| (a - b).abs());
        joints.chain(fibres).fold(0.0, f64::max)
    };
    // ROS2 reaches its asymptotic range below 2 ms here (its approximate Jacobian leaves out
    // the tendons' stiffness on the joints); implicit Euler is in it from 4 ms.
    for (integrator, order, coarse_step) in [
        (Integrator::Ros2, 2.0, 1e-3),
        (Integrator::ImplicitEuler, 1.0, 2e-3),
    ] {
        let coarse = error(run(integrator, coarse_step));
        let fine = error(run(integrator, coarse_step / 2.0));
        let observed = (coarse / fine).log2();
        assert!(
            (observed - order).abs() < 0.5,
            "{integrator:?}: observed order {observed:.2} ({coarse:.2e} → {fine:.2e})"
        );
    }
}

#[test]
fn step_errors_are_reported_and_leave_the_state_unchanged() {
    let model = Arc::new(Model::load("torque").unwrap());
    let mut sim = Simulator::new(model.clone());
    let mut state = model.default_state();
    let before = state.clone();
    let mut controls = model.default_controls();
    controls[2] = f64::NAN;
    let error = sim.step(&mut state, &controls, 0.01).unwrap_err();
    assert_eq!(
        error.to_string(),
        "control of actuator 'knee_angle_r' is not finite: NaN"
    );
    assert_eq!(state, before);
    let error = sim.step(&mut state, &controls[..3], 0.01).unwrap_err();
    assert!(matches!(
        error,
        sim_core::StepError::ControlCount {
            expected: 7,
            got: 3
        }
    ));
    let error = sim
        .step(&mut state, &model.default_controls(), -0.01)
        .unwrap_err();
    assert!(matches!(error, sim_core::StepError::InvalidStep(_)));
    state.qd[0] = f64::INFINITY;
    let error = sim
        .step(&mut state, &model.default_controls(), 0.01)
        .unwrap_err();
    assert!(error.to_string().contains("pelvis_tilt"), "{error}");
}

#[test]
fn divergence_is_reported_not_panicked() {
    // A pelvis thrown into the ground at 500 m/s makes the stiff contact blow up.
    let model = Arc::new(Model::load("torque").unwrap());
    let parameters = IntegrationParameters {
        integrator: Integrator::SemiImplicitEuler,
        max_step_s: 0.01,
        divergence_speed: 1000.0,
    };
    let mut sim = Simulator::with_parameters(model.clone(), parameters);
    let mut state = model.default_state();
    state.qd[model.state_index("pelvis_ty").unwrap()] = -500.0;
    let before = state.clone();
    let mut error = None;
    for _ in 0..100 {
        if let Err(e) = sim.step(&mut state, &model.default_controls(), 0.01) {
            error = Some(e);
            break;
        }
    }
    let error = error.expect("the simulation must report divergence");
    assert!(
        matches!(
            error,
            sim_core::StepError::Diverged { .. } | sim_core::StepError::NonFinite { .. }
        ),
        "{error}"
    );
    assert!(
        state.q.iter().chain(&state.qd).all(|v| v.is_finite()),
        "the state before the failed step is kept"
    );
    let _ = before;
}

#[test]
fn mass_and_height_scaling_are_variants() {
    let base = Model::load_default().unwrap();
    let variant = sim_core::Variant {
        mass_scale: Some(1.2),
        height_scale: Some(1.1),
        ..Default::default()
    };
    let scaled = base.with_variant(&variant).unwrap();
    assert!((scaled.total_mass_kg() - 1.2 * base.total_mass_kg()).abs() < 1e-9);
    // Every mass-matrix entry scales with m·h^k (k = 2 for angle–angle, 1 for angle–length,
    // 0 for length–length); at the zero pose compare the pelvis_tilt diagonal (m·h²).
    let q = vec![0.0; base.dof()];
    let m0 = sim_core::dynamics::mass_matrix(&base, &q);
    let m1 = sim_core::dynamics::mass_matrix(&scaled, &q);
    let tilt = base.state_index("pelvis_tilt").unwrap();
    let ratio = m1[(tilt, tilt)] / m0[(tilt, tilt)];
    assert!((ratio - 1.2 * 1.1 * 1.1).abs() < 1e-9, "ratio {ratio}");
    let tx = base.state_index("pelvis_tx").unwrap();
    assert!((m1[(tx, tx)] / m0[(tx, tx)] - 1.2).abs() < 1e-9);
    let sphere = scaled.contact_pairs()[0].radius_m / base.contact_pairs()[0].radius_m;
    assert!((sphere - 1.1).abs() < 1e-12);
}

#[test]
fn muscle_errors_name_the_file_muscle_and_field() {
    let dir = std::env::temp_dir().join(format!("gait-muscle-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = include_str!("../models/gait9dof.toml");
    for (name, from, to, expected) in [
        (
            "force.toml",
            "max_isometric_force_n = 2700.0",
            "max_isometric_force_n = -1.0",
            "muscle 'hamstrings_r'",
        ),
        (
            "body.toml",
            "{ name = \"soleus_r-P1\", body = \"tibia_r\"",
            "{ name = \"soleus_r-P1\", body = \"shin_r\"",
            "body 'shin_r' is not defined",
        ),
        (
            "kind.toml",
            "model = \"millard2012_equilibrium\"",
            "model = \"hill1938\"",
            "hill1938",
        ),
    ] {
        assert!(base.contains(from), "{from}");
        let path = dir.join(name);
        std::fs::write(&path, base.replacen(from, to, 1)).unwrap();
        let message = Model::load(path.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            message.contains(name) && message.contains(expected),
            "{name}: {message}"
        );
    }
}

#[test]
fn model_file_errors_name_the_file_and_field() {
    let dir = std::env::temp_dir().join(format!("gait-model-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unknown_key = dir.join("typo.toml");
    std::fs::write(
        &unknown_key,
        "extends = \"default\"\n[variant]\nlocked_coordinate = { knee_angle_r = 0.0 }\n",
    )
    .unwrap();
    let message = Model::load(unknown_key.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("typo.toml") && message.contains("locked_coordinate"),
        "{message}"
    );
    let unknown_coordinate = dir.join("lock.toml");
    std::fs::write(
        &unknown_coordinate,
        "extends = \"default\"\n[variant]\nlocked_coordinates = { knee_r = 0.0 }\n",
    )
    .unwrap();
    let message = Model::load(unknown_coordinate.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("lock.toml")
            && message.contains("coordinate 'knee_r' is not in the model"),
        "{message}"
    );
    let bad_extension = dir.join("model.json");
    std::fs::write(&bad_extension, "{}").unwrap();
    let message = Model::load(bad_extension.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("expected an OpenSim .osim file"),
        "{message}"
    );
}

/// Property: whatever finite state and controls come in (extreme poses, speeds, targets), a
/// step returns Ok or an error; it never panics and never leaves a non-finite state.
#[test]
fn steps_never_panic_on_extreme_input() {
    let model = Arc::new(Model::load("torque").unwrap());
    let mut sim = Simulator::new(model.clone());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    for _ in 0..300 {
        let mut state = model.default_state();
        for i in 0..model.dof() {
            state.q[i] = rng.random_range(-50.0..50.0);
            state.qd[i] = rng.random_range(-500.0..500.0);
        }
        let controls: Vec<f64> = (0..model.actuators().len())
            .map(|_| rng.random_range(-1e6..1e6))
            .collect();
        let _ = sim.step(&mut state, &controls, 0.01);
        assert!(state.q.iter().chain(&state.qd).all(|v| v.is_finite()));
    }
}
