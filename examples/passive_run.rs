//! A passive 10 s run of the paper plant at 1 ms: `cargo run --release --example passive_run`.
//! Prints the energy drift and the grasp error, and serves as a profiling target.

use coopctl::closed_chain::{DualArmModel, PAPER_INITIAL_POSE};
use coopctl::plant::Plant;

fn main() -> Result<(), coopctl::Error> {
    let model = DualArmModel::paper()?.with_gravity(0.0)?;
    let mut plant = Plant::new(model, &PAPER_INITIAL_POSE, &[0.05, 0.0, -0.04, 0.3, -0.2, 0.0], None)?;
    let tau = [0.0; 10];
    let (k0, _) = plant.energy();
    let start = std::time::Instant::now();
    let steps = 10_000;
    for _ in 0..steps {
        plant.step(&tau, 1e-3)?;
    }
    let wall = start.elapsed().as_secs_f64();
    let (k1, _) = plant.energy();
    let (pos, vel) = plant.constraint_violation();
    println!(
        "{steps} RK4 steps in {wall:.3} s ({:.0} steps/s); kinetic energy drift {:.3e} (relative); grasp error {pos:.2e} m|rad, {vel:.2e} m/s|rad/s",
        steps as f64 / wall,
        (k1 - k0).abs() / k0
    );
    Ok(())
}
