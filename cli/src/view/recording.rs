//! A motion read from a file: its coordinates per row, interpolated at any time within it, and
//! the activation of each muscle that has a column.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use sim_core::analysis::{KinematicTrajectory, TrajectoryOptions};
use sim_core::{Model, Table};

use sim_core::skeleton::Skeleton;

/// A motion read from a file.
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// File name, for titles.
    pub name: String,
    /// Coordinates per row (radians, metres) and their times, s.
    pub trajectory: KinematicTrajectory,
    /// Muscle index in [`Model::muscles`] and its activation per row.
    activations: Vec<(usize, Vec<f64>)>,
}

/// The column of `table` holding the activation of `muscle`: `<m>_activation` (gait sim),
/// `<m>.activation` (SCONE) or `/forceset/<m>/activation` (OpenSim states).
fn activation_column(table: &Table, muscle: &str) -> Option<usize> {
    [
        format!("{muscle}_activation"),
        format!("{muscle}.activation"),
        format!("/forceset/{muscle}/activation"),
    ]
    .iter()
    .find_map(|label| table.column(label))
}

/// The row interval holding `t` and the weight of its second row, or `None` outside the times.
fn bracket(times: &[f64], t: f64) -> Option<(usize, f64)> {
    let (first, last) = (*times.first()?, *times.last()?);
    let tolerance = 1e-9 * (last - first).abs().max(1.0);
    if t < first - tolerance || t > last + tolerance {
        return None;
    }
    let k = times
        .partition_point(|&x| x <= t)
        .clamp(1, times.len().max(2) - 1);
    if times.len() < 2 {
        return Some((0, 0.0));
    }
    let (a, b) = (times[k - 1], times[k]);
    Some((k - 1, ((t - a) / (b - a)).clamp(0.0, 1.0)))
}

fn lerp(values: &[f64], (k, w): (usize, f64)) -> f64 {
    if w == 0.0 || k + 1 >= values.len() {
        values[k]
    } else {
        values[k] * (1.0 - w) + values[k + 1] * w
    }
}

impl Recording {
    /// Reads the motion at `path` (an OpenSim .mot/.sto or a CSV of the model's coordinates),
    /// adding `treadmill_speed` (m/s) × t to pelvis_tx; `role` names it in errors.
    pub fn read(
        model: &Model,
        path: &Path,
        role: &str,
        treadmill_speed: Option<f64>,
    ) -> anyhow::Result<Self> {
        if !path.exists() {
            bail!(
                "{role} {}: no such file (expected an OpenSim .mot/.sto or a CSV of coordinates)",
                path.display()
            );
        }
        let table = Table::read(path)?;
        if sim_core::state_file::coordinate_columns(model, &table).is_empty() {
            bail!(
                "{}: no column holds a coordinate of the model '{}' (expected columns named as its coordinates, e.g. `hip_flexion_r`, `knee_angle_r_deg` or `/jointset/knee_r/knee_angle_r/value`; found: {})",
                path.display(),
                model.name(),
                table.labels.get(1..).unwrap_or_default().join(", ")
            );
        }
        let trajectory = KinematicTrajectory::from_table(
            model,
            &table,
            TrajectoryOptions {
                filter_hz: None,
                treadmill_speed_m_per_s: treadmill_speed,
            },
        )
        .with_context(|| format!("cannot read the motion {}", path.display()))?;
        if !trajectory.defaulted.is_empty() {
            eprintln!(
                "warning: {}: no column for {}; drawn at the model's defaults",
                path.display(),
                trajectory.defaulted.join(", ")
            );
        }
        let activations = model
            .muscles()
            .iter()
            .enumerate()
            .filter_map(|(m, muscle)| {
                let column = activation_column(&table, &muscle.name)?;
                Some((m, table.rows.iter().map(|row| row[column]).collect()))
            })
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            name: path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            ),
            trajectory,
            activations,
        })
    }

    /// Coordinates at `t` (linear between rows), or `None` outside the recording.
    pub fn q_at(&self, t: f64) -> Option<Vec<f64>> {
        let (k, w) = bracket(&self.trajectory.times_s, t)?;
        let q = &self.trajectory.q;
        Some(if w == 0.0 || k + 1 >= q.len() {
            q[k].clone()
        } else {
            q[k].iter()
                .zip(&q[k + 1])
                .map(|(a, b)| a * (1.0 - w) + b * w)
                .collect()
        })
    }

    /// Activation of each muscle with a column at `t`.
    pub fn activations_at(&self, t: f64) -> Vec<(usize, f64)> {
        let Some(at) = bracket(&self.trajectory.times_s, t) else {
            return Vec::new();
        };
        self.activations
            .iter()
            .map(|(m, values)| (*m, lerp(values, at)))
            .collect()
    }

    /// First and last time, s.
    pub fn time_range(&self) -> (f64, f64) {
        let times = &self.trajectory.times_s;
        (times[0], times[times.len() - 1])
    }

    /// Lowest foot point over every row, m.
    pub fn lowest_y(&self, model: &Model, skeleton: &Skeleton) -> f64 {
        self.trajectory
            .q
            .iter()
            .map(|q| skeleton.pose(model, q, &[]).lowest_y())
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brackets_times() {
        let times = [0.0, 1.0, 2.0];
        assert_eq!(bracket(&times, 0.0), Some((0, 0.0)));
        assert_eq!(bracket(&times, 1.5), Some((1, 0.5)));
        assert_eq!(bracket(&times, 2.0), Some((1, 1.0)));
        assert_eq!(bracket(&times, 2.5), None);
        assert_eq!(lerp(&[0.0, 10.0, 20.0], (1, 0.5)), 15.0);
    }
}
