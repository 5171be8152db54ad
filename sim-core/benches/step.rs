//! Criterion benches of the simulator step, grouped by regime: flight (no contact) vs stance
//! (feet loaded), passive vs PD torque-driven; one 10 ms control step (ten 1 ms RK4 steps) and
//! one evaluation of the equations of motion.

use std::sync::Arc;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sim_core::dynamics::{Dynamics, ForceSelection};
use sim_core::{Actuation, Model, Simulator, State};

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
            let mut sim = Simulator::new(model.clone());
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
    let model = Arc::new(variants[1].1.clone());
    let controls = model.default_controls();
    let mut dynamics = Dynamics::new(&model);
    let state = stance_state(&model);
    group.bench_function("torque_stance", |b| {
        b.iter(|| {
            dynamics
                .accelerations(
                    &model,
                    &state.q,
                    &state.qd,
                    &controls,
                    ForceSelection::default(),
                )
                .unwrap()[0]
        })
    });
    group.finish();
}

criterion_group!(step, benches);
criterion_main!(step);
