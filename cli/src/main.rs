//! `gait`: the user-facing command of gait-rl.
//!
//! It inspects models, runs forward simulations (torque- or muscle-driven) for people and for
//! outside checks, analyses motions (inverse dynamics, static optimisation), exports and inspects
//! reference motions, shows scenarios, draws motions (`gait view`), benchmarks the simulator,
//! the task environments and a learner's ingest (`gait bench ingest`), and drives the
//! distributed service: a local training run (`gait train`), evaluation of a policy (`gait
//! eval`) and a learner's status (`gait status`).

mod analyze;
mod args;
mod bench_env;
mod bench_ingest;
mod energy;
mod eval;
mod inspect;
mod ranges;
mod reference;
mod remote;
mod report;
mod results;
mod scenario;
mod simulate;
mod status;
mod study;
mod token;
mod train;
mod trial_config;
mod view;

use std::process::ExitCode;

use args::{
    AnalyzeCommand, BenchCommand, Cli, Command, ModelCommand, ReferenceCommand, ScenarioCommand,
};
use clap::Parser;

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
        Command::Bench(BenchCommand::Ingest(args)) => bench_ingest::run(&args),
        Command::Analyze(AnalyzeCommand::InverseDynamics(args)) => {
            analyze::inverse_dynamics_command(&args)
        }
        Command::Analyze(AnalyzeCommand::StaticOptimization(args)) => {
            analyze::static_optimization_command(&args)
        }
        Command::View(args) => view::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Results(args) => results::run(&args),
        Command::Study(args) => study::run(&args),
        Command::Token { file } => token::run(&file),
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
