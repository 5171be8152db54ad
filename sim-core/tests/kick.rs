//! The seed's penalty kick (`sim_core::task::kick`, appendix A of the study) and the
//! simulator's external loads it relies on: the built-in scenario, the ball's free flight and
//! rest, a scripted kick, the stance hold, the closest approach of known paths, the reaction on
//! the foot, determinism, and the loads' generalized forces.

// A global allocator must implement an unsafe trait; it only forwards to `System` and counts.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::{Vector2, Vector3};
use sim_core::dynamics::{Dynamics, ExternalLoad, ForceSelection};
use sim_core::kinematics::Kinematics;
use sim_core::task::kick::{BallState, BallisticPath, KICK_REWARD_TERMS, KickConfig, KickEnv};
use sim_core::task::{Environment, EpisodeStatus, TaskEnv, Termination, load_scenario};
use sim_core::{Model, State};

/// Counts the allocations of each thread (the tests of this binary run in parallel threads).
struct Counting;

thread_local! {
    static THREAD_ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged and only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = THREAD_ALLOCATIONS.try_with(|count| count.set(count.get() + 1));
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn thread_allocations() -> usize {
    THREAD_ALLOCATIONS.with(Cell::get)
}

/// The stance foot may move this much from where it is held, m (the task's requirement).
const MAX_STANCE_DRIFT_M: f64 = 0.01;

fn kick_env(config: &sim_core::task::ScenarioConfig) -> KickEnv {
    match TaskEnv::new(config).expect("the kick scenario builds") {
        TaskEnv::Kick(env) => *env,
        _ => panic!("kind = \"kick\" builds a KickEnv"),
    }
}

fn builtin() -> KickEnv {
    kick_env(&load_scenario("kick").unwrap())
}

fn at_rest(position_m: Vector2<f64>) -> BallState {
    BallState {
        position_m,
        velocity_m_per_s: Vector2::zeros(),
    }
}

/// The action holding the episode's initial pose.
fn hold_action(env: &KickEnv) -> Vec<f64> {
    let mut action = vec![0.0; env.action_space().len()];
    env.pose_action(&env.state().q.clone(), &mut action);
    action
}

#[test]
fn builtin_kick_scenario_resets_and_steps_with_zero_actions() {
    let config = load_scenario("kick").unwrap();
    let mut env = TaskEnv::new(&config).unwrap();
    assert_eq!(env.reward_terms(), KICK_REWARD_TERMS);
    // 9 coordinates and 9 speeds (no muscles on the torque model), then 6 ball values.
    assert_eq!(env.observation_size(), 9 + 9 + 6);
    assert_eq!(env.action_space().len(), 7);
    let mut observation = vec![f64::NAN; env.observation_size()];
    let mut terms = vec![f64::NAN; env.reward_terms().len()];
    env.reset(1, &mut observation);
    assert!(observation.iter().all(|v| v.is_finite()), "{observation:?}");
    let action = vec![0.0; env.action_space().len()];
    for _ in 0..50 {
        let result = env.step(&action, &mut observation, &mut terms);
        assert!(result.reward.is_finite() && terms.iter().all(|t| t.is_finite()));
        assert!(observation.iter().all(|v| v.is_finite()), "{observation:?}");
        assert_ne!(
            result.status,
            EpisodeStatus::Terminated(Termination::SimulatorFailure)
        );
        if result.status.is_done() {
            break;
        }
    }
}

#[test]
fn muscle_driven_shooter_takes_excitations_and_observes_muscle_states() {
    let mut config = load_scenario("kick").unwrap();
    config.model.source = "default".into();
    let mut env = kick_env(&config);
    let muscles = env.model().muscles().len();
    assert_eq!(muscles, 14);
    assert_eq!(
        env.action_space().len(),
        env.model().actuators().len() + muscles
    );
    assert_eq!(env.observation_size(), 9 + 9 + 3 * muscles + 6);
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; KICK_REWARD_TERMS.len()];
    env.reset(2, &mut observation);
    let mut action = hold_action(&env);
    for a in action.iter_mut().skip(env.model().actuators().len()) {
        *a = 0.2;
    }
    for _ in 0..5 {
        let result = env.step(&action, &mut observation, &mut terms);
        assert_eq!(result.status, EpisodeStatus::Running);
    }
    assert!(terms[3] > 0.0, "metabolic energy {terms:?}");
    assert!(observation.iter().all(|v| v.is_finite()));
}

#[test]
fn dropped_ball_falls_freely_then_rests_on_the_ground() {
    // The ball's bottom 0.5 m above the ground, 3 m ahead of the shooter.
    const DROP_M: f64 = 0.5;
    let mut env = builtin();
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; KICK_REWARD_TERMS.len()];
    env.reset(3, &mut observation);
    let action = hold_action(&env);
    let r = env.config().ball_radius_m;
    let g = env.model().gravity().norm();
    let h = env.simulator().parameters().max_step_s;
    let y0 = DROP_M + r;
    env.set_ball(at_rest(Vector2::new(3.0, y0)));
    let dt = env.control_interval_s();
    let mut worst: f64 = 0.0;
    let mut falling = true;
    for k in 1..=120 {
        env.step(&action, &mut observation, &mut terms);
        let y = env.ball().position_m.y;
        falling &= y > r;
        if falling {
            // Semi-implicit Euler at step h: yₙ = y₀ − g·h²·n(n+1)/2, i.e. the exact
            // y₀ − g·t²/2 lagged by exactly g·h·t/2 (first order).
            let t = k as f64 * dt;
            let exact = y0 - 0.5 * g * t * t;
            worst = worst.max((y - (exact - 0.5 * g * h * t)).abs());
            assert!(
                (y - exact).abs() <= 0.5 * g * h * t + 1e-12,
                "t = {t}: y = {y}, free fall {exact}"
            );
        }
    }
    assert!(worst < 1e-9, "discrete free fall off by {worst} m");
    // After 1.2 s the ball rests where the Hertz force carries its weight.
    let depth = env.ball_rest_depth_m();
    assert!(depth > 0.0 && depth < 1e-3, "rest penetration {depth} m");
    let ball = env.ball();
    assert!(
        (ball.position_m.y - (r - depth)).abs() < 2e-5,
        "rest height {} m, expected {} m",
        ball.position_m.y,
        r - depth
    );
    assert!(ball.velocity_m_per_s.norm() < 5e-3, "{ball:?}");
}

/// The PD targets of the scripted swing at time `t_s` (see [`scripted_kick`]): `initial` with
/// the right hip, knee and ankle (state indices) changed.
fn swing_targets(t_s: f64, initial: &[f64], [hip, knee, ankle]: [usize; 3], q: &mut [f64]) {
    q.copy_from_slice(initial);
    (q[hip], q[knee]) = match t_s {
        t if t < 0.15 => (-0.6, -1.4),
        t if t < 0.22 => (2.0, -1.4),
        _ => (2.0, 0.0),
    };
    q[ankle] = 0.6;
}

/// State indices of the right hip, knee and ankle: the joints of the scripted swing.
fn swing_joints(model: &Model) -> [usize; 3] {
    ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"].map(|name| model.state_index(name).unwrap())
}

/// A scripted swing of the right leg with PD targets: 0.15 s back (hip −0.6 rad, knee −1.4 rad),
/// then the hip forward hard (2 rad) with the knee still bent for 0.07 s, then the knee
/// straight; the right ankle held at 0.6 rad up, every other coordinate at its initial value.
/// Returns the episode's steps (status and reward) and the largest stance drift.
fn scripted_kick(env: &mut KickEnv, seed: u64) -> (Vec<(EpisodeStatus, f64)>, f64, Vec<f64>) {
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; KICK_REWARD_TERMS.len()];
    env.reset(seed, &mut observation);
    let joints = swing_joints(env.model());
    let initial = env.state().q.clone();
    let mut action = vec![0.0; env.action_space().len()];
    let mut q = initial.clone();
    let mut steps = Vec::new();
    let mut drift: f64 = 0.0;
    let mut trajectory = observation.clone();
    for k in 0..100 {
        let t = k as f64 * env.control_interval_s();
        swing_targets(t, &initial, joints, &mut q);
        env.pose_action(&q, &mut action);
        let result = env.step(&action, &mut observation, &mut terms);
        drift = drift.max(env.stance_drift_m());
        trajectory.extend_from_slice(&observation);
        steps.push((result.status, result.reward));
        if result.status.is_done() {
            break;
        }
    }
    (steps, drift, trajectory)
}

#[test]
fn scripted_swing_kicks_the_ball_forward_and_ends_the_episode() {
    let mut env = builtin();
    let (steps, drift, _) = scripted_kick(&mut env, 1);
    let (status, reward) = *steps.last().unwrap();
    assert_eq!(status, EpisodeStatus::Terminated(Termination::TaskEnded));
    let outcome = *env.outcome().expect("the ball was released");
    let v = outcome.path.start.velocity_m_per_s;
    // Measured: 11.2 m/s forward, 2.1 m/s up, a low shot landing about 5 m short; the toe
    // met the ball at about 10 m/s.
    assert!(v.x > 5.0, "ball velocity after the kick {v}");
    assert!(
        outcome.closest_distance_m.is_finite() && outcome.closest_distance_m > 0.0,
        "{outcome:?}"
    );
    let task = env.last_reward_terms().task;
    let config = env.config();
    assert!(
        (task - config.task_reward(outcome.closest_distance_m)).abs() < 1e-15 && task > 0.0,
        "task term {task}"
    );
    assert!(reward.is_finite());
    assert!(
        drift < MAX_STANCE_DRIFT_M,
        "the stance foot drifted {drift} m"
    );
    assert!(
        steps[..steps.len() - 1]
            .iter()
            .all(|(s, _)| *s == EpisodeStatus::Running)
    );
}

#[test]
fn approach_sums_to_the_gap_closed_before_the_touch() {
    let mut env = builtin();
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; KICK_REWARD_TERMS.len()];
    env.reset(4, &mut observation);
    let gap_at_reset = env.kicking_gap_m();
    let model = env.model().clone();
    let joints = swing_joints(&model);
    let initial = env.state().q.clone();
    let (mut q, mut action) = (initial.clone(), vec![0.0; env.action_space().len()]);
    let (mut approach, mut gap_at_touch) = (0.0, None);
    for k in 0..100 {
        swing_targets(
            k as f64 * env.control_interval_s(),
            &initial,
            joints,
            &mut q,
        );
        env.pose_action(&q, &mut action);
        let result = env.step(&action, &mut observation, &mut terms);
        approach += terms[4];
        assert_eq!(terms[5], 0.0, "the scripted kick does not fall");
        assert!(
            (result.reward - env.reward_spec().total(&terms)).abs() < 1e-12,
            "the reward is the weighted sum of the terms"
        );
        if gap_at_touch.is_none() && !env.ball_foot_contacts().iter().all(Option::is_none) {
            gap_at_touch = Some(env.kicking_gap_m());
        }
        if result.status.is_done() {
            break;
        }
    }
    // The approach telescopes: gap at reset minus the gap after the step of the first touch
    // (an overlap of millimetres), and nothing after it.
    let gap_at_touch = gap_at_touch.expect("the foot touched the ball");
    assert!(gap_at_reset > 0.05, "gap at reset {gap_at_reset} m");
    assert!(
        (approach - (gap_at_reset - gap_at_touch)).abs() < 0.05,
        "approach {approach} m, gap {gap_at_reset} m at reset, {gap_at_touch} m at the touch"
    );
}

#[test]
fn a_fall_before_the_release_costs_the_fall_penalty() {
    let mut env = builtin();
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; KICK_REWARD_TERMS.len()];
    env.reset(5, &mut observation);
    // Every PD target at the low end of its range: the stance knee folds, the shooter collapses.
    let action = vec![-1.0; env.action_space().len()];
    let penalty = env.config().fall_penalty;
    let mut last = None;
    for _ in 0..env.horizon_steps() {
        let result = env.step(&action, &mut observation, &mut terms);
        if result.status.is_done() {
            last = Some((result, terms.clone()));
            break;
        }
        assert_eq!(terms[5], 0.0);
    }
    let (result, terms) = last.expect("the collapse ends the episode");
    assert!(
        matches!(result.status, EpisodeStatus::Terminated(reason) if reason != Termination::TaskEnded && reason != Termination::SimulatorFailure),
        "{:?}",
        result.status
    );
    assert_eq!(terms[5], 1.0);
    assert!(
        (result.reward - env.reward_spec().total(&terms)).abs() < 1e-12
            && result.reward < -0.5 * penalty,
        "reward {} with the fall penalty {penalty}",
        result.reward
    );
}

#[test]
fn same_seed_gives_the_same_episode() {
    let mut a = builtin();
    let mut b = builtin();
    let (steps_a, _, trajectory_a) = scripted_kick(&mut a, 11);
    let (steps_b, _, trajectory_b) = scripted_kick(&mut b, 11);
    assert_eq!(steps_a, steps_b);
    assert_eq!(trajectory_a, trajectory_b);
    // Resetting the same environment replays it too; another seed starts elsewhere.
    let (steps_c, _, trajectory_c) = scripted_kick(&mut a, 11);
    assert_eq!((steps_a, trajectory_a.clone()), (steps_c, trajectory_c));
    let (_, _, other) = scripted_kick(&mut a, 12);
    assert_ne!(
        trajectory_a[..a.observation_size()],
        other[..a.observation_size()]
    );
}

#[test]
fn a_whole_kick_allocates_nothing() {
    // A copy, as `TaskEnv::batch` makes them: its buffers are sized for the episode too.
    let mut env = builtin().clone();
    let mut observation = vec![0.0; env.observation_size()];
    let mut terms = vec![0.0; KICK_REWARD_TERMS.len()];
    let mut action = vec![0.0; env.action_space().len()];
    let model = env.model().clone();
    let joints = swing_joints(&model);
    let mut initial = vec![0.0; model.dof()];
    let mut q = initial.clone();
    let before = thread_allocations();
    let mut last = EpisodeStatus::Running;
    for seed in [1, 2] {
        env.reset(seed, &mut observation);
        initial.copy_from_slice(&env.state().q);
        for k in 0..100 {
            swing_targets(
                k as f64 * env.control_interval_s(),
                &initial,
                joints,
                &mut q,
            );
            env.pose_action(&q, &mut action);
            last = env.step(&action, &mut observation, &mut terms).status;
            if last.is_done() {
                break;
            }
        }
    }
    let allocations = thread_allocations() - before;
    assert_eq!(last, EpisodeStatus::Terminated(Termination::TaskEnded));
    assert_eq!(allocations, 0, "allocations in two kicks with resets");
}

#[test]
fn reaction_on_the_foot_is_opposite_to_the_force_on_the_ball() {
    let mut env = builtin();
    let mut observation = vec![0.0; env.observation_size()];
    env.reset(5, &mut observation);
    let model = env.model().clone();
    let toe = model
        .description()
        .contact_geometry
        .iter()
        .find(|g| g.name == "r_toe")
        .unwrap();
    let body = model.body_index(&toe.body).unwrap();
    let mut kinematics = Kinematics::new(&model);
    kinematics.update(&model, &env.state().q, &env.state().qd);
    let location = Vector3::from(toe.location_m);
    let center = kinematics.body_point(&model, body, location).position.xy();
    // The ball 1 cm into the toe sphere, ahead of it and a little up, moving towards it.
    let r = env.config().ball_radius_m + toe.radius_m.unwrap();
    let normal = Vector2::new(0.8, 0.6).normalize();
    env.set_ball(BallState {
        position_m: center + normal * (r - 0.01),
        velocity_m_per_s: -normal * 2.0,
    });
    let force = env.couple();
    let contact = env.ball_foot_contacts()[1].expect("the toe touches the ball");
    assert!(
        env.ball_foot_contacts()[0].is_none(),
        "the heel is far away"
    );
    assert!((contact.depth_m - 0.01).abs() < 1e-12, "{contact:?}");
    assert!(contact.force_on_ball_n.dot(&normal) > 0.0, "{contact:?}");
    // The ball is off the ground: its only contact force is the foot's.
    assert_eq!(force, contact.force_on_ball_n);
    let loads = env.simulator().external_loads();
    let stance = env.config().stance_spheres.len();
    assert_eq!(
        loads.len(),
        stance + 2,
        "holds, then a reaction per kicking sphere"
    );
    assert_eq!(
        loads[stance].force_n,
        Vector2::zeros(),
        "no reaction on the heel"
    );
    let reaction = loads[stance + 1];
    assert_eq!(reaction.body, body);
    assert_eq!(reaction.force_n, -contact.force_on_ball_n);
    assert_eq!(reaction.stiffness_n_per_m, 0.0);
    assert_eq!(reaction.damping_n_s_per_m, 0.0);
    let p = reaction.point_in_body_m;
    let applied = kinematics
        .body_point(&model, body, Vector3::new(p.x, p.y, 0.0))
        .position
        .xy();
    assert!(
        (applied - contact.point_m).norm() < 1e-12,
        "reaction at {applied}, contact at {}",
        contact.point_m
    );
}

#[test]
fn closest_approach_of_known_paths() {
    let g = Vector2::new(0.0, -9.81);
    let start = BallState {
        position_m: Vector2::new(0.0, 0.11),
        velocity_m_per_s: Vector2::new(10.0, 6.0),
    };
    let path = BallisticPath::new(start, g, 11.0, 0.11);
    assert!(path.reaches_goal_plane);
    assert!((path.end().x - 11.0).abs() < 1e-12);
    // A target on the path: distance 0 at its time.
    let target = path.at(0.4);
    let (d, t) = path.closest_approach(target);
    assert!(d < 1e-9 && (t - 0.4).abs() < 1e-6, "d = {d}, t = {t}");
    // 1 m above the apex: the apex is closest (the curvature radius there, v_x²/g = 10.2 m, is
    // larger than 1 m).
    let apex_t = 6.0 / 9.81;
    let (d, t) = path.closest_approach(path.at(apex_t) + Vector2::new(0.0, 1.0));
    assert!(
        (d - 1.0).abs() < 1e-9 && (t - apex_t).abs() < 1e-6,
        "d = {d}, t = {t}"
    );
    // Beyond the goal plane, on the extended parabola: the end of the path is closest.
    let beyond = path.at(1.3);
    let (d, t) = path.closest_approach(beyond);
    assert!((t - path.end_time_s).abs() < 1e-12);
    assert!((d - (beyond - path.end()).norm()).abs() < 1e-12, "d = {d}");
    // A short lob lands before the goal: the path ends on the ground.
    let lob = BallisticPath::new(
        BallState {
            position_m: Vector2::new(0.0, 0.11),
            velocity_m_per_s: Vector2::new(3.0, 3.0),
        },
        g,
        11.0,
        0.11,
    );
    assert!(!lob.reaches_goal_plane);
    assert!((lob.end_time_s - 6.0 / 9.81).abs() < 1e-12 && (lob.end().y - 0.11).abs() < 1e-12);
    // A ball resting in contact (centre below its radius, no speed): the path is its position.
    let rest = BallisticPath::new(at_rest(Vector2::new(0.2, 0.1094)), g, 11.0, 0.11);
    assert_eq!(rest.end_time_s, 0.0);
    let (d, _) = rest.closest_approach(Vector2::new(11.2, 2.0));
    let expected: f64 = Vector2::new(11.0, 2.0 - 0.1094).norm();
    assert!((d - expected).abs() < 1e-12, "d = {d}");
}

#[test]
fn goal_keeper_and_target_geometry() {
    let config = KickConfig::default();
    // Laws 1, 2, 14; the keeper reaches the lower two thirds; the target is between the reach
    // and the crossbar.
    assert_eq!((config.goal_distance_m, config.goal_height_m), (11.0, 2.44));
    assert_eq!((config.ball_radius_m, config.ball_mass_kg), (0.11, 0.43));
    let reach = config.keeper_reach_m[1];
    assert!((reach - 2.44 * 2.0 / 3.0).abs() < 1e-12);
    assert!((config.target_height() - (reach + 2.44) / 2.0).abs() < 1e-12);
    assert!(config.on_target(config.target_height()));
    assert!(!config.on_target(1.5), "within the keeper's reach");
    assert!(
        !config.on_target(reach + 0.1),
        "the ball still touches the reach"
    );
    assert!(config.on_target(reach + 0.111));
    assert!(!config.on_target(2.4), "the ball hits the crossbar");
    assert!(config.on_target(2.32));
    assert_eq!(config.task_reward(0.0), 1.0);
    assert_eq!(config.task_reward(1.0), 0.5);
}

/// The point of application (calcn_r frame) and the pose used by the load tests.
fn load_setup() -> (Model, State, usize, Vector2<f64>) {
    let model = Model::load("torque").unwrap();
    let mut state = model.default_state();
    state
        .qd
        .iter_mut()
        .enumerate()
        .for_each(|(i, v)| *v = 0.3 - 0.1 * i as f64);
    let body = model.body_index("calcn_r").unwrap();
    (model, state, body, Vector2::new(0.12, 0.02))
}

/// ∂x/∂q of the body point by central differences, one column per coordinate.
fn point_jacobian(model: &Model, q: &[f64], body: usize, point: Vector2<f64>) -> Vec<Vector2<f64>> {
    const STEP: f64 = 1e-6;
    let mut kinematics = Kinematics::new(model);
    let zero = vec![0.0; q.len()];
    let local = Vector3::new(point.x, point.y, 0.0);
    (0..q.len())
        .map(|i| {
            let mut at = |delta: f64| {
                let mut shifted = q.to_vec();
                shifted[i] += delta;
                kinematics.update(model, &shifted, &zero);
                kinematics.body_point(model, body, local).position.xy()
            };
            (at(STEP) - at(-STEP)) / (2.0 * STEP)
        })
        .collect()
}

#[test]
fn external_force_enters_as_jacobian_transpose() {
    let (model, state, body, point) = load_setup();
    let controls = model.default_controls();
    let force = Vector2::new(30.0, -50.0);
    let mut dynamics = Dynamics::new(&model);
    dynamics.assemble(&model, &state.view(), &controls, ForceSelection::default());
    let without = dynamics.generalized_forces().clone();
    dynamics.set_external_loads(&[ExternalLoad::force(body, point, force)]);
    dynamics.assemble(&model, &state.view(), &controls, ForceSelection::default());
    let with = dynamics.generalized_forces().clone();
    let jacobian = point_jacobian(&model, &state.q, body, point);
    for (i, column) in jacobian.iter().enumerate() {
        let expected = column.dot(&force);
        let got = with[i] - without[i];
        assert!(
            (got - expected).abs() < 1e-6,
            "coordinate {}: Δh = {got}, Jᵀf = {expected}",
            model.free_coordinate(i).name
        );
    }
}

#[test]
fn anchor_pulls_towards_its_ground_point_and_damps_implicitly() {
    let (model, state, body, point) = load_setup();
    let controls = model.default_controls();
    let (k, c) = (2.0e5, 2.0e3);
    let mut kinematics = Kinematics::new(&model);
    kinematics.update(&model, &state.q, &state.qd);
    let here = kinematics.body_point(&model, body, Vector3::new(point.x, point.y, 0.0));
    let anchor = here.position.xy() + Vector2::new(0.003, -0.001);
    let expected_force = (anchor - here.position.xy()) * k - here.velocity.xy() * c;
    let mut dynamics = Dynamics::new(&model);
    dynamics.linearize(&model, &state.view(), &controls, ForceSelection::default());
    let (h0, d0) = (
        dynamics.generalized_forces().clone(),
        dynamics.damping().clone(),
    );
    dynamics.set_external_loads(&[ExternalLoad::anchor(body, point, anchor, k, c)]);
    dynamics.linearize(&model, &state.view(), &controls, ForceSelection::default());
    let jacobian = point_jacobian(&model, &state.q, body, point);
    let n = model.dof();
    for a in 0..n {
        let got = dynamics.generalized_forces()[a] - h0[a];
        let expected = jacobian[a].dot(&expected_force);
        assert!(
            (got - expected).abs() < 1e-4 * expected.abs().max(1.0),
            "Q[{a}] {got} vs {expected}"
        );
        for b in 0..n {
            // D = ∂h/∂q̇ gains −c·JᵀJ.
            let got = dynamics.damping()[(a, b)] - d0[(a, b)];
            let expected = -c * jacobian[a].dot(&jacobian[b]);
            assert!(
                (got - expected).abs() < 1e-4 * expected.abs().max(1.0),
                "D[{a},{b}] {got} vs {expected}"
            );
        }
    }
}
