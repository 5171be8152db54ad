//! A reference motion prepared for one model: coordinates sampled at the control rate over one
//! cycle (or the whole clip), their speeds, and the reference's end-effector and centre-of-mass
//! positions computed with the model's own kinematics.
//!
//! A cyclic reference repeats indefinitely: the pose is periodic and the pelvis advances by the
//! stride each cycle. A recording that is not exactly periodic is made so by removing the
//! linear drift between the start and the end of the cycle (per coordinate), which leaves the
//! shape within the cycle untouched and closes the loop.

use nalgebra::{Point2, Vector2, Vector3};
use thiserror::Error;

use super::builtin::BuiltinMotion;
use crate::analysis::inverse_dynamics::ground_offset;
use crate::analysis::trajectory::KinematicTrajectory;
use crate::kinematics::Kinematics;
use crate::model::{Model, Motion};
use crate::state_file::{CoordinateColumn, coordinate_columns};
use crate::storage::Table;

/// Why a reference motion could not be prepared.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ReferenceError {
    /// A free coordinate of the model has no column in the file.
    #[error(
        "{path}: no column for coordinate '{coordinate}' of the model (expected a column named \
         '{coordinate}', '{coordinate}_rad'/'_m'/'_deg' or '/jointset/<joint>/{coordinate}/value')"
    )]
    MissingCoordinate {
        /// File.
        path: String,
        /// Coordinate name.
        coordinate: String,
    },
    /// A value is NaN or infinite.
    #[error("{path}:{line}: column '{column}' (row {row}) is not a finite number: {value}")]
    NonFinite {
        /// File.
        path: String,
        /// Line in the file.
        line: usize,
        /// Data row, from 1.
        row: usize,
        /// Column label.
        column: String,
        /// The value.
        value: f64,
    },
    /// Times do not increase strictly.
    #[error(
        "{path}:{line}: time {time_s} s does not increase (previous row {previous_s} s); \
         expected strictly increasing times"
    )]
    TimeNotIncreasing {
        /// File.
        path: String,
        /// Line in the file.
        line: usize,
        /// The time, s.
        time_s: f64,
        /// The previous row's time, s.
        previous_s: f64,
    },
    /// The file has too few rows.
    #[error("{path}: {rows} rows; a reference motion needs at least 3")]
    TooShort {
        /// File.
        path: String,
        /// Rows.
        rows: usize,
    },
    /// The cycle asked for does not fit in the recording.
    #[error(
        "{path}: the cycle {start_s:.3}–{end_s:.3} s does not fit in the recording \
         ({first_s:.3}–{last_s:.3} s)"
    )]
    CycleOutsideRecording {
        /// File.
        path: String,
        /// Cycle start, s.
        start_s: f64,
        /// Cycle end, s.
        end_s: f64,
        /// First time of the file, s.
        first_s: f64,
        /// Last time of the file, s.
        last_s: f64,
    },
    /// An option has an unusable value.
    #[error("reference option '{option}' = {value}: {expected}")]
    InvalidOption {
        /// Option name (the config key).
        option: &'static str,
        /// Its value.
        value: f64,
        /// What is expected.
        expected: &'static str,
    },
    /// A body named as an end effector is not in the model.
    #[error("end effector '{0}' is not a body of the model")]
    UnknownBody(String),
}

/// How a reference is turned into samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceOptions {
    /// Sample interval = the control interval of the task, s.
    pub control_interval_s: f64,
    /// Cycle period, s; `None`: the built-in motion's, or detected from the file by
    /// autocorrelation (the first peak above 0.5 of the most varying rotational
    /// coordinate, at lags of 0.3 s to half the file), or the whole file when none is found.
    pub period_s: Option<f64>,
    /// Start of the cycle within the file, s (`None`: its first time).
    pub start_s: Option<f64>,
    /// Length of reference the reward uses, s (`None`: one period). The clip repeats beyond its
    /// end, so the episode horizon may be longer. The seed used two steps (≈ 1.3 s).
    pub clip_s: Option<f64>,
    /// Whether the motion repeats; `None`: cyclic when a period is known.
    pub cyclic: Option<bool>,
    /// Swap left and right (`_r` ↔ `_l` coordinates), e.g. to imitate with the other leg.
    pub mirror: bool,
    /// Treadmill belt speed, m/s, added to `pelvis_tx` as v·t.
    pub treadmill_speed_m_per_s: Option<f64>,
    /// Added to `pelvis_ty`, m; `None`: chosen so the ground carries the body weight through
    /// the model's contact law (other models' pelvis frames differ; see
    /// [`ReferenceMotion::support_offset`]).
    pub vertical_offset_m: Option<f64>,
    /// Put the lowest contact sphere on the ground at every sample (before the support offset),
    /// for motions that always keep a foot down, such as walking authored joint by joint, whose
    /// pelvis height would otherwise not match the model's legs.
    pub ground_every_sample: bool,
    /// Bodies whose origins are the end effectors of the reward (positions relative to the
    /// pelvis).
    pub end_effectors: Vec<String>,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        Self {
            control_interval_s: 0.01,
            period_s: None,
            start_s: None,
            clip_s: None,
            cyclic: None,
            mirror: false,
            treadmill_speed_m_per_s: None,
            vertical_offset_m: None,
            ground_every_sample: false,
            end_effectors: ["calcn_r", "toes_r", "calcn_l", "toes_l"]
                .map(String::from)
                .to_vec(),
        }
    }
}

/// The reference state at one control step.
#[derive(Debug, Clone, Copy)]
pub struct ReferenceFrame<'a> {
    /// Gait phase in [0, 1): position within the clip.
    pub phase: f64,
    /// Coordinates (state order), rad or m, as in the first repeat of the clip
    /// ([`ReferenceMotion::pose`] adds the strides of later repeats to `pelvis_tx`).
    pub q: &'a [f64],
    /// Speeds, rad/s or m/s (zero after the end of a non-cyclic reference).
    pub qd: &'a [f64],
    /// End-effector positions relative to the pelvis origin (ground axes), m.
    pub end_effectors: &'a [Vector2<f64>],
    /// Whole-body centre of mass in ground, m.
    pub center_of_mass: Vector2<f64>,
}

/// A reference motion sampled at the control rate for one model.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceMotion {
    name: String,
    dof: usize,
    dt_s: f64,
    samples: usize,
    cyclic: bool,
    q: Vec<f64>,
    qd: Vec<f64>,
    zero_speed: Vec<f64>,
    /// Per coordinate, advance per clip (the stride, on `pelvis_tx`).
    advance: Vec<f64>,
    end_effectors: Vec<Vector2<f64>>,
    effector_count: usize,
    center_of_mass: Vec<Vector2<f64>>,
    detected_period_s: Option<f64>,
    ignored_columns: Vec<String>,
}

/// Per-coordinate time series on a common time grid (state order of the model).
struct Series {
    times_s: Vec<f64>,
    values: Vec<Vec<f64>>,
}

impl ReferenceMotion {
    /// Prepares a built-in motion for `model`.
    pub fn from_builtin(
        model: &Model,
        motion: &BuiltinMotion,
        options: &ReferenceOptions,
    ) -> Result<Self, ReferenceError> {
        check_interval(options)?;
        let duration = options.period_s.unwrap_or(motion.duration_s());
        let dt = options.control_interval_s;
        let n = (duration / dt).round().max(3.0) as usize;
        // Sample densely enough for the drift-free cycle, plus one period end point.
        let times_s: Vec<f64> = (0..=n).map(|k| k as f64 * duration / n as f64).collect();
        let values = (0..model.dof())
            .map(|i| {
                let coordinate = model.free_coordinate(i);
                times_s
                    .iter()
                    .map(|&t| {
                        motion
                            .value(&coordinate.name, t)
                            .unwrap_or(coordinate.default_value)
                    })
                    .collect()
            })
            .collect();
        let series = Series { times_s, values };
        let cyclic = options.cyclic.unwrap_or(motion.cyclic);
        Self::build(
            model,
            motion.name.to_string(),
            series,
            Some(duration),
            cyclic,
            None,
            Vec::new(),
            options,
        )
    }

    /// Prepares a recorded motion (`.mot`/`.sto`/CSV read by [`Table::read`]) for `model`:
    /// every free coordinate must have a column; other columns are ignored and listed.
    pub fn from_table(
        model: &Model,
        table: &Table,
        options: &ReferenceOptions,
    ) -> Result<Self, ReferenceError> {
        check_interval(options)?;
        let path = table.origin.clone();
        let times_s = recorded_times(table)?;
        let columns = coordinate_columns(model, table);
        let values = recorded_values(model, table, &columns)?;
        let ignored_columns = ignored_columns(table, &columns);
        let mut series = Series { times_s, values };
        if let (Some(v), Some(tx)) = (
            options.treadmill_speed_m_per_s,
            model.coordinate("pelvis_tx").and_then(|c| c.state_index),
        ) {
            series.add_belt_progression(tx, v);
        }
        let detected = detect_period(model, &series);
        let cycle = Cycle::in_recording(&path, &series, options, detected)?;
        let dt = options.control_interval_s;
        let n = (cycle.duration_s / dt).round().max(3.0) as usize;
        let grid: Vec<f64> = (0..=n)
            .map(|k| cycle.start_s + k as f64 * cycle.duration_s / n as f64)
            .collect();
        let resampled = series.resample(grid);
        let name = std::path::Path::new(&path)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or(path.clone());
        Self::build(
            model,
            name,
            resampled,
            Some(cycle.duration_s),
            cycle.cyclic,
            detected,
            ignored_columns,
            options,
        )
    }

    /// Builds the samples from a series on a uniform grid of `n + 1` points spanning one cycle.
    #[allow(clippy::too_many_arguments)]
    fn build(
        model: &Model,
        name: String,
        mut series: Series,
        duration_s: Option<f64>,
        cyclic: bool,
        detected_period_s: Option<f64>,
        ignored_columns: Vec<String>,
        options: &ReferenceOptions,
    ) -> Result<Self, ReferenceError> {
        let dof = model.dof();
        if options.mirror {
            mirror(model, &mut series.values);
        }
        let n = series.times_s.len() - 1;
        let dt = duration_s.unwrap_or(series.times_s[n] - series.times_s[0]) / n as f64;
        let tx = model.coordinate("pelvis_tx").and_then(|c| c.state_index);
        let mut advance = if cyclic {
            series.close_cycle(tx)
        } else {
            vec![0.0; dof]
        };
        let samples = clip_samples(options, cyclic, n, dt)?;
        let mut q = vec![0.0; samples * dof];
        for k in 0..samples {
            // A cyclic clip repeats its n intervals; a one-off one has n + 1 samples, the last
            // its end pose (not the first pose again).
            let (cycles, i) = if cyclic { (k / n, k % n) } else { (0, k) };
            for c in 0..dof {
                q[k * dof + c] = series.values[c][i] + cycles as f64 * advance[c];
            }
        }
        if cyclic && samples != n {
            for c in 0..dof {
                let reached = (samples / n) as f64 * advance[c] + series.values[c][samples % n]
                    - series.values[c][0];
                advance[c] = if Some(c) == tx { reached } else { 0.0 };
            }
        }
        let ty = model.coordinate("pelvis_ty").and_then(|c| c.state_index);
        if let (true, Some(ty)) = (options.ground_every_sample, ty) {
            ground_each_sample(model, &mut q, ty);
        }
        let qd = central_differences(&q, dof, samples, dt, cyclic, &advance);
        let mut motion = Self {
            name,
            dof,
            dt_s: dt,
            samples,
            cyclic,
            zero_speed: vec![0.0; dof],
            q,
            qd,
            advance,
            end_effectors: Vec::new(),
            effector_count: options.end_effectors.len(),
            center_of_mass: Vec::new(),
            detected_period_s,
            ignored_columns,
        };
        let offset = match options.vertical_offset_m {
            Some(offset) => offset,
            None => motion.support_offset(model),
        };
        if let Some(ty) = ty {
            for k in 0..samples {
                motion.q[k * dof + ty] += offset;
            }
        }
        motion.compute_kinematics(model, &options.end_effectors)?;
        Ok(motion)
    }

    /// The `pelvis_ty` offset that lets the ground carry the body as the model's contact law
    /// says, m: for a cyclic motion the mean vertical contact force over the cycle equals body
    /// weight (as it must for any periodic gait); for a one-off motion the force at its first
    /// sample does (it starts supported). Without contact within ±0.3 m (a model without
    /// spheres, a motion in flight), the lowest sphere just touches the ground instead.
    pub fn support_offset(&self, model: &Model) -> f64 {
        let frames = if self.cyclic { self.samples } else { 1 };
        let rows = |v: &[f64]| -> Vec<Vec<f64>> {
            (0..frames)
                .map(|k| v[k * self.dof..(k + 1) * self.dof].to_vec())
                .collect()
        };
        let trajectory = KinematicTrajectory {
            times_s: (0..frames).map(|k| k as f64 * self.dt_s).collect(),
            q: rows(&self.q),
            qd: rows(&self.qd),
            qdd: vec![vec![0.0; self.dof]; frames],
            defaulted: Vec::new(),
        };
        ground_offset(model, &trajectory).unwrap_or_else(|_| -self.lowest_contact_point(model))
    }

    /// Lowest point of any contact sphere over the samples, m (0 when the model has none).
    fn lowest_contact_point(&self, model: &Model) -> f64 {
        let mut kinematics = Kinematics::new(model);
        (0..self.samples)
            .map(|k| {
                let q = &self.q[k * self.dof..(k + 1) * self.dof];
                kinematics.update(model, q, &self.zero_speed);
                lowest_sphere_point(model, &kinematics)
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn compute_kinematics(
        &mut self,
        model: &Model,
        end_effectors: &[String],
    ) -> Result<(), ReferenceError> {
        let bodies: Vec<usize> = end_effectors
            .iter()
            .map(|name| {
                model
                    .body_index(name)
                    .ok_or_else(|| ReferenceError::UnknownBody(name.clone()))
            })
            .collect::<Result<_, _>>()?;
        let root = model.root_body;
        let mut kinematics = Kinematics::new(model);
        for k in 0..self.samples {
            let range = k * self.dof..(k + 1) * self.dof;
            kinematics.update(model, &self.q[range.clone()], &self.qd[range]);
            let pelvis = kinematics
                .body_point(model, root, Vector3::zeros())
                .position
                .xy();
            for &b in &bodies {
                let p = kinematics
                    .body_point(model, b, Vector3::zeros())
                    .position
                    .xy();
                self.end_effectors.push(p - pelvis);
            }
            self.center_of_mass
                .push(kinematics.center_of_mass(model).position.xy());
        }
        Ok(())
    }

    /// Name (the built-in name or the file stem).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Samples in the clip.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Sample interval, s.
    pub fn sample_interval_s(&self) -> f64 {
        self.dt_s
    }

    /// Duration of the clip, s.
    pub fn clip_duration_s(&self) -> f64 {
        self.samples as f64 * self.dt_s
    }

    /// Whether the clip repeats.
    pub fn is_cyclic(&self) -> bool {
        self.cyclic
    }

    /// Period found by autocorrelation in the file, s.
    pub fn detected_period_s(&self) -> Option<f64> {
        self.detected_period_s
    }

    /// File columns that are not free coordinates of the model.
    pub fn ignored_columns(&self) -> &[String] {
        &self.ignored_columns
    }

    /// Forward advance of the pelvis per repeat of the clip, m (0 unless cyclic).
    pub fn stride_m(&self) -> f64 {
        self.advance.iter().sum()
    }

    /// Mean forward speed of the pelvis, m/s.
    pub fn speed_m_per_s(&self) -> f64 {
        self.stride_m() / self.clip_duration_s()
    }

    /// The reference `step` control steps after its first sample.
    pub fn frame(&self, step: usize) -> ReferenceFrame<'_> {
        let (k, repeats, past_end) = if self.cyclic {
            (step % self.samples, step / self.samples, false)
        } else {
            let last = self.samples - 1;
            (step.min(last), 0, step > last)
        };
        let e = self.effector_count;
        let mut com = self.center_of_mass[k];
        com.x += repeats as f64 * self.stride_m();
        ReferenceFrame {
            phase: k as f64 / self.samples as f64,
            q: &self.q[k * self.dof..(k + 1) * self.dof],
            qd: if past_end {
                &self.zero_speed
            } else {
                &self.qd[k * self.dof..(k + 1) * self.dof]
            },
            end_effectors: &self.end_effectors[k * e..(k + 1) * e],
            center_of_mass: com,
        }
    }

    /// Writes the coordinates of `step` into `q` (with the pelvis advanced by the completed
    /// repeats) and its speeds into `qd`.
    pub fn pose(&self, step: usize, q: &mut [f64], qd: &mut [f64]) {
        let frame = self.frame(step);
        q.copy_from_slice(frame.q);
        qd.copy_from_slice(frame.qd);
        if self.cyclic {
            let repeats = (step / self.samples) as f64;
            for (value, advance) in q.iter_mut().zip(&self.advance) {
                *value += repeats * advance;
            }
        }
    }

    /// The reference as a table over `repeats` clips (coordinate names, rad and m).
    pub fn to_table(&self, model: &Model, repeats: usize) -> Table {
        let mut labels = vec!["time".to_string()];
        labels.extend((0..self.dof).map(|i| model.free_coordinate(i).name.clone()));
        let mut table = Table::new(&self.name, labels);
        let steps = if self.cyclic {
            self.samples * repeats.max(1)
        } else {
            self.samples
        };
        let (mut q, mut qd) = (vec![0.0; self.dof], vec![0.0; self.dof]);
        for step in 0..steps {
            self.pose(step, &mut q, &mut qd);
            let mut row = vec![step as f64 * self.dt_s];
            row.extend_from_slice(&q);
            table.push_row(row);
        }
        table
    }
}

/// The number of samples of the clip: a whole number of samples of the (repeating) cycle of
/// `n` intervals of `dt` s for a cyclic motion (`clip_s` of `options`, default one cycle),
/// every sample of a one-off one.
fn clip_samples(
    options: &ReferenceOptions,
    cyclic: bool,
    n: usize,
    dt: f64,
) -> Result<usize, ReferenceError> {
    Ok(match options.clip_s {
        Some(clip) if cyclic => {
            if !(clip.is_finite() && clip > 0.0) {
                return Err(ReferenceError::InvalidOption {
                    option: "clip_s",
                    value: clip,
                    expected: "a positive duration in seconds",
                });
            }
            ((clip / dt).round() as usize).max(2)
        }
        _ if cyclic => n,
        _ => n + 1,
    })
}

/// Lowers `pelvis_ty` (state index `ty`) of every pose in `q` (poses of `model.dof()`
/// values) until its lowest contact sphere touches the ground.
fn ground_each_sample(model: &Model, q: &mut [f64], ty: usize) {
    let dof = model.dof();
    let mut kinematics = Kinematics::new(model);
    let zero = vec![0.0; dof];
    for pose in q.chunks_exact_mut(dof) {
        kinematics.update(model, pose, &zero);
        pose[ty] -= lowest_sphere_point(model, &kinematics);
    }
}

/// The line of `table`'s file that holds row `k` (k + 1 when the table does not say).
fn table_line(table: &Table, k: usize) -> usize {
    table.lines.get(k).copied().unwrap_or(k + 1)
}

/// The recording's times, s: at least 3 rows, strictly increasing (NaN fails too).
fn recorded_times(table: &Table) -> Result<Vec<f64>, ReferenceError> {
    let path = table.origin.clone();
    let rows = table.rows.len();
    if rows < 3 {
        return Err(ReferenceError::TooShort { path, rows });
    }
    let times_s: Vec<f64> = table.times().collect();
    for k in 1..rows {
        // Written so that NaN times fail too.
        if times_s[k].partial_cmp(&times_s[k - 1]) != Some(std::cmp::Ordering::Greater) {
            return Err(ReferenceError::TimeNotIncreasing {
                path,
                line: table_line(table, k),
                time_s: times_s[k],
                previous_s: times_s[k - 1],
            });
        }
    }
    Ok(times_s)
}

/// Every free coordinate's recorded values in SI units (m, rad), state order; each must have
/// a column of finite values.
fn recorded_values(
    model: &Model,
    table: &Table,
    columns: &[CoordinateColumn],
) -> Result<Vec<Vec<f64>>, ReferenceError> {
    let path = &table.origin;
    let mut values = Vec::with_capacity(model.dof());
    for i in 0..model.dof() {
        let coordinate = &model.free_coordinate(i).name;
        let Some(column) = columns.iter().find(|c| c.state_index == i) else {
            return Err(ReferenceError::MissingCoordinate {
                path: path.clone(),
                coordinate: coordinate.clone(),
            });
        };
        let mut series = Vec::with_capacity(table.rows.len());
        for (k, row) in table.rows.iter().enumerate() {
            let value = row[column.column];
            if !value.is_finite() {
                return Err(ReferenceError::NonFinite {
                    path: path.clone(),
                    line: table_line(table, k),
                    row: k + 1,
                    column: table.labels[column.column].clone(),
                    value,
                });
            }
            series.push(value * column.to_si);
        }
        values.push(series);
    }
    Ok(values)
}

/// The labels of the columns (time aside) that hold no free coordinate.
fn ignored_columns(table: &Table, columns: &[CoordinateColumn]) -> Vec<String> {
    let used: Vec<usize> = columns.iter().map(|c| c.column).collect();
    table
        .labels
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(c, _)| !used.contains(c))
        .map(|(_, label)| label.clone())
        .collect()
}

/// The stretch of a recording a reference motion takes: start and duration, s, and whether
/// it repeats.
struct Cycle {
    start_s: f64,
    duration_s: f64,
    cyclic: bool,
}

impl Cycle {
    /// The cycle `options` ask for (default: from the first sample, over the detected period,
    /// cyclic when one was detected); it must lie inside the recording `series` of `path`.
    fn in_recording(
        path: &str,
        series: &Series,
        options: &ReferenceOptions,
        detected_period_s: Option<f64>,
    ) -> Result<Self, ReferenceError> {
        let period = options.period_s.or(detected_period_s);
        let start = options.start_s.unwrap_or(series.times_s[0]);
        let first = series.times_s[0];
        let last = *series.times_s.last().unwrap_or(&first);
        let cyclic = options.cyclic.unwrap_or(period.is_some());
        let duration = if cyclic {
            period.unwrap_or(last - start)
        } else {
            options.period_s.unwrap_or(last - start)
        };
        let end = start + duration;
        if start < first - 1e-9 || end > last + 1e-9 || duration <= 0.0 {
            return Err(ReferenceError::CycleOutsideRecording {
                path: path.to_string(),
                start_s: start,
                end_s: end,
                first_s: first,
                last_s: last,
            });
        }
        Ok(Self {
            start_s: start,
            duration_s: duration,
            cyclic,
        })
    }
}

impl Series {
    /// Removes each coordinate's start-to-end drift so the pose closes over the cycle; the
    /// coordinate `tx` (`pelvis_tx`) keeps its progression. Returns each coordinate's advance
    /// per cycle: the stride (m) on `tx`, 0 elsewhere.
    fn close_cycle(&mut self, tx: Option<usize>) -> Vec<f64> {
        let n = self.times_s.len() - 1;
        let mut advance = vec![0.0; self.values.len()];
        for (i, v) in self.values.iter_mut().enumerate() {
            let drift = v[n] - v[0];
            if Some(i) == tx {
                advance[i] = drift;
                continue;
            }
            for (k, value) in v.iter_mut().enumerate() {
                *value -= drift * k as f64 / n as f64;
            }
        }
        advance
    }

    /// Adds the progression of a treadmill belt at `speed_m_per_s` to coordinate `tx`
    /// (`pelvis_tx`), turning treadmill coordinates into overground ones.
    fn add_belt_progression(&mut self, tx: usize, speed_m_per_s: f64) {
        let t0 = self.times_s[0];
        for (x, t) in self.values[tx].iter_mut().zip(&self.times_s) {
            *x += speed_m_per_s * (t - t0);
        }
    }

    /// The series interpolated linearly at the times `grid`, s.
    fn resample(&self, grid: Vec<f64>) -> Self {
        Self {
            values: self
                .values
                .iter()
                .map(|v| {
                    grid.iter()
                        .map(|&t| interpolate(&self.times_s, v, t))
                        .collect()
                })
                .collect(),
            times_s: grid,
        }
    }
}

fn check_interval(options: &ReferenceOptions) -> Result<(), ReferenceError> {
    let dt = options.control_interval_s;
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(ReferenceError::InvalidOption {
            option: "control_interval_s",
            value: dt,
            expected: "a positive interval in seconds",
        })
    }
}

/// Height of the lowest contact-sphere point at the kinematics' pose, m (0 without spheres).
fn lowest_sphere_point(model: &Model, kinematics: &Kinematics) -> f64 {
    model
        .contact_pairs
        .iter()
        .map(|pair| {
            let pose = kinematics.segment_motion(Some(pair.segment)).pose;
            (pose * Point2::from(pair.center_in_segment)).y - pair.radius_m
        })
        .reduce(f64::min)
        .unwrap_or(0.0)
}

/// Linear interpolation of (times, values) at `t` (clamped to the ends).
fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    let i = times.partition_point(|&x| x <= t);
    if i == 0 {
        return values[0];
    }
    if i >= times.len() {
        return values[values.len() - 1];
    }
    let (t0, t1) = (times[i - 1], times[i]);
    let w = (t - t0) / (t1 - t0);
    values[i - 1] * (1.0 - w) + values[i] * w
}

/// Swaps `<name>_r` and `<name>_l` coordinates.
fn mirror(model: &Model, values: &mut [Vec<f64>]) {
    for i in 0..model.dof() {
        let name = &model.free_coordinate(i).name;
        let Some(base) = name.strip_suffix("_r") else {
            continue;
        };
        if let Some(j) = model.state_index(&format!("{base}_l")) {
            values.swap(i, j);
        }
    }
}

/// Speeds by central differences (one-sided at the ends of a non-cyclic clip; across the wrap,
/// with the stride, for a cyclic one).
fn central_differences(
    q: &[f64],
    dof: usize,
    samples: usize,
    dt: f64,
    cyclic: bool,
    advance: &[f64],
) -> Vec<f64> {
    let mut qd = vec![0.0; q.len()];
    let at = |k: isize, c: usize| -> f64 {
        if cyclic {
            let n = samples as isize;
            let wraps = k.div_euclid(n);
            q[k.rem_euclid(n) as usize * dof + c] + wraps as f64 * advance[c]
        } else {
            q[(k.clamp(0, samples as isize - 1)) as usize * dof + c]
        }
    };
    for k in 0..samples as isize {
        for c in 0..dof {
            let (before, after, span) = if cyclic || (k > 0 && k < samples as isize - 1) {
                (k - 1, k + 1, 2.0)
            } else if k == 0 {
                (0, 1, 1.0)
            } else {
                (k - 1, k, 1.0)
            };
            qd[k as usize * dof + c] = (at(after, c) - at(before, c)) / (span * dt);
        }
    }
    qd
}

/// The gait-cycle period of a recording, s: the first peak (above 0.5) of the normalised
/// autocorrelation of the rotational coordinate with the largest variance, at a lag of at least
/// 0.3 s and at most half the recording. `None` when the motion does not repeat.
fn detect_period(model: &Model, series: &Series) -> Option<f64> {
    let times = &series.times_s;
    let duration = times[times.len() - 1] - times[0];
    let dt = duration / (times.len() - 1) as f64;
    let variance = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64
    };
    let (c, _) = (0..model.dof())
        .filter(|&i| model.free_coordinate(i).motion == Motion::Rotational)
        .map(|i| (i, variance(&series.values[i])))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    // Resample uniformly (the file may be irregular).
    let uniform: Vec<f64> = (0..times.len())
        .map(|k| interpolate(times, &series.values[c], times[0] + k as f64 * dt))
        .collect();
    let mean = uniform.iter().sum::<f64>() / uniform.len() as f64;
    let x: Vec<f64> = uniform.iter().map(|v| v - mean).collect();
    let correlation = |lag: usize| {
        let m = x.len() - lag;
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for k in 0..m {
            sxy += x[k] * x[k + lag];
            sxx += x[k] * x[k];
            syy += x[k + lag] * x[k + lag];
        }
        sxy / (sxx * syy).sqrt().max(f64::MIN_POSITIVE)
    };
    let min_lag = (0.3 / dt).ceil() as usize;
    let max_lag = x.len() / 2;
    let mut best: Option<(usize, f64)> = None;
    for lag in min_lag.max(1)..max_lag {
        let r = correlation(lag);
        let (before, after) = (correlation(lag - 1), correlation(lag + 1));
        if r > 0.5 && r >= before && r >= after {
            best = Some((lag, r));
            break;
        }
    }
    best.map(|(lag, _)| lag as f64 * dt)
}
