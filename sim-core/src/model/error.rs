//! Errors of loading, importing and building models.

use thiserror::Error;

use crate::math::SplineError;

/// Why a model could not be loaded or built. Every message names the file (or `<default model>`),
/// the element or field, what was expected and what was found.
#[derive(Debug, Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{path}: cannot read model file: {source}")]
    Io {
        /// File path.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file is not well-formed XML.
    #[error("{path}:{line}: malformed XML: {message}")]
    Xml {
        /// File path.
        path: String,
        /// 1-based line.
        line: usize,
        /// Parser message.
        message: String,
    },
    /// The TOML model file could not be parsed.
    #[error("{path}: invalid model file: {message}")]
    Toml {
        /// File path.
        path: String,
        /// Parser message (with line and column).
        message: String,
    },
    /// The document is not an OpenSim model, or its extension is unknown.
    #[error("{path}: {reason}")]
    NotAModel {
        /// File path.
        path: String,
        /// What was expected.
        reason: String,
    },
    /// The model moves out of the sagittal (x–y) plane.
    #[error("{path}:{line}: {element} '{name}' is not planar: {reason}")]
    NonPlanar {
        /// File path.
        path: String,
        /// 1-based line of the element.
        line: usize,
        /// Element type (`CustomJoint`, `gravity`, …).
        element: String,
        /// Its `name` attribute.
        name: String,
        /// What makes it non-planar.
        reason: String,
    },
    /// A component gait-rl cannot simulate.
    #[error("{path}:{line}: unsupported {element} '{name}': {reason}")]
    Unsupported {
        /// File path.
        path: String,
        /// 1-based line of the element.
        line: usize,
        /// Element type.
        element: String,
        /// Its `name` attribute.
        name: String,
        /// Why, and what is supported instead.
        reason: String,
    },
    /// A property has a value that cannot be used.
    #[error("{path}:{line}: {element} '{name}': property <{field}> {problem}")]
    BadProperty {
        /// File path.
        path: String,
        /// 1-based line of the element.
        line: usize,
        /// Element type.
        element: String,
        /// Its `name` attribute.
        name: String,
        /// Property (child element) name.
        field: String,
        /// What is wrong, with the value found.
        problem: String,
    },
    /// The model description is inconsistent (unknown names, duplicates, a loop, …).
    #[error("{path}: {context}: {reason}")]
    Invalid {
        /// File path or `<default model>`.
        path: String,
        /// The item, e.g. `joint 'knee_r'`.
        context: String,
        /// What is wrong.
        reason: String,
    },
    /// A spline's knots are unusable.
    #[error("{path}: spline '{name}': {source}")]
    Spline {
        /// File path.
        path: String,
        /// Spline name.
        name: String,
        /// Reason.
        source: SplineError,
    },
}
