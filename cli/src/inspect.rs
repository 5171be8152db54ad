//! `gait model inspect` and `gait model list`.

use sim_core::Model;
use sim_core::model::Motion;
use sim_core::model::description::{ContactShape, JointDescription};

/// Prints the built-in models, one line each.
pub fn list() {
    for (name, summary) in Model::builtin_models() {
        println!("{name:<12} {summary}");
    }
}

/// `name=<coordinate>` (with its spline or linear map) or `name=<constant>`; `None` without the
/// axis.
fn axis(name: &str, axis: &Option<sim_core::model::description::AxisFunction>) -> Option<String> {
    let axis = axis.as_ref()?;
    Some(match (&axis.coordinate, axis.constant) {
        (Some(c), _) => match (&axis.spline, axis.linear) {
            (Some(s), _) => format!("{name}={c} via spline '{s}'"),
            (None, Some([a, b])) if (a, b) != (1.0, 0.0) => format!("{name}={a}·{c}{b:+}"),
            _ => format!("{name}={c}"),
        },
        (None, Some(v)) => format!("{name}={v}"),
        (None, None) => format!("{name}=?"),
    })
}

/// What drives a joint's axes, or `weld`.
fn joint_kind(joint: &JointDescription) -> String {
    let axes: Vec<String> = [
        axis("rotation", &joint.rotation),
        axis("x", &joint.translation_x),
        axis("y", &joint.translation_y),
    ]
    .into_iter()
    .flatten()
    .collect();
    if axes.is_empty() {
        "weld".into()
    } else {
        axes.join(", ")
    }
}

/// A coordinate value in degrees (rotational, from radians) or metres.
fn value(motion: Motion, v: f64) -> String {
    match motion {
        Motion::Rotational => format!("{:.2}°", v.to_degrees()),
        Motion::Translational => format!("{v:.4} m"),
    }
}

/// Prints what `gait model inspect` shows of the model `source` (a file or a built-in name),
/// section by section.
pub fn run(source: &str) -> anyhow::Result<()> {
    let model = Model::load(source)?;
    print_summary(&model);
    print_bodies(&model);
    print_joints(&model);
    print_coordinates(&model);
    print_contact(&model);
    print_passive_forces(&model);
    print_pd_actuators(&model);
    print_muscles(&model);
    Ok(())
}

/// Name, source, actuation, mass, degrees of freedom and gravity.
fn print_summary(model: &Model) {
    let description = model.description();
    println!("model      {}", model.name());
    println!("source     {}", model.origin());
    println!("actuation  {:?}", description.default_actuation);
    println!(
        "mass       {:.4} kg total; {} free coordinates; {} rigid segments",
        model.total_mass_kg(),
        model.dof(),
        model.segment_count()
    );
    println!(
        "gravity    ({}, {}) m/s²",
        description.gravity_m_per_s2[0], description.gravity_m_per_s2[1]
    );
}

/// Bodies: mass, centre of mass in the body frame, rotational inertia.
fn print_bodies(model: &Model) {
    println!("\nbodies ({})", model.bodies().len());
    println!(
        "  {:<14} {:>9} {:>28} {:>12}",
        "name", "mass kg", "COM in body (x, y, z) m", "I_zz kg·m²"
    );
    for body in model.bodies() {
        let c = body.mass_center_m;
        println!(
            "  {:<14} {:>9.4} {:>28} {:>12.5}",
            body.name,
            body.mass_kg,
            format!("({:.4}, {:.4}, {:.4})", c.x, c.y, c.z),
            body.inertia_zz_kg_m2
        );
    }
}

/// Joints: parent → child, location in the parent, and what drives each axis.
fn print_joints(model: &Model) {
    let description = model.description();
    println!("\njoints ({})", description.joints.len());
    for joint in &description.joints {
        let [x, y, z] = joint.location_in_parent_m;
        println!(
            "  {:<16} {:>9} → {:<10} at ({x:.4}, {y:.4}, {z:.4}) in parent: {}",
            joint.name,
            joint.parent,
            joint.child,
            joint_kind(joint)
        );
    }
}

/// Coordinates: motion, range, default value and speed; locked ones marked.
fn print_coordinates(model: &Model) {
    println!(
        "\ncoordinates ({}, {} free)",
        model.coordinates().len(),
        model.dof()
    );
    println!(
        "  {:<18} {:<14} {:>24} {:>12} {:>14}",
        "name", "motion", "range", "default", "default speed"
    );
    for c in model.coordinates() {
        let range = format!(
            "[{}, {}]",
            value(c.motion, c.range[0]),
            value(c.motion, c.range[1])
        );
        let lock = if c.state_index.is_none() {
            "  (locked)"
        } else {
            ""
        };
        let unit = if c.motion == Motion::Rotational {
            "rad/s"
        } else {
            "m/s"
        };
        println!(
            "  {:<18} {:<14} {:>24} {:>12} {:>8.4} {unit}{lock}",
            c.name,
            format!("{:?}", c.motion).to_lowercase(),
            range,
            value(c.motion, c.default_value),
            c.default_speed
        );
    }
}

/// Contact geometry and the Hunt–Crossley parameters of each force.
fn print_contact(model: &Model) {
    let description = model.description();
    println!(
        "\ncontact ({} sphere–ground pairs)",
        model.contact_pairs().len()
    );
    for geometry in &description.contact_geometry {
        let [x, y, z] = geometry.location_m;
        match geometry.shape {
            ContactShape::Sphere => println!(
                "  sphere {:<12} on {:<10} centre ({x:.4}, {y:.4}, {z:.4}) m, radius {:.4} m",
                geometry.name,
                geometry.body,
                geometry.radius_m.unwrap_or(0.0)
            ),
            ContactShape::HalfSpace => {
                let n = geometry.outward_normal.unwrap_or([0.0, 1.0]);
                println!(
                    "  half-space {:<8} on {:<10} through ({x:.4}, {y:.4}) m, normal ({:.3}, {:.3})",
                    geometry.name, geometry.body, n[0], n[1]
                );
            }
        }
    }
    for force in &description.hunt_crossley_forces {
        for p in &force.parameters {
            println!(
                "  HuntCrossleyForce {}: [{}] stiffness {:e}, dissipation {} s/m, μ static {} dynamic {} viscous {} s/m, transition {} m/s",
                force.name,
                p.geometry.join(", "),
                p.stiffness,
                p.dissipation_s_per_m,
                p.static_friction,
                p.dynamic_friction,
                p.viscous_friction_s_per_m,
                force.transition_velocity_m_per_s
            );
        }
    }
}

/// Coordinate limit forces and springs.
fn print_passive_forces(model: &Model) {
    if !model.coordinate_limits().is_empty() || !model.springs().is_empty() {
        println!("\npassive forces");
    }
    for limit in model.coordinate_limits() {
        let motion = model.free_coordinate(limit.coordinate).motion;
        println!(
            "  CoordinateLimitForce {} on {}: [{}, {}], stiffness {:.3}/{:.3}, damping {:.3}, transition {}",
            limit.name,
            model.free_coordinate(limit.coordinate).name,
            value(motion, limit.lower_limit),
            value(motion, limit.upper_limit),
            limit.lower_stiffness,
            limit.upper_stiffness,
            limit.damping,
            value(motion, limit.transition)
        );
    }
    for spring in model.springs() {
        println!(
            "  SpringGeneralizedForce {} on {}: stiffness {}, rest {}, viscosity {}",
            spring.name,
            model.free_coordinate(spring.coordinate).name,
            spring.stiffness,
            spring.rest_length,
            spring.viscosity
        );
    }
}

/// PD actuators: the model's, or the study's set that `--torque` adds.
fn print_pd_actuators(model: &Model) {
    let description = model.description();
    let generated;
    let pd_actuators = if description.pd_actuators.is_empty() {
        generated = sim_core::model::variant::study_pd_actuators(description);
        println!(
            "\nPD actuators: none in the file; --torque adds the study's set ({}):",
            generated.len()
        );
        &generated
    } else {
        println!(
            "\nPD actuators ({} active; {} defined for the torque variant)",
            model.actuators().len(),
            description.pd_actuators.len()
        );
        &description.pd_actuators
    };
    for a in pd_actuators {
        println!(
            "  {:<16} on {:<16} K_P {:>6.1} N·m/rad  K_D {:>4.1} N·m·s/rad  max {:>5.1} N·m{}",
            a.name,
            a.coordinate,
            a.kp_n_m_per_rad,
            a.kd_n_m_s_per_rad,
            a.max_torque_n_m,
            if a.residual {
                "  (residual on the root)"
            } else {
                ""
            }
        );
    }
}

/// Muscles in the file and how many this actuation simulates, with their parameters.
fn print_muscles(model: &Model) {
    let description = model.description();
    println!(
        "\nmuscles ({} in the file, {} simulated with this actuation)",
        description.muscles.len(),
        model.muscles().len()
    );
    if !description.muscles.is_empty() {
        println!(
            "  {:<16} {:<24} {:>9} {:>8} {:>8} {:>8} {:>6} {:>7}",
            "name", "model", "F_max N", "l_opt m", "l_s m", "α_opt°", "v_max", "points"
        );
    }
    for m in &description.muscles {
        println!(
            "  {:<16} {:<24} {:>9.1} {:>8.4} {:>8.4} {:>8.2} {:>6.1} {:>7}",
            m.name,
            format!("{:?}", m.model),
            m.max_isometric_force_n,
            m.optimal_fiber_length_m,
            m.tendon_slack_length_m,
            m.pennation_angle_at_optimal_rad.to_degrees(),
            m.max_contraction_velocity_lopt_per_s,
            m.path.len()
        );
    }
}
