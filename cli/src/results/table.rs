//! The results table of `gait results`: one row per scenario × seed, as CSV (every check's
//! measured value in its own column) and as the Markdown table the README shows.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use gait_actor::criteria::{Bound, Verdict, names};

/// Every check a criterion can hold, in column order.
const CHECKS: [&str; 11] = [
    names::TIME,
    names::JOINT_RMSE,
    names::COM_RMSE,
    names::SPEED_ERROR,
    names::SPEED_RATIO,
    names::FLIGHT,
    names::COM_RISE,
    names::JUMPS,
    names::METABOLIC,
    names::ON_TARGET,
    names::RETURN,
];

/// What one run of a row gave.
#[derive(Debug, Clone)]
pub(crate) struct Result {
    /// The row's name.
    pub(crate) row: String,
    /// The row's title.
    pub(crate) title: String,
    /// The seed.
    pub(crate) seed: u64,
    /// The training budget.
    pub(crate) budget: String,
    /// The wall-time goal.
    pub(crate) goal: String,
    /// Training wall time, s.
    pub(crate) wall_time_s: f64,
    /// Training wall time of the first checkpoint the learner judged PASS, s.
    pub(crate) first_pass_s: Option<f64>,
    /// Environment steps trained.
    pub(crate) env_steps: u64,
    /// Policy version of the checkpoint evaluated.
    pub(crate) version: u64,
    /// Its verdict from phase 0.
    pub(crate) phase0: Verdict,
    /// Its verdicts from the random phases.
    pub(crate) random_phases: Vec<Verdict>,
    /// Cost of transport of the phase-0 episode, J/(kg·m) (0 when not measured).
    pub(crate) cost_of_transport_j_per_kg_m: f64,
}

impl Result {
    fn random_passes(&self) -> usize {
        self.random_phases.iter().filter(|v| v.pass).count()
    }
}

/// Writes the CSV of `results`.
pub(crate) fn write_csv(path: &Path, results: &[Result]) -> anyhow::Result<()> {
    let mut text = String::from(
        "row,title,seed,budget,wall_time_s,first_pass_s,env_steps,policy_version,pass_phase0,\
         random_phases_passed,random_phases,score_phase0",
    );
    for check in CHECKS {
        write!(text, ",\"{check}\"")?;
    }
    text.push_str(",cost_of_transport_j_per_kg_m\n");
    for r in results {
        write!(
            text,
            "{},\"{}\",{},{},{:.0},{},{},{},{},{},{},{:.4}",
            r.row,
            r.title,
            r.seed,
            r.budget,
            r.wall_time_s,
            r.first_pass_s.map_or(String::new(), |s| format!("{s:.0}")),
            r.env_steps,
            r.version,
            r.phase0.pass,
            r.random_passes(),
            r.random_phases.len(),
            r.phase0.score
        )?;
        for check in CHECKS {
            match r.phase0.check(check) {
                Some(c) => write!(text, ",{:.4}", c.measured)?,
                None => text.push(','),
            }
        }
        writeln!(text, ",{:.3}", r.cost_of_transport_j_per_kg_m)?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Writes the Markdown table of `results`.
pub(crate) fn write_markdown(path: &Path, results: &[Result]) -> anyhow::Result<()> {
    let mut text = String::from(
        "| scenario | seed | budget (goal) | trained | first PASS | env steps | measured (phase 0) \
         vs goal | phase 0 | random phases |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        let checks: Vec<String> = r.phase0.checks.iter().map(describe).collect();
        writeln!(
            text,
            "| {} | {} | {} ({}) | {:.1} min | {} | {:.2} M | {} | **{}** | {} of {} pass |",
            r.title,
            r.seed,
            r.budget,
            if r.goal.is_empty() { "–" } else { &r.goal },
            r.wall_time_s / 60.0,
            r.first_pass_s
                .map_or("never".to_string(), |s| format!("{:.1} min", s / 60.0)),
            r.env_steps as f64 / 1e6,
            checks.join("; "),
            if r.phase0.pass { "PASS" } else { "FAIL" },
            r.random_passes(),
            r.random_phases.len()
        )?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// `name value (≤ goal) ✓/✗`.
fn describe(check: &gait_actor::criteria::Check) -> String {
    let bound = match check.bound {
        Bound::AtLeast => "≥",
        Bound::AtMost => "≤",
    };
    format!(
        "{} {} ({bound} {}) {}",
        check.name,
        significant(check.measured),
        significant(check.goal),
        if check.pass { "✓" } else { "✗" }
    )
}

/// A number with about three significant digits.
fn significant(value: f64) -> String {
    let magnitude = value.abs();
    if magnitude >= 100.0 {
        format!("{value:.0}")
    } else if magnitude >= 10.0 {
        format!("{value:.1}")
    } else {
        format!("{value:.2}")
    }
}
