//! A study's summary, from its trials' run directories alone (so `--summary-only` rewrites it
//! at any time, and a cluster's results on the shared volume summarise the same way): per
//! trial the final and best checkpoint as the learner judged them by the scenario's criterion
//! (`checkpoint_scores.csv`), and the env steps and wall time at which the score first reached
//! the study's threshold; per variant the mean ± SD over its seeds. Written as `trials.csv`,
//! `summary.csv`, `summary.md` and `index.html` with the figures (`figures/*.svg`): mean
//! return against env steps and against wall time, and the criterion's score against env
//! steps, one curve per variant (the mean over its seeds).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::plan::{Study, Trial};
use super::runner::{Progress, progress, trial_dir};
use crate::report::chart::{Chart, Line};
use crate::report::page::{Page, Section};
use crate::report::training::{Metrics, RUN_COLOURS, mean_curve};
use crate::train::Budget;

/// One judged checkpoint: a row of `checkpoint_scores.csv`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Judged {
    pub(crate) version: u64,
    pub(crate) env_steps: f64,
    pub(crate) wall_time_s: f64,
    pub(crate) score: f64,
    pub(crate) pass: bool,
    pub(crate) mean_return: f64,
    /// Each check's measured value, in [`Scores::checks`] order.
    pub(crate) measured: Vec<f64>,
}

/// A run's `checkpoint_scores.csv`.
#[derive(Debug, Clone)]
pub(crate) struct Scores {
    /// The criterion's check names.
    pub(crate) checks: Vec<String>,
    /// Every judgement, in the order written.
    pub(crate) judged: Vec<Judged>,
}

impl Scores {
    /// Reads `<run>/checkpoint_scores.csv` (columns `version, env_steps, wall_time_s, score,
    /// pass, mean_return`, then one per check, its name quoted).
    pub(crate) fn read(run: &Path) -> anyhow::Result<Self> {
        let path = run.join("checkpoint_scores.csv");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines
            .next()
            .with_context(|| format!("{}: empty", path.display()))?
            .split(',')
            .collect();
        if header.len() < 6 || header[..6] != FIXED {
            bail!(
                "{}: header {:?}, expected it to start with {FIXED:?}",
                path.display(),
                header
            );
        }
        let checks: Vec<String> = header[6..]
            .iter()
            .map(|h| h.trim_matches('"').to_string())
            .collect();
        let mut judged = Vec::new();
        for (k, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split(',').collect();
            let number = |j: usize| -> anyhow::Result<f64> {
                cells.get(j).and_then(|c| c.parse().ok()).with_context(|| {
                    format!(
                        "{} line {}: column {} ('{}'): expected a number",
                        path.display(),
                        k + 2,
                        j + 1,
                        header.get(j).unwrap_or(&"")
                    )
                })
            };
            if cells.len() != header.len() {
                bail!(
                    "{} line {}: {} cells, expected {} (the header's)",
                    path.display(),
                    k + 2,
                    cells.len(),
                    header.len()
                );
            }
            judged.push(Judged {
                version: number(0)? as u64,
                env_steps: number(1)?,
                wall_time_s: number(2)?,
                score: number(3)?,
                pass: cells[4] == "true",
                mean_return: number(5)?,
                measured: (6..header.len())
                    .map(number)
                    .collect::<anyhow::Result<_>>()?,
            });
        }
        if judged.is_empty() {
            bail!("{}: no checkpoint judged yet", path.display());
        }
        Ok(Self { checks, judged })
    }

    /// The newest judgement.
    pub(crate) fn last(&self) -> &Judged {
        self.judged.last().expect("read refuses an empty file")
    }

    /// The best judgement: the highest score, ties to the higher mean return (the learner's
    /// own rule for `checkpoints/best/`).
    pub(crate) fn best(&self) -> &Judged {
        self.best_within(f64::INFINITY)
            .expect("read refuses an empty file")
    }

    /// The best judgement (as [`Scores::best`]) among those at most `env_steps` into training.
    pub(crate) fn best_within(&self, env_steps: f64) -> Option<&Judged> {
        self.judged
            .iter()
            .filter(|j| j.env_steps <= env_steps)
            .reduce(|best, j| {
                let better = j.score > best.score + 1e-9
                    || ((j.score - best.score).abs() <= 1e-9 && j.mean_return > best.mean_return);
                if better { j } else { best }
            })
    }

    /// The first judgement whose score reached `threshold`.
    pub(crate) fn first_reaching(&self, threshold: f64) -> Option<&Judged> {
        self.judged.iter().find(|j| j.score >= threshold - 1e-9)
    }
}

/// The fixed leading columns of `checkpoint_scores.csv`.
const FIXED: [&str; 6] = [
    "version",
    "env_steps",
    "wall_time_s",
    "score",
    "pass",
    "mean_return",
];

/// A finished trial's numbers.
struct TrialResult {
    trial: Trial,
    scores: Scores,
    run: PathBuf,
}

/// Mean and sample standard deviation (NaN with fewer than 2 values).
fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let sd = if values.len() < 2 {
        f64::NAN
    } else {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    };
    (mean, sd)
}

/// `mean ± sd` with `digits` decimals (`mean` alone for one value, `—` for none).
fn format_mean_sd(values: &[f64], digits: usize) -> String {
    if values.is_empty() {
        return "—".into();
    }
    match mean_sd(values) {
        (mean, sd) if sd.is_nan() => format!("{mean:.digits$}"),
        (mean, sd) => format!("{mean:.digits$} ± {sd:.digits$}"),
    }
}

/// Writes the summary of the finished trials in `study_dir`; returns how many there are.
pub(crate) fn write(study: &Study, study_dir: &Path) -> anyhow::Result<usize> {
    let budget: Budget = study
        .budget
        .parse()
        .map_err(|e| anyhow::anyhow!("budget: {e}"))?;
    let mut results = Vec::new();
    for trial in study.trials() {
        let run = trial_dir(study_dir, study, &trial).join("run");
        if progress(&run, budget) != Progress::Finished {
            continue;
        }
        let scores = Scores::read(&run)?;
        results.push(TrialResult { trial, scores, run });
    }
    std::fs::create_dir_all(study_dir.join("figures"))?;
    write_trials_csv(study, &results, &study_dir.join("trials.csv"))?;
    let table = variant_table(study, &results);
    write_summary_csv(&table, &study_dir.join("summary.csv"))?;
    let markdown = markdown(study, &table, common_env_steps(&results));
    std::fs::write(study_dir.join("summary.md"), &markdown)?;
    page(study, &results, &table)?.write(study_dir)?;
    Ok(results.len())
}

/// The env steps every finished trial trained at least (0 without any): scores up to there
/// compare variants at equal experience, where the budget in wall time gives fast variants
/// more of it.
fn common_env_steps(results: &[TrialResult]) -> f64 {
    results
        .iter()
        .map(|r| r.scores.last().env_steps)
        .reduce(f64::min)
        .unwrap_or(0.0)
}

/// Per variant: its finished trials' numbers, aggregated.
struct VariantRow {
    name: String,
    title: String,
    seeds: usize,
    checks: Vec<String>,
    best_score: Vec<f64>,
    /// Each seed's best score within [`common_env_steps`].
    best_score_common: Vec<f64>,
    final_score: Vec<f64>,
    best_passes: usize,
    /// Per check, each seed's best-checkpoint value.
    best_measured: Vec<Vec<f64>>,
    reached_env_steps: Vec<f64>,
    reached_wall_time_s: Vec<f64>,
    env_steps: Vec<f64>,
    wall_time_s: Vec<f64>,
    final_return: Vec<f64>,
}

fn variant_table(study: &Study, results: &[TrialResult]) -> Vec<VariantRow> {
    let common = common_env_steps(results);
    study
        .variants
        .iter()
        .enumerate()
        .map(|(k, variant)| {
            let mine: Vec<&TrialResult> = results.iter().filter(|r| r.trial.variant == k).collect();
            let checks = mine
                .first()
                .map(|r| r.scores.checks.clone())
                .unwrap_or_default();
            let of = |f: &dyn Fn(&TrialResult) -> f64| mine.iter().map(|r| f(r)).collect();
            let reached: Vec<&Judged> = mine
                .iter()
                .filter_map(|r| r.scores.first_reaching(study.threshold_score))
                .collect();
            VariantRow {
                name: variant.name.clone(),
                title: variant.title.clone(),
                seeds: mine.len(),
                best_measured: (0..checks.len())
                    .map(|c| {
                        mine.iter()
                            .filter_map(|r| r.scores.best().measured.get(c).copied())
                            .collect()
                    })
                    .collect(),
                checks,
                best_score: of(&|r| r.scores.best().score),
                best_score_common: mine
                    .iter()
                    .filter_map(|r| r.scores.best_within(common).map(|j| j.score))
                    .collect(),
                final_score: of(&|r| r.scores.last().score),
                best_passes: mine.iter().filter(|r| r.scores.best().pass).count(),
                reached_env_steps: reached.iter().map(|j| j.env_steps).collect(),
                reached_wall_time_s: reached.iter().map(|j| j.wall_time_s).collect(),
                env_steps: of(&|r| r.scores.last().env_steps),
                wall_time_s: of(&|r| r.scores.last().wall_time_s),
                final_return: of(&|r| r.scores.last().mean_return),
            }
        })
        .collect()
}

fn write_trials_csv(study: &Study, results: &[TrialResult], path: &Path) -> anyhow::Result<()> {
    let checks = results
        .first()
        .map(|r| r.scores.checks.clone())
        .unwrap_or_default();
    let mut text = String::from(
        "variant,seed,env_steps,wall_time_s,final_version,final_score,final_pass,\
         final_mean_return,best_version,best_score,best_pass,best_mean_return",
    );
    for check in &checks {
        write!(text, ",\"best: {check}\"")?;
    }
    text.push_str(",threshold_score,threshold_env_steps,threshold_wall_time_s\n");
    for r in results {
        let (last, best) = (r.scores.last(), r.scores.best());
        write!(
            text,
            "{},{},{:.0},{:.1},{},{:.4},{},{:.3},{},{:.4},{},{:.3}",
            study.variants[r.trial.variant].name,
            r.trial.seed,
            last.env_steps,
            last.wall_time_s,
            last.version,
            last.score,
            last.pass,
            last.mean_return,
            best.version,
            best.score,
            best.pass,
            best.mean_return
        )?;
        for value in &best.measured {
            write!(text, ",{value:.4}")?;
        }
        let reached = r.scores.first_reaching(study.threshold_score);
        writeln!(
            text,
            ",{},{},{}",
            study.threshold_score,
            reached.map_or(String::new(), |j| format!("{:.0}", j.env_steps)),
            reached.map_or(String::new(), |j| format!("{:.1}", j.wall_time_s))
        )?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn write_summary_csv(table: &[VariantRow], path: &Path) -> anyhow::Result<()> {
    let checks = table
        .iter()
        .find(|v| !v.checks.is_empty())
        .map(|v| v.checks.clone())
        .unwrap_or_default();
    let mut text = String::from(
        "variant,title,seeds,best_score_mean,best_score_sd,final_score_mean,final_score_sd,\
         best_score_common_env_steps_mean,best_score_common_env_steps_sd,best_passes",
    );
    for check in &checks {
        write!(text, ",\"best: {check} mean\",\"best: {check} sd\"")?;
    }
    text.push_str(
        ",reached,reached_env_steps_mean,reached_wall_time_s_mean,env_steps_mean,\
         wall_time_s_mean,final_mean_return_mean,final_mean_return_sd\n",
    );
    let cell = |v: f64| {
        if v.is_nan() {
            String::new()
        } else {
            format!("{v:.4}")
        }
    };
    for v in table {
        let pair = |values: &[f64]| {
            if values.is_empty() {
                ",".to_string()
            } else {
                let (m, s) = mean_sd(values);
                format!("{},{}", cell(m), cell(s))
            }
        };
        write!(
            text,
            "{},\"{}\",{},{},{},{},{}",
            v.name,
            v.title.replace('"', "'"),
            v.seeds,
            pair(&v.best_score),
            pair(&v.final_score),
            pair(&v.best_score_common),
            v.best_passes
        )?;
        for c in 0..checks.len() {
            write!(
                text,
                ",{}",
                pair(v.best_measured.get(c).map_or(&[][..], Vec::as_slice))
            )?;
        }
        let mean = |values: &[f64]| {
            if values.is_empty() {
                String::new()
            } else {
                cell(mean_sd(values).0)
            }
        };
        writeln!(
            text,
            ",{},{},{},{},{},{}",
            v.reached_env_steps.len(),
            mean(&v.reached_env_steps),
            mean(&v.reached_wall_time_s),
            mean(&v.env_steps),
            mean(&v.wall_time_s),
            pair(&v.final_return)
        )?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// The Markdown table (the README's): one row per variant.
fn markdown(study: &Study, table: &[VariantRow], common_env_steps: f64) -> String {
    let checks = table
        .iter()
        .find(|v| !v.checks.is_empty())
        .map(|v| v.checks.clone())
        .unwrap_or_default();
    let mut text = format!(
        "### {}\n\nBudget {} per trial, seeds {:?}; base `{}`. Best and final: the learner's \
         judgement of its checkpoints by the scenario's criterion (score 0–1, 1 = PASS), mean ± \
         SD over seeds; the checks are the best checkpoint's. \"Best by {:.2} M\": the best score \
         within the env steps every trial reached (equal experience, where the equal wall time \
         gives faster variants more).\n\n| variant | seeds | best score | final score | best by \
         {:.2} M env steps |",
        study.title,
        study.budget,
        study.seeds,
        study.config.display(),
        common_env_steps * 1e-6,
        common_env_steps * 1e-6
    );
    for check in &checks {
        write!(text, " {check} |").unwrap();
    }
    write!(
        text,
        " PASS | score ≥ {} reached: seeds, env steps (M), min | env steps (M) |\n|---|---|---|---|",
        study.threshold_score
    )
    .unwrap();
    text.push_str(&"---|".repeat(checks.len() + 4));
    text.push('\n');
    for v in table {
        let reached = if v.reached_env_steps.is_empty() {
            format!("0 of {}", v.seeds)
        } else {
            format!(
                "{} of {}: {}, {}",
                v.reached_env_steps.len(),
                v.seeds,
                format_mean_sd(
                    &v.reached_env_steps
                        .iter()
                        .map(|s| s * 1e-6)
                        .collect::<Vec<_>>(),
                    2
                ),
                format_mean_sd(
                    &v.reached_wall_time_s
                        .iter()
                        .map(|s| s / 60.0)
                        .collect::<Vec<_>>(),
                    1
                )
            )
        };
        write!(
            text,
            "| {} | {} | {} | {} | {} |",
            v.title,
            v.seeds,
            format_mean_sd(&v.best_score, 3),
            format_mean_sd(&v.final_score, 3),
            format_mean_sd(&v.best_score_common, 3)
        )
        .unwrap();
        for c in 0..checks.len() {
            let values = v.best_measured.get(c).map_or(&[][..], Vec::as_slice);
            write!(text, " {} |", format_mean_sd(values, 2)).unwrap();
        }
        writeln!(
            text,
            " {} of {} | {reached} | {} |",
            v.best_passes,
            v.seeds,
            format_mean_sd(&v.env_steps.iter().map(|s| s * 1e-6).collect::<Vec<_>>(), 2)
        )
        .unwrap();
    }
    text
}

/// The study's page: the table and the curves per variant.
fn page(study: &Study, results: &[TrialResult], table: &[VariantRow]) -> anyhow::Result<Page> {
    let mut page = Page::new(&format!("gait study {}: {}", study.name, study.title));
    page.intro(&format!(
        "{} finished trials; budget {} per trial; base config {}. Curves: the mean over each \
         variant's seeds.",
        results.len(),
        study.budget,
        study.config.display()
    ));
    let mut section = Section::new(
        "Variants",
        "Best and final checkpoint by the scenario's criterion (mean ± SD over seeds).",
    );
    let rows = table
        .iter()
        .map(|v| {
            vec![
                v.title.clone(),
                v.seeds.to_string(),
                format_mean_sd(&v.best_score, 3),
                format_mean_sd(&v.final_score, 3),
                format!("{} of {}", v.best_passes, v.seeds),
                format_mean_sd(&v.final_return, 2),
            ]
        })
        .collect();
    section.table(
        &[
            "variant",
            "seeds",
            "best score",
            "final score",
            "PASS",
            "final mean return",
        ],
        rows,
    );
    let return_steps = curves(
        study,
        results,
        ("mean return", "per episode", "env steps (M)"),
        &|r| return_curve(r, "env_steps", 1e-6),
    )?;
    let return_time = curves(
        study,
        results,
        ("mean return", "per episode", "wall time (min)"),
        &|r| return_curve(r, "time_s", 1.0 / 60.0),
    )?;
    let score = curves(
        study,
        results,
        ("criterion score", "0–1 (1: PASS)", "env steps (M)"),
        &|r| {
            Ok(r.scores
                .judged
                .iter()
                .map(|j| (j.env_steps * 1e-6, j.score))
                .collect())
        },
    )?;
    section.figure("return", return_steps);
    section.figure("return_time", return_time);
    section.figure("score", score);
    page.push(section);
    Ok(page)
}

/// A curve: (x, y) points, x increasing.
type Curve = Vec<(f64, f64)>;

/// One chart (title, y label, x label) with a line per variant: the mean over its seeds of
/// the curve `pick` gives for each trial.
fn curves(
    study: &Study,
    results: &[TrialResult],
    (title, y_label, x_label): (&str, &str, &str),
    pick: &dyn Fn(&TrialResult) -> anyhow::Result<Curve>,
) -> anyhow::Result<Chart> {
    let mut chart = Chart::new(title, x_label, y_label);
    for (k, variant) in study.variants.iter().enumerate() {
        let series: Vec<Curve> = results
            .iter()
            .filter(|r| r.trial.variant == k)
            .map(pick)
            .collect::<anyhow::Result<_>>()?;
        let points = mean_curve(&series);
        if points.is_empty() {
            continue;
        }
        chart.lines.push(Line {
            label: variant.name.clone(),
            points,
            colour: RUN_COLOURS[k % RUN_COLOURS.len()],
            dashed: k >= RUN_COLOURS.len(),
        });
    }
    Ok(chart)
}

/// A trial's mean return against its `metrics.csv` column `x`, scaled by `scale`.
fn return_curve(r: &TrialResult, x: &str, scale: f64) -> anyhow::Result<Curve> {
    let m = Metrics::read(&r.run)?;
    let (Some(xs), Some(ys)) = (m.column(x), m.column("mean_return")) else {
        bail!("{}: no {x} or mean_return column", r.run.display());
    };
    Ok(xs
        .iter()
        .map(|v| v * scale)
        .zip(ys.iter().copied())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_give_the_last_the_best_and_the_first_reaching() {
        let dir = std::env::temp_dir().join(format!("gait-study-scores-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("checkpoint_scores.csv"),
            "version,env_steps,wall_time_s,score,pass,mean_return,\"time without falling (s)\"\n\
             20,1000,10.0,0.2000,false,1.0,2.0\n40,2000,20.0,0.9000,false,3.0,20.0\n\
             60,3000,30.0,0.9000,false,4.0,21.0\n80,4000,40.0,0.5000,false,9.0,8.0\n",
        )
        .unwrap();
        let scores = Scores::read(&dir).unwrap();
        assert_eq!(scores.checks, ["time without falling (s)"]);
        assert_eq!(scores.last().version, 80);
        assert_eq!(scores.best().version, 60, "ties go to the higher return");
        assert_eq!(scores.best_within(2500.0).unwrap().version, 40);
        assert!(scores.best_within(500.0).is_none());
        assert_eq!(scores.first_reaching(0.85).unwrap().env_steps, 2000.0);
        assert!(scores.first_reaching(0.95).is_none());
        std::fs::write(
            dir.join("checkpoint_scores.csv"),
            "version,env_steps,wall_time_s,score,pass,mean_return\n20,1000,x,0.2,false,1.0\n",
        )
        .unwrap();
        let error = Scores::read(&dir).unwrap_err().to_string();
        assert!(
            error.contains("line 2") && error.contains("wall_time_s"),
            "{error}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn means_and_deviations_are_the_samples() {
        assert_eq!(format_mean_sd(&[1.0, 3.0], 2), "2.00 ± 1.41");
        assert_eq!(format_mean_sd(&[1.0], 1), "1.0");
        assert_eq!(format_mean_sd(&[], 1), "—");
    }
}
