//! Built-in models, compiled into the binary so that gait-rl runs with no file at all.

/// (name, file text, one-line summary). `default` is the study's model.
const BUILTIN: &[(&str, &str, &str)] = &[
    (
        "default",
        include_str!("../../models/gait9dof.toml"),
        "Human0914: the study's 9 DoF sagittal model with 14 Millard muscles",
    ),
    (
        "torque",
        include_str!("../../models/gait9dof_torque.toml"),
        "default, PD torque-driven (hips, knees, ankles, pelvis-tilt residual)",
    ),
    (
        "locked_knee",
        include_str!("../../models/gait9dof_locked_knee.toml"),
        "torque-driven, right knee locked straight (the study's prosthesis)",
    ),
    (
        "transtibial",
        include_str!("../../models/gait9dof_transtibial.toml"),
        "default, right transtibial prosthesis: 11 muscles, passive spring ankle (osim-rl pros)",
    ),
];

/// The file text of built-in model `name`.
pub(crate) fn text(name: &str) -> Option<&'static str> {
    BUILTIN
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, text, _)| *text)
}

/// Names of the built-in models.
pub(crate) fn names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _, _)| *n).collect()
}

/// (name, one-line summary) of every built-in model.
pub(super) fn summaries() -> Vec<(&'static str, &'static str)> {
    BUILTIN.iter().map(|(n, _, s)| (*n, *s)).collect()
}
