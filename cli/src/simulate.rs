//! `gait sim` and `gait bench sim`.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, bail};
use sim_core::columns;
use sim_core::state_file::{ControlSchedule, state_from_table};
use sim_core::{Actuation, IntegrationParameters, Integrator, Model, Simulator, State, Table};

use crate::args::{BenchSimArgs, IntegrationArgs, IntegratorArg, ModelArgs, SimArgs, StartArgs};
use crate::energy::EnergyLedger;

/// The model of `--model`, with `--torque` or `--passive` applied.
fn load_model(args: &ModelArgs) -> anyhow::Result<Model> {
    let model = Model::load(&args.model)?;
    Ok(match (args.torque, args.passive) {
        (true, _) => model.with_actuation(Actuation::Torque)?,
        (_, true) => model.with_actuation(Actuation::Passive)?,
        _ => model,
    })
}

/// The integration parameters of the options (their ranges are the flags').
fn parameters(args: &IntegrationArgs) -> IntegrationParameters {
    IntegrationParameters {
        integrator: match args.integrator {
            IntegratorArg::Rk4 => Integrator::Rk4,
            IntegratorArg::Euler => Integrator::SemiImplicitEuler,
            IntegratorArg::Ros2 => Integrator::Ros2,
            IntegratorArg::ImplicitEuler => Integrator::ImplicitEuler,
        },
        max_step_s: args.dt,
        ..IntegrationParameters::default()
    }
}

/// Prints a note listing `items` (the first 12, then how many more).
fn note_list(what: &str, items: &[String]) {
    const SHOWN: usize = 12;
    if items.is_empty() {
        return;
    }
    let mut list = items[..items.len().min(SHOWN)].join(", ");
    if items.len() > SHOWN {
        list.push_str(&format!(", … ({} more)", items.len() - SHOWN));
    }
    eprintln!("note: {what} ({}): {list}", items.len());
}

/// The first row of `init` (time reset to 0), or the model's default state.
fn initial_state(model: &Model, init: Option<&Path>) -> anyhow::Result<State> {
    let Some(path) = init else {
        return Ok(model.default_state());
    };
    let table = Table::read(path)?;
    let read = state_from_table(model, &table, 0);
    note_list(
        &format!(
            "{}: columns ignored (not free coordinates or muscle states of the model)",
            path.display()
        ),
        &read.ignored,
    );
    note_list(
        &format!(
            "{}: coordinates not in the file, left at their defaults",
            path.display()
        ),
        &read.defaulted,
    );
    let mut state = read.state;
    state.time_s = 0.0;
    Ok(state)
}

/// The controls of `--controls`: one constant for all, a file's columns by name, or the model's
/// defaults without it.
fn control_schedule(model: &Model, controls: Option<&str>) -> anyhow::Result<ControlSchedule> {
    let n = model.control_names().len();
    let fallback = model.default_controls();
    let Some(controls) = controls else {
        return Ok(ControlSchedule::from_table(
            model,
            &Table::new("", vec!["time".into()]),
            &fallback,
        )
        .schedule);
    };
    if let Ok(value) = controls.trim().parse::<f64>() {
        if !value.is_finite() {
            bail!("--controls {controls}: the constant control must be a finite number");
        }
        if n == 0 {
            eprintln!(
                "note: the model has no actuators or muscles; --controls {controls} has no effect"
            );
        }
        if !model.muscles().is_empty() && !(0.0..=1.0).contains(&value) {
            bail!("--controls {controls}: a muscle excitation must lie in [0, 1]");
        }
        return Ok(ControlSchedule::constant(n, value));
    }
    let path = Path::new(controls);
    if !path.exists() {
        bail!("--controls {controls}: neither a number nor an existing file");
    }
    let table = Table::read(path)?;
    let read = ControlSchedule::from_table(model, &table, &fallback);
    note_list(
        &format!("{controls}: columns ignored (no actuator or muscle of that name)"),
        &read.ignored,
    );
    note_list(
        &format!(
            "{controls}: controls without a column, held at their defaults (PD: the default pose; muscles: the default activation)"
        ),
        &read.defaulted,
    );
    Ok(read.schedule)
}

/// A simulation ready to run: the model and its simulator, the initial state, the controls
/// and the control steps of the duration.
struct Setup {
    model: Arc<Model>,
    parameters: IntegrationParameters,
    simulator: Simulator,
    initial: State,
    schedule: ControlSchedule,
    /// Control (and output) interval, s.
    control_dt: f64,
    /// Control steps in the duration (at least 1).
    steps: usize,
}

impl Setup {
    /// The setup of the options for `duration_s` seconds.
    fn new(
        model: &ModelArgs,
        start: &StartArgs,
        integration: &IntegrationArgs,
        duration_s: f64,
    ) -> anyhow::Result<Self> {
        let model = Arc::new(load_model(model)?);
        let parameters = parameters(integration);
        let initial = initial_state(&model, start.init.as_deref())?;
        let schedule = control_schedule(&model, start.controls.as_deref())?;
        let simulator = Simulator::with_parameters(model.clone(), parameters);
        let control_dt = integration.control_dt;
        Ok(Self {
            model,
            parameters,
            simulator,
            initial,
            schedule,
            control_dt,
            steps: (duration_s / control_dt).round().max(1.0) as usize,
        })
    }
}

/// Writes the state table to `--out` and, with `--outputs`, the per-step outputs there.
fn write_tables(args: &SimArgs, table: &Table, outputs: &Table) -> anyhow::Result<()> {
    table
        .write(&args.out)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    if let Some(path) = &args.outputs {
        outputs
            .write(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Runs `gait sim`: simulates `--duration` s from the initial state under the controls,
/// records a row every control step, writes the tables even when the simulation stops early,
/// and prints the metabolic report of a muscle-driven model.
pub fn run(args: &SimArgs) -> anyhow::Result<()> {
    let Setup {
        model,
        mut simulator,
        initial: mut state,
        schedule,
        control_dt,
        steps,
        ..
    } = Setup::new(&args.model, &args.start, &args.integration, args.duration)?;
    let mut table = Table::new(
        &format!("gait sim: {}", model.name()),
        columns::state_labels(&model),
    );
    let mut outputs = Table::new(
        &format!("gait sim outputs: {}", model.name()),
        columns::outputs_labels(&model),
    );
    let mut controls = vec![0.0; model.control_names().len()];
    let mut energy = EnergyLedger::new(&model);
    let muscles = !model.muscles().is_empty();
    table.push_row(columns::state_row(&model, &state));
    for k in 0..=steps {
        schedule.at(state.time_s, &mut controls);
        if args.outputs.is_some() || muscles {
            let out = simulator.outputs(&state, &controls)?;
            if args.outputs.is_some() {
                outputs.push_row(columns::outputs_row(&out));
            }
            if k < steps {
                energy.add(&out, control_dt);
            }
        }
        if k == steps {
            break;
        }
        if let Err(error) = simulator.step(&mut state, &controls, control_dt) {
            write_tables(args, &table, &outputs)?;
            return Err(error).with_context(|| {
                format!(
                    "simulation stopped after {:.3} s; {} rows kept in {}",
                    state.time_s,
                    k + 1,
                    args.out.display()
                )
            });
        }
        state.time_s = (k + 1) as f64 * control_dt;
        table.push_row(columns::state_row(&model, &state));
    }
    write_tables(args, &table, &outputs)?;
    if let Some(path) = &args.outputs {
        eprintln!(
            "wrote {} ({} columns)",
            path.display(),
            outputs.labels.len()
        );
    }
    eprintln!(
        "wrote {} ({} rows, {:.3} s at {} Hz)",
        args.out.display(),
        table.rows.len(),
        args.duration,
        (1.0 / control_dt).round()
    );
    print!("{}", energy.report(control_dt));
    Ok(())
}

/// Runs `gait bench sim`: `--episodes` episodes of `--duration` s on one core (a failed step
/// restarts the episode from the initial state), then prints the speed.
pub fn bench(args: &BenchSimArgs) -> anyhow::Result<()> {
    let Setup {
        model,
        parameters,
        mut simulator,
        initial,
        schedule,
        control_dt,
        steps,
    } = Setup::new(&args.model, &args.start, &args.integration, args.duration)?;
    let mut controls = vec![0.0; model.control_names().len()];
    let mut restarts = 0;
    let start = Instant::now();
    for _ in 0..args.episodes {
        let mut state = initial.clone();
        for _ in 0..steps {
            schedule.at(state.time_s, &mut controls);
            if simulator.step(&mut state, &controls, control_dt).is_err() {
                // A fallen or diverged model restarts from its initial state; the cost is counted.
                restarts += 1;
                state = initial.clone();
            }
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let total_steps = steps * args.episodes;
    let simulated = total_steps as f64 * control_dt;
    let substeps = parameters.substeps(control_dt);
    println!(
        "model={} actuation={:?} dof={} muscles={} integrator={:?} dt={} s control_dt={} s",
        model.name(),
        model.description().default_actuation,
        model.dof(),
        model.muscles().len(),
        parameters.integrator,
        parameters.max_step_s,
        control_dt
    );
    println!(
        "episodes={} simulated={simulated:.3} s wall={wall:.4} s control_steps_per_s={:.0} integration_steps_per_s={:.0} restarts={restarts}",
        args.episodes,
        total_steps as f64 / wall,
        (total_steps * substeps) as f64 / wall
    );
    println!("realtime_factor={:.1}", simulated / wall);
    Ok(())
}
