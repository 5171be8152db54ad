//! Authors the built-in high jump's keyframes (`sim_core::task::reference::builtin`): prints the
//! constants `HIGH_JUMP_TIMES_S`, `HIGH_JUMP_KEYFRAMES_DEG`, `HIGH_JUMP_PELVIS_TIMES_S`,
//! `HIGH_JUMP_PELVIS_TX_M`, `HIGH_JUMP_PELVIS_TY_M` and `HIGH_JUMP_PELVIS_END_SPEED_M_PER_S`
//! from the jump's postures (`HIGH_JUMP_POSTURES_DEG`) and the default model's kinematics, so
//! that the motion is one the ground forces can produce (Newton's second law for the whole
//! body; `gait analyze inverse-dynamics` prints what is left over as root residuals).
//!
//! `cargo run --release -p sim-core --example author_high_jump`
//!
//! * The push-off follows the postures' path (a monotone cubic through them in a path parameter
//!   s, 0 at the lowest point of the countermovement, 1 at the extended posture) with the toe
//!   spheres where they stand in quiet stance; the pelvis is where the lowest foot point touches
//!   the ground.
//! * Its timing gives the whole-body centre of mass a smooth vertical push: an acceleration
//!   a(τ) = a₀ − (a₀ + g)(τ/D)⁸ from the lowest point (τ = 0) to take-off (τ = D), so the
//!   ground force falls to zero at take-off, reaching the take-off speed v₀ at the take-off
//!   posture (s = [`TAKE_OFF_S`]). D and a₀ follow from v₀ and the height the centre of mass
//!   rises along the path; s(τ) inverts that height.
//! * Take-off comes before full extension, as in SCONE's predictive jump on this model: the
//!   joints go on extending in the first 0.1 s of flight, then flex for the landing.
//! * In flight the centre of mass moves on ballistically from its take-off position and
//!   velocity, whatever the legs do; the pelvis is wherever that puts it.

mod common;

use common::{
    Body, TOES, bisect, derivative, keyframes, print_column, print_joint_table, velocity_within,
};
use sim_core::task::reference::builtin::{
    GRAVITY_M_PER_S2, HIGH_JUMP_LOWEST_S, HIGH_JUMP_POSTURES_DEG, HIGH_JUMP_TAKE_OFF_SPEED_M_PER_S,
    Keyframes,
};

/// Path parameter of the take-off posture.
const TAKE_OFF_S: f64 = 0.93;
/// Exponent of the push-off's fall of acceleration.
const ACCELERATION_EXPONENT: f64 = 8.0;
/// Samples of the push-off (keyframes from the lowest point to take-off).
const PUSH_OFF_SAMPLES: usize = 16;
/// Path parameter of each posture of `HIGH_JUMP_POSTURES_DEG` (lowest point, two in the
/// push-off, extended, fully extended).
const PATH_S: [f64; 5] = [0.0, 0.4, 0.7333, 1.0, 1.15];
/// Samples of the extension after take-off: the joints go on along the path at their take-off
/// speed, slowing uniformly to rest at the fully extended posture (s = 1.15).
const EXTENSION_SAMPLES: usize = 4;
/// Time after take-off of the first landing posture, s (the second is at the flight's end).
const LANDING_PREPARATION_S: f64 = 0.25;
/// Pelvis keyframes in flight, evenly spaced (about one per 5 ms, so that the centre of mass
/// stays within 0.25 m/s² of −g while the legs extend fast; an even number
/// puts one at the centre of mass's apex).
const FLIGHT_SAMPLES: usize = 100;

/// Pelvis and centre of mass in the world, m.
struct Placed {
    pelvis_x: f64,
    pelvis_y: f64,
    com_x: f64,
    com_y: f64,
}

/// The push-off path's postures and the pelvis on it: the postures of `HIGH_JUMP_POSTURES_DEG`
/// as a curve in s, and where the pelvis is with the toes planted.
struct PushOffPath {
    body: Body,
    path: Vec<Keyframes>,
    quiet_toe_x: f64,
}

impl PushOffPath {
    fn new() -> Self {
        let body = Body::new();
        let path = (0..4)
            .map(|j| {
                let values: Vec<f64> = HIGH_JUMP_POSTURES_DEG
                    .push_off
                    .iter()
                    .map(|posture| posture[j])
                    .collect();
                keyframes(&PATH_S, &values, &[])
            })
            .collect();
        let quiet_toe_x = body.pose(HIGH_JUMP_POSTURES_DEG.quiet_stance).foot_x[TOES];
        Self {
            body,
            path,
            quiet_toe_x,
        }
    }

    fn posture(&self, s: f64) -> [f64; 4] {
        [0, 1, 2, 3].map(|j| self.path[j].value(s))
    }

    /// Pelvis and centre of mass with the toes where they stand in quiet stance.
    fn planted(&self, posture: [f64; 4]) -> Placed {
        let pose = self.body.pose(posture);
        let (pelvis_x, pelvis_y) = (self.quiet_toe_x - pose.foot_x[TOES], -pose.lowest);
        Placed {
            pelvis_x,
            pelvis_y,
            com_x: pelvis_x + pose.com_x,
            com_y: pelvis_y + pose.com_y,
        }
    }

    /// Height of the centre of mass at the path parameter s, feet planted, m.
    fn height(&self, s: f64) -> f64 {
        self.planted(self.posture(s)).com_y
    }
}

/// The push-off's duration D, s, for the path's rise `rise`, m: a(τ) = a₀ − (a₀ + g)(τ/D)^p
/// reaches v₀ at D when a₀ = (v₀/D + g/(p+1)) / (1 − 1/(p+1)); returns D and the lift
/// y(τ), m, as a function of τ.
fn push_off_timing(rise: f64) -> (f64, f64, impl Fn(f64) -> f64) {
    let (g, v0, p) = (
        GRAVITY_M_PER_S2,
        HIGH_JUMP_TAKE_OFF_SPEED_M_PER_S,
        ACCELERATION_EXPONENT,
    );
    let start_acceleration = move |d: f64| (v0 / d + g / (p + 1.0)) / (1.0 - 1.0 / (p + 1.0));
    let lift = move |tau: f64, d: f64| {
        let a0 = start_acceleration(d);
        a0 * tau * tau / 2.0 - (a0 + g) * tau.powf(p + 2.0) / ((p + 1.0) * (p + 2.0) * d.powf(p))
    };
    let d = bisect(0.05, 1.0, |d| lift(d, d) > rise);
    (d, start_acceleration(d), move |tau| lift(tau, d))
}

/// A joint keyframe: time, s, posture, degrees, and the joints' angular velocities there,
/// degrees/s, where the path's timing gives them (else the monotone cubic's).
type JointKeyframe = (f64, [f64; 4], Option<[f64; 4]>);

/// Joint keyframes of the whole jump and the take-off time, s.
fn joint_keyframes(path: &PushOffPath) -> (Vec<JointKeyframe>, f64) {
    let postures = HIGH_JUMP_POSTURES_DEG;
    let bottom = path.height(0.0);
    let rise = path.height(TAKE_OFF_S) - bottom;
    for k in 1..=200 {
        let (a, b) = (
            TAKE_OFF_S * (k - 1) as f64 / 200.0,
            TAKE_OFF_S * k as f64 / 200.0,
        );
        assert!(
            path.height(b) > path.height(a),
            "the path's height falls at s = {b}"
        );
    }
    // The joints' velocities at path parameter s moving at rate ṡ.
    let velocities =
        |s: f64, rate: f64| [0, 1, 2, 3].map(|j| derivative(|s| path.posture(s)[j], s) * rate);
    let (push_off, start_acceleration, lift) = push_off_timing(rise);
    let take_off = HIGH_JUMP_LOWEST_S + push_off;
    let samples = (1..=PUSH_OFF_SAMPLES).map(|k| {
        let tau = push_off * k as f64 / PUSH_OFF_SAMPLES as f64;
        let s = bisect(0.0, TAKE_OFF_S, |s| path.height(s) > bottom + lift(tau));
        let rate = derivative(&lift, tau) / derivative(|s| path.height(s), s);
        (
            HIGH_JUMP_LOWEST_S + tau,
            path.posture(s),
            Some(velocities(s, rate)),
        )
    });
    // After take-off the path goes on from s_to at its take-off rate ṡ₀ = v₀ / (dh/ds),
    // slowing uniformly to rest at full extension: s = s_to + ṡ₀τ − ṡ₀²τ²/(4Δs) until
    // τ = 2Δs/ṡ₀.
    let take_off_rate =
        HIGH_JUMP_TAKE_OFF_SPEED_M_PER_S / derivative(|s| path.height(s), TAKE_OFF_S);
    let extension = PATH_S[4] - TAKE_OFF_S;
    let extension_s = 2.0 * extension / take_off_rate;
    let flight_end = take_off + 2.0 * HIGH_JUMP_TAKE_OFF_SPEED_M_PER_S / GRAVITY_M_PER_S2;
    let flight = (1..=EXTENSION_SAMPLES)
        .map(|k| {
            let tau = extension_s * k as f64 / EXTENSION_SAMPLES as f64;
            let s = TAKE_OFF_S + take_off_rate * tau
                - take_off_rate * take_off_rate * tau * tau / (4.0 * extension);
            let rate = take_off_rate - take_off_rate * take_off_rate * tau / (2.0 * extension);
            (take_off + tau, path.posture(s), Some(velocities(s, rate)))
        })
        .chain([
            (take_off + LANDING_PREPARATION_S, postures.landing[0], None),
            (flight_end, postures.landing[1], Some([0.0; 4])),
        ]);
    println!(
        "// push-off {push_off:.4} s from {bottom:.4} m, rising {rise:.4} m; start acceleration \
         {start_acceleration:.2} m/s²; take-off {take_off:.6} s; fully extended \
         {extension_s:.3} s later; flight ends {flight_end:.6} s"
    );
    let at_rest = Some([0.0; 4]);
    let early = [
        (0.0, postures.quiet_stance, at_rest),
        (0.2, postures.quiet_stance, at_rest),
        (0.45, postures.countermovement, None),
        (HIGH_JUMP_LOWEST_S, postures.push_off[0], at_rest),
    ];
    (
        early.into_iter().chain(samples).chain(flight).collect(),
        take_off,
    )
}

/// Every joint keyframe's angular velocities, degrees/s: the path's where it gives them, the
/// monotone cubic's elsewhere.
fn joint_slopes(joints: &[JointKeyframe]) -> Vec<[f64; 4]> {
    let times: Vec<f64> = joints.iter().map(|j| j.0).collect();
    let monotone: Vec<Keyframes> = (0..4)
        .map(|j| {
            keyframes(
                &times,
                &joints.iter().map(|k| k.1[j]).collect::<Vec<_>>(),
                &[],
            )
        })
        .collect();
    joints
        .iter()
        .enumerate()
        .map(|(k, joint)| {
            joint
                .2
                .unwrap_or_else(|| [0, 1, 2, 3].map(|j| monotone[j].slope_at_keyframe(k)))
        })
        .collect()
}

fn main() {
    let path = PushOffPath::new();
    let (joints, take_off) = joint_keyframes(&path);
    let slopes = joint_slopes(&joints);
    let times: Vec<f64> = joints.iter().map(|j| j.0).collect();
    let curves: Vec<Keyframes> = (0..4)
        .map(|j| {
            keyframes(
                &times,
                &joints.iter().map(|k| k.1[j]).collect::<Vec<_>>(),
                &slopes.iter().map(|v| v[j]).collect::<Vec<_>>(),
            )
        })
        .collect();
    let posture_at = |t: f64| -> [f64; 4] { [0, 1, 2, 3].map(|j| curves[j].value(t)) };
    // The centre of mass takes off where the planted feet leave it, at the velocity they give.
    let com_at = |t: f64| {
        let placed = path.planted(posture_at(t));
        (placed.com_x, placed.com_y)
    };
    let h = 1e-5;
    let ((x0, y0), (x1, y1)) = (com_at(take_off), com_at(take_off - h));
    let (com_vx, com_vy) = ((x0 - x1) / h, (y0 - y1) / h);
    // The pelvis: on the ground where the planted feet put it, in flight where the centre of
    // mass's ballistic path does, whatever the legs do.
    let pelvis_at = |t: f64| -> (f64, f64) {
        if t <= take_off {
            let placed = path.planted(posture_at(t));
            return (placed.pelvis_x, placed.pelvis_y);
        }
        let tau = t - take_off;
        let pose = path.body.pose(posture_at(t));
        (
            x0 + com_vx * tau - pose.com_x,
            y0 + com_vy * tau - 0.5 * GRAVITY_M_PER_S2 * tau * tau - pose.com_y,
        )
    };
    let flight_end = *times.last().expect("keyframes");
    let pelvis_times: Vec<f64> = times
        .iter()
        .copied()
        .filter(|&t| t <= take_off + 1e-9)
        .chain(
            (1..=FLIGHT_SAMPLES)
                .map(|k| take_off + (flight_end - take_off) * k as f64 / FLIGHT_SAMPLES as f64),
        )
        .collect();
    let pelvis: Vec<PelvisKeyframe> = pelvis_times
        .iter()
        .map(|&t| {
            let (x, y) = pelvis_at(t);
            // One-sided at the ends (the curve holds outside them), central elsewhere.
            let vx = velocity_within(|t| pelvis_at(t).0, t, 0.0, flight_end);
            let vy = velocity_within(|t| pelvis_at(t).1, t, 0.0, flight_end);
            (t, [x, y], [vx, vy])
        })
        .collect();
    println!("// the centre of mass takes off at {com_vy:.3} m/s up, {com_vx:.3} m/s forward");
    print_constants(&joints, &slopes, &pelvis);
}

/// A pelvis keyframe: time, s, (pelvis_tx, pelvis_ty), m, and their velocities, m/s.
type PelvisKeyframe = (f64, [f64; 2], [f64; 2]);

/// Prints the constants of `builtin.rs`.
fn print_constants(joints: &[JointKeyframe], slopes: &[[f64; 4]], pelvis: &[PelvisKeyframe]) {
    print_column("HIGH_JUMP_TIMES_S", joints.iter().map(|j| j.0));
    print_joint_table("HIGH_JUMP_KEYFRAMES_DEG", joints.len(), 4, &|k, j| {
        joints[k].1[j]
    });
    print_joint_table("HIGH_JUMP_SLOPES_DEG_PER_S", joints.len(), 3, &|k, j| {
        slopes[k][j]
    });
    print_column("HIGH_JUMP_PELVIS_TIMES_S", pelvis.iter().map(|p| p.0));
    print_column("HIGH_JUMP_PELVIS_TX_M", pelvis.iter().map(|p| p.1[0]));
    print_column("HIGH_JUMP_PELVIS_TY_M", pelvis.iter().map(|p| p.1[1]));
    print_column("HIGH_JUMP_PELVIS_VX_M_PER_S", pelvis.iter().map(|p| p.2[0]));
    print_column("HIGH_JUMP_PELVIS_VY_M_PER_S", pelvis.iter().map(|p| p.2[1]));
}
