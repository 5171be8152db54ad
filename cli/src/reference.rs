//! `gait reference`: the built-in reference motions and what a motion file holds, as the
//! imitation task sees them.

use std::path::Path;

use anyhow::{Context, bail};
use sim_core::Model;
use sim_core::Table;
use sim_core::task::reference::builtin::builtin_motions;
use sim_core::task::reference::{ReferenceMotion, ReferenceOptions};

use crate::args::{ReferenceExportArgs, ReferenceInspectArgs};

/// Lists the built-in motions with their period, speed and source.
pub fn list() -> anyhow::Result<()> {
    println!(
        "{:<16} {:>8} {:>9} {:>7}  description (source)",
        "name", "period_s", "speed_m/s", "cyclic"
    );
    for motion in builtin_motions() {
        println!(
            "{:<16} {:>8.3} {:>9.2} {:>7}  {} ({})",
            motion.name,
            motion.duration_s(),
            motion.speed_m_per_s,
            if motion.cyclic { "yes" } else { "no" },
            motion.description,
            first_sentence(motion.source)
        );
    }
    Ok(())
}

fn first_sentence(text: &str) -> &str {
    text.split(". ")
        .next()
        .unwrap_or(text)
        .trim_end_matches('.')
}

/// Writes a built-in motion over `--cycles` cycles as `.mot` or `.sto` (OpenSim: radians,
/// `inDegrees=no`) or `.csv`.
pub fn export(args: &ReferenceExportArgs) -> anyhow::Result<()> {
    let Some(motion) = sim_core::task::reference::builtin::builtin_motion(&args.name) else {
        let names: Vec<&str> = builtin_motions().iter().map(|m| m.name).collect();
        bail!(
            "no built-in motion named '{}' (built-in: {})",
            args.name,
            names.join(", ")
        );
    };
    let extension = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or_default()
        .to_ascii_lowercase();
    if !matches!(extension.as_str(), "mot" | "sto" | "csv") {
        bail!(
            "{}: unsupported output extension '{extension}' (expected .mot, .sto or .csv)",
            args.out.display()
        );
    }
    let model = Model::load(&args.model)?;
    let options = ReferenceOptions {
        control_interval_s: 1.0 / args.rate_hz,
        ground_every_sample: args.ground_every_sample,
        ..ReferenceOptions::default()
    };
    let reference = ReferenceMotion::from_builtin(&model, motion, &options)?;
    let table = reference.to_table(&model, args.cycles);
    let text = if extension == "csv" {
        table.to_csv_string()
    } else {
        table.to_sto_string()
    };
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "wrote {}: {} rows, {:.3} s, {} coordinates (radians, metres) for model '{}'",
        args.out.display(),
        table.rows.len(),
        table.rows.len() as f64 / args.rate_hz,
        model.dof(),
        model.name()
    );
    Ok(())
}

/// Prints duration, rate, detected cycle period and speed of a motion file.
pub fn inspect(args: &ReferenceInspectArgs) -> anyhow::Result<()> {
    let table = Table::read(Path::new(&args.file))?;
    let model = Model::load(&args.model)?;
    let times: Vec<f64> = table.times().collect();
    let (first, last) = match (times.first(), times.last()) {
        (Some(a), Some(b)) => (*a, *b),
        _ => bail!("{}: no data rows", args.file.display()),
    };
    let options = ReferenceOptions {
        treadmill_speed_m_per_s: args.treadmill_speed,
        ..ReferenceOptions::default()
    };
    let reference = ReferenceMotion::from_table(&model, &table, &options)?;
    println!("file:        {}", args.file.display());
    println!(
        "duration:    {:.3} s ({} rows, {:.1} Hz mean rate{})",
        last - first,
        times.len(),
        (times.len() - 1) as f64 / (last - first),
        if table.in_degrees {
            ", angles in degrees"
        } else {
            ""
        }
    );
    match reference.detected_period_s() {
        Some(period) => println!(
            "cycle:       {period:.3} s (autocorrelation; {:.1} cycles in the file)",
            (last - first) / period
        ),
        None => println!("cycle:       none found (a one-off motion: used as it is, not repeated)"),
    }
    println!(
        "speed:       {:.3} m/s mean forward pelvis speed{}",
        reference.speed_m_per_s(),
        match args.treadmill_speed {
            Some(v) => format!(" (with treadmill belt {v} m/s added)"),
            None => String::new(),
        }
    );
    println!(
        "coordinates: {} of model '{}' found",
        model.dof(),
        model.name()
    );
    if !reference.ignored_columns().is_empty() {
        let ignored = reference.ignored_columns();
        let shown: Vec<&str> = ignored.iter().take(12).map(String::as_str).collect();
        println!(
            "ignored:     {} columns: {}{}",
            ignored.len(),
            shown.join(", "),
            if ignored.len() > 12 { ", ..." } else { "" }
        );
    }
    Ok(())
}
