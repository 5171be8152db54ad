//! The built-in `transtibial` variant against osim-rl's prosthesis model (issue 3):
//! `gait9dof18musc_pros_20180507.osim` and its intact sibling `gait9dof18musc.osim` (osim-rl
//! 3.0.11, fetched by `scripts/opensim_reference.py`), both imported by sim-core. Their importer
//! agreement with OpenSim 4.6 is checked in `opensim_agreement.rs`; the prosthetic ankle's
//! moments here are also compared with OpenSim's own values.

mod common;

use std::collections::BTreeSet;

use common::osim_rl_models;
use sim_core::Model;
use sim_core::dynamics::{Dynamics, ForceSelection};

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
