//! Named columns of a simulation's record, SI units in the names: the state (`gait sim`'s OUT)
//! and the per-step outputs (`gait sim --outputs`, `gait eval --out`).

use crate::{Model, State};

/// Columns of a state (`gait sim`'s OUT): time, every coordinate value and speed, then each muscle's
/// activation and fibre length.
pub fn state_labels(model: &Model) -> Vec<String> {
    let mut labels = vec!["time".to_string()];
    labels.extend(model.coordinates().iter().map(|c| c.name.clone()));
    labels.extend(
        model
            .coordinates()
            .iter()
            .map(|c| format!("{}_speed", c.name)),
    );
    for muscle in model.muscles() {
        labels.push(format!("{}_activation", muscle.name));
        labels.push(format!("{}_fiber_length", muscle.name));
    }
    labels
}

/// A row of [`state_labels`].
pub fn state_row(model: &Model, state: &State) -> Vec<f64> {
    let mut row = vec![state.time_s];
    row.extend(
        model
            .coordinates()
            .iter()
            .map(|c| c.state_index.map_or(c.default_value, |i| state.q[i])),
    );
    row.extend(
        model
            .coordinates()
            .iter()
            .map(|c| c.state_index.map_or(0.0, |i| state.qd[i])),
    );
    for (a, l) in state.activation.iter().zip(&state.fiber_length) {
        row.extend([*a, *l]);
    }
    row
}

/// Column labels of a state's outputs ([`crate::Simulator::outputs`]), SI units in the names.
pub fn outputs_labels(model: &Model) -> Vec<String> {
    let mut labels = vec!["time".to_string()];
    labels.extend(
        (0..model.dof()).map(|i| format!("{}_acceleration", model.free_coordinate(i).name)),
    );
    let root = &model.root_body().name;
    let mut point = |name: &str| {
        for (frame, suffix) in [("", ""), ("_rel", root.as_str())] {
            let tag = if frame.is_empty() {
                String::new()
            } else {
                format!("_rel_{suffix}")
            };
            for axis in ["x", "y", "z"] {
                labels.push(format!("{name}{tag}_pos_{axis}_m"));
            }
            for axis in ["x", "y"] {
                labels.push(format!("{name}{tag}_vel_{axis}_m_per_s"));
            }
        }
    };
    for body in model.bodies() {
        point(&body.name);
        point(&format!("{}_com", body.name));
    }
    point("com");
    for pair in model.contact_pairs() {
        let s = &pair.sphere_name;
        labels.extend([
            format!("{s}_depth_m"),
            format!("{s}_force_x_n"),
            format!("{s}_force_y_n"),
            format!("{s}_torque_z_n_m"),
        ]);
    }
    labels.extend(
        model
            .coordinate_limits()
            .iter()
            .map(|l| format!("{}_n_m", l.name)),
    );
    for a in model.actuators() {
        labels.extend([
            format!("{}_torque_n_m", a.name),
            format!("{}_power_w", a.name),
        ]);
    }
    let free: Vec<&str> = (0..model.dof())
        .map(|i| model.free_coordinate(i).name.as_str())
        .collect();
    for muscle in model.muscles() {
        let m = &muscle.name;
        labels.extend(MUSCLE_QUANTITIES.iter().map(|q| format!("{m}_{q}")));
        labels.extend(free.iter().map(|c| format!("{m}_moment_arm_{c}_m")));
    }
    if !model.muscles().is_empty() {
        labels.extend(free.iter().map(|c| format!("{c}_muscle_moment_n_m")));
        labels.push("metabolic_rate_w".into());
    }
    labels
}

/// Per-muscle columns of the outputs, in the order of [`muscle_values`].
const MUSCLE_QUANTITIES: [&str; 17] = [
    "excitation",
    "activation",
    "path_length_m",
    "lengthening_speed_m_per_s",
    "fiber_length_m",
    "fiber_velocity_m_per_s",
    "normalized_fiber_length",
    "pennation_angle_rad",
    "tendon_length_m",
    "tendon_force_n",
    "active_fiber_force_n",
    "passive_fiber_force_n",
    "metabolic_activation_w",
    "metabolic_maintenance_w",
    "metabolic_shortening_w",
    "metabolic_work_w",
    "metabolic_total_w",
];

fn muscle_values(m: &crate::MuscleOutput) -> [f64; 17] {
    let (c, e) = (&m.contraction, &m.metabolic_rate);
    [
        m.excitation,
        m.activation,
        m.path.length_m,
        m.path.lengthening_speed_m_per_s,
        c.fiber_length_m,
        c.fiber_velocity_m_per_s,
        c.normalized_fiber_length,
        c.pennation_angle_rad,
        c.tendon_length_m,
        c.tendon_force_n,
        c.active_fiber_force_n,
        c.passive_fiber_force_n,
        e.activation_w,
        e.maintenance_w,
        e.shortening_w,
        e.work_w,
        e.total_w(),
    ]
}

/// A row of [`outputs_labels`].
pub fn outputs_row(out: &crate::Outputs) -> Vec<f64> {
    let mut row = vec![out.time_s];
    row.extend(&out.qdd);
    let mut point = |p: &crate::kinematics::PointKinematics| {
        let relative = out.relative_to_root(p);
        for q in [p, &relative] {
            row.extend([
                q.position.x,
                q.position.y,
                q.position.z,
                q.velocity.x,
                q.velocity.y,
            ]);
        }
    };
    for body in &out.bodies {
        point(&body.origin);
        point(&body.mass_center);
    }
    point(&out.center_of_mass);
    for c in &out.contacts {
        row.extend([
            c.depth_m,
            c.force_n.x,
            c.force_n.y,
            c.torque_about_body_origin_n_m,
        ]);
    }
    row.extend(&out.coordinate_limit_forces);
    for (tau, power) in out.actuator_torques_n_m.iter().zip(&out.actuator_powers_w) {
        row.extend([*tau, *power]);
    }
    for muscle in &out.muscles {
        row.extend(muscle_values(muscle));
        row.extend(&muscle.moment_arms_m);
    }
    if !out.muscles.is_empty() {
        row.extend(&out.muscle_moments_n_m);
        row.push(out.metabolic_rate_w());
    }
    row
}
