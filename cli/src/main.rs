//! `gait`: the user-facing command of gait-rl.
//!
//! Today it inspects models, runs forward simulations for people and for outside checks, and
//! benchmarks the simulator; training and evaluation join it with the distributed service.

mod inspect;
mod simulate;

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
    /// Run a forward simulation and write the motion as an OpenSim .sto (or .csv).
    Sim(SimArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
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

#[derive(Args)]
struct BenchSimArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Initial state of every episode: OpenSim .sto/.mot or CSV (first row); model defaults
    /// otherwise.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Controls: a .sto/.mot/CSV file with one column per actuator or muscle, or one constant
    /// for all (muscle excitations, or PD targets in rad).
    #[arg(long)]
    controls: Option<String>,
    /// Simulated duration of one episode, s.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Episodes, each from the initial state; the speed is over all of them.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    #[command(flatten)]
    integration: IntegrationArgs,
}

#[derive(Args)]
struct SimArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Initial state: OpenSim .sto/.mot or CSV (first row is used); model defaults otherwise.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Controls: a .sto/.mot/CSV file with one column per actuator or muscle (named as the
    /// model names them; muscle columns may also be `<muscle>.excitation` or
    /// `/forceset/<muscle>`), or one constant for all. PD controls are target angles (rad),
    /// muscle controls excitations in [0, 1].
    #[arg(long)]
    controls: Option<String>,
    /// Simulated duration, s.
    #[arg(long)]
    duration: f64,
    /// Output file (.sto, or .csv).
    #[arg(long)]
    out: PathBuf,
    /// Also write every per-step output (accelerations, body and COM positions and velocities,
    /// absolute and relative to the pelvis, contact wrenches, limit forces, actuator torques and
    /// powers) to this .csv or .sto file.
    #[arg(long)]
    outputs: Option<PathBuf>,
    #[command(flatten)]
    integration: IntegrationArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(ModelCommand::Inspect { model }) => inspect::run(&model),
        Command::Model(ModelCommand::List) => {
            inspect::list();
            Ok(())
        }
        Command::Sim(args) => simulate::run(&args),
        Command::Bench(BenchCommand::Sim(args)) => simulate::bench(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
