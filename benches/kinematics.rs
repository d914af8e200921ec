//! Kinematics kernels of the paper arm: `cargo bench --bench kinematics`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use coopctl::kinematics::{self, ArmData};
use coopctl::model::ArmModel;

fn bench_kinematics(c: &mut Criterion) {
    let model = ArmModel::paper();
    let mut data = ArmData::new(&model);
    let q = [0.1, -0.7, 1.2, -0.4, 0.3];
    let qd = [0.5, -0.2, 0.3, 0.1, -0.6];
    c.bench_function("fk (paper arm)", |b| {
        b.iter(|| {
            kinematics::forward_kinematics(&model, &mut data, black_box(&q));
            black_box(data.tool().pos)
        })
    });
    c.bench_function("fk + jacobian (paper arm)", |b| {
        b.iter(|| {
            kinematics::forward_kinematics(&model, &mut data, black_box(&q));
            kinematics::jacobian(&model, &mut data);
            black_box(data.jacobian[(0, 0)])
        })
    });
    c.bench_function("fk + jacobian + jacobian_dot (paper arm)", |b| {
        b.iter(|| {
            kinematics::forward_kinematics(&model, &mut data, black_box(&q));
            kinematics::jacobian(&model, &mut data);
            kinematics::jacobian_dot(&model, &mut data, black_box(&qd));
            black_box(data.jacobian_dot[(0, 0)])
        })
    });
}

criterion_group!(benches, bench_kinematics);
criterion_main!(benches);
