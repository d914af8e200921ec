//! Controllers written in Python: `coopctl.Measurement`, `coopctl.Reference` and the
//! adapter that runs a Python callable `controller(t, measurement, reference) -> (tau1,
//! tau2)` inside the native closed loop (`simulate`), at the control period with the
//! zero-order hold, the disturbance, the measurement noise, the logs and the metrics of
//! a built-in law.
//!
//! The adapter implements the core's [`Controller`] trait and calls the Python object
//! under the GIL at every control sample; everything else of the loop stays native.
//! A run with a Python controller therefore holds the GIL (it cannot release it between
//! samples); it still checks for signals between chunks of steps. A Python exception
//! raised by the callable stops the run and is re-raised by `simulate`, with the partial
//! result attached (`exc.result`, outcome "failed") and a note of the time; a Ctrl-C
//! inside the callable ends the run as "interrupted" (`KeyboardInterrupt` with
//! `exc.result`), as between samples.
//!
//! A controller object with state (an instance with `__call__`, or a bound method's
//! instance) runs one simulation at a time, as a built-in `Controller` does
//! ([`Claim`]): a second run on it meanwhile, from another thread, is a `BusyError`
//! before anything of it is touched (`reset()` included), never two runs interleaving
//! their calls on one state. A plain function is not claimed: what state it keeps (a
//! closure, a global) is its own.

use pyo3::exceptions::{PyTypeError, PyValueError};
use numpy::PyArrayMethods;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use super::{array1, to_py, vec_arg};
use crate::control::{Controller, Measurement, Reference};
use crate::error::Error;

type Arr1<'py> = Bound<'py, numpy::PyArray1<f64>>;

/// What a controller measures at one control sample (through the measurement noise, if
/// the run has any): the time `t` (s, from the run's start), the plate pose `x0`
/// `[x y z roll pitch yaw]` (6,) and its rate `x0_dot` (6,), the free coordinates `xi`
/// and their rates `xi_dot` (k,), and both arms' joints `q1`, `q2` and rates `qd1`,
/// `qd2` (rad, rad/s). No accelerations, no forces. Each attribute is a new numpy array.
/// Build one by hand with `Measurement(t, x0, x0_dot, q1, q2, qd1, qd2, free=...)` or
/// `Measurement.from_plant(plant)` (the plant's true state).
#[pyclass(name = "Measurement", module = "coopctl", frozen)]
pub struct PyMeasurement {
    pub t: f64,
    pub x0: nalgebra::Vector6<f64>,
    pub x0_dot: nalgebra::Vector6<f64>,
    /// (N) both arms, robot 1 first; `n1` of them robot 1's.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub n1: usize,
    pub free: Vec<usize>,
}

impl PyMeasurement {
    pub fn from_core(m: &Measurement<'_>, free: &[usize]) -> PyMeasurement {
        let n1 = m.q[0].len();
        let mut q = Vec::with_capacity(n1 + m.q[1].len());
        q.extend_from_slice(m.q[0]);
        q.extend_from_slice(m.q[1]);
        let mut qd = Vec::with_capacity(q.len());
        qd.extend_from_slice(m.qd[0]);
        qd.extend_from_slice(m.qd[1]);
        PyMeasurement {
            t: m.t,
            x0: *m.x0,
            x0_dot: *m.x0_dot,
            q,
            qd,
            n1,
            free: free.to_vec(),
        }
    }

    /// The core's view of this measurement.
    pub fn as_core(&self) -> Measurement<'_> {
        Measurement {
            t: self.t,
            x0: &self.x0,
            x0_dot: &self.x0_dot,
            q: [&self.q[..self.n1], &self.q[self.n1..]],
            qd: [&self.qd[..self.n1], &self.qd[self.n1..]],
        }
    }
}

fn index_list(obj: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    // Negative or non-integer entries are not indices at all: a ValueError for a
    // negative one (the type is right, the value is not), a TypeError otherwise. A bool
    // would be read as 0 or 1.
    if let Some(at) = super::bool_entry(obj, 0)? {
        return Err(PyTypeError::new_err(format!("free{at}: expected an index into x0 (0..5), got a bool")));
    }
    let v: Vec<i64> = obj
        .extract()
        .map_err(|_| PyTypeError::new_err("free: expected a sequence of indices into x0 (0..5)"))?;
    if let Some(i) = v.iter().find(|&&i| !(0..=5).contains(&i)) {
        return Err(PyValueError::new_err(format!("free: index {i} is not an index into x0 (0..5)")));
    }
    let v: Vec<usize> = v.into_iter().map(|i| i as usize).collect();
    if v.is_empty() {
        return Err(PyValueError::new_err("free: at least one free coordinate is needed"));
    }
    if let Some((k, i)) = v.iter().enumerate().find(|(k, i)| v[..*k].contains(i)) {
        return Err(PyValueError::new_err(format!("free: index {i} is given twice (at {k} and before); the free coordinates are distinct")));
    }
    Ok(v)
}

fn any_vector(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Vec<f64>> {
    let n = obj.len().map_err(|_| PyTypeError::new_err(format!("{what}: expected a 1-D array of floats")))?;
    vec_arg(obj, what, n)
}

#[pymethods]
impl PyMeasurement {
    /// `free` are the indices of the free coordinates in x0 (`system.free_indices`; by
    /// default those of the paper pair, `[0, 2, 3, 4]`).
    #[new]
    #[pyo3(signature = (t, x0, x0_dot, q1, q2, qd1, qd2, *, free = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        t: &Bound<'_, PyAny>,
        x0: &Bound<'_, PyAny>,
        x0_dot: &Bound<'_, PyAny>,
        q1: &Bound<'_, PyAny>,
        q2: &Bound<'_, PyAny>,
        qd1: &Bound<'_, PyAny>,
        qd2: &Bound<'_, PyAny>,
        free: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let t = super::real_arg(t, "t")?;
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t: must be finite, got {t}")));
        }
        let x0 = nalgebra::Vector6::from_row_slice(&vec_arg(x0, "x0", 6)?);
        let x0_dot = nalgebra::Vector6::from_row_slice(&vec_arg(x0_dot, "x0_dot", 6)?);
        let q1 = any_vector(q1, "q1")?;
        let n1 = q1.len();
        let q2 = any_vector(q2, "q2")?;
        let qd1 = vec_arg(qd1, "qd1", n1)?;
        let qd2 = vec_arg(qd2, "qd2", q2.len())?;
        let free = match free {
            Some(f) => index_list(&f)?,
            None => vec![0, 2, 3, 4],
        };
        Ok(PyMeasurement {
            t,
            x0,
            x0_dot,
            q: [q1, q2].concat(),
            qd: [qd1, qd2].concat(),
            n1,
            free,
        })
    }

    /// The plant's current true state as a measurement (t is the plant's clock).
    #[staticmethod]
    fn from_plant(plant: super::PlantArg<'_>) -> PyResult<Self> {
        let mut guard = plant.get().lock()?;
        let p: &mut crate::plant::Plant = &mut guard;
        let (x0, x0_dot) = p.object_state().map_err(to_py)?;
        Ok(PyMeasurement {
            t: p.state.t,
            x0,
            x0_dot,
            q: p.state.q.as_slice().to_vec(),
            qd: p.state.qd.as_slice().to_vec(),
            n1: p.model.arms[0].dof(),
            free: p.model.free.free.clone(),
        })
    }

    #[getter]
    fn t(&self) -> f64 {
        self.t
    }
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, self.x0.as_slice())
    }
    #[getter]
    fn x0_dot<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, self.x0_dot.as_slice())
    }
    /// (k,) measured free coordinates.
    #[getter]
    fn xi<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        let v: Vec<f64> = self.free.iter().map(|&i| self.x0[i]).collect();
        array1(py, &v)
    }
    /// (k,) their rates.
    #[getter]
    fn xi_dot<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        let v: Vec<f64> = self.free.iter().map(|&i| self.x0_dot[i]).collect();
        array1(py, &v)
    }
    #[getter]
    fn q1<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.q[..self.n1])
    }
    #[getter]
    fn q2<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.q[self.n1..])
    }
    #[getter]
    fn qd1<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.qd[..self.n1])
    }
    #[getter]
    fn qd2<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.qd[self.n1..])
    }
    /// Indices of the free coordinates in x0.
    #[getter]
    fn free_indices(&self) -> Vec<usize> {
        self.free.clone()
    }

    fn __repr__(&self) -> String {
        format!("Measurement(t={}, x0={:?})", self.t, self.x0.as_slice())
    }
}

/// The desired motion of the free coordinates at one control sample: `xi_d`,
/// `xi_d_dot`, `xi_d_ddot` (k,) each. `Reference(xi_d, xi_d_dot, xi_d_ddot)`.
#[pyclass(name = "Reference", module = "coopctl", frozen)]
pub struct PyReference {
    pub xi: Vec<f64>,
    pub xi_dot: Vec<f64>,
    pub xi_ddot: Vec<f64>,
}

impl PyReference {
    pub fn as_core(&self) -> Reference<'_> {
        Reference {
            xi: &self.xi,
            xi_dot: &self.xi_dot,
            xi_ddot: &self.xi_ddot,
        }
    }
}

#[pymethods]
impl PyReference {
    #[new]
    fn new(xi_d: &Bound<'_, PyAny>, xi_d_dot: &Bound<'_, PyAny>, xi_d_ddot: &Bound<'_, PyAny>) -> PyResult<Self> {
        let xi = any_vector(xi_d, "xi_d")?;
        let k = xi.len();
        Ok(PyReference {
            xi,
            xi_dot: vec_arg(xi_d_dot, "xi_d_dot", k)?,
            xi_ddot: vec_arg(xi_d_ddot, "xi_d_ddot", k)?,
        })
    }
    #[getter]
    fn xi_d<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.xi)
    }
    #[getter]
    fn xi_d_dot<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.xi_dot)
    }
    #[getter]
    fn xi_d_ddot<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &self.xi_ddot)
    }
    fn __repr__(&self) -> String {
        format!("Reference(xi_d={:?}, xi_d_dot={:?}, xi_d_ddot={:?})", self.xi, self.xi_dot, self.xi_ddot)
    }
}

/// Copies one torque vector of length `n` into `out`: a float64 numpy array is read
/// directly, anything else through the general array conversion (which names `what`).
fn read_torque(obj: &Bound<'_, PyAny>, what: &'static str, out: &mut [f64]) -> PyResult<()> {
    use pyo3::type_object::PyTypeInfo;
    // The fast path for an exact ndarray only: a subclass (a masked array) goes through
    // `vec_arg`'s checks, which refuse what they would misread.
    let exact = numpy::PyUntypedArray::is_exact_type_of(obj);
    if let Ok(a) = obj.cast::<numpy::PyArray1<f64>>().ok().filter(|_| exact).ok_or(()) {
        let ro = a.readonly();
        if let Ok(s) = ro.as_slice() {
            if s.len() == out.len() {
                out.copy_from_slice(s);
                return Ok(());
            }
        }
    }
    let v = vec_arg(obj, what, out.len())?;
    out.copy_from_slice(&v);
    Ok(())
}

/// Reads a controller's return value: `(tau1, tau2)` (or a list of two) or one vector
/// of all N torques.
pub fn read_torques(ret: &Bound<'_, PyAny>, n1: usize, tau: &mut [f64]) -> PyResult<()> {
    let pair = if let Ok(t) = ret.cast::<PyTuple>() {
        Some((t.len(), t.get_item(0).ok(), t.get_item(1).ok()))
    } else if let Ok(l) = ret.cast::<PyList>() {
        // A list of two sequences is a pair; a flat list of N floats is one vector.
        match l.get_item(0) {
            Ok(first) if first.len().is_ok() => Some((l.len(), Some(first), l.get_item(1).ok())),
            _ => None,
        }
    } else {
        None
    };
    match pair {
        Some((2, Some(a), Some(b))) => {
            let (t1, t2) = tau.split_at_mut(n1);
            read_torque(&a, "controller return value tau1", t1)?;
            read_torque(&b, "controller return value tau2", t2)
        }
        Some((len, _, _)) if len != tau.len() => Err(PyTypeError::new_err(format!(
            "controller return value: expected (tau1, tau2) or one array of {} torques, got a sequence of {len} items",
            tau.len()
        ))),
        _ => read_torque(ret, "controller return value", tau),
    }
}

/// The Python controller objects a run holds now, by address (`id()`): see [`Claim`].
static CLAIMED: std::sync::Mutex<Vec<usize>> = std::sync::Mutex::new(Vec::new());

/// A run's hold on the state of its Python controller, released when the run ends
/// (dropped, also on an error or a panic). The registry's lock is held only to add or
/// remove an address, never across a call into Python or a GIL release.
pub struct Claim(Option<usize>);

impl Claim {
    /// Claims the object whose state `function` carries: the instance of a bound method,
    /// else the object itself unless it is a plain function (Python or built-in), which
    /// is not claimed. A claimed object: `coopctl.BusyError`.
    pub fn take(function: &Bound<'_, PyAny>) -> PyResult<Claim> {
        let py = function.py();
        let types = py.import("types")?;
        let is = |name: &str| -> PyResult<bool> { function.is_instance(&types.getattr(name)?) };
        let holder = if is("MethodType")? {
            Some(function.getattr("__self__")?)
        } else if is("FunctionType")? || is("BuiltinFunctionType")? || is("BuiltinMethodType")? {
            None
        } else {
            Some(function.clone())
        };
        let Some(holder) = holder else { return Ok(Claim(None)) };
        let id = holder.as_ptr() as usize;
        let mut claimed = CLAIMED.lock().unwrap_or_else(|p| p.into_inner());
        if claimed.contains(&id) {
            return Err(super::to_py(Error::Busy { what: "controller (a Python controller object, which keeps its state between samples)" }));
        }
        claimed.push(id);
        Ok(Claim(Some(id)))
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        if let Some(id) = self.0 {
            let mut claimed = CLAIMED.lock().unwrap_or_else(|p| p.into_inner());
            claimed.retain(|&c| c != id);
        }
    }
}

/// The core [`Controller`] that calls a Python object at every control sample.
pub struct CallableLaw {
    pub function: Py<PyAny>,
    pub free: Vec<usize>,
    pub n1: usize,
    /// The exception the callable raised, for `simulate` to re-raise.
    pub raised: Option<PyErr>,
    empty: Vec<f64>,
}

impl CallableLaw {
    pub fn new(function: Py<PyAny>, free: Vec<usize>, n1: usize) -> CallableLaw {
        CallableLaw {
            function,
            free,
            n1,
            raised: None,
            empty: Vec::new(),
        }
    }
}

/// "`who` raised <type>: <message>" (no colon for an empty message): how a run's error
/// names a Python exception (what a batch's failed run reports).
pub fn raised_text(py: Python<'_>, e: &PyErr, who: &str) -> String {
    let kind = e.get_type(py).name().map(|n| n.to_string()).unwrap_or_else(|_| "an exception".into());
    let text = e.value(py).str().map(|s| s.to_string()).unwrap_or_default();
    if text.is_empty() { format!("{who} raised {kind}") } else { format!("{who} raised {kind}: {text}") }
}

impl Controller for CallableLaw {
    fn name(&self) -> &'static str {
        "python"
    }

    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, _dt: f64, tau: &mut [f64]) -> crate::Result<()> {
        let outcome = Python::attach(|py| -> PyResult<()> {
            let m = Bound::new(py, PyMeasurement::from_core(meas, &self.free))?;
            let r = Bound::new(
                py,
                PyReference {
                    xi: reference.xi.to_vec(),
                    xi_dot: reference.xi_dot.to_vec(),
                    xi_ddot: reference.xi_ddot.to_vec(),
                },
            )?;
            let ret = self.function.bind(py).call1((meas.t, m, r))?;
            read_torques(&ret, self.n1, tau)
        });
        match outcome {
            Ok(()) => Ok(()),
            Err(e) => {
                // The run's error names the exception (what a batch's failed run reports).
                let reason = Python::attach(|py| raised_text(py, &e, "the Python controller"));
                self.raised = Some(e);
                // The run's loop sets the step; the sample's time is the measurement's.
                Err(Error::ControllerFailed { t: meas.t, step: 0, detail: reason })
            }
        }
    }

    fn tau_bar(&self) -> &[f64] {
        &self.empty
    }
}

/// Benchmark hook (`benches/edge.py`), not part of the API: the mean seconds per sample
/// that the adapter of `simulate` takes over `calls` samples of the paper system's sizes
/// (5 + 5 joints, free coordinates `[0, 2, 3, 4]`) at a fixed state: the measurement and
/// the reference built, `function(t, measurement, reference)` called, its torques read.
/// The callable's own time is included; subtracting the same call made from Python
/// leaves the edge. An exception the callable raises is re-raised.
#[pyfunction]
fn _callable_edge(function: Bound<'_, PyAny>, calls: &Bound<'_, PyAny>) -> PyResult<f64> {
    let calls = super::count_arg(calls, "calls")?.max(1);
    let x0 = nalgebra::Vector6::new(0.12, 0.0, 0.2, 0.15, 0.0, 0.0);
    let x0_dot = nalgebra::Vector6::new(0.01, 0.0, -0.02, 0.03, 0.0, 0.0);
    let (q, qd) = ([0.1, -0.4, 0.8, 0.3, -0.2], [0.05, 0.1, -0.1, 0.02, 0.0]);
    let meas = Measurement {
        t: 0.5,
        x0: &x0,
        x0_dot: &x0_dot,
        q: [&q, &q],
        qd: [&qd, &qd],
    };
    let xi = [0.12, 0.2, 0.15, 0.0];
    let reference = Reference {
        xi: &xi,
        xi_dot: &xi,
        xi_ddot: &xi,
    };
    let mut law = CallableLaw::new(function.unbind(), vec![0, 2, 3, 4], q.len());
    let mut tau = [0.0; 10];
    let start = std::time::Instant::now();
    for _ in 0..calls {
        if let Err(e) = law.compute(&meas, &reference, 1e-3, &mut tau) {
            return Err(law.raised.take().unwrap_or_else(|| to_py(e)));
        }
    }
    Ok(start.elapsed().as_secs_f64() / calls as f64)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_callable_edge, m)?)?;
    m.add_class::<PyMeasurement>()?;
    m.add_class::<PyReference>()?;
    Ok(())
}
