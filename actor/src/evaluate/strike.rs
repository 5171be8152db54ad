//! A foot's touch-downs from its vertical ground reaction force, with hysteresis: it leaves
//! the ground below [`STRIKE_OFF`] of body weight and strikes when it rises above
//! [`STRIKE_ON`] after at least [`MIN_SWING_S`] in the air. The one rule of `gait eval`'s
//! cadence, steps and jumps and of `gait report`'s gait cycles.

/// Foot contact force that counts as a strike, share of body weight.
pub const STRIKE_ON: f64 = 0.10;
/// Foot contact force below which a foot is in the air again, share of body weight.
pub const STRIKE_OFF: f64 = 0.02;
/// Shortest time in the air that makes the next touch-down a step, s: contact chatter and
/// bounces of a two-sphere foot last milliseconds, a swing of walking or running about 0.4 s.
/// Also the shortest flight of both feet that counts as a jump.
pub const MIN_SWING_S: f64 = 0.1;

/// One foot's contact state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrikeDetector {
    on_ground: bool,
    /// When it last left the ground, s.
    lifted_at_s: f64,
}

impl StrikeDetector {
    /// A foot whose vertical force at the start is `force_n`: on the ground when that is above
    /// [`STRIKE_OFF`] of `weight_n` (its first touch-down then counts as a strike only after a
    /// swing).
    pub fn new(force_n: f64, weight_n: f64) -> Self {
        Self {
            on_ground: force_n > STRIKE_OFF * weight_n,
            lifted_at_s: f64::NEG_INFINITY,
        }
    }

    /// The foot's force `force_n` at `time_s`: whether it struck the ground then.
    pub fn update(&mut self, force_n: f64, weight_n: f64, time_s: f64) -> bool {
        if !self.on_ground && force_n > STRIKE_ON * weight_n {
            self.on_ground = true;
            return time_s - self.lifted_at_s >= MIN_SWING_S;
        }
        if self.on_ground && force_n < STRIKE_OFF * weight_n {
            self.on_ground = false;
            self.lifted_at_s = time_s;
        }
        false
    }

    /// Whether the foot is on the ground.
    pub fn on_ground(&self) -> bool {
        self.on_ground
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_strike_needs_a_swing_and_chatter_is_not_one() {
        let weight = 100.0;
        let mut foot = StrikeDetector::new(50.0, weight);
        assert!(foot.on_ground());
        // Chatter: off for 0.03 s, back on.
        assert!(!foot.update(1.0, weight, 0.10));
        assert!(!foot.update(20.0, weight, 0.13));
        // A swing of 0.4 s, then down: a strike, once.
        assert!(!foot.update(1.0, weight, 0.50));
        assert!(
            !foot.update(5.0, weight, 0.70),
            "5 % is not yet a touch-down"
        );
        assert!(foot.update(30.0, weight, 0.90));
        assert!(!foot.update(30.0, weight, 0.91));
    }
}
