//! x–y charts of the report as standalone SVG documents: lines (solid or dashed), shaded bands
//! (mean ± SD, min–max), axes with round ticks, a title and a legend.

use std::fmt::Write;

use crate::view::plot::ticks;
use crate::view::svg::{Px, Svg, points};

/// Width and height of one chart, px.
pub(crate) const SIZE: (f64, f64) = (420.0, 260.0);
/// Margins: left, right, top, bottom, px.
const MARGIN: (f64, f64, f64, f64) = (64.0, 12.0, 28.0, 40.0);

/// One line of a chart.
pub(crate) struct Line {
    /// Legend label.
    pub(crate) label: String,
    /// (x, y) points; non-finite ones break the line.
    pub(crate) points: Vec<(f64, f64)>,
    /// Stroke colour.
    pub(crate) colour: &'static str,
    /// Dashed (references) or solid.
    pub(crate) dashed: bool,
}

/// A shaded band between two curves over the same x.
pub(crate) struct Band {
    /// x values.
    pub(crate) x: Vec<f64>,
    /// Lower and upper y at each x.
    pub(crate) low: Vec<f64>,
    /// Upper y at each x.
    pub(crate) high: Vec<f64>,
    /// Fill colour (drawn at 20 % opacity).
    pub(crate) colour: &'static str,
}

/// A chart: what it shows and its axes' labels.
pub(crate) struct Chart {
    /// Title above the frame.
    pub(crate) title: String,
    /// Label of the horizontal axis, with its unit.
    pub(crate) x_label: String,
    /// Label of the vertical axis, with its unit.
    pub(crate) y_label: String,
    /// Lines, drawn over the bands.
    pub(crate) lines: Vec<Line>,
    /// Bands.
    pub(crate) bands: Vec<Band>,
}

impl Chart {
    /// A chart without lines or bands yet.
    pub(crate) fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            lines: Vec::new(),
            bands: Vec::new(),
        }
    }

    /// The finite data range, (x low, x high, y low, y high); a flat range is widened.
    fn range(&self) -> Option<(f64, f64, f64, f64)> {
        let mut r = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let mut add = |x: f64, y: f64| {
            if x.is_finite() && y.is_finite() {
                r = (r.0.min(x), r.1.max(x), r.2.min(y), r.3.max(y));
            }
        };
        for line in &self.lines {
            for &(x, y) in &line.points {
                add(x, y);
            }
        }
        for band in &self.bands {
            for ((&x, &l), &h) in band.x.iter().zip(&band.low).zip(&band.high) {
                add(x, l);
                add(x, h);
            }
        }
        if !r.0.is_finite() {
            return None;
        }
        if r.1 - r.0 < 1e-12 {
            r = (r.0 - 0.5, r.1 + 0.5, r.2, r.3);
        }
        if r.3 - r.2 < 1e-12 {
            let pad = r.2.abs().max(1.0) * 0.05;
            r = (r.0, r.1, r.2 - pad, r.3 + pad);
        }
        Some(r)
    }

    /// The chart as an SVG document.
    pub(crate) fn to_svg(&self) -> String {
        let (width, height) = SIZE;
        let (left, right, top, bottom) = MARGIN;
        let mut svg = Svg::new(width, height);
        svg.text(
            left,
            16.0,
            &[("font-size", &13), ("font-weight", &"bold")],
            &self.title,
        );
        let Some((x0, x1, y0, y1)) = self.range() else {
            svg.text(left, height / 2.0, &[("font-size", &12)], "no data");
            return svg.finish();
        };
        let (plot_w, plot_h) = (width - left - right, height - top - bottom);
        let px = |x: f64| left + (x - x0) / (x1 - x0) * plot_w;
        let py = |y: f64| top + (y1 - y) / (y1 - y0) * plot_h;
        self.axes(&mut svg, (x0, x1, y0, y1), &px, &py);
        for band in &self.bands {
            let mut outline: Vec<(f64, f64)> = Vec::new();
            for (&x, &h) in band.x.iter().zip(&band.high) {
                if x.is_finite() && h.is_finite() {
                    outline.push((px(x), py(h)));
                }
            }
            for (&x, &l) in band.x.iter().zip(&band.low).rev() {
                if x.is_finite() && l.is_finite() {
                    outline.push((px(x), py(l)));
                }
            }
            svg.empty(
                "polygon",
                &[
                    ("points", &points(&outline)),
                    ("fill", &band.colour),
                    ("fill-opacity", &0.2),
                    ("stroke", &"none"),
                    ("class", &"band"),
                ],
            );
        }
        for line in &self.lines {
            for segment in line
                .points
                .split(|(x, y)| !(x.is_finite() && y.is_finite()))
                .filter(|s| s.len() > 1)
            {
                let at: Vec<(f64, f64)> = segment.iter().map(|&(x, y)| (px(x), py(y))).collect();
                let dash = if line.dashed { "5 3" } else { "none" };
                svg.empty(
                    "polyline",
                    &[
                        ("points", &points(&at)),
                        ("fill", &"none"),
                        ("stroke", &line.colour),
                        ("stroke-width", &1.5),
                        ("stroke-dasharray", &dash),
                        ("class", &"line"),
                    ],
                );
            }
        }
        self.legend(&mut svg, left + plot_w);
        svg.finish()
    }

    fn axes(
        &self,
        svg: &mut Svg,
        (x0, x1, y0, y1): (f64, f64, f64, f64),
        px: &dyn Fn(f64) -> f64,
        py: &dyn Fn(f64) -> f64,
    ) {
        let (left, top, bottom) = (px(x0), py(y1), py(y0));
        let right = px(x1);
        let axis = [("stroke", &"#444444" as &dyn std::fmt::Display)];
        svg.line((left, bottom), (right, bottom), &axis);
        svg.line((left, top), (left, bottom), &axis);
        let xs = ticks(x0, x1, 5);
        let step_x = xs.get(1).map_or(1.0, |b| b - xs[0]);
        for x in xs {
            svg.line((px(x), bottom), (px(x), bottom + 4.0), &axis);
            svg.text(
                px(x),
                bottom + 15.0,
                &[("font-size", &10), ("text-anchor", &"middle")],
                &round_label(x, step_x),
            );
        }
        let ys = ticks(y0, y1, 4);
        let step_y = ys.get(1).map_or(1.0, |b| b - ys[0]);
        for y in ys {
            svg.line((left - 4.0, py(y)), (left, py(y)), &axis);
            svg.line((left, py(y)), (right, py(y)), &[("stroke", &"#e5e5e5")]);
            svg.text(
                left - 6.0,
                py(y) + 3.0,
                &[("font-size", &10), ("text-anchor", &"end")],
                &round_label(y, step_y),
            );
        }
        svg.text(
            (left + right) / 2.0,
            bottom + 32.0,
            &[("font-size", &11), ("text-anchor", &"middle")],
            &self.x_label,
        );
        let mut transform = String::new();
        let _ = write!(
            transform,
            "rotate(-90 {} {})",
            Px(12.0),
            Px((top + bottom) / 2.0)
        );
        svg.text(
            12.0,
            (top + bottom) / 2.0,
            &[
                ("font-size", &11),
                ("text-anchor", &"middle"),
                ("transform", &transform),
            ],
            &self.y_label,
        );
    }

    fn legend(&self, svg: &mut Svg, right: f64) {
        let mut seen: Vec<&str> = Vec::new();
        for line in &self.lines {
            if line.label.is_empty() || seen.contains(&line.label.as_str()) {
                continue;
            }
            seen.push(&line.label);
            let y = MARGIN.2 + 4.0 + 12.0 * (seen.len() - 1) as f64;
            let dash = if line.dashed { "5 3" } else { "none" };
            svg.line(
                (right - 150.0, y),
                (right - 132.0, y),
                &[
                    ("stroke", &line.colour),
                    ("stroke-width", &1.5),
                    ("stroke-dasharray", &dash),
                ],
            );
            svg.text(right - 128.0, y + 3.0, &[("font-size", &10)], &line.label);
        }
    }
}

/// A tick label with as many decimals as the tick step needs.
fn round_label(value: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil() as usize
    };
    let text = format!("{value:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".into()
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_break_at_missing_values_and_bands_are_filled() {
        let mut chart = Chart::new("knee", "gait cycle (%)", "angle (°)");
        chart.lines.push(Line {
            label: "right".into(),
            points: vec![
                (0.0, 1.0),
                (1.0, 2.0),
                (2.0, f64::NAN),
                (3.0, 1.0),
                (4.0, 0.0),
            ],
            colour: "#d62728",
            dashed: false,
        });
        chart.bands.push(Band {
            x: vec![0.0, 4.0],
            low: vec![0.0, 0.0],
            high: vec![2.0, 2.0],
            colour: "#d62728",
        });
        let svg = chart.to_svg();
        assert_eq!(svg.matches("<polyline").count(), 2, "{svg}");
        assert_eq!(svg.matches("class=\"band\"").count(), 1);
        assert!(svg.contains(">right<") && svg.contains(">knee<"));
        let empty = Chart::new("nothing", "x", "y").to_svg();
        assert!(empty.contains("no data") && !empty.contains("<polyline"));
    }

    #[test]
    fn tick_labels_keep_the_digits_the_step_needs() {
        assert_eq!(round_label(0.25, 0.05), "0.25");
        assert_eq!(round_label(20.0, 10.0), "20");
        assert_eq!(round_label(-0.0, 0.1), "0");
    }
}
