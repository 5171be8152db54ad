//! What one filmstrip panel shows, in its pixels: the ground line with its distance marks and
//! a stick figure (feet, bones, head, muscles, centre of mass).

use nalgebra::Vector2;

use super::filmstrip::Figure;
use super::layout::{PanelTransform, SCALE_PX_PER_M};
use super::palette::{Palette, activation_colour};
use super::svg::{Px, Svg, points};
use sim_core::skeleton::{MuscleLine, Pose, Side};

/// Draws `figure` in `palette`'s colours, back to front for a viewer on the right.
pub fn draw_figure(svg: &mut Svg, figure: &Figure, palette: &Palette, to_px: &PanelTransform) {
    let pose = &figure.pose;
    svg.open("g", &[("class", &format!("figure {}", palette.class))]);
    for side in Side::BACK_TO_FRONT {
        let colour = palette.colour(side);
        draw_feet(svg, pose, side, colour, to_px);
        draw_bones(svg, pose, side, colour, to_px);
        if side == Side::Centre
            && let Some(head) = pose.head
        {
            draw_head(svg, head, colour, to_px);
        }
        for muscle in pose.muscles.iter().filter(|m| m.side == side) {
            if let Some(&(_, a)) = figure.activations.iter().find(|(m, _)| *m == muscle.muscle) {
                draw_muscle(svg, muscle, a, to_px);
            }
        }
    }
    draw_centre_of_mass(svg, pose.center_of_mass, palette, to_px);
    svg.close();
}

/// The feet on `side`: filled outlines.
fn draw_feet(svg: &mut Svg, pose: &Pose, side: Side, colour: &str, to_px: &PanelTransform) {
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
}

/// The bones on `side`; the far (left) side's thinner.
fn draw_bones(svg: &mut Svg, pose: &Pose, side: Side, colour: &str, to_px: &PanelTransform) {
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
}

/// The head: a circle of `(centre, radius)` (m).
fn draw_head(
    svg: &mut Svg,
    (centre, radius): (Vector2<f64>, f64),
    colour: &str,
    to_px: &PanelTransform,
) {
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

/// One muscle line at activation `a`, on a white casing that sets it apart from the bones it
/// runs along; the far (left) side's fainter.
fn draw_muscle(svg: &mut Svg, muscle: &MuscleLine, a: f64, to_px: &PanelTransform) {
    let pts = points(
        &muscle
            .points
            .iter()
            .map(|p| to_px.at(*p))
            .collect::<Vec<_>>(),
    );
    let name = muscle.name.as_str();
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
                &if muscle.side == Side::Left {
                    "0.55"
                } else {
                    "0.95"
                },
            ),
            ("stroke-linecap", &"round"),
            ("stroke-linejoin", &"round"),
        ],
    );
}

/// The whole-body centre of mass at `point` (m): a dot.
fn draw_centre_of_mass(
    svg: &mut Svg,
    point: Vector2<f64>,
    palette: &Palette,
    to_px: &PanelTransform,
) {
    let (x, y) = to_px.at(point);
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
}

/// Ground line and its marks under one panel (`left` and `width`, px): minor every 0.1 m,
/// labelled every 0.5 m, in the motion's forward coordinate.
pub fn draw_ground(svg: &mut Svg, left: f64, width: f64, to_px: &PanelTransform) {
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
    let first = (to_px.x_m(left) * 10.0).ceil() as i64;
    let last = (to_px.x_m(left + width) * 10.0).floor() as i64;
    for k in first..=last {
        let (px, _) = to_px.at(Vector2::new(k as f64 / 10.0, to_px.ground_y_m));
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
