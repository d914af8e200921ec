//! The work whose instruction counts the README quotes (callgrind counts instructions,
//! not seconds, so the figures repeat on a busy machine): `bash benches/instructions.sh`
//! builds this example and runs every case under callgrind, counting only inside
//! `measured`, and prints instructions per unit. By hand:
//! `cargo run --release --example instructions -- <case> [n]`.
//!
//! Cases: `evaluation` (one closed-chain evaluation at a moving state), `step` (one RK4
//! plant step with projection, in runs of 100 as `benches/closed_chain.rs`), `loop-pd`, `loop-adaptive-robust`,
//! `loop-adaptive` (the paper scenario's closed loop, 1 kHz control, 1 ms plant step,
//! paper disturbance, logs at 100 Hz: per plant step, its path check and logs included;
//! `loop-<law>-logs-1khz` logs every step),
//! and `sample-<law>` for one control sample of each law of `ControllerKind::ALL` and
//! the presets `adaptive_robust_discrete` and `adaptive_robust_sampled` at the paper's
//! reference pose (the state `benches/control.rs` measures).

use std::hint::black_box;

use coopctl::closed_chain::{DualArmModel, PAPER_FINAL_POSE, PAPER_INITIAL_POSE};
use coopctl::control::{
    AdaptiveRobust, AdaptiveRobustGains, Controller, ControllerKind, DiscreteAdaptiveRobust, DiscreteAdaptiveRobustGains, Measurement,
    Reference,
};
use coopctl::plant::{self, Plant};
use coopctl::sim::{simulate, Disturbance, SimConfig};
use coopctl::trajectory::Trajectory;
use nalgebra::Vector6;

/// The counted work: `n` repetitions of `f` (callgrind collects only in here).
#[inline(never)]
fn measured(n: usize, f: &mut dyn FnMut()) {
    for _ in 0..n {
        f();
    }
}

fn law(name: &str, model: &DualArmModel) -> Box<dyn Controller> {
    match name {
        "adaptive_robust_discrete" => {
            Box::new(DiscreteAdaptiveRobust::new(model.clone(), DiscreteAdaptiveRobustGains::default_for(model)).expect("law"))
        }
        "adaptive_robust_sampled" => {
            Box::new(AdaptiveRobust::new(model.clone(), AdaptiveRobustGains::sampled(model).expect("gains")).expect("law"))
        }
        _ => ControllerKind::ALL
            .iter()
            .find(|k| k.name() == name)
            .unwrap_or_else(|| panic!("no law {name}"))
            .build(model.clone())
            .expect("law"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let case = args.get(1).map(String::as_str).unwrap_or("evaluation");
    let n: usize = args.get(2).map(|s| s.parse().expect("n: a count")).unwrap_or(2000);
    let model = DualArmModel::paper().expect("paper model");
    let v0 = [0.05, 0.0, -0.04, 0.3, -0.2, 0.0];
    match case {
        "evaluation" => {
            let mut p = Plant::new(model.clone(), &PAPER_INITIAL_POSE, &v0, None).expect("plant");
            let tau = [0.1, -0.3, 0.2, 0.05, 0.01, -0.2, 0.4, -0.1, 0.02, -0.03];
            let (q, qd) = (p.state.q.clone(), p.state.qd.clone());
            measured(n, &mut || {
                plant::evaluate(&p.model, &mut p.data, black_box(q.as_slice()), black_box(qd.as_slice()), black_box(&tau))
                    .expect("evaluate");
                black_box(p.data.qdd[0]);
            });
        }
        "step" => {
            // As benches/closed_chain.rs: runs of 100 steps from the moving start under
            // zero torques (the chain falls under gravity; a long run would reach a
            // singular configuration), each from its own copy made beforehand.
            let start = Plant::new(model.clone(), &PAPER_INITIAL_POSE, &v0, None).expect("plant");
            let runs = n.div_ceil(100).max(1);
            let mut plants: Vec<Plant> = (0..runs).map(|_| start.clone()).collect();
            let zero = [0.0; 10];
            let mut k = 0;
            measured(runs, &mut || {
                for _ in 0..100 {
                    plants[k].step(black_box(&zero), 1e-3).expect("step");
                }
                k += 1;
            });
            eprintln!("units: {} plant steps", runs * 100);
        }
        loop_case if loop_case.starts_with("loop-") => {
            // `loop-<law>-logs-1khz`: the same with a log row every plant step.
            let (law_name, log_every_step) = match loop_case[5..].strip_suffix("-logs-1khz") {
                Some(l) => (l, true),
                None => (&loop_case[5..], false),
            };
            let name = match law_name {
                "adaptive-robust" => "adaptive_robust",
                other => other,
            };
            let start = Plant::new(model.clone(), &PAPER_INITIAL_POSE, &[0.0; 6], None).expect("plant");
            let path =
                Trajectory::quintic_between_poses(&model.free, &PAPER_INITIAL_POSE, &PAPER_FINAL_POSE, 1.0).expect("path");
            let mut config = SimConfig { duration: 1.0, disturbance: Disturbance::PAPER, ..SimConfig::default() };
            if log_every_step {
                config.log_period = config.plant_step;
            }
            let steps = (config.duration / config.plant_step).round() as usize;
            let runs = n.div_ceil(steps).max(1);
            let mut laws: Vec<Box<dyn Controller>> = (0..runs).map(|_| law(name, &model)).collect();
            let mut plants: Vec<Plant> = (0..runs).map(|_| start.clone()).collect();
            let mut k = 0;
            measured(runs, &mut || {
                let r = simulate(&mut plants[k], laws[k].as_mut(), &path, &config).expect("simulate");
                black_box(r.metrics.rms_error[0]);
                k += 1;
            });
            eprintln!("units: {} plant steps", runs * steps);
        }
        sample if sample.starts_with("sample-") => {
            let mut law = law(&sample[7..], &model);
            let mut q = model.reference_joints[0].clone();
            q.extend_from_slice(&model.reference_joints[1]);
            let qd = vec![0.0; q.len()];
            let n1 = model.reference_joints[0].len();
            let x0 = model.reference_pose;
            let xd = Vector6::new(0.01, 0.0, -0.02, 0.05, 0.01, 0.0);
            let (xi, xi_dot, xi_ddot) = ([0.121, 0.199, 0.16, 0.01], [0.01, -0.02, 0.03, 0.0], [0.1, 0.0, -0.1, 0.2]);
            let mut tau = vec![0.0; q.len()];
            let meas = Measurement { t: 0.0, x0: &x0, x0_dot: &xd, q: [&q[..n1], &q[n1..]], qd: [&qd[..n1], &qd[n1..]] };
            let r = Reference { xi: &xi, xi_dot: &xi_dot, xi_ddot: &xi_ddot };
            measured(n, &mut || {
                law.compute(black_box(&meas), black_box(&r), 1e-3, &mut tau).expect("compute");
                black_box(&tau);
            });
        }
        other => panic!("unknown case {other}: evaluation, step, loop-<law>, sample-<law>"),
    }
}
