//! The imitation task: observation layout, rewards, terminations, reference motions from the
//! real recordings in `shared/data/gaits`, the replay check, and every built-in scenario.

use std::path::PathBuf;

use sim_core::Table;
use sim_core::task::reference::{ReferenceError, ReferenceMotion, ReferenceOptions};
use sim_core::task::{
    Environment, EpisodeStatus, ImitationEnv, TaskEnv, Termination, VectorEnv, builtin_scenarios,
    load_scenario,
};

fn shared_dir() -> PathBuf {
    std::env::var_os("GAIT_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"))
}

fn gait_file(name: &str) -> PathBuf {
    shared_dir().join("data/gaits").join(name)
}

fn imitation(name: &str) -> ImitationEnv {
    let mut config = load_scenario(name).unwrap();
    config.episode.random_phase = false;
    ImitationEnv::new(&config).unwrap()
}

#[test]
fn seed_preset_has_91_torque_and_133_muscle_values_in_the_documented_order() {
    let torque = imitation("walk_torque");
    let names = torque.observation_layout().names();
    assert_eq!(names.len(), 91);
    assert_eq!(torque.observation_size(), 91);
    let coordinates = [
        "pelvis_tilt",
        "hip_flexion_r",
        "knee_angle_r",
        "ankle_angle_r",
        "hip_flexion_l",
        "knee_angle_l",
        "ankle_angle_l",
    ];
    assert_eq!(names[0], "phase");
    for (k, c) in coordinates.iter().enumerate() {
        assert_eq!(names[1 + k], format!("q/{c}"));
        assert_eq!(names[8 + k], format!("qd/{c}"));
        assert_eq!(names[15 + k], format!("qdd/{c}"));
    }
    let bodies = [
        "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r", "femur_l", "tibia_l", "talus_l",
        "calcn_l", "toes_l",
    ];
    for (k, b) in bodies.iter().chain(["center_of_mass"].iter()).enumerate() {
        for (a, axis) in ["x", "y", "z"].iter().enumerate() {
            assert_eq!(names[22 + 3 * k + a], format!("position/{b}/{axis}"));
        }
    }
    for (k, b) in ["pelvis"]
        .iter()
        .chain(bodies.iter())
        .chain(["center_of_mass"].iter())
        .enumerate()
    {
        for (a, axis) in ["x", "y", "z"].iter().enumerate() {
            assert_eq!(names[55 + 3 * k + a], format!("velocity/{b}/{axis}"));
        }
    }
    // The values are what the names say.
    let obs = torque.observation();
    let state = torque.state();
    let model = torque.model();
    for (k, c) in coordinates.iter().enumerate() {
        assert_eq!(obs[1 + k], state.q[model.state_index(c).unwrap()]);
        assert_eq!(obs[8 + k], state.qd[model.state_index(c).unwrap()]);
    }
    assert!((obs[0] - torque.phase()).abs() < 1e-12);

    let muscle = imitation("walk_muscle");
    let names = muscle.observation_layout().names();
    assert_eq!(names.len(), 133);
    let muscles = [
        "hamstrings",
        "glut_max",
        "iliopsoas",
        "vasti",
        "gastroc",
        "soleus",
        "tib_ant",
    ];
    let ordered: Vec<String> = ["r", "l"]
        .iter()
        .flat_map(|side| muscles.iter().map(move |m| format!("{m}_{side}")))
        .collect();
    for (k, m) in ordered.iter().enumerate() {
        assert_eq!(names[91 + k], format!("activation/{m}"));
        assert_eq!(names[105 + k], format!("fiber_length/{m}"));
        assert_eq!(names[119 + k], format!("fiber_velocity/{m}"));
    }
    let obs = muscle.observation();
    assert!((obs[91] - 0.05).abs() < 1e-12, "initial activation");
    assert!(obs[105] > 0.01 && obs[105] < 0.5, "a fibre length in m");
}

#[test]
fn contact_wrenches_are_an_optional_group_normalised_by_weight() {
    let mut config = load_scenario("walk_torque").unwrap();
    config.episode.random_phase = false;
    config.observation.contact_wrenches = true;
    let env = ImitationEnv::new(&config).unwrap();
    let names = env.observation_layout().names();
    assert_eq!(names.len(), 91 + 6);
    assert_eq!(names[91], "contact/foot_r/fx_per_weight");
    assert_eq!(names[96], "contact/foot_l/mz_per_weight_height");
    // Standing on the reference pose: the vertical forces are a fraction of body weight, not
    // newtons.
    let obs = env.observation();
    assert!(
        obs[92].abs() < 5.0 && obs[95].abs() < 5.0,
        "{:?}",
        &obs[91..]
    );
}

/// The reference state of `env`'s current step.
fn reference_state(env: &ImitationEnv) -> sim_core::State {
    let mut state = env.state().clone();
    env.reference().pose(
        env.start_sample() + env.steps(),
        &mut state.q,
        &mut state.qd,
    );
    state
}

#[test]
fn each_reward_term_is_one_at_the_reference_and_falls_away_from_it() {
    let mut env = imitation("walk_torque");
    let model = env.model().clone();
    env.set_state(reference_state(&env)).unwrap();
    let terms = *env.last_reward_terms();
    assert!((terms.pose - 1.0).abs() < 1e-12, "{terms:?}");
    assert!((terms.end_effector - 1.0).abs() < 1e-12, "{terms:?}");
    assert!((terms.center_of_mass - 1.0).abs() < 1e-12, "{terms:?}");

    // Bending the right knee by 0.1 rad: r_q = exp(−10·0.01), the right foot moves, the centre
    // of mass a little.
    let mut bent = reference_state(&env);
    bent.q[model.state_index("knee_angle_r").unwrap()] -= 0.1;
    env.set_state(bent).unwrap();
    let terms = *env.last_reward_terms();
    assert!((terms.pose - (-0.1_f64).exp()).abs() < 1e-12, "{terms:?}");
    assert!(terms.end_effector < 0.999, "{terms:?}");
    assert!(terms.center_of_mass < 1.0, "{terms:?}");
    let further = {
        let mut s = reference_state(&env);
        s.q[model.state_index("knee_angle_r").unwrap()] -= 0.3;
        env.set_state(s).unwrap();
        *env.last_reward_terms()
    };
    assert!(further.pose < terms.pose && further.end_effector < terms.end_effector);

    // Shifting the whole body forward by 0.1 m changes only r_c = exp(−15·0.01).
    let mut shifted = reference_state(&env);
    shifted.q[model.state_index("pelvis_tx").unwrap()] += 0.1;
    env.set_state(shifted).unwrap();
    let terms = *env.last_reward_terms();
    assert!((terms.pose - 1.0).abs() < 1e-12);
    assert!((terms.end_effector - 1.0).abs() < 1e-12);
    assert!(
        (terms.center_of_mass - (-0.15_f64).exp()).abs() < 1e-9,
        "{terms:?}"
    );
}

#[test]
fn each_termination_fires_on_a_constructed_state() {
    let mut env = imitation("walk_torque");
    let model = env.model().clone();
    let ty = model.state_index("pelvis_ty").unwrap();
    let reference = reference_state(&env);
    assert_eq!(env.set_state(reference.clone()).unwrap(), None);

    let mut low = reference.clone();
    low.q[ty] = 0.6;
    assert_eq!(env.set_state(low).unwrap(), Some(Termination::PelvisTooLow));

    // The knee driven into its hyperextension stop at 100 rad/s: Human0914's KneeLimit
    // (114.6 N·m/rad, 11.46 N·m·s/rad) pushes back with more than 1000 N·m.
    let mut hyperextended = reference.clone();
    let knee = model.state_index("knee_angle_r").unwrap();
    hyperextended.q[knee] = 0.3;
    hyperextended.qd[knee] = 100.0;
    hyperextended.q[ty] += 0.2;
    assert_eq!(
        env.set_state(hyperextended).unwrap(),
        Some(Termination::LimitForce)
    );

    // Both feet 15 cm into the ground with the pelvis still above 0.75 m: contact
    // accelerations.
    let mut sunk = reference.clone();
    sunk.q[ty] -= 0.15;
    assert_eq!(
        env.set_state(sunk).unwrap(),
        Some(Termination::Acceleration)
    );

    // A diverging speed: the simulator refuses the step, the episode terminates.
    let mut wild = reference;
    wild.qd[model.state_index("hip_flexion_r").unwrap()] = 1.0e7;
    let _ = env.set_state(wild);
    let mut obs = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; env.reward_terms().len()];
    let action = vec![0.0; env.action_space().len()];
    let result = env.step(&action, &mut obs, &mut terms);
    assert_eq!(
        result.status,
        EpisodeStatus::Terminated(Termination::SimulatorFailure)
    );
    assert!(obs.iter().all(|v| v.is_finite()));
}

#[test]
fn initial_phase_probability_weights_the_starts_of_random_phase_episodes() {
    const RESETS: u64 = 400;
    // (starts at phase 0 of RESETS, samples a random phase draws from)
    let starts = |probability: f64| {
        let mut config = load_scenario("high_jump").unwrap();
        config.episode.initial_phase_probability = probability;
        let mut env = ImitationEnv::new(&config).unwrap();
        let mut observation = vec![0.0; env.observation_size()];
        let at_zero = (0..RESETS)
            .filter(|&seed| {
                env.reset(seed, &mut observation);
                env.start_sample() == 0
            })
            .count() as f64;
        (at_zero, env.reference().samples() - 1)
    };
    // A binomial count of RESETS draws lies within 4σ of its mean.
    let within = |count: f64, p: f64| {
        let n = RESETS as f64;
        (count - n * p).abs() <= 4.0 * (n * p * (1.0 - p)).sqrt() + 1.0
    };
    let (uniform, samples) = starts(0.0);
    let p_uniform = 1.0 / samples as f64;
    assert!(
        within(uniform, p_uniform),
        "{uniform} of {RESETS}, p {p_uniform}"
    );
    let (half, _) = starts(0.5);
    let p_half = 0.5 + 0.5 * p_uniform;
    assert!(
        within(half, p_half),
        "{half} of {RESETS} at phase 0, p {p_half}"
    );
    assert_eq!(starts(1.0).0, RESETS as f64);
    let mut config = load_scenario("high_jump").unwrap();
    config.episode.initial_phase_probability = 1.5;
    let error = ImitationEnv::new(&config).unwrap_err().to_string();
    assert!(
        error.contains("episode.initial_phase_probability"),
        "{error}"
    );
}

#[test]
fn the_horizon_truncates_and_bad_actions_are_clipped() {
    let mut config = load_scenario("walk_torque").unwrap();
    config.episode.horizon_steps = 3;
    config.episode.random_phase = false;
    let mut env = ImitationEnv::new(&config).unwrap();
    let mut obs = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; env.reward_terms().len()];
    env.reset(0, &mut obs);
    let mut action = vec![0.0; env.action_space().len()];
    let mut statuses = Vec::new();
    for _ in 0..3 {
        env.reference_action(&mut action);
        action[0] = f64::NAN;
        action[1] = 50.0;
        statuses.push(env.step(&action, &mut obs, &mut terms).status);
    }
    assert_eq!(
        statuses,
        [
            EpisodeStatus::Running,
            EpisodeStatus::Running,
            EpisodeStatus::Truncated
        ]
    );
    assert!(obs.iter().all(|v| v.is_finite()));
}

#[test]
fn a_one_off_reference_ends_in_its_end_pose_and_can_end_the_episode() {
    let jump = imitation("high_jump");
    let reference = jump.reference();
    let last = reference.samples() - 1;
    let model = jump.model();
    let at = |sample: usize, coordinate: &str| {
        reference.frame(sample).q[model.state_index(coordinate).unwrap()]
    };
    // The built-in jump's last keyframe (1.43 s): hip 25°, knee −30°, in flight with the
    // pelvis about 8 cm above its standing height (the centre of mass back at its take-off
    // height, the legs flexed for the landing); not its first pose (quiet stance) again.
    assert!((at(last, "hip_flexion_r").to_degrees() - 25.0).abs() < 1e-6);
    assert!((at(last, "knee_angle_r").to_degrees() + 30.0).abs() < 1e-6);
    assert!(at(last, "pelvis_ty") > at(0, "pelvis_ty") + 0.05);
    assert_eq!(at(last + 40, "hip_flexion_r"), at(last, "hip_flexion_r"));

    // Started three samples before the end, the episode ends on reaching the last sample.
    let statuses = |end_with_reference: bool| {
        let mut config = load_scenario("high_jump").unwrap();
        config.episode.random_phase = false;
        config.episode.end_with_reference = end_with_reference;
        config.episode.initial_phase = (last as f64 - 2.5) / (last + 1) as f64;
        let mut env = ImitationEnv::new(&config).unwrap();
        let mut obs = vec![0.0; env.observation_size()];
        let mut terms = vec![0.0; env.reward_terms().len()];
        env.reset(0, &mut obs);
        assert_eq!(env.start_sample(), last - 3);
        let mut action = vec![0.0; env.action_space().len()];
        (0..3)
            .map(|_| {
                env.reference_action(&mut action);
                env.step(&action, &mut obs, &mut terms).status
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(
        statuses(true),
        [
            EpisodeStatus::Running,
            EpisodeStatus::Running,
            EpisodeStatus::Terminated(Termination::TaskEnded)
        ]
    );
    assert_eq!(statuses(false), [EpisodeStatus::Running; 3]);

    let mut walk = load_scenario("walk_torque").unwrap();
    walk.episode.end_with_reference = true;
    let error = ImitationEnv::new(&walk).unwrap_err().to_string();
    assert!(
        error.contains("episode.end_with_reference") && error.contains("cyclic"),
        "{error}"
    );
}

/// Mean (r_q, r_e, r_c) and the time they cover: the first `window_s`, or until the episode
/// ends, of `scenario` from phase 0 with PD targets
/// from the reference: `feedforward` adds the inverse-dynamics torque of the reference and the
/// PD damping of its speed, τ = K_P(q_target − q) − K_D q̇ ⇒ q_target = q̂ + (τ̂ + K_D q̂̇)/K_P
/// (then clipped to the action range, as a policy's would be).
fn replay(scenario: &str, feedforward: bool, window_s: f64) -> [f64; 4] {
    use sim_core::analysis::inverse_dynamics::{
        ContactEstimate, ForefootLoad, InverseDynamicsOptions, inverse_dynamics,
    };
    use sim_core::analysis::trajectory::{KinematicTrajectory, TrajectoryOptions};
    let mut env = imitation(scenario);
    let model = env.model().clone();
    let steps = (window_s / env.control_interval_s()).round() as usize;
    let table = env.reference().to_table(&model, 2);
    let trajectory = KinematicTrajectory::from_table(
        &model,
        &table,
        TrajectoryOptions {
            filter_hz: None,
            treadmill_speed_m_per_s: None,
        },
    )
    .unwrap();
    // The forefoot load where the simulation applies it: under the toe sphere.
    let options = InverseDynamicsOptions {
        contact: ContactEstimate::whole_body(ForefootLoad::ToeSphere),
    };
    let torques = inverse_dynamics(&model, &trajectory, &options)
        .unwrap()
        .generalized_forces;
    let mut obs = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; env.reward_terms().len()];
    env.reset(0, &mut obs);
    let mut action = vec![0.0; env.action_space().len()];
    let (mut sums, mut taken) = ([0.0; 3], 0);
    for _ in 0..steps {
        let next = env.start_sample() + env.steps() + 1;
        let frame = env.reference().frame(next);
        for (a, actuator) in action.iter_mut().zip(model.actuators()) {
            let c = actuator.coordinate;
            let mut target = frame.q[c];
            if feedforward {
                target += (torques[next][c] + actuator.kd * frame.qd[c]) / actuator.kp;
            }
            let range = model.free_coordinate(c).range;
            *a = (2.0 * (target - range[0]) / (range[1] - range[0]) - 1.0).clamp(-1.0, 1.0);
        }
        let result = env.step(&action, &mut obs, &mut terms);
        let t = env.last_reward_terms();
        sums[0] += t.pose;
        sums[1] += t.end_effector;
        sums[2] += t.center_of_mass;
        taken += 1;
        if result.status.is_done() {
            break;
        }
    }
    let n = taken as f64;
    [
        sums[0] / n,
        sums[1] / n,
        sums[2] / n,
        n * env.control_interval_s(),
    ]
}

/// Check 2 of the issue: the torque model's PD targets driven by the reference itself. With the
/// study's gains (K_P 100, ankle 50 N·m/rad) and action range, open-loop replay cannot carry the
/// body for long (the stance knee and ankle need more torque than the range allows), so the
/// pose term is high over the first steps and decays later; the first steps are what show that
/// reference, kinematics and reward agree on conventions (a flipped sign or a mirrored side
/// would fall at once: r_q = exp(−10·Σ err²) is 0.67 for a single 0.2 rad error).
#[test]
fn replaying_the_reference_through_the_pd_targets_gives_high_pose_reward() {
    for scenario in ["walk_torque", "run_torque"] {
        for feedforward in [false, true] {
            let how = if feedforward {
                "reference + inverse-dynamics feedforward"
            } else {
                "reference angles"
            };
            let early = replay(scenario, feedforward, 0.1);
            let late = replay(scenario, feedforward, 0.5);
            println!(
                "{scenario}, PD targets = {how}: mean r_q, r_e, r_c over {:.2} s {:.3} {:.3} {:.3}; over {:.2} s {:.3} {:.3} {:.3}",
                early[3], early[0], early[1], early[2], late[3], late[0], late[1], late[2]
            );
            // Conventions: the first three steps track (r_q > 0.85), feet and centre of mass
            // stay on the reference over 0.1 s.
            let first = replay(scenario, feedforward, 0.03);
            assert!(first[0] > 0.85, "{scenario} {how}: first steps {first:?}");
            assert!(
                early[1] > 0.75 && early[2] > 0.95,
                "{scenario} {how}: {early:?}"
            );
        }
        // In walking the feedforward carries the body better: the pose term stays higher over
        // 0.5 s. (Running's stance loads exceed what the clipped targets can give, and the
        // replay ends early either way.)
        if scenario == "walk_torque" {
            assert!(replay(scenario, true, 0.5)[0] > replay(scenario, false, 0.5)[0]);
        }
    }
}

#[test]
fn every_real_recording_reads_and_its_cycle_is_found() {
    let model = sim_core::Model::load("torque").unwrap();
    let options = ReferenceOptions::default();
    // (file, expected period range in s, or None for a one-off motion)
    let cases: [(&str, Option<(f64, f64)>); 10] = [
        ("subject01_walk_IK.mot", Some((1.20, 1.26))),
        ("subject01_walk_IK.csv", Some((1.20, 1.26))),
        ("subject02_running_ik.mot", Some((0.65, 0.72))),
        ("subject02_running_ik.csv", Some((0.65, 0.72))),
        ("referenceCoordinates.sto", None),
        ("referenceCoordinates.csv", None),
        ("f0914m.FC2.HighJump.D2.sto", None),
        ("f0914m.FC2.HighJump.D2.csv", None),
        ("DJ1_ik.mot", None),
        ("DJ1_ik.csv", None),
    ];
    for (file, period) in cases {
        let table = Table::read(&gait_file(file)).unwrap();
        let reference = ReferenceMotion::from_table(&model, &table, &options)
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        println!(
            "{file}: clip {:.3} s, {} samples, detected period {:?} s, cyclic {}",
            reference.clip_duration_s(),
            reference.samples(),
            reference.detected_period_s(),
            reference.is_cyclic()
        );
        match period {
            Some((low, high)) => {
                let p = reference.detected_period_s().unwrap();
                assert!(p >= low && p <= high, "{file}: period {p}");
                assert!(reference.is_cyclic());
            }
            None => assert!(!reference.is_cyclic(), "{file}"),
        }
    }
    // Treadmill walking at the belt speed becomes overground walking at about 1.1 m/s.
    let table = Table::read(&gait_file("subject01_walk_IK.mot")).unwrap();
    let treadmill = ReferenceOptions {
        treadmill_speed_m_per_s: Some(1.1),
        ..ReferenceOptions::default()
    };
    let walk = ReferenceMotion::from_table(&model, &table, &treadmill).unwrap();
    assert!(
        (walk.speed_m_per_s() - 1.1).abs() < 0.05,
        "{}",
        walk.speed_m_per_s()
    );
    // Degrees in the .mot and radians in the .csv give the same motion.
    let csv = Table::read(&gait_file("subject01_walk_IK.csv")).unwrap();
    let from_csv = ReferenceMotion::from_table(&model, &csv, &treadmill).unwrap();
    let (a, b) = (walk.frame(30), from_csv.frame(30));
    for (x, y) in a.q.iter().zip(b.q) {
        assert!((x - y).abs() < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn a_cyclic_reference_repeats_with_the_pelvis_advancing_and_mirrors() {
    let model = sim_core::Model::load("torque").unwrap();
    let table = Table::read(&gait_file("subject01_walk_IK.mot")).unwrap();
    let options = ReferenceOptions {
        treadmill_speed_m_per_s: Some(1.1),
        ..ReferenceOptions::default()
    };
    let walk = ReferenceMotion::from_table(&model, &table, &options).unwrap();
    let n = walk.samples();
    let dof = model.dof();
    let (mut q0, mut qd0) = (vec![0.0; dof], vec![0.0; dof]);
    let (mut q1, mut qd1) = (vec![0.0; dof], vec![0.0; dof]);
    let tx = model.state_index("pelvis_tx").unwrap();
    for k in [0, 17, n - 1] {
        walk.pose(k, &mut q0, &mut qd0);
        walk.pose(k + 3 * n, &mut q1, &mut qd1);
        for i in 0..dof {
            let advance = if i == tx { 3.0 * walk.stride_m() } else { 0.0 };
            assert!((q1[i] - q0[i] - advance).abs() < 1e-12);
            assert!((qd1[i] - qd0[i]).abs() < 1e-9);
        }
    }
    // Across the wrap the pose is continuous: no jump larger than a normal step.
    walk.pose(n - 1, &mut q0, &mut qd0);
    walk.pose(n, &mut q1, &mut qd1);
    let knee = model.state_index("knee_angle_r").unwrap();
    assert!(
        (q1[knee] - q0[knee]).abs() < 0.1,
        "{} {}",
        q0[knee],
        q1[knee]
    );

    let mirrored = ReferenceMotion::from_table(
        &model,
        &table,
        &ReferenceOptions {
            mirror: true,
            ..options.clone()
        },
    )
    .unwrap();
    let (r, l) = (
        model.state_index("hip_flexion_r").unwrap(),
        model.state_index("hip_flexion_l").unwrap(),
    );
    assert_eq!(walk.frame(10).q[r], mirrored.frame(10).q[l]);
    assert_eq!(walk.frame(10).q[l], mirrored.frame(10).q[r]);
}

#[test]
fn bad_reference_files_name_the_file_column_and_row() {
    let model = sim_core::Model::load("torque").unwrap();
    let options = ReferenceOptions::default();
    let text = "time\tpelvis_tilt\tpelvis_tx\tpelvis_ty\thip_flexion_r\tknee_angle_r\tankle_angle_r\thip_flexion_l\tknee_angle_l\tankle_angle_l\n";
    let row = |t: f64, knee: &str| format!("{t}\t0\t0\t0.95\t0\t{knee}\t0\t0\t0\t0\n");
    let good: String = (0..5).map(|k| row(k as f64 * 0.01, "0")).collect();

    let missing = Table::parse(
        &format!(
            "time\tpelvis_tilt\tpelvis_tx\tpelvis_ty\thip_flexion_r\n{}",
            "0\t0\t0\t0.9\t0\n0.01\t0\t0\t0.9\t0\n0.02\t0\t0\t0.9\t0\n"
        ),
        "missing.csv",
    )
    .unwrap();
    let error = ReferenceMotion::from_table(&model, &missing, &options).unwrap_err();
    assert!(
        matches!(&error, ReferenceError::MissingCoordinate { path, coordinate } if path == "missing.csv" && coordinate == "knee_angle_r"),
        "{error}"
    );
    assert!(error.to_string().contains("knee_angle_r"));

    // A NaN is refused when the file is read, naming file, line and column.
    let nan = Table::parse(&format!("{text}{good}{}", row(0.05, "nan")), "nan.sto").unwrap_err();
    let message = nan.to_string();
    assert!(
        message.contains("nan.sto") && message.contains('7') && message.contains("knee_angle_r"),
        "{message}"
    );
    // ... and by the reference itself when a table is built in memory.
    let mut table = Table::parse(&format!("{text}{good}"), "memory").unwrap();
    table.rows[4][5] = f64::NAN;
    let error = ReferenceMotion::from_table(&model, &table, &options).unwrap_err();
    assert!(
        matches!(&error, ReferenceError::NonFinite { path, column, row, .. } if path == "memory" && column == "knee_angle_r" && *row == 5),
        "{error}"
    );

    let backwards = Table::parse(&format!("{text}{good}{}", row(0.02, "0")), "back.sto").unwrap();
    let error = ReferenceMotion::from_table(&model, &backwards, &options).unwrap_err();
    assert!(
        matches!(&error, ReferenceError::TimeNotIncreasing { path, line, .. } if path == "back.sto" && *line == 7),
        "{error}"
    );
}

#[test]
fn every_built_in_scenario_builds_resets_and_steps() {
    for name in builtin_scenarios() {
        let config = load_scenario(name).unwrap();
        let mut env = TaskEnv::new(&config).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut obs = vec![0.0; env.observation_size()];
        let mut terms = vec![0.0; env.reward_terms().len()];
        env.reset(3, &mut obs);
        let space = env.action_space().clone();
        let mut total = 0.0;
        for k in 0..20 {
            let action: Vec<f64> = space
                .low
                .iter()
                .zip(&space.high)
                .map(|(lo, hi)| lo + (hi - lo) * (0.5 + 0.1 * ((k as f64) * 0.7).sin()))
                .collect();
            let result = env.step(&action, &mut obs, &mut terms);
            assert!(result.reward.is_finite(), "{name}");
            assert!(obs.iter().all(|v| v.is_finite()), "{name}");
            total += result.reward;
            if result.status.is_done() {
                env.reset(4, &mut obs);
            }
        }
        println!(
            "{name}: {} observations, {} actions, reward terms {:?}, 20-step return {total:.3}",
            env.observation_size(),
            space.len(),
            env.reward_terms()
        );
    }
}

#[test]
fn batches_are_deterministic_per_seed_and_differ_per_actor() {
    let config = load_scenario("walk_torque").unwrap();
    let run = |actor: u64| {
        let envs = TaskEnv::batch(&config, 3).unwrap();
        let mut batch = VectorEnv::new(envs, 42, actor);
        let actions = vec![0.1; batch.len() * batch.action_size()];
        for _ in 0..15 {
            batch.step(&actions);
        }
        batch.observations.clone()
    };
    assert_eq!(run(0), run(0));
    assert_ne!(run(0), run(1));
}
