//! `gait view`: a motion at a glance. A filmstrip of stick figures (the motion in red, a
//! reference in green, right side dark and left side light, muscles coloured from blue at
//! activation 0 to red at 1) above the joint-angle curves, as SVG or PNG.
//!
//! Each figure is drawn in its own panel, centred on its pelvis, so the filmstrip reads left to
//! right whatever the progression; the ground marks under each figure (every 0.1 m, labelled
//! every 0.5 m) move with the pelvis's forward position, so a treadmill recording
//! (`--treadmill-speed`) or an overground walk shows its progress.

mod figure;
mod plot;
mod raster;
mod svg;

use std::path::Path;

use anyhow::{Context, bail};
use sim_core::analysis::{KinematicTrajectory, TrajectoryOptions};
use sim_core::model::Motion;
use sim_core::{Model, Table};

use crate::ViewArgs;
use figure::{Pose, Side, Skeleton};
use plot::{Curve, Plot};
use svg::{Px, Svg, points};

/// Pixels per metre of the filmstrip.
const SCALE_PX_PER_M: f64 = 150.0;
/// Outer margin, px.
const MARGIN: f64 = 24.0;
/// Gap between filmstrip panels, px.
const PANEL_GAP: f64 = 4.0;
/// Padding inside a panel around the figures, px.
const PANEL_PAD: f64 = 10.0;
/// Narrowest plot frame, px.
const MIN_PLOT_WIDTH: f64 = 260.0;
/// Height of a plot frame, px.
const PLOT_HEIGHT: f64 = 190.0;
/// Room left of a plot frame for its value labels, px.
const PLOT_LEFT: f64 = 50.0;
/// Most figures in a filmstrip.
const MAX_FRAMES: usize = 200;

/// Colours of one motion's figure and curves.
struct Palette {
    /// `class` of its figures and curves.
    class: &'static str,
    right: &'static str,
    centre: &'static str,
    left: &'static str,
    /// Reference curves are dashed.
    dashed: bool,
}

impl Palette {
    fn colour(&self, side: Side) -> &'static str {
        match side {
            Side::Right => self.right,
            Side::Centre => self.centre,
            Side::Left => self.left,
        }
    }
}

/// The simulated (or viewed) motion: reds.
const MOTION: Palette = Palette {
    class: "motion",
    right: "#b71c1c",
    centre: "#d32f2f",
    left: "#e57373",
    dashed: false,
};

/// The reference motion: greens.
const REFERENCE: Palette = Palette {
    class: "reference",
    right: "#1b5e20",
    centre: "#2e7d32",
    left: "#81c784",
    dashed: true,
};

/// Muscle colour at activation `a`: blue (`#0000ff`) at 0 to red (`#ff0000`) at 1, linear in
/// RGB and clamped to [0, 1].
pub fn activation_colour(a: f64) -> String {
    let a = if a.is_finite() {
        a.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let red = (255.0 * a).round() as u8;
    format!("#{red:02x}00{:02x}", 255 - red)
}

/// What `--out` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Svg,
    Png,
}

fn output_format(path: &Path) -> anyhow::Result<Format> {
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match extension.as_deref() {
        Some("svg") => Ok(Format::Svg),
        Some("png") => Ok(Format::Png),
        Some(other) => bail!(
            "--out {}: unknown extension '.{other}' (expected .svg or .png)",
            path.display()
        ),
        None => bail!(
            "--out {}: no extension (expected .svg or .png)",
            path.display()
        ),
    }
}

/// A motion read from a file: its coordinates per row and the activation of each muscle that has
/// a column.
struct Recording {
    /// File name, for titles.
    name: String,
    trajectory: KinematicTrajectory,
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

fn read_recording(
    model: &Model,
    path: &Path,
    role: &str,
    treadmill_speed: Option<f64>,
) -> anyhow::Result<Recording> {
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
    Ok(Recording {
        name: path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        trajectory,
        activations,
    })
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
    /// Coordinates at `t` (linear between rows), or `None` outside the recording.
    fn q_at(&self, t: f64) -> Option<Vec<f64>> {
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
    fn activations_at(&self, t: f64) -> Vec<(usize, f64)> {
        let Some(at) = bracket(&self.trajectory.times_s, t) else {
            return Vec::new();
        };
        self.activations
            .iter()
            .map(|(m, values)| (*m, lerp(values, at)))
            .collect()
    }

    fn time_range(&self) -> (f64, f64) {
        let times = &self.trajectory.times_s;
        (times[0], times[times.len() - 1])
    }

    /// Lowest foot point over every row, m.
    fn lowest_y(&self, model: &Model, skeleton: &Skeleton) -> f64 {
        self.trajectory
            .q
            .iter()
            .map(|q| skeleton.pose(model, q, &[]).lowest_y())
            .fold(f64::INFINITY, f64::min)
    }
}

/// One figure of the filmstrip: its pose and the activation of each drawn muscle.
struct Figure {
    pose: Pose,
    activations: Vec<(usize, f64)>,
}

fn figure_at(model: &Model, skeleton: &Skeleton, recording: &Recording, t: f64) -> Option<Figure> {
    let q = recording.q_at(t)?;
    let activations = recording.activations_at(t);
    let muscles: Vec<usize> = activations.iter().map(|(m, _)| *m).collect();
    Some(Figure {
        pose: skeleton.pose(model, &q, &muscles),
        activations,
    })
}

/// Maps ground (m) to the pixels of one panel: the figure's pelvis at `root_px`.
#[derive(Clone, Copy)]
struct PanelTransform {
    root_x_m: f64,
    root_px: f64,
    ground_y_m: f64,
    ground_px: f64,
}

impl PanelTransform {
    fn at(&self, p: nalgebra::Vector2<f64>) -> (f64, f64) {
        (
            self.root_px + (p.x - self.root_x_m) * SCALE_PX_PER_M,
            self.ground_px - (p.y - self.ground_y_m) * SCALE_PX_PER_M,
        )
    }
}

fn draw_figure(svg: &mut Svg, figure: &Figure, palette: &Palette, to_px: &PanelTransform) {
    let pose = &figure.pose;
    svg.open("g", &[("class", &format!("figure {}", palette.class))]);
    for side in Side::BACK_TO_FRONT {
        let colour = palette.colour(side);
        for (_, outline) in pose.feet.iter().filter(|(s, _)| *s == side) {
            let pts: Vec<(f64, f64)> = outline.iter().map(|p| to_px.at(*p)).collect();
            svg.empty(
                "polygon",
                &[
                    ("class", &"foot"),
                    ("points", &points(&pts)),
                    ("fill", &colour),
                    ("fill-opacity", &"0.3"),
                    ("stroke", &colour),
                    ("stroke-width", &"1.5"),
                    ("stroke-linejoin", &"round"),
                ],
            );
        }
        let width = if side == Side::Left { "3" } else { "3.5" };
        for (_, a, b) in pose.bones.iter().filter(|(s, _, _)| *s == side) {
            svg.line(
                to_px.at(*a),
                to_px.at(*b),
                &[
                    ("class", &"bone"),
                    ("stroke", &colour),
                    ("stroke-width", &width),
                    ("stroke-linecap", &"round"),
                ],
            );
        }
        if side == Side::Centre
            && let Some((centre, radius)) = pose.head
        {
            let (x, y) = to_px.at(centre);
            svg.empty(
                "circle",
                &[
                    ("class", &"head"),
                    ("cx", &Px(x)),
                    ("cy", &Px(y)),
                    ("r", &Px(radius * SCALE_PX_PER_M)),
                    ("fill", &"#ffffff"),
                    ("fill-opacity", &"0.6"),
                    ("stroke", &colour),
                    ("stroke-width", &"2.5"),
                ],
            );
        }
        for muscle in pose.muscles.iter().filter(|m| m.side == side) {
            let Some(&(_, a)) = figure.activations.iter().find(|(m, _)| *m == muscle.muscle) else {
                continue;
            };
            let pts = points(
                &muscle
                    .points
                    .iter()
                    .map(|p| to_px.at(*p))
                    .collect::<Vec<_>>(),
            );
            let name = muscle.name.as_str();
            // A white casing sets the muscle apart from the bones it runs along.
            svg.empty(
                "polyline",
                &[
                    ("class", &"halo"),
                    ("points", &pts),
                    ("fill", &"none"),
                    ("stroke", &"#ffffff"),
                    ("stroke-width", &"4"),
                    ("stroke-opacity", &"0.7"),
                    ("stroke-linecap", &"round"),
                    ("stroke-linejoin", &"round"),
                ],
            );
            svg.empty(
                "polyline",
                &[
                    ("class", &"muscle"),
                    ("data-muscle", &name),
                    ("data-activation", &format!("{a:.4}")),
                    ("points", &pts),
                    ("fill", &"none"),
                    ("stroke", &activation_colour(a)),
                    ("stroke-width", &"2"),
                    (
                        "stroke-opacity",
                        &if side == Side::Left { "0.55" } else { "0.95" },
                    ),
                    ("stroke-linecap", &"round"),
                    ("stroke-linejoin", &"round"),
                ],
            );
        }
    }
    let (x, y) = to_px.at(pose.center_of_mass);
    svg.empty(
        "circle",
        &[
            ("class", &"com"),
            ("cx", &Px(x)),
            ("cy", &Px(y)),
            ("r", &"3"),
            ("fill", &palette.centre),
            ("stroke", &"#ffffff"),
            ("stroke-width", &"1"),
        ],
    );
    svg.close();
}

/// Ground line and its marks under one panel: minor every 0.1 m, labelled every 0.5 m, in the
/// motion's forward coordinate.
fn draw_ground(svg: &mut Svg, left: f64, width: f64, to_px: &PanelTransform) {
    let y = to_px.ground_px;
    svg.line(
        (left, y),
        (left + width, y),
        &[
            ("class", &"ground"),
            ("stroke", &"#424242"),
            ("stroke-width", &"1.5"),
        ],
    );
    let x_at = |px: f64| to_px.root_x_m + (px - to_px.root_px) / SCALE_PX_PER_M;
    let first = (x_at(left) * 10.0).ceil() as i64;
    let last = (x_at(left + width) * 10.0).floor() as i64;
    for k in first..=last {
        let (px, _) = to_px.at(nalgebra::Vector2::new(k as f64 / 10.0, to_px.ground_y_m));
        let major = k % 5 == 0;
        svg.line(
            (px, y),
            (px, y + if major { 7.0 } else { 4.0 }),
            &[("stroke", &"#757575"), ("stroke-width", &"1")],
        );
        // Labels clear of the panel's edges, where a neighbour's would touch them.
        if major && px > left + 14.0 && px < left + width - 14.0 {
            svg.text(
                px,
                y + 16.0,
                &[
                    ("text-anchor", &"middle"),
                    ("font-size", &"8"),
                    ("fill", &"#757575"),
                ],
                &format!("{:.1} m", k as f64 / 10.0),
            );
        }
    }
}

/// Base name and side of a coordinate: `knee_angle_r` → (`knee_angle`, right).
fn coordinate_group(name: &str) -> (String, Side) {
    if let Some(base) = name.strip_suffix("_r") {
        (base.to_string(), Side::Right)
    } else if let Some(base) = name.strip_suffix("_l") {
        (base.to_string(), Side::Left)
    } else {
        (name.to_string(), Side::Centre)
    }
}

fn draw_legend(svg: &mut Svg, x: f64, y: f64, reference: bool, muscles: bool) {
    let mut x = x;
    let swatch = |svg: &mut Svg, x: &mut f64, colour: &str, dashed: bool, label: &str| {
        let mut attrs: Vec<(&str, &dyn std::fmt::Display)> =
            vec![("stroke", &colour), ("stroke-width", &"3")];
        if dashed {
            attrs.push(("stroke-dasharray", &"6 3"));
        }
        svg.line((*x, y - 4.0), (*x + 22.0, y - 4.0), &attrs);
        svg.text(*x + 27.0, y, &[("font-size", &"12")], label);
        *x += 36.0 + 6.6 * label.chars().count() as f64;
    };
    swatch(svg, &mut x, MOTION.right, false, "motion, right");
    swatch(svg, &mut x, MOTION.left, false, "left");
    if reference {
        swatch(svg, &mut x, REFERENCE.right, true, "reference, right");
        swatch(svg, &mut x, REFERENCE.left, true, "left");
    }
    if muscles {
        svg.text(x, y, &[("font-size", &"12")], "muscle activation 0");
        x += 122.0;
        svg.empty(
            "rect",
            &[
                ("x", &Px(x)),
                ("y", &Px(y - 9.0)),
                ("width", &"80"),
                ("height", &"10"),
                ("fill", &"url(#activation)"),
            ],
        );
        svg.text(x + 85.0, y, &[("font-size", &"12")], "1");
        x += 110.0;
    }
    svg.text(
        x,
        y,
        &[("font-size", &"11"), ("fill", &"#616161")],
        "each figure centred on its pelvis; dot: centre of mass; ground marks every 0.1 m",
    );
}

/// Runs `gait view`.
pub fn run(args: &ViewArgs) -> anyhow::Result<()> {
    let format = output_format(&args.out)?;
    if args.frames == 0 || args.frames > MAX_FRAMES {
        bail!(
            "--frames must be between 1 and {MAX_FRAMES}, got {}",
            args.frames
        );
    }
    if let Some(v) = args.treadmill_speed
        && !v.is_finite()
    {
        bail!("--treadmill-speed must be a number of m/s, got {v}");
    }
    let model = Model::load(&args.model)?;
    let skeleton = Skeleton::new(&model);
    let mut motion = read_recording(&model, &args.motion, "motion", args.treadmill_speed)?;
    let mut reference = args
        .reference
        .as_ref()
        .map(|path| read_recording(&model, path, "--reference", args.treadmill_speed))
        .transpose()?;
    let ty = model.state_index("pelvis_ty");
    for (recording, path) in std::iter::once((&mut motion, &args.motion))
        .chain(reference.as_mut().zip(args.reference.as_ref()))
    {
        let height = recording.lowest_y(&model, &skeleton) - skeleton.ground_y;
        if args.on_ground {
            let Some(ty) = ty else {
                bail!("--on-ground: the model has no pelvis_ty coordinate to shift");
            };
            recording.trajectory.shift(ty, -height);
            eprintln!(
                "{}: pelvis_ty shifted by {:+.3} m to put the lowest foot point on the ground",
                path.display(),
                -height
            );
        } else if height.abs() > 0.02 {
            eprintln!(
                "{}: the lowest foot point is {:+.3} m from the ground (--on-ground puts it there)",
                path.display(),
                height
            );
        }
    }

    // The frames.
    let (t_first, t_last) = motion.time_range();
    let start = args.start.unwrap_or(t_first).max(t_first);
    let end = args.end.unwrap_or(t_last).min(t_last);
    if end < start {
        bail!(
            "--start/--end: nothing to draw between {start} s and {end} s ({} spans {t_first} to {t_last} s)",
            args.motion.display()
        );
    }
    let k = args.frames;
    let times: Vec<f64> = (0..k)
        .map(|i| {
            if k == 1 {
                start
            } else {
                start + (end - start) * i as f64 / (k - 1) as f64
            }
        })
        .collect();
    let frames: Vec<(Figure, Option<Figure>)> = times
        .iter()
        .map(|&t| {
            let main = figure_at(&model, &skeleton, &motion, t).expect("t within the motion");
            let other = reference
                .as_ref()
                .and_then(|r| figure_at(&model, &skeleton, r, t));
            (main, other)
        })
        .collect();
    let muscles_drawn = frames.iter().any(|(m, r)| {
        !m.activations.is_empty() || r.as_ref().is_some_and(|r| !r.activations.is_empty())
    });

    // Extent of the figures relative to their pelvis.
    let (mut min_dx, mut max_dx) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut min_y, mut max_y) = (skeleton.ground_y, skeleton.ground_y);
    for figure in frames.iter().flat_map(|(m, r)| std::iter::once(m).chain(r)) {
        for p in figure.pose.extent_points() {
            min_dx = min_dx.min(p.x - figure.pose.root.x);
            max_dx = max_dx.max(p.x - figure.pose.root.x);
            min_y = min_y.min(p.y);
            max_y = max_y.max(p.y);
        }
    }
    let panel_width = ((max_dx - min_dx) * SCALE_PX_PER_M + 2.0 * PANEL_PAD).max(110.0);
    let figure_height = (max_y - min_y) * SCALE_PX_PER_M + 2.0 * PANEL_PAD;
    let panel_height = figure_height + 34.0;
    let strip_width = k as f64 * panel_width + (k - 1) as f64 * PANEL_GAP;

    // Plot groups: rotational coordinates by base name, in model order.
    let mut groups: Vec<(String, Vec<(usize, Side)>)> = Vec::new();
    for i in 0..model.dof() {
        let coordinate = model.free_coordinate(i);
        if coordinate.motion != Motion::Rotational {
            continue;
        }
        let (base, side) = coordinate_group(&coordinate.name);
        match groups.iter_mut().find(|(b, _)| *b == base) {
            Some((_, members)) => members.push((i, side)),
            None => groups.push((base, vec![(i, side)])),
        }
    }
    let columns = groups.len().clamp(1, 4);
    let plots_min_width =
        columns as f64 * (MIN_PLOT_WIDTH + PLOT_LEFT) + (columns - 1) as f64 * 16.0;
    let inner_width = strip_width.max(plots_min_width).max(900.0);
    let plot_width =
        (inner_width - columns as f64 * PLOT_LEFT - (columns - 1) as f64 * 16.0) / columns as f64;
    let plot_rows = groups.len().div_ceil(columns);
    let header = 86.0;
    let strip_top = MARGIN + header;
    let plots_top = strip_top + panel_height + 40.0;
    let plot_row_height = PLOT_HEIGHT + 70.0;
    let width = inner_width + 2.0 * MARGIN;
    let height = plots_top + plot_rows as f64 * plot_row_height + MARGIN - 20.0;

    let mut svg = Svg::new(width, height);
    svg.open("defs", &[]);
    svg.open(
        "linearGradient",
        &[
            ("id", &"activation"),
            ("x1", &"0"),
            ("x2", &"1"),
            ("y1", &"0"),
            ("y2", &"0"),
        ],
    );
    for (offset, a) in [("0", 0.0), ("0.5", 0.5), ("1", 1.0)] {
        svg.empty(
            "stop",
            &[("offset", &offset), ("stop-color", &activation_colour(a))],
        );
    }
    svg.close();
    svg.close();

    // Header.
    let duration = end - start;
    let rows = motion.trajectory.len();
    let rate = (rows - 1) as f64 / (t_last - t_first).max(1e-12);
    let whole = t_last - t_first;
    let span = if (duration - whole).abs() < 1e-9 {
        format!("{duration:.2} s")
    } else {
        format!("{duration:.2} s ({start:.2}–{end:.2} s of {whole:.2} s)")
    };
    let title = format!(
        "{} — {span}, {rows} rows at {rate:.0} Hz, {k} frames",
        motion.name
    );
    svg.text(
        MARGIN,
        MARGIN + 16.0,
        &[
            ("class", &"title"),
            ("font-size", &"18"),
            ("font-weight", &"bold"),
        ],
        &title,
    );
    let step = if k > 1 {
        format!(
            "every {:.3} s from {:.3} s",
            (end - start) / (k - 1) as f64,
            start
        )
    } else {
        format!("at {start:.3} s")
    };
    let mut subtitle = format!("{k} frames {step}; model {}", model.name());
    if let Some(r) = &reference {
        let (a, b) = r.time_range();
        subtitle.push_str(&format!("; reference {} ({:.2} s)", r.name, b - a));
    }
    if let Some(v) = args.treadmill_speed {
        subtitle.push_str(&format!("; treadmill {v} m/s added to pelvis_tx"));
    }
    svg.text(MARGIN, MARGIN + 38.0, &[("font-size", &"13")], &subtitle);
    draw_legend(
        &mut svg,
        MARGIN,
        MARGIN + 64.0,
        reference.is_some(),
        muscles_drawn,
    );

    // Filmstrip.
    let strip_left = MARGIN + (inner_width - strip_width) / 2.0;
    svg.open("g", &[("class", &"filmstrip")]);
    for (i, ((main, other), t)) in frames.iter().zip(&times).enumerate() {
        let left = strip_left + i as f64 * (panel_width + PANEL_GAP);
        let time = format!("{t:.4}");
        let index = i.to_string();
        svg.open(
            "g",
            &[
                ("class", &"frame"),
                ("data-index", &index),
                ("data-time", &time),
            ],
        );
        svg.empty(
            "rect",
            &[
                ("x", &Px(left)),
                ("y", &Px(strip_top)),
                ("width", &Px(panel_width)),
                ("height", &Px(panel_height)),
                ("fill", &if i % 2 == 0 { "#f5f5f5" } else { "#fafafa" }),
            ],
        );
        let ground_px = strip_top + PANEL_PAD + (max_y - skeleton.ground_y) * SCALE_PX_PER_M;
        let transform = |pose: &Pose| PanelTransform {
            root_x_m: pose.root.x,
            root_px: left + PANEL_PAD - min_dx * SCALE_PX_PER_M,
            ground_y_m: skeleton.ground_y,
            ground_px,
        };
        draw_ground(&mut svg, left, panel_width, &transform(&main.pose));
        if let Some(other) = other {
            draw_figure(&mut svg, other, &REFERENCE, &transform(&other.pose));
        }
        draw_figure(&mut svg, main, &MOTION, &transform(&main.pose));
        svg.text(
            left + panel_width / 2.0,
            strip_top + panel_height - 6.0,
            &[("text-anchor", &"middle"), ("font-size", &"11")],
            &format!("{}: {:.2} s", i + 1, t),
        );
        svg.close();
    }
    svg.close();

    // Joint-angle curves.
    for (g, (base, members)) in groups.iter().enumerate() {
        let (row, column) = (g / columns, g % columns);
        let x0 = MARGIN + PLOT_LEFT + column as f64 * (plot_width + PLOT_LEFT + 16.0);
        let y0 = plots_top + row as f64 * plot_row_height;
        let mut curves = Vec::new();
        for (recording, palette) in reference
            .iter()
            .map(|r| (r, &REFERENCE))
            .chain([(&motion, &MOTION)])
        {
            for &(i, side) in members {
                curves.push(Curve {
                    times: &recording.trajectory.times_s,
                    values: recording
                        .trajectory
                        .q
                        .iter()
                        .map(|q| q[i].to_degrees())
                        .collect(),
                    colour: palette.colour(side),
                    dashed: palette.dashed,
                    class: if palette.dashed {
                        "curve reference"
                    } else {
                        "curve motion"
                    },
                    coordinate: model.free_coordinate(i).name.clone(),
                });
            }
        }
        let sides = match members.len() {
            1 => String::new(),
            _ => " (right dark, left light)".into(),
        };
        Plot {
            origin: (x0, y0),
            size: (plot_width, PLOT_HEIGHT),
            title: format!("{}{sides}", base.replace('_', " ")),
            unit: "degrees",
            time_range: (start, end.max(start + 1e-6)),
            marks: &times,
            curves,
            group: base.clone(),
        }
        .draw(&mut svg);
    }
    let text = svg.finish();

    match format {
        Format::Svg => std::fs::write(&args.out, text)
            .with_context(|| format!("cannot write {}", args.out.display()))?,
        Format::Png => raster::write_png(&text, 1.0, &args.out)?,
    }
    eprintln!(
        "wrote {} ({k} frames of {}{})",
        args.out.display(),
        motion.name,
        reference
            .as_ref()
            .map(|r| format!(", reference {}", r.name))
            .unwrap_or_default()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activation_colours_run_from_blue_to_red() {
        assert_eq!(activation_colour(0.0), "#0000ff");
        assert_eq!(activation_colour(1.0), "#ff0000");
        assert_eq!(activation_colour(0.5), "#80007f");
        assert_eq!(activation_colour(2.0), "#ff0000");
        assert_eq!(activation_colour(f64::NAN), "#0000ff");
    }

    #[test]
    fn output_format_by_extension() {
        assert_eq!(output_format(Path::new("a.svg")).unwrap(), Format::Svg);
        assert_eq!(output_format(Path::new("a.PNG")).unwrap(), Format::Png);
        let error = output_format(Path::new("a.pdf")).unwrap_err().to_string();
        assert!(error.contains("'.pdf'"), "{error}");
        assert!(output_format(Path::new("a")).is_err());
    }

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
