//! Payload dynamics kernels (paper plate): `cargo bench --bench payload`.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector6;
use std::hint::black_box;

use coopctl::payload::{self, Payload};

fn bench_payload(c: &mut Criterion) {
    let p = Payload::paper();
    let x0 = Vector6::new(0.25, 0.0, 0.2, 0.1, -0.2, 0.0);
    let xd = Vector6::new(0.1, 0.0, -0.05, 0.3, 0.2, 0.0);
    let xdd = Vector6::new(0.5, 0.0, 0.2, -1.0, 0.4, 0.0);
    let xd_r = Vector6::new(0.12, 0.0, -0.04, 0.25, 0.22, 0.0);
    c.bench_function("payload mass_matrix", |b| {
        b.iter(|| payload::mass_matrix(black_box(&p), black_box(&x0)))
    });
    c.bench_function("payload coriolis_matrix", |b| {
        b.iter(|| payload::coriolis_matrix(black_box(&p), black_box(&x0), black_box(&xd)))
    });
    c.bench_function("payload inverse_dynamics", |b| {
        b.iter(|| payload::inverse_dynamics(black_box(&p), black_box(&x0), black_box(&xd), black_box(&xdd)))
    });
    c.bench_function("payload regressor", |b| {
        b.iter(|| payload::regressor(black_box(&x0), black_box(&xd), black_box(&xd_r), black_box(&xdd)))
    });
}

criterion_group!(benches, bench_payload);
criterion_main!(benches);
