//! The built-in default model's 14 muscles (issue 3): their geometry against OpenSim 4.6's
//! sweep of Human0914 in `../shared/data/models/Human0914_muscle_geometry.csv` (every row, both
//! legs), and their parameters against the same muscles imported from `Human0914.osim`.

mod common;

use common::shared_dir;
use sim_core::Model;
use sim_core::dynamics::{Dynamics, ForceSelection};

/// Path length and moment arm (issue 3: 0.1 mm), m.
const GEOMETRY_M: f64 = 1e-4;

/// One row of the OpenSim sweep.
struct SweepRow {
    muscle: String,
    coordinate: String,
    angle_rad: f64,
    length_m: f64,
    moment_arm_m: f64,
}

fn sweep() -> Vec<SweepRow> {
    let path = shared_dir().join("data/models/Human0914_muscle_geometry.csv");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (set GAIT_SHARED_DIR)", path.display()));
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("muscle,coordinate,angle_deg,angle_rad,mtu_length_m,moment_arm_m"),
        "{}: unexpected header",
        path.display()
    );
    lines
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let number = |i: usize| -> f64 { f[i].parse().unwrap() };
            SweepRow {
                muscle: f[0].into(),
                coordinate: f[1].into(),
                angle_rad: number(3),
                length_m: number(4),
                moment_arm_m: number(5),
            }
        })
        .collect()
}

#[test]
fn builtin_muscle_geometry_matches_the_opensim_sweep() {
    let model = Model::load("default").unwrap();
    assert_eq!(model.muscles().len(), 14);
    let rows = sweep();
    assert!(rows.len() > 1000, "{} rows", rows.len());
    let mut dynamics = Dynamics::new(&model);
    let mut arms = vec![0.0; model.dof()];
    let controls = model.default_controls();
    let (mut worst_length, mut worst_arm) = ((0.0f64, String::new()), (0.0f64, String::new()));
    let mut compared = 0;
    for side in ["r", "l"] {
        for row in &rows {
            let mut state = model.default_state();
            state.q.fill(0.0);
            let coordinate = format!("{}_{side}", row.coordinate);
            let i = model.state_index(&coordinate).unwrap();
            state.q[i] = row.angle_rad;
            dynamics.assemble(&model, &state.view(), &controls, ForceSelection::default());
            let name = format!("{}_{side}", row.muscle);
            let m = model.muscle_index(&name).unwrap();
            let length = dynamics.muscles[m].path.length_m;
            dynamics.moment_arms(&model, m, &mut arms);
            let context = format!(
                "{name} at {coordinate} = {:.0}°",
                row.angle_rad.to_degrees()
            );
            let length_error = (length - row.length_m).abs();
            if length_error > worst_length.0 {
                worst_length = (
                    length_error,
                    format!("{context}: {length} vs {}", row.length_m),
                );
            }
            let arm_error = (arms[i] - row.moment_arm_m).abs();
            if arm_error > worst_arm.0 {
                worst_arm = (
                    arm_error,
                    format!("{context}: {} vs {}", arms[i], row.moment_arm_m),
                );
            }
            compared += 1;
        }
    }
    println!(
        "built-in default: {compared} sweep rows: worst length error {:.2e} m ({}), moment arm {:.2e} m ({}) (bound 1e-4; the CSV has 6 decimals)",
        worst_length.0, worst_length.1, worst_arm.0, worst_arm.1
    );
    assert!(worst_length.0 <= GEOMETRY_M && worst_arm.0 <= GEOMETRY_M);
}

#[test]
fn builtin_muscles_have_the_osim_files_parameters() {
    let builtin = Model::load("default").unwrap();
    let imported = Model::load_path(&shared_dir().join("data/models/Human0914.osim")).unwrap();
    assert_eq!(builtin.muscles().len(), imported.muscles().len());
    for muscle in imported.muscles() {
        let m = builtin
            .muscle_index(&muscle.name)
            .unwrap_or_else(|| panic!("built-in model lacks {}", muscle.name));
        let ours = &builtin.muscles()[m];
        assert_eq!(
            ours.contraction.parameters(),
            muscle.contraction.parameters(),
            "{}",
            muscle.name
        );
        assert_eq!(ours.activation, muscle.activation, "{}", muscle.name);
        assert_eq!(
            ours.default_activation, muscle.default_activation,
            "{}",
            muscle.name
        );
    }
}
