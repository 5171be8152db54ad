//! The best checkpoint: every checkpoint the learner writes is judged by its scenario's own
//! criterion (`[criterion]`; [`gait_actor::criteria`]) on deterministic evaluation episodes of
//! its published policy, and the best so far is kept as `checkpoints/best/` beside the newest K,
//! with `evaluation.json` (its version, verdict and counters). Every judgement is also a row of
//! `<run>/checkpoint_scores.csv`, and its first episode, animated, is the dashboard's
//! `<run>/latest_episode.json` ([`gait_actor::evaluate::animation`], its first
//! [`ANIMATION_S`] seconds).
//!
//! The evaluation is the actors' plain-Rust forward pass on one core: for a 30 s walk about
//! 3,000 environment steps, well under a second, against the seconds of a training update.
//! `best/` holds hard links to the checkpoint's files (copies where links fail); it is replaced
//! like a checkpoint: written as `.tmp-best`, the old one renamed `.replaced-best`, the new one
//! renamed into place ([`crate::checkpoint_store::CheckpointStore::recover`] tidies both).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use gait_actor::PolicyNetwork;
use gait_actor::criteria::{self, BEST_DIR, BestEvaluation, EVALUATION_FILE, Verdict};
use gait_actor::evaluate::animation::Animation;
use gait_actor::evaluate::{EvaluateOptions, evaluate_policy};
use gait_proto::policy_file::read_policy;
use gait_proto::v1::EvaluateResponse;
use sim_core::task::{ScenarioConfig, TaskEnv};

use crate::checkpoint_store::TrainingState;
use crate::run_dir::{sync_dir, write_atomically};

/// The animated part of the judged episode on the dashboard, s.
pub const ANIMATION_S: f64 = 10.0;

/// Seed of the judging episodes (fixed, so every checkpoint sees the same episodes).
const JUDGING_SEED: u64 = 7_919;

/// Judges checkpoints and keeps the best.
pub struct CheckpointJudge {
    scenario: ScenarioConfig,
    checkpoints: PathBuf,
    scores_csv: PathBuf,
    episode_json: PathBuf,
    best: Option<BestEvaluation>,
}

impl CheckpointJudge {
    /// The judge of a run whose checkpoints lie in `checkpoints` (a resumed run's best is read
    /// back from `best/evaluation.json`); judgements are appended to `scores_csv`, the newest
    /// judged episode is written to `episode_json`.
    pub fn new(
        scenario: ScenarioConfig,
        checkpoints: PathBuf,
        scores_csv: PathBuf,
        episode_json: PathBuf,
    ) -> Self {
        let best = std::fs::read(checkpoints.join(BEST_DIR).join(EVALUATION_FILE))
            .ok()
            .and_then(|bytes| serde_json::from_slice(&bytes).ok());
        Self {
            scenario,
            checkpoints,
            scores_csv,
            episode_json,
            best,
        }
    }

    /// The best so far.
    pub fn best(&self) -> Option<&BestEvaluation> {
        self.best.as_ref()
    }

    /// Judges the checkpoint in `dir` written with `state`; when it beats the best so far it
    /// becomes `best/`. Returns its verdict and whether it is the new best.
    pub fn judge(&mut self, dir: &Path, state: &TrainingState) -> anyhow::Result<(Verdict, bool)> {
        let (architecture, update) = read_policy(dir)?;
        let mut policy = PolicyNetwork::from_update(&architecture, &update)
            .with_context(|| format!("the policy in {}", dir.display()))?;
        let options = EvaluateOptions {
            episodes: self.scenario.criterion.episodes,
            duration_s: criteria::evaluation_duration_s(&self.scenario),
            seed: JUDGING_SEED,
            trajectory: true,
            initial_phase: 0.0,
        };
        let response = evaluate_policy(&self.scenario, &mut policy, &options)
            .with_context(|| format!("evaluating {}", dir.display()))?;
        let verdict = criteria::judge(&self.scenario, &response);
        self.append_score(state, &verdict)?;
        self.write_episode(state, &verdict, &response)?;
        let better = self
            .best
            .as_ref()
            .is_none_or(|best| verdict.is_better_than(&best.verdict));
        if better {
            let evaluation = BestEvaluation {
                version: state.version,
                env_steps: state.env_steps,
                wall_time_s: state.wall_time_s,
                verdict: verdict.clone(),
            };
            self.install(dir, &evaluation)?;
            self.best = Some(evaluation);
        }
        Ok((verdict, better))
    }

    /// The judged episode for the dashboard: `{version, env_steps, score, pass, animation}`.
    fn write_episode(
        &self,
        state: &TrainingState,
        verdict: &Verdict,
        response: &EvaluateResponse,
    ) -> anyhow::Result<()> {
        let Some(trajectory) = response.trajectory.as_ref() else {
            return Ok(());
        };
        let env = TaskEnv::new(&self.scenario)?;
        let Some(animation) = Animation::of_episode(&env, trajectory, ANIMATION_S) else {
            return Ok(());
        };
        let json = format!(
            "{{\"version\":{},\"env_steps\":{},\"score\":{:.4},\"pass\":{},\"animation\":{}}}",
            state.version,
            state.env_steps,
            verdict.score,
            verdict.pass,
            animation.to_json()
        );
        write_atomically(&self.episode_json, json.as_bytes())
    }

    /// One row of `checkpoint_scores.csv` (its header first when the file is new).
    fn append_score(&self, state: &TrainingState, verdict: &Verdict) -> anyhow::Result<()> {
        let new = !self.scores_csv.exists();
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.scores_csv)
            .with_context(|| format!("opening {}", self.scores_csv.display()))?;
        let mut line = String::new();
        if new {
            line.push_str("version,env_steps,wall_time_s,score,pass,mean_return");
            for check in &verdict.checks {
                line.push_str(&format!(",\"{}\"", check.name));
            }
            line.push('\n');
        }
        line.push_str(&format!(
            "{},{},{:.1},{:.4},{},{:.3}",
            state.version,
            state.env_steps,
            state.wall_time_s,
            verdict.score,
            verdict.pass,
            verdict.mean_return
        ));
        for check in &verdict.checks {
            line.push_str(&format!(",{:.4}", check.measured));
        }
        line.push('\n');
        file.write_all(line.as_bytes())
            .with_context(|| format!("writing {}", self.scores_csv.display()))
    }

    /// Makes the checkpoint `dir` the best: `.tmp-best` with its files (hard links, copies
    /// where linking fails) and `evaluation.json`, renamed into place.
    fn install(&self, dir: &Path, evaluation: &BestEvaluation) -> anyhow::Result<()> {
        let temporary = self.checkpoints.join(format!(".tmp-{BEST_DIR}"));
        if temporary.exists() {
            std::fs::remove_dir_all(&temporary)?;
        }
        link_tree(dir, &temporary)
            .with_context(|| format!("linking {} into {}", dir.display(), temporary.display()))?;
        let file = temporary.join(EVALUATION_FILE);
        std::fs::write(&file, serde_json::to_vec_pretty(evaluation)?)
            .with_context(|| format!("writing {}", file.display()))?;
        std::fs::File::open(&file)?.sync_all()?;
        sync_dir(&temporary)?;
        let target = self.checkpoints.join(BEST_DIR);
        let aside = self.checkpoints.join(format!(".replaced-{BEST_DIR}"));
        if target.exists() {
            std::fs::rename(&target, &aside)?;
        }
        std::fs::rename(&temporary, &target)?;
        sync_dir(&self.checkpoints)?;
        if aside.exists() {
            std::fs::remove_dir_all(&aside)?;
        }
        Ok(())
    }
}

/// Hard links (or copies) every file under `from` into the new directory `to`.
fn link_tree(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            link_tree(&entry.path(), &target)?;
        } else if std::fs::hard_link(entry.path(), &target).is_err() {
            std::fs::copy(entry.path(), &target)?;
        }
    }
    Ok(())
}
