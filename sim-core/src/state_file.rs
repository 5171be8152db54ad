//! Initial states and control schedules from tables, by column name.
//!
//! Coordinate values may be named as OpenSim writes them: `hip_flexion_r`,
//! `/jointset/hip_r/hip_flexion_r/value`, or with a unit suffix (`hip_flexion_r_rad`,
//! `pelvis_tx_m`, `knee_angle_r_deg`). Speeds: `hip_flexion_r_u` (SCONE), `hip_flexion_r_speed`,
//! `/jointset/hip_r/hip_flexion_r/speed`. Muscle states: `vasti_r.activation`,
//! `vasti_r_activation`, `/forceset/vasti_r/activation`, and `…fiber_length`. Columns the model
//! has no use for are ignored and listed.

use crate::model::{Model, Motion};
use crate::state::State;
use crate::storage::Table;

/// What a column of a state table means.
#[derive(Debug, Clone, PartialEq)]
enum Column {
    Time,
    Value {
        coordinate: String,
        degrees: bool,
    },
    Speed {
        coordinate: String,
        degrees: bool,
    },
    MuscleState {
        muscle: String,
        quantity: MuscleQuantity,
    },
    Other,
}

/// Which muscle state a column holds.
#[derive(Debug, Clone, Copy, PartialEq)]
enum MuscleQuantity {
    Activation,
    FiberLength,
}

fn classify(label: &str) -> Column {
    if label.eq_ignore_ascii_case("time") || label.eq_ignore_ascii_case("time_s") {
        return Column::Time;
    }
    if let Some(path) = label.strip_prefix("/jointset/") {
        let parts: Vec<&str> = path.split('/').collect();
        if parts.len() == 3 {
            return match parts[2] {
                "value" => Column::Value {
                    coordinate: parts[1].into(),
                    degrees: false,
                },
                "speed" => Column::Speed {
                    coordinate: parts[1].into(),
                    degrees: false,
                },
                _ => Column::Other,
            };
        }
        return Column::Other;
    }
    if let Some(path) = label.strip_prefix("/forceset/") {
        return match path.split_once('/') {
            Some((muscle, "activation")) => Column::MuscleState {
                muscle: muscle.into(),
                quantity: MuscleQuantity::Activation,
            },
            Some((muscle, "fiber_length")) => Column::MuscleState {
                muscle: muscle.into(),
                quantity: MuscleQuantity::FiberLength,
            },
            _ => Column::Other,
        };
    }
    for (suffix, quantity) in [
        (".activation", MuscleQuantity::Activation),
        (".fiber_length", MuscleQuantity::FiberLength),
        ("_activation", MuscleQuantity::Activation),
        ("_fiber_length_m", MuscleQuantity::FiberLength),
        ("_fiber_length", MuscleQuantity::FiberLength),
    ] {
        if let Some(muscle) = label.strip_suffix(suffix) {
            return Column::MuscleState {
                muscle: muscle.into(),
                quantity,
            };
        }
    }
    for (suffix, degrees) in [
        ("_speed_deg_per_s", true),
        ("_speed_rad_per_s", false),
        ("_speed_m_per_s", false),
        ("_speed", false),
        ("_u", false),
    ] {
        if let Some(c) = label.strip_suffix(suffix) {
            return Column::Speed {
                coordinate: c.into(),
                degrees,
            };
        }
    }
    for (suffix, degrees) in [("_deg", true), ("_rad", false), ("_m", false)] {
        if let Some(c) = label.strip_suffix(suffix) {
            return Column::Value {
                coordinate: c.into(),
                degrees,
            };
        }
    }
    Column::Value {
        coordinate: label.into(),
        degrees: false,
    }
}

/// A column holding a free coordinate's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinateColumn {
    /// Column index in the table.
    pub column: usize,
    /// State index of the coordinate.
    pub state_index: usize,
    /// Factor to SI units (π/180 for angles in degrees, else 1).
    pub to_si: f64,
}

/// The columns of `table` that hold free coordinates of `model` (values, not speeds).
pub fn coordinate_columns(model: &Model, table: &Table) -> Vec<CoordinateColumn> {
    let mut columns = Vec::new();
    for (c, label) in table.labels.iter().enumerate() {
        let Column::Value {
            coordinate,
            degrees,
        } = classify(label)
        else {
            continue;
        };
        let Some(coord) = model.coordinate(&coordinate) else {
            continue;
        };
        let Some(state_index) = coord.state_index else {
            continue;
        };
        let to_si = if coord.motion == Motion::Rotational && (degrees || table.in_degrees) {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        columns.push(CoordinateColumn {
            column: c,
            state_index,
            to_si,
        });
    }
    columns
}

/// A state read from a table, with what was left out.
#[derive(Debug, Clone, PartialEq)]
pub struct StateFromTable {
    /// The state (time of the row read).
    pub state: State,
    /// Columns with no counterpart in the model (unknown or locked coordinates, muscles).
    pub ignored: Vec<String>,
    /// Free coordinates without a value column (left at their defaults).
    pub defaulted: Vec<String>,
}

/// Reads the state at row `row` of `table`; coordinates or speeds not in the table keep the
/// model's defaults, muscle activations too, and fibre lengths not in the table are set to
/// their equilibrium with the tendon at the state read (as OpenSim's `equilibrateMuscles`).
pub fn state_from_table(model: &Model, table: &Table, row: usize) -> StateFromTable {
    let mut state = model.default_state();
    state.time_s = table.rows[row][0];
    let mut ignored = Vec::new();
    let mut has_value = vec![false; model.dof()];
    let mut fiber_lengths = Vec::new();
    for (c, label) in table.labels.iter().enumerate() {
        let value = table.rows[row][c];
        let mut assign = |coordinate: &str, degrees: bool, speed: bool| -> bool {
            let Some(coord) = model.coordinate(coordinate) else {
                return false;
            };
            let Some(i) = coord.state_index else {
                return false;
            };
            let to_si = if coord.motion == Motion::Rotational && (degrees || table.in_degrees) {
                std::f64::consts::PI / 180.0
            } else {
                1.0
            };
            if speed {
                state.qd[i] = value * to_si;
            } else {
                state.q[i] = value * to_si;
                has_value[i] = true;
            }
            true
        };
        let used = match classify(label) {
            Column::Time => true,
            Column::Value {
                coordinate,
                degrees,
            } => assign(&coordinate, degrees, false),
            Column::Speed {
                coordinate,
                degrees,
            } => assign(&coordinate, degrees, true),
            Column::MuscleState { muscle, quantity } => match model.muscle_index(&muscle) {
                Some(m) => {
                    match quantity {
                        MuscleQuantity::Activation => state.activation[m] = value,
                        MuscleQuantity::FiberLength => fiber_lengths.push((m, value)),
                    }
                    true
                }
                None => false,
            },
            Column::Other => false,
        };
        if !used {
            ignored.push(label.clone());
        }
    }
    if !model.muscles().is_empty() {
        let mut dynamics = crate::dynamics::Dynamics::new(model);
        // A muscle that cannot be balanced keeps the default state's fibre length.
        let mut balanced = state.clone();
        if dynamics.equilibrate_muscles(model, &mut balanced).is_ok() {
            state.fiber_length = balanced.fiber_length;
        }
        for (m, length) in fiber_lengths {
            state.fiber_length[m] = length;
        }
    }
    let defaulted = (0..model.dof())
        .filter(|&i| !has_value[i])
        .map(|i| model.free_coordinate(i).name.clone())
        .collect();
    StateFromTable {
        state,
        ignored,
        defaulted,
    }
}

/// Controls over time: per control (PD actuator target or muscle excitation, see
/// [`Model::control_names`]), linear interpolation of a table column (held constant outside its
/// time span), or a constant.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSchedule {
    times: Vec<f64>,
    /// Per control: column values at `times`, or a single constant.
    columns: Vec<Vec<f64>>,
}

/// A control schedule read from a table, with what was left out.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduleFromTable {
    /// The schedule.
    pub schedule: ControlSchedule,
    /// Columns that name no control.
    pub ignored: Vec<String>,
    /// Controls without a column (held at `fallback`).
    pub defaulted: Vec<String>,
}

/// The column of `table` holding muscle `name`'s excitation: `name`, `name.excitation`,
/// `name_excitation` or `/forceset/name`.
fn excitation_column(table: &Table, name: &str) -> Option<usize> {
    [
        name.to_string(),
        format!("{name}.excitation"),
        format!("{name}_excitation"),
        format!("/forceset/{name}"),
    ]
    .iter()
    .find_map(|label| table.column(label))
}

impl ControlSchedule {
    /// The same value for every one of `controls` controls at all times.
    pub fn constant(controls: usize, value: f64) -> Self {
        Self {
            times: Vec::new(),
            columns: vec![vec![value]; controls],
        }
    }

    /// Columns named after actuators (targets, converted from degrees when the table is) and
    /// muscles (excitations); a control without a column gets `fallback[i]`.
    pub fn from_table(model: &Model, table: &Table, fallback: &[f64]) -> ScheduleFromTable {
        let times: Vec<f64> = table.times().collect();
        let mut defaulted = Vec::new();
        let mut used = vec![false; table.labels.len()];
        let mut columns = Vec::new();
        for actuator in model.actuators() {
            let i = columns.len();
            columns.push(match table.column(&actuator.name) {
                Some(c) => {
                    used[c] = true;
                    let degrees = table.in_degrees
                        && model.free_coordinate(actuator.coordinate).motion == Motion::Rotational;
                    let to_si = if degrees {
                        std::f64::consts::PI / 180.0
                    } else {
                        1.0
                    };
                    table.rows.iter().map(|r| r[c] * to_si).collect()
                }
                None => {
                    defaulted.push(actuator.name.clone());
                    vec![fallback[i]]
                }
            });
        }
        for muscle in model.muscles() {
            let i = columns.len();
            columns.push(match excitation_column(table, &muscle.name) {
                Some(c) => {
                    used[c] = true;
                    table.rows.iter().map(|r| r[c]).collect()
                }
                None => {
                    defaulted.push(muscle.name.clone());
                    vec![fallback[i]]
                }
            });
        }
        let ignored = table
            .labels
            .iter()
            .zip(&used)
            .skip(1)
            .filter(|(_, used)| !**used)
            .map(|(label, _)| label.clone())
            .collect();
        ScheduleFromTable {
            schedule: Self { times, columns },
            ignored,
            defaulted,
        }
    }

    /// Controls at time `t_s`, written into `out` (one per control).
    pub fn at(&self, t_s: f64, out: &mut [f64]) {
        let k = self.times.partition_point(|&t| t <= t_s);
        for (value, column) in out.iter_mut().zip(&self.columns) {
            *value = if column.len() == 1 || k == 0 {
                column[0]
            } else if k >= self.times.len() {
                column[self.times.len() - 1]
            } else {
                let (t0, t1) = (self.times[k - 1], self.times[k]);
                let w = if t1 > t0 { (t_s - t0) / (t1 - t0) } else { 0.0 };
                column[k - 1] + w * (column[k] - column[k - 1])
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_names_of_opensim_scone_and_csv() {
        assert_eq!(
            classify("hip_flexion_r_u"),
            Column::Speed {
                coordinate: "hip_flexion_r".into(),
                degrees: false
            }
        );
        assert_eq!(
            classify("/jointset/knee_r/knee_angle_r/value"),
            Column::Value {
                coordinate: "knee_angle_r".into(),
                degrees: false
            }
        );
        assert_eq!(
            classify("pelvis_tx_m"),
            Column::Value {
                coordinate: "pelvis_tx".into(),
                degrees: false
            }
        );
        assert_eq!(
            classify("knee_angle_r_deg"),
            Column::Value {
                coordinate: "knee_angle_r".into(),
                degrees: true
            }
        );
        assert_eq!(
            classify("vasti_r.activation"),
            Column::MuscleState {
                muscle: "vasti_r".into(),
                quantity: MuscleQuantity::Activation,
            }
        );
        assert_eq!(
            classify("/forceset/soleus_l/fiber_length"),
            Column::MuscleState {
                muscle: "soleus_l".into(),
                quantity: MuscleQuantity::FiberLength,
            }
        );
        assert_eq!(
            classify("ankle_angle_l_speed"),
            Column::Speed {
                coordinate: "ankle_angle_l".into(),
                degrees: false
            }
        );
    }

    #[test]
    fn schedule_interpolates_and_holds() {
        let schedule = ControlSchedule {
            times: vec![0.0, 1.0],
            columns: vec![vec![0.0, 2.0], vec![5.0]],
        };
        let mut out = [0.0; 2];
        schedule.at(0.25, &mut out);
        assert_eq!(out, [0.5, 5.0]);
        schedule.at(3.0, &mut out);
        assert_eq!(out, [2.0, 5.0]);
        schedule.at(-1.0, &mut out);
        assert_eq!(out, [0.0, 5.0]);
    }
}
