//! Criterion benches of the simulator step, grouped by regime: flight (no contact) vs stance
//! (feet loaded); passive, PD torque-driven and muscle-driven (14 Millard muscles); one 10 ms
//! control step (ten 1 ms steps of the default linearly implicit Euler) and one evaluation of
//! the equations of motion; and the muscle parts: the 14 muscles' paths, contraction and forces
//! alone, one Millard contraction and one curve evaluation.

use std::sync::Arc;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sim_core::dynamics::{Dynamics, ForceSelection};
use sim_core::{Actuation, Model, State};

fn stance_state(model: &Model) -> State {
    // The default pose stands on both feet.
    model.default_state()
}

fn flight_state(model: &Model) -> State {
    let mut state = model.default_state();
    state.q[model.state_index("pelvis_ty").unwrap()] += 0.5;
    state
}

/// Every bench, on the passive, torque-driven and muscle-driven default model.
fn benches(c: &mut Criterion) {
    let base = Model::load_default().unwrap();
    let variants = [
        ("passive", base.with_actuation(Actuation::Passive).unwrap()),
        ("torque", base.with_actuation(Actuation::Torque).unwrap()),
        ("muscles", base.clone()),
    ];
    control_step(c, &variants);
    equations_of_motion(c, &variants[1..]);
    muscles(c, &variants[2].1);
}

/// One 10 ms control step of each variant, in flight and in stance.
fn control_step(c: &mut Criterion, variants: &[(&str, Model)]) {
    let mut group = c.benchmark_group("control_step_10ms");
    group.throughput(Throughput::Elements(1));
    for (name, model) in variants {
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
}

/// One evaluation of the equations of motion of each variant, in stance.
fn equations_of_motion(c: &mut Criterion, variants: &[(&str, Model)]) {
    let mut group = c.benchmark_group("equations_of_motion");
    for (name, model) in variants {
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

/// The muscle-driven model's muscle parts: paths, contraction and forces of all 14 muscles, one
/// Millard contraction (soleus) and one curve evaluation.
fn muscles(c: &mut Criterion, model: &Model) {
    let mut group = c.benchmark_group("muscles");
    let controls = model.default_controls();
    let mut dynamics = Dynamics::new(model);
    let state = stance_state(model);
    let only_muscles = ForceSelection {
        contact: false,
        passive: false,
        actuators: false,
        muscles: true,
    };
    group.bench_function("kinematics_and_14_muscles", |b| {
        b.iter(|| {
            dynamics.assemble(model, &state.view(), &controls, only_muscles);
            dynamics.generalized_forces()[0]
        })
    });
    dynamics.assemble(model, &state.view(), &controls, only_muscles);
    let m = model.muscle_index("soleus_r").unwrap();
    let (sample, muscle) = (dynamics.muscles[m], &model.muscles()[m]);
    group.bench_function("millard_contraction_soleus", |b| {
        b.iter(|| {
            muscle
                .contraction
                .contraction_from_guess(
                    sample.activation,
                    state.fiber_length[m],
                    sample.path,
                    sample.contraction.normalized_fiber_velocity,
                )
                .0
                .tendon_force_n
        })
    });
    let curves = sim_core::muscle::curves::MillardCurves::new(
        &sim_core::muscle::curves::MillardCurveParameters::default(),
    )
    .unwrap();
    group.bench_function("tendon_force_length_curve", |b| {
        let mut x = 1.0;
        b.iter(|| {
            x = if x > 1.04 { 1.0 } else { x + 1e-4 };
            curves.tendon_force_length.value_and_slope(x).0
        })
    });
    group.finish();
}

criterion_group!(step, benches);
criterion_main!(step);
