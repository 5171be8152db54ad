//! Authors the built-in repeated jumps' keyframes (`sim_core::task::reference::builtin`):
//! prints `REPEATED_JUMPS_CONTACT_S`, `REPEATED_JUMPS_PERIOD_S`, `REPEATED_JUMPS_TIMES_S`,
//! `REPEATED_JUMPS_KEYFRAMES_DEG`, `REPEATED_JUMPS_SLOPES_DEG_PER_S` and the pelvis keyframes
//! from the legs' path (`REPEATED_JUMPS_LEG_PATH_DEG`) and the default model's kinematics, so
//! that the motion is one the ground can produce (`gait analyze inverse-dynamics` prints what
//! is left over as root residuals).
//!
//! `cargo run --release -p sim-core --example author_repeated_jumps`
//!
//! * The legs move along one path of postures, a monotone cubic in a path parameter s: the
//!   flight posture at s = −0.25, the touch-down (and take-off) posture at 0, the lowest point at 1.
//!   At every s the pelvis tilt is the one that puts the centre of mass
//!   [`REPEATED_JUMPS_COM_BEHIND_TOES_M`] behind the toe spheres, so it stays over the same
//!   point of the feet all cycle long: no forward or backward push is needed anywhere.
//! * On the ground the toe spheres stay where they touched down and the lowest foot point is on
//!   the ground. The centre of mass drops along the path like a mass on a spring landing at
//!   the flight's speed v₀ (ground force zero at touch-down and take-off, rising smoothly in
//!   between): the spring's stiffness is the one whose dip is the path's, and s(t) inverts the
//!   path's height.
//! * In flight the centre of mass flies ballistically (straight up and down, v₀ at take-off and
//!   landing); the legs go on along the path from their take-off rate, slowing uniformly to the
//!   flight posture, rest there and come back to touch down at the rate they took off with. The
//!   pelvis is wherever that puts it.

mod common;

use common::{
    Body, TOES, bisect, derivative, keyframes, print_column, print_joint_table, velocity_within,
};
use sim_core::task::reference::builtin::{
    GRAVITY_M_PER_S2, Keyframes, REPEATED_JUMPS_COM_BEHIND_TOES_M, REPEATED_JUMPS_FLIGHT_S,
    REPEATED_JUMPS_LEG_PATH_DEG,
};
use std::f64::consts::TAU;

/// Path parameter of each posture of `REPEATED_JUMPS_LEG_PATH_DEG`.
const PATH_S: [f64; 6] = [FLIGHT_POSTURE_S, 0.0, 0.25, 0.5, 0.75, 1.0];
/// Path parameter of the flight posture: as far before touch-down as the crouch's postures are
/// apart, so that the monotone cubic's slope at touch-down is not dragged towards zero by a
/// long flight segment.
const FLIGHT_POSTURE_S: f64 = -0.25;
/// Joint and pelvis keyframes on the ground (evenly spaced, about one per 5 ms, one at each end
/// and at the lowest point).
const CONTACT_SAMPLES: usize = 49;
/// Joint and pelvis keyframes in flight, evenly spaced (about one per 5 ms; an even number puts
/// one at the apex).
const FLIGHT_SAMPLES: usize = 64;

/// The legs' path and the pelvis tilt on it.
struct LegPath {
    body: Body,
    legs: Vec<Keyframes>,
}

impl LegPath {
    fn new() -> Self {
        let legs = (0..3)
            .map(|j| {
                let values: Vec<f64> = REPEATED_JUMPS_LEG_PATH_DEG.iter().map(|p| p[j]).collect();
                keyframes(&PATH_S, &values, &[])
            })
            .collect();
        Self {
            body: Body::new(),
            legs,
        }
    }

    /// The posture (pelvis_tilt, hip, knee, ankle, degrees) at path parameter s: the legs'
    /// angles and the tilt that puts the centre of mass behind the toes by the set distance.
    fn posture(&self, s: f64) -> [f64; 4] {
        let [hip, knee, ankle] = [0, 1, 2].map(|j| self.legs[j].value(s));
        let behind_toes = |tilt: f64| {
            let pose = self.body.pose([tilt, hip, knee, ankle]);
            pose.foot_x[TOES] - pose.com_x
        };
        // A posterior tilt (> 0) swings the trunk back and the feet forward.
        let tilt = bisect(-60.0, 30.0, |tilt| {
            behind_toes(tilt) > REPEATED_JUMPS_COM_BEHIND_TOES_M
        });
        [tilt, hip, knee, ankle]
    }

    /// Height of the centre of mass above the ground with the lowest foot point on it, m.
    fn height(&self, s: f64) -> f64 {
        let pose = self.body.pose(self.posture(s));
        pose.com_y - pose.lowest
    }
}

/// A mass landing at `speed` (m/s) on a spring of natural frequency ω (1/s): its height
/// below touch-down, m, τ s after touch-down, `e cos ωτ − (v/ω) sin ωτ − e` with e = g/ω²
/// the spring's static compression.
struct SpringLanding {
    omega: f64,
    speed: f64,
}

impl SpringLanding {
    /// The spring whose deepest point is `dip` (m) below touch-down.
    fn with_dip(dip: f64, speed: f64) -> Self {
        let dip_of = |omega: f64| {
            let e = GRAVITY_M_PER_S2 / (omega * omega);
            e + (e * e + (speed / omega).powi(2)).sqrt()
        };
        // The dip shrinks as the spring stiffens.
        let omega = bisect(1.0, 200.0, |omega| dip_of(omega) < dip);
        Self { omega, speed }
    }

    fn static_compression(&self) -> f64 {
        GRAVITY_M_PER_S2 / (self.omega * self.omega)
    }

    /// Duration of the contact, s: until the mass is back at touch-down height.
    fn contact_s(&self) -> f64 {
        let phase = (self.speed / self.omega).atan2(self.static_compression());
        (TAU - 2.0 * phase) / self.omega
    }

    /// Height relative to touch-down, m (negative on the spring).
    fn height(&self, tau: f64) -> f64 {
        let e = self.static_compression();
        let w = self.omega;
        e * (w * tau).cos() - self.speed / w * (w * tau).sin() - e
    }

    /// Peak ground force in body weights.
    fn peak_force_body_weights(&self) -> f64 {
        let e = self.static_compression();
        let amplitude = (e * e + (self.speed / self.omega).powi(2)).sqrt();
        1.0 + amplitude * self.omega * self.omega / GRAVITY_M_PER_S2
    }
}

/// The path parameter over one cycle from touch-down (t = 0) and its rate, 1/s.
struct Timing {
    path: LegPath,
    spring: SpringLanding,
    contact_s: f64,
    touch_down_height: f64,
    /// The path's rate at touch-down (and, reversed, at take-off), 1/s.
    touch_down_rate: f64,
}

impl Timing {
    fn new(path: LegPath) -> Self {
        let speed = GRAVITY_M_PER_S2 * REPEATED_JUMPS_FLIGHT_S / 2.0;
        let touch_down_height = path.height(0.0);
        let dip = touch_down_height - path.height(1.0);
        for k in 1..=200 {
            let (a, b) = ((k - 1) as f64 / 200.0, k as f64 / 200.0);
            assert!(
                path.height(b) < path.height(a),
                "the path's height rises at s = {b}"
            );
        }
        let spring = SpringLanding::with_dip(dip, speed);
        let contact_s = spring.contact_s();
        let touch_down_rate = speed / -derivative(|s| path.height(s), 0.0);
        println!(
            "// the path's centre of mass drops {dip:.4} m; spring ω {:.3} /s, contact {contact_s:.4} \
             s, flight {REPEATED_JUMPS_FLIGHT_S} s, take-off {speed:.3} m/s, peak ground force \
             {:.2} body weights; path rate at touch-down {touch_down_rate:.3} /s",
            spring.omega,
            spring.peak_force_body_weights()
        );
        Self {
            path,
            spring,
            contact_s,
            touch_down_height,
            touch_down_rate,
        }
    }

    fn period_s(&self) -> f64 {
        self.contact_s + REPEATED_JUMPS_FLIGHT_S
    }

    /// The path parameter at time t (s from touch-down, within one period).
    fn s(&self, t: f64) -> f64 {
        if t <= self.contact_s {
            let target = self.touch_down_height + self.spring.height(t);
            return bisect(0.0, 1.0, |s| self.path.height(s) < target);
        }
        // Flight: from 0 at the take-off rate towards the flight posture, slowing uniformly, at
        // rest there, then back; or, where the flight is too short for that, a parabola.
        let (flight, rate) = (REPEATED_JUMPS_FLIGHT_S, self.touch_down_rate);
        let tau = (t - self.contact_s).min(self.period_s() - t);
        let distance = -FLIGHT_POSTURE_S;
        let reach = 2.0 * distance / rate;
        if 2.0 * reach > flight {
            return -rate * tau + rate * tau * tau / flight;
        }
        if tau < reach {
            -rate * tau + rate * rate * tau * tau / (4.0 * distance)
        } else {
            FLIGHT_POSTURE_S
        }
    }

    fn posture(&self, t: f64) -> [f64; 4] {
        self.path.posture(self.s(t))
    }
}

fn main() {
    let timing = Timing::new(LegPath::new());
    let period = timing.period_s();
    let contact = timing.contact_s;
    let times: Vec<f64> = (0..CONTACT_SAMPLES)
        .map(|k| contact * k as f64 / (CONTACT_SAMPLES - 1) as f64)
        .chain(
            (1..=FLIGHT_SAMPLES)
                .map(|k| contact + REPEATED_JUMPS_FLIGHT_S * k as f64 / FLIGHT_SAMPLES as f64),
        )
        .collect();
    let joint_velocity =
        |t: f64, j: usize| derivative(|t| timing.posture(t.rem_euclid(period))[j], t);
    let postures: Vec<[f64; 4]> = times.iter().map(|&t| timing.posture(t)).collect();
    // At the lowest point the path turns: every joint is at rest.
    let slopes: Vec<[f64; 4]> = times
        .iter()
        .map(|&t| {
            if (t - contact / 2.0).abs() < 1e-9 {
                [0.0; 4]
            } else {
                [0, 1, 2, 3].map(|j| joint_velocity(t, j))
            }
        })
        .collect();
    let curves: Vec<Keyframes> = (0..4)
        .map(|j| {
            keyframes(
                &times,
                &postures.iter().map(|p| p[j]).collect::<Vec<_>>(),
                &slopes.iter().map(|v| v[j]).collect::<Vec<_>>(),
            )
        })
        .collect();
    let posture_at = |t: f64| -> [f64; 4] { [0, 1, 2, 3].map(|j| curves[j].value(t)) };
    // The toes stay where they touch down with the pelvis at x = 0.
    let toes_x = timing.path.body.pose(posture_at(0.0)).foot_x[TOES];
    let com_x = toes_x - REPEATED_JUMPS_COM_BEHIND_TOES_M;
    let speed = GRAVITY_M_PER_S2 * REPEATED_JUMPS_FLIGHT_S / 2.0;
    let pelvis_at = |t: f64| -> (f64, f64) {
        let pose = timing.path.body.pose(posture_at(t));
        if t <= contact {
            return (toes_x - pose.foot_x[TOES], -pose.lowest);
        }
        let tau = t - contact;
        let com_y = timing.touch_down_height + speed * tau - 0.5 * GRAVITY_M_PER_S2 * tau * tau;
        (com_x - pose.com_x, com_y - pose.com_y)
    };
    let pelvis: Vec<(f64, [f64; 2], [f64; 2])> = times
        .iter()
        .map(|&t| {
            let (x, y) = pelvis_at(t);
            let vx = velocity_within(|t| pelvis_at(t).0, t, 0.0, period);
            let vy = velocity_within(|t| pelvis_at(t).1, t, 0.0, period);
            (t, [x, y], [vx, vy])
        })
        .collect();
    report(&timing, &pelvis, period);
    println!("pub const REPEATED_JUMPS_CONTACT_S: f64 = {contact:.6};");
    println!("pub const REPEATED_JUMPS_PERIOD_S: f64 = {period:.6};");
    print_column("REPEATED_JUMPS_TIMES_S", times.iter().copied());
    print_joint_table("REPEATED_JUMPS_KEYFRAMES_DEG", times.len(), 4, &|k, j| {
        postures[k][j]
    });
    print_joint_table(
        "REPEATED_JUMPS_SLOPES_DEG_PER_S",
        times.len(),
        3,
        &|k, j| slopes[k][j],
    );
    print_column("REPEATED_JUMPS_PELVIS_TX_M", pelvis.iter().map(|p| p.1[0]));
    print_column("REPEATED_JUMPS_PELVIS_TY_M", pelvis.iter().map(|p| p.1[1]));
    print_column(
        "REPEATED_JUMPS_PELVIS_VX_M_PER_S",
        pelvis.iter().map(|p| p.2[0]),
    );
    print_column(
        "REPEATED_JUMPS_PELVIS_VY_M_PER_S",
        pelvis.iter().map(|p| p.2[1]),
    );
}

/// Prints, as comments, each path posture's feet and centre of mass and the pelvis velocity's
/// jumps between the contact and the flight.
fn report(timing: &Timing, pelvis: &[(f64, [f64; 2], [f64; 2])], period: f64) {
    for &s in &PATH_S {
        let posture = timing.path.posture(s);
        let pose = timing.path.body.pose(posture);
        let [heel_x, toes_x] = pose.foot_x;
        println!(
            "// s = {s:+.2}: tilt {:.2}°, hip {:.1}°, knee {:.1}°, ankle {:.1}°; centre of mass \
             {:.3} m up, heel {:.3} m and toes {:.3} m ahead of it",
            posture[0],
            posture[1],
            posture[2],
            posture[3],
            pose.com_y - pose.lowest,
            heel_x - pose.com_x,
            toes_x - pose.com_x
        );
    }
    let first = pelvis.first().expect("keyframes");
    let take_off = pelvis
        .iter()
        .position(|p| p.0 >= timing.contact_s - 1e-9)
        .expect("take-off keyframe");
    println!(
        "// pelvis velocity at touch-down ({:.3}, {:.3}) m/s, at take-off ({:.3}, {:.3}); period \
         {period:.4} s",
        first.2[0], first.2[1], pelvis[take_off].2[0], pelvis[take_off].2[1]
    );
}
