//! The ranges of `gait`'s numeric flags, as clap value parsers: a value outside its range is
//! refused before the command runs, with clap's message naming the flag, the value and the
//! range (`invalid value 'inf' for '--watch <SECONDS>': expected a number in [0.1, 86400]`),
//! so that no flag reaches a conversion that panics (a `Duration` of infinite seconds) or a
//! loop that never ends.

use clap::builder::{RangedU64ValueParser, TypedValueParser};

/// A number in `[min, max]`.
pub(crate) fn number_in(
    min: f64,
    max: f64,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |text| {
        let value = parse(text)?;
        if (min..=max).contains(&value) {
            Ok(value)
        } else {
            Err(format!("expected a number in [{min}, {max}]"))
        }
    }
}

/// A number in `(0, max]`.
pub(crate) fn positive_up_to(
    max: f64,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |text| {
        let value = parse(text)?;
        if value > 0.0 && value <= max {
            Ok(value)
        } else {
            Err(format!("expected a number in (0, {max}]"))
        }
    }
}

/// A number in `(min, max]`.
pub(crate) fn above(
    min: f64,
    max: f64,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |text| {
        let value = parse(text)?;
        if value > min && value <= max {
            Ok(value)
        } else {
            Err(format!("expected a number in ({min}, {max}]"))
        }
    }
}

/// A finite number (a time within a motion, s).
pub(crate) fn finite(text: &str) -> Result<f64, String> {
    let value = parse(text)?;
    if value.is_finite() {
        Ok(value)
    } else {
        Err("expected a finite number".into())
    }
}

/// A count in `min..=max`.
pub(crate) fn count(min: u64, max: u64) -> impl TypedValueParser<Value = usize> {
    RangedU64ValueParser::<usize>::new().range(min..=max)
}

fn parse(text: &str) -> Result<f64, String> {
    text.trim()
        .parse()
        .map_err(|_| format!("'{text}' is not a number"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_outside_their_range_are_refused() {
        let watch = number_in(0.1, 86_400.0);
        assert_eq!(watch("2"), Ok(2.0));
        for bad in ["inf", "NaN", "0", "1e30", "-1", "x"] {
            assert!(watch(bad).is_err(), "{bad}");
        }
        assert!(positive_up_to(1.0)("0").is_err());
        assert_eq!(positive_up_to(1.0)("1"), Ok(1.0));
        assert!(above(1.0, 10.0)("1").is_err());
        assert!(finite("-inf").is_err());
        assert_eq!(finite("-3.5"), Ok(-3.5));
    }
}
