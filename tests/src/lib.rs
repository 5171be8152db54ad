//! Cross-crate integration tests of gait-rl live in `tests/`; this library is empty.
