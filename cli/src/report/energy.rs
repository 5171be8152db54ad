//! The report's energy section (muscle models): where the episode's metabolic energy goes, per
//! muscle and in Wang 2012's four parts, beside what static optimisation of the same motion
//! needs ([`sim_core::analysis::metabolic_cost`]: the least-activation cost of the learned
//! kinematics). The gap between the two is what the policy spends beyond producing its own
//! motion: co-contraction and excitations that change faster than the motion needs.

use std::path::Path;

use sim_core::analysis::{
    ContactEstimate, ForefootLoad, InverseDynamicsOptions, KinematicTrajectory, MetabolicEstimate,
    StaticOptimizationOptions, TrajectoryOptions, inverse_dynamics, metabolic_rate_of_activations,
    static_optimization,
};
use sim_core::muscle::metabolics::BASAL_W_PER_KG;
use sim_core::{Model, Table};

use super::page::Section;

/// The analysed window: from the first second (the start's transient left out) for at most
/// ten seconds, s.
const WINDOW_S: (f64, f64) = (1.0, 11.0);

/// Wang 2012's four parts, as the record names them.
const PARTS: [&str; 4] = ["activation", "maintenance", "shortening", "work"];

/// The energy section of an episode whose record gives `column` (one value per row, `times`
/// its time, s) and whose motion is the file `motion`.
pub(super) fn section(
    column: &dyn Fn(&str) -> Option<Vec<f64>>,
    times: &[f64],
    model: &Model,
    motion: &Path,
) -> Section {
    let end = times.last().copied().unwrap_or(0.0).min(WINDOW_S.1);
    let start = if end > WINDOW_S.0 + 1.0 {
        WINDOW_S.0
    } else {
        0.0
    };
    let inside: Vec<usize> = (0..times.len())
        .filter(|&k| (start..=end).contains(&times[k]))
        .collect();
    let mean = |name: &str| {
        column(name).map(|v| inside.iter().map(|&k| v[k]).sum::<f64>() / inside.len().max(1) as f64)
    };
    let optimised = least_activation_cost(model, motion, (start, end));
    let how = match &optimised {
        Ok(_) => format!(
            "gait analyze static-optimization --motion episode.mot --start {start} --end {end} \
             gives the same"
        ),
        Err(e) => format!("not computed here: {e:#}"),
    };
    let mut section = Section::new(
        "Metabolic energy",
        &format!(
            "Each muscle's mean excitation, activation and metabolic rate (Wang et al. 2012, W) \
             over {start:.0}–{end:.1} s of the episode, and what static optimisation of the same \
             motion needs (inverse dynamics of the learned kinematics with the whole-body \
             contact estimate, least Σa², ideal force generators and rigid tendons; {how}). \
             Rate beyond it is spent on co-contraction and on excitations that change faster \
             than the motion needs."
        ),
    );
    let optimised = optimised.ok();
    section.table(
        &[
            "muscle",
            "mean excitation",
            "mean activation",
            "episode (W)",
            "static optimisation: activation",
            "static optimisation (W)",
        ],
        muscle_rows(&mean, model, optimised.as_ref()),
    );
    section.table(
        &[
            "all muscles (W)",
            "activation heat",
            "maintenance heat",
            "shortening heat",
            "work",
        ],
        part_rows(&mean, model, optimised.as_ref().map(|(_, e)| e)),
    );
    section
}

/// A row per muscle (means over the window, from `mean` of a record column) and one of all
/// muscles, beside static optimisation's activations and rates where they were computed.
fn muscle_rows(
    mean: &dyn Fn(&str) -> Option<f64>,
    model: &Model,
    optimised: Option<&(Vec<Vec<f64>>, MetabolicEstimate)>,
) -> Vec<Vec<String>> {
    let cell =
        |v: Option<f64>, digits: usize| v.map_or("—".to_string(), |v| format!("{v:.digits$}"));
    let mut rows = Vec::new();
    let (mut episode_w, mut optimised_w) = (0.0, 0.0);
    for (m, muscle) in model.muscles().iter().enumerate() {
        let name = &muscle.name;
        let total = mean(&format!("{name}_metabolic_total_w"));
        episode_w += total.unwrap_or(f64::NAN);
        let so = optimised.map(|(activations, energy)| {
            let a = activations.iter().map(|a| a[m]).sum::<f64>() / activations.len().max(1) as f64;
            (a, energy.mean_muscle_w(m))
        });
        optimised_w += so.map_or(f64::NAN, |(_, w)| w);
        rows.push(vec![
            name.clone(),
            cell(mean(&format!("{name}_excitation")), 3),
            cell(mean(&format!("{name}_activation")), 3),
            cell(total, 1),
            cell(so.map(|(a, _)| a), 3),
            cell(so.map(|(_, w)| w), 1),
        ]);
    }
    let gross = |w: f64| format!("{w:.1} ({:.2})", BASAL_W_PER_KG + w / model.total_mass_kg());
    rows.push(vec![
        "all muscles (gross W/kg)".into(),
        String::new(),
        String::new(),
        gross(episode_w),
        String::new(),
        optimised.map_or("—".into(), |_| gross(optimised_w)),
    ]);
    rows
}

/// Wang 2012's four parts summed over the muscles, of the episode and of static optimisation.
fn part_rows(
    mean: &dyn Fn(&str) -> Option<f64>,
    model: &Model,
    optimised: Option<&MetabolicEstimate>,
) -> Vec<Vec<String>> {
    let mut episode = vec!["episode".to_string()];
    for part in PARTS {
        let w: f64 = model
            .muscles()
            .iter()
            .map(|m| mean(&format!("{}_metabolic_{part}_w", m.name)).unwrap_or(f64::NAN))
            .sum();
        episode.push(format!("{w:.1}"));
    }
    let mut rows = vec![episode];
    if let Some(energy) = optimised {
        let p = energy.mean_parts();
        rows.push(
            std::iter::once("static optimisation".to_string())
                .chain(
                    [p.activation_w, p.maintenance_w, p.shortening_w, p.work_w]
                        .map(|w| format!("{w:.1}")),
                )
                .collect(),
        );
    }
    rows
}

/// Static optimisation's activations of the motion file's window and what they cost.
fn least_activation_cost(
    model: &Model,
    motion: &Path,
    (start, end): (f64, f64),
) -> anyhow::Result<(Vec<Vec<f64>>, MetabolicEstimate)> {
    let table = Table::read(motion)?;
    let mut trajectory = KinematicTrajectory::from_table(
        model,
        &table,
        TrajectoryOptions {
            filter_hz: Some(6.0),
            treadmill_speed_m_per_s: None,
        },
    )?;
    let mut moments = inverse_dynamics(
        model,
        &trajectory,
        &InverseDynamicsOptions {
            contact: ContactEstimate::whole_body(ForefootLoad::MetatarsalHeads),
        },
    )?;
    trajectory.keep_window(start, end)?;
    moments.keep_window(start, end);
    let result = static_optimization(
        model,
        &trajectory,
        &moments,
        &StaticOptimizationOptions::default(),
    )?;
    let energy = metabolic_rate_of_activations(model, &trajectory, &result.activations);
    Ok((result.activations, energy))
}
