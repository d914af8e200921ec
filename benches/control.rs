//! One sample of each control law (`Controller::compute`: the controller model at the
//! measured state, the law, the torque distribution) at the paper's initial pose.

use std::hint::black_box;

use coopctl::closed_chain::DualArmModel;
use coopctl::control::{AdaptiveRobust, AdaptiveRobustGains, Controller, ControllerKind, DiscreteAdaptiveRobust, DiscreteAdaptiveRobustGains, Measurement, Reference};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector6;

fn bench_laws(c: &mut Criterion) {
    let model = DualArmModel::paper().expect("paper model");
    let mut q = model.reference_joints[0].clone();
    q.extend_from_slice(&model.reference_joints[1]);
    let qd = [0.0; 10];
    let x0 = model.reference_pose;
    let xd = Vector6::new(0.01, 0.0, -0.02, 0.05, 0.01, 0.0);
    let xi = [0.121, 0.199, 0.16, 0.01];
    let xi_dot = [0.01, -0.02, 0.03, 0.0];
    let xi_ddot = [0.1, 0.0, -0.1, 0.2];
    let mut tau = vec![0.0; 10];
    let mut laws: Vec<(String, Box<dyn Controller>)> =
        ControllerKind::ALL.iter().map(|k| (k.name().to_string(), k.build(model.clone()).expect("law"))).collect();
    // The adaptive-robust law's preset "discrete" (promise 1: less computation than adaptive).
    let discrete = DiscreteAdaptiveRobust::new(model.clone(), DiscreteAdaptiveRobustGains::default_for(&model)).expect("law");
    laws.push(("adaptive_robust_discrete".into(), Box::new(discrete)));
    // The preset "sampled" (eps floor, inertia weighting, projection of the bounds).
    let sampled = AdaptiveRobust::new(model.clone(), AdaptiveRobustGains::sampled(&model).expect("gains")).expect("law");
    laws.push(("adaptive_robust_sampled".into(), Box::new(sampled)));
    for (name, mut law) in laws {
        c.bench_function(&format!("compute/{name}"), |b| {
            b.iter(|| {
                let meas = Measurement { t: 0.0, x0: &x0, x0_dot: &xd, q: [&q[..5], &q[5..]], qd: [&qd[..5], &qd[5..]] };
                let r = Reference { xi: &xi, xi_dot: &xi_dot, xi_ddot: &xi_ddot };
                law.compute(black_box(&meas), black_box(&r), 1e-3, &mut tau).expect("compute");
                black_box(&tau);
            })
        });
    }
}

criterion_group!(benches, bench_laws);
criterion_main!(benches);
