//! Initial states and control schedules from tables, by column name.
//!
//! Coordinate values may be named as OpenSim writes them: `hip_flexion_r`,
//! `/jointset/hip_r/hip_flexion_r/value`, or with a unit suffix (`hip_flexion_r_rad`,
//! `pelvis_tx_m`, `knee_angle_r_deg`). Speeds: `hip_flexion_r_u` (SCONE), `hip_flexion_r_speed`,
//! `/jointset/hip_r/hip_flexion_r/speed`. Muscle states: `vasti_r.activation`,
//! `vasti_r_activation`, `/forceset/vasti_r/activation`, and `…fiber_length`. Columns the model
//! has no use for are ignored and listed.

use crate::State;
use crate::model::{Model, Motion};
use crate::storage::Table;

/// What a column of a state table means.
#[derive(Debug, Clone, PartialEq)]
enum Column {
    Time,
    Value { coordinate: String, degrees: bool },
    Speed { coordinate: String, degrees: bool },
    MuscleState { muscle: String },
    Other,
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
            Some((muscle, "activation" | "fiber_length")) => Column::MuscleState {
                muscle: muscle.into(),
            },
            _ => Column::Other,
        };
    }
    for suffix in [
        ".activation",
        ".fiber_length",
        "_activation",
        "_fiber_length",
    ] {
        if let Some(muscle) = label.strip_suffix(suffix) {
            return Column::MuscleState {
                muscle: muscle.into(),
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
/// model's defaults.
pub fn state_from_table(model: &Model, table: &Table, row: usize) -> StateFromTable {
    let mut state = model.default_state();
    state.time_s = table.rows[row][0];
    let mut ignored = Vec::new();
    let mut has_value = vec![false; model.dof()];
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
            Column::MuscleState { .. } | Column::Other => false,
        };
        if !used {
            ignored.push(label.clone());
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

/// Controls over time: per actuator, linear interpolation of a table column (held constant
/// outside its time span), or a constant.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSchedule {
    times: Vec<f64>,
    /// Per actuator: column values at `times`, or a single constant.
    columns: Vec<Vec<f64>>,
}

/// A control schedule read from a table, with what was left out.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduleFromTable {
    /// The schedule.
    pub schedule: ControlSchedule,
    /// Columns that name no actuator.
    pub ignored: Vec<String>,
    /// Actuators without a column (held at `fallback`).
    pub defaulted: Vec<String>,
}

impl ControlSchedule {
    /// The same value for every actuator at all times.
    pub fn constant(actuators: usize, value: f64) -> Self {
        Self {
            times: Vec::new(),
            columns: vec![vec![value]; actuators],
        }
    }

    /// Columns named after actuators; an actuator without a column gets `fallback[i]`.
    pub fn from_table(model: &Model, table: &Table, fallback: &[f64]) -> ScheduleFromTable {
        let times: Vec<f64> = table.times().collect();
        let mut defaulted = Vec::new();
        let columns = model
            .actuators()
            .iter()
            .enumerate()
            .map(|(i, actuator)| match table.column(&actuator.name) {
                Some(c) => {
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
            })
            .collect();
        let ignored = table
            .labels
            .iter()
            .skip(1)
            .filter(|l| !model.actuators().iter().any(|a| &a.name == *l))
            .cloned()
            .collect();
        ScheduleFromTable {
            schedule: Self { times, columns },
            ignored,
            defaulted,
        }
    }

    /// Controls at time `t_s`, written into `out` (one per actuator).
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
                muscle: "vasti_r".into()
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
