//! Reference motions: the gaits a policy imitates, from files or built in, prepared for a model.

pub mod builtin;
pub mod motion;
pub mod shape;

pub use motion::{ReferenceError, ReferenceFrame, ReferenceMotion, ReferenceOptions};
