//! `gait analyze inverse-dynamics` and `gait analyze static-optimization`.

use std::path::Path;

use anyhow::{Context, bail};
use sim_core::analysis::{
    ContactEstimate, ForefootLoad, InverseDynamicsOptions, InverseDynamicsResult,
    KinematicTrajectory, MetabolicEstimate, StaticOptimizationOptions, TrajectoryOptions, feet,
    ground_offset, inverse_dynamics, metabolic_rate_of_activations, pd_reach, root_residuals,
    static_optimization,
};
use sim_core::model::Motion;
use sim_core::muscle::MetabolicRate;
use sim_core::muscle::metabolics::BASAL_W_PER_KG;
use sim_core::{Model, Table};

use crate::args::{
    AnalysisArgs, ContactArg, ForefootArg, InverseDynamicsArgs, StaticOptimizationArgs,
};

/// The model, the trajectory read from `--motion` (filtered, on the model's ground) and its
/// inverse dynamics.
struct Analysed {
    model: Model,
    trajectory: KinematicTrajectory,
    moments: InverseDynamicsResult,
}

/// The first and last time analysed, s.
type Window = (f64, f64);

/// The filter cutoff (Hz, `None` with `--no-filter`) and the `--start`/`--end` window (s) of
/// the options, refused when not positive, not a number or empty.
fn checked_options(args: &AnalysisArgs) -> anyhow::Result<(Option<f64>, Option<Window>)> {
    let filter_hz = (!args.no_filter).then_some(args.filter_hz);
    let window = (args.start.is_some() || args.end.is_some()).then(|| {
        (
            args.start.unwrap_or(f64::NEG_INFINITY),
            args.end.unwrap_or(f64::INFINITY),
        )
    });
    if let Some((start, end)) = window
        && start.partial_cmp(&end) != Some(std::cmp::Ordering::Less)
    {
        bail!("--start {start} s must be before --end {end} s");
    }
    Ok((filter_hz, window))
}

/// Reads `--motion`, places it on the model's ground and computes its inverse dynamics (over
/// the whole motion, then kept within the window).
fn analyse(args: &AnalysisArgs) -> anyhow::Result<Analysed> {
    let (filter_hz, window) = checked_options(args)?;
    let model = Model::load(&args.model)?;
    let path = &args.motion;
    if !path.exists() {
        bail!(
            "--motion {}: no such file (expected an OpenSim .mot/.sto or a CSV of coordinates)",
            path.display()
        );
    }
    let table = Table::read(path)?;
    let mut trajectory = KinematicTrajectory::from_table(
        &model,
        &table,
        TrajectoryOptions {
            filter_hz,
            treadmill_speed_m_per_s: args.treadmill_speed,
        },
    )?;
    if !trajectory.defaulted.is_empty() {
        bail!(
            "{}: the model's coordinates {} have no column (expected columns named as the model's coordinates, e.g. `hip_flexion_r`, `hip_flexion_r_rad` or `/jointset/hip_r/hip_flexion_r/value`; found: {})",
            path.display(),
            trajectory.defaulted.join(", "),
            table.labels[1..].join(", ")
        );
    }
    let offset = ground_offset(&model, &trajectory)
        .with_context(|| format!("{}: cannot place the feet on the ground", path.display()))?;
    if let Some(ty) = model.state_index("pelvis_ty") {
        trajectory.shift(ty, offset);
    }
    let contact = match args.contact {
        ContactArg::WholeBody => ContactEstimate::whole_body(match args.forefoot {
            ForefootArg::MetatarsalHeads => ForefootLoad::MetatarsalHeads,
            ForefootArg::ToeSphere => ForefootLoad::ToeSphere,
        }),
        ContactArg::ContactLaw => ContactEstimate::ContactLaw,
    };
    let mut moments = inverse_dynamics(&model, &trajectory, &InverseDynamicsOptions { contact })?;
    if let Some((start, end)) = window {
        trajectory
            .keep_window(start, end)
            .with_context(|| format!("{}: --start/--end", path.display()))?;
        moments.keep_window(start, end);
    }
    let duration = trajectory.times_s[trajectory.len() - 1] - trajectory.times_s[0];
    eprintln!(
        "{}: {} frames, {:.3} s; pelvis_ty shifted by {:+.4} m to carry body weight on average",
        path.display(),
        trajectory.len(),
        duration,
        offset
    );
    Ok(Analysed {
        model,
        trajectory,
        moments,
    })
}

/// Writes `table` to `path` (.sto or .csv) and says so.
fn write(table: &Table, path: &Path) -> anyhow::Result<()> {
    table
        .write(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!(
        "wrote {} ({} rows, {} columns)",
        path.display(),
        table.rows.len(),
        table.labels.len()
    );
    Ok(())
}

/// `<coordinate>_moment` (N·m) or `<coordinate>_force` (N), as OpenSim's inverse dynamics.
fn generalized_force_label(model: &Model, i: usize) -> String {
    let c = model.free_coordinate(i);
    match c.motion {
        Motion::Rotational => format!("{}_moment", c.name),
        Motion::Translational => format!("{}_force", c.name),
    }
}

/// Runs `gait analyze inverse-dynamics`: writes the moments, ground forces and centres of
/// pressure per frame and prints each coordinate's peaks.
pub fn inverse_dynamics_command(args: &InverseDynamicsArgs) -> anyhow::Result<()> {
    let Analysed {
        model,
        trajectory,
        moments,
    } = analyse(&args.analysis)?;
    let n = model.dof();
    let (feet, foot_of) = feet(&model);
    let mut labels = vec!["time".to_string()];
    labels.extend((0..n).map(|i| generalized_force_label(&model, i)));
    labels.extend(["contact_force_x".into(), "contact_force_y".into()]);
    for foot in &feet {
        labels.extend([
            format!("{foot}_force_x"),
            format!("{foot}_force_y"),
            format!("{foot}_cop_x"),
        ]);
    }
    let mut table = Table::new(&format!("gait inverse dynamics: {}", model.name()), labels);
    for (k, t) in moments.times_s.iter().enumerate() {
        let mut row = vec![*t];
        row.extend(&moments.generalized_forces[k]);
        let contacts = &moments.contact_forces[k];
        row.push(contacts.iter().map(|c| c.force_n.x).sum());
        row.push(contacts.iter().map(|c| c.force_n.y).sum());
        for f in 0..feet.len() {
            let on_foot = || contacts.iter().zip(&foot_of).filter(move |(_, g)| **g == f);
            let fx: f64 = on_foot().map(|(c, _)| c.force_n.x).sum();
            let fy: f64 = on_foot().map(|(c, _)| c.force_n.y).sum();
            let cop = if fy > 0.0 {
                on_foot()
                    .map(|(c, _)| c.point_m.x * c.force_n.y)
                    .sum::<f64>()
                    / fy
            } else {
                0.0
            };
            row.extend([fx, fy, cop]);
        }
        table.push_row(row);
    }
    write(&table, &args.out)?;
    let mass = model.total_mass_kg();
    eprintln!("peak generalized forces (body mass {mass:.2} kg):");
    for i in 0..n {
        let values = moments.generalized_forces.iter().map(|f| f[i]);
        let (low, high) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
        let unit = match model.free_coordinate(i).motion {
            Motion::Rotational => "N·m",
            Motion::Translational => "N",
        };
        eprintln!(
            "  {:<22} min {:>8.1} {unit:<3} ({:>6.2} /kg)  max {:>8.1} {unit:<3} ({:>6.2} /kg)",
            generalized_force_label(&model, i),
            low,
            low / mass,
            high,
            high / mass
        );
    }
    print_root_residuals(&model, &moments);
    print_pd_reach(&model, &trajectory, &moments)
}

/// The residual forces on the pelvis, RMS and peak, against body weight (N) or body mass (N·m).
fn print_root_residuals(model: &Model, moments: &InverseDynamicsResult) {
    let mass = model.total_mass_kg();
    let weight = mass * model.gravity().norm();
    eprintln!(
        "root residuals (pelvis forces the ground contact does not give; near 0 on pelvis_tx and pelvis_ty for a motion a body can make):"
    );
    for r in root_residuals(model, moments) {
        let (unit, share) = if r.translational {
            (
                "N",
                format!("{:.1} % of body weight", 100.0 * r.rms / weight),
            )
        } else {
            ("N·m", format!("{:.2} /kg", r.rms / mass))
        };
        eprintln!(
            "  {:<22} rms {:>7.1} {unit:<3} ({share})  peak {:>7.1} {unit} at {:.2} s",
            format!(
                "{}_{}",
                r.coordinate,
                if r.translational { "force" } else { "moment" }
            ),
            r.rms,
            r.peak,
            r.peak_time_s
        );
    }
}

/// For a torque-driven model, where its PD actuators cannot give the moments the motion needs
/// (targets inside each coordinate's range, the model's K_P, K_D and torque limit).
fn print_pd_reach(
    model: &Model,
    trajectory: &KinematicTrajectory,
    moments: &InverseDynamicsResult,
) -> anyhow::Result<()> {
    let reach = pd_reach(model, trajectory, moments)?;
    if reach.is_empty() {
        return Ok(());
    }
    eprintln!(
        "PD actuators' reach (targets inside each coordinate's range, the model's K_P, K_D and torque limit):"
    );
    for r in &reach {
        match r.worst {
            None => eprintln!(
                "  {:<22} every frame within reach ({} frames)",
                r.actuator, r.frames
            ),
            Some(w) => eprintln!(
                "  {:<22} {} of {} frames out of reach; worst at {:.2} s: needs {:.1} N·m, can give {:.1} to {:.1} N·m",
                r.actuator,
                r.frames_out_of_reach,
                r.frames,
                w.time_s,
                w.required_n_m,
                w.reach_n_m.0,
                w.reach_n_m.1
            ),
        }
    }
    Ok(())
}

/// Runs `gait analyze static-optimization`: writes the activations (and, with `--forces`, the
/// muscle forces and reserves) and prints how well they reproduce the moments.
pub fn static_optimization_command(args: &StaticOptimizationArgs) -> anyhow::Result<()> {
    let Analysed {
        model,
        trajectory,
        moments,
    } = analyse(&args.analysis)?;
    let options = StaticOptimizationOptions {
        activation_exponent: args.exponent,
        reserve_optimal_force: args.reserve_optimal_force,
        use_minimum_activation: args.minimum_activation,
    };
    let result = static_optimization(&model, &trajectory, &moments, &options)?;
    let muscle_names: Vec<String> = model.muscles().iter().map(|m| m.name.clone()).collect();
    let mut labels = vec!["time".to_string()];
    labels.extend(muscle_names.iter().cloned());
    let mut activations = Table::new(
        &format!("gait static optimization activations: {}", model.name()),
        labels.clone(),
    );
    let coordinate_names: Vec<&str> = result
        .coordinates
        .iter()
        .map(|&c| model.free_coordinate(c).name.as_str())
        .collect();
    labels.extend(coordinate_names.iter().map(|c| format!("{c}_reserve")));
    labels.extend(muscle_names.iter().map(|m| format!("{m}_metabolic_rate")));
    let energy = metabolic_rate_of_activations(&model, &trajectory, &result.activations);
    let mut forces = Table::new(
        &format!("gait static optimization forces: {}", model.name()),
        labels,
    );
    for (k, t) in result.times_s.iter().enumerate() {
        let mut row = vec![*t];
        row.extend(&result.activations[k]);
        activations.push_row(row);
        let mut row = vec![*t];
        row.extend(&result.muscle_forces_n[k]);
        row.extend(&result.reserves[k]);
        row.extend(energy.rates[k].iter().map(MetabolicRate::total_w));
        forces.push_row(row);
    }
    write(&activations, &args.out)?;
    if let Some(path) = &args.forces {
        write(&forces, path)?;
    }
    eprintln!("moment reproduction (muscles vs inverse dynamics):");
    for (j, name) in coordinate_names.iter().enumerate() {
        let c = result.coordinates[j];
        let peak = moments
            .generalized_forces
            .iter()
            .fold(0.0f64, |m, f| m.max(f[c].abs()));
        let reserve = result
            .reserves
            .iter()
            .fold(0.0f64, |m, r| m.max(r[j].abs()));
        eprintln!(
            "  {name:<16} peak |τ| {peak:>7.1} N·m  RMS error {:>7.3} N·m  max |reserve| {reserve:>7.3} N·m",
            result.rms_moment_error(j)
        );
    }
    eprintln!("max activation:");
    for (m, name) in muscle_names.iter().enumerate() {
        eprintln!("  {name:<16} {:.3}", result.max_activation(m));
    }
    eprintln!("max |reserve| {:.3} N·m", result.max_abs_reserve());
    print_metabolic_rate(&model, &trajectory, &energy);
    Ok(())
}

/// What the activations cost (Wang 2012 under static optimisation's assumptions), per muscle
/// and in all, with the cost of transport at the motion's mean speed (a treadmill's belt speed
/// is in the trajectory's pelvis_tx already).
fn print_metabolic_rate(
    model: &Model,
    trajectory: &KinematicTrajectory,
    energy: &MetabolicEstimate,
) {
    let parts = energy.mean_parts();
    eprintln!(
        "metabolic rate of these activations (Wang 2012; ideal force generators, rigid tendons, \
         excitation = activation): gross {:.2} W/kg = basal {BASAL_W_PER_KG} W/kg + muscles \
         {:.1} W (activation heat {:.1}, maintenance heat {:.1}, shortening heat {:.1}, \
         work {:.1} W)",
        energy.gross_w_per_kg(),
        parts.total_w(),
        parts.activation_w,
        parts.maintenance_w,
        parts.shortening_w,
        parts.work_w
    );
    for (m, muscle) in model.muscles().iter().enumerate() {
        eprintln!("  {:<16} {:>7.1} W", muscle.name, energy.mean_muscle_w(m));
    }
    let span =
        trajectory.times_s.last().unwrap_or(&0.0) - trajectory.times_s.first().unwrap_or(&0.0);
    if let (Some(x), true) = (model.state_index("pelvis_tx"), span > 0.0) {
        let travelled = trajectory.q.last().map_or(0.0, |q| q[x]) - trajectory.q[0][x];
        let speed = travelled / span;
        if speed > 0.1 {
            eprintln!(
                "mean speed {speed:.2} m/s: gross cost of transport {:.2} J/(kg·m)",
                energy.gross_w_per_kg() / speed
            );
        }
    }
}
