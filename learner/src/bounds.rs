//! Range checks of config keys: a value that lies outside its range is refused with the key,
//! the value and the range it must lie in, so that no value read from a file reaches a
//! conversion or an allocation that would panic on it (a `Duration` of 1e30 s, a queue of
//! 2⁶⁴ slots).

use std::fmt::Display;
use std::ops::RangeInclusive;

/// A key's value outside its range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key} = {value}: expected {expected}")]
pub struct OutOfRange {
    /// The config key, e.g. `experiment.progress_interval_s`.
    pub key: &'static str,
    /// The value as read.
    pub value: String,
    /// The range it must lie in.
    pub expected: String,
}

/// `value` of `key` must lie in `range` (NaN lies in none).
pub fn within<T: PartialOrd + Display>(
    key: &'static str,
    value: T,
    range: RangeInclusive<T>,
) -> Result<(), OutOfRange> {
    if range.contains(&value) {
        return Ok(());
    }
    Err(OutOfRange {
        key,
        expected: format!("a value in [{}, {}]", range.start(), range.end()),
        value: value.to_string(),
    })
}

/// `value` of `key` must be 0 (the feature is off) or lie in `range`.
pub fn off_or_within(
    key: &'static str,
    value: f64,
    range: RangeInclusive<f64>,
) -> Result<(), OutOfRange> {
    if value == 0.0 || range.contains(&value) {
        return Ok(());
    }
    Err(OutOfRange {
        key,
        expected: format!("0 (off) or a value in [{}, {}]", range.start(), range.end()),
        value: value.to_string(),
    })
}

/// `value` of `key` must be above 0 and at most `max` (NaN and infinities are not).
pub fn positive(key: &'static str, value: f64, max: f64) -> Result<(), OutOfRange> {
    if value > 0.0 && value <= max {
        return Ok(());
    }
    Err(OutOfRange {
        key,
        expected: format!("a value in (0, {max}]"),
        value: value.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_outside_their_range_name_key_value_and_range() {
        assert_eq!(within("a.b", 3_u32, 1..=4), Ok(()));
        let error = within("a.b", 5_u32, 1..=4).unwrap_err();
        assert_eq!(error.to_string(), "a.b = 5: expected a value in [1, 4]");
        assert!(within("x", f64::NAN, 0.0..=1.0).is_err());
        assert_eq!(off_or_within("x", 0.0, 1.0..=2.0), Ok(()));
        let error = off_or_within("x", 0.5, 1.0..=2.0).unwrap_err();
        assert_eq!(error.expected, "0 (off) or a value in [1, 2]");
        assert!(positive("x", 0.0, 1.0).is_err());
        assert!(positive("x", f64::INFINITY, 1e9).is_err());
        assert_eq!(positive("x", 1e-9, 1.0), Ok(()));
    }
}
