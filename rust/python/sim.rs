//! `coopctl.simulate`, its `coopctl.SimResult` and `coopctl.scaled_system`: the
//! closed-loop run from Python (the path it follows is `trajectory.rs`, what it applies
//! `disturbance.rs`).
//!
//! `simulate` is a function, not a stateful class: a run is one call. It releases the
//! GIL in chunks of plant steps and checks for signals between them (Ctrl-C stops it),
//! so threads can run simulations in parallel.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;

use super::control::PyController;
use super::disturbance::{disturbance_arg, PyMeasurementNoise};
use super::dual::{PyDualArm, PyPlant};
use super::pylaw::CallableLaw;
use super::{array1, array2, guarded, opt_real, real_arg, to_py, IntoPy};
use crate::closed_chain::COORDINATE_NAMES;
use crate::sim::{self, InertialScale, MeasurementNoise, Outcome, Series, SimConfig, SimResult, Simulation, WindowMetrics};
use crate::trajectory::Trajectory;

type Arr1<'py> = Bound<'py, numpy::PyArray1<f64>>;
type Arr2<'py> = Bound<'py, numpy::PyArray2<f64>>;

/// Wall time between two looks at a Python controller's run's `cancel` (its samples take
/// what the callable takes: each is checked for Ctrl-C, the flag this often).
const CANCEL_POLL: std::time::Duration = std::time::Duration::from_millis(10);

/// Plant steps per GIL release: about 30-100 ms of wall time at 30-100 us per step,
/// short enough for Ctrl-C (or `cancel`) to stop a run well within 0.5 s.
const CHUNK: usize = 1000;

/// Runs `controller` on `plant` along `trajectory` for `duration` s and returns a
/// `SimResult`. The plant is advanced in place (it ends where the run ends).
/// `controller` is a built-in `Controller` or any Python callable
/// `controller(t, measurement, reference) -> (tau1, tau2)` (a `Measurement` and a
/// `Reference`; it may also return one array of all torques), called at every control
/// sample with the zero-order hold, the disturbance and the noise of a built-in law
/// (such a run holds the GIL; an exception it raises propagates). `reset=True` (the
/// default) first resets the controller (`Controller.reset()`, or the callable's own
/// `reset()` method if it has one; a `reset` attribute that is not callable is a
/// TypeError); `reset=False` continues from its current state.
/// Before the first step the path is checked on a grid for reachability and
/// singularity (`UnreachableError`, `SingularityError`, ... naming the time and pose).
/// `disturbance`: None, "none", "paper", a float (the paper law's amplitude) or a
/// `Disturbance`; `measurement_noise`: a `MeasurementNoise` or None;
/// `settling_tolerance` (m or rad) sets the band of `metrics["settling_time"]`;
/// `max_joint_speed` (rad/s, default 50: about 100 times the paper path's 0.5 rad/s) ends the
/// run as diverged when a joint moves faster at the end of a plant step (raise it for
/// fast motions). Raises
/// ValueError for an invalid set-up; a run that fails (divergence, a singularity, a
/// non-finite torque) returns normally with `outcome == "failed"` and the logs up to
/// the failure (`SimResult.raise_if_failed()` turns it into the exception).
/// `max_log_bytes` (default 2 GiB) bounds the memory of the logs, which are reserved
/// before the run: a run that would need more is refused with the `log_period` that
/// fits. A run takes at most 2^32 plant steps. Ctrl-C stops the run within a chunk
/// of plant steps and raises `KeyboardInterrupt` whose `result` attribute is the partial
/// `SimResult` (outcome "interrupted"); `cancel` (a `threading.Event`, checked between
/// chunks, e.g. set by the main thread on Ctrl-C) stops it the same way and returns the
/// partial result. The plant and the controller are locked for
/// the run: any use of them from another thread meanwhile raises `coopctl.BusyError`.
#[pyfunction]
#[pyo3(signature = (
    plant, controller, trajectory, *, duration, plant_step = None, control_period = None,
    disturbance = None, log_period = None, max_joint_speed = None, measurement_noise = None,
    settling_tolerance = None, reset = None, progress = None, max_log_bytes = None, cancel = None
))]
#[pyo3(text_signature = "(plant, controller, trajectory, *, duration, plant_step=0.001, control_period=0.001, disturbance=None, log_period=0.01, max_joint_speed=50.0, measurement_noise=None, settling_tolerance=0.0001, reset=True, progress=None, max_log_bytes=None, cancel=None)")]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    plant: super::PlantArg<'_>,
    controller: &Bound<'_, PyAny>,
    trajectory: super::TrajectoryArg<'_>,
    duration: &Bound<'_, PyAny>,
    plant_step: Option<Bound<'_, PyAny>>,
    control_period: Option<Bound<'_, PyAny>>,
    disturbance: Option<Bound<'_, PyAny>>,
    log_period: Option<Bound<'_, PyAny>>,
    max_joint_speed: Option<Bound<'_, PyAny>>,
    measurement_noise: Option<Bound<'_, PyAny>>,
    settling_tolerance: Option<Bound<'_, PyAny>>,
    reset: Option<Bound<'_, PyAny>>,
    progress: Option<Bound<'_, PyAny>>,
    max_log_bytes: Option<Bound<'_, PyAny>>,
    cancel: Option<Bound<'_, PyAny>>,
) -> PyResult<PySimResult> {
    let reset = super::opt_bool(reset.as_ref(), "reset")?.unwrap_or(true);
    let cancel = cancel.filter(|c| !c.is_none());
    if let Some(c) = &cancel {
        if !c.hasattr("is_set")? {
            return Err(PyTypeError::new_err("cancel: expected an object with is_set() (a threading.Event) or None"));
        }
    }
    let d = SimConfig::default();
    let duration = real_arg(duration, "duration")?;
    let plant_step = opt_real(plant_step.as_ref(), "plant_step")?.unwrap_or(d.plant_step);
    let control_period = opt_real(control_period.as_ref(), "control_period")?.unwrap_or(d.control_period);
    let log_period = opt_real(log_period.as_ref(), "log_period")?.unwrap_or(d.log_period);
    let max_joint_speed = opt_real(max_joint_speed.as_ref(), "max_joint_speed")?.unwrap_or(d.max_joint_speed);
    let settling_tolerance = opt_real(settling_tolerance.as_ref(), "settling_tolerance")?.unwrap_or(d.settling_tolerance);
    let max_log_bytes = match max_log_bytes {
        Some(o) if !o.is_none() => super::count_arg(&o, "max_log_bytes")?,
        _ => d.max_log_bytes,
    };
    let progress = progress_arg(py, progress, duration)?;
    let noise = match measurement_noise {
        None => MeasurementNoise::default(),
        Some(o) if o.is_none() => MeasurementNoise::default(),
        Some(o) => {
            o.cast::<PyMeasurementNoise>()
                .map_err(|_| PyTypeError::new_err("measurement_noise: expected a coopctl.MeasurementNoise or None"))?
                .get()
                .inner
        }
    };
    let config = SimConfig {
        duration,
        plant_step,
        control_period,
        disturbance: disturbance_arg(disturbance)?,
        measurement_noise: noise,
        log_period,
        max_joint_speed,
        settling_tolerance,
        max_log_bytes,
    };
    let traj: &Trajectory = &trajectory.get().inner;
    let Ok(controller) = controller.cast::<PyController>() else {
        return simulate_callable(py, &plant, controller, traj, &config, reset, progress.as_ref(), cancel.as_ref());
    };
    let ctrl: &PyController = controller.get();
    let mut guard = plant.get().lock()?;
    let p: &mut crate::plant::Plant = &mut guard;
    if p.joint_count() != ctrl.joints || p.model.free.free.len() != ctrl.k {
        return Err(PyValueError::new_err(format!(
            "controller: built for a system of {} joints and {} free coordinates, the plant has {} and {}",
            ctrl.joints,
            ctrl.k,
            p.joint_count(),
            p.model.free.free.len()
        )));
    }
    let result = ctrl.with(|c| {
        guarded("simulate", || -> PyResult<(SimResult, Option<PyErr>)> {
            let mut sim = Simulation::new(p, c, traj, &config).py_err()?;
            let n1 = p.model.arms[0].dof();
            // The path check solves the IK along the whole path: without the GIL, so
            // that runs on other threads go on meanwhile.
            if let Some(stop) = check_path_in_parts(py, p, traj, config.duration, cancel.as_ref())? {
                return stopped(py, stop, sim.finish(p, c, traj), n1);
            }
            if reset {
                c.reset().py_err()?;
            }
            let t_start = p.state.t;
            loop {
                // Cancelled before a step (a batch's queued run after Ctrl-C): no chunk run.
                if let Some(stop) = cancel_stop(cancel.as_ref()) {
                    return stopped(py, stop, sim.finish(p, c, traj), n1);
                }
                let done = py.detach(|| sim.advance(p, c, traj, CHUNK));
                if let Err(e) = report(progress.as_ref(), p.state.t - t_start, config.duration, done) {
                    return Err(raised_in_run(py, e, sim.finish(p, c, traj), n1, "the progress callback"));
                }
                if done {
                    break;
                }
                if let Err(interrupt) = py.check_signals() {
                    // Ctrl-C: keep what was run (outcome "interrupted").
                    return Ok((sim.finish(p, c, traj), Some(interrupt)));
                }
            }
            Ok((sim.finish(p, c, traj), None))
        })
    })??;
    let n1 = p.model.arms[0].dof();
    finish_result(py, result, n1)
}

/// Grid points of the path check between looks for Ctrl-C and `cancel` (about 15 ms).
const PATH_CHUNK: usize = 10_000;

/// What ended a run before the end of its duration, seen between chunks.
enum Stop {
    /// `cancel.is_set()` was true.
    Cancelled,
    /// Ctrl-C (the KeyboardInterrupt to raise with the result).
    Interrupted(PyErr),
    /// `cancel.is_set()` raised this.
    Raised(PyErr),
}

/// Whether the cancel flag is set: `Stop::Cancelled`, or `Stop::Raised` if asking raised.
fn cancel_stop(cancel: Option<&Bound<'_, PyAny>>) -> Option<Stop> {
    let flag = cancel?;
    match flag.call_method0("is_set").and_then(|v| v.is_truthy()) {
        Ok(true) => Some(Stop::Cancelled),
        Ok(false) => None,
        Err(e) => Some(Stop::Raised(e)),
    }
}

/// The path check (`sim::PathCheck`) without the GIL, in parts of [`PATH_CHUNK`] points,
/// with a look for Ctrl-C and the cancel flag between them: a long path takes seconds.
/// `Ok(Some(stop))` if one of them ended it before the path was checked.
fn check_path_in_parts(
    py: Python<'_>,
    p: &mut crate::plant::Plant,
    traj: &Trajectory,
    duration: f64,
    cancel: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<Stop>> {
    let mut check = sim::PathCheck::new(p, traj, duration).py_err()?;
    loop {
        if py.detach(|| check.advance(p, traj, PATH_CHUNK)).py_err()? {
            return Ok(None);
        }
        if let Some(stop) = cancel_stop(cancel) {
            return Ok(Some(stop));
        }
        if let Err(interrupt) = py.check_signals() {
            return Ok(Some(Stop::Interrupted(interrupt)));
        }
    }
}

/// The run's end for a [`Stop`]: the result (with the Ctrl-C to raise), or the error
/// `cancel.is_set()` raised, with the result attached.
fn stopped(py: Python<'_>, stop: Stop, r: SimResult, n1: usize) -> PyResult<(SimResult, Option<PyErr>)> {
    match stop {
        Stop::Cancelled => Ok((r, None)),
        Stop::Interrupted(e) => Ok((r, Some(e))),
        Stop::Raised(e) => Err(raised_in_run(py, e, r, n1, "cancel.is_set()")),
    }
}

/// The result of a run, or the Ctrl-C that stopped it with the partial result attached
/// (`exc.result`, outcome "interrupted").
fn finish_result(py: Python<'_>, result: (SimResult, Option<PyErr>), n1: usize) -> PyResult<PySimResult> {
    match result {
        (r, None) => Ok(PySimResult::from_parts(r, n1)),
        (r, Some(interrupt)) => {
            let partial = Py::new(py, PySimResult::from_parts(r, n1))?;
            interrupt.value(py).setattr("result", partial)?;
            Err(interrupt)
        }
    }
}

/// `simulate` with a Python callable as the controller: the native loop calls it under
/// the GIL at every control sample (see `pylaw`).
#[allow(clippy::too_many_arguments)]
fn simulate_callable(
    py: Python<'_>,
    plant: &Bound<'_, PyPlant>,
    function: &Bound<'_, PyAny>,
    traj: &Trajectory,
    config: &SimConfig,
    reset: bool,
    progress: Option<&Bound<'_, PyAny>>,
    cancel: Option<&Bound<'_, PyAny>>,
) -> PyResult<PySimResult> {
    if !function.is_callable() {
        return Err(PyTypeError::new_err(format!(
            "controller: expected a coopctl.Controller or a callable controller(t, measurement, reference) -> (tau1, tau2), got {}",
            function.get_type().name()?
        )));
    }
    // Before reset(): a run on the same object in another thread keeps its state.
    let _claim = super::pylaw::Claim::take(function)?;
    let mut guard = plant.get().lock()?;
    let reset_method = if reset {
        // A missing `reset` is a stateless law; any other failure to read it is the
        // controller's own error, and a `reset` that is not callable a mistake to name.
        match function.getattr("reset") {
            Ok(r) if r.is_callable() => Some(r),
            Ok(r) => {
                return Err(PyTypeError::new_err(format!(
                    "controller.reset: expected a method reset() (simulate calls it before the run unless reset=False), got {}",
                    r.get_type().name()?
                )))
            }
            Err(e) if e.is_instance_of::<pyo3::exceptions::PyAttributeError>(py) => None,
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let p: &mut crate::plant::Plant = &mut guard;
    let n1 = p.model.arms[0].dof();
    let mut law = CallableLaw::new(function.clone().unbind(), p.model.free.free.clone(), n1);
    let mut sim = Simulation::new(p, &law, traj, config).py_err()?;
    // After the set-up checks, so that a reset() that raises fails this run (with
    // exc.result, as a raising sample does) and nothing else.
    if let Some(r) = reset_method {
        if let Err(e) = r.call0() {
            if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
                // Ctrl-C while reset() ran: the run is interrupted before its first step.
                return finish_result(py, (sim.finish(p, &law, traj), Some(e)), n1);
            }
            sim.fail_controller(super::pylaw::raised_text(py, &e, "the Python controller's reset()"));
            return Err(raised_in_run(py, e, sim.finish(p, &law, traj), n1, "the Python controller's reset()"));
        }
    }
    if let Some(stop) = check_path_in_parts(py, p, traj, config.duration, cancel)? {
        let r = stopped(py, stop, sim.finish(p, &law, traj), n1)?;
        return finish_result(py, r, n1);
    }
    let t_start = p.state.t;
    // The callable runs under the GIL at each sample, and takes what time it takes: Ctrl-C
    // and cancel are looked at after every sample (a chunk of CHUNK steps of a 10 ms
    // callable took 10 s to see them), the progress report every CHUNK steps as in the
    // native case.
    let per_sample = sim.schedule().control_every.max(1);
    let mut unreported = 0;
    // cancel at most every CANCEL_POLL of wall time: a flag in another process (a
    // Manager().Event()) costs a round trip of about 20 us a look.
    let mut looked = None::<std::time::Instant>;
    let result = loop {
        if looked.is_none_or(|at| at.elapsed() >= CANCEL_POLL) {
            looked = Some(std::time::Instant::now());
            if let Some(stop) = cancel_stop(cancel) {
                break stopped(py, stop, sim.finish(p, &law, traj), n1)?;
            }
        }
        let done = sim.advance(p, &mut law, traj, per_sample);
        unreported += per_sample;
        if let Some(e) = law.raised.take() {
            if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
                // Ctrl-C arrived while the callable ran: an interruption, as between samples.
                sim.forget_failure();
                break (sim.finish(p, &law, traj), Some(e));
            }
            return Err(raised_in_run(py, e, sim.finish(p, &law, traj), n1, "the Python controller"));
        }
        if done || unreported >= CHUNK {
            unreported = 0;
            if let Err(e) = report(progress, p.state.t - t_start, config.duration, done) {
                return Err(raised_in_run(py, e, sim.finish(p, &law, traj), n1, "the progress callback"));
            }
        }
        if done {
            break (sim.finish(p, &law, traj), None);
        }
        if let Err(interrupt) = py.check_signals() {
            break (sim.finish(p, &law, traj), Some(interrupt));
        }
    };
    finish_result(py, result, n1)
}

/// The exception Python code of the run raised (`by`: the controller, the progress
/// callback), re-raised with the run up to it attached (`exc.result`) and a note of
/// when. An exception that takes no attribute is re-raised as it is.
fn raised_in_run(py: Python<'_>, e: PyErr, r: SimResult, n1: usize, by: &str) -> PyErr {
    let t = match &r.outcome {
        Outcome::Failed { t, .. } | Outcome::Interrupted { t, .. } => Some(*t),
        Outcome::Completed => None,
    };
    if let Ok(partial) = Py::new(py, PySimResult::from_parts(r, n1)) {
        let value = e.value(py);
        let _ = value.setattr("result", partial);
        if let Some(t) = t {
            let _ = value.call_method1("add_note", (format!("raised by {by} at t = {t:.6} s of the run; the run up to it is exc.result"),));
        }
    }
    e
}

/// `simulate`'s `progress`: None or False for none, True for a progress bar on a
/// terminal (`coopctl._progress`, quiet when stderr is not a TTY), or a callable
/// `progress(done, total)` (simulated s of the run so far and its duration).
fn progress_arg<'py>(py: Python<'py>, progress: Option<Bound<'py, PyAny>>, duration: f64) -> PyResult<Option<Bound<'py, PyAny>>> {
    let Some(p) = progress else {
        return Ok(None);
    };
    if p.is_none() {
        return Ok(None);
    }
    if !p.is_callable() {
        // True / False, numpy's bools too (as every other flag takes them).
        if let Ok(Some(on)) = super::opt_bool(Some(&p), "progress") {
            if !on {
                return Ok(None);
            }
            let bar = py.import("coopctl._progress")?.call_method1("simulation_bar", (duration,))?;
            return Ok(Some(bar));
        }
        return Err(PyTypeError::new_err(format!(
            "progress: expected None, a bool or a callable progress(done, total), got {}",
            p.get_type().name()?
        )));
    }
    Ok(Some(p))
}

/// Calls the progress callback between chunks (with the GIL); at the end also its
/// `close()` if it has one.
fn report(progress: Option<&Bound<'_, PyAny>>, done_s: f64, total: f64, finished: bool) -> PyResult<()> {
    let Some(p) = progress else {
        return Ok(());
    };
    // A completed run ends at `total`: the sum of its steps may fall an ulp or so short.
    let close_to_end = (total - done_s).abs() <= 1e-9 * total.abs().max(1.0);
    p.call1((if finished && close_to_end { total } else { done_s.min(total) }, total))?;
    if finished {
        if let Ok(close) = p.getattr("close") {
            if close.is_callable() {
                close.call0()?;
            }
        }
    }
    Ok(())
}

/// The system with its payload's and links' masses and inertias (about the centres of
/// mass) scaled: a controller's uncertain belief of the plant. `payload_inertia`
/// defaults to `payload_mass`, `link_inertia` to `link_mass` (a uniformly denser or
/// lighter body). `payload_mass=0.8` on the paper system: the controller believes the
/// 0.25 kg plate is 0.2 kg.
#[pyfunction]
#[pyo3(signature = (system, *, payload_mass = None, payload_inertia = None, link_mass = None, link_inertia = None))]
#[pyo3(text_signature = "(system, *, payload_mass=1.0, payload_inertia=None, link_mass=1.0, link_inertia=None)")]
fn scaled_system(
    system: super::SystemArg<'_>,
    payload_mass: Option<Bound<'_, PyAny>>,
    payload_inertia: Option<Bound<'_, PyAny>>,
    link_mass: Option<Bound<'_, PyAny>>,
    link_inertia: Option<Bound<'_, PyAny>>,
) -> PyResult<PyDualArm> {
    let payload_mass = opt_real(payload_mass.as_ref(), "payload_mass")?.unwrap_or(1.0);
    let payload_inertia = opt_real(payload_inertia.as_ref(), "payload_inertia")?;
    let link_mass = opt_real(link_mass.as_ref(), "link_mass")?.unwrap_or(1.0);
    let link_inertia = opt_real(link_inertia.as_ref(), "link_inertia")?;
    let scale = InertialScale {
        payload_mass,
        payload_inertia: payload_inertia.unwrap_or(payload_mass),
        link_mass,
        link_inertia: link_inertia.unwrap_or(link_mass),
    };
    Ok(PyDualArm {
        model: sim::scaled_model(&system.model, &scale).py_err()?,
    })
}

/// The result of `simulate`: logs as numpy arrays (one row per log sample), metrics and
/// the outcome.
#[pyclass(name = "SimResult", module = "coopctl", frozen)]
pub struct PySimResult {
    r: SimResult,
    /// Joints of robot 1 (the first n1 columns of the joint and torque logs).
    n1: usize,
    /// The log arrays, each built from `r` at its first access and read-only: a result
    /// does not change, so every later access hands out the same array (a loop over
    /// `res.x0[k]` costs O(1) an access, not a copy of the whole log).
    arrays: LogArrays,
}

type Cell1 = PyOnceLock<Py<numpy::PyArray1<f64>>>;
type Cell2 = PyOnceLock<Py<numpy::PyArray2<f64>>>;

/// One cell per log array of [`PySimResult`], named as its getter.
struct LogArrays {
    t: Cell1,
    q1: Cell2,
    q2: Cell2,
    qd1: Cell2,
    qd2: Cell2,
    x0: Cell2,
    x0_dot: Cell2,
    xi: Cell2,
    xi_d: Cell2,
    error_history: Cell2,
    tau: Cell2,
    tau_applied: Cell2,
    tau_bar: Cell2,
    estimates: Cell2,
    diagnostics: Cell2,
    squeeze: Cell1,
    violation: Cell1,
    kinetic: Cell1,
    potential: Cell1,
}

impl LogArrays {
    /// Every cell empty.
    fn new() -> LogArrays {
        LogArrays {
            t: PyOnceLock::new(),
            q1: PyOnceLock::new(),
            q2: PyOnceLock::new(),
            qd1: PyOnceLock::new(),
            qd2: PyOnceLock::new(),
            x0: PyOnceLock::new(),
            x0_dot: PyOnceLock::new(),
            xi: PyOnceLock::new(),
            xi_d: PyOnceLock::new(),
            error_history: PyOnceLock::new(),
            tau: PyOnceLock::new(),
            tau_applied: PyOnceLock::new(),
            tau_bar: PyOnceLock::new(),
            estimates: PyOnceLock::new(),
            diagnostics: PyOnceLock::new(),
            squeeze: PyOnceLock::new(),
            violation: PyOnceLock::new(),
            kinetic: PyOnceLock::new(),
            potential: PyOnceLock::new(),
        }
    }
}

/// The array in `cell`, built by `build` and made read-only at the first call (an
/// in-place write raises numpy's "assignment destination is read-only"; `.copy()` gives
/// a writable one).
fn cached<'py, T>(py: Python<'py>, cell: &PyOnceLock<Py<T>>, build: impl FnOnce() -> Bound<'py, T>) -> PyResult<Bound<'py, T>> {
    let a = cell.get_or_try_init(py, || -> PyResult<Py<T>> {
        let a = build();
        let kw = PyDict::new(py);
        kw.set_item("write", false)?;
        a.as_any().call_method("setflags", (), Some(&kw))?;
        Ok(a.unbind())
    })?;
    Ok(a.bind(py).clone())
}

/// The log fields `SimResult.columns`, `to_dict` and `results.npz` know, in order.
const FIELDS: [&str; 17] = [
    "t", "x0", "x0_dot", "xi", "xi_d", "error_history", "q1", "q2", "qd1", "qd2", "tau", "tau_applied", "tau_bar",
    "estimates", "diagnostics", "squeeze", "violation",
];

impl PySimResult {
    /// Wraps a core result (unpickling); `n1` joints of robot 1.
    pub fn from_parts(r: SimResult, n1: usize) -> PySimResult {
        PySimResult { r, n1, arrays: LogArrays::new() }
    }

    /// The core result and robot 1's joint count (pickling).
    pub fn parts(&self) -> (&SimResult, usize) {
        (&self.r, self.n1)
    }

    fn n(&self) -> usize {
        self.r.log.tau.width()
    }

    /// Rows `cols` of a series (a column subset), as an (n, len) array.
    fn columns_of<'py>(&self, py: Python<'py>, s: &Series, cols: std::ops::Range<usize>) -> Arr2<'py> {
        let w = cols.len();
        let data: Vec<f64> = (0..s.rows()).flat_map(|r| s.row(r)[cols.clone()].iter().copied()).collect();
        array2(py, s.rows(), w, data)
    }

    /// Names of the columns of `field` (empty for 1-D fields); None for an unknown field.
    fn column_names(&self, field: &str) -> Option<Vec<String>> {
        let free = || self.r.free.iter().map(|&i| COORDINATE_NAMES[i].to_string()).collect::<Vec<_>>();
        let joints = |robot: usize, count: usize| (1..=count).map(move |j| format!("robot{robot} joint {j}"));
        let n1 = self.n1;
        let n2 = self.n() - n1;
        Some(match field {
            "t" | "squeeze" | "violation" | "kinetic" | "potential" => Vec::new(),
            "x0" => COORDINATE_NAMES.iter().map(|s| s.to_string()).collect(),
            "x0_dot" => COORDINATE_NAMES.iter().map(|s| format!("{s}_dot")).collect(),
            "xi" | "xi_d" | "error_history" | "tau_bar" => free(),
            "q1" | "qd1" => joints(1, n1).collect(),
            "q2" | "qd2" => joints(2, n2).collect(),
            "tau" | "tau_applied" => joints(1, n1).chain(joints(2, n2)).collect(),
            "estimates" => (0..self.r.log.estimates.width()).map(|i| format!("estimate {i}")).collect(),
            "diagnostics" => self.r.diagnostic_names.clone(),
            _ => return None,
        })
    }
}

fn series<'py>(py: Python<'py>, s: &Series) -> Arr2<'py> {
    array2(py, s.rows(), s.width(), s.as_slice().to_vec())
}

#[pymethods]
impl PySimResult {
    /// Name of the control law.
    #[getter]
    fn controller(&self) -> &'static str {
        self.r.controller
    }
    /// Names of the free coordinates, the columns of xi, xi_d, error, tau_bar.
    #[getter]
    fn free_coordinates(&self) -> Vec<&'static str> {
        self.r.free.iter().map(|&i| COORDINATE_NAMES[i]).collect()
    }
    /// Indices of the free coordinates in x0.
    #[getter]
    fn free_indices(&self) -> Vec<usize> {
        self.r.free.clone()
    }
    /// "completed", "failed" or "interrupted" (Ctrl-C).
    #[getter]
    fn outcome(&self) -> &'static str {
        match self.r.outcome {
            Outcome::Completed => "completed",
            Outcome::Failed { .. } => "failed",
            Outcome::Interrupted { .. } => "interrupted",
        }
    }
    /// The failure's message, or None.
    #[getter]
    fn error(&self) -> Option<String> {
        match &self.r.outcome {
            Outcome::Completed => None,
            Outcome::Failed { error, .. } => Some(error.to_string()),
            Outcome::Interrupted { t, step } => Some(format!("interrupted at t = {t:.6} s (step {step})")),
        }
    }
    /// Time (s) of the failure, or None.
    #[getter]
    fn failure_time(&self) -> Option<f64> {
        match &self.r.outcome {
            Outcome::Completed => None,
            Outcome::Failed { t, .. } | Outcome::Interrupted { t, .. } => Some(*t),
        }
    }
    /// Plant step of the failure, or None.
    #[getter]
    fn failure_step(&self) -> Option<usize> {
        match &self.r.outcome {
            Outcome::Completed => None,
            Outcome::Failed { step, .. } | Outcome::Interrupted { step, .. } => Some(*step),
        }
    }
    /// Raises the failure's exception (a `coopctl.CoopctlError` subclass) if the run
    /// failed; returns None otherwise.
    fn raise_if_failed(&self) -> PyResult<()> {
        match &self.r.outcome {
            Outcome::Completed | Outcome::Interrupted { .. } => Ok(()),
            Outcome::Failed { error, .. } => Err(to_py(error.clone())),
        }
    }
    /// Plant steps taken.
    #[getter]
    fn steps(&self) -> usize {
        self.r.steps
    }
    /// Wall time of the loop, s.
    #[getter]
    fn elapsed(&self) -> f64 {
        self.r.elapsed
    }
    /// The run's settings: dict of duration, plant_step, control_period, log_period,
    /// max_joint_speed, settling_tolerance (s, rad/s, m or rad), max_log_bytes, disturbance_amplitude
    /// (sum of the paper terms' amplitudes, 0 without), disturbance (its repr),
    /// measurement_noise_position, measurement_noise_velocity and
    /// measurement_noise_seed.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.r.config;
        let d = PyDict::new(py);
        d.set_item("duration", c.duration)?;
        d.set_item("plant_step", c.plant_step)?;
        d.set_item("control_period", c.control_period)?;
        d.set_item("log_period", c.log_period)?;
        d.set_item("max_joint_speed", c.max_joint_speed)?;
        d.set_item("settling_tolerance", c.settling_tolerance)?;
        d.set_item("max_log_bytes", c.max_log_bytes)?;
        d.set_item("disturbance_amplitude", c.disturbance.paper_amplitude())?;
        d.set_item("disturbance", c.disturbance.repr())?;
        d.set_item("measurement_noise_position", c.measurement_noise.position)?;
        d.set_item("measurement_noise_velocity", c.measurement_noise.velocity)?;
        d.set_item("measurement_noise_seed", c.measurement_noise.seed)?;
        Ok(d)
    }
    /// (n,) times on the plant's clock, s: `t0` plus the time from the run's start, so
    /// chained runs of one plant continue (metrics' times, `failure_time` and
    /// `metrics_window` are from the run's start, `t - t0`).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        cached(py, &self.arrays.t, || {
            let t0 = self.r.t0;
            let t: Vec<f64> = self.r.log.t.iter().map(|t| t0 + t).collect();
            array1(py, &t)
        })
    }
    /// The plant's clock at the start of the run, s.
    #[getter]
    fn t0(&self) -> f64 {
        self.r.t0
    }
    /// (n, n1) joints of robot 1, rad (true state).
    #[getter]
    fn q1<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.q1, || {
            self.columns_of(py, &self.r.log.q, 0..self.n1)
        })
    }
    /// (n, n2) joints of robot 2, rad.
    #[getter]
    fn q2<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.q2, || {
            self.columns_of(py, &self.r.log.q, self.n1..self.n())
        })
    }
    /// (n, n1) joint rates of robot 1, rad/s.
    #[getter]
    fn qd1<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.qd1, || {
            self.columns_of(py, &self.r.log.qd, 0..self.n1)
        })
    }
    /// (n, n2) joint rates of robot 2, rad/s.
    #[getter]
    fn qd2<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.qd2, || {
            self.columns_of(py, &self.r.log.qd, self.n1..self.n())
        })
    }
    /// Names of the columns of the log `field` ("x0": x..yaw; "xi", "xi_d",
    /// "error_history", "tau_bar": the free coordinates; "tau", "tau_applied":
    /// "robot1 joint 1" ... "robot2 joint 5"; "q1", "qd1", "q2", "qd2"; "estimates";
    /// "diagnostics"); [] for the 1-D logs (t, squeeze, violation, kinetic, potential).
    fn columns(&self, field: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
        let field: String = field
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("field: expected the name of a log (a str), got {}", field.get_type().name().map(|n| n.to_string()).unwrap_or_default())))?;
        let field = field.as_str();
        self.column_names(field).ok_or_else(|| {
            PyValueError::new_err(format!(
                "field: unknown log {field:?}; known: {}, kinetic, potential",
                FIELDS.join(", ")
            ))
        })
    }
    /// Every log as one flat dict of 1-D arrays of equal length (the rows): "t",
    /// "squeeze", "violation", "kinetic", "potential", and "<field>[<column>]" for each
    /// column of the 2-D logs (e.g. "x0[z]", "tau[robot2 joint 3]", "q1[robot1 joint 2]"):
    /// `pandas.DataFrame(res.to_dict())` works as it is.
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let this = slf.get();
        let d = PyDict::new(py);
        let mut fields: Vec<&str> = FIELDS.to_vec();
        fields.extend(["kinetic", "potential"]);
        for field in fields {
            let value = slf.getattr(field)?;
            let names = this.column_names(field).unwrap_or_default();
            if names.is_empty() && field != "estimates" && field != "diagnostics" {
                // The cached logs are read-only and shared; the dict's columns are the
                // caller's to change.
                d.set_item(field, value.call_method0("copy")?)?;
                continue;
            }
            for (c, name) in names.iter().enumerate() {
                let col = value.get_item((pyo3::types::PySlice::full(py), c))?;
                d.set_item(format!("{field}[{name}]"), col.call_method0("copy")?)?;
            }
        }
        Ok(d)
    }
    /// `to_dict()` as a `pandas.DataFrame` indexed by `t` (pandas is optional: ImportError
    /// naming it if it is not installed).
    fn to_dataframe<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let pd = py.import("pandas").map_err(|_| {
            pyo3::exceptions::PyImportError::new_err("to_dataframe needs pandas (pip install pandas); to_dict() does not")
        })?;
        let d = Self::to_dict(slf)?;
        let df = pd.call_method1("DataFrame", (d,))?;
        df.call_method1("set_index", ("t",))
    }
    /// (n, 6) measured object pose [x y z roll pitch yaw].
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.x0, || {
            series(py, &self.r.log.x0)
        })
    }
    /// (n, 6) its rate.
    #[getter]
    fn x0_dot<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.x0_dot, || {
            series(py, &self.r.log.x0_dot)
        })
    }
    /// (n, k) measured free coordinates.
    #[getter]
    fn xi<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.xi, || {
            let x = &self.r.log.x0;
            let data: Vec<f64> = (0..x.rows()).flat_map(|r| self.r.free.iter().map(move |&i| x.row(r)[i])).collect();
            array2(py, x.rows(), self.r.free.len(), data)
        })
    }
    /// (n, k) desired free coordinates.
    #[getter]
    fn xi_d<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.xi_d, || {
            series(py, &self.r.log.xi_d)
        })
    }
    /// (n, k) tracking error xi - xi_d.
    #[getter]
    fn error_history<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.error_history, || {
            let (x, d) = (&self.r.log.x0, &self.r.log.xi_d);
            let data: Vec<f64> = (0..x.rows())
                .flat_map(|r| self.r.free.iter().enumerate().map(move |(j, &i)| x.row(r)[i] - d.row(r)[j]))
                .collect();
            array2(py, x.rows(), self.r.free.len(), data)
        })
    }
    /// (n, N) commanded joint torques (held between control samples), N m.
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.tau, || {
            series(py, &self.r.log.tau)
        })
    }
    /// (n, N) torques the plant received (with the disturbance), N m.
    #[getter]
    fn tau_applied<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.tau_applied, || {
            series(py, &self.r.log.tau_applied)
        })
    }
    /// (n, k) generalised object force of the law.
    #[getter]
    fn tau_bar<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.tau_bar, || {
            series(py, &self.r.log.tau_bar)
        })
    }
    /// (n, m) adaptive estimates (m = 0 for static laws): each row's those its torques
    /// were computed from, so row 0 holds the initial estimates and a sample's update
    /// shows in the next sample's row (the controller keeps the last update).
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.estimates, || {
            // One row per log row even with no columns (a static or Python law).
            let e = &self.r.log.estimates;
            array2(py, self.r.log.len(), e.width(), e.as_slice().to_vec())
        })
    }
    /// (n, m) the controller's per-sample diagnostics (m = 0 for laws without), columns
    /// named by `diagnostic_names`.
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.arrays.diagnostics, || {
            let d = &self.r.log.diagnostics;
            array2(py, self.r.log.len(), d.width(), d.as_slice().to_vec())
        })
    }
    /// Names of the columns of `diagnostics`.
    #[getter]
    fn diagnostic_names(&self) -> Vec<String> {
        self.r.diagnostic_names.clone()
    }
    /// (n,) squeeze force along the grasp line, N (positive: pressing the plate).
    #[getter]
    fn squeeze<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        cached(py, &self.arrays.squeeze, || {
            array1(py, &self.r.log.squeeze)
        })
    }
    /// (n,) grasp pose error of the plant (max of m and rad).
    #[getter]
    fn violation<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        cached(py, &self.arrays.violation, || {
            array1(py, &self.r.log.violation)
        })
    }
    /// (n,) kinetic energy, J.
    #[getter]
    fn kinetic<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        cached(py, &self.arrays.kinetic, || {
            array1(py, &self.r.log.kinetic)
        })
    }
    /// (n,) potential energy, J.
    #[getter]
    fn potential<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        cached(py, &self.arrays.potential, || {
            array1(py, &self.r.log.potential)
        })
    }
    /// dict over the run (errors at every control sample and at the end, true state):
    /// rms_error, max_error, final_error (k,) per free coordinate (m, rad); peak_tau
    /// (N,) N m, the largest |applied torque| over every plant step; peak_squeeze N, the
    /// largest |squeeze| over the logged rows; max_violation; samples (error samples);
    /// torque_variation (N,) sum of |tau_k - tau_(k-1)| over the control samples per
    /// second of the run, N m/s; torque_chatter (N,) sum of |tau_(k+1) - 2 tau_k +
    /// tau_(k-1)| per second, N m/s; settling_time (k,) s, the first time from which
    /// |xi - xi_d| stays below settling_tolerance (NaN if it never settles); and the hold
    /// phase (error samples with t >= hold_start, the trajectory's end time, 0 for a
    /// hold): hold_start s, hold_samples, hold_rms_error (k,), hold_max_error (k,),
    /// hold_torque_variation (N,), hold_torque_chatter (N,) (per second of the phase;
    /// NaN without a sample in it).
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.r.metrics;
        let d = PyDict::new(py);
        d.set_item("rms_error", array1(py, &m.rms_error))?;
        d.set_item("max_error", array1(py, &m.max_error))?;
        d.set_item("final_error", array1(py, &m.final_error))?;
        d.set_item("peak_tau", array1(py, &m.peak_tau))?;
        d.set_item("peak_squeeze", m.peak_squeeze)?;
        d.set_item("max_violation", m.max_violation)?;
        d.set_item("samples", m.samples)?;
        d.set_item("control_time", m.control_time)?;
        d.set_item("torque_variation", array1(py, &m.torque_variation))?;
        d.set_item("torque_chatter", array1(py, &m.torque_chatter))?;
        d.set_item("settling_time", array1(py, &m.settling_time))?;
        let h = &m.hold;
        d.set_item("hold_start", h.start)?;
        d.set_item("hold_samples", h.samples)?;
        d.set_item("hold_rms_error", array1(py, &h.rms_error))?;
        d.set_item("hold_max_error", array1(py, &h.max_error))?;
        d.set_item("hold_torque_variation", array1(py, &h.torque_variation))?;
        d.set_item("hold_torque_chatter", array1(py, &h.torque_chatter))?;
        Ok(d)
    }

    /// The keys of `metrics` except the hold block and `control_time` (a whole-run cost), over the logged rows with
    /// `start <= t <= stop` (s; `stop` defaults to the end of the run; times within
    /// 1 ns count as equal). Computed from the logs: torque differences are between
    /// consecutive logged rows (the closing row at t = T left out), i.e. at the log
    /// rate, which equals the control rate when log_period == control_period; per-second
    /// values are over `min(stop, T_end) - max(start, 0)`; peak_tau is over the logged
    /// applied torques; samples counts the rows. ValueError naming start or stop for an
    /// empty or inverted window.
    #[pyo3(signature = (start, stop = None))]
    fn metrics_window<'py>(&self, py: Python<'py>, start: &Bound<'py, PyAny>, stop: Option<Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        let start = real_arg(start, "start")?;
        let stop = opt_real(stop.as_ref(), "stop")?;
        let w: WindowMetrics = self.r.metrics_window(start, stop).py_err()?;
        let d = PyDict::new(py);
        d.set_item("rms_error", array1(py, &w.rms_error))?;
        d.set_item("max_error", array1(py, &w.max_error))?;
        d.set_item("final_error", array1(py, &w.final_error))?;
        d.set_item("peak_tau", array1(py, &w.peak_tau))?;
        d.set_item("peak_squeeze", w.peak_squeeze)?;
        d.set_item("max_violation", w.max_violation)?;
        d.set_item("samples", w.samples)?;
        d.set_item("torque_variation", array1(py, &w.torque_variation))?;
        d.set_item("torque_chatter", array1(py, &w.torque_chatter))?;
        d.set_item("settling_time", array1(py, &w.settling_time))?;
        Ok(d)
    }

    fn __len__(&self) -> usize {
        self.r.log.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "SimResult(controller={:?}, outcome={:?}, rows={}, steps={})",
            self.r.controller,
            self.outcome(),
            self.r.log.len(),
            self.r.steps
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimResult>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(scaled_system, m)?)?;
    Ok(())
}
