//! Built-in reference motions, so that training works with no motion file at all: `walk`,
//! `run`, `high_jump` and `repeated_jumps`.
//!
//! Every motion gives the 9 coordinates of the default model ([`COORDINATES`]: pelvis_tilt,
//! pelvis_tx, pelvis_ty and hip/knee/ankle of both legs) as functions of time, in the model's
//! units (rad, m) and signs (OpenSim gait models): hip flexion > 0, knee flexion < 0, ankle
//! dorsiflexion > 0, pelvis_tilt > 0 for a posterior tilt (the front of the pelvis up).
//!
//! The numbers are compact: a few Fourier coefficients per coordinate for the cyclic motions,
//! a few keyframes for the one-off high jump, and closed-form ballistic heights for the jumps.
//! They were authored from published normative data — not from the recordings in
//! `shared/data/gaits`, which are only the check (`sim-core/tests/reference_builtin.rs`). The
//! joint-angle keypoint tables (percent of the cycle → degrees) are the constants
//! `*_KEYPOINTS_DEG` below, with their sources; `scripts/author_reference_motions.py` turns
//! them into the Fourier coefficients (periodic cubic spline through the keypoints, then its
//! discrete Fourier series up to 8 harmonics) and the unit tests of this module check that the
//! coefficients still pass through the keypoints.
//!
//! One correction for the planar model: its pelvis cannot rotate about the vertical, so for
//! the same stride its hips must sweep further than a 3-D subject's. The hip excursion of
//! walking and running is therefore scaled about its mean ([`WALK_HIP_EXCURSION_SCALE`],
//! [`RUN_HIP_EXCURSION_SCALE`]) by the factor at which the default model's stance foot slides
//! least at the motion's speed and period (computed with sim-core's kinematics and checked by
//! `tests/reference_builtin.rs`); shapes and timing stay the literature's.
//!
//! **Honesty note.** The keypoints were read from the published mean curves (and, for the
//! timing of the extrema, the texts) as remembered and cross-checked between sources; they are
//! not a digitisation of the original tables and are good to a few degrees (walking), about
//! 5° (running) and about 10° (jumps). (One independent check: the walking knee is within
//! 2.7° RMS of the published mean knee curve of Schwartz et al. 2008, J Biomech 41:1639.) The
//! pelvis heights and, for the jumps, the pelvis positions are the default model's own: where
//! its feet stand on the ground in each posture, computed with sim-core's kinematics.
//!
//! **Known limits of the kinematics** (printed by `tests/reference_builtin.rs`): the stance foot
//! still slides about 0.27 m/s RMS when walking and 0.46 m/s when running (the literature's
//! timing within the stance does not quite match the model's legs); with the literature's
//! ±2 cm pelvis path the lowest foot point of walking stays within about ±2 cm of the ground
//! (running: −3 cm in stance, up to +7 cm in flight), and the walking swing toe dips about
//! 0.6 cm below the stance foot's level at 83 % of the stride. A simulation started from a
//! reference pose may want to lift the pelvis until no contact sphere is below the ground.
//!
//! **Against the recordings** (cycle-shape RMSE, one phase shift for all joints; see the
//! test): walk vs `subject01_walk_IK` 2.6–6.0° per leg joint, 4.4° mean (knees 6.0° / 5.5°
//! and left ankle 5.1° exceed the 5°); run vs `subject02_running_ik` 5.4–8.3°, 6.8°
//! mean (left ankle 8.3° exceeds 8°); high-jump push-off vs SCONE's jump on this model 6–17°
//! (hip 11.5°, knee 7.6°; ankle 17.1°: the built-in takes off before full extension).

use std::f64::consts::{PI, TAU};

/// The coordinates every built-in motion defines, in the default model's order.
pub const COORDINATES: [&str; 9] = [
    "pelvis_tilt",
    "pelvis_tx",
    "pelvis_ty",
    "hip_flexion_r",
    "knee_angle_r",
    "ankle_angle_r",
    "hip_flexion_l",
    "knee_angle_l",
    "ankle_angle_l",
];

/// Standard gravity, m/s² (the default model's gravity), used by the ballistic flight phases.
pub const GRAVITY_M_PER_S2: f64 = 9.80665;

const DEG: f64 = PI / 180.0;

/// A periodic curve as a Fourier series in the phase φ (cycles):
/// `value(φ) = mean + Σ_k cosine[k-1]·cos(2πkφ) + sine[k-1]·sin(2πkφ)`, k = 1, 2, …
/// Units are the coordinate's (rad or m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourierSeries {
    /// Model coordinate it describes (for a leg: the right side's name).
    pub coordinate: &'static str,
    /// Mean over the cycle (rad or m).
    pub mean: f64,
    /// Cosine coefficients of harmonics 1, 2, … (rad or m).
    pub cosine: &'static [f64],
    /// Sine coefficients of harmonics 1, 2, … (rad or m).
    pub sine: &'static [f64],
}

impl FourierSeries {
    /// Value at phase `phase` (cycles; any real number, the series is periodic), rad or m.
    pub fn value(&self, phase: f64) -> f64 {
        let cos = self.cosine.iter().enumerate().map(|(k, c)| {
            let w = TAU * (k + 1) as f64 * phase;
            c * w.cos()
        });
        let sin = self.sine.iter().enumerate().map(|(k, s)| {
            let w = TAU * (k + 1) as f64 * phase;
            s * w.sin()
        });
        self.mean + cos.sum::<f64>() + sin.sum::<f64>()
    }
}

/// A one-off curve through keyframes, interpolated by a piecewise cubic Hermite curve (C¹)
/// through the keyframes with their `slopes`, or where none are given with the slopes of a
/// monotone cubic (Fritsch–Carlson, as PCHIP: no overshoot between keyframes, zero slope at a
/// keyframe that is a local extremum and at both ends). Outside `[times_s[0], last]` it holds
/// the end value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keyframes {
    /// Model coordinate it describes (for a leg: the right side's name).
    pub coordinate: &'static str,
    /// Keyframe times, s, strictly increasing.
    pub times_s: &'static [f64],
    /// Value at each keyframe, in the unit that `scale` turns into rad or m.
    pub values: &'static [f64],
    /// Slope at each keyframe, in the unit of `values` per second; empty for the monotone
    /// cubic's.
    pub slopes: &'static [f64],
    /// Factor from `values` to the coordinate's unit (π/180 for degrees, 1 for SI).
    pub scale: f64,
}

impl Keyframes {
    /// Value at time `time_s` (s), rad or m.
    pub fn value(&self, time_s: f64) -> f64 {
        let (x, y) = (self.times_s, self.values);
        let n = x.len();
        debug_assert!(n == y.len() && n > 0);
        debug_assert!(self.slopes.is_empty() || self.slopes.len() == n);
        if n == 1 || time_s <= x[0] {
            return self.scale * y[0];
        }
        if time_s >= x[n - 1] {
            return self.scale * y[n - 1];
        }
        let i = x.partition_point(|&v| v <= time_s) - 1;
        let h = x[i + 1] - x[i];
        let s = (time_s - x[i]) / h;
        let (m0, m1) = (
            self.slope_at_keyframe(i) * h,
            self.slope_at_keyframe(i + 1) * h,
        );
        let (s2, s3) = (s * s, s * s * s);
        self.scale
            * ((2.0 * s3 - 3.0 * s2 + 1.0) * y[i]
                + (s3 - 2.0 * s2 + s) * m0
                + (-2.0 * s3 + 3.0 * s2) * y[i + 1]
                + (s3 - s2) * m1)
    }

    /// The curve's slope at keyframe `k`, in the unit of `values` per second: the given one,
    /// or the monotone cubic's (the slopes of Fritsch & Butland 1984 as used by PCHIP; 0 at
    /// both ends and at a local extremum).
    pub fn slope_at_keyframe(&self, k: usize) -> f64 {
        if !self.slopes.is_empty() {
            return self.slopes[k];
        }
        let (x, y) = (self.times_s, self.values);
        if k == 0 || k + 1 >= x.len() {
            return 0.0;
        }
        let (h0, h1) = (x[k] - x[k - 1], x[k + 1] - x[k]);
        let (d0, d1) = ((y[k] - y[k - 1]) / h0, (y[k + 1] - y[k]) / h1);
        if d0 * d1 <= 0.0 {
            return 0.0;
        }
        let (w0, w1) = (2.0 * h1 + h0, h1 + 2.0 * h0);
        (w0 + w1) / (w0 / d0 + w1 / d1)
    }
}

/// Pelvis height of a cyclic jump in place: a ground contact in which the body bounces like a
/// mass on a spring (height `touchdown_height_m − A·sin(π τ / contact_s)`, τ the time since
/// touch-down), then a ballistic flight (`touchdown_height_m + v s − g s²/2`, s the time since
/// take-off, g = [`GRAVITY_M_PER_S2`]). The take-off speed `v = g·flight_s/2` lands the body
/// after `flight_s`, and `A = v·contact_s/π` makes height and vertical speed continuous at
/// touch-down and take-off. Phase 0 is touch-down; the period is `contact_s + flight_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounce {
    /// Pelvis height at touch-down and take-off, m.
    pub touchdown_height_m: f64,
    /// Duration of the ground contact, s.
    pub contact_s: f64,
    /// Duration of the flight, s.
    pub flight_s: f64,
}

impl Bounce {
    /// Vertical take-off (and landing) speed, m/s.
    pub fn take_off_speed_m_per_s(&self) -> f64 {
        GRAVITY_M_PER_S2 * self.flight_s / 2.0
    }

    /// How far the pelvis sinks below `touchdown_height_m` during contact, m.
    pub fn dip_m(&self) -> f64 {
        self.take_off_speed_m_per_s() * self.contact_s / PI
    }

    /// Height at phase `phase` (cycles from touch-down, any real number), m.
    pub fn value(&self, phase: f64) -> f64 {
        let period = self.contact_s + self.flight_s;
        let tau = phase.rem_euclid(1.0) * period;
        if tau < self.contact_s {
            self.touchdown_height_m - self.dip_m() * (PI * tau / self.contact_s).sin()
        } else {
            let s = tau - self.contact_s;
            self.touchdown_height_m + self.take_off_speed_m_per_s() * s
                - 0.5 * GRAVITY_M_PER_S2 * s * s
        }
    }
}

/// How one coordinate of a built-in motion is described.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Curve {
    /// Periodic, in the phase of the motion.
    Fourier(FourierSeries),
    /// Keyframes in time.
    Keyframes(Keyframes),
    /// Pelvis height of a cyclic jump, in the phase of the motion.
    Bounce(Bounce),
}

impl Curve {
    /// The coordinate it describes (for a leg: the right side's name).
    pub fn coordinate(&self) -> &'static str {
        match self {
            Curve::Fourier(f) => f.coordinate,
            Curve::Keyframes(k) => k.coordinate,
            Curve::Bounce(_) => "pelvis_ty",
        }
    }
}

/// A built-in reference motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuiltinMotion {
    /// Name: `walk`, `run`, `high_jump` or `repeated_jumps`.
    pub name: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// Where its numbers come from.
    pub source: &'static str,
    /// Cycle period, s (stride: right foot event to the next one); for a one-off motion its
    /// duration.
    pub period_s: f64,
    /// Mean forward speed, m/s (`pelvis_tx` advances by `speed_m_per_s · t`).
    pub speed_m_per_s: f64,
    /// Whether it repeats with `period_s` (walk, run, repeated jumps) or happens once.
    pub cyclic: bool,
    /// Phase lag of the left leg, cycles: every left coordinate at time t is the right one at
    /// `t − left_phase_offset · period_s` (0.5 for walking and running, 0 for the symmetric
    /// jumps).
    pub left_phase_offset: f64,
    /// How pelvis_tilt, pelvis_tx, pelvis_ty and the right leg's hip, knee and ankle are
    /// described (the left leg follows from `left_phase_offset`). Phase 0 (t = 0) is the event
    /// named in `description`.
    pub curves: &'static [Curve],
}

impl BuiltinMotion {
    /// Value of the named model coordinate at time `time_s` (s): rad for angles, m for
    /// `pelvis_tx` / `pelvis_ty`. `pelvis_tx` includes the progression `speed_m_per_s · t`.
    /// A one-off motion holds its first value before 0 and its last after
    /// [`duration_s`](Self::duration_s). `None` for a coordinate the motion does not define.
    pub fn value(&self, coordinate: &str, time_s: f64) -> Option<f64> {
        let (name, lag) = match coordinate.strip_suffix("_l") {
            Some(stem) => (right_name(stem)?, self.left_phase_offset * self.period_s),
            None => (coordinate, 0.0),
        };
        let curve = self.curves.iter().find(|c| c.coordinate() == name)?;
        let t = if self.cyclic {
            time_s - lag
        } else {
            (time_s - lag).clamp(0.0, self.period_s)
        };
        let phase = t / self.period_s;
        let value = match curve {
            Curve::Fourier(f) => f.value(phase),
            Curve::Keyframes(k) => k.value(t),
            Curve::Bounce(b) => b.value(phase),
        };
        Some(if name == "pelvis_tx" {
            value + self.speed_m_per_s * t
        } else {
            value
        })
    }

    /// The coordinates it defines (the 9 of [`COORDINATES`]).
    pub fn coordinates(&self) -> impl Iterator<Item = &'static str> + '_ {
        COORDINATES
            .iter()
            .copied()
            .filter(|c| self.value(c, 0.0).is_some())
    }

    /// Duration, s: the period of a cyclic motion, the length of a one-off one.
    pub fn duration_s(&self) -> f64 {
        self.period_s
    }
}

/// The right-leg name of a left-leg coordinate stem (`hip_flexion` → `hip_flexion_r`).
fn right_name(stem: &str) -> Option<&'static str> {
    match stem {
        "hip_flexion" => Some("hip_flexion_r"),
        "knee_angle" => Some("knee_angle_r"),
        "ankle_angle" => Some("ankle_angle_r"),
        _ => None,
    }
}

/// Every built-in motion: `walk`, `run`, `high_jump`, `repeated_jumps`.
pub fn builtin_motions() -> &'static [BuiltinMotion] {
    &MOTIONS
}

/// The built-in motion called `name`.
pub fn builtin_motion(name: &str) -> Option<&'static BuiltinMotion> {
    MOTIONS.iter().find(|m| m.name == name)
}

static MOTIONS: [BuiltinMotion; 4] = [WALK, RUN, HIGH_JUMP, REPEATED_JUMPS];

// =============================================================================================
// Walking
// =============================================================================================

/// Walking keypoints, percent of the stride from right heel strike → degrees, columns
/// (percent, hip flexion, knee **flexion** (the model's knee_angle is its negative), ankle
/// dorsiflexion).
///
/// Source: D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley
/// 2009 — the normative sagittal joint angles of natural-cadence walking (the data of Winter
/// 1991, *The Biomechanics and Motor Control of Human Gait: Normal, Elderly and Pathological*,
/// 2nd ed., about 105 steps/min), with the timing of the extrema cross-checked against
/// Kadaba, Ramakrishnan & Wootten 1990, J Orthop Res 8:383–392. Values read from the mean
/// curves, ± a few degrees.
pub const WALK_KEYPOINTS_DEG: &[(&str, &[(f64, f64)])] = &[
    (
        "hip_flexion_r",
        &[
            (0.0, 21.0),
            (5.0, 21.0),
            (10.0, 19.0),
            (15.0, 16.0),
            (20.0, 12.0),
            (25.0, 8.0),
            (30.0, 4.0),
            (35.0, 0.0),
            (40.0, -4.0),
            (45.0, -8.0),
            (50.0, -11.0),
            (54.0, -12.0),
            (58.0, -9.0),
            (62.0, -4.0),
            (66.0, 2.0),
            (70.0, 8.0),
            (75.0, 14.0),
            (80.0, 19.0),
            (85.0, 23.0),
            (88.0, 24.0),
            (92.0, 23.5),
            (96.0, 22.0),
        ],
    ),
    (
        "knee_flexion_r",
        &[
            (0.0, 3.0),
            (4.0, 9.0),
            (8.0, 15.0),
            (12.0, 18.0),
            (15.0, 18.5),
            (18.0, 17.0),
            (22.0, 14.0),
            (26.0, 10.0),
            (30.0, 7.0),
            (35.0, 5.0),
            (40.0, 4.5),
            (44.0, 6.0),
            (48.0, 10.0),
            (52.0, 16.0),
            (56.0, 25.0),
            (60.0, 36.0),
            (64.0, 48.0),
            (68.0, 57.0),
            (72.0, 62.0),
            (75.0, 62.0),
            (78.0, 59.0),
            (82.0, 51.0),
            (86.0, 39.0),
            (90.0, 25.0),
            (94.0, 12.0),
            (97.0, 5.0),
        ],
    ),
    (
        "ankle_angle_r",
        &[
            (0.0, 0.0),
            (3.0, -3.0),
            (6.0, -6.0),
            (9.0, -6.0),
            (12.0, -3.0),
            (16.0, 0.0),
            (20.0, 3.0),
            (25.0, 5.0),
            (30.0, 6.5),
            (35.0, 8.0),
            (40.0, 9.5),
            (45.0, 10.0),
            (48.0, 9.0),
            (52.0, 5.0),
            (56.0, -2.0),
            (60.0, -11.0),
            (63.0, -16.0),
            (66.0, -15.0),
            (70.0, -10.0),
            (74.0, -5.0),
            (78.0, -2.0),
            (82.0, 0.0),
            (86.0, 1.0),
            (90.0, 1.0),
            (95.0, 0.5),
        ],
    ),
];

/// Scale of walking's hip excursion about its mean: the 36° of [`WALK_KEYPOINTS_DEG`] become
/// 44°, at which the default model's stance foot slides least at 1.3 m/s and 1.1 s (about
/// 0.27 m/s RMS remain, from the timing within the stance); 43–45° is also the clinical
/// normative excursion (Kadaba et al. 1990).
pub const WALK_HIP_EXCURSION_SCALE: f64 = 1.23;

/// Pelvis tilt of walking: −2° mean (a slight anterior tilt of the model's pelvis-and-trunk)
/// ± 1.5°, two cycles per stride, most posterior at 15 % and 65 % (loading responses), after
/// Kadaba et al. 1990 (pelvic tilt excursion about 3–4°).
const WALK_PELVIS_TILT: FourierSeries = FourierSeries {
    coordinate: "pelvis_tilt",
    mean: -0.034907,
    cosine: &[0.000000, -0.008090],
    sine: &[0.000000, 0.024899],
};

/// Pelvis height of walking: ± 2 cm, highest at mid-stance (30 % and 80 %), after Winter 2009
/// (vertical COM excursion about 4–5 cm peak to peak). Mean: the default model's standing
/// height in these postures (the lower foot on the ground on average over the stride).
const WALK_PELVIS_TY: FourierSeries = FourierSeries {
    coordinate: "pelvis_ty",
    mean: WALK_PELVIS_HEIGHT_M,
    cosine: &[0.0, -0.016180],
    sine: &[0.0, -0.011756],
};
const WALK_PELVIS_HEIGHT_M: f64 = 0.946;

/// Periodic part of walking's pelvis_tx, m: the forward speed is 1.3 − 0.1·cos(4π(φ − 0.3))
/// m/s (slowest at mid-stance, ± 0.1 m/s).
const WALK_PELVIS_TX: FourierSeries = FourierSeries {
    coordinate: "pelvis_tx",
    mean: 0.000000,
    cosine: &[0.000000, -0.005145],
    sine: &[0.000000, 0.007082],
};

/// Right hip of walking, from [`WALK_KEYPOINTS_DEG`] with [`WALK_HIP_EXCURSION_SCALE`]
/// (`scripts/author_reference_motions.py`).
const WALK_HIP: FourierSeries = FourierSeries {
    coordinate: "hip_flexion_r",
    mean: 0.148824,
    cosine: &[
        0.351694, -0.063885, 0.000931, -0.011671, -0.005432, -0.000777, -0.000350, 0.000082,
    ],
    sine: &[
        -0.049738, -0.038998, 0.020885, -0.005351, 0.007759, 0.001503, 0.002564, -0.000528,
    ],
};

/// Right knee of walking, from [`WALK_KEYPOINTS_DEG`].
const WALK_KNEE: FourierSeries = FourierSeries {
    coordinate: "knee_angle_r",
    mean: -0.414579,
    cosine: &[
        0.022829, 0.243831, 0.041241, 0.024330, 0.011785, 0.004044, 0.004962, 0.002189,
    ],
    sine: &[
        0.389927, -0.106048, -0.061000, -0.008302, -0.007423, -0.004148, -0.002168, -0.000684,
    ],
};

/// Right ankle of walking, from [`WALK_KEYPOINTS_DEG`].
const WALK_ANKLE: FourierSeries = FourierSeries {
    coordinate: "ankle_angle_r",
    mean: -0.001048,
    cosine: &[
        -0.029671, 0.021776, -0.048037, 0.035476, 0.000827, 0.004955, 0.009586, 0.001365,
    ],
    sine: &[
        0.098431, -0.115554, 0.005431, -0.006655, -0.015991, 0.006401, -0.001673, -0.000871,
    ],
};

const WALK: BuiltinMotion = BuiltinMotion {
    name: "walk",
    description: "level walking at 1.3 m/s, stride 1.1 s (109 steps/min); phase 0 is the right \
                  heel strike",
    source: "joint angles: Winter 2009, Biomechanics and Motor Control of Human Movement \
             (natural cadence), timing cross-checked with Kadaba et al. 1990; pelvis: Kadaba \
             et al. 1990 (tilt), Winter 2009 (vertical excursion); values read from the \
             published curves, ± a few degrees; hip excursion scaled to 44° for the planar \
             model's stride",
    period_s: 1.1,
    speed_m_per_s: 1.3,
    cyclic: true,
    left_phase_offset: 0.5,
    curves: &[
        Curve::Fourier(WALK_PELVIS_TILT),
        Curve::Fourier(WALK_PELVIS_TX),
        Curve::Fourier(WALK_PELVIS_TY),
        Curve::Fourier(WALK_HIP),
        Curve::Fourier(WALK_KNEE),
        Curve::Fourier(WALK_ANKLE),
    ],
};

// =============================================================================================
// Running
// =============================================================================================

/// Running keypoints, percent of the stride from right foot contact → degrees, columns as in
/// [`WALK_KEYPOINTS_DEG`] (knee as flexion). Toe-off at about 38 %.
///
/// Source: T. F. Novacheck, "The biomechanics of running", *Gait & Posture* 7 (1998) 77–95,
/// sagittal joint angles of the running condition (stance about 38–40 % of the stride), with
/// the timing of the extrema as its text describes them (hip extension peaks just after
/// toe-off, knee flexion in mid-swing, ankle dorsiflexion in mid-stance, plantarflexion at
/// toe-off). Values read from the mean curves, ± about 5°.
pub const RUN_KEYPOINTS_DEG: &[(&str, &[(f64, f64)])] = &[
    (
        "hip_flexion_r",
        &[
            (0.0, 30.0),
            (5.0, 28.0),
            (10.0, 24.0),
            (15.0, 18.0),
            (20.0, 12.0),
            (25.0, 6.0),
            (30.0, 0.0),
            (35.0, -6.0),
            (40.0, -10.0),
            (44.0, -11.0),
            (48.0, -9.0),
            (52.0, -4.0),
            (56.0, 3.0),
            (60.0, 11.0),
            (65.0, 20.0),
            (70.0, 29.0),
            (75.0, 37.0),
            (80.0, 42.0),
            (84.0, 44.0),
            (88.0, 43.0),
            (92.0, 39.0),
            (96.0, 34.0),
        ],
    ),
    (
        "knee_flexion_r",
        &[
            (0.0, 18.0),
            (5.0, 28.0),
            (10.0, 36.0),
            (15.0, 40.0),
            (18.0, 41.0),
            (22.0, 38.0),
            (26.0, 32.0),
            (30.0, 26.0),
            (34.0, 20.0),
            (38.0, 17.0),
            (42.0, 20.0),
            (46.0, 30.0),
            (50.0, 45.0),
            (55.0, 62.0),
            (60.0, 78.0),
            (65.0, 90.0),
            (70.0, 95.0),
            (73.0, 96.0),
            (76.0, 94.0),
            (80.0, 87.0),
            (84.0, 74.0),
            (88.0, 57.0),
            (92.0, 38.0),
            (96.0, 23.0),
        ],
    ),
    (
        "ankle_angle_r",
        &[
            (0.0, 5.0),
            (4.0, 2.0),
            (8.0, 10.0),
            (12.0, 17.0),
            (16.0, 20.0),
            (20.0, 20.0),
            (24.0, 17.0),
            (28.0, 10.0),
            (32.0, 0.0),
            (36.0, -12.0),
            (40.0, -20.0),
            (43.0, -22.0),
            (46.0, -20.0),
            (50.0, -14.0),
            (55.0, -6.0),
            (60.0, 0.0),
            (65.0, 4.0),
            (70.0, 6.0),
            (75.0, 7.0),
            (80.0, 7.0),
            (85.0, 6.0),
            (90.0, 5.0),
            (95.0, 5.0),
        ],
    ),
];

/// Scale of running's hip excursion about its mean: the 55° of [`RUN_KEYPOINTS_DEG`] become
/// 69°, at which the default model's stance foot slides least at 3.0 m/s and 0.7 s.
pub const RUN_HIP_EXCURSION_SCALE: f64 = 1.26;

/// Pelvis tilt of running: −5° mean (more anterior than walking: the trunk lean is part of the
/// model's pelvis) ± 2°, two cycles per stride, most posterior at 15 % and 65 %, after
/// Novacheck 1998.
const RUN_PELVIS_TILT: FourierSeries = FourierSeries {
    coordinate: "pelvis_tilt",
    mean: -0.087266,
    cosine: &[0.000000, -0.010787],
    sine: &[0.000000, 0.033198],
};

/// Pelvis height of running: ± 3.5 cm (7 cm peak to peak; Cavanagh & Lafortune 1980,
/// Novacheck 1998 give 6–8 cm near 3 m/s), lowest at mid-stance (18 %, 68 %), highest in
/// flight (43 %, 93 %). Mean: the default model's (as for walking).
const RUN_PELVIS_TY: FourierSeries = FourierSeries {
    coordinate: "pelvis_ty",
    mean: RUN_PELVIS_HEIGHT_M,
    cosine: &[0.0, 0.022310],
    sine: &[0.0, -0.026968],
};
const RUN_PELVIS_HEIGHT_M: f64 = 0.924;

/// Periodic part of running's pelvis_tx, m: forward speed 3.0 − 0.15·cos(4π(φ − 0.18)) m/s
/// (slowest at mid-stance).
const RUN_PELVIS_TX: FourierSeries = FourierSeries {
    coordinate: "pelvis_tx",
    mean: 0.000000,
    cosine: &[0.000000, 0.006438],
    sine: &[0.000000, 0.005326],
};

/// Right hip of running, from [`RUN_KEYPOINTS_DEG`] with [`RUN_HIP_EXCURSION_SCALE`].
const RUN_HIP: FourierSeries = FourierSeries {
    coordinate: "hip_flexion_r",
    mean: 0.301122,
    cosine: &[
        0.427019, -0.102655, -0.013446, -0.014841, -0.005336, -0.005788, -0.000824, -0.000373,
    ],
    sine: &[
        -0.346701, 0.012373, -0.005052, 0.016722, 0.004195, 0.002910, 0.002225, -0.000491,
    ],
};

/// Right knee of running, from [`RUN_KEYPOINTS_DEG`].
const RUN_KNEE: FourierSeries = FourierSeries {
    coordinate: "knee_angle_r",
    mean: -0.855720,
    cosine: &[
        0.117488, 0.284506, 0.086840, 0.016711, 0.014997, 0.001341, 0.009871, 0.002505,
    ],
    sine: &[
        0.534135, -0.210266, -0.005495, -0.032506, -0.011241, -0.006238, -0.005874, -0.001704,
    ],
};

/// Right ankle of running, from [`RUN_KEYPOINTS_DEG`].
const RUN_ANKLE: FourierSeries = FourierSeries {
    coordinate: "ankle_angle_r",
    mean: 0.045869,
    cosine: &[
        0.186669, -0.147687, -0.025020, 0.006306, -0.008570, 0.005124, 0.003120, 0.004375,
    ],
    sine: &[
        0.015924, 0.120263, -0.069304, 0.002050, -0.015088, -0.012549, -0.007431, -0.005480,
    ],
};

const RUN: BuiltinMotion = BuiltinMotion {
    name: "run",
    description: "level running at 3.0 m/s, stride 0.7 s (171 steps/min), stance 38 %; phase 0 \
                  is the right foot contact",
    source: "joint angles: Novacheck 1998, The biomechanics of running, Gait & Posture 7:77 \
             (running condition); vertical excursion: Cavanagh & Lafortune 1980, Novacheck \
             1998; values read from the published curves, ± about 5°; hip excursion scaled \
             to 69° for the planar model's stride",
    period_s: 0.7,
    speed_m_per_s: 3.0,
    cyclic: true,
    left_phase_offset: 0.5,
    curves: &[
        Curve::Fourier(RUN_PELVIS_TILT),
        Curve::Fourier(RUN_PELVIS_TX),
        Curve::Fourier(RUN_PELVIS_TY),
        Curve::Fourier(RUN_HIP),
        Curve::Fourier(RUN_KNEE),
        Curve::Fourier(RUN_ANKLE),
    ],
};

// =============================================================================================
// High jump
// =============================================================================================

/// The postures of the high jump, degrees as (pelvis_tilt, hip_flexion, knee_angle,
/// ankle_angle), both legs alike: a countermovement jump from quiet stance. Source: Bobbert &
/// van Ingen Schenau 1988, "Coordination in vertical jumping", J Biomech 21:249–262 (lowest
/// point: knee about 90–100° flexion, hip about 100° flexion relative to the trunk, which leans
/// forward by about 40°, shank about 30° forward with the foot flat; proximal-to-distal
/// extension in the last 0.3 s before take-off, the ankle plantarflexing last). The model's trunk
/// is welded to its pelvis, so the trunk lean is pelvis_tilt. Values approximate, ± about 10°;
/// the feet are kept flat (pelvis_tilt + hip + knee + ankle ≈ 0) until the heels rise in the
/// push-off, and the two push-off postures were chosen, within that range, to keep the model's
/// centre of mass over its toes. The full extension just after take-off (knee −3°, ankle −45°)
/// is SCONE's predictive jump's on this model (`shared/data/gaits/f0914m.FC2.HighJump.D2.sto`:
/// knee −2°, ankle −47° at its take-off); the landing postures are this project's choice.
pub const HIGH_JUMP_POSTURES_DEG: JumpPostures = JumpPostures {
    quiet_stance: [-2.0, 4.5, -5.0, 2.5],
    countermovement: [-15.0, 45.0, -45.0, 15.0],
    push_off: [
        [-38.0, 100.0, -94.0, 32.0],
        [-32.0, 80.0, -80.0, 30.0],
        [-26.0, 48.0, -44.0, 10.0],
        [-6.0, 5.0, -8.0, -35.0],
        [-4.0, 0.0, -3.0, -45.0],
    ],
    landing: [[-5.0, 15.0, -20.0, -25.0], [-5.0, 25.0, -30.0, -15.0]],
};

/// Postures of a one-off jump, degrees as (pelvis_tilt, hip_flexion, knee_angle, ankle_angle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpPostures {
    /// Standing still before the jump.
    pub quiet_stance: [f64; 4],
    /// Halfway down the countermovement.
    pub countermovement: [f64; 4],
    /// The push-off's path: the lowest point, two postures on the way up, extended, and fully
    /// extended (reached in flight).
    pub push_off: [[f64; 4]; 5],
    /// Flexing in flight for the landing: two postures.
    pub landing: [[f64; 4]; 2],
}

/// The high jump's lowest point of the countermovement, s.
pub const HIGH_JUMP_LOWEST_S: f64 = 0.7;
/// Vertical take-off speed of the high jump's centre of mass, m/s (a rise of v₀²/2g = 0.32 m,
/// typical of a countermovement jump without arm swing: Bobbert et al. 1996, Med Sci Sports
/// Exerc 28:1402).
pub const HIGH_JUMP_TAKE_OFF_SPEED_M_PER_S: f64 = 2.5;

// The keyframes below are generated from HIGH_JUMP_POSTURES_DEG by
// `cargo run --release -p sim-core --example author_high_jump` (the push-off's timing and the
// pelvis from the default model's kinematics: see the example's docs).

/// Keyframe times of the joint angles of the high jump, s: quiet stance until 0.2 s,
/// countermovement down to the lowest point at 0.7 s, push-off until take-off at
/// [`HIGH_JUMP_TAKE_OFF_S`], flight until the centre of mass is back at its take-off height
/// (take-off + 2·v₀/g).
pub const HIGH_JUMP_TIMES_S: &[f64] = &[
    0.000000, 0.200000, 0.450000, 0.700000, 0.713984, 0.727968, 0.741952, 0.755936, 0.769920,
    0.783904, 0.797888, 0.811872, 0.825856, 0.839840, 0.853824, 0.867808, 0.881792, 0.895776,
    0.909760, 0.923744, 0.939973, 0.956203, 0.972432, 0.988662, 1.173744, 1.433602,
];
/// The high jump's take-off, s.
pub const HIGH_JUMP_TAKE_OFF_S: f64 = 0.923744;

/// High-jump joint angles, degrees, at [`HIGH_JUMP_TIMES_S`] (the right leg; the left is the
/// same).
pub const HIGH_JUMP_KEYFRAMES_DEG: &[(&str, &[f64])] = &[
    (
        "pelvis_tilt",
        &[
            -2.0000, -2.0000, -15.0000, -38.0000, -37.8836, -37.5389, -36.9726, -36.1923, -35.2087,
            -34.0422, -32.7374, -31.4782, -30.5828, -29.7475, -28.7830, -27.4922, -25.5190,
            -21.7777, -16.5855, -9.8169, -5.4579, -4.3380, -4.0230, -4.0000, -5.0000, -5.0000,
        ],
    ),
    (
        "hip_flexion_r",
        &[
            4.5000, 4.5000, 45.0000, 100.0000, 99.6568, 98.6283, 96.9105, 94.4925, 91.3569,
            87.4819, 82.8516, 77.6764, 72.7443, 67.5145, 61.6124, 54.6840, 46.2851, 36.8167,
            25.9184, 12.6674, 3.6643, 0.8589, 0.0587, 0.0000, 15.0000, 25.0000,
        ],
    ),
    (
        "knee_angle_r",
        &[
            -5.0000, -5.0000, -45.0000, -94.0000, -93.7875, -93.1419, -92.0445, -90.4652, -88.3585,
            -85.6543, -82.2394, -77.9040, -72.5408, -66.2702, -59.1004, -51.0554, -42.3455,
            -34.0177, -25.0672, -14.4325, -6.6900, -3.8773, -3.0604, -3.0000, -20.0000, -30.0000,
        ],
    ),
    (
        "ankle_angle_r",
        &[
            2.5000, 2.5000, 15.0000, 32.0000, 31.9766, 31.9029, 31.7723, 31.5749, 31.2960, 30.9118,
            30.3806, 29.4546, 27.3009, 24.1665, 20.0919, 14.9885, 8.6684, 0.2066, -10.6393,
            -25.0508, -37.4527, -43.1258, -44.8685, -45.0000, -25.0000, -15.0000,
        ],
    ),
];

/// High-jump joint angular velocities, degrees/s, at [`HIGH_JUMP_TIMES_S`] (the right leg).
pub const HIGH_JUMP_SLOPES_DEG_PER_S: &[(&str, &[f64])] = &[
    (
        "pelvis_tilt",
        &[
            0.000, 0.000, -66.444, 0.000, 16.567, 32.651, 48.251, 63.234, 77.207, 89.143, 96.230,
            73.165, 59.192, 62.323, 77.861, 110.308, 200.760, 321.865, 422.925, 548.850, 101.056,
            39.187, 5.592, -0.000, 0.000, 0.000,
        ],
    ),
    (
        "hip_flexion_r",
        &[
            0.000, 0.000, 186.597, 0.000, -49.043, -98.105, -147.702, -198.327, -250.403, -304.028,
            -357.988, -355.940, -357.945, -394.124, -454.060, -542.424, -645.800, -719.366,
            -849.403, -1062.480, -250.470, -99.185, -14.271, 0.000, 53.248, 0.000,
        ],
    ),
    (
        "knee_angle_r",
        &[
            0.000, 0.000, -176.180, 0.000, 30.511, 62.040, 95.273, 131.131, 170.984, 217.075,
            273.599, 349.378, 416.327, 480.541, 544.698, 604.308, 608.370, 605.193, 685.726,
            856.479, 247.601, 100.796, 14.657, -0.000, -55.514, 0.000,
        ],
    ),
    (
        "ankle_angle_r",
        &[
            0.000, 0.000, 57.627, 0.000, -3.406, -7.208, -11.585, -16.813, -23.354, -32.072,
            -44.824, -112.369, -190.852, -257.213, -326.637, -405.112, -520.617, -685.255,
            -878.254, -1231.503, -476.542, -212.068, -31.824, 0.000, 58.305, 0.000,
        ],
    ),
];

const fn high_jump_angle(i: usize) -> Keyframes {
    Keyframes {
        coordinate: HIGH_JUMP_KEYFRAMES_DEG[i].0,
        times_s: HIGH_JUMP_TIMES_S,
        values: HIGH_JUMP_KEYFRAMES_DEG[i].1,
        slopes: HIGH_JUMP_SLOPES_DEG_PER_S[i].1,
        scale: DEG,
    }
}

/// Times of the high jump's pelvis keyframes, s: the joint keyframe times up to take-off, then
/// evenly through the flight.
pub const HIGH_JUMP_PELVIS_TIMES_S: &[f64] = &[
    0.000000, 0.200000, 0.450000, 0.700000, 0.713984, 0.727968, 0.741952, 0.755936, 0.769920,
    0.783904, 0.797888, 0.811872, 0.825856, 0.839840, 0.853824, 0.867808, 0.881792, 0.895776,
    0.909760, 0.923744, 0.928843, 0.933941, 0.939040, 0.944138, 0.949237, 0.954336, 0.959434,
    0.964533, 0.969631, 0.974730, 0.979828, 0.984927, 0.990026, 0.995124, 1.000223, 1.005321,
    1.010420, 1.015518, 1.020617, 1.025716, 1.030814, 1.035913, 1.041011, 1.046110, 1.051209,
    1.056307, 1.061406, 1.066504, 1.071603, 1.076701, 1.081800, 1.086899, 1.091997, 1.097096,
    1.102194, 1.107293, 1.112392, 1.117490, 1.122589, 1.127687, 1.132786, 1.137884, 1.142983,
    1.148082, 1.153180, 1.158279, 1.163377, 1.168476, 1.173574, 1.178673, 1.183772, 1.188870,
    1.193969, 1.199067, 1.204166, 1.209265, 1.214363, 1.219462, 1.224560, 1.229659, 1.234757,
    1.239856, 1.244955, 1.250053, 1.255152, 1.260250, 1.265349, 1.270448, 1.275546, 1.280645,
    1.285743, 1.290842, 1.295940, 1.301039, 1.306138, 1.311236, 1.316335, 1.321433, 1.326532,
    1.331631, 1.336729, 1.341828, 1.346926, 1.352025, 1.357123, 1.362222, 1.367321, 1.372419,
    1.377518, 1.382616, 1.387715, 1.392813, 1.397912, 1.403011, 1.408109, 1.413208, 1.418306,
    1.423405, 1.428504, 1.433602,
];
/// Forward pelvis position of the high jump at [`HIGH_JUMP_PELVIS_TIMES_S`], m: on the ground
/// where the pelvis is when the model's toes stay where they are in quiet stance (the hips move
/// back in the countermovement and forward over the toes in the push-off); in flight where it
/// is when the whole-body centre of mass moves on at its take-off velocity while the legs
/// extend and flex.
pub const HIGH_JUMP_PELVIS_TX_M: &[f64] = &[
    0.000000, 0.000000, -0.084957, -0.121940, -0.121044, -0.118343, -0.113754, -0.107117,
    -0.098188, -0.086646, -0.072119, -0.055626, -0.042570, -0.029476, -0.013771, 0.007284,
    0.037194, 0.063428, 0.088681, 0.119247, 0.130016, 0.136960, 0.141537, 0.145079, 0.148100,
    0.150634, 0.152719, 0.154445, 0.155904, 0.157186, 0.158371, 0.159505, 0.160625, 0.161683,
    0.162655, 0.163546, 0.164359, 0.165098, 0.165769, 0.166375, 0.166921, 0.167410, 0.167848,
    0.168238, 0.168584, 0.168891, 0.169164, 0.169405, 0.169621, 0.169815, 0.169992, 0.170156,
    0.170311, 0.170462, 0.170614, 0.170771, 0.170937, 0.171118, 0.171317, 0.171540, 0.171789,
    0.172070, 0.172388, 0.172746, 0.173149, 0.173600, 0.174105, 0.174667, 0.175291, 0.175948,
    0.176602, 0.177254, 0.177904, 0.178553, 0.179202, 0.179850, 0.180499, 0.181149, 0.181800,
    0.182453, 0.183109, 0.183767, 0.184429, 0.185095, 0.185765, 0.186440, 0.187121, 0.187807,
    0.188500, 0.189199, 0.189906, 0.190621, 0.191344, 0.192075, 0.192815, 0.193566, 0.194326,
    0.195097, 0.195878, 0.196672, 0.197477, 0.198294, 0.199124, 0.199968, 0.200825, 0.201696,
    0.202582, 0.203483, 0.204399, 0.205331, 0.206280, 0.207245, 0.208228, 0.209228, 0.210246,
    0.211283, 0.212340, 0.213415, 0.214511, 0.215627,
];
/// Pelvis height of the high jump at [`HIGH_JUMP_PELVIS_TIMES_S`], m: on the ground the height
/// at which the default model's lowest foot point touches the ground in each posture (its toes
/// where they stand in quiet stance; checked by `tests/reference_builtin.rs`), the centre of
/// mass rising from the lowest point with a vertical acceleration that falls smoothly to −g at
/// take-off; in flight where the centre of mass's ballistic path puts it.
pub const HIGH_JUMP_PELVIS_TY_M: &[f64] = &[
    0.953115, 0.953115, 0.871520, 0.629657, 0.631306, 0.636264, 0.644547, 0.656185, 0.671214,
    0.689674, 0.711609, 0.736947, 0.765116, 0.796137, 0.829934, 0.866281, 0.904772, 0.944819,
    0.987034, 1.031619, 1.047422, 1.061712, 1.074912, 1.087490, 1.099651, 1.111409, 1.122778,
    1.133787, 1.144463, 1.154833, 1.164919, 1.174737, 1.184296, 1.193600, 1.202646, 1.211436,
    1.219968, 1.228242, 1.236257, 1.244014, 1.251510, 1.258746, 1.265722, 1.272435, 1.278886,
    1.285075, 1.291000, 1.296662, 1.302060, 1.307194, 1.312064, 1.316671, 1.321014, 1.325094,
    1.328912, 1.332469, 1.335764, 1.338801, 1.341578, 1.344099, 1.346365, 1.348377, 1.350136,
    1.351646, 1.352906, 1.353921, 1.354691, 1.355218, 1.355506, 1.355545, 1.355327, 1.354852,
    1.354119, 1.353129, 1.351881, 1.350377, 1.348615, 1.346596, 1.344320, 1.341788, 1.338999,
    1.335954, 1.332652, 1.329095, 1.325281, 1.321212, 1.316887, 1.312306, 1.307471, 1.302380,
    1.297035, 1.291436, 1.285582, 1.279474, 1.273112, 1.266497, 1.259629, 1.252507, 1.245133,
    1.237506, 1.229627, 1.221496, 1.213113, 1.204479, 1.195594, 1.186458, 1.177071, 1.167434,
    1.157547, 1.147409, 1.137023, 1.126387, 1.115502, 1.104368, 1.092985, 1.081355, 1.069475,
    1.057348, 1.044974, 1.032351,
];
/// Forward pelvis velocity of the high jump at [`HIGH_JUMP_PELVIS_TIMES_S`], m/s.
pub const HIGH_JUMP_PELVIS_VX_M_PER_S: &[f64] = &[
    0.000000, -0.000014, -0.305865, 0.000023, 0.128069, 0.259212, 0.399003, 0.553191, 0.727661,
    0.927643, 1.153910, 1.023690, 0.899301, 1.001401, 1.276147, 1.783535, 2.163216, 1.757692,
    1.915147, 2.586037, 1.688176, 1.083276, 0.757396, 0.642216, 0.543760, 0.451185, 0.370649,
    0.309357, 0.265753, 0.240198, 0.226004, 0.220076, 0.216212, 0.198936, 0.182501, 0.166901,
    0.152135, 0.138200, 0.125095, 0.112820, 0.101375, 0.090763, 0.080986, 0.072047, 0.063948,
    0.056694, 0.050288, 0.044734, 0.040037, 0.036199, 0.033225, 0.031128, 0.029915, 0.029586,
    0.030142, 0.031582, 0.033903, 0.037103, 0.041177, 0.046121, 0.051927, 0.058589, 0.066101,
    0.074456, 0.083647, 0.093667, 0.104511, 0.116174, 0.128653, 0.128528, 0.128055, 0.127684,
    0.127414, 0.127245, 0.127176, 0.127207, 0.127338, 0.127569, 0.127897, 0.128325, 0.128850,
    0.129472, 0.130191, 0.131006, 0.131917, 0.132924, 0.134025, 0.135220, 0.136509, 0.137891,
    0.139365, 0.140931, 0.142589, 0.144339, 0.146178, 0.148108, 0.150128, 0.152237, 0.154434,
    0.156721, 0.159096, 0.161559, 0.164110, 0.166748, 0.169475, 0.172288, 0.175190, 0.178179,
    0.181255, 0.184419, 0.187672, 0.191013, 0.194442, 0.197961, 0.201569, 0.205267, 0.209057,
    0.212937, 0.216911, 0.220973,
];
/// Vertical pelvis velocity of the high jump at [`HIGH_JUMP_PELVIS_TIMES_S`], m/s.
pub const HIGH_JUMP_PELVIS_VY_M_PER_S: &[f64] = &[
    0.000000, -0.000003, -0.615843, -0.000008, 0.236052, 0.473143, 0.711922, 0.952992, 1.196871,
    1.443867, 1.693742, 1.914147, 2.116274, 2.319364, 2.511619, 2.682291, 2.803773, 2.936633,
    3.102678, 3.269770, 2.938698, 2.680729, 2.513156, 2.425426, 2.345199, 2.267372, 2.193589,
    2.125661, 2.063000, 2.005622, 1.951528, 1.899820, 1.849969, 1.799563, 1.749139, 1.698666,
    1.648116, 1.597469, 1.546710, 1.495829, 1.444820, 1.393682, 1.342419, 1.291038, 1.239549,
    1.187968, 1.136310, 1.084596, 1.032848, 0.981091, 0.929350, 0.877655, 0.826036, 0.774523,
    0.723146, 0.671936, 0.620923, 0.570135, 0.519602, 0.469348, 0.419399, 0.369778, 0.320504,
    0.271595, 0.223065, 0.174925, 0.127183, 0.079843, 0.032903, -0.017491, -0.068002, -0.118500,
    -0.168985, -0.219454, -0.269905, -0.320338, -0.370749, -0.421137, -0.471501, -0.521838,
    -0.572147, -0.622426, -0.672673, -0.722886, -0.773065, -0.823207, -0.873311, -0.923376,
    -0.973399, -1.023380, -1.073317, -1.123210, -1.173056, -1.222855, -1.272606, -1.322308,
    -1.371959, -1.421560, -1.471110, -1.520608, -1.570054, -1.619447, -1.668787, -1.718075,
    -1.767310, -1.816491, -1.865621, -1.914698, -1.963724, -2.012700, -2.061625, -2.110501,
    -2.159330, -2.208112, -2.256849, -2.305542, -2.354194, -2.402806, -2.451381, -2.499872,
];

const HIGH_JUMP: BuiltinMotion = BuiltinMotion {
    name: "high_jump",
    description: "a countermovement high jump from quiet stance: down to the lowest point at \
                  0.7 s, take-off at 0.924 s at 2.5 m/s with the legs still extending, the \
                  centre of mass's ballistic flight back to take-off height at 1.434 s",
    source: "postures: Bobbert & van Ingen Schenau 1988, Coordination in vertical jumping, \
             J Biomech 21:249 (approximate, ± about 10°); take-off speed: Bobbert et al. 1996; \
             push-off timing and pelvis: the default model's feet in place, pushed by a \
             smoothly falling ground force (sim-core/examples/author_high_jump.rs)",
    period_s: 1.433602,
    speed_m_per_s: 0.0,
    cyclic: false,
    left_phase_offset: 0.0,
    curves: &[
        Curve::Keyframes(high_jump_angle(0)),
        Curve::Keyframes(Keyframes {
            coordinate: "pelvis_tx",
            times_s: HIGH_JUMP_PELVIS_TIMES_S,
            values: HIGH_JUMP_PELVIS_TX_M,
            slopes: HIGH_JUMP_PELVIS_VX_M_PER_S,
            scale: 1.0,
        }),
        Curve::Keyframes(Keyframes {
            coordinate: "pelvis_ty",
            times_s: HIGH_JUMP_PELVIS_TIMES_S,
            values: HIGH_JUMP_PELVIS_TY_M,
            slopes: HIGH_JUMP_PELVIS_VY_M_PER_S,
            scale: 1.0,
        }),
        Curve::Keyframes(high_jump_angle(1)),
        Curve::Keyframes(high_jump_angle(2)),
        Curve::Keyframes(high_jump_angle(3)),
    ],
};

// =============================================================================================
// Repeated jumps
// =============================================================================================

/// The bounce of the repeated jumps: contact 0.38 s, flight 0.32 s (period 0.70 s; take-off
/// speed 1.57 m/s, 0.126 m above take-off height at the apex, 0.19 m dip on the ground). The
/// touch-down height is the default model's with its toes on the ground in the touch-down
/// posture of [`REPEATED_JUMPS_KEYPOINTS_DEG`] (sim-core's kinematics).
pub const REPEATED_JUMPS_BOUNCE: Bounce = Bounce {
    touchdown_height_m: 1.0286,
    contact_s: 0.38,
    flight_s: 0.32,
};

/// Repeated-jump keypoints, percent of the cycle from touch-down → degrees (knee as flexion);
/// take-off at 54.3 %, lowest point at 27.1 %. Joint excursions after Bobbert, Huijing & van
/// Ingen Schenau 1987, "Drop jumping. I. The influence of jumping technique on the
/// biomechanics of jumping", Med Sci Sports Exerc 19:332–338 (countermovement-type rebound:
/// knee flexion about 60° at the lowest point, ankles plantarflexed at touch-down and
/// take-off); approximate, ± about 10°. The contact keypoints were then adjusted within that
/// range so that the default model's feet stay on the ground (within about 1 cm) with the
/// pelvis on [`REPEATED_JUMPS_BOUNCE`] (computed with sim-core's kinematics).
pub const REPEATED_JUMPS_KEYPOINTS_DEG: &[(&str, &[(f64, f64)])] = &[
    (
        "pelvis_tilt",
        &[
            (0.0, -4.0),
            (8.0, -13.0),
            (16.0, -19.0),
            (22.0, -22.0),
            (27.1, -23.0),
            (33.0, -22.0),
            (40.0, -18.0),
            (48.0, -12.0),
            (54.3, -4.0),
            (62.0, -2.0),
            (75.0, -2.0),
            (88.0, -3.0),
        ],
    ),
    (
        "hip_flexion_r",
        &[
            (0.0, 8.0),
            (8.0, 32.0),
            (16.0, 47.0),
            (22.0, 53.0),
            (27.1, 55.0),
            (33.0, 53.0),
            (40.0, 44.0),
            (48.0, 29.0),
            (54.3, 8.0),
            (62.0, 2.0),
            (75.0, 2.0),
            (88.0, 5.0),
        ],
    ),
    (
        "knee_flexion_r",
        &[
            (0.0, 12.0),
            (8.0, 43.0),
            (16.0, 56.0),
            (22.0, 61.0),
            (27.1, 62.0),
            (33.0, 60.0),
            (40.0, 53.0),
            (48.0, 38.0),
            (54.3, 12.0),
            (62.0, 8.0),
            (75.0, 8.0),
            (88.0, 10.0),
        ],
    ),
    (
        "ankle_angle_r",
        &[
            (0.0, -22.0),
            (8.0, 0.0),
            (16.0, 14.0),
            (22.0, 20.0),
            (27.1, 21.0),
            (33.0, 19.0),
            (40.0, 13.0),
            (48.0, -2.0),
            (54.3, -22.0),
            (62.0, -32.0),
            (75.0, -30.0),
            (88.0, -25.0),
        ],
    ),
];

/// Forward pelvis position of the repeated jumps, percent of the cycle → m: where the default
/// model's pelvis is when its toes stay in place during the contact in the postures of
/// [`REPEATED_JUMPS_KEYPOINTS_DEG`] (computed with sim-core's kinematics: the hips move back in
/// the crouch); constant in flight.
pub const REPEATED_JUMPS_PELVIS_TX_KEYPOINTS_M: &[(f64, f64)] = &[
    (0.0, 0.0),
    (8.0, -0.002),
    (16.0, -0.037),
    (22.0, -0.045),
    (27.1, -0.052),
    (33.0, -0.052),
    (40.0, -0.031),
    (48.0, -0.003),
    (54.3, 0.0),
    (62.0, 0.0),
    (75.0, 0.0),
    (88.0, 0.0),
];

/// Pelvis tilt of the repeated jumps, from [`REPEATED_JUMPS_KEYPOINTS_DEG`].
const JUMPS_PELVIS_TILT: FourierSeries = FourierSeries {
    coordinate: "pelvis_tilt",
    mean: -0.173472,
    cosine: &[
        0.025815, 0.049741, 0.010997, 0.007087, 0.007055, 0.000148, 0.002474, -0.000253,
    ],
    sine: &[
        -0.189442, 0.019258, -0.014929, 0.003191, -0.008853, 0.003189, -0.002297, 0.001698,
    ],
};

/// Forward pelvis position of the repeated jumps, m: [`REPEATED_JUMPS_PELVIS_TX_KEYPOINTS_M`]
/// as a Fourier series.
const JUMPS_PELVIS_TX: FourierSeries = FourierSeries {
    coordinate: "pelvis_tx",
    mean: -0.013940,
    cosine: &[
        0.004148, 0.013134, -0.002166, 0.001616, -0.000970, -0.001080, -0.000801, -0.000030,
    ],
    sine: &[
        -0.023383, 0.004915, 0.003726, 0.000901, 0.002564, 0.000283, -0.000154, -0.000467,
    ],
};

/// Hips of the repeated jumps, from [`REPEATED_JUMPS_KEYPOINTS_DEG`].
const JUMPS_HIP: FourierSeries = FourierSeries {
    coordinate: "hip_flexion_r",
    mean: 0.399461,
    cosine: &[
        -0.062543, -0.115109, -0.034942, -0.021387, -0.018574, -0.000118, -0.006014, 0.000585,
    ],
    sine: &[
        0.488847, -0.045692, 0.046687, -0.008955, 0.021398, -0.008345, 0.005970, -0.004065,
    ],
};

/// Knees of the repeated jumps, from [`REPEATED_JUMPS_KEYPOINTS_DEG`].
const JUMPS_KNEE: FourierSeries = FourierSeries {
    coordinate: "knee_angle_r",
    mean: -0.518689,
    cosine: &[
        0.068547, 0.121043, 0.046131, 0.032608, 0.025862, 0.003424, 0.010186, -0.000915,
    ],
    sine: &[
        -0.519508, 0.033468, -0.079076, 0.013202, -0.037157, 0.011272, -0.007765, 0.006560,
    ],
};

/// Ankles of the repeated jumps, from [`REPEATED_JUMPS_KEYPOINTS_DEG`].
const JUMPS_ANKLE: FourierSeries = FourierSeries {
    coordinate: "ankle_angle_r",
    mean: -0.156642,
    cosine: &[
        -0.051509, -0.089907, -0.048320, -0.015096, -0.012927, -0.003596, -0.004836, 0.000195,
    ],
    sine: &[
        0.477889, -0.062373, 0.046941, -0.008215, 0.016797, -0.003069, 0.002768, -0.002800,
    ],
};

const REPEATED_JUMPS: BuiltinMotion = BuiltinMotion {
    name: "repeated_jumps",
    description: "repeated two-legged jumps in place: contact 0.38 s, flight 0.32 s, period \
                  0.70 s; phase 0 is the touch-down",
    source: "joint angles: Bobbert, Huijing & van Ingen Schenau 1987, Drop jumping I, Med Sci \
             Sports Exerc 19:332 (approximate, ± about 10°); pelvis height: a spring-mass \
             bounce with a ballistic flight",
    period_s: 0.70,
    speed_m_per_s: 0.0,
    cyclic: true,
    left_phase_offset: 0.0,
    curves: &[
        Curve::Fourier(JUMPS_PELVIS_TILT),
        Curve::Fourier(JUMPS_PELVIS_TX),
        Curve::Bounce(REPEATED_JUMPS_BOUNCE),
        Curve::Fourier(JUMPS_HIP),
        Curve::Fourier(JUMPS_KNEE),
        Curve::Fourier(JUMPS_ANKLE),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_motion_is_found_by_name_and_defines_the_nine_coordinates() {
        for name in ["walk", "run", "high_jump", "repeated_jumps"] {
            let motion = builtin_motion(name).unwrap();
            assert_eq!(motion.coordinates().collect::<Vec<_>>(), COORDINATES);
            assert!(motion.value("lumbar_extension", 0.0).is_none());
            assert!(motion.value("pelvis_l", 0.0).is_none());
        }
        assert!(builtin_motion("moonwalk").is_none());
        assert_eq!(builtin_motions().len(), 4);
    }

    /// The series of `coordinate` in `motion`, and its value at a percent of the cycle, deg.
    fn series_deg(motion: &BuiltinMotion, coordinate: &str, percent: f64) -> f64 {
        let c = if coordinate == "knee_flexion_r" {
            "knee_angle_r"
        } else {
            coordinate
        };
        let sign = if coordinate == "knee_flexion_r" {
            -1.0
        } else {
            1.0
        };
        sign * motion.value(c, percent / 100.0 * motion.period_s).unwrap() / DEG
    }

    /// The Fourier coefficients still pass through the keypoints they were derived from
    /// (within the spline-and-truncation error of the derivation, ≤ 1.2°), the hips after
    /// their excursion scale.
    #[test]
    fn fourier_series_pass_through_their_keypoints() {
        for (name, table, hip_scale) in [
            ("walk", WALK_KEYPOINTS_DEG, WALK_HIP_EXCURSION_SCALE),
            ("run", RUN_KEYPOINTS_DEG, RUN_HIP_EXCURSION_SCALE),
            ("repeated_jumps", REPEATED_JUMPS_KEYPOINTS_DEG, 1.0),
        ] {
            let motion = builtin_motion(name).unwrap();
            for (coordinate, points) in table {
                let mean = (0..1000)
                    .map(|i| series_deg(motion, coordinate, i as f64 / 10.0))
                    .sum::<f64>()
                    / 1000.0;
                let scale = if coordinate.starts_with("hip") {
                    hip_scale
                } else {
                    1.0
                };
                for &(percent, value) in *points {
                    let expected = mean + scale * (value - mean);
                    let got = series_deg(motion, coordinate, percent);
                    assert!(
                        (got - expected).abs() < 1.2 * scale,
                        "{name} {coordinate} at {percent} %: {got:.2}° vs {expected:.2}°"
                    );
                }
            }
        }
        let jumps = builtin_motion("repeated_jumps").unwrap();
        for &(percent, x) in REPEATED_JUMPS_PELVIS_TX_KEYPOINTS_M {
            let got = jumps
                .value("pelvis_tx", percent / 100.0 * jumps.period_s)
                .unwrap();
            assert!(
                (got - x).abs() < 1e-3,
                "pelvis_tx at {percent} %: {got} vs {x}"
            );
        }
    }

    #[test]
    fn the_high_jump_passes_through_its_keyframes_and_holds_after_its_end() {
        let jump = builtin_motion("high_jump").unwrap();
        for (coordinate, values) in HIGH_JUMP_KEYFRAMES_DEG {
            for (&t, &v) in HIGH_JUMP_TIMES_S.iter().zip(*values) {
                let got = jump.value(coordinate, t).unwrap();
                assert!((got - v * DEG).abs() < 1e-12, "{coordinate} at {t} s");
            }
        }
        for (i, &t) in HIGH_JUMP_PELVIS_TIMES_S.iter().enumerate() {
            assert!((jump.value("pelvis_tx", t).unwrap() - HIGH_JUMP_PELVIS_TX_M[i]).abs() < 1e-12);
            assert!((jump.value("pelvis_ty", t).unwrap() - HIGH_JUMP_PELVIS_TY_M[i]).abs() < 1e-12);
        }
        // The keyframes' slopes are the curves' velocities.
        let h = 1e-7;
        for (k, &t) in HIGH_JUMP_PELVIS_TIMES_S.iter().enumerate().skip(1) {
            let vy =
                (jump.value("pelvis_ty", t).unwrap() - jump.value("pelvis_ty", t - h).unwrap()) / h;
            assert!(
                (vy - HIGH_JUMP_PELVIS_VY_M_PER_S[k]).abs() < 1e-4,
                "{vy} at {t} s"
            );
        }
        let end = jump.duration_s();
        for c in COORDINATES {
            assert_eq!(jump.value(c, end + 1.0), jump.value(c, end), "{c}");
            assert_eq!(jump.value(c, -1.0), jump.value(c, 0.0), "{c}");
        }
        assert_eq!(
            *HIGH_JUMP_TIMES_S.last().unwrap(),
            end,
            "the last keyframe is the end"
        );
        let landing =
            HIGH_JUMP_TAKE_OFF_S + 2.0 * HIGH_JUMP_TAKE_OFF_SPEED_M_PER_S / GRAVITY_M_PER_S2;
        assert!((landing - end).abs() < 0.005, "{landing}");
    }

    #[test]
    fn monotone_keyframes_do_not_overshoot() {
        let k = Keyframes {
            coordinate: "x",
            times_s: &[0.0, 1.0, 1.1, 3.0],
            values: &[0.0, 1.0, 5.0, 5.0],
            slopes: &[],
            scale: 1.0,
        };
        let mut last = f64::NEG_INFINITY;
        for i in 0..=300 {
            let v = k.value(i as f64 * 0.01);
            assert!(v >= last - 1e-12 && v <= 5.0 + 1e-12, "{v}");
            last = v;
        }
    }

    #[test]
    fn a_bounce_is_continuous_and_ballistic() {
        let b = REPEATED_JUMPS_BOUNCE;
        let period = b.contact_s + b.flight_s;
        let y = |t: f64| b.value(t / period);
        let h = 1e-6;
        for t in [0.0, b.contact_s] {
            assert!((y(t + h) - y(t - h)).abs() < 1e-5);
            let v_before = (y(t - h) - y(t - 2.0 * h)) / h;
            let v_after = (y(t + 2.0 * h) - y(t + h)) / h;
            assert!((v_before - v_after).abs() < 1e-3, "{v_before} {v_after}");
        }
        let t = b.contact_s + b.flight_s / 2.0;
        let apex =
            b.touchdown_height_m + b.take_off_speed_m_per_s().powi(2) / (2.0 * GRAVITY_M_PER_S2);
        assert!((y(t) - apex).abs() < 1e-12);
        assert!((y(b.contact_s / 2.0) - (b.touchdown_height_m - b.dip_m())).abs() < 1e-12);
    }
}
