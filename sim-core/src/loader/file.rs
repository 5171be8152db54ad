//! Reading model files: gait-rl TOML (full models or variants with `extends`), OpenSim `.osim`
//! and built-in names.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::model::builtin;
use crate::model::{ModelDescription, ModelError, Variant};

/// Variants may extend variants; this bounds the chain (and catches cycles).
const MAX_EXTENDS_DEPTH: usize = 8;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VariantFile {
    extends: String,
    #[serde(default)]
    variant: Variant,
}

/// Loads a description from a built-in name or a path; returns it with its origin label.
pub(super) fn load_description(source: &str) -> Result<(ModelDescription, String), ModelError> {
    load(source, None, 0)
}

/// Loads a description from a path.
pub(super) fn load_description_path(path: &Path) -> Result<(ModelDescription, String), ModelError> {
    load_path(path, 0)
}

fn load(
    source: &str,
    base_dir: Option<&Path>,
    depth: usize,
) -> Result<(ModelDescription, String), ModelError> {
    if let Some(text) = builtin::text(source) {
        let origin = format!("<built-in model '{source}'>");
        return Ok((parse_toml(text, &origin, None, depth)?, origin));
    }
    let path = match base_dir {
        Some(dir) if Path::new(source).is_relative() => dir.join(source),
        _ => PathBuf::from(source),
    };
    load_path(&path, depth)
}

fn load_path(path: &Path, depth: usize) -> Result<(ModelDescription, String), ModelError> {
    let origin = path.display().to_string();
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let description = match extension.as_deref() {
        Some("osim") => crate::osim::import_file(path)?,
        Some("toml") => {
            let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
                path: origin.clone(),
                source,
            })?;
            parse_toml(&text, &origin, path.parent(), depth)?
        }
        _ => {
            return Err(ModelError::NotAModel {
                path: origin,
                reason: format!(
                    "not a model: expected an OpenSim .osim file, a gait-rl .toml model file or a built-in name ({})",
                    builtin::names().join(", ")
                ),
            });
        }
    };
    Ok((description, origin))
}

/// Parses a TOML model file; `base_dir` resolves relative `extends` paths.
fn parse_toml(
    text: &str,
    origin: &str,
    base_dir: Option<&Path>,
    depth: usize,
) -> Result<ModelDescription, ModelError> {
    let toml_error = |e: toml::de::Error| ModelError::Toml {
        path: origin.to_string(),
        message: e.to_string(),
    };
    let table: toml::Table = toml::from_str(text).map_err(toml_error)?;
    if !table.contains_key("extends") {
        return toml::from_str(text).map_err(toml_error);
    }
    if depth >= MAX_EXTENDS_DEPTH {
        return Err(ModelError::Invalid {
            path: origin.to_string(),
            context: "extends".into(),
            reason: format!("more than {MAX_EXTENDS_DEPTH} nested variants (a cycle?)"),
        });
    }
    let file: VariantFile = toml::from_str(text).map_err(toml_error)?;
    // The failure names the variant file and its `extends` first, then the base's own error.
    let (base, _) =
        load(&file.extends, base_dir, depth + 1).map_err(|error| ModelError::Invalid {
            path: origin.to_string(),
            context: "extends".into(),
            reason: format!("the base model '{}': {error}", file.extends),
        })?;
    file.variant.apply(base, origin)
}
