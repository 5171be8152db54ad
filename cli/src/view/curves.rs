//! The joint-angle curves: one plot per rotational coordinate of the model, the right and left
//! coordinates of a joint together (`hip_flexion_r` and `_l` in `hip_flexion`), in degrees, the
//! reference dashed under the motion, with a mark at each filmstrip frame.

use sim_core::Model;
use sim_core::model::Motion;

use super::filmstrip::Filmstrip;
use super::inputs::Inputs;
use super::layout::{Layout, PLOT_HEIGHT};
use super::palette::{MOTION, REFERENCE};
use super::plot::{Curve, Plot};
use super::svg::Svg;
use sim_core::skeleton::Side;

/// The coordinates one plot shows.
pub struct CoordinateGroup {
    /// The coordinates' name without its side suffix (`knee_angle`).
    base: String,
    /// Index of each free coordinate and its side.
    members: Vec<(usize, Side)>,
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

/// The rotational coordinates of `model` grouped by base name, in model order.
pub fn coordinate_groups(model: &Model) -> Vec<CoordinateGroup> {
    let mut groups: Vec<CoordinateGroup> = Vec::new();
    for i in 0..model.dof() {
        let coordinate = model.free_coordinate(i);
        if coordinate.motion != Motion::Rotational {
            continue;
        }
        let (base, side) = coordinate_group(&coordinate.name);
        match groups.iter_mut().find(|g| g.base == base) {
            Some(group) => group.members.push((i, side)),
            None => groups.push(CoordinateGroup {
                base,
                members: vec![(i, side)],
            }),
        }
    }
    groups
}

/// Draws a plot per group where `layout` puts it, over `strip`'s time window.
pub fn draw(
    svg: &mut Svg,
    layout: &Layout,
    groups: &[CoordinateGroup],
    inputs: &Inputs,
    strip: &Filmstrip,
) {
    let (start, end) = (strip.start_s, strip.end_s);
    for (g, group) in groups.iter().enumerate() {
        let sides = match group.members.len() {
            1 => String::new(),
            _ => " (right dark, left light)".into(),
        };
        Plot {
            origin: layout.plot_origin(g),
            size: (layout.plot_width, PLOT_HEIGHT),
            title: format!("{}{sides}", group.base.replace('_', " ")),
            unit: "degrees",
            time_range: (start, end.max(start + 1e-6)),
            marks: &strip.times,
            curves: curves(inputs, group),
            group: group.base.clone(),
        }
        .draw(svg);
    }
}

/// The group's curves, in degrees: the reference's first (drawn under), then the motion's.
fn curves<'a>(inputs: &'a Inputs, group: &CoordinateGroup) -> Vec<Curve<'a>> {
    let mut curves = Vec::new();
    for (recording, palette) in inputs
        .reference
        .iter()
        .map(|r| (r, &REFERENCE))
        .chain([(&inputs.motion, &MOTION)])
    {
        for &(i, side) in &group.members {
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
                coordinate: inputs.model.free_coordinate(i).name.clone(),
            });
        }
    }
    curves
}
