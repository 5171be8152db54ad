//! The command line of `gait`: every subcommand and its options, as clap parses them.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::ranges;

#[derive(Parser)]
#[command(
    name = "gait",
    version,
    about = "gait-rl: learn and study controllers that imitate human gaits"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Inspect models.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Run a forward simulation and write the motion as an OpenSim .sto (or .csv); with muscles,
    /// also print each muscle's mean metabolic rate in its four parts.
    Sim(SimArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Analyse a recorded or simulated motion: inverse dynamics, static optimisation.
    #[command(subcommand)]
    Analyze(AnalyzeCommand),
    /// Reference motions for imitation: list the built-in ones, export one, inspect a file.
    #[command(subcommand)]
    Reference(ReferenceCommand),
    /// Train a policy locally: a learner and N actor processes on loopback, with progress, until
    /// the budget is spent (then everything stops and the run directory stays).
    Train(TrainArgs),
    /// Evaluate a policy: deterministic episodes from a running learner or a checkpoint, with
    /// falls, returns per reward term, joint-angle RMSE, cost of transport, cadence and step
    /// length; `--out` writes the episode's full record (.mot motion, .sto and .csv).
    Eval(EvalArgs),
    /// The study's analyses of a trained policy as a self-contained HTML page with SVG figures:
    /// training curves per reward term, tracking over the gait cycle against the reference,
    /// limit cycles, muscle activations, joint torques or muscle moments with their roughness,
    /// ground reaction forces and the gait measures.
    Report(ReportArgs),
    /// A running learner's health and progress: policy version, env steps, actors, returns,
    /// rejected / stale / broken uploads; `--watch` repeats, `--health` is a probe (exit 0 when
    /// SERVING), `--json` prints one object per line.
    Status(StatusArgs),
    /// Task scenarios (the study's gaits, the kick, the pendulum check): list them, or show one's
    /// configuration, observation layout, actions and reward terms.
    #[command(subcommand)]
    Scenario(ScenarioCommand),
    /// Write a new random token (64 hex digits, mode 0600) to FILE, or keep the one FILE holds:
    /// the shared secret of a learner (GAIT_TOKEN_FILE, experiment.token_file) and its
    /// actors and clients (--token-file). The token is not printed.
    Token {
        /// The token file.
        file: PathBuf,
    },
    /// Reproduce the results table: train each row of a suite (`configs/results.toml`: every
    /// scenario of the study) for its budget and seeds, evaluate each run's best checkpoint by
    /// its scenario's criterion from phase 0 and 5 random phases, and write results.csv,
    /// results.md and a filmstrip per row.
    Results(ResultsArgs),
    /// Run a study's hyper-parameter experiments (studies/*.toml): every variant × seed trained
    /// here, N at once and resumably, or emitted as Kubernetes Jobs; then a summary per variant
    /// (final and best by the criterion, time to a threshold score, mean ± SD over seeds) as
    /// summary.md, CSV and an HTML page with reward and score curves.
    Study(StudyArgs),
    /// Draw a motion (.mot/.sto/.csv) as a stick-figure filmstrip above its joint-angle curves,
    /// as SVG or PNG: the motion in red, `--reference` in green, muscles coloured from blue
    /// (activation 0) to red (1) when the file has activations.
    View(ViewArgs),
}

/// `gait eval`.
#[derive(Args)]
pub(crate) struct EvalArgs {
    /// A running learner, e.g. http://127.0.0.1:50051.
    #[arg(long, conflicts_with = "checkpoint")]
    pub(crate) learner: Option<String>,
    /// A run directory (its best checkpoint, `checkpoints/best/`, or with `--newest` its newest)
    /// or one checkpoint directory.
    #[arg(long)]
    pub(crate) checkpoint: Option<PathBuf>,
    /// With a run directory: its newest valid checkpoint rather than the best.
    #[arg(long, requires = "checkpoint")]
    pub(crate) newest: bool,
    /// Episodes, 1 to 10000 (default: the scenario's criterion, `[criterion] episodes`; from a
    /// learner with `--duration 0`, 1).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub(crate) episodes: Option<u32>,
    /// Episode length, s, at most 3600 (0: the scenario's horizon; default: the criterion's
    /// duration, else the horizon).
    #[arg(long, value_parser = ranges::number_in(0.0, 3600.0))]
    pub(crate) duration: Option<f64>,
    /// Phase of the reference the episodes start at, in [0, 1).
    #[arg(long, default_value_t = 0.0, value_parser = ranges::number_in(0.0, 0.999_999))]
    pub(crate) phase: f64,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Write the first episode's motion to FILE.mot and FILE.csv.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) credentials: CredentialArgs,
}

/// `gait report`.
#[derive(Args)]
pub(crate) struct ReportArgs {
    /// A run directory (its best checkpoint) or a checkpoint directory.
    pub(crate) run: PathBuf,
    /// More runs whose training curves join the first's (mean and spread over all).
    #[arg(long)]
    pub(crate) compare: Vec<PathBuf>,
    /// Where index.html, the figures and the episode's record go.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Simulated duration of the analysed episode, s (default: the criterion's, else the
    /// horizon).
    #[arg(long, value_parser = ranges::number_in(0.01, 3600.0))]
    pub(crate) duration: Option<f64>,
}

/// `gait results`.
#[derive(Args)]
pub(crate) struct ResultsArgs {
    /// The suite: one `[[row]]` per scenario and algorithm (config, budget, seeds, scenario
    /// changes).
    #[arg(default_value = "configs/results.toml")]
    pub(crate) suite: PathBuf,
    /// Where the runs, results.csv and results.md go.
    #[arg(long, default_value = "runs/results")]
    pub(crate) out: PathBuf,
    /// Where the filmstrips go (one SVG per row).
    #[arg(long, default_value = "docs/results")]
    pub(crate) figures: PathBuf,
    /// Only these rows (by name; repeatable).
    #[arg(long)]
    pub(crate) only: Vec<String>,
    /// These seeds instead of each row's (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub(crate) seeds: Vec<u64>,
    /// This budget instead of each row's (as `gait train --budget` reads it).
    #[arg(long)]
    pub(crate) budget: Option<String>,
    /// Evaluate the runs already in --out without training.
    #[arg(long)]
    pub(crate) evaluate_only: bool,
}

/// `gait study`.
#[derive(Args)]
pub(crate) struct StudyArgs {
    /// The study (studies/*.toml): a base config, variants and/or a grid of changed keys,
    /// seeds and a budget per trial.
    pub(crate) study: PathBuf,
    /// Where the study's directory (named after the file) goes: its trials and summary.
    #[arg(long, default_value = "runs/studies")]
    pub(crate) out: PathBuf,
    /// Trials at once (default: the study's `parallel`); the cores are shared out among their
    /// learners.
    #[arg(long, value_parser = ranges::count(1, 64))]
    pub(crate) parallel: Option<usize>,
    /// These seeds instead of the study's (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub(crate) seeds: Vec<u64>,
    /// This budget per trial instead of the study's (as `gait train --budget` reads it).
    #[arg(long)]
    pub(crate) budget: Option<String>,
    /// Only rewrite the summary from the trials on disk.
    #[arg(long)]
    pub(crate) summary_only: bool,
    /// Write one Kubernetes Job manifest per trial (and the volume claim) into DIR instead of
    /// training here.
    #[arg(long, value_name = "DIR", conflicts_with = "summary_only")]
    pub(crate) kubernetes: Option<PathBuf>,
}

/// `gait status`.
#[derive(Args)]
pub(crate) struct StatusArgs {
    /// The learner, e.g. http://127.0.0.1:50051.
    #[arg(long, env = "GAIT_LEARNER")]
    pub(crate) learner: String,
    /// Only the gRPC health check: exit 0 when the learner is SERVING (no token needed).
    #[arg(long, conflicts_with_all = ["watch", "json"])]
    pub(crate) health: bool,
    /// Print again every SECONDS (0.1 to 86400) until interrupted.
    #[arg(long, value_name = "SECONDS", value_parser = ranges::number_in(0.1, 86_400.0))]
    pub(crate) watch: Option<f64>,
    /// One JSON object per line instead of text.
    #[arg(long)]
    pub(crate) json: bool,
    #[command(flatten)]
    pub(crate) credentials: CredentialArgs,
}

/// How `gait status` and `gait eval` authenticate to a learner and trust its certificate.
#[derive(Args)]
pub(crate) struct CredentialArgs {
    /// Token of the learner.
    #[arg(long, env = "GAIT_TOKEN", hide_env_values = true)]
    pub(crate) token: Option<String>,
    /// File holding the token of the learner (used when --token / GAIT_TOKEN is unset).
    #[arg(long, env = "GAIT_TOKEN_FILE", value_name = "FILE")]
    pub(crate) token_file: Option<PathBuf>,
    /// PEM certificate of the CA that signed the learner's certificate (https URLs).
    #[arg(long, env = "GAIT_CA_CERT", value_name = "FILE")]
    pub(crate) ca_cert: Option<PathBuf>,
    /// PEM client certificate, for a learner that requires one (mutual TLS).
    #[arg(
        long,
        env = "GAIT_CLIENT_CERT",
        value_name = "FILE",
        requires = "client_key"
    )]
    pub(crate) client_cert: Option<PathBuf>,
    /// PEM private key of --client-cert.
    #[arg(
        long,
        env = "GAIT_CLIENT_KEY",
        value_name = "FILE",
        requires = "client_cert"
    )]
    pub(crate) client_key: Option<PathBuf>,
}

/// `gait train`.
#[derive(Args)]
pub(crate) struct TrainArgs {
    /// Experiment config (configs/*.toml), or a run directory to resume.
    #[arg(default_value = "configs/walk_torque_ppo.toml")]
    pub(crate) config: PathBuf,
    /// Actor processes (1 to 256).
    #[arg(long, default_value_t = 2, value_parser = ranges::count(1, 256))]
    pub(crate) actors: usize,
    /// Environments per actor, 1 to 4096 (default: the config's).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub(crate) envs: Option<u32>,
    /// Budget: env steps (2000000, 500k, 2M) or wall time (90s, 30m, 1h); default: the config's.
    #[arg(long)]
    pub(crate) budget: Option<crate::train::Budget>,
    /// Run directory (default: `runs/<config file stem>-<Unix time, s>`); a resumed run keeps
    /// its own.
    #[arg(long)]
    pub(crate) run_dir: Option<PathBuf>,
    /// Shared secret for actors and clients (a GAIT_TOKEN in the environment is passed on too).
    #[arg(long)]
    pub(crate) token: Option<String>,
    /// libtorch threads of the learner's updates, 0 for libtorch's default (one per core;
    /// default: the config's `experiment.learner_threads`). 1 when the cores are busy with
    /// other work: libtorch's threads then wait on each other.
    #[arg(long, value_parser = clap::value_parser!(u16))]
    pub(crate) learner_threads: Option<u16>,
    /// Stop (checkpointing, as on SIGTERM) when the process that started it exits, even by
    /// SIGKILL: `gait study` starts its trials so.
    #[arg(long)]
    pub(crate) stop_with_parent: bool,
}

#[derive(Subcommand)]
pub(crate) enum ScenarioCommand {
    /// Names and descriptions of the built-in scenarios.
    List,
    /// Configuration, observation indices, actions and reward terms of a scenario.
    Show {
        /// Built-in scenario name or scenario .toml file.
        scenario: String,
    },
}

#[derive(Subcommand)]
pub(crate) enum ReferenceCommand {
    /// Names, periods, speeds and sources of the built-in motions.
    List,
    /// Write a built-in motion as an OpenSim .mot/.sto (radians, `inDegrees=no`) or .csv.
    Export(ReferenceExportArgs),
    /// Duration, rate, detected cycle period and speed of a .mot/.sto/.csv motion.
    Inspect(ReferenceInspectArgs),
}

/// `gait reference export`.
#[derive(Args)]
pub(crate) struct ReferenceExportArgs {
    /// Built-in motion: walk, run, high_jump, repeated_jumps.
    pub(crate) name: String,
    /// Output file: .mot, .sto or .csv.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Cycles to write, 1 to 1000 (a one-off motion is written once).
    #[arg(long, default_value_t = 1, value_parser = ranges::count(1, 1000))]
    pub(crate) cycles: usize,
    /// Sample rate, Hz (1 to 10000).
    #[arg(long, default_value_t = 100.0, value_parser = ranges::number_in(1.0, 10_000.0))]
    pub(crate) rate_hz: f64,
    /// Model whose kinematics place the feet on the ground.
    #[arg(long, default_value = "default")]
    pub(crate) model: String,
    /// Put the lowest foot point on the ground at every sample (as the walking scenarios do).
    #[arg(long)]
    pub(crate) ground_every_sample: bool,
}

/// `gait reference inspect`.
#[derive(Args)]
pub(crate) struct ReferenceInspectArgs {
    /// Motion file: OpenSim .mot/.sto or CSV.
    pub(crate) file: PathBuf,
    /// Model whose coordinates are looked for.
    #[arg(long, default_value = "default")]
    pub(crate) model: String,
    /// Treadmill belt speed, m/s (−20 to 20), added to pelvis_tx.
    #[arg(long, value_parser = ranges::number_in(-20.0, 20.0))]
    pub(crate) treadmill_speed: Option<f64>,
}

#[derive(Subcommand)]
pub(crate) enum AnalyzeCommand {
    /// Joint moments of a motion (.mot/.sto/.csv) with the model's foot contact; writes an
    /// OpenSim-style .sto of `<coordinate>_moment` (N·m), `<coordinate>_force` (N), the ground
    /// force (N) and each foot's force (N) and centre of pressure (`<foot>_cop_x`, m).
    InverseDynamics(InverseDynamicsArgs),
    /// Muscle activations reproducing the inverse-dynamics moments (min Σ aᵖ, 0 ≤ a ≤ 1, with
    /// reserve actuators); writes `<muscle>` activation columns as OpenSim's
    /// `_StaticOptimization_activation.sto`.
    StaticOptimization(StaticOptimizationArgs),
}

/// The motion to analyse and how its kinematics are prepared.
#[derive(Args)]
pub(crate) struct AnalysisArgs {
    /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name.
    #[arg(long, default_value = "default")]
    pub(crate) model: String,
    /// Motion: OpenSim .mot/.sto (degrees when `inDegrees=yes`) or CSV, one column per free
    /// coordinate of the model.
    #[arg(long)]
    pub(crate) motion: PathBuf,
    /// Zero-lag 4th-order Butterworth cutoff applied to the coordinates before differentiating,
    /// Hz (above 0, at most 1000).
    #[arg(long, default_value_t = 6.0, value_parser = ranges::positive_up_to(1000.0))]
    pub(crate) filter_hz: f64,
    /// Do not filter the coordinates.
    #[arg(long, conflicts_with = "filter_hz")]
    pub(crate) no_filter: bool,
    /// Treadmill belt speed, m/s (−20 to 20): adds v·t to pelvis_tx so the stance feet stand still.
    #[arg(long, value_parser = ranges::number_in(-20.0, 20.0))]
    pub(crate) treadmill_speed: Option<f64>,
    /// First time analysed, s (default: the motion's first). The whole motion is filtered and
    /// differentiated first, so a window of complete gait cycles (heel strike to heel strike)
    /// avoids the recording's less accurate ends.
    #[arg(long, value_parser = ranges::finite)]
    pub(crate) start: Option<f64>,
    /// Last time analysed, s (default: the motion's last).
    #[arg(long, value_parser = ranges::finite)]
    pub(crate) end: Option<f64>,
    /// Where the foot–ground forces come from.
    #[arg(long, value_enum, default_value_t = ContactArg::WholeBody)]
    pub(crate) contact: ContactArg,
    /// With `--contact whole-body`: where a foot's forefoot load acts when its toes are welded
    /// (a locked metatarsophalangeal joint).
    #[arg(long, value_enum, default_value_t = ForefootArg::MetatarsalHeads)]
    pub(crate) forefoot: ForefootArg,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ForefootArg {
    /// Below the metatarsophalangeal joint, where a human forefoot's load centre lies.
    MetatarsalHeads,
    /// Below the toe sphere, as the contact model applies it in a forward simulation.
    ToeSphere,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ContactArg {
    /// Whole-body ground force (zero pelvis translation residuals), shared among the feet and
    /// spheres the contact model says support the body.
    WholeBody,
    /// The contact model's Hunt–Crossley forces at the recorded kinematics, as a forward
    /// simulation would apply them.
    ContactLaw,
}

#[derive(Args)]
pub(crate) struct InverseDynamicsArgs {
    #[command(flatten)]
    pub(crate) analysis: AnalysisArgs,
    /// Output .sto (or .csv).
    #[arg(long)]
    pub(crate) out: PathBuf,
}

#[derive(Args)]
pub(crate) struct StaticOptimizationArgs {
    #[command(flatten)]
    pub(crate) analysis: AnalysisArgs,
    /// Output of the activations, .sto (or .csv).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Also write muscle forces (N) and reserve actuators (`<coordinate>_reserve`, N·m) here.
    #[arg(long)]
    pub(crate) forces: Option<PathBuf>,
    /// Exponent p of the effort Σ aᵖ (above 1, at most 10).
    #[arg(long, default_value_t = 2.0, value_parser = ranges::above(1.0, 10.0))]
    pub(crate) exponent: f64,
    /// Optimal force of the reserve actuators, N·m (their cost is (r/r_opt)²; above 0, at
    /// most 1e6).
    #[arg(long, default_value_t = 1.0, value_parser = ranges::positive_up_to(1e6))]
    pub(crate) reserve_optimal_force: f64,
    /// Bound activations below by each muscle's minimum activation instead of 0.
    #[arg(long)]
    pub(crate) minimum_activation: bool,
}

/// What `gait view` draws and where.
#[derive(Args)]
pub(crate) struct ViewArgs {
    /// Motion: OpenSim .mot/.sto (degrees when `inDegrees=yes`) or CSV with the model's
    /// coordinates; `<muscle>_activation`, `<muscle>.activation` or
    /// `/forceset/<muscle>/activation` columns colour the muscles.
    pub(crate) motion: PathBuf,
    /// A motion drawn with it in green, behind it (e.g. the recording a controller imitates).
    #[arg(long)]
    pub(crate) reference: Option<PathBuf>,
    /// Output: .svg or .png.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name.
    #[arg(long, default_value = "default")]
    pub(crate) model: String,
    /// Stick figures in the filmstrip (1 to 200), evenly spaced in time from --start to --end.
    #[arg(long, default_value_t = 12, value_parser = ranges::count(1, crate::view::MAX_FRAMES as u64))]
    pub(crate) frames: usize,
    /// Treadmill belt speed, m/s (−20 to 20): adds v·t to pelvis_tx, so the ground marks show the progress.
    #[arg(long, value_parser = ranges::number_in(-20.0, 20.0))]
    pub(crate) treadmill_speed: Option<f64>,
    /// Shift each motion's pelvis_ty so its lowest foot point touches the ground (recordings made
    /// with another model's pelvis).
    #[arg(long)]
    pub(crate) on_ground: bool,
    /// First time drawn, s (default: the motion's first).
    #[arg(long, value_parser = ranges::finite)]
    pub(crate) start: Option<f64>,
    /// Last time drawn, s (default: the motion's last).
    #[arg(long, value_parser = ranges::finite)]
    pub(crate) end: Option<f64>,
}

#[derive(Subcommand)]
pub(crate) enum ModelCommand {
    /// Print bodies, joints, coordinates with ranges, contacts, forces, actuators, muscles, mass.
    Inspect {
        /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name (see `gait model list`).
        model: String,
    },
    /// List the built-in models.
    List,
}

#[derive(Subcommand)]
pub(crate) enum BenchCommand {
    /// Simulate on one core and report the speed; ends with `realtime_factor=X`.
    Sim(BenchSimArgs),
    /// Step a batch of task environments (observation and reward included) on one core with
    /// random actions; ends with `env_steps_per_s=X ratio_to_simulator=Y`.
    Env(BenchEnvArgs),
    /// Load a running learner with recorded chunks: record a pool of real chunks once with
    /// the actor's rollout, replay them at full speed from several registrations, and measure
    /// with the learner's own counters the env steps/s (chunks/s, MB/s) it takes in, against
    /// one actor core's rate; ends with `... ingest_env_steps_per_s=X ... actors_per_learner=Y`.
    Ingest(BenchIngestArgs),
}

/// `gait bench ingest`.
#[derive(Args)]
pub(crate) struct BenchIngestArgs {
    /// The learner, e.g. http://127.0.0.1:50051.
    #[arg(long, env = "GAIT_LEARNER")]
    pub(crate) learner: String,
    /// Replaying registrations at once (1 to 1024), each with a connection, a policy stream
    /// and a trajectory stream of its own; the learner's `[limits]` bound them
    /// (max_upload_streams and max_connections, 64 each by default).
    #[arg(long, default_value_t = 4, value_parser = ranges::count(1, 1024))]
    pub(crate) streams: usize,
    /// Length of the measured window, s (0.5 to 86400).
    #[arg(long, default_value_t = 30.0, value_parser = ranges::number_in(0.5, 86_400.0))]
    pub(crate) seconds: f64,
    /// Replay before the window opens, s (0 to 600): streams open, the learner's queue fills.
    #[arg(long, default_value_t = 3.0, value_parser = ranges::number_in(0.0, 600.0))]
    pub(crate) warmup: f64,
    /// Chunks to record before the replay (1 to 100000; whole rounds of the environments).
    #[arg(long, default_value_t = 64, value_parser = ranges::count(1, 100_000))]
    pub(crate) record_chunks: usize,
    /// Environments to ask for, 0 to 4096 (0: the learner's default, as gait-actor asks).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=4096))]
    pub(crate) envs: u32,
    /// Seconds between progress lines (0.1 to 3600).
    #[arg(long, default_value_t = 5.0, value_parser = ranges::number_in(0.1, 3600.0))]
    pub(crate) progress: f64,
    #[command(flatten)]
    pub(crate) credentials: CredentialArgs,
}

/// `gait bench env`.
#[derive(Args)]
pub(crate) struct BenchEnvArgs {
    /// Scenario: a built-in name (walk_torque, walk_muscle, ...) or a scenario .toml file.
    #[arg(default_value = "walk_torque")]
    pub(crate) scenario: String,
    /// Environments in the batch (1 to 4096).
    #[arg(long, default_value_t = 8, value_parser = ranges::count(1, 4096))]
    pub(crate) envs: usize,
    /// Batch steps (1 to 10⁷).
    #[arg(long, default_value_t = 500, value_parser = ranges::count(1, 10_000_000))]
    pub(crate) steps: usize,
}

/// Which model, and how it is actuated.
#[derive(Args, Clone)]
pub(crate) struct ModelArgs {
    /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name.
    #[arg(long, default_value = "default")]
    pub(crate) model: String,
    /// Drive the model with the study's PD target-angle actuators (muscles off).
    #[arg(long, conflicts_with = "passive")]
    pub(crate) torque: bool,
    /// Remove every actuator and muscle force.
    #[arg(long)]
    pub(crate) passive: bool,
}

#[derive(Args, Clone)]
pub(crate) struct IntegrationArgs {
    /// Integration method.
    #[arg(long, value_enum, default_value_t = IntegratorArg::ImplicitEuler)]
    pub(crate) integrator: IntegratorArg,
    /// Longest integration step, s (1e-6 to 0.1).
    #[arg(long, default_value_t = 0.001, value_parser = ranges::number_in(1e-6, 0.1))]
    pub(crate) dt: f64,
    /// Control (and output) interval, s (1e-4 to 1).
    #[arg(long, default_value_t = 0.01, value_parser = ranges::number_in(1e-4, 1.0))]
    pub(crate) control_dt: f64,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum IntegratorArg {
    /// Classical 4th-order Runge–Kutta.
    Rk4,
    /// Semi-implicit (symplectic) Euler.
    Euler,
    /// ROS2 Rosenbrock W-method, linearly implicit in contact and actuator damping.
    Ros2,
    /// Euler linearly implicit in contact and actuator damping (MuJoCo's "implicitfast").
    ImplicitEuler,
}

/// Where a simulation starts and what drives it (`gait sim`, `gait bench sim`).
#[derive(Args)]
pub(crate) struct StartArgs {
    /// Initial state (`gait bench sim`: of every episode): OpenSim .sto/.mot or CSV, its first
    /// row, time reset to 0; model defaults otherwise.
    #[arg(long)]
    pub(crate) init: Option<PathBuf>,
    /// Controls: a .sto/.mot/CSV file with one column per actuator or muscle (named as the
    /// model names them; muscle columns may also be `<muscle>.excitation` or
    /// `/forceset/<muscle>`), or one constant for all. PD controls are target angles (rad),
    /// muscle controls excitations in [0, 1].
    #[arg(long)]
    pub(crate) controls: Option<String>,
}

/// `gait bench sim`.
#[derive(Args)]
pub(crate) struct BenchSimArgs {
    #[command(flatten)]
    pub(crate) model: ModelArgs,
    #[command(flatten)]
    pub(crate) start: StartArgs,
    /// Simulated duration of one episode, s (above 0, at most 10⁵).
    #[arg(long, default_value_t = 10.0, value_parser = ranges::positive_up_to(1e5))]
    pub(crate) duration: f64,
    /// Episodes, each from the initial state; the speed is over all of them (1 to 10⁶).
    #[arg(long, default_value_t = 1, value_parser = ranges::count(1, 1_000_000))]
    pub(crate) episodes: usize,
    #[command(flatten)]
    pub(crate) integration: IntegrationArgs,
}

/// `gait sim`.
#[derive(Args)]
pub(crate) struct SimArgs {
    #[command(flatten)]
    pub(crate) model: ModelArgs,
    #[command(flatten)]
    pub(crate) start: StartArgs,
    /// Simulated duration, s (above 0, at most 10⁵).
    #[arg(long, value_parser = ranges::positive_up_to(1e5))]
    pub(crate) duration: f64,
    /// Output file (.sto, or .csv): time, coordinates, speeds, and each muscle's activation and
    /// fibre length.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Also write every per-step output (accelerations, body and COM positions and velocities,
    /// absolute and relative to the pelvis, contact wrenches, limit forces, actuator torques and
    /// powers; per muscle excitation, activation, path length and speed, fibre length and
    /// velocity, pennation, tendon length and force, active and passive fibre force, moment
    /// arms and the four Wang 2012 metabolic rates; muscle moments per coordinate and the
    /// whole-body metabolic rate) to this .csv or .sto file.
    #[arg(long)]
    pub(crate) outputs: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) integration: IntegrationArgs,
}
