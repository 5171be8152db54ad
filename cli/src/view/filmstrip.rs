//! The filmstrip: the frame times, evenly spaced over the drawn window, the figures posed at
//! each, and the row of panels that shows them.

use anyhow::bail;
use sim_core::Model;

use super::inputs::Inputs;
use super::layout::{FigureExtent, Layout};
use super::palette::{MOTION, REFERENCE};
use super::panel::{draw_figure, draw_ground};
use super::recording::Recording;
use super::svg::{Px, Svg};
use sim_core::skeleton::{Pose, Skeleton};

/// One figure of the filmstrip: its pose and the activation of each drawn muscle.
pub struct Figure {
    /// The posed stick figure, m.
    pub pose: Pose,
    /// Index in [`Model::muscles`] and activation of each muscle drawn.
    pub activations: Vec<(usize, f64)>,
}

impl Figure {
    /// `recording`'s figure at `t` (s), or `None` outside its times.
    fn at(model: &Model, skeleton: &Skeleton, recording: &Recording, t: f64) -> Option<Self> {
        let q = recording.q_at(t)?;
        let activations = recording.activations_at(t);
        let muscles: Vec<usize> = activations.iter().map(|(m, _)| *m).collect();
        Some(Self {
            pose: skeleton.pose(model, &q, &muscles),
            activations,
        })
    }
}

/// The frames of a filmstrip.
pub struct Filmstrip {
    /// First time drawn, s.
    pub start_s: f64,
    /// Last time drawn, s.
    pub end_s: f64,
    /// Time of each frame, s.
    pub times: Vec<f64>,
    /// Per frame: the motion's figure and the reference's, where the reference covers that
    /// time.
    frames: Vec<(Figure, Option<Figure>)>,
}

impl Filmstrip {
    /// `count` frames of the inputs from `start` to `end` (s; default and bounds: the motion's
    /// first and last time).
    pub fn sample(
        inputs: &Inputs,
        start: Option<f64>,
        end: Option<f64>,
        count: usize,
    ) -> anyhow::Result<Self> {
        let Inputs {
            model,
            skeleton,
            motion,
            reference,
        } = inputs;
        let (t_first, t_last) = motion.time_range();
        let start = start.unwrap_or(t_first).max(t_first);
        let end = end.unwrap_or(t_last).min(t_last);
        if end < start {
            bail!(
                "--start/--end: nothing to draw between {start} s and {end} s ({} spans {t_first} to {t_last} s)",
                motion.path.display()
            );
        }
        let times: Vec<f64> = (0..count)
            .map(|i| {
                if count == 1 {
                    start
                } else {
                    start + (end - start) * i as f64 / (count - 1) as f64
                }
            })
            .collect();
        let frames = times
            .iter()
            .map(|&t| {
                let main = Figure::at(model, skeleton, motion, t).expect("t within the motion");
                let other = reference
                    .as_ref()
                    .and_then(|r| Figure::at(model, skeleton, r, t));
                (main, other)
            })
            .collect();
        Ok(Self {
            start_s: start,
            end_s: end,
            times,
            frames,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether any figure shows muscles.
    pub fn muscles_drawn(&self) -> bool {
        self.frames.iter().any(|(m, r)| {
            !m.activations.is_empty() || r.as_ref().is_some_and(|r| !r.activations.is_empty())
        })
    }

    /// The extent of every figure over the ground at `ground_y` (m).
    pub fn extent(&self, ground_y: f64) -> FigureExtent {
        FigureExtent::of(
            self.frames
                .iter()
                .flat_map(|(m, r)| std::iter::once(m).chain(r))
                .map(|figure| &figure.pose),
            ground_y,
        )
    }

    /// Draws the panels: each one's background, ground marks, the reference figure behind the
    /// motion's, and the frame's number and time.
    pub fn draw(&self, svg: &mut Svg, layout: &Layout) {
        svg.open("g", &[("class", &"filmstrip")]);
        for (i, ((main, other), t)) in self.frames.iter().zip(&self.times).enumerate() {
            let left = layout.panel_left(i);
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
                    ("y", &Px(layout.strip_top)),
                    ("width", &Px(layout.panel_width)),
                    ("height", &Px(layout.panel_height)),
                    ("fill", &if i % 2 == 0 { "#f5f5f5" } else { "#fafafa" }),
                ],
            );
            let transform = |figure: &Figure| layout.panel_transform(left, figure.pose.root.x);
            draw_ground(svg, left, layout.panel_width, &transform(main));
            if let Some(other) = other {
                draw_figure(svg, other, &REFERENCE, &transform(other));
            }
            draw_figure(svg, main, &MOTION, &transform(main));
            svg.text(
                left + layout.panel_width / 2.0,
                layout.strip_top + layout.panel_height - 6.0,
                &[("text-anchor", &"middle"), ("font-size", &"11")],
                &format!("{}: {:.2} s", i + 1, t),
            );
            svg.close();
        }
        svg.close();
    }
}
