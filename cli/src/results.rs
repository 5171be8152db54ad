//! `gait results`: reproduces the results table. For each row of the suite file
//! (`configs/results.toml`) and each of its seeds it trains the row's config with `gait train`
//! for the row's budget (its scenario changed as the row says, e.g. a recorded reference from
//! the shared data), evaluates the run's best checkpoint by the scenario's criterion from
//! phase 0 and from 5 random phases, and writes `results.csv` and `results.md` (the README's
//! table) in the output directory, and a filmstrip of each row's phase-0 episode (first seed)
//! in the figures directory.

mod suite;
mod table;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, bail};
use gait_actor::criteria;
use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
use gait_proto::v1::EvaluateResponse;
use rand::{RngExt, SeedableRng};
use sim_core::Table;
use sim_core::task::{ScenarioConfig, ScenarioKind, TaskEnv};

use crate::args::{ResultsArgs, ViewArgs};
use crate::trial_config;
use suite::{Row, Suite};
use table::Result as RunResult;

/// Random starting phases evaluated besides phase 0.
const RANDOM_PHASES: usize = 5;
/// Longest stretch of an episode drawn in a filmstrip, s.
const FILMSTRIP_S: f64 = 3.0;

/// Runs the suite and writes the tables.
pub fn run(args: &ResultsArgs) -> anyhow::Result<()> {
    let suite = Suite::read(&args.suite)?;
    let repository = trial_config::repository_of(&args.suite)?;
    let shared = trial_config::shared_dir(&repository)?;
    let rows: Vec<&Row> = suite
        .rows
        .iter()
        .filter(|r| args.only.is_empty() || args.only.contains(&r.name))
        .collect();
    if rows.is_empty() {
        bail!(
            "no row of {} is named {:?}",
            args.suite.display(),
            args.only
        );
    }
    std::fs::create_dir_all(&args.out)?;
    std::fs::create_dir_all(&args.figures)?;
    let mut results = Vec::new();
    let total: usize = rows.iter().map(|r| seeds(r, args).len()).sum();
    let started = Instant::now();
    for row in rows {
        for (k, seed) in seeds(row, args).into_iter().enumerate() {
            println!(
                "gait results: [{}/{total}] {} seed {seed}, budget {} ({:.0} min so far)",
                results.len() + 1,
                row.name,
                args.budget.as_deref().unwrap_or(&row.budget),
                started.elapsed().as_secs_f64() / 60.0
            );
            match run_one(args, row, seed, &repository, &shared, k == 0) {
                Ok(result) => {
                    println!(
                        "gait results: {} seed {seed}: phase 0 {}, random phases {} of {} pass",
                        row.name,
                        if result.phase0.pass { "PASS" } else { "FAIL" },
                        result.random_phases.iter().filter(|v| v.pass).count(),
                        result.random_phases.len()
                    );
                    results.push(result);
                }
                Err(e) => eprintln!("gait results: {} seed {seed} failed: {e:#}", row.name),
            }
            let (csv, markdown) = (args.out.join("results.csv"), args.out.join("results.md"));
            table::write_csv(&csv, &results)?;
            table::write_markdown(&markdown, &results)?;
        }
    }
    println!(
        "gait results: {} of {total} runs in {:.0} min; {} and {}",
        results.len(),
        started.elapsed().as_secs_f64() / 60.0,
        args.out.join("results.csv").display(),
        args.out.join("results.md").display()
    );
    if results.len() < total {
        bail!("{} run(s) failed (above)", total - results.len());
    }
    Ok(())
}

fn seeds(row: &Row, args: &ResultsArgs) -> Vec<u64> {
    if args.seeds.is_empty() {
        row.seeds.clone()
    } else {
        args.seeds.clone()
    }
}

/// Trains (unless `--evaluate-only`) and evaluates one row × seed.
fn run_one(
    args: &ResultsArgs,
    row: &Row,
    seed: u64,
    repository: &Path,
    shared: &Path,
    draw: bool,
) -> anyhow::Result<RunResult> {
    let dir = args.out.join(&row.name).join(format!("seed-{seed}"));
    let run_dir = dir.join("run");
    let budget_file = dir.join("budget");
    let budget = if args.evaluate_only {
        std::fs::read_to_string(&budget_file)
            .with_context(|| {
                format!(
                    "{} was not trained (no {})",
                    dir.display(),
                    budget_file.display()
                )
            })?
            .trim()
            .to_string()
    } else {
        let budget = args.budget.clone().unwrap_or_else(|| row.budget.clone());
        let config =
            trial_config::write(&row.config, seed, &row.changes(), repository, shared, &dir)?;
        if run_dir.exists() {
            std::fs::remove_dir_all(&run_dir)?;
        }
        std::fs::write(&budget_file, &budget)?;
        train(&config, row.actors, &budget, &run_dir)?;
        budget
    };
    let (loaded, scenario) = crate::eval::locate(&run_dir, false)?;
    let version = loaded.policy.version();
    let mut policy = loaded.policy;
    let duration_s = criteria::evaluation_duration_s(&scenario);
    let mut evaluate = |phase: f64, trajectory: bool| -> anyhow::Result<EvaluateResponse> {
        let options = EvaluateOptions {
            episodes: scenario.criterion.episodes,
            duration_s,
            seed,
            trajectory,
            initial_phase: phase,
        };
        Ok(evaluate_policy(&scenario, &mut policy, &options)?)
    };
    let phase0 = evaluate(0.0, draw)?;
    let verdict = criteria::judge(&scenario, &phase0);
    crate::eval::print_verdict(&scenario, &verdict);
    let mut random_phases = Vec::new();
    if scenario.kind == ScenarioKind::Imitation {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9);
        for _ in 0..RANDOM_PHASES {
            let phase: f64 = rng.random_range(0.0..1.0);
            random_phases.push(criteria::judge(&scenario, &evaluate(phase, false)?));
        }
    }
    if draw {
        filmstrip(
            &phase0,
            &scenario,
            &dir,
            &args.figures.join(format!("{}.svg", row.name)),
        )?;
    }
    let (wall_time_s, env_steps) = run_totals(&run_dir)?;
    let first_pass_s = first_pass_s(&run_dir.join("checkpoint_scores.csv"));
    Ok(RunResult {
        row: row.name.clone(),
        title: row.title.clone(),
        seed,
        budget,
        goal: row.goal.clone(),
        wall_time_s,
        first_pass_s,
        env_steps,
        version,
        cost_of_transport_j_per_kg_m: phase0
            .episodes
            .first()
            .map_or(0.0, |e| e.cost_of_transport_j_per_kg_m),
        phase0: verdict,
        random_phases,
    })
}

/// `gait train CONFIG --actors N --budget B --run-dir DIR`, its output on this terminal.
fn train(config: &Path, actors: usize, budget: &str, run_dir: &Path) -> anyhow::Result<()> {
    let gait = std::env::current_exe()?;
    let status = Command::new(&gait)
        .arg("train")
        .arg(config)
        .args([
            "--actors",
            &actors.to_string(),
            "--budget",
            budget,
            "--run-dir",
        ])
        .arg(run_dir)
        .status()
        .with_context(|| format!("starting {} train", gait.display()))?;
    if !status.success() {
        bail!("gait train {} ended with {status}", config.display());
    }
    Ok(())
}

/// Training wall time of the first checkpoint the learner judged PASS, s, from the run's
/// `checkpoint_scores.csv` (columns `version, env_steps, wall_time_s, score, pass, …`).
fn first_pass_s(scores: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(scores).ok()?;
    text.lines().skip(1).find_map(|line| {
        let fields: Vec<&str> = line.split(',').collect();
        (fields.get(4) == Some(&"true"))
            .then(|| fields.get(2)?.parse().ok())
            .flatten()
    })
}

/// Training wall time, s, and environment steps of the run's newest checkpoint.
pub(crate) fn run_totals(run_dir: &Path) -> anyhow::Result<(f64, u64)> {
    let newest = crate::eval::checkpoint_versions(run_dir)?
        .pop()
        .with_context(|| format!("no checkpoint in {}", run_dir.join("checkpoints").display()))?;
    let file = newest.join(gait_proto::manifest::STATE_FILE);
    let state: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?,
    )?;
    Ok((
        state["wall_time_s"].as_f64().unwrap_or(0.0),
        state["env_steps"].as_u64().unwrap_or(0),
    ))
}

/// Writes the reference of an imitation scenario from phase 0 over `duration_s` to `out`
/// (OpenSim `.mot`, radians), the pelvis advanced by each repeat; `None` for other kinds.
fn write_reference(
    scenario: &ScenarioConfig,
    duration_s: f64,
    out: &Path,
) -> anyhow::Result<Option<PathBuf>> {
    let mut config = scenario.clone();
    config.episode.random_phase = false;
    config.episode.initial_phase = 0.0;
    let TaskEnv::Imitation(env) = TaskEnv::new(&config)? else {
        return Ok(None);
    };
    let model = env.model();
    let mut columns = vec!["time".to_string()];
    columns.extend((0..model.dof()).map(|i| model.free_coordinate(i).name.clone()));
    let mut table = Table::new("gait results: reference", columns);
    let dt = config.episode.control_interval_s;
    let (mut q, mut qd) = (vec![0.0; model.dof()], vec![0.0; model.dof()]);
    let steps = (duration_s / dt).round() as usize;
    for step in 0..=steps {
        env.reference()
            .pose(env.start_sample() + step, &mut q, &mut qd);
        let mut row = vec![step as f64 * dt];
        row.extend_from_slice(&q);
        table.push_row(row);
    }
    table
        .write(out)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(Some(out.to_path_buf()))
}

/// Writes the phase-0 episode as `dir/eval.mot` and draws its first seconds into `out`, over
/// the reference (green).
fn filmstrip(
    response: &EvaluateResponse,
    scenario: &ScenarioConfig,
    dir: &Path,
    out: &Path,
) -> anyhow::Result<()> {
    if scenario.kind == ScenarioKind::Pendulum {
        return Ok(());
    }
    let motion = dir.join("eval");
    crate::eval::write_trajectory(response, &motion)?;
    let length = response.episodes.first().map_or(0.0, |e| e.duration_s);
    let reference = write_reference(scenario, length, &dir.join("reference.mot"))?;
    crate::view::run(&ViewArgs {
        motion: motion.with_extension("mot"),
        reference,
        out: out.to_path_buf(),
        model: scenario.model.source.clone(),
        frames: 12,
        treadmill_speed: None,
        on_ground: false,
        start: None,
        end: Some(length.min(FILMSTRIP_S)),
    })
}
