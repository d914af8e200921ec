//! Kinematics kernels of the paper arm: `cargo bench --bench kinematics`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use coopctl::ik::{self, IkOptions, NumericIkOptions};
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

/// Inverse kinematics: the closed form of the paper arm (all four solutions) and the
/// numeric solver of the PUMA-like arm from a seed 0.05 rad off in every joint.
fn bench_ik(c: &mut Criterion) {
    let paper = ArmModel::paper();
    let mut data = ArmData::new(&paper);
    kinematics::forward_kinematics(&paper, &mut data, &[0.1, -0.7, 1.2, -0.4, 0.3]);
    let target = *data.tool();
    let opts = IkOptions::default();
    c.bench_function("ik closed_form (paper arm, 4 solutions)", |b| {
        b.iter(|| black_box(ik::closed_form(&paper, black_box(&target), &opts)))
    });

    let puma = ArmModel::puma560();
    let mut pdata = ArmData::new(&puma);
    let q = [0.3, -0.8, 0.4, 0.7, -0.9, 0.2];
    kinematics::forward_kinematics(&puma, &mut pdata, &q);
    let ptarget = *pdata.tool();
    let seed: Vec<f64> = q.iter().map(|v| v + 0.05).collect();
    let nopts = NumericIkOptions::default();
    c.bench_function("ik numeric (puma560, seed 0.05 rad off)", |b| {
        b.iter(|| black_box(ik::numeric(&puma, &mut pdata, black_box(&ptarget), black_box(&seed), &nopts)))
    });
}

criterion_group!(benches, bench_kinematics, bench_ik);
criterion_main!(benches);
