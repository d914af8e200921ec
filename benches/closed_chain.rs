//! The closed chain of the paper set-up: `cargo bench --bench closed_chain`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;

use coopctl::closed_chain::{DualArmModel, PAPER_INITIAL_POSE};
use coopctl::object_model::{self, ObjectModelData};
use coopctl::plant::{self, Plant};

fn bench_closed_chain(c: &mut Criterion) {
    let model = DualArmModel::paper().expect("paper model");
    let v0 = [0.05, 0.0, -0.04, 0.3, -0.2, 0.0];
    let mut p = Plant::new(model.clone(), &PAPER_INITIAL_POSE, &v0, None).expect("plant");
    let tau = [0.1, -0.3, 0.2, 0.05, 0.01, -0.2, 0.4, -0.1, 0.02, -0.03];
    let q = p.state.q.clone();
    let qd = p.state.qd.clone();
    c.bench_function("closed-chain dynamics evaluation (paper pair)", |b| {
        b.iter(|| {
            plant::evaluate(&p.model, &mut p.data, black_box(q.as_slice()), black_box(qd.as_slice()), black_box(&tau)).expect("evaluate");
            black_box(p.data.qdd[0])
        })
    });
    // Each batch restarts from the initial state: unactuated, the chain falls under
    // gravity and would reach a singular configuration in a long measurement.
    let start = Plant::new(model.clone(), &PAPER_INITIAL_POSE, &v0, None).expect("plant");
    let zero = [0.0; 10];
    c.bench_function("100 plant RK4 steps with projection (paper pair, 1 ms)", |b| {
        b.iter_batched_ref(
            || start.clone(),
            |stepper| {
                for _ in 0..100 {
                    stepper.step(black_box(&zero), 1e-3).expect("step");
                }
            },
            BatchSize::SmallInput,
        )
    });
    let mut od = ObjectModelData::new(&model);
    let xi = [0.13, 0.16, 0.22, 0.05];
    let xid = [0.04, -0.07, 0.25, -0.15];
    c.bench_function("object-space model M_bar, C_bar, G_bar, B (paper pair)", |b| {
        b.iter(|| {
            object_model::object_model(&model, &mut od, black_box(&xi), black_box(&xid)).expect("object model");
            black_box(od.m_bar[(0, 0)])
        })
    });
}

criterion_group!(benches, bench_closed_chain);
criterion_main!(benches);
