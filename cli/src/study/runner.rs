//! Runs a study's trials on this machine: up to `parallel` at once, each a `gait train` (a
//! learner and its actors) whose output goes to the trial's `train.log`. Resumable: a trial
//! whose run reached its budget is finished and never rerun; one cut short (the runner killed,
//! even by SIGKILL: every `gait train` it started stops with it, checkpointing) resumes from
//! its newest checkpoint; one never started starts. Progress per running trial and the
//! study's ETA are printed every [`PROGRESS_EVERY`].

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use gait_proto::manifest::RUN_LOCK_FILE;

use super::plan::{Study, Trial};
use crate::train::Budget;
use crate::trial_config;

/// Between progress reports.
const PROGRESS_EVERY: Duration = Duration::from_secs(30);
/// Between looks at the running trials.
const POLL: Duration = Duration::from_millis(250);
/// How long a learner left by a killed runner may take to checkpoint and release its run.
const LEARNER_STOP_TIMEOUT: Duration = Duration::from_secs(120);

/// A trial's directory: `<study dir>/<variant>/seed-<seed>`.
pub(crate) fn trial_dir(study_dir: &Path, study: &Study, trial: &Trial) -> PathBuf {
    study_dir
        .join(&study.variants[trial.variant].name)
        .join(format!("seed-{}", trial.seed))
}

/// Where a trial stands, from its run directory alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Progress {
    /// No run yet (or one killed before its learner wrote its config).
    New,
    /// A run short of the budget: env steps and training wall time, s, of its newest
    /// checkpoint (0 without one).
    Partial { env_steps: u64, wall_time_s: f64 },
    /// The newest checkpoint reached the budget.
    Finished,
}

/// Where the run in `run_dir` stands against `budget`.
pub(crate) fn progress(run_dir: &Path, budget: Budget) -> Progress {
    if !run_dir.join("config.toml").is_file() {
        return Progress::New;
    }
    let Ok((wall_time_s, env_steps)) = crate::results::run_totals(run_dir) else {
        return Progress::Partial {
            env_steps: 0,
            wall_time_s: 0.0,
        };
    };
    let reached = match budget {
        Budget::Steps(steps) => env_steps >= steps,
        Budget::Seconds(seconds) => wall_time_s >= seconds,
    };
    if reached {
        Progress::Finished
    } else {
        Progress::Partial {
            env_steps,
            wall_time_s,
        }
    }
}

/// A trial being trained.
struct Running {
    trial: Trial,
    dir: PathBuf,
    child: Child,
    started: Instant,
}

/// Trains every unfinished trial; `on_finished` runs after each trial that finishes (the
/// summary is rewritten there). Returns the trials that failed, as `variant seed-N: why`.
pub(crate) fn run(
    study: &Study,
    study_dir: &Path,
    repository: &Path,
    shared: &Path,
    on_finished: &mut dyn FnMut(),
) -> anyhow::Result<Vec<String>> {
    let budget: Budget = study
        .budget
        .parse()
        .map_err(|e| anyhow::anyhow!("budget: {e}"))?;
    let mut runner = Runner {
        study,
        study_dir,
        repository,
        shared,
        budget,
        threads: learner_threads(study.parallel),
        pending: VecDeque::new(),
        running: Vec::new(),
        finished: 0,
        total: 0,
        failed: Vec::new(),
        durations: Vec::new(),
    };
    for trial in study.trials() {
        match progress(&runner.run_dir(&trial), budget) {
            Progress::Finished => runner.finished += 1,
            _ => runner.pending.push_back(trial),
        }
    }
    runner.total = runner.finished + runner.pending.len();
    println!(
        "gait study {}: {} trials ({} variants × {} seeds), {} finished before, {} to train; \
         budget {} per trial, {} at once; {}",
        study.name,
        runner.total,
        study.variants.len(),
        study.seeds.len(),
        runner.finished,
        runner.pending.len(),
        study.budget,
        study.parallel,
        study_dir.display()
    );
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop))?;
    }
    let mut last_report = Instant::now();
    let mut stopping = false;
    while !(runner.pending.is_empty() && runner.running.is_empty()) {
        if !stopping {
            runner.fill();
        }
        runner.reap(stopping, on_finished)?;
        if stop.load(Ordering::Relaxed) && !stopping {
            runner.stop();
            stopping = true;
        }
        if last_report.elapsed() >= PROGRESS_EVERY && !runner.running.is_empty() {
            last_report = Instant::now();
            runner.report();
        }
        std::thread::sleep(POLL);
    }
    if stopping {
        anyhow::bail!(
            "stopped by a signal with {} of {} trials finished; the same command resumes the \
             study",
            runner.finished,
            runner.total
        );
    }
    Ok(runner.failed)
}

/// The runner's state.
struct Runner<'a> {
    study: &'a Study,
    study_dir: &'a Path,
    repository: &'a Path,
    shared: &'a Path,
    budget: Budget,
    /// libtorch threads per learner (the config's own when `None`).
    threads: Option<usize>,
    pending: VecDeque<Trial>,
    running: Vec<Running>,
    finished: usize,
    total: usize,
    failed: Vec<String>,
    /// Wall time of each trial finished by this invocation, s.
    durations: Vec<f64>,
}

impl Runner<'_> {
    fn run_dir(&self, trial: &Trial) -> PathBuf {
        trial_dir(self.study_dir, self.study, trial).join("run")
    }

    /// Starts waiting trials until `parallel` run.
    fn fill(&mut self) {
        while self.running.len() < self.study.parallel {
            let Some(trial) = self.pending.pop_front() else {
                return;
            };
            let dir = trial_dir(self.study_dir, self.study, &trial);
            let started = start(
                self.study,
                &trial,
                &dir,
                self.budget,
                self.threads,
                (self.repository, self.shared),
            );
            match started {
                Ok(child) => self.running.push(Running {
                    trial,
                    dir,
                    child,
                    started: Instant::now(),
                }),
                Err(e) => self
                    .failed
                    .push(format!("{}: {e:#}", label(self.study, &trial))),
            }
        }
    }

    /// Takes in the trials whose `gait train` exited: finished, stopped (`stopping`) or failed.
    fn reap(&mut self, stopping: bool, on_finished: &mut dyn FnMut()) -> anyhow::Result<()> {
        let mut k = 0;
        while k < self.running.len() {
            let Some(status) = self.running[k].child.try_wait()? else {
                k += 1;
                continue;
            };
            let done = self.running.swap_remove(k);
            let name = label(self.study, &done.trial);
            let minutes = done.started.elapsed().as_secs_f64() / 60.0;
            match progress(&done.dir.join("run"), self.budget) {
                Progress::Finished => {
                    self.finished += 1;
                    self.durations.push(minutes * 60.0);
                    println!(
                        "gait study {}: [{}/{}] {name} finished in {minutes:.1} min",
                        self.study.name, self.finished, self.total
                    );
                    on_finished();
                }
                _ if stopping => println!(
                    "gait study {}: {name} stopped; rerun to resume it",
                    self.study.name
                ),
                _ => self.failed.push(format!(
                    "{name}: gait train ended ({status}) short of the budget; see {}",
                    done.dir.join("train.log").display()
                )),
            }
        }
        Ok(())
    }

    /// On a signal: nothing more starts, and each running `gait train` gets SIGTERM (a
    /// terminal's Ctrl-C reaches them anyway), checkpoints and stops.
    fn stop(&mut self) {
        self.pending.clear();
        for r in &self.running {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(r.child.id() as i32),
                nix::sys::signal::Signal::SIGTERM,
            );
        }
    }

    /// One line per running trial (its training time, env steps and last mean return from its
    /// `metrics.csv`) and the study's ETA.
    fn report(&self) {
        let mut remaining_s = 0.0;
        for r in &self.running {
            let last = last_metrics(&r.dir.join("run").join("metrics.csv"));
            let elapsed = r.started.elapsed().as_secs_f64();
            let (steps, time_s, mean_return) = last.unwrap_or((0.0, 0.0, f64::NAN));
            let fraction = match self.budget {
                Budget::Steps(total) => steps / total as f64,
                Budget::Seconds(total) => time_s / total,
            }
            .clamp(0.0, 1.0);
            let expected = if fraction > 0.05 {
                elapsed / fraction
            } else {
                self.typical_duration_s()
            };
            remaining_s += (expected - elapsed).max(0.0);
            println!(
                "gait study {}: {}: {:.0} % ({:.2} M env steps, {:.1} min), mean return {:.2}",
                self.study.name,
                label(self.study, &r.trial),
                100.0 * fraction,
                steps * 1e-6,
                time_s / 60.0,
                mean_return
            );
        }
        remaining_s += self.pending.len() as f64 * self.typical_duration_s();
        println!(
            "gait study {}: {} running, {} waiting; ETA {:.0} min",
            self.study.name,
            self.running.len(),
            self.pending.len(),
            remaining_s / self.study.parallel as f64 / 60.0
        );
    }

    /// A trial's expected wall time, s: the mean of those finished in this invocation, else
    /// the budget's duration plus a start-up minute (a step budget without any: 10 min).
    fn typical_duration_s(&self) -> f64 {
        if !self.durations.is_empty() {
            return self.durations.iter().sum::<f64>() / self.durations.len() as f64;
        }
        match self.budget {
            Budget::Seconds(seconds) => seconds + 60.0,
            Budget::Steps(_) => 600.0,
        }
    }
}

/// `variant seed-N`.
fn label(study: &Study, trial: &Trial) -> String {
    format!("{} seed-{}", study.variants[trial.variant].name, trial.seed)
}

/// libtorch threads per learner: the cores shared out among the trials running at once (the
/// learner's own default with one trial).
fn learner_threads(parallel: usize) -> Option<usize> {
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    (parallel > 1).then(|| (cores / parallel).max(1))
}

/// Starts (or resumes) `trial`'s `gait train`, its output appended to `train.log`.
fn start(
    study: &Study,
    trial: &Trial,
    dir: &Path,
    budget: Budget,
    threads: Option<usize>,
    (repository, shared): (&Path, &Path),
) -> anyhow::Result<Child> {
    let run_dir = dir.join("run");
    let variant = &study.variants[trial.variant];
    wait_for_its_learner(&run_dir)?;
    let target = match progress(&run_dir, budget) {
        Progress::New => {
            if run_dir.exists() {
                std::fs::remove_dir_all(&run_dir)
                    .with_context(|| format!("removing {}", run_dir.display()))?;
            }
            let config = trial_config::write(
                &study.config,
                trial.seed,
                &variant.changes,
                repository,
                shared,
                dir,
            )?;
            println!(
                "gait study {}: starting {} ({})",
                study.name,
                label(study, trial),
                variant.title
            );
            config
        }
        Progress::Partial {
            env_steps,
            wall_time_s,
        } => {
            println!(
                "gait study {}: resuming {} from {:.2} M env steps, {:.1} min",
                study.name,
                label(study, trial),
                env_steps as f64 * 1e-6,
                wall_time_s / 60.0
            );
            run_dir.clone()
        }
        Progress::Finished => unreachable!("finished trials are not started"),
    };
    let log_path = dir.join("train.log");
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .with_context(|| format!("opening {}", log_path.display()))?;
    let gait = std::env::current_exe()?;
    let mut command = Command::new(&gait);
    command
        .arg("train")
        .arg(&target)
        .args([
            "--actors",
            &study.actors.to_string(),
            "--budget",
            &study.budget,
        ])
        .arg("--run-dir")
        .arg(&run_dir)
        .arg("--stop-with-parent");
    if let Some(threads) = threads {
        command.args(["--learner-threads", &threads.to_string()]);
    }
    command
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .with_context(|| format!("starting {} train", gait.display()))
}

/// Waits, up to [`LEARNER_STOP_TIMEOUT`], while a learner holds the run's lock (the learner
/// of a killed runner's trial, still writing its checkpoint), so a resume starts from it.
fn wait_for_its_learner(run_dir: &Path) -> anyhow::Result<()> {
    let path = run_dir.join(RUN_LOCK_FILE);
    let Ok(file) = std::fs::File::open(&path) else {
        return Ok(()); // no learner ever ran there
    };
    let started = Instant::now();
    let mut said = false;
    loop {
        match file.try_lock_shared() {
            Ok(()) => return Ok(()),
            Err(std::fs::TryLockError::WouldBlock) if started.elapsed() < LEARNER_STOP_TIMEOUT => {
                if !said {
                    println!(
                        "gait study: waiting for the learner still holding {}",
                        path.display()
                    );
                    said = true;
                }
                std::thread::sleep(POLL);
            }
            Err(std::fs::TryLockError::WouldBlock) => anyhow::bail!(
                "a learner still holds {} after {LEARNER_STOP_TIMEOUT:?}",
                path.display()
            ),
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", path.display()));
            }
        }
    }
}

/// Env steps, training time (s) and mean return of the last line of a `metrics.csv`.
fn last_metrics(path: &Path) -> Option<(f64, f64, f64)> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let last: Vec<&str> = lines.last()?.split(',').collect();
    let value = |name: &str| -> Option<f64> {
        let j = header.iter().position(|h| *h == name)?;
        last.get(j)?.parse().ok()
    };
    Some((
        value("env_steps")?,
        value("time_s")?,
        value("mean_return").unwrap_or(f64::NAN),
    ))
}
