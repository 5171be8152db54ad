//! `gait train`: a local run. Starts a learner and N actor processes on loopback, relays the
//! learner's progress, stops everything cleanly when the budget is spent or on Ctrl-C/SIGTERM,
//! and leaves the run directory.
//!
//! A standard output that closes (`gait train | head -1`) cuts the run the same way, never by
//! a panic: the learner writes its final checkpoint, the actors stop, and `gait train` exits
//! with failure, saying so on stderr (the run did not reach its budget).
//!
//! The processes are the real `gait-learner` and `gait-actor` binaries (found next to `gait`),
//! talking gRPC over 127.0.0.1, exactly as they would across machines.

use std::io::{BufRead as _, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitCode, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::args::TrainArgs;

/// How long the learner may take to bind its port and write `learner.addr`.
const LEARNER_START_TIMEOUT: Duration = Duration::from_secs(120);
/// How long processes get to exit after SIGTERM before they are killed.
const STOP_GRACE: Duration = Duration::from_secs(20);

/// A budget given on the command line: env steps (`2000000`, `2M`, `500k`; a whole number from
/// 1 to [`MAX_BUDGET_STEPS`]) or a duration (`30m`, `90s`, `1h`; at most
/// [`MAX_BUDGET_SECONDS`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    /// Environment steps.
    Steps(u64),
    /// Wall-clock seconds.
    Seconds(f64),
}

impl std::str::FromStr for Budget {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let text = text.trim();
        let split = text
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(text.len());
        let (number, unit) = text.split_at(split);
        let value: f64 = number.parse().map_err(|_| {
            format!(
                "budget '{text}': expected steps (2000000, 500k, 2M) or a duration (90s, 30m, 1h)"
            )
        })?;
        let budget = match unit.to_ascii_lowercase().as_str() {
            "" => ParsedBudget::Steps(value),
            "k" => ParsedBudget::Steps(value * 1e3),
            "m" if unit == "M" => ParsedBudget::Steps(value * 1e6),
            "s" => ParsedBudget::Seconds(value),
            "m" | "min" => ParsedBudget::Seconds(value * 60.0),
            "h" => ParsedBudget::Seconds(value * 3600.0),
            _ => {
                return Err(format!(
                    "budget '{text}': unknown unit '{unit}' (steps: k, M; time: s, m/min, h)"
                ));
            }
        };
        budget.checked(text)
    }
}

/// Largest step budget (the learner's `--budget-steps` is a TOML integer in the run's config).
pub const MAX_BUDGET_STEPS: f64 = 1e15;
/// Largest time budget, s (the learner's `experiment.budget_seconds` range).
pub const MAX_BUDGET_SECONDS: f64 = 1e9;

/// A budget as parsed, before its range is checked: steps as a number that may not be whole.
enum ParsedBudget {
    Steps(f64),
    Seconds(f64),
}

impl ParsedBudget {
    /// The budget, when it is a whole number of steps from 1 to [`MAX_BUDGET_STEPS`] or a
    /// duration above 0 s and at most [`MAX_BUDGET_SECONDS`]: "0.5" steps is no budget of
    /// half a step, and must not silently become "no budget".
    fn checked(self, text: &str) -> Result<Budget, String> {
        match self {
            Self::Steps(steps)
                if (1.0..=MAX_BUDGET_STEPS).contains(&steps) && steps.fract() == 0.0 =>
            {
                Ok(Budget::Steps(steps as u64))
            }
            Self::Steps(steps) => Err(format!(
                "budget '{text}' = {steps} env steps: expected a whole number of steps from 1 to \
                 {MAX_BUDGET_STEPS:e} (or a duration: 90s, 30m, 1h)"
            )),
            Self::Seconds(seconds) if seconds > 0.0 && seconds <= MAX_BUDGET_SECONDS => {
                Ok(Budget::Seconds(seconds))
            }
            Self::Seconds(seconds) => Err(format!(
                "budget '{text}' = {seconds} s: expected a duration above 0 s and at most \
                 {MAX_BUDGET_SECONDS:e} s"
            )),
        }
    }
}

/// A sibling binary of the running `gait` (the learner and actor are built alongside it).
fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let me = std::env::current_exe().context("locating the gait binary")?;
    let path = me.with_file_name(name);
    if !path.exists() {
        bail!(
            "{} not found next to {} (build it: cargo build --release -p gait-learner -p gait-actor)",
            path.display(),
            me.display()
        );
    }
    Ok(path)
}

/// Sends SIGTERM, waits up to the grace period, then kills.
fn stop(child: &mut Child, what: &str) {
    if let Ok(Some(_)) = child.try_wait() {
        return;
    }
    let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM);
    let deadline = Instant::now() + STOP_GRACE;
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!("gait train: {what} did not stop within {STOP_GRACE:?}; killing it");
    let _ = child.kill();
    let _ = child.wait();
}

/// Waits for the learner to write its bound address into the run directory.
fn learner_address(run_dir: &Path, learner: &mut Child) -> anyhow::Result<String> {
    let file = run_dir.join("learner.addr");
    let deadline = Instant::now() + LEARNER_START_TIMEOUT;
    loop {
        if let Ok(text) = std::fs::read_to_string(&file) {
            let address = text.trim();
            if !address.is_empty() {
                return Ok(address.to_string());
            }
        }
        if let Some(status) = learner.try_wait()? {
            bail!("the learner exited ({status}) before it was listening");
        }
        if Instant::now() > deadline {
            bail!(
                "the learner did not write {} within {LEARNER_START_TIMEOUT:?}",
                file.display()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Runs the learner and the actors until the learner ends (budget spent) or a signal arrives.
pub fn run(args: &TrainArgs) -> anyhow::Result<ExitCode> {
    let learner_bin = sibling("gait-learner")?;
    let actor_bin = sibling("gait-actor")?;
    // A directory is a run to resume; a file starts a new run.
    let resume = args.config.is_dir();
    let run_dir = match (&args.run_dir, resume) {
        (_, true) => args.config.clone(),
        (Some(dir), false) => dir.clone(),
        (None, false) => default_run_dir(&args.config)?,
    };
    if resume {
        // The learner rewrites it once it listens again.
        let _ = std::fs::remove_file(run_dir.join("learner.addr"));
    }
    let stop_requested = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop_requested))?;
    }
    let console = Arc::new(Console::default());
    let mut learner = learner_command(&learner_bin, args, &run_dir, resume)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", learner_bin.display()))?;
    if let Some(output) = learner.stdout.take() {
        relay(output, Arc::clone(&console));
    }
    let address = match learner_address(&run_dir, &mut learner) {
        Ok(address) => address,
        Err(error) => {
            stop(&mut learner, "the learner");
            return Err(error);
        }
    };
    console.line(&format!(
        "gait train: learner at {address}, run directory {}; starting {} actor(s)",
        run_dir.display(),
        args.actors
    ));
    let actors = Actors {
        bin: actor_bin,
        url: format!("http://{address}"),
        args,
        run_dir: &run_dir,
        parent: args
            .stop_with_parent
            .then(std::os::unix::process::parent_id),
    };
    let mut children = Vec::with_capacity(args.actors);
    let started = (0..args.actors).try_for_each(|k| {
        children.push(actors.start(k)?);
        anyhow::Ok(())
    });
    // Whatever fails from here on, the learner and the actors started are stopped below.
    let learner_status = started
        .and_then(|()| actors.supervise(&mut learner, &mut children, &stop_requested, &console));
    if !matches!(learner_status, Ok(Some(_))) {
        console.line("gait train: stopping (checkpointing the learner)");
        stop(&mut learner, "the learner");
    }
    for actor in &mut children {
        stop(actor, "an actor");
    }
    let learner_status = learner_status?;
    if console.closed() {
        eprintln!(
            "gait train: standard output closed: the run was cut short (the learner wrote its \
             final checkpoint; resume with `gait train {}`)",
            run_dir.display()
        );
        return Ok(ExitCode::FAILURE);
    }
    console.line(&format!(
        "gait train: done; run directory {} (metrics.csv, checkpoints/)",
        run_dir.display()
    ));
    Ok(match learner_status {
        Some(status) if !status.success() => ExitCode::FAILURE,
        _ => ExitCode::SUCCESS,
    })
}

/// `gait train`'s standard output, shared by its own lines and the learner's relayed ones:
/// once a write fails (the reader went away), it stays closed and the run is cut.
#[derive(Debug, Default)]
struct Console {
    closed: AtomicBool,
}

impl Console {
    /// Writes `text` and a newline, unless closed; a failed write closes it.
    fn line(&self, text: &str) {
        if self.closed() {
            return;
        }
        let mut stdout = std::io::stdout().lock();
        if writeln!(stdout, "{text}")
            .and_then(|()| stdout.flush())
            .is_err()
        {
            self.closed.store(true, Ordering::Relaxed);
        }
    }

    /// Whether a write has failed.
    fn closed(&self) -> bool {
        self.closed.load(Ordering::Relaxed)
    }
}

/// Copies the learner's output lines to `console` on a thread of their own, and keeps reading
/// once it is closed, so that the learner never writes into a full or broken pipe.
fn relay(output: ChildStdout, console: Arc<Console>) {
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(output).lines() {
            match line {
                Ok(line) => console.line(&line),
                Err(_) => break,
            }
        }
    });
}

/// The learner's command line: the config (or run directory to resume), loopback ports chosen
/// by the system, the budget and the token.
fn learner_command(bin: &Path, args: &TrainArgs, run_dir: &Path, resume: bool) -> Command {
    let mut command = Command::new(bin);
    command.arg(&args.config);
    if !resume {
        command.arg("--run-dir").arg(run_dir);
    }
    command
        .arg("--listen")
        .arg("127.0.0.1:0")
        .arg("--metrics-listen")
        .arg("127.0.0.1:0");
    if let Some(threads) = args.learner_threads {
        command.arg("--threads").arg(threads.to_string());
    }
    match args.budget {
        Some(Budget::Steps(steps)) => {
            command.arg("--budget-steps").arg(steps.to_string());
        }
        Some(Budget::Seconds(seconds)) => {
            command.arg("--budget-seconds").arg(seconds.to_string());
        }
        None => {}
    }
    if let Some(token) = &args.token {
        command.env("GAIT_TOKEN", token);
    }
    command
}

/// How the actors of a run are started: each one logs to `actor-<k>.log` in the run directory.
struct Actors<'a> {
    /// The `gait-actor` binary.
    bin: PathBuf,
    /// The learner, http://127.0.0.1:port.
    url: String,
    args: &'a TrainArgs,
    run_dir: &'a Path,
    /// With `--stop-with-parent`: the process id of the parent it started under.
    parent: Option<u32>,
}

impl Actors<'_> {
    fn log_path(&self, k: usize) -> PathBuf {
        self.run_dir.join(format!("actor-{k}.log"))
    }

    /// An actor process; `name` is its `--name` (the actor's own default without one).
    fn spawn(&self, name: Option<&str>, log: std::fs::File) -> anyhow::Result<Child> {
        let mut command = Command::new(&self.bin);
        command.arg("--learner").arg(&self.url);
        if let Some(name) = name {
            command.arg("--name").arg(name);
        }
        if let Some(envs) = self.args.envs {
            command.arg("--envs").arg(envs.to_string());
        }
        if let Some(token) = &self.args.token {
            command.env("GAIT_TOKEN", token);
        }
        Ok(command
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()?)
    }

    /// Actor `k`, named `local-<k>`, with a new log.
    fn start(&self, k: usize) -> anyhow::Result<Child> {
        let log = std::fs::File::create(self.log_path(k)).context("creating the actor log")?;
        self.spawn(Some(&format!("local-{k}")), log)
            .with_context(|| format!("starting {}", self.bin.display()))
    }

    /// Actor `k` again after it exited, appending to its log.
    fn restart(&self, k: usize) -> anyhow::Result<Child> {
        let log = std::fs::OpenOptions::new()
            .append(true)
            .open(self.log_path(k))?;
        self.spawn(None, log)
    }

    /// Waits for the learner to exit (its status) or a stop to be requested or the console to
    /// close (`None`), restarting every actor that exits meanwhile.
    fn supervise(
        &self,
        learner: &mut Child,
        actors: &mut [Child],
        stop_requested: &AtomicBool,
        console: &Console,
    ) -> anyhow::Result<Option<std::process::ExitStatus>> {
        loop {
            if let Some(status) = learner.try_wait()? {
                return Ok(Some(status));
            }
            if stop_requested.load(Ordering::Relaxed) || console.closed() {
                return Ok(None);
            }
            if self
                .parent
                .is_some_and(|p| p != std::os::unix::process::parent_id())
            {
                console.line("gait train: the process that started it exited; stopping");
                return Ok(None);
            }
            for (k, actor) in actors.iter_mut().enumerate() {
                if let Some(status) = actor.try_wait()? {
                    eprintln!(
                        "gait train: actor {k} exited ({status}); restarting it (see actor-{k}.log)"
                    );
                    *actor = self.restart(k)?;
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// `runs/<config stem>-<Unix time, s>`.
fn default_run_dir(config: &Path) -> anyhow::Result<PathBuf> {
    let stem = config
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let seconds = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)?
        .as_secs();
    Ok(PathBuf::from("runs").join(format!("{stem}-{seconds}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_parse_steps_and_durations() {
        assert_eq!("2000000".parse(), Ok(Budget::Steps(2_000_000)));
        assert_eq!("500k".parse(), Ok(Budget::Steps(500_000)));
        assert_eq!("2M".parse(), Ok(Budget::Steps(2_000_000)));
        assert_eq!("30m".parse(), Ok(Budget::Seconds(1800.0)));
        assert_eq!("90s".parse(), Ok(Budget::Seconds(90.0)));
        assert_eq!("1h".parse(), Ok(Budget::Seconds(3600.0)));
        assert_eq!("1.5k".parse(), Ok(Budget::Steps(1500)));
        assert!("12x".parse::<Budget>().is_err());
        assert!("-5".parse::<Budget>().is_err());
        for bad in [
            "0.5",
            "0",
            "0s",
            "0.0001k",
            "2000000000000000000",
            "300000h",
            "inf",
        ] {
            let error = bad.parse::<Budget>().unwrap_err();
            assert!(error.contains("expected"), "{bad}: {error}");
        }
    }
}
