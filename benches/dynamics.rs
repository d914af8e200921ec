//! Dynamics kernels of the paper arm: `cargo bench --bench dynamics`.
//! Each timed call includes its own forward kinematics, as the per-step callers do.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use coopctl::dynamics::{self, Gravity, PairData};
use coopctl::kinematics::{self, ArmData};
use coopctl::model::ArmModel;
use coopctl::spatial::{Mat3, Pose, Vec3};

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
    // The plant's mass-and-bias pass of both arms of the paper pair (on the DH factors of
    // a forward-kinematics pass done once, outside the timed loop): one arm at a time
    // against both at once on pairs (the same numbers to the bit).
    let robot2 = model
        .with_base(Pose::new(Mat3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0), Vec3::new(0.5, 0.0, 0.0)))
        .expect("robot 2");
    let models = [&model, &robot2];
    let mut arms = [ArmData::new(&model), ArmData::new(&robot2)];
    let q2 = [-0.2, 0.6, -1.0, 0.5, 0.1];
    let qd2 = [-0.4, 0.3, 0.2, -0.1, 0.5];
    for (i, qi) in [&q, &q2].into_iter().enumerate() {
        kinematics::forward_kinematics_from(models[i], &mut arms[i], qi, &models[i].base);
    }
    let inertias = [model.inertia.clone(), robot2.inertia.clone()];
    let paired = dynamics::pair_inertias([&inertias[0], &inertias[1]]).expect("a pair");
    let mut pair = PairData::new(models).expect("a pair");
    c.bench_function("mass and bias in link frames, both arms one at a time (paper pair)", |b| {
        b.iter(|| {
            for (i, qdi) in [&qd, &qd2].into_iter().enumerate() {
                dynamics::mass_and_bias_in_link_frames(models[i], &mut arms[i], black_box(qdi), &inertias[i]);
            }
            black_box(arms[1].tau[0])
        })
    });
    c.bench_function("mass and bias in link frames, both arms on pairs (paper pair)", |b| {
        b.iter(|| {
            let [a1, a2] = &mut arms;
            dynamics::mass_and_bias_in_link_frames_pair(models, [a1, a2], [black_box(&qd), black_box(&qd2)], &paired, &mut pair);
            black_box(arms[1].tau[0])
        })
    });
    // The adaptive law's pass of both arms (Slotine-Li force of an estimate's inertias
    // and the regressor's transpose against weights u), the same way.
    let (qd_r, qdd_r, u) = ([0.2, -0.1, 0.4, 0.3, -0.2], [1.0, -0.5, 0.3, 0.8, -0.6], [0.3, 0.1, -0.2, 0.5, 0.4]);
    let rates = [[&qd[..], &qd_r[..], &qdd_r[..]], [&qd2[..], &qd_r[..], &qdd_r[..]]];
    let mut yt = [vec![0.0; 50], vec![0.0; 50]];
    c.bench_function("Slotine-Li and Y^T u, both arms one at a time (paper pair)", |b| {
        b.iter(|| {
            for i in 0..2 {
                let [qdi, qd_ri, qdd_ri] = rates[i];
                dynamics::slotine_li_and_regressor_transpose_after_kinematics(
                    models[i],
                    &mut arms[i],
                    &inertias[i],
                    black_box(qdi),
                    qd_ri,
                    qdd_ri,
                    &u,
                    &mut yt[i],
                );
            }
            black_box(yt[1][0])
        })
    });
    c.bench_function("Slotine-Li and Y^T u, both arms on pairs (paper pair)", |b| {
        b.iter(|| {
            let [a1, a2] = &mut arms;
            let [y1, y2] = &mut yt;
            let gravity = [&model.gravity_base, &robot2.gravity_base];
            dynamics::slotine_li_and_regressor_transpose_pair([a1, a2], black_box(rates), [&u, &u], gravity, &paired, &mut pair, [y1, y2]);
            black_box(yt[1][0])
        })
    });
}

criterion_group!(benches, bench_dynamics);
criterion_main!(benches);
