//! What a learner starts from: the run directory (new, or one to resume), its config with the
//! command line's overrides, the scenario, and the algorithm restored from the newest
//! checkpoint that loads.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};
use sim_core::task::Environment;

use super::StartOptions;
use crate::algo::{self, Algorithm};
use crate::auth;
use crate::best::CheckpointJudge;
use crate::checkpoint_store::{Checkpoint, CheckpointStore, TrainingState, fingerprint};
use crate::config::{ExperimentConfig, ResolvedScenario};
use crate::metrics::Metrics;
use crate::run_dir::RunDir;
use crate::service::ServiceConfig;
use crate::wire::{self, ChunkSpec};

/// What a run's config, scenario and newest checkpoint give before anything listens.
pub(super) struct Prepared {
    pub(super) config: ExperimentConfig,
    pub(super) algorithm: Box<dyn Algorithm>,
    pub(super) state: TrainingState,
    pub(super) resumed_from: Option<PathBuf>,
    pub(super) store: CheckpointStore,
    pub(super) metrics: Arc<Metrics>,
    pub(super) service: ServiceConfig,
    pub(super) reward_terms: Vec<String>,
    pub(super) judge: CheckpointJudge,
}

/// Reads the run's config (with the options' overrides), loads the scenario, restores the
/// algorithm from the newest complete checkpoint and describes the service.
pub(super) fn prepare(run: &RunDir, options: &StartOptions) -> anyhow::Result<Prepared> {
    let config_text = std::fs::read_to_string(run.config_path())?;
    let mut config = ExperimentConfig::read(&run.config_path())?;
    options.apply(&mut config);
    config.validate()?;
    let e = config.experiment.clone();
    let scenario = ResolvedScenario::load(&e.scenario)?;
    let env = scenario.build()?;
    let (observation_size, action_size) = (env.observation_size(), env.action_space().len());
    let space = env.action_space();
    let initial_actions = if config.network.start_at_rest {
        space.to_normalized(&space.rest)
    } else {
        vec![0.0; action_size]
    };
    let reward_terms = env.reward_terms().to_vec();
    let device = e.device.resolve()?;
    let store = CheckpointStore::new(run.checkpoints(), e.keep_checkpoints);
    store.recover().context("tidying the checkpoints")?;
    let hash = fingerprint(&[&config_text, &scenario.text]);
    let algorithm_config = config.algorithm();
    let build = || {
        let mut algorithm = algo::build(
            algorithm_config.clone(),
            &config.network,
            observation_size,
            action_size,
            e.seed,
            device,
        );
        algorithm.centre_actions_on(&initial_actions);
        algorithm
    };
    let (algorithm, state, resumed_from) = restore(&store, &hash, build)?;
    let metrics = Arc::new(Metrics::new(reward_terms.clone(), e.budget_env_steps));
    metrics.set_counters(&state);
    let judge = CheckpointJudge::new(
        scenario.config.clone(),
        run.checkpoints(),
        run.checkpoint_scores_csv(),
        run.latest_episode_json(),
    );
    let service = ServiceConfig {
        run_name: run.name(),
        experiment_seed: e.seed,
        envs_per_actor: e.envs_per_actor,
        scenario_toml: scenario.text.clone(),
        scenario_files: scenario.files.clone(),
        scenario: scenario.config.clone(),
        architecture: wire::policy_architecture(&algorithm.architecture()),
        algorithm: wire::algorithm(&algorithm_config),
        exploration: wire::exploration(&algorithm_config),
        chunks: ChunkSpec::new(&env, &algorithm_config, e.chunk_steps),
        actor_epoch: run.count_start()?,
        limits: config.limits.clone(),
    };
    Ok(Prepared {
        config,
        algorithm,
        state,
        resumed_from,
        store,
        metrics,
        service,
        reward_terms,
        judge,
    })
}

/// Refuses, before a run directory is created or anything loaded, a start that would listen
/// beyond loopback without a token (see [`auth::check_exposure`]). The config is the run's
/// own when the target (or `--run-dir`) is a run directory, else the target.
pub(super) fn refuse_exposure(options: &StartOptions) -> anyhow::Result<()> {
    let existing = [Some(options.target.as_path()), options.run_dir.as_deref()]
        .into_iter()
        .flatten()
        .find(|p| RunDir::is_run_dir(p));
    let path = match existing {
        Some(run) => run.join(crate::run_dir::CONFIG_FILE),
        None => options.target.clone(),
    };
    if !path.is_file() {
        return Ok(()); // open_or_create says what is wrong with the target
    }
    let mut config = ExperimentConfig::read(&path)?;
    options.apply(&mut config);
    let e = &config.experiment;
    let token = config.token_digest()?;
    auth::check_exposure(e.listen, token.is_some(), e.allow_unauthenticated)?;
    Ok(())
}

/// The run directory of `options`: the target itself, or a new one for a config.
pub(super) fn open_or_create(options: &StartOptions) -> anyhow::Result<RunDir> {
    let target = &options.target;
    if RunDir::is_run_dir(target) {
        if options.run_dir.is_some() {
            bail!(
                "--run-dir applies to a new run, not when resuming {}",
                target.display()
            );
        }
        return RunDir::open(target);
    }
    if target.is_dir() {
        bail!(
            "{}: a directory without {}: not a run directory",
            target.display(),
            crate::run_dir::CONFIG_FILE
        );
    }
    let config = ExperimentConfig::read(target)?;
    if let Some(existing) = options.run_dir.as_deref().filter(|p| RunDir::is_run_dir(p)) {
        return resume_started(existing, target, &config.experiment.name);
    }
    let scenario = ResolvedScenario::load(&config.experiment.scenario)?;
    scenario.build()?;
    let path = match &options.run_dir {
        Some(path) => path.clone(),
        None => {
            std::fs::create_dir_all(&options.runs_root)
                .with_context(|| format!("creating {}", options.runs_root.display()))?;
            RunDir::fresh_path(&options.runs_root, &config.experiment.name)
        }
    };
    RunDir::create(
        &path,
        target,
        &config.experiment.name,
        &scenario,
        &options.persisted(),
    )
}

/// `--run-dir DIR` with a config when DIR already holds a run: the same command restarts a
/// learner in a container (Kubernetes, docker-compose) and resumes. The run keeps the config it
/// started with; one naming another experiment is refused rather than mixed in.
fn resume_started(path: &Path, config_path: &Path, name: &str) -> anyhow::Result<RunDir> {
    let run = RunDir::open(path)?;
    let started = ExperimentConfig::read(&run.config_path())?;
    if started.experiment.name != name {
        bail!(
            "{}: a run of experiment '{}', but {} names experiment '{name}'; give another \
             --run-dir for a new run",
            path.display(),
            started.experiment.name,
            config_path.display()
        );
    }
    tracing::info!(
        "{} already holds run '{name}': resuming it with the config it started with ({} is not \
         re-read)",
        path.display(),
        config_path.display()
    );
    Ok(run)
}

/// The algorithm restored from the newest checkpoint that loads, with its counters, or a fresh
/// one when the run has no complete checkpoint. Corrupt checkpoints (a file missing or failing
/// its checksum) were set aside by the scan; those newer than the one resumed that failed to
/// load (a tensor not finite, say) are set aside too, and the resume says which it fell back
/// from. When complete checkpoints exist but none loads (a config that no longer fits them,
/// say), nothing more is renamed and the start fails.
fn restore(
    store: &CheckpointStore,
    hash: &str,
    build: impl Fn() -> Box<dyn Algorithm>,
) -> anyhow::Result<(Box<dyn Algorithm>, TrainingState, Option<PathBuf>)> {
    let scan = store.scan()?;
    let mut skipped: Vec<PathBuf> = scan.rejected.into_iter().map(|r| r.path).collect();
    let mut failed: Vec<(PathBuf, algo::AlgoError)> = Vec::new();
    for checkpoint in scan.complete {
        let mut algorithm = build();
        match algorithm.load(&checkpoint.path) {
            Ok(()) => {
                if checkpoint.state.config_hash != hash {
                    tracing::warn!(
                        "the run's config or scenario changed since checkpoint {} was written",
                        checkpoint.path.display()
                    );
                }
                for (path, _) in &failed {
                    store.set_aside(path)?;
                }
                skipped.extend(failed.into_iter().map(|(path, _)| path));
                announce(&checkpoint, algorithm.version(), &skipped);
                let mut state = checkpoint.state;
                state.version = algorithm.version();
                state.config_hash = hash.to_string();
                return Ok((algorithm, state, Some(checkpoint.path)));
            }
            Err(e) => {
                tracing::error!("checkpoint {} is not used: {e}", checkpoint.path.display());
                failed.push((checkpoint.path, e));
            }
        }
    }
    if let Some((path, error)) = failed.first() {
        bail!(
            "no checkpoint of this run loads (the newest, {}: {error}); has the config changed? \
             The checkpoints are left as they are",
            path.display()
        );
    }
    if !skipped.is_empty() {
        tracing::warn!(
            "no usable checkpoint ({} set aside as corrupt): the run starts afresh",
            skipped.len()
        );
    }
    let state = TrainingState {
        config_hash: hash.to_string(),
        ..TrainingState::default()
    };
    Ok((build(), state, None))
}

/// Logs the checkpoint a run resumes from, and the newer ones it could not use.
fn announce(checkpoint: &Checkpoint, version: u64, skipped: &[PathBuf]) {
    tracing::info!(
        "resuming from {} (policy version {version}, {} env steps)",
        checkpoint.path.display(),
        checkpoint.state.env_steps
    );
    let newer: Vec<String> = skipped
        .iter()
        .filter(|path| path.file_name() > checkpoint.path.file_name())
        .map(|path| path.display().to_string())
        .collect();
    if !newer.is_empty() {
        tracing::warn!(
            "fell back to the previous complete checkpoint {}: the newer {} could not be used \
             (see the errors above; set aside as .corrupt-<version>)",
            checkpoint.path.display(),
            newer.join(", ")
        );
    }
}
