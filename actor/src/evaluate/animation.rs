//! The animated stick figure of an evaluation episode: frames of the policy's figure and the
//! reference's ([`sim_core::skeleton`]) posed from the episode's record ([`super::recording`]),
//! muscles coloured by activation, and the player that shows them in a page ([`PLAYER_JS`],
//! [`player_html`]): `gait report` embeds one, the learner's dashboard plays the latest
//! checkpoint's judged episode.
//!
//! Lengths are whole millimetres in the frames (the JSON stays about 1 kB per frame).

use gait_proto::v1::Trajectory;
use nalgebra::Vector2;
use serde::Serialize;
use sim_core::Model;
use sim_core::skeleton::{Pose, Side, Skeleton};
use sim_core::task::TaskEnv;

/// The policy's colours (left, midline, right): reds, as every figure of `gait view`.
pub const MOTION_COLOURS: [&str; 3] = ["#e57373", "#d32f2f", "#b71c1c"];
/// The reference's colours (left, midline, right): greens.
pub const REFERENCE_COLOURS: [&str; 3] = ["#81c784", "#2e7d32", "#1b5e20"];

/// The player's script: `mountStickPlayer(root)` returns `{ load(animation) }`.
pub const PLAYER_JS: &str = include_str!("player.js");

/// Frame interval of an animation, s (25 frames per second).
pub const FRAME_INTERVAL_S: f64 = 0.04;

/// One posed figure, mm: bones `[side, x1, y1, x2, y2]`, foot outlines `[side, x, y, …]`, head
/// `[x, y, r]`, muscles `[side, activation %, x, y, …]` and the root body's origin.
#[derive(Debug, Clone, Serialize)]
pub struct FigureFrame {
    b: Vec<[i32; 5]>,
    f: Vec<Vec<i32>>,
    h: Option<[i32; 3]>,
    m: Vec<Vec<i32>>,
    r: [i32; 2],
}

/// The frames of one episode, as the player reads them.
#[derive(Debug, Clone, Serialize)]
pub struct Animation {
    /// Time between frames, s.
    pub dt_s: f64,
    ground_y_mm: i32,
    /// Colours (left, midline, right) of each figure of a frame: the policy's, the reference's.
    palettes: [[&'static str; 3]; 2],
    /// Per frame: the policy's figure and the reference's where the record has it.
    frames: Vec<[Option<FigureFrame>; 2]>,
    /// The ball's centre per frame (the kick), mm.
    ball: Option<Vec<[i32; 2]>>,
    ball_radius_mm: i32,
}

fn mm(value: f64) -> i32 {
    (value * 1000.0).round() as i32
}

fn side_index(side: Side) -> i32 {
    match side {
        Side::Left => 0,
        Side::Centre => 1,
        Side::Right => 2,
    }
}

fn flat(side: Side, extra: Option<i32>, points: &[Vector2<f64>]) -> Vec<i32> {
    let mut values = vec![side_index(side)];
    values.extend(extra);
    for p in points {
        values.extend([mm(p.x), mm(p.y)]);
    }
    values
}

impl FigureFrame {
    fn of(pose: &Pose, activations: &[(usize, f64)]) -> Self {
        let activation_of = |muscle: usize| {
            activations
                .iter()
                .find(|(m, _)| *m == muscle)
                .map_or(0.0, |(_, a)| *a)
        };
        Self {
            b: pose
                .bones
                .iter()
                .map(|(side, a, b)| [side_index(*side), mm(a.x), mm(a.y), mm(b.x), mm(b.y)])
                .collect(),
            f: pose
                .feet
                .iter()
                .map(|(side, outline)| flat(*side, None, outline))
                .collect(),
            h: pose.head.map(|(c, r)| [mm(c.x), mm(c.y), mm(r)]),
            m: pose
                .muscles
                .iter()
                .map(|line| {
                    let percent = (100.0 * activation_of(line.muscle).clamp(0.0, 1.0)).round();
                    flat(line.side, Some(percent as i32), &line.points)
                })
                .collect(),
            r: [mm(pose.root.x), mm(pose.root.y)],
        }
    }
}

/// A record read by column name.
struct Columns<'a> {
    trajectory: &'a Trajectory,
    width: usize,
}

impl Columns<'_> {
    fn index(&self, name: &str) -> Option<usize> {
        self.trajectory.columns.iter().position(|c| c == name)
    }

    fn at(&self, row: usize, column: usize) -> f64 {
        self.trajectory.values[row * self.width + column]
    }
}

impl Animation {
    /// The frames of `trajectory`, an evaluation record of `env`'s scenario, over its first
    /// `max_duration_s` seconds (the kick's ball included); `None` for the pendulum.
    pub fn of_episode(env: &TaskEnv, trajectory: &Trajectory, max_duration_s: f64) -> Option<Self> {
        match env {
            TaskEnv::Imitation(e) => Self::of_record(e.model(), trajectory, max_duration_s, None),
            TaskEnv::Kick(e) => Self::of_record(
                e.model(),
                trajectory,
                max_duration_s,
                Some(e.config().ball_radius_m),
            ),
            TaskEnv::Pendulum(_) => None,
        }
    }

    /// The frames of `trajectory` (an evaluation record of `model`'s scenario) every
    /// [`FRAME_INTERVAL_S`] over its first `max_duration_s` seconds; `ball_radius_m` draws the
    /// kick's ball from its `ball_x_m`, `ball_y_m` columns. `None` when the record holds no
    /// coordinate of the model (the pendulum) or no row.
    pub fn of_record(
        model: &Model,
        trajectory: &Trajectory,
        max_duration_s: f64,
        ball_radius_m: Option<f64>,
    ) -> Option<Self> {
        let width = trajectory.columns.len();
        let columns = Columns { trajectory, width };
        let rows = trajectory.values.len().checked_div(width)?;
        let time = columns.index("time")?;
        let motion: Vec<usize> = (0..model.dof())
            .map(|i| columns.index(&model.free_coordinate(i).name))
            .collect::<Option<_>>()?;
        let reference: Option<Vec<usize>> = (0..model.dof())
            .map(|i| columns.index(&format!("{}_reference", model.free_coordinate(i).name)))
            .collect();
        let activation: Vec<(usize, usize)> = model
            .muscles()
            .iter()
            .enumerate()
            .filter_map(|(m, muscle)| {
                Some((m, columns.index(&format!("{}_activation", muscle.name))?))
            })
            .collect();
        let muscles: Vec<usize> = activation.iter().map(|(m, _)| *m).collect();
        let ball = ball_radius_m
            .and_then(|_| Some((columns.index("ball_x_m")?, columns.index("ball_y_m")?)));
        let skeleton = Skeleton::new(model);
        let start = columns.at(0, time);
        let mut frames = Vec::new();
        let mut ball_centres = Vec::new();
        let mut next_s = start;
        for row in 0..rows {
            let t = columns.at(row, time);
            if t - start > max_duration_s + 1e-9 {
                break;
            }
            if t + 1e-9 < next_s {
                continue;
            }
            next_s += FRAME_INTERVAL_S;
            let q: Vec<f64> = motion.iter().map(|&c| columns.at(row, c)).collect();
            let activations: Vec<(usize, f64)> = activation
                .iter()
                .map(|&(m, c)| (m, columns.at(row, c)))
                .collect();
            let policy = FigureFrame::of(&skeleton.pose(model, &q, &muscles), &activations);
            let reference = reference.as_ref().map(|columns_of| {
                let q: Vec<f64> = columns_of.iter().map(|&c| columns.at(row, c)).collect();
                FigureFrame::of(&skeleton.pose(model, &q, &[]), &[])
            });
            frames.push([Some(policy), reference]);
            if let Some((x, y)) = ball {
                ball_centres.push([mm(columns.at(row, x)), mm(columns.at(row, y))]);
            }
        }
        (!frames.is_empty()).then(|| Self {
            dt_s: FRAME_INTERVAL_S,
            ground_y_mm: mm(skeleton.ground_y),
            palettes: [MOTION_COLOURS, REFERENCE_COLOURS],
            frames,
            ball: ball.map(|_| ball_centres),
            ball_radius_mm: mm(ball_radius_m.unwrap_or(0.0)),
        })
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// The frames as the player's JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|_| "null".to_string())
    }
}

/// The player's markup with the element id `id`: the figure's SVG, play/pause, a frame slider,
/// a loop checkbox (checked when `looping`: otherwise it stops at the last frame), the playback
/// speed and the time; [`PLAYER_JS`]'s `mountStickPlayer` drives it.
pub fn player_html(id: &str, looping: bool) -> String {
    let checked = if looping { " checked" } else { "" };
    format!(
        "<div class=\"stick-player\" id=\"{id}\">\n\
         <svg xmlns=\"http://www.w3.org/2000/svg\" width=\"720\" height=\"540\" \
         role=\"img\" aria-label=\"stick figure: policy red, reference green dashed\"></svg>\n\
         <div><button type=\"button\">pause</button> \
         <input type=\"range\" min=\"0\" max=\"0\" value=\"0\" style=\"width: 420px\"> \
         <label><input type=\"checkbox\"{checked}> loop</label> \
         <select><option value=\"0.25\">0.25×</option><option value=\"0.5\">0.5×</option>\
         <option value=\"1\" selected>1×</option></select> \
         <span class=\"player-time\"></span></div>\n</div>\n"
    )
}
