//! Criterion benches of the simulator step, grouped by regime: flight (no contact) vs stance
//! (feet loaded); passive, PD torque-driven and muscle-driven (14 Millard muscles); one 10 ms
//! control step (ten 1 ms ROS2 steps) and one evaluation of the equations of motion.

use std::sync::Arc;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sim_core::dynamics::{Dynamics, ForceSelection};
use sim_core::{Actuation, Model, State};

fn stance_state(model: &Model) -> State {
    // The SCONE gait initial state: heel of the right foot and toes of the left loaded.
    model.default_state()
}

fn flight_state(model: &Model) -> State {
    let mut state = model.default_state();
    state.q[model.state_index("pelvis_ty").unwrap()] += 0.5;
    state
}

fn benches(c: &mut Criterion) {
    let base = Model::load_default().unwrap();
    let variants = [
        ("passive", base.with_actuation(Actuation::Passive).unwrap()),
        ("torque", base.with_actuation(Actuation::Torque).unwrap()),
        ("muscles", base.clone()),
    ];
    let mut group = c.benchmark_group("control_step_10ms");
    group.throughput(Throughput::Elements(1));
    for (name, model) in &variants {
        let model = Arc::new(model.clone());
        let controls = model.default_controls();
        for (regime, start) in [
            ("flight", flight_state(&model)),
            ("stance", stance_state(&model)),
        ] {
            let mut sim = sim_core::Simulator::new(model.clone());
            group.bench_with_input(BenchmarkId::new(*name, regime), &start, |b, start| {
                b.iter_batched_ref(
                    || start.clone(),
                    |state| sim.step(state, &controls, 0.01).unwrap(),
                    criterion::BatchSize::SmallInput,
                )
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("equations_of_motion");
    for (name, model) in &variants[1..] {
        let controls = model.default_controls();
        let mut dynamics = Dynamics::new(model);
        let state = stance_state(model);
        group.bench_function(format!("{name}_stance"), |b| {
            b.iter(|| {
                dynamics
                    .accelerations(model, &state.view(), &controls, ForceSelection::default())
                    .unwrap()[0]
            })
        });
    }
    group.finish();
}

criterion_group!(step, benches);
criterion_main!(step);
