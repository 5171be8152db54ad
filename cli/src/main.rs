//! `gait`: the user-facing command of gait-rl.
//!
//! It inspects models, runs forward simulations (torque- or muscle-driven) for people and for
//! outside checks, analyses motions (inverse dynamics, static optimisation), exports and inspects
//! reference motions, shows scenarios, draws motions (`gait view`), benchmarks the simulator and
//! the task environments, and drives the distributed service: a local training run (`gait
//! train`), evaluation of a policy (`gait eval`) and a learner's status (`gait status`).

mod analyze;
mod bench_env;
mod columns;
mod energy;
mod eval;
mod inspect;
mod reference;
mod remote;
mod scenario;
mod simulate;
mod status;
mod train;
mod view;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

#[derive(Parser)]
#[command(
    name = "gait",
    version,
    about = "gait-rl: learn and study controllers that imitate human gaits"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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
    /// length; `--out` writes the motion as OpenSim .mot and CSV.
    Eval(EvalArgs),
    /// A running learner's health and progress: policy version, env steps, actors, returns,
    /// rejected / stale / broken uploads; `--watch` repeats, `--health` is a probe (exit 0 when
    /// SERVING), `--json` prints one object per line.
    Status(StatusArgs),
    /// Task scenarios (the study's gaits, the kick, the pendulum check): list them, or show one's
    /// configuration, observation layout, actions and reward terms.
    #[command(subcommand)]
    Scenario(ScenarioCommand),
    /// Draw a motion (.mot/.sto/.csv) as a stick-figure filmstrip above its joint-angle curves,
    /// as SVG or PNG: the motion in red, `--reference` in green, muscles coloured from blue
    /// (activation 0) to red (1) when the file has activations.
    View(ViewArgs),
}

/// `gait eval`.
#[derive(Args)]
struct EvalArgs {
    /// A running learner, e.g. http://127.0.0.1:50051.
    #[arg(long, conflicts_with = "checkpoint")]
    learner: Option<String>,
    /// A run directory (its newest checkpoint) or one checkpoint directory.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Episodes.
    #[arg(long, default_value_t = 5)]
    episodes: u32,
    /// Episode length, s (0: the scenario's horizon).
    #[arg(long, default_value_t = 0.0)]
    duration: f64,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the first episode's motion to FILE.mot and FILE.csv.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Token of the learner (default: GAIT_TOKEN).
    #[arg(long)]
    token: Option<String>,
}

/// `gait status`.
#[derive(Args)]
struct StatusArgs {
    /// The learner, e.g. http://127.0.0.1:50051.
    #[arg(long, env = "GAIT_LEARNER")]
    learner: String,
    /// Only the gRPC health check: exit 0 when the learner is SERVING (no token needed).
    #[arg(long, conflicts_with_all = ["watch", "json"])]
    health: bool,
    /// Print again every SECONDS until interrupted.
    #[arg(long, value_name = "SECONDS")]
    watch: Option<f64>,
    /// One JSON object per line instead of text.
    #[arg(long)]
    json: bool,
    /// Token of the learner (default: GAIT_TOKEN).
    #[arg(long)]
    token: Option<String>,
}

/// `gait train`.
#[derive(Args)]
struct TrainArgs {
    /// Experiment config (configs/*.toml), or a run directory to resume.
    #[arg(default_value = "configs/walk_torque_ppo.toml")]
    config: PathBuf,
    /// Actor processes.
    #[arg(long, default_value_t = 2)]
    actors: usize,
    /// Environments per actor (default: the config's).
    #[arg(long)]
    envs: Option<u32>,
    /// Budget: env steps (2000000, 500k, 2M) or wall time (90s, 30m, 1h); default: the config's.
    #[arg(long)]
    budget: Option<train::Budget>,
    /// Run directory (default: `runs/<config file stem>-<Unix time, s>`); a resumed run keeps
    /// its own.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Shared secret for actors and clients (a GAIT_TOKEN in the environment is passed on too).
    #[arg(long)]
    token: Option<String>,
}

#[derive(Subcommand)]
enum ScenarioCommand {
    /// Names and descriptions of the built-in scenarios.
    List,
    /// Configuration, observation indices, actions and reward terms of a scenario.
    Show {
        /// Built-in scenario name or scenario .toml file.
        scenario: String,
    },
}

#[derive(Subcommand)]
enum ReferenceCommand {
    /// Names, periods, speeds and sources of the built-in motions.
    List,
    /// Write a built-in motion as an OpenSim .mot/.sto (radians, `inDegrees=no`) or .csv.
    Export(ReferenceExportArgs),
    /// Duration, rate, detected cycle period and speed of a .mot/.sto/.csv motion.
    Inspect(ReferenceInspectArgs),
}

/// `gait reference export`.
#[derive(Args)]
struct ReferenceExportArgs {
    /// Built-in motion: walk, run, high_jump, repeated_jumps.
    name: String,
    /// Output file: .mot, .sto or .csv.
    #[arg(long)]
    out: PathBuf,
    /// Cycles to write (a one-off motion is written once).
    #[arg(long, default_value_t = 1)]
    cycles: usize,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    rate_hz: f64,
    /// Model whose kinematics place the feet on the ground.
    #[arg(long, default_value = "default")]
    model: String,
    /// Put the lowest foot point on the ground at every sample (as the walking scenarios do).
    #[arg(long)]
    ground_every_sample: bool,
}

/// `gait reference inspect`.
#[derive(Args)]
struct ReferenceInspectArgs {
    /// Motion file: OpenSim .mot/.sto or CSV.
    file: PathBuf,
    /// Model whose coordinates are looked for.
    #[arg(long, default_value = "default")]
    model: String,
    /// Treadmill belt speed, m/s, added to pelvis_tx.
    #[arg(long)]
    treadmill_speed: Option<f64>,
}

#[derive(Subcommand)]
enum AnalyzeCommand {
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
struct AnalysisArgs {
    /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name.
    #[arg(long, default_value = "default")]
    model: String,
    /// Motion: OpenSim .mot/.sto (degrees when `inDegrees=yes`) or CSV, one column per free
    /// coordinate of the model.
    #[arg(long)]
    motion: PathBuf,
    /// Zero-lag 4th-order Butterworth cutoff applied to the coordinates before differentiating,
    /// Hz.
    #[arg(long, default_value_t = 6.0)]
    filter_hz: f64,
    /// Do not filter the coordinates.
    #[arg(long, conflicts_with = "filter_hz")]
    no_filter: bool,
    /// Treadmill belt speed, m/s: adds v·t to pelvis_tx so the stance feet stand still.
    #[arg(long)]
    treadmill_speed: Option<f64>,
    /// First time analysed, s (default: the motion's first). The whole motion is filtered and
    /// differentiated first, so a window of complete gait cycles (heel strike to heel strike)
    /// avoids the recording's less accurate ends.
    #[arg(long)]
    start: Option<f64>,
    /// Last time analysed, s (default: the motion's last).
    #[arg(long)]
    end: Option<f64>,
    /// Where the foot–ground forces come from.
    #[arg(long, value_enum, default_value_t = ContactArg::WholeBody)]
    contact: ContactArg,
    /// With `--contact whole-body`: where a foot's forefoot load acts when its toes are welded
    /// (a locked metatarsophalangeal joint).
    #[arg(long, value_enum, default_value_t = ForefootArg::MetatarsalHeads)]
    forefoot: ForefootArg,
}

#[derive(Clone, Copy, ValueEnum)]
enum ForefootArg {
    /// Below the metatarsophalangeal joint, where a human forefoot's load centre lies.
    MetatarsalHeads,
    /// Below the toe sphere, as the contact model applies it in a forward simulation.
    ToeSphere,
}

#[derive(Clone, Copy, ValueEnum)]
enum ContactArg {
    /// Whole-body ground force (zero pelvis translation residuals), shared among the feet and
    /// spheres the contact model says support the body.
    WholeBody,
    /// The contact model's Hunt–Crossley forces at the recorded kinematics, as a forward
    /// simulation would apply them.
    ContactLaw,
}

#[derive(Args)]
struct InverseDynamicsArgs {
    #[command(flatten)]
    analysis: AnalysisArgs,
    /// Output .sto (or .csv).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct StaticOptimizationArgs {
    #[command(flatten)]
    analysis: AnalysisArgs,
    /// Output of the activations, .sto (or .csv).
    #[arg(long)]
    out: PathBuf,
    /// Also write muscle forces (N) and reserve actuators (`<coordinate>_reserve`, N·m) here.
    #[arg(long)]
    forces: Option<PathBuf>,
    /// Exponent p of the effort Σ aᵖ (> 1).
    #[arg(long, default_value_t = 2.0)]
    exponent: f64,
    /// Optimal force of the reserve actuators, N·m (their cost is (r/r_opt)²).
    #[arg(long, default_value_t = 1.0)]
    reserve_optimal_force: f64,
    /// Bound activations below by each muscle's minimum activation instead of 0.
    #[arg(long)]
    minimum_activation: bool,
}

/// What `gait view` draws and where.
#[derive(Args)]
struct ViewArgs {
    /// Motion: OpenSim .mot/.sto (degrees when `inDegrees=yes`) or CSV with the model's
    /// coordinates; `<muscle>_activation`, `<muscle>.activation` or
    /// `/forceset/<muscle>/activation` columns colour the muscles.
    motion: PathBuf,
    /// A motion drawn with it in green, behind it (e.g. the recording a controller imitates).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Output: .svg or .png.
    #[arg(long)]
    out: PathBuf,
    /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name.
    #[arg(long, default_value = "default")]
    model: String,
    /// Stick figures in the filmstrip (1 to 200), evenly spaced in time from --start to --end.
    #[arg(long, default_value_t = 12)]
    frames: usize,
    /// Treadmill belt speed, m/s: adds v·t to pelvis_tx, so the ground marks show the progress.
    #[arg(long)]
    treadmill_speed: Option<f64>,
    /// Shift each motion's pelvis_ty so its lowest foot point touches the ground (recordings made
    /// with another model's pelvis).
    #[arg(long)]
    on_ground: bool,
    /// First time drawn, s (default: the motion's first).
    #[arg(long)]
    start: Option<f64>,
    /// Last time drawn, s (default: the motion's last).
    #[arg(long)]
    end: Option<f64>,
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Print bodies, joints, coordinates with ranges, contacts, forces, actuators, muscles, mass.
    Inspect {
        /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name (see `gait model list`).
        model: String,
    },
    /// List the built-in models.
    List,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Simulate on one core and report the speed; ends with `realtime_factor=X`.
    Sim(BenchSimArgs),
    /// Step a batch of task environments (observation and reward included) on one core with
    /// random actions; ends with `env_steps_per_s=X ratio_to_simulator=Y`.
    Env(BenchEnvArgs),
}

/// `gait bench env`.
#[derive(Args)]
struct BenchEnvArgs {
    /// Scenario: a built-in name (walk_torque, walk_muscle, ...) or a scenario .toml file.
    #[arg(default_value = "walk_torque")]
    scenario: String,
    /// Environments in the batch.
    #[arg(long, default_value_t = 8)]
    envs: usize,
    /// Batch steps.
    #[arg(long, default_value_t = 500)]
    steps: usize,
}

/// Which model, and how it is actuated.
#[derive(Args, Clone)]
struct ModelArgs {
    /// Model: an OpenSim .osim file, a gait-rl .toml file, or a built-in name.
    #[arg(long, default_value = "default")]
    model: String,
    /// Drive the model with the study's PD target-angle actuators (muscles off).
    #[arg(long, conflicts_with = "passive")]
    torque: bool,
    /// Remove every actuator and muscle force.
    #[arg(long)]
    passive: bool,
}

#[derive(Args, Clone)]
struct IntegrationArgs {
    /// Integration method.
    #[arg(long, value_enum, default_value_t = IntegratorArg::ImplicitEuler)]
    integrator: IntegratorArg,
    /// Longest integration step, s.
    #[arg(long, default_value_t = 0.001)]
    dt: f64,
    /// Control (and output) interval, s.
    #[arg(long, default_value_t = 0.01)]
    control_dt: f64,
}

#[derive(Clone, Copy, ValueEnum)]
enum IntegratorArg {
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
struct StartArgs {
    /// Initial state (`gait bench sim`: of every episode): OpenSim .sto/.mot or CSV, its first
    /// row, time reset to 0; model defaults otherwise.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Controls: a .sto/.mot/CSV file with one column per actuator or muscle (named as the
    /// model names them; muscle columns may also be `<muscle>.excitation` or
    /// `/forceset/<muscle>`), or one constant for all. PD controls are target angles (rad),
    /// muscle controls excitations in [0, 1].
    #[arg(long)]
    controls: Option<String>,
}

/// `gait bench sim`.
#[derive(Args)]
struct BenchSimArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    start: StartArgs,
    /// Simulated duration of one episode, s.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Episodes, each from the initial state; the speed is over all of them.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    #[command(flatten)]
    integration: IntegrationArgs,
}

/// `gait sim`.
#[derive(Args)]
struct SimArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    start: StartArgs,
    /// Simulated duration, s.
    #[arg(long)]
    duration: f64,
    /// Output file (.sto, or .csv): time, coordinates, speeds, and each muscle's activation and
    /// fibre length.
    #[arg(long)]
    out: PathBuf,
    /// Also write every per-step output (accelerations, body and COM positions and velocities,
    /// absolute and relative to the pelvis, contact wrenches, limit forces, actuator torques and
    /// powers; per muscle excitation, activation, path length and speed, fibre length and
    /// velocity, pennation, tendon length and force, active and passive fibre force, moment
    /// arms and the four Wang 2012 metabolic rates; muscle moments per coordinate and the
    /// whole-body metabolic rate) to this .csv or .sto file.
    #[arg(long)]
    outputs: Option<PathBuf>,
    #[command(flatten)]
    integration: IntegrationArgs,
}

/// `gait … | head` closes stdout early; `println!` then panics with "Broken pipe". Exit quietly
/// instead, as command-line tools do, and leave every other panic to the default hook.
fn exit_quietly_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or_default();
        if message.contains("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    exit_quietly_on_closed_stdout();
    let cli = Cli::parse();
    if let Command::Train(args) = &cli.command {
        return train::run(args).unwrap_or_else(|error| {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        });
    }
    let result = match cli.command {
        Command::Train(_) => unreachable!("handled above"),
        Command::Eval(args) => eval::run(&args),
        Command::Status(args) => status::run(&args),
        Command::Model(ModelCommand::Inspect { model }) => inspect::run(&model),
        Command::Model(ModelCommand::List) => {
            inspect::list();
            Ok(())
        }
        Command::Sim(args) => simulate::run(&args),
        Command::Bench(BenchCommand::Sim(args)) => simulate::bench(&args),
        Command::Bench(BenchCommand::Env(args)) => bench_env::run(&args),
        Command::Analyze(AnalyzeCommand::InverseDynamics(args)) => {
            analyze::inverse_dynamics_command(&args)
        }
        Command::Analyze(AnalyzeCommand::StaticOptimization(args)) => {
            analyze::static_optimization_command(&args)
        }
        Command::View(args) => view::run(&args),
        Command::Scenario(ScenarioCommand::List) => scenario::list(),
        Command::Scenario(ScenarioCommand::Show { scenario }) => scenario::show(&scenario),
        Command::Reference(ReferenceCommand::List) => reference::list(),
        Command::Reference(ReferenceCommand::Export(args)) => reference::export(&args),
        Command::Reference(ReferenceCommand::Inspect(args)) => reference::inspect(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
