//! The colours of a view: one palette per motion (the motion in reds, the reference in greens,
//! right side dark and left side light) and the muscle colour by activation.

use gait_actor::evaluate::animation::{MOTION_COLOURS, REFERENCE_COLOURS};
use sim_core::skeleton::Side;

/// Colours of one motion's figure and curves.
pub struct Palette {
    /// `class` of its figures and curves.
    pub class: &'static str,
    /// Right-side parts.
    pub right: &'static str,
    /// Parts on the midline (pelvis, trunk, head) and the centre of mass.
    pub centre: &'static str,
    /// Left-side parts.
    pub left: &'static str,
    /// Reference curves are dashed.
    pub dashed: bool,
}

impl Palette {
    /// The colour of the parts on `side`.
    pub fn colour(&self, side: Side) -> &'static str {
        match side {
            Side::Right => self.right,
            Side::Centre => self.centre,
            Side::Left => self.left,
        }
    }
}

/// The simulated (or viewed) motion: reds (the animation's colours too).
pub const MOTION: Palette = Palette {
    class: "motion",
    right: MOTION_COLOURS[2],
    centre: MOTION_COLOURS[1],
    left: MOTION_COLOURS[0],
    dashed: false,
};

/// The reference motion: greens.
pub const REFERENCE: Palette = Palette {
    class: "reference",
    right: REFERENCE_COLOURS[2],
    centre: REFERENCE_COLOURS[1],
    left: REFERENCE_COLOURS[0],
    dashed: true,
};

/// Muscle colour at activation `a`: blue (`#0000ff`) at 0 to red (`#ff0000`) at 1, linear in
/// RGB and clamped to [0, 1].
pub fn activation_colour(a: f64) -> String {
    let a = if a.is_finite() {
        a.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let red = (255.0 * a).round() as u8;
    format!("#{red:02x}00{:02x}", 255 - red)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activation_colours_run_from_blue_to_red() {
        assert_eq!(activation_colour(0.0), "#0000ff");
        assert_eq!(activation_colour(1.0), "#ff0000");
        assert_eq!(activation_colour(0.5), "#80007f");
        assert_eq!(activation_colour(2.0), "#ff0000");
        assert_eq!(activation_colour(f64::NAN), "#0000ff");
    }
}
