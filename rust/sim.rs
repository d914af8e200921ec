//! The closed-loop simulation: the exact plant, a controller at its own rate with
//! zero-order hold, input disturbances and measurement noise, logs and metrics
//! (DESIGN.md §3.6, §3.7, §3.12, §4; paper section 5).
//!
//! Time line of one plant step `i` at `t = i h` (h = `plant_step`): when `i` is a
//! control sample the controller measures the plant (through the measurement noise, if
//! any) and computes `tau`, which is then held until the next sample; the plant receives
//! the disturbed torque (the disturbance is a physical input, so it is evaluated at
//! every plant step, [`Disturbance`]); when `i` is a log sample the true state at `t`
//! and the torques applied over `[t, t + h)` are recorded. A last row is logged at
//! `t = T`.
//!
//! A run that fails (the controller errs or returns a non-finite torque, the plant
//! diverges, a joint exceeds `max_joint_speed`) stops and keeps everything logged
//! before the failure; [`Outcome::Failed`] says when and why. The loop does not
//! allocate: every log is reserved once from the duration, the disturbance and noise
//! state once per run.

use std::time::Instant;

use nalgebra::Vector6;

use crate::control::{Controller, Measurement, Reference};
pub use crate::disturbance::{Disturbance, DisturbanceTerm, JointValues, MeasurementNoise};
use crate::disturbance::{DisturbanceState, Gaussian};
use crate::error::{Error, Num, Result};
use crate::plant::{beyond_max_torque, Plant, MAX_TORQUE};
use crate::trajectory::Trajectory;

// The path check and the controller's inertial factors have their own files; their
// names stay reachable here, where the run's callers look for them.
pub use crate::path_check::{check_path, PathCheck, PATH_CHECK_STEP, PATH_SINGULAR_RATIO};
pub use crate::uncertainty::{scaled_model, InertialScale};

/// Two sample times closer than this (s) count as equal when a sample is tested against
/// a window boundary (the hold start, `metrics_window`): `i * plant_step` is not exact
/// in floating point, and 1 ns is far below any plant step.
pub const TIME_TOLERANCE: f64 = 1e-9;

/// How a closed-loop run is timed and what it applies.
#[derive(Debug, Clone, PartialEq)]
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
    /// Input disturbance on the joint torques; none by default.
    pub disturbance: Disturbance,
    /// Noise on what the controller measures; none by default.
    pub measurement_noise: MeasurementNoise,
    /// Period of the logs, s; an integer multiple of `plant_step`. 10 ms (100 Hz) draws a
    /// few-second path smoothly at a few hundred rows.
    pub log_period: f64,
    /// A joint faster than this (rad/s) ends the run as diverged. 50 rad/s is ten times
    /// what the paper path needs and well below where RK4 at 1 ms loses accuracy, so a
    /// diverging controller is stopped while the numbers still mean something.
    pub max_joint_speed: f64,
    /// Band of `|xi_j - xi_d_j|` (m or rad) a coordinate must stay in to count as
    /// settled ([`SimMetrics::settling_time`]). 1e-4 (0.1 mm, 0.1 mrad): 2 % of the
    /// paper scenario's 5 mm initial error and well above the micrometre level a good
    /// law reaches, so it separates settled from still converging.
    pub settling_tolerance: f64,
    /// Memory budget of the logs, bytes. They are reserved up front (the loop does not
    /// allocate), so a run whose logs would exceed it is refused before it starts, with
    /// the `log_period` that fits. 2 GiB: about 1.7 million rows of the adaptive law
    /// (1.2 kB a row), 4.6 hours logged at 10 ms.
    pub max_log_bytes: usize,
}

/// Most plant steps a run may take (2^32, about 36 hours of wall time at 30 us a step):
/// a step far below the duration's scale (`plant_step = 1e-300`) is refused at once
/// instead of running practically forever.
pub const MAX_STEPS: usize = 1 << 32;

/// Default of [`SimConfig::max_log_bytes`], 2 GiB.
pub const DEFAULT_MAX_LOG_BYTES: usize = 1 << 31;

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            duration: 5.0,
            plant_step: 1e-3,
            control_period: 1e-3,
            disturbance: Disturbance::None,
            measurement_noise: MeasurementNoise::default(),
            log_period: 1e-2,
            max_joint_speed: 50.0,
            settling_tolerance: 1e-4,
            max_log_bytes: DEFAULT_MAX_LOG_BYTES,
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

impl Schedule {
    /// Rows a run logs at most: one every `log_every` steps from step 0, and the closing
    /// row at the end.
    pub fn log_rows(&self) -> usize {
        rows_logged(self.steps, self.log_every)
    }
}

fn rows_logged(steps: usize, log_every: usize) -> usize {
    steps.div_ceil(log_every).saturating_add(1)
}

pub(crate) fn positive(what: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            what,
            reason: format!("must be positive and finite, got {}", Num(v)),
        })
    }
}

/// `a / b` as a positive integer, or an error naming `what`.
fn multiple(what: &'static str, a: f64, b: f64) -> Result<usize> {
    let r = a / b;
    let n = r.round();
    if !(n <= MAX_STEPS as f64) {
        return Err(Error::ResourceLimit {
            what,
            reason: format!(
                "{a:e} s is {r:e} plant steps of {b:e} s, above the cap of {MAX_STEPS} steps per run: use a larger plant_step or a shorter duration"
            ),
        });
    }
    if n < 1.0 {
        // A step longer than the period is the step's fault, whichever was given.
        return Err(Error::InvalidArgument {
            what: "plant_step",
            reason: format!("{} s is longer than {what} = {} s; the plant step must divide {what}", Num(b), Num(a)),
        });
    }
    if (r - n).abs() > 1e-6 * n {
        return Err(Error::InvalidArgument {
            what,
            reason: format!("{a:?} s must be an integer multiple of the plant step {b:?} s (ratio {r:?})"),
        });
    }
    Ok(n as usize)
}

impl SimConfig {
    /// Checks every field and returns the step counts (per-joint disturbance lengths
    /// are checked against the plant by [`Simulation::new`]).
    pub fn schedule(&self) -> Result<Schedule> {
        positive("duration", self.duration)?;
        positive("plant_step", self.plant_step)?;
        positive("control_period", self.control_period)?;
        positive("log_period", self.log_period)?;
        positive("max_joint_speed", self.max_joint_speed)?;
        positive("settling_tolerance", self.settling_tolerance)?;
        for term in self.disturbance.terms() {
            term.validate(None)?;
        }
        self.measurement_noise.validate()?;
        Ok(Schedule {
            steps: multiple("duration", self.duration, self.plant_step)?,
            control_every: multiple("control_period", self.control_period, self.plant_step)?,
            log_every: multiple("log_period", self.log_period, self.plant_step)?,
        })
    }
}

/// Checks that the logs of a run fit in `config.max_log_bytes` before they are
/// reserved; the error says how much they would need and which `log_period` fits.
fn log_budget(config: &SimConfig, schedule: &Schedule, k: usize, n: usize, estimates: usize, diagnostics: usize) -> Result<()> {
    let too_large = || Error::ResourceLimit {
        what: "log_period",
        reason: "the size of the logs overflows".into(),
    };
    // t, x0, x0_dot, q, qd, xi_d, tau, tau_applied, tau_bar, estimates, diagnostics and
    // the four scalar series.
    let columns = [1, 6, 6, n, n, k, n, n, k, estimates, diagnostics, 4]
        .iter()
        .try_fold(0usize, |a, &b| a.checked_add(b))
        .ok_or_else(too_large)?;
    let row_bytes = columns.checked_mul(std::mem::size_of::<f64>()).ok_or_else(too_large)?;
    let rows = schedule.log_rows();
    let need = rows.checked_mul(row_bytes);
    if need.is_some_and(|b| b <= config.max_log_bytes) {
        return Ok(());
    }
    let need = format!("{:.3e} bytes ({rows} rows of {row_bytes} B)", rows as f64 * row_bytes as f64);
    let fit_rows = config.max_log_bytes / row_bytes;
    if fit_rows < 2 || schedule.steps == 0 {
        // Every run logs its start and its end: no period is coarse enough.
        return Err(Error::ResourceLimit {
            what: "max_log_bytes",
            reason: format!(
                "the logs of this run would need {need}, above max_log_bytes = {} B, and no log_period fits: the two rows every run logs (its start and its end) need {} B; raise max_log_bytes",
                config.max_log_bytes,
                2 * row_bytes
            ),
        });
    }
    // The fewest plant steps per row whose rows fit (rows_logged falls as `every` grows).
    let every = schedule.steps.div_ceil(fit_rows - 1);
    debug_assert!(rows_logged(schedule.steps, every) <= fit_rows);
    let period = every as f64 * config.plant_step;
    Err(Error::ResourceLimit {
        what: "log_period",
        reason: format!(
            "the logs of this run would need {need}, above max_log_bytes = {} B; decimate: log_period >= {period:e} s ({every} plant steps) keeps them within it, or raise max_log_bytes",
            config.max_log_bytes
        ),
    })
}

/// An empty vector with room for `n` values, or an error (never an abort) when the
/// memory cannot be had: `max_log_bytes` may be set above what the machine has.
fn reserve(n: usize) -> Result<Vec<f64>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| no_memory(n))?;
    Ok(v)
}

fn no_memory(n: usize) -> Error {
    Error::ResourceLimit {
        what: "max_log_bytes",
        reason: format!(
            "could not reserve {:.3e} bytes for the logs: lower max_log_bytes or log less often (a larger log_period)",
            n as f64 * 8.0
        ),
    }
}

/// Rows of fixed width, stored flat (row-major) in a buffer reserved up front.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    width: usize,
    data: Vec<f64>,
}

impl Series {
    fn with_rows(width: usize, rows: usize) -> Result<Series> {
        Ok(Series {
            width,
            data: reserve(width.checked_mul(rows).ok_or_else(|| no_memory(usize::MAX))?)?,
        })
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

/// What the run recorded, one row per log sample (all of equal length). Everything is
/// the true state, never the noisy measurement the controller saw.
#[derive(Debug, Clone, PartialEq)]
pub struct SimLog {
    /// s, from 0 at the start of the run.
    pub t: Vec<f64>,
    /// Object pose `[x y z roll pitch yaw]` and its rate.
    pub x0: Series,
    pub x0_dot: Series,
    /// (N) joints and joint rates of both arms (robot 1's first), rad and rad/s.
    pub q: Series,
    pub qd: Series,
    /// (k) desired free coordinates.
    pub xi_d: Series,
    /// (N) commanded joint torques (the controller's output, held).
    pub tau: Series,
    /// (N) torques the plant received (with the disturbance).
    pub tau_applied: Series,
    /// (k) the controller's generalised object force.
    pub tau_bar: Series,
    /// The controller's adaptive estimates (width 0 for static laws) that the row's
    /// torques were computed from: the first row holds the initial estimates, and the
    /// update a sample makes shows in the row of the next sample.
    pub estimates: Series,
    /// The controller's per-sample diagnostics ([`Controller::diagnostics`]; width 0
    /// for laws without), named by [`SimResult::diagnostic_names`].
    pub diagnostics: Series,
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
    fn new(k: usize, n: usize, estimates: usize, diagnostics: usize, rows: usize) -> Result<SimLog> {
        let v = || reserve(rows);
        Ok(SimLog {
            t: v()?,
            x0: Series::with_rows(6, rows)?,
            x0_dot: Series::with_rows(6, rows)?,
            q: Series::with_rows(n, rows)?,
            qd: Series::with_rows(n, rows)?,
            xi_d: Series::with_rows(k, rows)?,
            tau: Series::with_rows(n, rows)?,
            tau_applied: Series::with_rows(n, rows)?,
            tau_bar: Series::with_rows(k, rows)?,
            estimates: Series::with_rows(estimates, rows)?,
            diagnostics: Series::with_rows(diagnostics, rows)?,
            squeeze: v()?,
            violation: v()?,
            kinetic: v()?,
            potential: v()?,
        })
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// Metrics over the hold phase: the error samples with `t >= start` (the trajectory's
/// end time, [`Trajectory::end_time`]; 0 for a hold path). Tracking is judged here
/// rather than over the whole run, whose RMS the initial error dominates (DESIGN.md
/// §3.12). NaN where the phase has no sample (a run that ends or fails before it).
#[derive(Debug, Clone, PartialEq)]
pub struct HoldMetrics {
    /// s
    pub start: f64,
    /// (k) RMS and largest `|xi - xi_d|` over the phase, m or rad.
    pub rms_error: Vec<f64>,
    pub max_error: Vec<f64>,
    /// (N) [`SimMetrics::torque_variation`] and [`SimMetrics::torque_chatter`] over the
    /// control samples of the phase, per second of the phase (`T_end - start`), N m/s.
    pub torque_variation: Vec<f64>,
    pub torque_chatter: Vec<f64>,
    /// Error samples in the phase.
    pub samples: usize,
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
    /// (N) total variation of each commanded joint torque, `sum_k |tau_k - tau_(k-1)|`
    /// over the control samples, divided by the simulated time (T, or the failure
    /// time): N m/s. Grows with any disturbance that is rejected.
    pub torque_variation: Vec<f64>,
    /// (N) `sum_k |tau_(k+1) - 2 tau_k + tau_(k-1)|` over the control samples per
    /// commanded torque, divided by the simulated time: N m/s. Chattering at the sample
    /// rate; a slowly varying torque (rejecting a slow disturbance) adds little to it.
    pub torque_chatter: Vec<f64>,
    /// (k) time (s) of the first error sample from which on `|xi_j - xi_d_j|` stays
    /// below `settling_tolerance` to the end of the run; NaN if the last sample is
    /// outside it (never settled), and for a run that failed: it ended diverging, which
    /// no coordinate's last samples in the band make settled.
    pub settling_time: Vec<f64>,
    /// The hold phase (after the path ends).
    pub hold: HoldMetrics,
    /// Mean wall time of one `Controller::compute` in the loop, s (0 without samples):
    /// the controller's own cost per sample, without the plant.
    pub control_time: f64,
}

/// Metrics over the logged rows of a time window, [`SimResult::metrics_window`]: the
/// fields of [`SimMetrics`] without the hold block, from the rows with
/// `start <= t <= stop`. Differences of torques are between consecutive logged rows
/// (the closing row at `t = T`, which repeats the last held torque, is left out), so
/// they are at the log rate: equal to the run's metrics when `log_period ==
/// control_period`. Per-second values are divided by the window's length
/// `min(stop, T_end) - max(start, 0)`. `peak_tau` is over the logged applied torques.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowMetrics {
    pub start: f64,
    pub stop: f64,
    pub rms_error: Vec<f64>,
    pub max_error: Vec<f64>,
    pub final_error: Vec<f64>,
    pub peak_tau: Vec<f64>,
    pub peak_squeeze: f64,
    pub max_violation: f64,
    /// Rows in the window.
    pub samples: usize,
    pub torque_variation: Vec<f64>,
    pub torque_chatter: Vec<f64>,
    pub settling_time: Vec<f64>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Completed,
    /// Stopped at plant step `step` (time `t`, s) by `error`; the logs hold every row
    /// recorded before.
    Failed { t: f64, step: usize, error: Error },
    /// Stopped at plant step `step` (time `t`, s) before its end by the caller (Ctrl-C):
    /// the logs hold every row recorded before.
    Interrupted { t: f64, step: usize },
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
    /// Names of the columns of `log.diagnostics`.
    pub diagnostic_names: Vec<String>,
    /// The plant's clock at the start of the run, s: `log.t` is from the run's start, so
    /// the plant's time of row r is `t0 + log.t[r]` (chained runs of one plant continue).
    pub t0: f64,
}

impl SimResult {
    /// Simulated time, s: `T` for a completed run, the last step's time for a failed one.
    pub fn simulated_time(&self) -> f64 {
        self.steps as f64 * self.config.plant_step
    }

    /// Metrics over the logged rows with `start <= t <= stop` (`stop` = the end of the
    /// run by default; times within [`TIME_TOLERANCE`] count as equal). See
    /// [`WindowMetrics`]. Errors: a non-finite `start`, `stop < start`, or a window
    /// without a logged row, naming the argument.
    pub fn metrics_window(&self, start: f64, stop: Option<f64>) -> Result<WindowMetrics> {
        let t_end = self.simulated_time();
        if !start.is_finite() {
            return Err(Error::InvalidArgument {
                what: "start",
                reason: format!("must be a finite time in s, got {start}"),
            });
        }
        if stop.is_none() && start > t_end + TIME_TOLERANCE {
            // The window runs to the end by default: it is `start` that is out of the run.
            return Err(Error::InvalidArgument {
                what: "start",
                reason: format!("{start} s is after the run's end at {t_end} s (the window runs from start to the end)"),
            });
        }
        let stop = stop.unwrap_or(t_end);
        if stop.is_nan() || stop < start {
            return Err(Error::InvalidArgument {
                what: "stop",
                reason: format!("must be a time >= start = {start} s, got {stop}"),
            });
        }
        let log = &self.log;
        let inside = |t: f64| t >= start - TIME_TOLERANCE && t <= stop + TIME_TOLERANCE;
        let rows: Vec<usize> = (0..log.len()).filter(|&r| inside(log.t[r])).collect();
        if rows.is_empty() {
            return Err(Error::InvalidArgument {
                what: "start",
                reason: format!("no logged row in [{start}, {stop}] s (the log spans 0 to {} s)", log.t.last().copied().unwrap_or(0.0)),
            });
        }
        let (k, n) = (self.free.len(), log.tau.width());
        let tol = self.config.settling_tolerance;
        let mut sum_sq = vec![0.0; k];
        let mut max_error = vec![0.0_f64; k];
        let mut final_error = vec![f64::NAN; k];
        let mut settle = vec![f64::NAN; k];
        let mut peak_tau = vec![0.0_f64; n];
        let (mut peak_squeeze, mut max_violation) = (0.0_f64, 0.0_f64);
        for &r in &rows {
            let (x0, xd) = (log.x0.row(r), log.xi_d.row(r));
            for (j, &i) in self.free.iter().enumerate() {
                let e = x0[i] - xd[j];
                sum_sq[j] += e * e;
                max_error[j] = max_error[j].max(e.abs());
                final_error[j] = e;
                if e.abs() < tol {
                    if settle[j].is_nan() {
                        settle[j] = log.t[r];
                    }
                } else {
                    settle[j] = f64::NAN;
                }
            }
            for (p, a) in peak_tau.iter_mut().zip(log.tau_applied.row(r)) {
                *p = p.max(a.abs());
            }
            peak_squeeze = peak_squeeze.max(log.squeeze[r].abs());
            max_violation = max_violation.max(log.violation[r]);
        }
        // Torque rows: the closing row of a completed run repeats the held torque.
        let closing = matches!(self.outcome, Outcome::Completed) && !log.is_empty();
        let torque_rows: &[usize] = match rows.last() {
            Some(&last) if closing && last == log.len() - 1 => &rows[..rows.len() - 1],
            _ => &rows,
        };
        let span = stop.min(t_end) - start.max(0.0);
        let mut variation = vec![0.0; n];
        let mut chatter = vec![0.0; n];
        for w in torque_rows.windows(2) {
            let (a, b) = (log.tau.row(w[0]), log.tau.row(w[1]));
            for j in 0..n {
                variation[j] += (b[j] - a[j]).abs();
            }
        }
        for w in torque_rows.windows(3) {
            let (a, b, c) = (log.tau.row(w[0]), log.tau.row(w[1]), log.tau.row(w[2]));
            for j in 0..n {
                chatter[j] += (c[j] - 2.0 * b[j] + a[j]).abs();
            }
        }
        let per_second = |v: Vec<f64>| -> Vec<f64> { v.into_iter().map(|x| if span > 0.0 { x / span } else { f64::NAN }).collect() };
        let m = rows.len() as f64;
        // A window that reaches the end of a failed run ends diverging, as the run's own
        // metrics say: no coordinate settled in it.
        if matches!(self.outcome, Outcome::Failed { .. }) && stop >= t_end - TIME_TOLERANCE {
            settle.fill(f64::NAN);
        }
        Ok(WindowMetrics {
            start,
            stop,
            rms_error: sum_sq.iter().map(|s| (s / m).sqrt()).collect(),
            max_error,
            final_error,
            peak_tau,
            peak_squeeze,
            max_violation,
            samples: rows.len(),
            torque_variation: per_second(variation),
            torque_chatter: per_second(chatter),
            settling_time: settle,
        })
    }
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
    diagnostic_names: Vec<String>,
    t0: f64,
    log: SimLog,
    step: usize,
    failure: Option<(f64, usize, Error)>,
    elapsed: f64,
    /// Wall time spent in `Controller::compute`, s.
    control_time: f64,
    disturbance: DisturbanceState,
    // True state and reference of the current sample.
    x0: Vector6<f64>,
    x0_dot: Vector6<f64>,
    xi_d: Vec<f64>,
    xi_d_dot: Vec<f64>,
    xi_d_ddot: Vec<f64>,
    tau: Vec<f64>,
    tau_applied: Vec<f64>,
    /// The controller's estimates `tau` was computed from: taken before the sample's
    /// `compute`, which updates them (a row logs the estimates its torques used, as it
    /// logs the diagnostics of that sample).
    estimates_used: Vec<f64>,
    // What the controller measures when there is measurement noise.
    noise: Gaussian,
    x0_meas: Vector6<f64>,
    x0_dot_meas: Vector6<f64>,
    q_meas: Vec<f64>,
    qd_meas: Vec<f64>,
    // Metric accumulators.
    sum_sq: Vec<f64>,
    max_error: Vec<f64>,
    last_error: Vec<f64>,
    peak_tau: Vec<f64>,
    peak_squeeze: f64,
    max_violation: f64,
    samples: usize,
    settle: Vec<f64>,
    tau_prev: Vec<f64>,
    tau_prev2: Vec<f64>,
    control_samples: usize,
    variation: Vec<f64>,
    chatter: Vec<f64>,
    hold_start: f64,
    hold_sum_sq: Vec<f64>,
    hold_max: Vec<f64>,
    hold_samples: usize,
    hold_control: usize,
    hold_variation: Vec<f64>,
    hold_chatter: Vec<f64>,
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
        config.disturbance.validate(n)?;
        controller.check_control_period(config.control_period)?;
        log_budget(config, &schedule, k, n, controller.estimates().len(), controller.diagnostics().len())?;
        let rows = schedule.log_rows();
        let z = |m: usize| vec![0.0; m];
        Ok(Simulation {
            config: config.clone(),
            schedule,
            controller: controller.name(),
            diagnostic_names: controller.diagnostic_names(),
            t0: plant.state.t,
            log: SimLog::new(k, n, controller.estimates().len(), controller.diagnostics().len(), rows)?,
            step: 0,
            failure: None,
            elapsed: 0.0,
            control_time: 0.0,
            disturbance: DisturbanceState::new(&config.disturbance, n, config.plant_step),
            x0: Vector6::zeros(),
            x0_dot: Vector6::zeros(),
            xi_d: z(k),
            xi_d_dot: z(k),
            xi_d_ddot: z(k),
            tau: z(n),
            tau_applied: z(n),
            estimates_used: controller.estimates().to_vec(),
            noise: Gaussian::new(config.measurement_noise.seed),
            x0_meas: Vector6::zeros(),
            x0_dot_meas: Vector6::zeros(),
            q_meas: z(n),
            qd_meas: z(n),
            sum_sq: z(k),
            max_error: z(k),
            last_error: z(k),
            peak_tau: z(n),
            peak_squeeze: 0.0,
            max_violation: 0.0,
            samples: 0,
            settle: vec![f64::NAN; k],
            tau_prev: z(n),
            tau_prev2: z(n),
            control_samples: 0,
            variation: z(n),
            chatter: z(n),
            hold_start: trajectory.end_time(),
            hold_sum_sq: z(k),
            hold_max: z(k),
            hold_samples: 0,
            hold_control: 0,
            hold_variation: z(n),
            hold_chatter: z(n),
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
                let t = i as f64 * self.config.plant_step;
                // Inside a run every error is a failure of the run: report it with the
                // time it carries (a joint-speed stop is detected after the step), and
                // a non-finite value (NaN) as a divergence.
                let (t, error) = match error {
                    Error::Diverged { t: te, step, detail } => (te, Error::Diverged { t: te, step, detail }),
                    // A Python controller's exception or unreadable return (`pylaw`),
                    // at this step of the run.
                    Error::ControllerFailed { detail, .. } => (t, Error::ControllerFailed { t, step: i, detail }),
                    e @ (Error::NonFinite { .. } | Error::InvalidArgument { .. } | Error::Shape { .. }) => (
                        t,
                        Error::Diverged {
                            t,
                            step: i,
                            detail: e.to_string(),
                        },
                    ),
                    e => (t, e),
                };
                self.failure = Some((t, i, error));
            }
            done += 1;
        }
        self.elapsed += start.elapsed().as_secs_f64();
        self.is_finished()
    }

    fn measure(&mut self, plant: &mut Plant, trajectory: &Trajectory, t: f64) -> Result<()> {
        let (x0, x0_dot) = plant.sample_object_state()?;
        self.x0 = x0;
        self.x0_dot = x0_dot;
        trajectory.sample(t, &mut self.xi_d, &mut self.xi_d_dot, &mut self.xi_d_ddot)
    }

    fn in_hold(&self, t: f64) -> bool {
        t >= self.hold_start - TIME_TOLERANCE
    }

    fn accumulate_error(&mut self, t: f64) {
        let tol = self.config.settling_tolerance;
        let hold = self.in_hold(t);
        for (j, &i) in self.free.iter().enumerate() {
            let e = self.x0[i] - self.xi_d[j];
            self.sum_sq[j] += e * e;
            self.max_error[j] = self.max_error[j].max(e.abs());
            self.last_error[j] = e;
            if e.abs() < tol {
                if self.settle[j].is_nan() {
                    self.settle[j] = t;
                }
            } else {
                self.settle[j] = f64::NAN;
            }
            if hold {
                self.hold_sum_sq[j] += e * e;
                self.hold_max[j] = self.hold_max[j].max(e.abs());
            }
        }
        self.samples += 1;
        if hold {
            self.hold_samples += 1;
        }
    }

    /// First and second differences of the commanded torque at a control sample.
    fn accumulate_torque(&mut self, t: f64) {
        let hold = self.in_hold(t);
        if hold {
            self.hold_control += 1;
        }
        for j in 0..self.tau.len() {
            let (c, p, p2) = (self.tau[j], self.tau_prev[j], self.tau_prev2[j]);
            if self.control_samples >= 1 {
                let d1 = (c - p).abs();
                self.variation[j] += d1;
                if hold && self.hold_control >= 2 {
                    self.hold_variation[j] += d1;
                }
            }
            if self.control_samples >= 2 {
                let d2 = (c - 2.0 * p + p2).abs();
                self.chatter[j] += d2;
                if hold && self.hold_control >= 3 {
                    self.hold_chatter[j] += d2;
                }
            }
            self.tau_prev2[j] = p;
            self.tau_prev[j] = c;
        }
        self.control_samples += 1;
    }

    /// Fills the noisy measurement buffers from the true state.
    fn add_measurement_noise(&mut self, q: &[f64], qd: &[f64]) {
        let (sp, sv) = (self.config.measurement_noise.position, self.config.measurement_noise.velocity);
        for i in 0..6 {
            self.x0_meas[i] = self.x0[i] + sp * self.noise.sample();
        }
        for (m, v) in self.q_meas.iter_mut().zip(q) {
            *m = v + sp * self.noise.sample();
        }
        for i in 0..6 {
            self.x0_dot_meas[i] = self.x0_dot[i] + sv * self.noise.sample();
        }
        for (m, v) in self.qd_meas.iter_mut().zip(qd) {
            *m = v + sv * self.noise.sample();
        }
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
            let noisy = !self.config.measurement_noise.is_none();
            if noisy {
                self.add_measurement_noise(plant.state.q.as_slice(), plant.state.qd.as_slice());
            }
            let (q, qd) = if noisy {
                (self.q_meas.as_slice(), self.qd_meas.as_slice())
            } else {
                (plant.state.q.as_slice(), plant.state.qd.as_slice())
            };
            let meas = Measurement {
                t,
                x0: if noisy { &self.x0_meas } else { &self.x0 },
                x0_dot: if noisy { &self.x0_dot_meas } else { &self.x0_dot },
                q: [&q[..n1], &q[n1..]],
                qd: [&qd[..n1], &qd[n1..]],
            };
            let reference = Reference {
                xi: &self.xi_d,
                xi_dot: &self.xi_d_dot,
                xi_ddot: &self.xi_d_ddot,
            };
            let estimates = controller.estimates();
            if estimates.len() != self.estimates_used.len() {
                return Err(Error::Shape {
                    what: "controller estimates",
                    expected: format!("{} values throughout the run", self.estimates_used.len()),
                    got: format!("{} values", estimates.len()),
                });
            }
            self.estimates_used.copy_from_slice(estimates);
            let started = Instant::now();
            controller.compute(&meas, &reference, self.config.control_period, &mut self.tau)?;
            self.control_time += started.elapsed().as_secs_f64();
            // Said here: left to the plant, a huge torque shows up steps later as a mass
            // matrix or a projection that fails, far from its cause.
            if let Some(j) = beyond_max_torque(&self.tau) {
                let v = self.tau[j];
                let detail = if v.is_finite() {
                    format!(
                        "controller {} returned tau[{j}] = {v:e} N m, beyond {MAX_TORQUE:e} N m (no actuator gives it, and the dynamics lose their precision there)",
                        controller.name()
                    )
                } else {
                    format!("controller {} returned a non-finite torque tau[{j}] = {v}", controller.name())
                };
                return Err(Error::Diverged { t, step: i, detail });
            }
            self.accumulate_error(t);
            self.accumulate_torque(t);
        }
        self.disturbance
            .apply(&self.config.disturbance, t, self.config.duration, &self.tau, &mut self.tau_applied);
        // The same bound on what the plant receives: a disturbance (an amplitude of 1e300)
        // can carry a torque the controller kept in range beyond it.
        if let Some(j) = beyond_max_torque(&self.tau_applied) {
            let detail = format!(
                "the disturbance made the applied torque tau[{j}] = {:.3e} N m (commanded {:.3e}), beyond {MAX_TORQUE:e} N m",
                self.tau_applied[j], self.tau[j]
            );
            return Err(Error::Diverged { t, step: i, detail });
        }
        if log {
            self.record(plant, controller, t)?;
        }
        plant.step(&self.tau_applied, h)?;
        self.disturbance.advance();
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
            // Joints named per robot, as the logs' columns name them.
            let n1 = plant.model.arms[0].dof();
            let (robot, joint) = if j < n1 { (1, j + 1) } else { (2, j + 1 - n1) };
            return Err(Error::Diverged {
                t: t + h,
                step: i,
                detail: format!(
                    "robot{robot} joint {joint} moves at {speed:.3e} rad/s at the end of the step, above max_joint_speed = {} rad/s (a simulate argument)",
                    self.config.max_joint_speed
                ),
            });
        }
        self.step += 1;
        Ok(())
    }

    /// Logs one row at `t` from the current (true) state and torques. Everything is
    /// computed before the first push, so a failure leaves the rows complete.
    fn record(&mut self, plant: &mut Plant, controller: &dyn Controller, t: f64) -> Result<()> {
        // One evaluation answers the row, and the step that follows starts from it.
        let obs = plant.observe(&self.tau_applied)?;
        let (squeeze, violation, kinetic, potential) = (obs.squeeze, obs.violation, obs.kinetic, obs.potential);
        let log = &mut self.log;
        log.t.push(t);
        log.x0.push(self.x0.as_slice());
        log.x0_dot.push(self.x0_dot.as_slice());
        log.q.push(plant.state.q.as_slice());
        log.qd.push(plant.state.qd.as_slice());
        log.xi_d.push(&self.xi_d);
        log.tau.push(&self.tau);
        log.tau_applied.push(&self.tau_applied);
        log.tau_bar.push(controller.tau_bar());
        log.estimates.push(&self.estimates_used);
        log.diagnostics.push(controller.diagnostics());
        log.squeeze.push(squeeze);
        log.violation.push(violation);
        log.kinetic.push(kinetic);
        log.potential.push(potential);
        self.peak_squeeze = self.peak_squeeze.max(squeeze.abs());
        self.max_violation = self.max_violation.max(violation);
        Ok(())
    }

    /// Drops the failure the last [`Simulation::advance`] recorded, so that
    /// [`Simulation::finish`] reports the run as interrupted at that step: for a
    /// controller stopped from outside (Ctrl-C while a Python controller ran), which is
    /// not the run failing.
    pub fn forget_failure(&mut self) {
        self.failure = None;
    }

    /// Records that the run failed before its next step with `detail` (the controller's
    /// own failure, e.g. a Python controller's `reset()` raising before step 0):
    /// [`Simulation::finish`] reports it as failed there.
    pub fn fail_controller(&mut self, detail: String) {
        let t = self.step as f64 * self.config.plant_step;
        self.failure = Some((t, self.step, Error::ControllerFailed { t, step: self.step, detail }));
    }

    /// Closes the run: a completed one logs its last row at `t = T` (with the torque
    /// held over the last period) and measures the final error.
    pub fn finish(mut self, plant: &mut Plant, controller: &dyn Controller, trajectory: &Trajectory) -> SimResult {
        if self.failure.is_none() && self.step >= self.schedule.steps {
            let t = self.step as f64 * self.config.plant_step;
            let closing = self.measure(plant, trajectory, t).and_then(|_| {
                self.accumulate_error(t);
                self.disturbance
                    .apply(&self.config.disturbance, t, self.config.duration, &self.tau, &mut self.tau_applied);
                self.record(plant, controller, t)
            });
            if let Err(error) = closing {
                self.failure = Some((t, self.step, error));
            }
        }
        let outcome = match self.failure.take() {
            None if self.step < self.schedule.steps => Outcome::Interrupted {
                t: self.step as f64 * self.config.plant_step,
                step: self.step,
            },
            None => Outcome::Completed,
            Some((t, step, error)) => Outcome::Failed { t, step, error },
        };
        let samples = self.samples.max(1) as f64;
        let run_time = self.step as f64 * self.config.plant_step;
        let hold_time = run_time - self.hold_start.max(0.0);
        let per = |v: &[f64], time: f64| -> Vec<f64> { v.iter().map(|x| if time > 0.0 { x / time } else { f64::NAN }).collect() };
        let hold_rms = if self.hold_samples == 0 {
            vec![f64::NAN; self.free.len()]
        } else {
            self.hold_sum_sq.iter().map(|s| (s / self.hold_samples as f64).sqrt()).collect()
        };
        let hold_max = if self.hold_samples == 0 { vec![f64::NAN; self.free.len()] } else { self.hold_max.clone() };
        // No error sample (a run cancelled or failed before its first): NaN, as the hold
        // phase's, not the 0 that would read as perfect tracking.
        let sampled = |v: Vec<f64>| if self.samples == 0 { vec![f64::NAN; v.len()] } else { v };
        SimResult {
            controller: self.controller,
            config: self.config,
            metrics: SimMetrics {
                rms_error: sampled(self.sum_sq.iter().map(|s| (s / samples).sqrt()).collect()),
                max_error: sampled(self.max_error),
                final_error: sampled(self.last_error),
                peak_tau: self.peak_tau,
                peak_squeeze: self.peak_squeeze,
                max_violation: self.max_violation,
                samples: self.samples,
                torque_variation: per(&self.variation, run_time),
                torque_chatter: per(&self.chatter, run_time),
                settling_time: if matches!(outcome, Outcome::Failed { .. }) { vec![f64::NAN; self.settle.len()] } else { self.settle },
                hold: HoldMetrics {
                    start: self.hold_start,
                    rms_error: hold_rms,
                    max_error: hold_max,
                    torque_variation: per(&self.hold_variation, hold_time),
                    torque_chatter: per(&self.hold_chatter, hold_time),
                    samples: self.hold_samples,
                },
                control_time: if self.control_samples > 0 { self.control_time / self.control_samples as f64 } else { 0.0 },
            },
            free: self.free,
            log: self.log,
            outcome,
            steps: self.step,
            elapsed: self.elapsed,
            diagnostic_names: self.diagnostic_names,
            t0: self.t0,
        }
    }
}

/// Runs `controller` on `plant` along `trajectory` for `config.duration`. `Err` only for
/// an invalid set-up (config, sizes); what happens during the run is in
/// [`SimResult::outcome`].
pub fn simulate(plant: &mut Plant, controller: &mut dyn Controller, trajectory: &Trajectory, config: &SimConfig) -> Result<SimResult> {
    let mut sim = Simulation::new(plant, controller, trajectory, config)?;
    check_path(plant, trajectory, config.duration)?;
    sim.advance(plant, controller, trajectory, usize::MAX);
    Ok(sim.finish(plant, controller, trajectory))
}

impl Series {
    /// A series of `width` columns from its row-major data (the serialised form, `codec`).
    pub fn from_parts(width: usize, data: Vec<f64>) -> Result<Series> {
        if (width == 0 && !data.is_empty()) || (width > 0 && data.len() % width != 0) {
            return Err(Error::Shape {
                what: "series",
                expected: format!("a multiple of its width {width}"),
                got: format!("{} values", data.len()),
            });
        }
        Ok(Series { width, data })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::{PAPER_FINAL_POSE, PAPER_INITIAL_POSE};
    use crate::control::{Pd, PdGains};
    use crate::closed_chain::DualArmModel;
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
            disturbance: Disturbance::paper(0.3).unwrap(),
            log_period: 1e-3,
            ..SimConfig::default()
        };
        let r = simulate(&mut plant, &mut c, &tr, &config).unwrap();
        assert_eq!(r.outcome, Outcome::Completed);
        let mut largest: f64 = 0.0;
        for row in 0..r.log.len() {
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
    fn a_run_whose_logs_exceed_the_budget_is_refused_before_allocating_with_the_period_that_fits() {
        let plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let c = pd(&model);
        let tr = paper_path(&model, 1.0);
        // Issue 9: duration = 1e7 s would reserve ~360 GB; duration 1e6 s too.
        for duration in [1e7, 1e6] {
            let config = SimConfig { duration, ..SimConfig::default() };
            let e = Simulation::new(&plant, &c, &tr, &config).unwrap_err();
            assert!(matches!(e, Error::ResourceLimit { .. }), "{e}");
            let msg = e.to_string();
            assert!(msg.contains("max_log_bytes") || msg.contains("cap"), "{msg}");
        }
        // A small budget: the suggested log_period must fit, the one below must not.
        let config = SimConfig { duration: 10.0, log_period: 1e-3, max_log_bytes: 1_000_000, ..SimConfig::default() };
        let e = Simulation::new(&plant, &c, &tr, &config).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("log_period") && msg.contains("decimate"), "{msg}");
        let period: f64 = msg.split("log_period >= ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        let rounded = (period / config.plant_step).ceil() * config.plant_step;
        assert!(Simulation::new(&plant, &c, &tr, &SimConfig { log_period: rounded, ..config.clone() }).is_ok(), "{rounded}");
        let finer = rounded - config.plant_step;
        assert!(Simulation::new(&plant, &c, &tr, &SimConfig { log_period: finer, ..config }).is_err(), "{finer}");
    }

    #[test]
    fn step_counts_are_capped_and_never_overflow() {
        let plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let c = pd(&model);
        let tr = paper_path(&model, 1.0);
        for config in [
            SimConfig { duration: 1e300, ..SimConfig::default() },
            SimConfig { duration: 1.0, plant_step: 1e-300, control_period: 1e-300, log_period: 1e-300, ..SimConfig::default() },
            SimConfig { duration: 1e13, plant_step: 1e-3, ..SimConfig::default() },
        ] {
            let e = Simulation::new(&plant, &c, &tr, &config).unwrap_err();
            assert!(matches!(e, Error::ResourceLimit { what: "duration", .. }), "{e}");
            assert!(e.to_string().contains(&MAX_STEPS.to_string()), "{e}");
        }
        // Just under the cap the schedule is accepted (the budget then decides).
        let config = SimConfig { duration: (MAX_STEPS as f64) * 1e-3, log_period: 1e3, ..SimConfig::default() };
        assert_eq!(config.schedule().unwrap().steps, MAX_STEPS);
    }

    #[test]
    fn a_run_stopped_early_is_interrupted_with_its_rows() {
        let mut plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let tr = paper_path(&model, 1.0);
        let config = SimConfig { duration: 1.0, ..SimConfig::default() };
        let mut sim = Simulation::new(&plant, &c, &tr, &config).unwrap();
        assert!(!sim.advance(&mut plant, &mut c, &tr, 250));
        let r = sim.finish(&mut plant, &c, &tr);
        assert_eq!(r.outcome, Outcome::Interrupted { t: 0.25, step: 250 });
        assert_eq!(r.log.len(), 25);
        assert!((r.log.t[24] - 0.24).abs() < 1e-12);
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
                    disturbance: Disturbance::sinusoid(vec![1.0, 2.0], 1.0, 0.0).unwrap(),
                    ..SimConfig::default()
                },
                "disturbance sinusoid amplitude",
            ),
            (SimConfig { settling_tolerance: 0.0, ..SimConfig::default() }, "settling_tolerance"),
            (
                SimConfig {
                    measurement_noise: MeasurementNoise { position: -1e-3, velocity: 0.0, seed: 0 },
                    ..SimConfig::default()
                },
                "measurement_noise position",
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
        let every_kind = Disturbance::PAPER
            + Disturbance::sinusoid((0..10).map(|j| 0.1 * j as f64).collect::<Vec<_>>(), 3.0, 0.2).unwrap()
            + Disturbance::step(0.5, 0.25).unwrap()
            + Disturbance::noise(0.2, 30.0, 9).unwrap();
        for disturbance in [Disturbance::PAPER, every_kind] {
            let config = SimConfig {
                duration: 0.5,
                plant_step: 5e-4,
                disturbance,
                measurement_noise: MeasurementNoise { position: 1e-5, velocity: 1e-4, seed: 4 },
                ..SimConfig::default()
            };
            let mut plant = plant.clone();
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
        let _ = &mut plant;
    }

    /// PD that reports the sample time and its first torque as diagnostics.
    struct Reports {
        inner: Pd,
        diag: [f64; 2],
    }

    impl Controller for Reports {
        fn name(&self) -> &'static str {
            "reports"
        }
        fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, dt: f64, tau: &mut [f64]) -> Result<()> {
            self.inner.compute(meas, reference, dt, tau)?;
            self.diag = [meas.t, tau[0]];
            Ok(())
        }
        fn tau_bar(&self) -> &[f64] {
            self.inner.tau_bar()
        }
        fn diagnostics(&self) -> &[f64] {
            &self.diag
        }
        fn diagnostic_names(&self) -> Vec<String> {
            vec!["t".into(), "tau[0]".into()]
        }
    }

    #[test]
    fn diagnostics_are_logged_per_row_without_allocating() {
        let mut plant = paper_plant([0.004, 0.0, -0.003, 0.01, 0.0, 0.0]);
        let model = plant.model.clone();
        let mut c = Reports { inner: pd(&model), diag: [0.0; 2] };
        let tr = paper_path(&model, 1.0);
        let config = SimConfig { duration: 0.3, plant_step: 5e-4, control_period: 1e-3, log_period: 2e-3, ..SimConfig::default() };
        let mut sim = Simulation::new(&plant, &c, &tr, &config).unwrap();
        sim.advance(&mut plant, &mut c, &tr, 1);
        let before = crate::alloc_counter::allocations();
        assert!(sim.advance(&mut plant, &mut c, &tr, usize::MAX));
        assert_eq!(crate::alloc_counter::allocations() - before, 0);
        let r = sim.finish(&mut plant, &c, &tr);
        assert_eq!(r.diagnostic_names, vec!["t".to_string(), "tau[0]".to_string()]);
        assert_eq!(r.log.diagnostics.width(), 2);
        assert_eq!(r.log.diagnostics.rows(), r.log.len());
        for row in 0..r.log.len() - 1 {
            // Logged at the control samples: the diagnostics are those of this row's sample.
            assert_eq!(r.log.diagnostics.row(row), &[r.log.t[row], r.log.tau.row(row)[0]]);
        }
    }

    fn hold_at_start(model: &DualArmModel) -> Trajectory {
        let xi: Vec<f64> = model.free.free.iter().map(|&i| PAPER_INITIAL_POSE[i]).collect();
        Trajectory::hold(&xi).unwrap()
    }

    #[test]
    fn additive_terms_apply_their_closed_forms_at_every_plant_step() {
        let mut plant = paper_plant([0.0; 6]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let tr = paper_path(&model, 0.6);
        let amp: Vec<f64> = (0..10).map(|j| 0.3 - 0.05 * j as f64).collect();
        let config = SimConfig {
            duration: 0.8,
            plant_step: 5e-4,
            log_period: 5e-4,
            disturbance: Disturbance::paper(0.2).unwrap()
                + Disturbance::sinusoid(amp.clone(), 4.0, 0.3).unwrap()
                + Disturbance::step(0.7, 0.4).unwrap(),
            ..SimConfig::default()
        };
        let r = simulate(&mut plant, &mut c, &tr, &config).unwrap();
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!(r.log.len(), 1601);
        let mut stepped = 0;
        for row in 0..r.log.len() {
            let t = r.log.t[row];
            let f = 1.0 + 0.2 * (std::f64::consts::PI * t / 0.8).sin();
            let s = (2.0 * std::f64::consts::PI * 4.0 * t + 0.3).sin();
            let step = if t >= 0.4 { 0.7 } else { 0.0 };
            stepped += usize::from(t >= 0.4);
            for j in 0..10 {
                let want = f * r.log.tau.row(row)[j] + amp[j] * s + step;
                let got = r.log.tau_applied.row(row)[j];
                assert!((got - want).abs() < 1e-13, "row {row} (t = {t}) joint {j}: {got} vs {want}");
            }
        }
        assert_eq!(stepped, 801);
    }

    /// The torque noise of a run is the OU process of its seed: it is
    /// `tau_applied - tau` exactly (no multiplicative term) and repeats.
    #[test]
    fn torque_noise_is_reproducible_from_its_seed_with_the_ou_statistics() {
        let model = DualArmModel::paper().unwrap();
        let tr = hold_at_start(&model);
        let (std, bw, h) = (0.3, 40.0, 5e-4);
        let run = |seed: u64| {
            let mut plant = paper_plant([0.0; 6]);
            let config = SimConfig {
                duration: 1.0,
                plant_step: h,
                log_period: h,
                disturbance: Disturbance::noise(std, bw, seed).unwrap(),
                ..SimConfig::default()
            };
            let r = simulate(&mut plant, &mut pd(&model), &tr, &config).unwrap();
            assert_eq!(r.outcome, Outcome::Completed);
            let noise: Vec<f64> = r.log.tau_applied.as_slice().iter().zip(r.log.tau.as_slice()).map(|(a, c)| a - c).collect();
            (r, noise)
        };
        let ((a, na), (b, nb), (_, nother)) = (run(5), run(5), run(6));
        assert_eq!(a.log.tau_applied, b.log.tau_applied);
        assert_eq!(a.log.x0, b.log.x0);
        assert_eq!(na, nb);
        let diff = na.iter().zip(&nother).filter(|(x, y)| x != y).count();
        assert_eq!(diff, na.len(), "different seeds must give different noise");
        // Statistics over the 10 joints x 2000 steps (not counting the closing row).
        let rho_want = (-2.0 * std::f64::consts::PI * bw * h).exp();
        let rows = a.log.len() - 1;
        let (mut var, mut cov, mut m) = (0.0, 0.0, 0.0);
        for j in 0..10 {
            let x: Vec<f64> = (0..rows).map(|r| na[r * 10 + j]).collect();
            var += x.iter().map(|v| v * v).sum::<f64>();
            cov += x.windows(2).map(|w| w[0] * w[1]).sum::<f64>();
            m += rows as f64;
        }
        let (s, rho) = ((var / m).sqrt(), cov / var);
        // n (1 - a) / (1 + a) = 20000 * 0.064 = 1270 effective samples: sample std to
        // about 2 %, rho to (1 - a^2) / sqrt(n) = 0.0009.
        assert!((s / std - 1.0).abs() < 0.08, "std {s} vs {std}");
        assert!((rho - rho_want).abs() < 0.01, "lag-1 correlation {rho} vs {rho_want}");
    }

    #[test]
    fn measurement_noise_reaches_the_controller_not_the_logs() {
        let model = DualArmModel::paper().unwrap();
        let tr = hold_at_start(&model);
        let run = |noise: MeasurementNoise| {
            let mut plant = paper_plant([0.0; 6]);
            let config = SimConfig {
                duration: 0.3,
                measurement_noise: noise,
                log_period: 1e-3,
                ..SimConfig::default()
            };
            simulate(&mut plant, &mut pd(&model), &tr, &config).unwrap()
        };
        let clean = run(MeasurementNoise::default());
        let noisy = run(MeasurementNoise { position: 1e-4, velocity: 1e-3, seed: 1 });
        let again = run(MeasurementNoise { position: 1e-4, velocity: 1e-3, seed: 1 });
        let other = run(MeasurementNoise { position: 1e-4, velocity: 1e-3, seed: 2 });
        assert_eq!(noisy.log.tau, again.log.tau);
        assert_ne!(noisy.log.tau, other.log.tau);
        // PD at rest on the path gives the same torque at every sample; noise of 0.1 mm
        // and 1 mm/s times gains of order 100 to 1000 moves it by far more than rounding.
        let dtau = noisy.log.tau.as_slice().iter().zip(clean.log.tau.as_slice()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(dtau > 1e-3, "noise changed the torques by {dtau:.3e} only");
        // The logged pose is the plant's own: the first row (before any noisy torque acted)
        // is exactly the true initial pose, and metrics follow the logged true state.
        assert_eq!(noisy.log.x0.row(0), clean.log.x0.row(0));
        for (j, &i) in noisy.free.iter().enumerate() {
            let rms = ((0..noisy.log.len()).map(|r| (noisy.log.x0.row(r)[i] - noisy.log.xi_d.row(r)[j]).powi(2)).sum::<f64>() / noisy.log.len() as f64).sqrt();
            assert!((rms - noisy.metrics.rms_error[j]).abs() <= 1e-12 * rms.max(1e-300), "{j}: {rms} vs {}", noisy.metrics.rms_error[j]);
            // Measured noise is 1e-4; the true error stays much smaller.
            assert!(noisy.metrics.max_error[j] < 5e-5, "{j}: {}", noisy.metrics.max_error[j]);
        }
    }

    #[test]
    fn torque_metrics_settling_hold_and_windows_agree_with_the_logs() {
        let mut plant = paper_plant([0.004, 0.0, -0.003, 0.01, 0.005, 0.0]);
        let model = plant.model.clone();
        let mut c = pd(&model);
        let tr = paper_path(&model, 0.8);
        let config = SimConfig {
            duration: 2.0,
            log_period: 1e-3,
            disturbance: Disturbance::sinusoid(0.05, 2.0, 0.0).unwrap(),
            ..SimConfig::default()
        };
        let r = simulate(&mut plant, &mut c, &tr, &config).unwrap();
        assert_eq!(r.outcome, Outcome::Completed);
        let (rows, n, k) = (r.log.len(), 10, 4);
        assert_eq!(rows, 2001);
        // Direct sums over the commanded torques at the control samples (every row but
        // the closing one).
        for j in 0..n {
            let tau: Vec<f64> = (0..rows - 1).map(|row| r.log.tau.row(row)[j]).collect();
            let tv: f64 = tau.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / 2.0;
            let ch: f64 = tau.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs()).sum::<f64>() / 2.0;
            assert!((r.metrics.torque_variation[j] - tv).abs() <= 1e-12 * tv.max(1e-12), "{j}");
            assert!((r.metrics.torque_chatter[j] - ch).abs() <= 1e-12 * ch.max(1e-12), "{j}");
            let hold: Vec<f64> = (800..rows - 1).map(|row| r.log.tau.row(row)[j]).collect();
            let hch: f64 = hold.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs()).sum::<f64>() / 1.2;
            assert!((r.metrics.hold.torque_chatter[j] - hch).abs() <= 1e-12 * hch.max(1e-12), "hold {j}");
        }
        assert!(r.metrics.torque_variation.iter().any(|v| *v > 0.01));
        // Settling: first row from which on every later error is inside the band.
        for (j, &i) in r.free.iter().enumerate() {
            let e: Vec<f64> = (0..rows).map(|row| r.log.x0.row(row)[i] - r.log.xi_d.row(row)[j]).collect();
            let last_out = e.iter().rposition(|v| v.abs() >= 1e-4);
            let want = match last_out {
                None => 0.0,
                Some(p) if p == rows - 1 => f64::NAN,
                Some(p) => r.log.t[p + 1],
            };
            let got = r.metrics.settling_time[j];
            assert!(got == want || (got.is_nan() && want.is_nan()), "{j}: {got} vs {want}");
            let hold = &e[800..];
            let hrms = (hold.iter().map(|v| v * v).sum::<f64>() / hold.len() as f64).sqrt();
            assert!((r.metrics.hold.rms_error[j] - hrms).abs() <= 1e-12 * hrms);
        }
        assert_eq!(r.metrics.hold.samples, 1201);
        assert_eq!(r.metrics.hold.start, 0.8);
        // The windows: the whole run is the run's metrics, the hold window the hold block.
        let w = r.metrics_window(0.0, None).unwrap();
        assert_eq!(w.samples, r.metrics.samples);
        for j in 0..k {
            assert!((w.rms_error[j] - r.metrics.rms_error[j]).abs() <= 1e-12 * w.rms_error[j]);
            assert_eq!(w.max_error[j], r.metrics.max_error[j]);
            assert_eq!(w.final_error[j], r.metrics.final_error[j]);
            assert!(w.settling_time[j] == r.metrics.settling_time[j] || w.settling_time[j].is_nan() && r.metrics.settling_time[j].is_nan());
        }
        for j in 0..n {
            assert!((w.torque_chatter[j] - r.metrics.torque_chatter[j]).abs() <= 1e-12 * w.torque_chatter[j].max(1e-12));
            assert!((w.torque_variation[j] - r.metrics.torque_variation[j]).abs() <= 1e-12 * w.torque_variation[j].max(1e-12));
        }
        let hw = r.metrics_window(r.metrics.hold.start, None).unwrap();
        assert_eq!(hw.samples, r.metrics.hold.samples);
        for j in 0..k {
            assert!((hw.rms_error[j] - r.metrics.hold.rms_error[j]).abs() <= 1e-12 * hw.rms_error[j]);
            assert_eq!(hw.max_error[j], r.metrics.hold.max_error[j]);
        }
        for j in 0..n {
            assert!((hw.torque_chatter[j] - r.metrics.hold.torque_chatter[j]).abs() <= 1e-12 * hw.torque_chatter[j].max(1e-12));
            assert!((hw.torque_variation[j] - r.metrics.hold.torque_variation[j]).abs() <= 1e-12 * hw.torque_variation[j].max(1e-12));
        }
        assert!(r.metrics_window(f64::NAN, None).unwrap_err().to_string().starts_with("start"));
        assert!(r.metrics_window(1.0, Some(0.5)).unwrap_err().to_string().starts_with("stop"));
        assert!(r.metrics_window(3.0, None).is_err());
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
        assert_eq!(scaled.gravity(), model.gravity());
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
