//! Agreement of sim-core's `Thelen2003Muscle` (`sim_core::muscle::thelen`) with OpenSim 4.6.
//!
//! Reference values come from `scripts/opensim_thelen_reference.py` on osim-rl 3.0.11's
//! gait9dof18musc.osim (18 Thelen muscles), run on demand with the Python of the setup step and
//! cached as `~/.cache/gait-rl/opensim-reference/thelen.json` (`GAIT_CACHE_DIR` moves it) until
//! the script changes. Each muscle is built from the recorded properties alone; each sample feeds
//! OpenSim's path length and lengthening speed, fibre-length state and activation into
//! `ThelenMuscle::contraction`. Every test prints its worst cases.

mod common;

use std::collections::BTreeMap;
use std::hint::black_box;
use std::sync::OnceLock;
use std::time::Instant;

use serde::Deserialize;
use sim_core::muscle::thelen::ThelenMuscle;
use sim_core::muscle::{Contraction, MuscleParameters, PathMotion};

/// Fibre velocity and forces: relative to the OpenSim value (issue 3).
const RELATIVE: f64 = 0.01;
/// Absolute floor of the force comparisons, in units of F_max.
const FORCE_FLOOR_PER_FMAX: f64 = 1e-3;
/// Absolute floor of the velocity comparison, in units of l_opt·v_max.
const VELOCITY_FLOOR_PER_VMAX: f64 = 1e-3;
/// Absolute floor of the multiplier comparisons (dimensionless).
const MULTIPLIER_FLOOR: f64 = 1e-3;
/// Pennation angle, rad.
const PENNATION_RAD: f64 = 1e-9;
/// Tendon length, m.
const TENDON_LENGTH_M: f64 = 1e-9;
/// Equilibrium fibre length, m.
const EQUILIBRIUM_M: f64 = 1e-6;

#[derive(Debug, Deserialize)]
struct Reference {
    opensim_version: String,
    muscles: BTreeMap<String, Properties>,
    samples: Vec<Sample>,
    equilibria: Vec<Equilibrium>,
    equilibrium_failures: Vec<EquilibriumInput>,
}

/// A muscle's properties as OpenSim uses them: `Muscle` ones by field, the rest (Thelen2003Muscle
/// properties by OpenSim name) in `thelen`.
#[derive(Debug, Deserialize)]
struct Properties {
    max_isometric_force: f64,
    optimal_fiber_length: f64,
    tendon_slack_length: f64,
    pennation_angle_at_optimal: f64,
    max_contraction_velocity: f64,
    minimum_fiber_length: f64,
    #[serde(flatten)]
    thelen: BTreeMap<String, f64>,
}

#[derive(Debug, Deserialize)]
struct Sample {
    muscle: String,
    state: usize,
    activation: f64,
    fiber_length_state: f64,
    length: f64,
    lengthening_speed: f64,
    fiber_length: f64,
    fiber_velocity: f64,
    tendon_force: f64,
    fiber_force: f64,
    active_fiber_force: f64,
    passive_fiber_force: f64,
    pennation_angle: f64,
    tendon_length: f64,
    normalized_fiber_length: f64,
    active_force_length_multiplier: f64,
    force_velocity_multiplier: f64,
}

#[derive(Debug, Deserialize)]
struct Equilibrium {
    muscle: String,
    state: usize,
    activation: f64,
    length: f64,
    lengthening_speed: f64,
    fiber_length: f64,
}

#[derive(Debug, Deserialize)]
struct EquilibriumInput {
    muscle: String,
    activation: f64,
    length: f64,
    lengthening_speed: f64,
}

/// The reference, computed on first use (about a second) and cached.
fn reference() -> &'static Reference {
    static REFERENCE: OnceLock<Reference> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = common::cache_dir().join("opensim-reference");
        let dir_arg = dir.display().to_string();
        common::run_python(&[
            "scripts/opensim_thelen_reference.py",
            "--out",
            &dir_arg,
            "--if-stale",
        ]);
        let text = std::fs::read_to_string(dir.join("thelen.json")).expect("thelen.json written");
        serde_json::from_str(&text).expect("thelen.json parses")
    })
}

fn muscles(reference: &Reference) -> BTreeMap<String, ThelenMuscle> {
    reference
        .muscles
        .iter()
        .map(|(name, p)| {
            let parameters = MuscleParameters {
                max_isometric_force_n: p.max_isometric_force,
                optimal_fiber_length_m: p.optimal_fiber_length,
                tendon_slack_length_m: p.tendon_slack_length,
                pennation_angle_at_optimal_rad: p.pennation_angle_at_optimal,
                max_contraction_velocity_lopt_per_s: p.max_contraction_velocity,
            };
            let muscle = ThelenMuscle::new(parameters, &p.thelen)
                .unwrap_or_else(|e| panic!("building {name}: {e}"));
            (name.clone(), muscle)
        })
        .collect()
}

fn path(length: f64, lengthening_speed: f64) -> PathMotion {
    PathMotion {
        length_m: length,
        lengthening_speed_m_per_s: lengthening_speed,
    }
}

/// The worst case of one quantity: the largest error relative to its bound.
#[derive(Debug, Default)]
struct Worst {
    ratio: f64,
    error: f64,
    expected: f64,
    ours: f64,
    place: String,
}

impl Worst {
    fn record(&mut self, ours: f64, expected: f64, bound: f64, place: &str) {
        let error = (ours - expected).abs();
        let ratio = if error.is_nan() {
            f64::INFINITY
        } else {
            error / bound
        };
        if ratio > self.ratio || (ratio == self.ratio && self.place.is_empty()) {
            *self = Worst {
                ratio,
                error,
                expected,
                ours,
                place: place.to_string(),
            };
        }
    }
}

#[test]
fn minimum_fiber_lengths_agree() {
    let reference = reference();
    let mut worst = 0.0f64;
    for (name, muscle) in muscles(reference) {
        let expected = reference.muscles[&name].minimum_fiber_length;
        let error = (muscle.minimum_fiber_length_m() - expected).abs();
        assert!(
            error <= 1e-15,
            "{name}: {} vs {expected}",
            muscle.minimum_fiber_length_m()
        );
        worst = worst.max(error);
    }
    println!("minimum fibre length: worst error {worst:.1e} m (bound 1e-15 m)");
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "one table of OpenSim reference quantities compared field by field"
)]
fn contraction_agrees() {
    let reference = reference();
    let muscles = muscles(reference);
    let names = [
        "fiber velocity (m/s)",
        "tendon force (N)",
        "fiber force (N)",
        "active fiber force (N)",
        "passive fiber force (N)",
        "pennation angle (rad)",
        "tendon length (m)",
        "fiber length (m)",
        "normalized fiber length",
        "force-length multiplier",
        "force-velocity multiplier",
    ];
    let mut worst: Vec<Worst> = names.iter().map(|_| Worst::default()).collect();
    let (mut concentric, mut thelen, mut eccentric, mut clamped) = (0, 0, 0, 0);
    for s in &reference.samples {
        let muscle = &muscles[&s.muscle];
        let p = muscle.parameters();
        let c: Contraction = muscle.contraction(
            s.activation,
            s.fiber_length_state,
            path(s.length, s.lengthening_speed),
        );
        let force_bound =
            |v: f64| (RELATIVE * v.abs()).max(FORCE_FLOOR_PER_FMAX * p.max_isometric_force_n);
        let velocity_floor = VELOCITY_FLOOR_PER_VMAX
            * p.optimal_fiber_length_m
            * p.max_contraction_velocity_lopt_per_s;
        let multiplier_bound = |v: f64| (RELATIVE * v.abs()).max(MULTIPLIER_FLOOR);
        let place = format!(
            "{} state {} (a {:.3}, l_M {:.5} m)",
            s.muscle, s.state, s.activation, s.fiber_length_state
        );
        let checks = [
            (
                c.fiber_velocity_m_per_s,
                s.fiber_velocity,
                (RELATIVE * s.fiber_velocity.abs()).max(velocity_floor),
            ),
            (
                c.tendon_force_n,
                s.tendon_force,
                force_bound(s.tendon_force),
            ),
            (c.fiber_force_n, s.fiber_force, force_bound(s.fiber_force)),
            (
                c.active_fiber_force_n,
                s.active_fiber_force,
                force_bound(s.active_fiber_force),
            ),
            (
                c.passive_fiber_force_n,
                s.passive_fiber_force,
                force_bound(s.passive_fiber_force),
            ),
            (c.pennation_angle_rad, s.pennation_angle, PENNATION_RAD),
            (c.tendon_length_m, s.tendon_length, TENDON_LENGTH_M),
            (c.fiber_length_m, s.fiber_length, TENDON_LENGTH_M),
            (c.normalized_fiber_length, s.normalized_fiber_length, 1e-9),
            (
                c.force_length_multiplier,
                s.active_force_length_multiplier,
                multiplier_bound(s.active_force_length_multiplier),
            ),
            (
                c.force_velocity_multiplier,
                s.force_velocity_multiplier,
                multiplier_bound(s.force_velocity_multiplier),
            ),
        ];
        for (w, (ours, expected, bound)) in worst.iter_mut().zip(checks) {
            w.record(ours, expected, bound, &place);
        }
        let threshold = reference.muscles[&s.muscle].thelen["fv_linear_extrap_threshold"]
            * reference.muscles[&s.muscle].thelen["Flen"];
        if c.clamped {
            clamped += 1;
        } else if s.force_velocity_multiplier <= 0.0 {
            concentric += 1;
        } else if s.force_velocity_multiplier >= threshold {
            eccentric += 1;
        } else {
            thelen += 1;
        }
    }
    println!(
        "Thelen2003Muscle vs OpenSim {}: {} samples ({} muscles); force-velocity regime: {concentric} concentric extrapolation, {thelen} Thelen's curve, {eccentric} eccentric extrapolation, {clamped} clamped at the minimum length",
        reference.opensim_version,
        reference.samples.len(),
        reference.muscles.len(),
    );
    for (name, w) in names.iter().zip(&worst) {
        println!(
            "  {name}: worst error {:.2e} = {:.2e} of its bound (OpenSim {:.6e}, ours {:.6e}) at {}",
            w.error, w.ratio, w.expected, w.ours, w.place
        );
    }
    for (name, w) in names.iter().zip(&worst) {
        assert!(w.ratio <= 1.0, "{name}: {w:?}");
    }
}

#[test]
fn equilibrium_fiber_length_agrees() {
    let reference = reference();
    let muscles = muscles(reference);
    let mut worst = Worst::default();
    for e in &reference.equilibria {
        let ours = muscles[&e.muscle]
            .equilibrium_fiber_length(e.activation, path(e.length, e.lengthening_speed))
            .unwrap_or_else(|err| panic!("{} state {}: {err}", e.muscle, e.state));
        worst.record(
            ours,
            e.fiber_length,
            EQUILIBRIUM_M,
            &format!("{} state {}", e.muscle, e.state),
        );
    }
    println!(
        "equilibrium fibre length, {} cases: worst error {:.2e} m (bound {EQUILIBRIUM_M:.0e} m; OpenSim {:.9} m, ours {:.9} m at {})",
        reference.equilibria.len(),
        worst.error,
        worst.expected,
        worst.ours,
        worst.place
    );
    assert!(worst.ratio <= 1.0, "{worst:?}");

    for f in &reference.equilibrium_failures {
        let result = muscles[&f.muscle]
            .equilibrium_fiber_length(f.activation, path(f.length, f.lengthening_speed));
        assert!(
            result.is_err(),
            "{}: OpenSim fails, ours gives {result:?}",
            f.muscle
        );
    }
    println!(
        "equilibrium failures: OpenSim and ours both fail in all {} cases where OpenSim fails",
        reference.equilibrium_failures.len()
    );
}

/// Cost of one `contraction` call over the reference samples (printed, not asserted; run with
/// `--release` for the figure that matters).
#[test]
fn contraction_cost() {
    let reference = reference();
    let muscles = muscles(reference);
    let inputs: Vec<(&ThelenMuscle, f64, f64, PathMotion)> = reference
        .samples
        .iter()
        .map(|s| {
            (
                &muscles[&s.muscle],
                s.activation,
                s.fiber_length_state,
                path(s.length, s.lengthening_speed),
            )
        })
        .collect();
    let rounds = if cfg!(debug_assertions) { 20 } else { 400 };
    let start = Instant::now();
    let mut sum = 0.0;
    for _ in 0..rounds {
        for &(muscle, a, l, motion) in &inputs {
            sum += black_box(muscle)
                .contraction(black_box(a), black_box(l), black_box(motion))
                .tendon_force_n;
        }
    }
    let calls = (rounds * inputs.len()) as f64;
    let per_call_ns = start.elapsed().as_secs_f64() * 1e9 / calls;
    black_box(sum);
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    println!(
        "ThelenMuscle::contraction: {per_call_ns:.1} ns per call ({profile} build, {calls} calls)"
    );
}
