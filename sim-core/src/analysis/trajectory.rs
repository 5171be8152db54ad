//! Kinematic trajectories for analysis: coordinates read from a motion file, filtered and
//! differentiated.

use super::AnalysisError;
use super::filter::{derivative, low_pass};
use crate::model::{Model, Motion};
use crate::storage::Table;

/// Options for turning recorded coordinates into a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryOptions {
    /// Zero-lag low-pass cutoff applied before differentiating, Hz (`None`: no filter). OpenSim's
    /// inverse-dynamics tool commonly uses 6 Hz for walking.
    pub filter_hz: Option<f64>,
    /// Treadmill belt speed added to `pelvis_tx` as `v·t`, m/s, so treadmill kinematics become
    /// overground ones (the feet then stand still in stance, as the contact model expects).
    pub treadmill_speed_m_per_s: Option<f64>,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        Self {
            filter_hz: Some(6.0),
            treadmill_speed_m_per_s: None,
        }
    }
}

/// q, q̇ and q̈ of the model's free coordinates at each frame.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicTrajectory {
    /// Frame times, s.
    pub times_s: Vec<f64>,
    /// Coordinates per frame (state order), rad or m.
    pub q: Vec<Vec<f64>>,
    /// Speeds per frame, rad/s or m/s.
    pub qd: Vec<Vec<f64>>,
    /// Accelerations per frame, rad/s² or m/s².
    pub qdd: Vec<Vec<f64>>,
    /// Free coordinates the file does not give (held at their defaults).
    pub defaulted: Vec<String>,
}

impl KinematicTrajectory {
    /// Reads the free coordinates of `model` from `table` (OpenSim, SCONE or CSV names; see
    /// [`crate::state_file`]), converts degrees, optionally filters and differentiates.
    pub fn from_table(
        model: &Model,
        table: &Table,
        options: TrajectoryOptions,
    ) -> Result<Self, AnalysisError> {
        let times: Vec<f64> = table.times().collect();
        if times.len() < 3 {
            return Err(AnalysisError::TooShort {
                path: table.origin.clone(),
                frames: times.len(),
            });
        }
        for k in 1..times.len() {
            if times[k] <= times[k - 1] {
                return Err(AnalysisError::TimeNotIncreasing {
                    path: table.origin.clone(),
                    line: table.lines.get(k).copied().unwrap_or(0),
                    time_s: times[k],
                });
            }
        }
        let columns = crate::state_file::coordinate_columns(model, table);
        let n = model.dof();
        let mut series: Vec<Vec<f64>> = (0..n)
            .map(|i| vec![model.free_coordinate(i).default_value; times.len()])
            .collect();
        let mut defaulted = Vec::new();
        for (i, values) in series.iter_mut().enumerate() {
            match columns.iter().find(|c| c.state_index == i) {
                Some(column) => {
                    for (k, row) in table.rows.iter().enumerate() {
                        values[k] = row[column.column] * column.to_si;
                    }
                }
                None => defaulted.push(model.free_coordinate(i).name.clone()),
            }
        }
        if let (Some(speed), Some(tx)) = (
            options.treadmill_speed_m_per_s,
            model.state_index("pelvis_tx"),
        ) {
            for (k, t) in times.iter().enumerate() {
                series[tx][k] += speed * (t - times[0]);
            }
        }
        let duration = times[times.len() - 1] - times[0];
        let rate = (times.len() - 1) as f64 / duration;
        if let Some(cutoff) = options.filter_hz {
            for values in &mut series {
                *values = low_pass(values, rate, cutoff);
            }
        }
        let speeds: Vec<Vec<f64>> = series.iter().map(|v| derivative(v, &times)).collect();
        let accelerations: Vec<Vec<f64>> = speeds.iter().map(|v| derivative(v, &times)).collect();
        let frame = |s: &[Vec<f64>], k: usize| s.iter().map(|v| v[k]).collect::<Vec<f64>>();
        Ok(Self {
            q: (0..times.len()).map(|k| frame(&series, k)).collect(),
            qd: (0..times.len()).map(|k| frame(&speeds, k)).collect(),
            qdd: (0..times.len()).map(|k| frame(&accelerations, k)).collect(),
            times_s: times,
            defaulted,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// Keeps only the frames from `start_s` to `end_s` (s, inclusive), e.g. complete gait cycles
    /// between heel strikes. Filtering and differentiation happened over the whole motion, so the
    /// kept frames are free of the edge effects a shorter recording would have; inverse
    /// dynamics is best computed before (see [`super::InverseDynamicsResult::keep_window`]).
    pub fn keep_window(&mut self, start_s: f64, end_s: f64) -> Result<(), AnalysisError> {
        let keep: Vec<bool> = self
            .times_s
            .iter()
            .map(|t| (start_s..=end_s).contains(t))
            .collect();
        let frames = keep.iter().filter(|&&k| k).count();
        if frames < 3 {
            return Err(AnalysisError::WindowTooShort {
                start_s,
                end_s,
                frames,
                first_s: self.times_s.first().copied().unwrap_or(f64::NAN),
                last_s: self.times_s.last().copied().unwrap_or(f64::NAN),
            });
        }
        retain_frames(&mut self.times_s, &keep);
        retain_frames(&mut self.q, &keep);
        retain_frames(&mut self.qd, &keep);
        retain_frames(&mut self.qdd, &keep);
        Ok(())
    }

    /// Adds `offset` (rad or m) to one free coordinate in every frame.
    pub fn shift(&mut self, state_index: usize, offset: f64) {
        for q in &mut self.q {
            q[state_index] += offset;
        }
    }
}

/// Keeps the elements of `values` whose frame `keep` marks.
pub(crate) fn retain_frames<T>(values: &mut Vec<T>, keep: &[bool]) {
    let mut k = keep.iter();
    values.retain(|_| *k.next().unwrap_or(&false));
}

/// Whether a coordinate is an angle (for unit conversion and reporting).
pub fn is_rotational(model: &Model, state_index: usize) -> bool {
    model.free_coordinate(state_index).motion == Motion::Rotational
}
