//! `coopctl.simulate`, `coopctl.Trajectory`, `coopctl.SimResult` and
//! `coopctl.scaled_system`: the closed-loop run from Python.
//!
//! `simulate` is a function, not a stateful class: a run is one call. It releases the
//! GIL in chunks of plant steps and checks for signals between them (Ctrl-C stops it),
//! so threads can run simulations in parallel.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::control::PyController;
use super::dual::{PyDualArm, PyPlant};
use super::{array1, array2, to_py, vec_arg, IntoPy};
use crate::closed_chain::COORDINATE_NAMES;
use crate::sim::{self, Disturbance, InertialScale, Outcome, Series, SimConfig, SimResult, Simulation};
use crate::trajectory::Trajectory;

type Arr1<'py> = Bound<'py, numpy::PyArray1<f64>>;
type Arr2<'py> = Bound<'py, numpy::PyArray2<f64>>;

/// Plant steps per GIL release: about 0.1 s of wall time at ~30 us per step, short
/// enough for Ctrl-C to feel immediate.
const CHUNK: usize = 4000;

/// A desired motion of the free object coordinates. Build it with `Trajectory.quintic`
/// or `Trajectory.hold`; `sample(t)` gives (xi_d, xi_d_dot, xi_d_ddot).
#[pyclass(name = "Trajectory", module = "coopctl", frozen)]
pub struct PyTrajectory {
    pub inner: Trajectory,
}

#[pymethods]
impl PyTrajectory {
    /// Rest-to-rest minimum-jerk motion over `duration` s, at rest before and after.
    /// Without `system`, `start` and `end` are free-coordinate vectors (k,); with it, they
    /// are full object poses x0 (6,) whose dependent coordinates must agree.
    #[staticmethod]
    #[pyo3(signature = (start, end, duration, *, system = None))]
    fn quintic(start: &Bound<'_, PyAny>, end: &Bound<'_, PyAny>, duration: f64, system: Option<PyRef<'_, PyDualArm>>) -> PyResult<Self> {
        let inner = match system {
            Some(s) => {
                let a = vec_arg(start, "start", 6)?;
                let b = vec_arg(end, "end", 6)?;
                Trajectory::quintic_between_poses(&s.model.free, &a, &b, duration)
            }
            None => {
                let a = free_vector(start, "start")?;
                let b = vec_arg(end, "end", a.len())?;
                Trajectory::quintic(&a, &b, duration)
            }
        }
        .py_err()?;
        Ok(PyTrajectory { inner })
    }

    /// Holding the free coordinates at `xi` (k,).
    #[staticmethod]
    fn hold(xi: &Bound<'_, PyAny>) -> PyResult<Self> {
        let x = free_vector(xi, "xi")?;
        Ok(PyTrajectory {
            inner: Trajectory::hold(&x).py_err()?,
        })
    }

    /// Number of coordinates k.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// (xi_d, xi_d_dot, xi_d_ddot) at time `t` s, each (k,).
    fn sample<'py>(&self, py: Python<'py>, t: f64) -> PyResult<(Arr1<'py>, Arr1<'py>, Arr1<'py>)> {
        let k = self.inner.len();
        let (mut a, mut b, mut c) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        self.inner.sample(t, &mut a, &mut b, &mut c).py_err()?;
        Ok((array1(py, &a), array1(py, &b), array1(py, &c)))
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            Trajectory::Quintic(q) => format!("Trajectory.quintic({:?}, {:?}, {})", q.start(), q.end(), q.duration()),
            Trajectory::Hold(x) => format!("Trajectory.hold({x:?})"),
        }
    }
}

/// A 1-D float vector of any length.
fn free_vector(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{what}: expected a 1-D sequence of floats")))?;
    vec_arg(obj, what, v.len())
}

fn disturbance_arg(obj: Option<Bound<'_, PyAny>>) -> PyResult<Disturbance> {
    let Some(o) = obj else {
        return Ok(Disturbance::None);
    };
    if o.is_none() {
        return Ok(Disturbance::None);
    }
    if let Ok(s) = o.extract::<String>() {
        return match s.as_str() {
            "paper" => Ok(Disturbance::PAPER),
            "none" => Ok(Disturbance::None),
            _ => Err(PyValueError::new_err(format!(
                "disturbance: expected None, 'none', 'paper' or an amplitude, got {s:?}"
            ))),
        };
    }
    if o.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyTypeError::new_err("disturbance: expected None, 'paper' or an amplitude (float), got a bool"));
    }
    match o.extract::<f64>() {
        Ok(a) if a.is_finite() => Ok(Disturbance::PaperSinusoid { amplitude: a }),
        Ok(a) => Err(PyValueError::new_err(format!("disturbance: the amplitude must be finite, got {a}"))),
        Err(_) => Err(PyTypeError::new_err("disturbance: expected None, 'paper' or an amplitude (float)")),
    }
}

/// Runs `controller` on `plant` along `trajectory` for `duration` s and returns a
/// `SimResult`. The plant is advanced in place (it ends where the run ends). Raises
/// ValueError for an invalid set-up; a run that fails (divergence, a singularity, a
/// non-finite torque) returns normally with `outcome == "failed"` and the logs up to
/// the failure (`SimResult.raise_if_failed()` turns it into the exception).
#[pyfunction]
#[pyo3(signature = (
    plant, controller, trajectory, *, duration, plant_step = 1e-3, control_period = 1e-3,
    disturbance = None, log_period = 1e-2, max_joint_speed = 50.0
))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    plant: &Bound<'_, PyPlant>,
    controller: &Bound<'_, PyController>,
    trajectory: &Bound<'_, PyTrajectory>,
    duration: f64,
    plant_step: f64,
    control_period: f64,
    disturbance: Option<Bound<'_, PyAny>>,
    log_period: f64,
    max_joint_speed: f64,
) -> PyResult<PySimResult> {
    let config = SimConfig {
        duration,
        plant_step,
        control_period,
        disturbance: disturbance_arg(disturbance)?,
        log_period,
        max_joint_speed,
    };
    let ctrl: &PyController = controller.get();
    let traj: &Trajectory = &trajectory.get().inner;
    let mut guard = plant
        .try_borrow_mut()
        .map_err(|_| PyValueError::new_err("plant: it is in use by another simulation or call"))?;
    let p = guard.plant_mut();
    if p.joint_count() != ctrl.joints || p.model.free.free.len() != ctrl.k {
        return Err(PyValueError::new_err(format!(
            "controller: built for a system of {} joints and {} free coordinates, the plant has {} and {}",
            ctrl.joints,
            ctrl.k,
            p.joint_count(),
            p.model.free.free.len()
        )));
    }
    let result = ctrl.with(|c| -> PyResult<SimResult> {
        let mut sim = Simulation::new(p, c, traj, &config).py_err()?;
        loop {
            let done = py.detach(|| sim.advance(p, c, traj, CHUNK));
            if done {
                break;
            }
            py.check_signals()?;
        }
        Ok(sim.finish(p, c, traj))
    })?;
    Ok(PySimResult { r: result })
}

/// The system with its payload's and links' masses and inertias (about the centres of
/// mass) scaled: a controller's uncertain belief of the plant. `payload_inertia`
/// defaults to `payload_mass`, `link_inertia` to `link_mass` (a uniformly denser or
/// lighter body). `payload_mass=0.8` on the paper system: the controller believes the
/// 0.25 kg plate is 0.2 kg.
#[pyfunction]
#[pyo3(signature = (system, *, payload_mass = 1.0, payload_inertia = None, link_mass = 1.0, link_inertia = None))]
fn scaled_system(
    system: PyRef<'_, PyDualArm>,
    payload_mass: f64,
    payload_inertia: Option<f64>,
    link_mass: f64,
    link_inertia: Option<f64>,
) -> PyResult<PyDualArm> {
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
    /// "completed" or "failed".
    #[getter]
    fn outcome(&self) -> &'static str {
        match self.r.outcome {
            Outcome::Completed => "completed",
            Outcome::Failed { .. } => "failed",
        }
    }
    /// The failure's message, or None.
    #[getter]
    fn error(&self) -> Option<String> {
        match &self.r.outcome {
            Outcome::Completed => None,
            Outcome::Failed { error, .. } => Some(error.to_string()),
        }
    }
    /// Time (s) of the failure, or None.
    #[getter]
    fn failure_time(&self) -> Option<f64> {
        match &self.r.outcome {
            Outcome::Completed => None,
            Outcome::Failed { t, .. } => Some(*t),
        }
    }
    /// Plant step of the failure, or None.
    #[getter]
    fn failure_step(&self) -> Option<usize> {
        match &self.r.outcome {
            Outcome::Completed => None,
            Outcome::Failed { step, .. } => Some(*step),
        }
    }
    /// Raises the failure's exception (a `coopctl.CoopctlError` subclass) if the run
    /// failed; returns None otherwise.
    fn raise_if_failed(&self) -> PyResult<()> {
        match &self.r.outcome {
            Outcome::Completed => Ok(()),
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
    /// max_joint_speed (s, rad/s) and disturbance_amplitude (0 without).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.r.config;
        let d = PyDict::new(py);
        d.set_item("duration", c.duration)?;
        d.set_item("plant_step", c.plant_step)?;
        d.set_item("control_period", c.control_period)?;
        d.set_item("log_period", c.log_period)?;
        d.set_item("max_joint_speed", c.max_joint_speed)?;
        let a = match c.disturbance {
            Disturbance::None => 0.0,
            Disturbance::PaperSinusoid { amplitude } => amplitude,
        };
        d.set_item("disturbance_amplitude", a)?;
        Ok(d)
    }
    /// (n,) times, s.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.r.log.t)
    }
    /// (n, 6) measured object pose [x y z roll pitch yaw].
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        series(py, &self.r.log.x0)
    }
    /// (n, 6) its rate.
    #[getter]
    fn x0_dot<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        series(py, &self.r.log.x0_dot)
    }
    /// (n, k) measured free coordinates.
    #[getter]
    fn xi<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        let x = &self.r.log.x0;
        let data: Vec<f64> = (0..x.rows()).flat_map(|r| self.r.free.iter().map(move |&i| x.row(r)[i])).collect();
        array2(py, x.rows(), self.r.free.len(), data)
    }
    /// (n, k) desired free coordinates.
    #[getter]
    fn xi_d<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        series(py, &self.r.log.xi_d)
    }
    /// (n, k) tracking error xi - xi_d.
    #[getter]
    fn error_history<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        let (x, d) = (&self.r.log.x0, &self.r.log.xi_d);
        let data: Vec<f64> = (0..x.rows())
            .flat_map(|r| self.r.free.iter().enumerate().map(move |(j, &i)| x.row(r)[i] - d.row(r)[j]))
            .collect();
        array2(py, x.rows(), self.r.free.len(), data)
    }
    /// (n, N) commanded joint torques (held between control samples), N m.
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        series(py, &self.r.log.tau)
    }
    /// (n, N) torques the plant received (with the disturbance), N m.
    #[getter]
    fn tau_applied<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        series(py, &self.r.log.tau_applied)
    }
    /// (n, k) generalised object force of the law.
    #[getter]
    fn tau_bar<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        series(py, &self.r.log.tau_bar)
    }
    /// (n, m) adaptive estimates (m = 0 for static laws).
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        series(py, &self.r.log.estimates)
    }
    /// (n,) squeeze force along the grasp line, N (positive: pressing the plate).
    #[getter]
    fn squeeze<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.r.log.squeeze)
    }
    /// (n,) grasp pose error of the plant (max of m and rad).
    #[getter]
    fn violation<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.r.log.violation)
    }
    /// (n,) kinetic energy, J.
    #[getter]
    fn kinetic<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.r.log.kinetic)
    }
    /// (n,) potential energy, J.
    #[getter]
    fn potential<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.r.log.potential)
    }
    /// dict: rms_error, max_error, final_error (k,) per free coordinate (m, rad);
    /// peak_tau (N,) N m; peak_squeeze N; max_violation; samples (error samples).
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
    m.add_class::<PyTrajectory>()?;
    m.add_class::<PySimResult>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(scaled_system, m)?)?;
    Ok(())
}
