//! What `--out` asks for (SVG or PNG, by its extension) and writing the drawing there.

use std::path::Path;

use anyhow::{Context, bail};

use super::raster;

/// The file format of `--out`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The SVG text as drawn.
    Svg,
    /// The SVG rendered at its size.
    Png,
}

/// The format of `path` by its extension (`.svg` or `.png`, any case).
pub fn output_format(path: &Path) -> anyhow::Result<Format> {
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

/// Writes the SVG document `svg` to `path` in `format`.
pub fn write(svg: &str, format: Format, path: &Path) -> anyhow::Result<()> {
    match format {
        Format::Svg => {
            std::fs::write(path, svg).with_context(|| format!("cannot write {}", path.display()))
        }
        Format::Png => raster::write_png(svg, 1.0, path),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_format_by_extension() {
        assert_eq!(output_format(Path::new("a.svg")).unwrap(), Format::Svg);
        assert_eq!(output_format(Path::new("a.PNG")).unwrap(), Format::Png);
        let error = output_format(Path::new("a.pdf")).unwrap_err().to_string();
        assert!(error.contains("'.pdf'"), "{error}");
        assert!(output_format(Path::new("a")).is_err());
    }
}
