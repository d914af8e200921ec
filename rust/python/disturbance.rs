//! `coopctl.Disturbance` and `coopctl.MeasurementNoise`: what a run applies to the
//! torques and to the measurement, from Python.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use super::{is_sequence, opt_real, real_arg, vec_arg, IntoPy};
use crate::sim::{Disturbance, JointValues, MeasurementNoise};

/// A torque disturbance: a sum of terms built with `Disturbance.paper`, `.sinusoid`,
/// `.step` and `.noise` and combined with `+`. Amplitudes in N m are one float for every
/// joint or one per joint torque (N). The plant receives
/// `prod(1 + a sin(pi t / T)) tau + sum of the additive terms` (T: the run's duration).
#[pyclass(name = "Disturbance", module = "coopctl", frozen, eq)]
#[derive(PartialEq)]
pub struct PyDisturbance {
    pub inner: Disturbance,
}

/// A float or a sequence of floats, per joint.
fn joint_values(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<JointValues> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyTypeError::new_err(format!("{what}: expected a float or one float per joint, got a bool")));
    }
    if !is_sequence(obj) {
        return Ok(JointValues::All(real_arg(obj, what)?));
    }
    // The length only: vec_arg reads and checks the entries (an extract to Vec<f64> here
    // would cast a complex array's entries, with numpy's warning, before it refused them).
    let n = obj
        .len()
        .map_err(|_| PyTypeError::new_err(format!("{what}: expected a float or a 1-D sequence of floats (one per joint)")))?;
    let v = vec_arg(obj, what, n)?;
    Ok(JointValues::from(v))
}

/// A non-negative integer seed.
fn seed_arg(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<u64> {
    if !super::is_integer(obj) {
        let name = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(PyTypeError::new_err(format!("{what}: expected an integer seed (an int or a numpy integer), got {name}")));
    }
    obj.call_method0("__index__")
        .and_then(|i| i.extract::<u64>())
        .map_err(|_| PyValueError::new_err(format!("{what}: must be an integer in [0, 2**64), got {obj}")))
}

#[pymethods]
impl PyDisturbance {
    /// No disturbance.
    #[staticmethod]
    fn none() -> Self {
        PyDisturbance { inner: Disturbance::None }
    }

    /// The paper's multiplicative disturbance: the plant receives
    /// `(1 + amplitude sin(pi t / T)) tau` (section 5; the paper's amplitude is 0.1).
    #[staticmethod]
    #[pyo3(signature = (amplitude = None))]
    #[pyo3(text_signature = "(amplitude=0.1)")]
    fn paper(amplitude: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let amplitude = opt_real(amplitude.as_ref(), "amplitude")?.unwrap_or(0.1);
        Ok(PyDisturbance {
            inner: Disturbance::paper(amplitude).py_err()?,
        })
    }

    /// Additive `amplitude sin(2 pi frequency t + phase)` N m on every joint (frequency
    /// in Hz >= 0, phase in rad; amplitude a float or one per joint).
    #[staticmethod]
    #[pyo3(signature = (amplitude, frequency, phase = None))]
    #[pyo3(text_signature = "(amplitude, frequency, phase=0.0)")]
    fn sinusoid(amplitude: &Bound<'_, PyAny>, frequency: &Bound<'_, PyAny>, phase: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let frequency = real_arg(frequency, "frequency")?;
        let phase = opt_real(phase.as_ref(), "phase")?.unwrap_or(0.0);
        let a = joint_values(amplitude, "amplitude")?;
        Ok(PyDisturbance {
            inner: Disturbance::sinusoid(a, frequency, phase).py_err()?,
        })
    }

    /// Additive `amplitude` N m (a float or one per joint) from `t = at` s on.
    #[staticmethod]
    fn step(amplitude: &Bound<'_, PyAny>, at: &Bound<'_, PyAny>) -> PyResult<Self> {
        let at = real_arg(at, "at")?;
        let a = joint_values(amplitude, "amplitude")?;
        Ok(PyDisturbance {
            inner: Disturbance::step(a, at).py_err()?,
        })
    }

    /// Additive band-limited Gaussian torque noise, independent per joint: an
    /// Ornstein-Uhlenbeck low-pass of white noise with corner `bandwidth` Hz and
    /// stationary standard deviation `std` N m (a float or one per joint), discretised
    /// exactly per plant step. Reproducible from `seed` (an int or a numpy integer; `None`
    /// is seed 0, the same noise every time: give each run of a Monte Carlo study its own
    /// seed); restarted every run.
    #[staticmethod]
    #[pyo3(signature = (std, bandwidth, seed = None))]
    fn noise(std: &Bound<'_, PyAny>, bandwidth: &Bound<'_, PyAny>, seed: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let bandwidth = real_arg(bandwidth, "bandwidth")?;
        let s = joint_values(std, "std")?;
        let seed = match seed {
            Some(o) => seed_arg(&o, "seed")?,
            None => 0,
        };
        Ok(PyDisturbance {
            inner: Disturbance::noise(s, bandwidth, seed).py_err()?,
        })
    }

    fn __add__(&self, other: &Bound<'_, PyAny>) -> PyResult<Self> {
        let o = other
            .cast::<PyDisturbance>()
            .map_err(|_| PyTypeError::new_err("Disturbance + x: x must be a Disturbance"))?;
        Ok(PyDisturbance {
            inner: self.inner.clone() + o.get().inner.clone(),
        })
    }

    /// `x + self`: another Disturbance's terms first; `0 + self` is `self`, so that
    /// `sum([d1, d2, ...])` works (it starts from 0).
    fn __radd__(&self, other: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(o) = other.cast::<PyDisturbance>() {
            return Ok(PyDisturbance {
                inner: o.get().inner.clone() + self.inner.clone(),
            });
        }
        if other.is_exact_instance_of::<pyo3::types::PyInt>() && other.extract::<i64>().ok() == Some(0) {
            return Ok(PyDisturbance { inner: self.inner.clone() });
        }
        Err(PyTypeError::new_err("x + Disturbance: x must be a Disturbance (or 0, where sum() starts)"))
    }

    /// Number of terms.
    fn __len__(&self) -> usize {
        self.inner.terms().len()
    }

    fn __repr__(&self) -> String {
        self.inner.repr()
    }
}

/// White Gaussian noise on everything the controller measures, drawn at every control
/// sample: standard deviation `position` (m or rad) on the plate pose x0 (all 6) and
/// the joints q1, q2; `velocity` (m/s or rad/s) on x0_dot, qd1, qd2. Reproducible from
/// `seed` (an int or a numpy integer; `None` is seed 0, the same noise every time: give
/// each run of a Monte Carlo study its own seed), restarted every run. Controllers see the noisy values; logs and metrics stay
/// on the true state.
#[pyclass(name = "MeasurementNoise", module = "coopctl", frozen, eq)]
#[derive(PartialEq)]
pub struct PyMeasurementNoise {
    pub inner: MeasurementNoise,
}

#[pymethods]
impl PyMeasurementNoise {
    #[new]
    #[pyo3(signature = (position = None, velocity = None, seed = None))]
    #[pyo3(text_signature = "(position=0.0, velocity=0.0, seed=None)")]
    fn new(position: Option<Bound<'_, PyAny>>, velocity: Option<Bound<'_, PyAny>>, seed: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let position = opt_real(position.as_ref(), "position")?.unwrap_or(0.0);
        let velocity = opt_real(velocity.as_ref(), "velocity")?.unwrap_or(0.0);
        let seed = match seed {
            Some(o) => seed_arg(&o, "seed")?,
            None => 0,
        };
        let inner = MeasurementNoise { position, velocity, seed };
        inner.validate().py_err()?;
        Ok(PyMeasurementNoise { inner })
    }
    /// Standard deviation on positions, m or rad.
    #[getter]
    fn position(&self) -> f64 {
        self.inner.position
    }
    /// Standard deviation on velocities, m/s or rad/s.
    #[getter]
    fn velocity(&self) -> f64 {
        self.inner.velocity
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }
    fn __repr__(&self) -> String {
        format!(
            "MeasurementNoise(position={:?}, velocity={:?}, seed={})",
            self.inner.position, self.inner.velocity, self.inner.seed
        )
    }
}

pub(super) fn disturbance_arg(obj: Option<Bound<'_, PyAny>>) -> PyResult<Disturbance> {
    let Some(o) = obj else {
        return Ok(Disturbance::None);
    };
    if o.is_none() {
        return Ok(Disturbance::None);
    }
    if let Ok(d) = o.cast::<PyDisturbance>() {
        return Ok(d.get().inner.clone());
    }
    if let Ok(s) = o.extract::<String>() {
        return match s.as_str() {
            "paper" => Ok(Disturbance::PAPER),
            "none" => Ok(Disturbance::None),
            _ => Err(PyValueError::new_err(format!(
                "disturbance: expected None, 'none', 'paper', an amplitude or a Disturbance, got {s:?}"
            ))),
        };
    }
    if o.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyTypeError::new_err(
            "disturbance: expected None, 'paper', an amplitude (float) or a Disturbance, got a bool",
        ));
    }
    match real_arg(&o, "disturbance") {
        Ok(a) if a.is_finite() => Ok(Disturbance::paper(a).py_err()?),
        Ok(a) => Err(PyValueError::new_err(format!("disturbance: the amplitude must be finite, got {a}"))),
        Err(_) => Err(PyTypeError::new_err(
            "disturbance: expected None, 'paper', an amplitude (float) or a Disturbance",
        )),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDisturbance>()?;
    m.add_class::<PyMeasurementNoise>()?;
    Ok(())
}
