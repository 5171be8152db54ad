//! What the reference-authoring examples share: the default model's feet and centre of mass
//! in a posture, keyframe curves and small numerical helpers.

use nalgebra::Vector3;
use sim_core::Model;
use sim_core::kinematics::Kinematics;
use sim_core::model::description::ContactShape;
use sim_core::task::reference::builtin::Keyframes;

/// The default model with its pelvis at the origin: lowest point of its contact spheres, the
/// right foot's spheres' x and the centre of mass (x, y), m, in a posture (pelvis_tilt, hip,
/// knee, ankle, degrees, both legs alike).
pub struct Body {
    model: Model,
    spheres: Vec<(usize, Vector3<f64>, f64)>,
}

impl Body {
    pub fn new() -> Self {
        let model = Model::load_default().expect("default model");
        let spheres = model
            .description()
            .contact_geometry
            .iter()
            .filter(|g| g.shape == ContactShape::Sphere)
            .map(|g| {
                (
                    model.body_index(&g.body).expect("sphere body"),
                    Vector3::from(g.location_m),
                    g.radius_m.expect("sphere radius"),
                )
            })
            .collect();
        Self { model, spheres }
    }

    pub fn pose(&self, posture: [f64; 4]) -> Pose {
        let model = &self.model;
        let mut q = vec![0.0; model.dof()];
        let mut set = |name: &str, degrees: f64| {
            q[model.state_index(name).expect("coordinate")] = degrees.to_radians();
        };
        set("pelvis_tilt", posture[0]);
        for side in ["r", "l"] {
            set(&format!("hip_flexion_{side}"), posture[1]);
            set(&format!("knee_angle_{side}"), posture[2]);
            set(&format!("ankle_angle_{side}"), posture[3]);
        }
        let mut kinematics = Kinematics::new(model);
        kinematics.update(model, &q, &vec![0.0; q.len()]);
        let mut lowest = f64::INFINITY;
        let mut foot_x = [0.0; 2];
        // The spheres in the model's order: right heel, right toes, then the left foot's.
        for (k, (body, centre, radius)) in self.spheres.iter().enumerate() {
            let p = kinematics.body_point(model, *body, *centre).position;
            lowest = lowest.min(p.y - radius);
            if let Some(x) = foot_x.get_mut(k) {
                *x = p.x;
            }
        }
        let com = kinematics.center_of_mass(model).position;
        Pose {
            lowest,
            foot_x,
            com_x: com.x,
            com_y: com.y,
        }
    }
}

/// Index of the toe sphere in [`Pose::foot_x`].
pub const TOES: usize = 1;

/// Where a posture puts the feet and the centre of mass relative to the pelvis, m.
pub struct Pose {
    /// Height of the lowest contact-sphere point.
    pub lowest: f64,
    /// Forward positions of the right heel sphere's centre and toe sphere's ([`TOES`]).
    pub foot_x: [f64; 2],
    /// The whole-body centre of mass.
    pub com_x: f64,
    pub com_y: f64,
}

/// Keyframes through `values` with `slopes` (empty: the monotone cubic's).
pub fn keyframes(times: &[f64], values: &[f64], slopes: &[f64]) -> Keyframes {
    Keyframes {
        coordinate: "",
        times_s: Vec::leak(times.to_vec()),
        values: Vec::leak(values.to_vec()),
        slopes: Vec::leak(slopes.to_vec()),
        scale: 1.0,
    }
}

/// Central difference of `f` at `x`.
pub fn derivative(f: impl Fn(f64) -> f64, x: f64) -> f64 {
    let h = 1e-5;
    (f(x + h) - f(x - h)) / (2.0 * h)
}

/// `values` as a Rust list with `digits` decimals.
pub fn list(values: impl IntoIterator<Item = f64>, digits: usize) -> String {
    values
        .into_iter()
        .map(|v| format!("{v:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The x in `[low, high]` where `too_high` turns true (it is false at `low`, true at `high`).
pub fn bisect(mut low: f64, mut high: f64, too_high: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..100 {
        let mid = 0.5 * (low + high);
        if too_high(mid) {
            high = mid;
        } else {
            low = mid;
        }
    }
    0.5 * (low + high)
}

/// The time derivative by central differences of `f` at `t` within `[start, end]`, one-sided
/// at the ends.
pub fn velocity_within(f: impl Fn(f64) -> f64, t: f64, start: f64, end: f64) -> f64 {
    let h = 1e-5;
    let (before, after) = if t <= start {
        (t, t + h)
    } else if t >= end {
        (t - h, t)
    } else {
        (t - h, t + h)
    };
    (f(after) - f(before)) / (after - before)
}

/// Prints `pub const NAME: &[(&str, &[f64])]`: one row per joint of `JOINTS`, its value at
/// each of `count` keyframes.
pub fn print_joint_table(
    name: &str,
    count: usize,
    digits: usize,
    value: &dyn Fn(usize, usize) -> f64,
) {
    println!("pub const {name}: &[(&str, &[f64])] = &[");
    for (j, joint) in JOINTS.iter().enumerate() {
        let row = list((0..count).map(|k| value(k, j)), digits);
        println!("    (\"{joint}\", &[{row}]),");
    }
    println!("];");
}

/// Prints `pub const NAME: &[f64]`, metres to the micrometre: rounding to 0.1 mm would shake
/// the centre of mass by about 3 m/s² between keyframes 10 ms apart.
pub fn print_column(name: &str, values: impl IntoIterator<Item = f64>) {
    println!("pub const {name}: &[f64] = &[{}];", list(values, 6));
}

/// The coordinates of a posture, in the order of its four entries.
pub const JOINTS: [&str; 4] = [
    "pelvis_tilt",
    "hip_flexion_r",
    "knee_angle_r",
    "ankle_angle_r",
];
