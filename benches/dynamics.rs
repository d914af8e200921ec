//! Dynamics kernels of the paper arm: `cargo bench --bench dynamics`.
//! Each timed call includes its own forward kinematics, as the per-step callers do.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use coopctl::dynamics::{self, Gravity};
use coopctl::kinematics::ArmData;
use coopctl::model::ArmModel;

fn bench_dynamics(c: &mut Criterion) {
    let model = ArmModel::paper();
    let mut data = ArmData::new(&model);
    let q = [0.1, -0.7, 1.2, -0.4, 0.3];
    let qd = [0.5, -0.2, 0.3, 0.1, -0.6];
    let qdd = [-0.3, 0.8, 0.2, -1.1, 0.4];
    let qd_r = [0.4, -0.1, 0.25, 0.2, -0.5];
    let tau = [0.2, -9.0, -3.0, 0.1, 0.0];
    c.bench_function("rnea (paper arm)", |b| {
        b.iter(|| {
            dynamics::rnea(&model, &mut data, black_box(&q), black_box(&qd), black_box(&qdd));
            black_box(data.tau[0])
        })
    });
    c.bench_function("slotine_li (paper arm)", |b| {
        b.iter(|| {
            dynamics::slotine_li(
                &model,
                &mut data,
                black_box(&q),
                black_box(&qd),
                black_box(&qd_r),
                black_box(&qdd),
                Gravity::Included,
            );
            black_box(data.tau[0])
        })
    });
    c.bench_function("crba (paper arm)", |b| {
        b.iter(|| {
            dynamics::crba(&model, &mut data, black_box(&q));
            black_box(data.mass_matrix[(0, 0)])
        })
    });
    c.bench_function("coriolis_matrix (paper arm)", |b| {
        b.iter(|| {
            dynamics::coriolis_matrix(&model, &mut data, black_box(&q), black_box(&qd));
            black_box(data.coriolis[(0, 0)])
        })
    });
    c.bench_function("forward_dynamics (paper arm)", |b| {
        b.iter(|| {
            let r = dynamics::forward_dynamics(&model, &mut data, black_box(&q), black_box(&qd), black_box(&tau));
            black_box((r.is_ok(), data.qdd[0]))
        })
    });
    c.bench_function("regressor (paper arm)", |b| {
        b.iter(|| {
            dynamics::regressor(
                &model,
                &mut data,
                black_box(&q),
                black_box(&qd),
                black_box(&qd_r),
                black_box(&qdd),
            );
            black_box(data.regressor[(0, 0)])
        })
    });
}

criterion_group!(benches, bench_dynamics);
criterion_main!(benches);
