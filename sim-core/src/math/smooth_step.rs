//! Simbody's C2-continuous step, used by OpenSim's `CoordinateLimitForce`.

/// Smooth unit step `10x³ − 15x⁴ + 6x⁵` of `x` clamped to [0, 1].
///
/// Zero value, slope and curvature at both ends. Source: Simbody `SimTK::stepUp`
/// (`SimTKcommon/Scalar.h`), which `SimTK::Function::Step` evaluates.
pub fn smooth_step(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    }
}

/// `SimTK::Function::Step(y0, y1, x0, x1)`: `y0` for `x ≤ x0`, `y1` for `x ≥ x1` and a
/// [`smooth_step`] in between. `x0 == x1` gives a sharp step at `x0`.
pub fn step_between(y0: f64, y1: f64, x0: f64, x1: f64, x: f64) -> f64 {
    let width = x1 - x0;
    let unit = if width == 0.0 {
        if x < x0 { 0.0 } else { 1.0 }
    } else {
        smooth_step((x - x0) / width)
    };
    y0 + (y1 - y0) * unit
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_has_flat_ends_and_unit_rise() {
        assert_eq!(smooth_step(-1.0), 0.0);
        assert_eq!(smooth_step(2.0), 1.0);
        assert!((smooth_step(0.5) - 0.5).abs() < 1e-15);
        // Slope at the ends is zero: a tiny step away changes the value by O(h³).
        assert!(smooth_step(1e-3) < 1e-8);
        assert!(1.0 - smooth_step(1.0 - 1e-3) < 1e-8);
    }

    #[test]
    fn step_between_maps_both_directions() {
        assert_eq!(step_between(5.0, 0.0, 1.0, 2.0, 0.0), 5.0);
        assert_eq!(step_between(5.0, 0.0, 1.0, 2.0, 3.0), 0.0);
        assert!((step_between(5.0, 0.0, 1.0, 2.0, 1.5) - 2.5).abs() < 1e-12);
    }
}
