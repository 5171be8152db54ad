//! Line plots of joint angles against time: axes, ticks, labels, curves and frame marks.

use super::svg::{Px, Svg, points};

/// One curve of a plot.
pub struct Curve<'a> {
    /// Times, s.
    pub times: &'a [f64],
    /// Values, in the plot's unit.
    pub values: Vec<f64>,
    /// Stroke colour.
    pub colour: &'static str,
    /// Dashed (reference) or solid (motion).
    pub dashed: bool,
    /// `class` of the polyline (for tests and styling).
    pub class: &'static str,
    /// The coordinate it shows.
    pub coordinate: String,
}

/// Where and what to plot.
pub struct Plot<'a> {
    /// Top-left corner of the plot frame, px.
    pub origin: (f64, f64),
    /// Size of the plot frame, px.
    pub size: (f64, f64),
    /// Title above the frame.
    pub title: String,
    /// Label of the value axis.
    pub unit: &'static str,
    /// Time range of the axis, s.
    pub time_range: (f64, f64),
    /// Times of vertical marks (the filmstrip frames), s.
    pub marks: &'a [f64],
    /// The curves.
    pub curves: Vec<Curve<'a>>,
    /// `data-group` of the plot.
    pub group: String,
}

/// About `target` (or a few more) round tick values covering `[low, high]`: 1, 2 or 5 × 10ⁿ
/// apart.
pub fn ticks(low: f64, high: f64, target: usize) -> Vec<f64> {
    if !(low.is_finite() && high.is_finite()) || high <= low {
        return vec![low];
    }
    let raw = (high - low) / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= 0.75 * raw)
        .unwrap_or(10.0 * magnitude);
    let first = (low / step).ceil() as i64;
    let last = (high / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label without needless digits.
fn tick_label(value: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let text = format!("{value:.decimals$}");
    if text.starts_with('-') && text[1..].chars().all(|c| c == '0' || c == '.') {
        text[1..].to_string()
    } else {
        text
    }
}

/// The plot frame's scales: time (s) across, value (the plot's unit) up, to px.
#[derive(Clone, Copy)]
struct Axes {
    /// Top-left corner of the frame, px.
    origin: (f64, f64),
    /// Size of the frame, px.
    size: (f64, f64),
    /// Time range across the frame, s.
    time_range: (f64, f64),
    /// Value range up the frame.
    value_range: (f64, f64),
}

impl Axes {
    /// The pixel column of time `t` (s).
    fn x(&self, t: f64) -> f64 {
        let (x0, w) = (self.origin.0, self.size.0);
        let (t0, t1) = self.time_range;
        x0 + (t - t0) / (t1 - t0).max(1e-12) * w
    }

    /// The pixel row of value `v`.
    fn y(&self, v: f64) -> f64 {
        let (y0, h) = (self.origin.1, self.size.1);
        let (low, high) = self.value_range;
        y0 + h - (v - low) / (high - low) * h
    }
}

impl Plot<'_> {
    /// Whether time `t` (s) lies in the plotted range.
    fn in_range(&self, t: f64) -> bool {
        let (t0, t1) = self.time_range;
        t >= t0 - 1e-9 && t <= t1 + 1e-9
    }

    /// Value range over the shown part of every curve, at least 2 wide and padded by 6 %.
    fn value_range(&self) -> (f64, f64) {
        let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
        for curve in &self.curves {
            for (t, v) in curve.times.iter().zip(&curve.values) {
                if self.in_range(*t) && v.is_finite() {
                    low = low.min(*v);
                    high = high.max(*v);
                }
            }
        }
        if !low.is_finite() {
            (low, high) = (-1.0, 1.0);
        }
        if high - low < 2.0 {
            let mid = 0.5 * (high + low);
            (low, high) = (mid - 1.0, mid + 1.0);
        }
        let pad = 0.06 * (high - low);
        (low - pad, high + pad)
    }

    /// Draws the plot into `svg`: title and frame, value and time axes, frame marks, curves.
    pub fn draw(&self, svg: &mut Svg) {
        let axes = Axes {
            origin: self.origin,
            size: self.size,
            time_range: self.time_range,
            value_range: self.value_range(),
        };
        let group = self.group.as_str();
        svg.open("g", &[("class", &"plot"), ("data-group", &group)]);
        self.draw_frame(svg);
        draw_value_axis(svg, &axes);
        self.draw_time_axis(svg, &axes);
        self.draw_frame_marks(svg, &axes);
        for curve in &self.curves {
            self.draw_curve(svg, curve, &axes);
        }
        svg.close();
    }

    /// The title above the frame and the frame.
    fn draw_frame(&self, svg: &mut Svg) {
        let (x0, y0) = self.origin;
        let (w, h) = self.size;
        svg.text(
            x0 + w / 2.0,
            y0 - 8.0,
            &[
                ("text-anchor", &"middle"),
                ("font-size", &"13"),
                ("font-weight", &"bold"),
            ],
            &self.title,
        );
        svg.empty(
            "rect",
            &[
                ("x", &Px(x0)),
                ("y", &Px(y0)),
                ("width", &Px(w)),
                ("height", &Px(h)),
                ("fill", &"#fafafa"),
                ("stroke", &"#9e9e9e"),
            ],
        );
    }

    /// Time ticks and labels below the frame, and the labels of both axes.
    fn draw_time_axis(&self, svg: &mut Svg, axes: &Axes) {
        let (x0, y0) = self.origin;
        let (w, h) = self.size;
        let (t0, t1) = self.time_range;
        let time_ticks = ticks(t0, t1, 6);
        let time_step = time_ticks.windows(2).next().map_or(1.0, |p| p[1] - p[0]);
        for t in &time_ticks {
            let x = axes.x(*t);
            svg.line((x, y0 + h), (x, y0 + h + 4.0), &[("stroke", &"#616161")]);
            svg.text(
                x,
                y0 + h + 16.0,
                &[("text-anchor", &"middle"), ("font-size", &"11")],
                &tick_label(*t, time_step),
            );
        }
        svg.text(
            x0 + w / 2.0,
            y0 + h + 31.0,
            &[("text-anchor", &"middle"), ("font-size", &"11")],
            "time (s)",
        );
        svg.text(
            x0 - 36.0,
            y0 + h / 2.0,
            &[
                ("text-anchor", &"middle"),
                ("font-size", &"11"),
                (
                    "transform",
                    &format!("rotate(-90 {} {})", Px(x0 - 36.0), Px(y0 + h / 2.0)),
                ),
            ],
            self.unit,
        );
    }

    /// A dashed vertical line at each mark, numbered from 1 when there are at most 30.
    fn draw_frame_marks(&self, svg: &mut Svg, axes: &Axes) {
        let y0 = self.origin.1;
        let h = self.size.1;
        for (k, t) in self.marks.iter().enumerate() {
            let x = axes.x(*t);
            svg.line(
                (x, y0),
                (x, y0 + h),
                &[
                    ("class", &"frame-mark"),
                    ("stroke", &"#bdbdbd"),
                    ("stroke-width", &"1"),
                    ("stroke-dasharray", &"2 3"),
                ],
            );
            if self.marks.len() <= 30 {
                svg.text(
                    x,
                    y0 + 10.0,
                    &[
                        ("text-anchor", &"middle"),
                        ("font-size", &"8"),
                        ("fill", &"#9e9e9e"),
                    ],
                    &(k + 1).to_string(),
                );
            }
        }
    }

    /// `curve`'s points within the time range, at most ~2 per pixel (its last one kept).
    fn draw_curve(&self, svg: &mut Svg, curve: &Curve, axes: &Axes) {
        let shown: Vec<(f64, f64)> = curve
            .times
            .iter()
            .zip(&curve.values)
            .filter(|(t, v)| self.in_range(**t) && v.is_finite())
            .map(|(t, v)| (axes.x(*t), axes.y(*v)))
            .collect();
        let stride = (shown.len() as f64 / (2.0 * self.size.0)).ceil().max(1.0) as usize;
        let mut kept: Vec<(f64, f64)> = shown.iter().step_by(stride).copied().collect();
        if let Some(last) = shown.last()
            && kept.last() != Some(last)
        {
            kept.push(*last);
        }
        if kept.len() < 2 {
            return;
        }
        let coordinate = curve.coordinate.as_str();
        let mut attrs: Vec<(&str, &dyn std::fmt::Display)> = vec![
            ("class", &curve.class),
            ("data-coordinate", &coordinate),
            ("fill", &"none"),
            ("stroke", &curve.colour),
            ("stroke-width", &"1.6"),
            ("stroke-linejoin", &"round"),
        ];
        if curve.dashed {
            attrs.push(("stroke-dasharray", &"6 3"));
        }
        let pts = points(&kept);
        attrs.push(("points", &pts));
        svg.empty("polyline", &attrs);
    }
}

/// Value ticks and labels left of the frame, with grid lines across it (darker at zero).
fn draw_value_axis(svg: &mut Svg, axes: &Axes) {
    let (x0, _) = axes.origin;
    let w = axes.size.0;
    let (low, high) = axes.value_range;
    let value_ticks = ticks(low, high, 5);
    let value_step = value_ticks.windows(2).next().map_or(1.0, |p| p[1] - p[0]);
    for v in &value_ticks {
        let y = axes.y(*v);
        let zero = v.abs() < 1e-9;
        svg.line(
            (x0, y),
            (x0 + w, y),
            &[
                ("stroke", &if zero { "#9e9e9e" } else { "#e0e0e0" }),
                ("stroke-width", &"1"),
            ],
        );
        svg.line((x0 - 4.0, y), (x0, y), &[("stroke", &"#616161")]);
        svg.text(
            x0 - 6.0,
            y + 4.0,
            &[("text-anchor", &"end"), ("font-size", &"11")],
            &tick_label(*v, value_step),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_ticks() {
        let close = |a: Vec<f64>, b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
        };
        assert!(close(ticks(0.0, 2.5, 6), &[0.0, 0.5, 1.0, 1.5, 2.0, 2.5]));
        assert!(close(
            ticks(-33.0, 21.0, 5),
            &[-30.0, -20.0, -10.0, 0.0, 10.0, 20.0]
        ));
        assert!(close(
            ticks(0.623, 1.857, 6),
            &[0.8, 1.0, 1.2, 1.4, 1.6, 1.8]
        ));
        assert_eq!(tick_label(-0.0001, 0.5), "0.0");
        assert_eq!(tick_label(1.5, 0.5), "1.5");
        assert_eq!(tick_label(-20.0, 20.0), "-20");
    }
}
