//! Reference motions: the gaits a policy imitates, from files or built in.

pub mod builtin;
pub mod shape;
