//! PNG output: the SVG rendered by resvg.
//!
//! Text needs fonts: the system's are loaded (DejaVu Sans is asked for first). Where the machine
//! has none, resvg draws no text, so the PNG then shows the figures and curves without labels; a
//! warning says so and the SVG output keeps every label.

use std::path::Path;

use anyhow::Context;
use resvg::{tiny_skia, usvg};

/// Renders `svg` at `scale` × its size and writes it to `path` as PNG.
pub fn write_png(svg: &str, scale: f32, path: &Path) -> anyhow::Result<()> {
    let mut options = usvg::Options {
        font_family: "DejaVu Sans".into(),
        ..usvg::Options::default()
    };
    options.fontdb_mut().load_system_fonts();
    if options.fontdb.is_empty() {
        eprintln!(
            "warning: no system fonts found: {} has no text (install fonts, e.g. fonts-dejavu-core, or write .svg)",
            path.display()
        );
    }
    let tree = usvg::Tree::from_str(svg, &options).context("cannot render the drawing")?;
    let size = tree
        .size()
        .to_int_size()
        .scale_by(scale)
        .context("empty drawing")?;
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .with_context(|| format!("cannot allocate a {}×{} image", size.width(), size.height()))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    let png = pixmap.encode_png().context("cannot encode the PNG")?;
    std::fs::write(path, png).with_context(|| format!("cannot write {}", path.display()))
}
