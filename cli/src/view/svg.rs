//! A small SVG writer: elements with escaped attributes and text, numbers in pixels with one
//! decimal.
//!
//! Hand-formatting keeps the output plain and diffable and costs no dependency; the drawing
//! needs only lines, polylines, polygons, circles, rectangles, text and one gradient.

use std::fmt::{Display, Write};

/// A pixel coordinate or length, written with at most one decimal (`12.3`, `-4`, `0`).
#[derive(Debug, Clone, Copy)]
pub struct Px(pub f64);

impl Display for Px {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let rounded = (self.0 * 10.0).round() / 10.0;
        // -0.0 would print as "-0".
        let rounded = if rounded == 0.0 { 0.0 } else { rounded };
        write!(f, "{rounded}")
    }
}

/// `x,y x,y …` of an SVG `points` attribute.
pub fn points(points: &[(f64, f64)]) -> String {
    let mut out = String::new();
    for (i, (x, y)) in points.iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        let _ = write!(out, "{},{}", Px(*x), Px(*y));
    }
    out
}

/// An SVG document being written.
pub struct Svg {
    out: String,
    open: Vec<&'static str>,
}

/// Attributes of an element: name and displayed value (escaped when written).
pub type Attrs<'a> = [(&'a str, &'a dyn Display)];

fn escape_into(out: &mut String, text: &str) {
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
}

impl Svg {
    /// A document `width` × `height` px with a white background.
    pub fn new(width: f64, height: f64) -> Self {
        let mut svg = Self {
            out: String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"),
            open: Vec::new(),
        };
        let (w, h) = (Px(width.ceil()), Px(height.ceil()));
        let view_box = format!("0 0 {w} {h}");
        svg.open(
            "svg",
            &[
                ("xmlns", &"http://www.w3.org/2000/svg"),
                ("width", &w),
                ("height", &h),
                ("viewBox", &view_box),
                ("font-family", &"DejaVu Sans, Helvetica, Arial, sans-serif"),
            ],
        );
        svg.empty(
            "rect",
            &[("width", &w), ("height", &h), ("fill", &"#ffffff")],
        );
        svg
    }

    fn start_tag(&mut self, name: &str, attrs: &Attrs) {
        for _ in 0..self.open.len() {
            self.out.push(' ');
        }
        self.out.push('<');
        self.out.push_str(name);
        for (key, value) in attrs {
            self.out.push(' ');
            self.out.push_str(key);
            self.out.push_str("=\"");
            escape_into(&mut self.out, &value.to_string());
            self.out.push('"');
        }
    }

    /// Opens `<name …>`; [`Self::close`] ends it.
    pub fn open(&mut self, name: &'static str, attrs: &Attrs) {
        self.start_tag(name, attrs);
        self.out.push_str(">\n");
        self.open.push(name);
    }

    /// Closes the innermost open element.
    pub fn close(&mut self) {
        let name = self.open.pop().expect("an open element");
        for _ in 0..self.open.len() {
            self.out.push(' ');
        }
        let _ = writeln!(self.out, "</{name}>");
    }

    /// An element without content, `<name … />`.
    pub fn empty(&mut self, name: &str, attrs: &Attrs) {
        self.start_tag(name, attrs);
        self.out.push_str("/>\n");
    }

    /// A `<text>` element holding `content` (escaped).
    pub fn text(&mut self, x: f64, y: f64, attrs: &Attrs, content: &str) {
        let (x, y) = (Px(x), Px(y));
        let mut all: Vec<(&str, &dyn Display)> = vec![("x", &x), ("y", &y)];
        all.extend_from_slice(attrs);
        self.start_tag("text", &all);
        self.out.push('>');
        escape_into(&mut self.out, content);
        self.out.push_str("</text>\n");
    }

    /// A straight line.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), attrs: &Attrs) {
        let (x1, y1, x2, y2) = (Px(a.0), Px(a.1), Px(b.0), Px(b.1));
        let mut all: Vec<(&str, &dyn Display)> =
            vec![("x1", &x1), ("y1", &y1), ("x2", &x2), ("y2", &y2)];
        all.extend_from_slice(attrs);
        self.empty("line", &all);
    }

    /// Closes every open element and returns the document.
    pub fn finish(mut self) -> String {
        while !self.open.is_empty() {
            self.close();
        }
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_rounds() {
        let mut svg = Svg::new(10.0, 10.0);
        svg.text(1.04, -0.01, &[("class", &"a\"b")], "x < y & z");
        let text = svg.finish();
        assert!(
            text.contains(r#"<text x="1" y="0" class="a&quot;b">x &lt; y &amp; z</text>"#),
            "{text}"
        );
        assert!(text.trim_end().ends_with("</svg>"));
        assert_eq!(points(&[(1.25, 2.0), (-3.0, 4.56)]), "1.3,2 -3,4.6");
    }
}
