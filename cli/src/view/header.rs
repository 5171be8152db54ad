//! The page's header: the title (file, time span, rows and rate, frames), the subtitle (frame
//! spacing, model, reference, treadmill) and the legend, with the activation gradient its colour
//! bar uses.

use super::filmstrip::Filmstrip;
use super::inputs::Inputs;
use super::layout::MARGIN;
use super::palette::{MOTION, REFERENCE, activation_colour};
use super::svg::{Px, Svg};

/// Draws the header of `strip` of `inputs`; `treadmill_speed` (m/s) is named when given.
pub fn draw(svg: &mut Svg, inputs: &Inputs, strip: &Filmstrip, treadmill_speed: Option<f64>) {
    draw_activation_gradient(svg);
    svg.text(
        MARGIN,
        MARGIN + 16.0,
        &[
            ("class", &"title"),
            ("font-size", &"18"),
            ("font-weight", &"bold"),
        ],
        &title(inputs, strip),
    );
    svg.text(
        MARGIN,
        MARGIN + 38.0,
        &[("font-size", &"13")],
        &subtitle(inputs, strip, treadmill_speed),
    );
    draw_legend(
        svg,
        MARGIN,
        MARGIN + 64.0,
        inputs.reference.is_some(),
        strip.muscles_drawn(),
    );
}

/// `#activation`: the muscle colours from activation 0 to 1, left to right.
fn draw_activation_gradient(svg: &mut Svg) {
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
}

/// `<file> — <span>, <rows> rows at <rate> Hz, <k> frames`.
fn title(inputs: &Inputs, strip: &Filmstrip) -> String {
    let motion = &inputs.motion;
    let (t_first, t_last) = motion.time_range();
    let (start, end) = (strip.start_s, strip.end_s);
    let duration = end - start;
    let rows = motion.trajectory.len();
    let rate = (rows - 1) as f64 / (t_last - t_first).max(1e-12);
    let whole = t_last - t_first;
    let span = if (duration - whole).abs() < 1e-9 {
        format!("{duration:.2} s")
    } else {
        format!("{duration:.2} s ({start:.2}–{end:.2} s of {whole:.2} s)")
    };
    format!(
        "{} — {span}, {rows} rows at {rate:.0} Hz, {} frames",
        motion.name,
        strip.len()
    )
}

/// The frames' spacing, the model, the reference and the treadmill speed.
fn subtitle(inputs: &Inputs, strip: &Filmstrip, treadmill_speed: Option<f64>) -> String {
    let (k, start, end) = (strip.len(), strip.start_s, strip.end_s);
    let step = if k > 1 {
        format!(
            "every {:.3} s from {:.3} s",
            (end - start) / (k - 1) as f64,
            start
        )
    } else {
        format!("at {start:.3} s")
    };
    let mut subtitle = format!("{k} frames {step}; model {}", inputs.model.name());
    if let Some(r) = &inputs.reference {
        let (a, b) = r.time_range();
        subtitle.push_str(&format!("; reference {} ({:.2} s)", r.name, b - a));
    }
    if let Some(v) = treadmill_speed {
        subtitle.push_str(&format!("; treadmill {v} m/s added to pelvis_tx"));
    }
    subtitle
}

/// The colour swatches (the reference's when drawn), the activation colour bar (when muscles
/// are drawn) and a note on what the panels show, from `(x, y)` (px, text baseline).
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
