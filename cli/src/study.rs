//! `gait study STUDY.toml`: the study's hyper-parameter experiments as one command. A study
//! file (`studies/*.toml`) names a base experiment config, the keys each variant changes (a
//! list of variants and/or a grid of any config or scenario key), seeds and a budget per
//! trial. The trials (variant × seed) run here, `parallel` at once, resumably (a finished trial
//! is never rerun; a killed one resumes from its checkpoint), or become Kubernetes Jobs
//! (`--kubernetes DIR`); the summary (`summary.md`, `summary.csv`, `trials.csv`,
//! `index.html` with figures) is rewritten after every trial and by `--summary-only`.

mod kubernetes;
mod plan;
mod runner;
mod summary;

use anyhow::bail;

use crate::args::StudyArgs;
use crate::trial_config;
use plan::Study;

/// Runs (or emits, or summarises) a study.
pub fn run(args: &StudyArgs) -> anyhow::Result<()> {
    let mut study = Study::read(&args.study)?;
    if !args.seeds.is_empty() {
        study.seeds = args.seeds.clone();
    }
    if let Some(budget) = &args.budget {
        budget
            .parse::<crate::train::Budget>()
            .map_err(|e| anyhow::anyhow!("--budget: {e}"))?;
        study.budget = budget.clone();
    }
    if let Some(parallel) = args.parallel {
        study.parallel = parallel;
    }
    let repository = trial_config::repository_of(&args.study)?;
    let shared = trial_config::shared_dir(&repository)?;
    if let Some(out) = &args.kubernetes {
        let trials = kubernetes::write(&study, out, &repository, &shared)?;
        println!(
            "gait study {}: {trials} Jobs and the volume claim in {} (kubectl apply -f {})",
            study.name,
            out.display(),
            out.display()
        );
        return Ok(());
    }
    let study_dir = args.out.join(&study.name);
    std::fs::create_dir_all(&study_dir)?;
    let mut failed = Vec::new();
    if !args.summary_only {
        let mut refresh = || {
            if let Err(e) = summary::write(&study, &study_dir) {
                eprintln!("gait study {}: summary: {e:#}", study.name);
            }
        };
        failed = runner::run(&study, &study_dir, &repository, &shared, &mut refresh)?;
    }
    let finished = summary::write(&study, &study_dir)?;
    println!(
        "gait study {}: {finished} of {} trials finished; {} ({}, trials.csv, index.html)",
        study.name,
        study.trials().len(),
        study_dir.join("summary.md").display(),
        study_dir.join("summary.csv").display()
    );
    if !failed.is_empty() {
        for failure in &failed {
            eprintln!("gait study {}: failed: {failure}", study.name);
        }
        bail!(
            "{} trial(s) failed (above); rerun to retry them",
            failed.len()
        );
    }
    Ok(())
}
