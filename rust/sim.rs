//! The closed-loop simulation: the exact plant, a controller at its own rate with
//! zero-order hold, the paper's input disturbance, logs and metrics (DESIGN.md §3.6,
//! §3.7, §4; paper section 5).
//!
//! Time line of one plant step `i` at `t = i h` (h = `plant_step`): when `i` is a
//! control sample the controller measures the plant and computes `tau`, which is then
//! held until the next sample; the plant receives `(1 + a sin(pi t / T)) tau` (the
//! disturbance is a physical input, so it is evaluated at every plant step); when `i`
//! is a log sample the state at `t` and the torques applied over `[t, t + h)` are
//! recorded. A last row is logged at `t = T`.
//!
//! A run that fails (the controller errs or returns a non-finite torque, the plant
//! diverges, a joint exceeds `max_joint_speed`) stops and keeps everything logged
//! before the failure; [`Outcome::Failed`] says when and why. The loop does not
//! allocate: every log is reserved once from the duration.

use std::time::Instant;

use nalgebra::Vector6;

use crate::closed_chain::DualArmModel;
use crate::control::{Controller, Measurement, Reference};
use crate::error::{Error, Result};
use crate::model::Link;
use crate::payload::Payload;
use crate::plant::{self, Plant};
use crate::trajectory::Trajectory;

/// An input disturbance on the joint torques.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Disturbance {
    #[default]
    None,
    /// The paper's "0.1 sin(pi t / T) tau added to the elements of tau" (section 5): the
    /// plant receives `(1 + amplitude sin(pi t / T)) tau`, `T` the run's duration
    /// (DESIGN.md §3.7). The paper's amplitude is 0.1.
    PaperSinusoid { amplitude: f64 },
}

impl Disturbance {
    /// The paper's disturbance, amplitude 0.1.
    pub const PAPER: Disturbance = Disturbance::PaperSinusoid { amplitude: 0.1 };

    /// Factor on the commanded torque at time `t` of a run of `duration` s.
    pub fn factor(&self, t: f64, duration: f64) -> f64 {
        match *self {
            Disturbance::None => 1.0,
            Disturbance::PaperSinusoid { amplitude } => 1.0 + amplitude * (std::f64::consts::PI * t / duration).sin(),
        }
    }
}

/// How a closed-loop run is timed and what it applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Total time `T` of the run, s (also the `T` of the paper's disturbance). The paper
    /// does not state it; 5 s covers a 4 s path and 1 s of settling.
    pub duration: f64,
    /// RK4 step of the plant, s. 1 ms keeps the plant's energy drift near 1e-13 over
    /// 10 s (plant.rs tests); smaller steps resolve the zero-order hold finer.
    pub plant_step: f64,
    /// Controller period, s; an integer multiple of `plant_step`. 1 ms: the 1 kHz rate of
    /// DESIGN.md §4.
    pub control_period: f64,
    pub disturbance: Disturbance,
    /// Period of the logs, s; an integer multiple of `plant_step`. 10 ms (100 Hz) draws a
    /// few-second path smoothly at a few hundred rows.
    pub log_period: f64,
    /// A joint faster than this (rad/s) ends the run as diverged. 50 rad/s is ten times
    /// what the paper path needs and well below where RK4 at 1 ms loses accuracy, so a
    /// diverging controller is stopped while the numbers still mean something.
    pub max_joint_speed: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            duration: 5.0,
            plant_step: 1e-3,
            control_period: 1e-3,
            disturbance: Disturbance::None,
            log_period: 1e-2,
            max_joint_speed: 50.0,
        }
    }
}

/// The run's step counts, from a validated [`SimConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// Plant steps in the run.
    pub steps: usize,
    /// Plant steps per control period.
    pub control_every: usize,
    /// Plant steps per log row.
    pub log_every: usize,
}

fn positive(what: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            what,
            reason: format!("must be positive and finite, got {v}"),
        })
    }
}

/// `a / b` as a positive integer, or an error naming `what`.
fn multiple(what: &'static str, a: f64, b: f64) -> Result<usize> {
    let r = a / b;
    let n = r.round();
    if n < 1.0 || (r - n).abs() > 1e-6 * n {
        return Err(Error::InvalidArgument {
            what,
            reason: format!("{a} s must be an integer multiple of the plant step {b} s (ratio {r})"),
        });
    }
    Ok(n as usize)
}

impl SimConfig {
    /// Checks every field and returns the step counts.
    pub fn schedule(&self) -> Result<Schedule> {
        positive("duration", self.duration)?;
        positive("plant_step", self.plant_step)?;
        positive("control_period", self.control_period)?;
        positive("log_period", self.log_period)?;
        positive("max_joint_speed", self.max_joint_speed)?;
        if let Disturbance::PaperSinusoid { amplitude } = self.disturbance {
            if !amplitude.is_finite() {
                return Err(Error::InvalidArgument {
                    what: "disturbance amplitude",
                    reason: format!("must be finite, got {amplitude}"),
                });
            }
        }
        Ok(Schedule {
            steps: multiple("duration", self.duration, self.plant_step)?,
            control_every: multiple("control_period", self.control_period, self.plant_step)?,
            log_every: multiple("log_period", self.log_period, self.plant_step)?,
        })
    }
}

/// Rows of fixed width, stored flat (row-major) in a buffer reserved up front.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    width: usize,
    data: Vec<f64>,
}

impl Series {
    fn with_rows(width: usize, rows: usize) -> Series {
        Series {
            width,
            data: Vec::with_capacity(width * rows),
        }
    }

    /// Appends one row: `row`'s first `width` entries, padded with NaN if it is shorter.
    fn push(&mut self, row: &[f64]) {
        let n = row.len().min(self.width);
        self.data.extend_from_slice(&row[..n]);
        for _ in n..self.width {
            self.data.push(f64::NAN);
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn rows(&self) -> usize {
        if self.width == 0 {
            0
        } else {
            self.data.len() / self.width
        }
    }

    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.width..(i + 1) * self.width]
    }

    /// All rows, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }
}

/// What the run recorded, one row per log sample (all of equal length).
#[derive(Debug, Clone, PartialEq)]
pub struct SimLog {
    /// s, from 0 at the start of the run.
    pub t: Vec<f64>,
    /// Measured object pose `[x y z roll pitch yaw]` and its rate.
    pub x0: Series,
    pub x0_dot: Series,
    /// (k) desired free coordinates.
    pub xi_d: Series,
    /// (N) commanded joint torques (the controller's output, held).
    pub tau: Series,
    /// (N) torques the plant received (with the disturbance).
    pub tau_applied: Series,
    /// (k) the controller's generalised object force.
    pub tau_bar: Series,
    /// The controller's adaptive estimates (width 0 for static laws).
    pub estimates: Series,
    /// Squeeze force along the grasp line under the applied torques, N (positive: the
    /// arms press the plate together).
    pub squeeze: Vec<f64>,
    /// Grasp pose error of the plant (max of m and rad).
    pub violation: Vec<f64>,
    /// Kinetic and potential energy of the whole system, J.
    pub kinetic: Vec<f64>,
    pub potential: Vec<f64>,
}

impl SimLog {
    fn new(k: usize, n: usize, estimates: usize, rows: usize) -> SimLog {
        let v = || Vec::with_capacity(rows);
        SimLog {
            t: v(),
            x0: Series::with_rows(6, rows),
            x0_dot: Series::with_rows(6, rows),
            xi_d: Series::with_rows(k, rows),
            tau: Series::with_rows(n, rows),
            tau_applied: Series::with_rows(n, rows),
            tau_bar: Series::with_rows(k, rows),
            estimates: Series::with_rows(estimates, rows),
            squeeze: v(),
            violation: v(),
            kinetic: v(),
            potential: v(),
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// Summary of a run. Errors are measured at every control sample (and at the end).
#[derive(Debug, Clone, PartialEq)]
pub struct SimMetrics {
    /// (k) RMS of `xi - xi_d` per free coordinate (m or rad).
    pub rms_error: Vec<f64>,
    /// (k) largest `|xi - xi_d|`.
    pub max_error: Vec<f64>,
    /// (k) `xi - xi_d` at the last measured sample (`t = T` for a completed run).
    pub final_error: Vec<f64>,
    /// (N) largest applied `|tau_j|`, N m.
    pub peak_tau: Vec<f64>,
    /// Largest `|squeeze|` over the logged rows, N.
    pub peak_squeeze: f64,
    /// Largest grasp pose error over the logged rows.
    pub max_violation: f64,
    /// Error samples the RMS is over.
    pub samples: usize,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Completed,
    /// Stopped at plant step `step` (time `t`, s) by `error`; the logs hold every row
    /// recorded before.
    Failed { t: f64, step: usize, error: Error },
}

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct SimResult {
    pub controller: &'static str,
    /// Indices into `x0` of the free coordinates the errors are over.
    pub free: Vec<usize>,
    pub config: SimConfig,
    pub log: SimLog,
    pub metrics: SimMetrics,
    pub outcome: Outcome,
    /// Plant steps taken.
    pub steps: usize,
    /// Wall time of the loop, s.
    pub elapsed: f64,
}

/// A run in progress: [`Simulation::advance`] takes it forward in chunks (so a caller
/// can release a lock or check for interrupts between them), [`Simulation::finish`]
/// closes it. [`simulate`] does all three.
#[derive(Debug, Clone)]
pub struct Simulation {
    config: SimConfig,
    schedule: Schedule,
    free: Vec<usize>,
    controller: &'static str,
    log: SimLog,
    step: usize,
    failure: Option<(f64, usize, Error)>,
    elapsed: f64,
    // Measurement and reference of the current sample.
    x0: Vector6<f64>,
    x0_dot: Vector6<f64>,
    xi_d: Vec<f64>,
    xi_d_dot: Vec<f64>,
    xi_d_ddot: Vec<f64>,
    tau: Vec<f64>,
    tau_applied: Vec<f64>,
    // Metric accumulators.
    sum_sq: Vec<f64>,
    max_error: Vec<f64>,
    last_error: Vec<f64>,
    peak_tau: Vec<f64>,
    peak_squeeze: f64,
    max_violation: f64,
    samples: usize,
}

impl Simulation {
    /// Validates the set-up: the config, the trajectory's and the controller's sizes
    /// against the plant's system.
    pub fn new(plant: &Plant, controller: &dyn Controller, trajectory: &Trajectory, config: &SimConfig) -> Result<Simulation> {
        let schedule = config.schedule()?;
        let free = plant.model.free.free.clone();
        let k = free.len();
        let n = plant.joint_count();
        if trajectory.len() != k {
            return Err(Error::Shape {
                what: "trajectory",
                expected: format!("{k} free coordinates {:?}", plant.model.free.names()),
                got: format!("{} coordinates", trajectory.len()),
            });
        }
        let rows = schedule.steps / schedule.log_every + 2;
        let z = |m: usize| vec![0.0; m];
        Ok(Simulation {
            config: *config,
            schedule,
            controller: controller.name(),
            log: SimLog::new(k, n, controller.estimates().len(), rows),
            step: 0,
            failure: None,
            elapsed: 0.0,
            x0: Vector6::zeros(),
            x0_dot: Vector6::zeros(),
            xi_d: z(k),
            xi_d_dot: z(k),
            xi_d_ddot: z(k),
            tau: z(n),
            tau_applied: z(n),
            sum_sq: z(k),
            max_error: z(k),
            last_error: z(k),
            peak_tau: z(n),
            peak_squeeze: 0.0,
            max_violation: 0.0,
            samples: 0,
            free,
        })
    }

    pub fn schedule(&self) -> Schedule {
        self.schedule
    }

    /// Plant steps taken so far.
    pub fn steps_done(&self) -> usize {
        self.step
    }

    /// Whether the run has reached its end or failed.
    pub fn is_finished(&self) -> bool {
        self.failure.is_some() || self.step >= self.schedule.steps
    }

    /// Runs up to `max_steps` plant steps; returns whether the run is finished. The
    /// plant and controller must be the ones given to [`Simulation::new`]. No allocation
    /// (except to describe a failure).
    pub fn advance(&mut self, plant: &mut Plant, controller: &mut dyn Controller, trajectory: &Trajectory, max_steps: usize) -> bool {
        let start = Instant::now();
        let mut done = 0;
        while !self.is_finished() && done < max_steps {
            let i = self.step;
            if let Err(error) = self.one_step(plant, controller, trajectory) {
                self.failure = Some((i as f64 * self.config.plant_step, i, error));
            }
            done += 1;
        }
        self.elapsed += start.elapsed().as_secs_f64();
        self.is_finished()
    }

    fn measure(&mut self, plant: &mut Plant, trajectory: &Trajectory, t: f64) -> Result<()> {
        let (x0, x0_dot) = plant.object_state()?;
        self.x0 = x0;
        self.x0_dot = x0_dot;
        trajectory.sample(t, &mut self.xi_d, &mut self.xi_d_dot, &mut self.xi_d_ddot)
    }

    fn accumulate_error(&mut self) {
        for (j, &i) in self.free.iter().enumerate() {
            let e = self.x0[i] - self.xi_d[j];
            self.sum_sq[j] += e * e;
            self.max_error[j] = self.max_error[j].max(e.abs());
            self.last_error[j] = e;
        }
        self.samples += 1;
    }

    fn one_step(&mut self, plant: &mut Plant, controller: &mut dyn Controller, trajectory: &Trajectory) -> Result<()> {
        let i = self.step;
        let h = self.config.plant_step;
        let t = i as f64 * h;
        let control = i % self.schedule.control_every == 0;
        let log = i % self.schedule.log_every == 0;
        if control || log {
            self.measure(plant, trajectory, t)?;
        }
        if control {
            let n1 = plant.model.arms[0].dof();
            let (q, qd) = (plant.state.q.as_slice(), plant.state.qd.as_slice());
            let meas = Measurement {
                t,
                x0: &self.x0,
                x0_dot: &self.x0_dot,
                q: [&q[..n1], &q[n1..]],
                qd: [&qd[..n1], &qd[n1..]],
            };
            let reference = Reference {
                xi: &self.xi_d,
                xi_dot: &self.xi_d_dot,
                xi_ddot: &self.xi_d_ddot,
            };
            controller.compute(&meas, &reference, self.config.control_period, &mut self.tau)?;
            if let Some(j) = self.tau.iter().position(|v| !v.is_finite()) {
                return Err(Error::Diverged {
                    t,
                    step: i,
                    detail: format!("controller {} returned a non-finite torque tau[{j}] = {}", controller.name(), self.tau[j]),
                });
            }
            self.accumulate_error();
        }
        let f = self.config.disturbance.factor(t, self.config.duration);
        for (a, c) in self.tau_applied.iter_mut().zip(&self.tau) {
            *a = f * c;
        }
        if log {
            self.record(plant, controller, t)?;
        }
        plant.step(&self.tau_applied, h)?;
        for (p, a) in self.peak_tau.iter_mut().zip(&self.tau_applied) {
            *p = p.max(a.abs());
        }
        let (j, speed) = plant
            .state
            .qd
            .iter()
            .enumerate()
            .fold((0, 0.0_f64), |(jm, m), (j, v)| if v.abs() > m { (j, v.abs()) } else { (jm, m) });
        if speed > self.config.max_joint_speed {
            return Err(Error::Diverged {
                t: t + h,
                step: i,
                detail: format!(
                    "joint {} moves at {speed:.3e} rad/s, above max_joint_speed = {} rad/s",
                    j + 1,
                    self.config.max_joint_speed
                ),
            });
        }
        self.step += 1;
        Ok(())
    }

    /// Logs one row at `t` from the current measurement and torques. Everything is
    /// computed before the first push, so a failure leaves the rows complete.
    fn record(&mut self, plant: &mut Plant, controller: &dyn Controller, t: f64) -> Result<()> {
        plant.evaluate(&self.tau_applied)?;
        let f = plant::grasp_wrenches(&plant.model, &plant.data);
        let (squeeze, _) = plant::internal_wrench(&plant.data, &f);
        let (violation, _) = plant.constraint_violation();
        let (kinetic, potential) = plant.energy();
        let log = &mut self.log;
        log.t.push(t);
        log.x0.push(self.x0.as_slice());
        log.x0_dot.push(self.x0_dot.as_slice());
        log.xi_d.push(&self.xi_d);
        log.tau.push(&self.tau);
        log.tau_applied.push(&self.tau_applied);
        log.tau_bar.push(controller.tau_bar());
        log.estimates.push(controller.estimates());
        log.squeeze.push(squeeze);
        log.violation.push(violation);
        log.kinetic.push(kinetic);
        log.potential.push(potential);
        self.peak_squeeze = self.peak_squeeze.max(squeeze.abs());
        self.max_violation = self.max_violation.max(violation);
        Ok(())
    }

    /// Closes the run: a completed one logs its last row at `t = T` (with the torque
    /// held over the last period) and measures the final error.
    pub fn finish(mut self, plant: &mut Plant, controller: &dyn Controller, trajectory: &Trajectory) -> SimResult {
        if self.failure.is_none() && self.step >= self.schedule.steps {
            let t = self.step as f64 * self.config.plant_step;
            let closing = self.measure(plant, trajectory, t).and_then(|_| {
                self.accumulate_error();
                self.record(plant, controller, t)
            });
            if let Err(error) = closing {
                self.failure = Some((t, self.step, error));
            }
        }
        let outcome = match self.failure.take() {
            None => Outcome::Completed,
            Some((t, step, error)) => Outcome::Failed { t, step, error },
        };
        let samples = self.samples.max(1) as f64;
        SimResult {
            controller: self.controller,
            free: self.free,
            config: self.config,
            metrics: SimMetrics {
                rms_error: self.sum_sq.iter().map(|s| (s / samples).sqrt()).collect(),
                max_error: self.max_error,
                final_error: self.last_error,
                peak_tau: self.peak_tau,
                peak_squeeze: self.peak_squeeze,
                max_violation: self.max_violation,
                samples: self.samples,
            },
            log: self.log,
            outcome,
            steps: self.step,
            elapsed: self.elapsed,
        }
    }
}

/// Runs `controller` on `plant` along `trajectory` for `config.duration`. `Err` only for
/// an invalid set-up (config, sizes); what happens during the run is in
/// [`SimResult::outcome`].
pub fn simulate(plant: &mut Plant, controller: &mut dyn Controller, trajectory: &Trajectory, config: &SimConfig) -> Result<SimResult> {
    let mut sim = Simulation::new(plant, controller, trajectory, config)?;
    sim.advance(plant, controller, trajectory, usize::MAX);
    Ok(sim.finish(plant, controller, trajectory))
}

/// Factors on the inertial parameters of a system: the controller's belief when it
/// differs from the plant (DESIGN.md §4, uncertainty). Masses and inertias about the
/// centres of mass scale separately; centres of mass stay. All 1 by default (exact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertialScale {
    pub payload_mass: f64,
    pub payload_inertia: f64,
    pub link_mass: f64,
    pub link_inertia: f64,
}

impl Default for InertialScale {
    fn default() -> Self {
        InertialScale {
            payload_mass: 1.0,
            payload_inertia: 1.0,
            link_mass: 1.0,
            link_inertia: 1.0,
        }
    }
}

/// `model` with its payload's and both arms' links' masses and inertias scaled by
/// `scale` (e.g. `payload_mass = 0.8`: the controller believes the 0.25 kg plate is
/// 0.2 kg). Kinematics, grasps, free coordinates and gravity are unchanged.
pub fn scaled_model(model: &DualArmModel, scale: &InertialScale) -> Result<DualArmModel> {
    for (what, v) in [
        ("payload_mass scale", scale.payload_mass),
        ("payload_inertia scale", scale.payload_inertia),
        ("link_mass scale", scale.link_mass),
        ("link_inertia scale", scale.link_inertia),
    ] {
        positive(what, v)?;
    }
    let mut m = model.clone();
    for i in 0..2 {
        let links: Vec<Link> = model.arms[i]
            .links
            .iter()
            .map(|l| Link {
                mass: l.mass * scale.link_mass,
                com: l.com,
                inertia: l.inertia * scale.link_inertia,
            })
            .collect();
        m.arms[i] = model.arms[i].with_links(links)?.with_gravity(model.gravity)?;
    }
    let p = &model.payload;
    m.payload = Payload::new(p.mass * scale.payload_mass, p.com, p.inertia * scale.payload_inertia)?;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::{PAPER_FINAL_POSE, PAPER_INITIAL_POSE};
    use crate::control::{Pd, PdGains};
    use crate::object_model::{self, ObjectModelData};

    fn paper_plant(offset: [f64; 6]) -> Plant {
        let model = DualArmModel::paper().unwrap();
        let mut x0 = PAPER_INITIAL_POSE;
        for i in 0..6 {
            x0[i] += offset[i];
        }
        Plant::new(model, &x0, &[0.0; 6], None).unwrap()
    }

    fn pd(model: &DualArmModel) -> Pd {
        Pd::new(model.clone(), PdGains::default_for(model).unwrap()).unwrap()
    }

    fn paper_path(model: &DualArmModel, duration: f64) -> Trajectory {
        Trajectory::quintic_between_poses(&model.free, &PAPER_INITIAL_POSE, &PAPER_FINAL_POSE, duration).unwrap()
    }

    #[test]
    fn holding_with_pd_keeps_the_plate_still_under_gravity() {
        let mut plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let xi: Vec<f64> = model.free.free.iter().map(|&i| PAPER_INITIAL_POSE[i]).collect();
        let tr = Trajectory::hold(&xi).unwrap();
        let config = SimConfig { duration: 2.0, ..SimConfig::default() };
        let r = simulate(&mut plant, &mut c, &tr, &config).unwrap();
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!(r.steps, 2000);
        assert_eq!(r.log.len(), 201);
        assert!((r.log.t[200] - 2.0).abs() < 1e-12);
        for j in 0..4 {
            assert!(r.metrics.max_error[j] < 1e-8, "coordinate {j} moved by {:.3e}", r.metrics.max_error[j]);
        }
        // Gravity compensation is not zero torque: the plate is really held up.
        assert!(r.metrics.peak_tau.iter().any(|t| *t > 0.5), "{:?}", r.metrics.peak_tau);
        // And the energy is constant (nothing moves).
        let e0 = r.log.kinetic[0] + r.log.potential[0];
        let e1 = r.log.kinetic[200] + r.log.potential[200];
        assert!((e1 - e0).abs() < 1e-8, "energy changed by {:.3e}", e1 - e0);
    }

    #[test]
    fn pd_tracks_the_paper_path_to_the_final_pose() {
        let mut plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let tr = paper_path(&model, 4.0);
        let r = simulate(&mut plant, &mut c, &tr, &SimConfig::default()).unwrap();
        assert_eq!(r.outcome, Outcome::Completed);
        let last = r.log.len() - 1;
        let x0 = r.log.x0.row(last);
        for (j, &i) in model.free.free.iter().enumerate() {
            assert!((x0[i] - PAPER_FINAL_POSE[i]).abs() < 1e-3, "{}: {} vs {}", i, x0[i], PAPER_FINAL_POSE[i]);
            assert!(r.metrics.final_error[j].abs() < 1e-3);
            // A 10 rad/s loop lags a path with 0.05 m/s peaks by millimetres, not more.
            assert!(r.metrics.max_error[j] < 0.02, "max error {j}: {}", r.metrics.max_error[j]);
        }
        // The dependent coordinates stay at the feasible values.
        for &i in &model.free.dependent {
            assert!(x0[i].abs() < 1e-9);
        }
        assert!(r.metrics.max_violation < 1e-9);
        // The plate really moved: z went down by 0.1 m.
        assert!((r.log.x0.row(0)[2] - x0[2] - 0.1).abs() < 1e-3);
    }

    #[test]
    fn the_disturbance_scales_the_commanded_torque_by_the_paper_law() {
        let mut plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let tr = paper_path(&model, 1.5);
        let config = SimConfig {
            duration: 2.0,
            disturbance: Disturbance::PaperSinusoid { amplitude: 0.3 },
            log_period: 1e-3,
            ..SimConfig::default()
        };
        let r = simulate(&mut plant, &mut c, &tr, &config).unwrap();
        assert_eq!(r.outcome, Outcome::Completed);
        let mut largest: f64 = 0.0;
        for row in 0..r.log.len() - 1 {
            let t = r.log.t[row];
            let f = 1.0 + 0.3 * (std::f64::consts::PI * t / 2.0).sin();
            for j in 0..10 {
                let (c, a) = (r.log.tau.row(row)[j], r.log.tau_applied.row(row)[j]);
                assert!((a - f * c).abs() <= 1e-14 * c.abs().max(1.0), "row {row} joint {j}: {a} vs {f} * {c}");
                largest = largest.max((a - c).abs());
            }
        }
        assert!(largest > 0.1, "the disturbance did not change the torques ({largest})");
        // Without it the plant moves differently.
        let mut plant2 = paper_plant([0.0; 6]);
        let mut c2 = pd(&model);
        let r2 = simulate(&mut plant2, &mut c2, &tr, &SimConfig { disturbance: Disturbance::None, ..config }).unwrap();
        let d = (r2.log.x0.row(1000)[2] - r.log.x0.row(1000)[2]).abs();
        assert!(d > 1e-5, "a 30 % torque disturbance changed z by {d:.3e} only");
    }

    /// PD that returns NaN torques from `t_fail` on.
    struct Breaks {
        inner: Pd,
        t_fail: f64,
    }

    impl Controller for Breaks {
        fn name(&self) -> &'static str {
            "breaks"
        }
        fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, dt: f64, tau: &mut [f64]) -> Result<()> {
            self.inner.compute(meas, reference, dt, tau)?;
            if meas.t >= self.t_fail {
                tau[3] = f64::NAN;
            }
            Ok(())
        }
        fn tau_bar(&self) -> &[f64] {
            self.inner.tau_bar()
        }
    }

    #[test]
    fn a_controller_returning_nan_fails_the_run_and_keeps_the_logs_before() {
        let mut plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let mut c = Breaks { inner: pd(&model), t_fail: 0.5 };
        let tr = paper_path(&model, 2.0);
        let config = SimConfig { duration: 2.0, ..SimConfig::default() };
        let r = simulate(&mut plant, &mut c, &tr, &config).unwrap();
        match &r.outcome {
            Outcome::Failed { t, step, error } => {
                assert!((t - 0.5).abs() < 1e-12, "failed at {t}");
                assert_eq!(*step, 500);
                assert!(matches!(error, Error::Diverged { .. }), "{error}");
                assert!(error.to_string().contains("breaks") && error.to_string().contains("tau[3]"), "{error}");
            }
            o => panic!("expected a failure, got {o:?}"),
        }
        assert_eq!(r.steps, 500);
        // Rows at 0, 10 ms, ..., 490 ms: all complete, all finite.
        assert_eq!(r.log.len(), 50);
        assert_eq!(r.log.x0.rows(), 50);
        assert_eq!(r.log.tau.rows(), 50);
        assert_eq!(r.log.squeeze.len(), 50);
        assert!((r.log.t[49] - 0.49).abs() < 1e-12);
        assert!(r.log.tau.as_slice().iter().all(|v| v.is_finite()));
        // The plant is left at the last good state (t = 0.5 s).
        assert!((plant.state.t - 0.5).abs() < 1e-12);
        assert!(r.metrics.final_error.iter().all(|e| e.is_finite()));
    }

    #[test]
    fn a_slower_controller_holds_its_torque_between_samples() {
        let mut plant = paper_plant([0.004, 0.0, -0.003, 0.01, 0.0, 0.0]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let tr = paper_path(&model, 1.0);
        let config = SimConfig {
            duration: 0.5,
            plant_step: 1e-4,
            control_period: 1e-3,
            log_period: 1e-4,
            ..SimConfig::default()
        };
        let r = simulate(&mut plant, &mut c, &tr, &config).unwrap();
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!(r.log.len(), 5001);
        let mut changes = 0;
        let last = r.log.len() - 1;
        // The closing row at t = T repeats the torque held over the last period.
        assert_eq!(r.log.tau.row(last), r.log.tau.row(last - 1));
        for row in 1..last {
            let (a, b) = (r.log.tau.row(row - 1), r.log.tau.row(row));
            let same = a == b;
            if row % 10 == 0 {
                // A new sample (the state moved, so the law gives a new torque).
                assert!(!same, "row {row}: the torque did not change at a control sample");
                changes += 1;
            } else {
                assert!(same, "row {row}: the torque changed between control samples");
            }
        }
        assert_eq!(changes, 499);
    }

    #[test]
    fn bad_configs_are_refused_naming_the_field() {
        let plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let c = pd(&model);
        let tr = paper_path(&model, 1.0);
        for (config, field) in [
            (SimConfig { control_period: 1.5e-3, ..SimConfig::default() }, "control_period"),
            (SimConfig { log_period: 0.0, ..SimConfig::default() }, "log_period"),
            (SimConfig { duration: f64::NAN, ..SimConfig::default() }, "duration"),
            (SimConfig { plant_step: 2e-3, control_period: 1e-3, ..SimConfig::default() }, "control_period"),
            (
                SimConfig {
                    disturbance: Disturbance::PaperSinusoid { amplitude: f64::INFINITY },
                    ..SimConfig::default()
                },
                "disturbance",
            ),
        ] {
            let e = Simulation::new(&plant, &c, &tr, &config).unwrap_err();
            assert!(e.to_string().starts_with(field), "{field}: {e}");
        }
        let short = Trajectory::hold(&[0.0; 3]).unwrap();
        assert!(matches!(Simulation::new(&plant, &c, &short, &SimConfig::default()), Err(Error::Shape { .. })));
    }

    #[test]
    fn the_loop_does_not_allocate() {
        let mut plant = paper_plant([0.004, 0.0, -0.003, 0.01, 0.0, 0.0]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let tr = paper_path(&model, 1.0);
        let config = SimConfig {
            duration: 0.5,
            plant_step: 5e-4,
            disturbance: Disturbance::PAPER,
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(&plant, &c, &tr, &config).unwrap();
        sim.advance(&mut plant, &mut c, &tr, 3);
        let before = crate::alloc_counter::allocations();
        let finished = sim.advance(&mut plant, &mut c, &tr, usize::MAX);
        let n = crate::alloc_counter::allocations() - before;
        assert!(finished);
        assert_eq!(n, 0, "{} simulation steps allocated {n} times", sim.steps_done() - 3);
        let r = sim.finish(&mut plant, &c, &tr);
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!(r.log.len(), 51);
    }

    #[test]
    fn scaling_every_body_by_one_factor_scales_the_object_model_by_it() {
        let model = DualArmModel::paper().unwrap();
        let s = 1.7;
        let scaled = scaled_model(
            &model,
            &InertialScale {
                payload_mass: s,
                payload_inertia: s,
                link_mass: s,
                link_inertia: s,
            },
        )
        .unwrap();
        assert_eq!(scaled.gravity, model.gravity);
        let xi = [0.13, 0.17, 0.2, 0.04];
        let xid = [0.05, -0.08, 0.3, -0.2];
        let mut a = ObjectModelData::new(&model);
        let mut b = ObjectModelData::new(&scaled);
        object_model::object_model(&model, &mut a, &xi, &xid).unwrap();
        object_model::object_model(&scaled, &mut b, &xi, &xid).unwrap();
        assert!((&b.m_bar - &a.m_bar * s).abs().max() < 1e-9 * a.m_bar.abs().max());
        assert!((&b.c_bar - &a.c_bar * s).abs().max() < 1e-9 * a.c_bar.abs().max());
        assert!((&b.g_bar - &a.g_bar * s).abs().max() < 1e-9 * a.g_bar.abs().max());
        // "The controller believes the plate is 0.2 kg."
        let light = scaled_model(&model, &InertialScale { payload_mass: 0.8, ..InertialScale::default() }).unwrap();
        assert!((light.payload.mass - 0.2).abs() < 1e-15);
        assert_eq!(light.arms[0].links, model.arms[0].links);
        assert!(scaled_model(&model, &InertialScale { link_mass: -1.0, ..InertialScale::default() }).is_err());
    }
}
