//! `gait eval`: deterministic episodes of a trained policy, from a running learner (`Evaluate`
//! over gRPC; the learner returns its scenario with them) or from a checkpoint on disk (run
//! here, without libtorch, once the checkpoint's files match their checksums and its weights
//! are finite; a run's best checkpoint unless told otherwise), with the gait measures printed,
//! the scenario's criterion as PASS/FAIL per check, and the first episode's motion written as
//! OpenSim `.mot` and CSV.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use gait_actor::PolicyNetwork;
use gait_actor::criteria::{self, BEST_DIR, BestEvaluation, Bound, EVALUATION_FILE, Verdict};
use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
use gait_proto::manifest::{self, Integrity, STATE_FILE};
use gait_proto::policy_file::{holds_policy, read_policy};
use gait_proto::v1::{EvaluateRequest, EvaluateResponse};
use sim_core::Table;
use sim_core::task::ScenarioConfig;

use crate::args::EvalArgs;

/// Runs the evaluation and prints it; from a checkpoint, with the scenario's criterion
/// (PASS/FAIL per check).
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let response = match (&args.learner, &args.checkpoint) {
        (Some(url), None) => {
            let response = remote(args, url)?;
            print(&response);
            let scenario = ScenarioConfig::parse(&response.scenario_toml, "the learner's scenario")
                .context("the scenario the learner returned with its evaluation")?;
            print_verdict(&scenario, &criteria::judge(&scenario, &response));
            response
        }
        (None, Some(dir)) => {
            let (loaded, scenario) = locate(dir, args.newest)?;
            let response = local(args, loaded, &scenario)?;
            print(&response);
            print_verdict(&scenario, &criteria::judge(&scenario, &response));
            response
        }
        _ => bail!("give exactly one of --learner URL or --checkpoint DIR"),
    };
    if let Some(out) = &args.out {
        write_trajectory(&response, out)?;
    }
    Ok(())
}

/// The episodes run by the learner at `url` (`Evaluate`): as many and as long as the scenario's
/// criterion says unless the arguments say otherwise.
fn remote(args: &EvalArgs, url: &str) -> anyhow::Result<EvaluateResponse> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let channel = crate::remote::connect(url, &args.credentials).await?;
        let mut client = crate::remote::learner(channel);
        let token = crate::remote::token(&args.credentials)?;
        let request = crate::remote::authorized(
            EvaluateRequest {
                episodes: args.episodes.unwrap_or(0),
                duration_s: args.duration.unwrap_or(0.0),
                seed: args.seed,
                trajectory: args.out.is_some(),
                initial_phase: args.phase,
                // `--duration 0` asks for the horizon, which the criterion's 0 does not mean.
                by_criterion: args.duration != Some(0.0),
            },
            token.as_deref(),
        )?;
        let response = client.evaluate(request).await.map_err(|status| {
            anyhow::anyhow!("Evaluate: {}: {}", status.code(), status.message())
        })?;
        Ok(response.into_inner())
    })
}

/// A checkpoint's policy, verified and ready to act.
pub(crate) struct Loaded {
    /// The checkpoint directory.
    pub(crate) checkpoint: PathBuf,
    /// Its policy.
    pub(crate) policy: PolicyNetwork,
}

/// The policy of the checkpoint `dir`, once its files match their manifest (sizes and SHA-256;
/// `gait_proto::manifest`) and its weights are finite.
fn load(dir: &Path) -> anyhow::Result<Loaded> {
    let verified = manifest::verify(dir)?;
    if verified.integrity == Integrity::SizesOnly {
        eprintln!(
            "gait eval: checkpoint {} was written before checksums: only its files' sizes are \
             checked",
            dir.display()
        );
    }
    let (architecture, update) = read_policy(dir)?;
    let policy = PolicyNetwork::from_update(&architecture, &update)
        .with_context(|| format!("the policy in {}", dir.display()))?;
    Ok(Loaded {
        checkpoint: dir.to_path_buf(),
        policy,
    })
}

/// The checkpoint to evaluate and its run's scenario, for `dir`: a checkpoint itself (refused
/// when it does not verify), or a run directory: its best checkpoint (`checkpoints/best/`,
/// judged by the learner), or with `newest` (or when it has no valid best) its newest
/// checkpoint that verifies. The choice is said on stdout, each skipped one on stderr.
pub(crate) fn locate(dir: &Path, newest: bool) -> anyhow::Result<(Loaded, ScenarioConfig)> {
    let is_checkpoint = holds_policy(dir) || dir.join(STATE_FILE).is_file();
    let run = if is_checkpoint {
        dir.parent()
            .and_then(Path::parent)
            .context("a checkpoint directory lies in <run>/checkpoints/")?
    } else {
        dir
    };
    let scenario = ScenarioConfig::read(&run.join("scenario.toml"))?;
    if is_checkpoint {
        let loaded =
            load(dir).with_context(|| format!("checkpoint {} cannot be used", dir.display()))?;
        return Ok((loaded, scenario));
    }
    if !newest {
        let best = dir.join("checkpoints").join(BEST_DIR);
        match best_checkpoint(&best) {
            Ok((loaded, evaluation)) => {
                println!(
                    "using the best checkpoint {} (policy version {}, judged by the learner at \
                     {} env steps: score {:.3}, {}); --newest for the newest",
                    loaded.checkpoint.display(),
                    evaluation.version,
                    evaluation.env_steps,
                    evaluation.verdict.score,
                    if evaluation.verdict.pass {
                        "PASS"
                    } else {
                        "FAIL"
                    }
                );
                return Ok((loaded, scenario));
            }
            Err(e) if best.exists() => {
                eprintln!(
                    "gait eval: the best checkpoint cannot be used: {e:#}; taking the newest"
                );
            }
            Err(_) => println!(
                "the run has no best checkpoint (written by learners before issue 15): using \
                 the newest"
            ),
        }
    }
    Ok((newest_checkpoint(dir)?, scenario))
}

/// The run's best checkpoint and the learner's judgement of it.
fn best_checkpoint(best: &Path) -> anyhow::Result<(Loaded, BestEvaluation)> {
    let loaded = load(best)?;
    let file = best.join(EVALUATION_FILE);
    let evaluation: BestEvaluation = serde_json::from_slice(
        &std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?,
    )
    .with_context(|| format!("{}: malformed", file.display()))?;
    Ok((loaded, evaluation))
}

/// The newest checkpoint of the run `dir` that verifies; each newer one is named on stderr
/// with why it was skipped.
fn newest_checkpoint(dir: &Path) -> anyhow::Result<Loaded> {
    let checkpoints = dir.join("checkpoints");
    let versions = checkpoint_versions(dir)?;
    let mut skipped = 0;
    for version in versions.iter().rev() {
        match load(version) {
            Ok(loaded) => {
                println!(
                    "using {}, the newest valid checkpoint ({skipped} newer skipped)",
                    loaded.checkpoint.display()
                );
                return Ok(loaded);
            }
            Err(e) => {
                eprintln!(
                    "gait eval: skipping checkpoint {}: {e:#}",
                    version.display()
                );
                skipped += 1;
            }
        }
    }
    if skipped == 0 {
        bail!("no checkpoint in {}", checkpoints.display());
    }
    bail!(
        "no valid checkpoint in {}: all {skipped} were skipped (above)",
        checkpoints.display()
    )
}

/// The version directories (digits only) of the run `dir`'s checkpoints, oldest first.
pub(crate) fn checkpoint_versions(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut versions: Vec<PathBuf> = std::fs::read_dir(dir.join("checkpoints"))
        .with_context(|| {
            format!(
                "{} is neither a checkpoint nor a run directory",
                dir.display()
            )
        })?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        })
        .collect();
    versions.sort();
    Ok(versions)
}

/// The episodes run here with the policy `loaded` on `scenario`: as many and as long as the
/// scenario's criterion says unless the arguments say otherwise.
fn local(
    args: &EvalArgs,
    loaded: Loaded,
    scenario: &ScenarioConfig,
) -> anyhow::Result<EvaluateResponse> {
    let Loaded {
        checkpoint,
        mut policy,
    } = loaded;
    println!(
        "checkpoint {} (policy version {}), scenario '{}'",
        checkpoint.display(),
        policy.version(),
        scenario.name
    );
    Ok(evaluate_policy(
        scenario,
        &mut policy,
        &EvaluateOptions {
            episodes: args.episodes.unwrap_or(scenario.criterion.episodes),
            duration_s: args
                .duration
                .unwrap_or_else(|| criteria::evaluation_duration_s(scenario)),
            seed: args.seed,
            trajectory: args.out.is_some(),
            initial_phase: args.phase,
        },
    )?)
}

/// Prints each check of the scenario's criterion with its goal and PASS/FAIL, and the verdict.
pub(crate) fn print_verdict(scenario: &ScenarioConfig, verdict: &Verdict) {
    if verdict.checks.is_empty() {
        println!("scenario '{}' has no [criterion]", scenario.name);
        return;
    }
    println!(
        "criterion of scenario '{}' (the worst episode counts):",
        scenario.name
    );
    for check in &verdict.checks {
        let bound = match check.bound {
            Bound::AtLeast => "≥",
            Bound::AtMost => "≤",
        };
        println!(
            "  {:<30} {:>10.3}  {bound} {:<10.3} {}",
            check.name,
            check.measured,
            check.goal,
            if check.pass { "PASS" } else { "FAIL" }
        );
    }
    println!(
        "verdict: {} (score {:.3}, mean return {:.2})",
        if verdict.pass { "PASS" } else { "FAIL" },
        verdict.score,
        verdict.mean_return
    );
}

/// Prints the evaluation: a row per episode, the means, and the first episode's joint-angle
/// errors.
fn print(response: &EvaluateResponse) {
    print_episodes(response);
    print_means(response);
    print_measures(response);
}

/// The first episode's speed, steps, flight and energy measures, and each kick's result.
fn print_measures(response: &EvaluateResponse) {
    let shots: Vec<String> = response
        .episodes
        .iter()
        .filter(|e| !e.kick_result.is_empty())
        .map(|e| {
            format!(
                "{} ({:.1} m/s, {:.2} m from the target)",
                e.kick_result, e.ball_speed_m_per_s, e.ball_target_distance_m
            )
        })
        .collect();
    if !shots.is_empty() {
        println!("shots: {}", shots.join("; "));
    }
    let Some(e) = response
        .episodes
        .first()
        .filter(|e| !e.joint_rmse.is_empty())
    else {
        return;
    };
    println!(
        "first episode: speed {:.2} m/s (reference {:.2}), {} steps ({} with flight), step \
         symmetry {:.2}, peak COM rise {:.3} m (reference {:.3}), longest flight {:.2} s, {} \
         jump(s)",
        e.speed_m_per_s,
        e.reference_speed_m_per_s,
        e.steps,
        e.steps_with_flight,
        e.step_symmetry,
        e.peak_com_rise_m,
        e.reference_peak_com_rise_m,
        e.longest_flight_s,
        e.jump_rises_m.len()
    );
    if e.gross_metabolic_rate_w_per_kg > 0.0 {
        println!(
            "  gross metabolic rate {:.2} W/kg, cost of transport {:.2} J/(kg·m)",
            e.gross_metabolic_rate_w_per_kg, e.cost_of_transport_j_per_kg_m
        );
    }
}

/// The policy version and a row per episode.
fn print_episodes(response: &EvaluateResponse) {
    println!(
        "policy version {}, {} episode(s)",
        response.policy_version,
        response.episodes.len()
    );
    println!(
        "{:>3} {:>8} {:>6} {:>18} {:>9} {:>8} {:>8} {:>7} {:>9} {:>8} {:>8}",
        "ep",
        "length_s",
        "fell",
        "end",
        "return",
        "joint°",
        "com_m",
        "CoT",
        "cadence",
        "step_m",
        "dist_m"
    );
    for (k, e) in response.episodes.iter().enumerate() {
        let joint = if e.joint_rmse.is_empty() {
            0.0
        } else {
            e.joint_rmse.iter().map(|c| c.rmse_deg).sum::<f64>() / e.joint_rmse.len() as f64
        };
        println!(
            "{k:>3} {:>8.2} {:>6} {:>18} {:>9.2} {:>8.2} {:>8.3} {:>7.3} {:>9.1} {:>8.3} {:>8.2}",
            e.duration_s,
            if e.fell { "yes" } else { "no" },
            e.end,
            e.total_return,
            joint,
            e.center_of_mass_rmse_m,
            e.cost_of_transport,
            e.cadence_steps_per_min,
            e.step_length_m,
            e.distance_m
        );
    }
}

/// Mean episode length, falls, mean return (per reward term too), and the first episode's
/// joint-angle RMSE and metabolic rate.
fn print_means(response: &EvaluateResponse) {
    let n = response.episodes.len().max(1) as f64;
    let falls = response.episodes.iter().filter(|e| e.fell).count();
    let mean_length = response.episodes.iter().map(|e| e.duration_s).sum::<f64>() / n;
    let mean_return = response
        .episodes
        .iter()
        .map(|e| e.total_return)
        .sum::<f64>()
        / n;
    println!(
        "mean episode {mean_length:.2} s, falls {falls} of {}, mean return {mean_return:.2}",
        response.episodes.len()
    );
    if !response.reward_terms.is_empty() {
        println!("mean return per reward term:");
        for (t, name) in response.reward_terms.iter().enumerate() {
            let mean = response
                .episodes
                .iter()
                .map(|e| e.term_returns.get(t).copied().unwrap_or(0.0))
                .sum::<f64>()
                / n;
            println!("  {name:<20} {mean:>10.3}");
        }
    }
    if let Some(first) = response
        .episodes
        .first()
        .filter(|e| !e.joint_rmse.is_empty())
    {
        println!("joint-angle RMSE against the reference (first episode):");
        for c in &first.joint_rmse {
            println!("  {:<20} {:>7.2}°", c.coordinate, c.rmse_deg);
        }
        if first.mean_metabolic_rate_w > 0.0 {
            println!(
                "  mean metabolic rate {:.1} W (muscles, basal excluded)",
                first.mean_metabolic_rate_w
            );
        }
    }
}

/// Writes the first episode's record ([`gait_actor::evaluate::recording`]): its motion as
/// `<stem>.mot` (time and every coordinate, radians or metres: OpenSim loads it), and every
/// column as `<stem>.sto` (OpenSim storage) and `<stem>.csv`.
pub(crate) fn write_trajectory(response: &EvaluateResponse, out: &Path) -> anyhow::Result<()> {
    let Some(trajectory) = response
        .trajectory
        .as_ref()
        .filter(|t| !t.columns.is_empty())
    else {
        bail!("the evaluation returned no trajectory to write");
    };
    let width = trajectory.columns.len();
    // A learner before the full record sent the motion alone (0).
    let motion_width = match trajectory.motion_columns as usize {
        0 => width,
        n => n.min(width),
    };
    let mut record = Table::new("gait eval", trajectory.columns.clone());
    let mut motion = Table::new("gait eval", trajectory.columns[..motion_width].to_vec());
    for row in trajectory.values.chunks(width) {
        record.push_row(row.to_vec());
        motion.push_row(row[..motion_width].to_vec());
    }
    let written = [
        (&motion, out.with_extension("mot")),
        (&record, out.with_extension("sto")),
        (&record, out.with_extension("csv")),
    ];
    for (table, path) in &written {
        table
            .write(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!(
        "wrote {} (motion), {} and {} ({} rows × {width} columns)",
        written[0].1.display(),
        written[1].1.display(),
        written[2].1.display(),
        record.rows.len()
    );
    Ok(())
}
