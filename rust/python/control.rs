//! `coopctl.Controller`: the control laws, built from a dual-arm system (the
//! controller's own model, which may differ from the plant's).

use std::sync::Mutex;

use pyo3::prelude::*;

use super::dual::{PyDualArm, PyPlant};
use super::{array1, vec_arg, IntoPy};
use crate::control::{pd, Controller, Measurement, Pd, PdGains, Reference};

/// A control law with its own model and state. Build it with one of the constructors
/// (`Controller.pd`, ...); `compute` gives the joint torques for one sample.
#[pyclass(name = "Controller", module = "coopctl", frozen)]
pub struct PyController {
    pub inner: Mutex<Box<dyn Controller>>,
    pub k: usize,
    pub joints: usize,
}

impl PyController {
    pub fn wrap(c: Box<dyn Controller>, k: usize, joints: usize) -> PyController {
        PyController {
            inner: Mutex::new(c),
            k,
            joints,
        }
    }

    /// Runs `f` on the law (a poisoned lock is recovered: a failed sample leaves the
    /// law's own state consistent).
    pub fn with<R>(&self, f: impl FnOnce(&mut dyn Controller) -> R) -> R {
        let mut g = match self.inner.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        f(g.as_mut())
    }
}

/// Reads an optional per-coordinate gain vector (k), defaulting to `default`.
pub fn gains_arg(obj: Option<Bound<'_, PyAny>>, what: &'static str, default: &[f64]) -> PyResult<Vec<f64>> {
    match obj {
        None => Ok(default.to_vec()),
        Some(o) => {
            if let Ok(x) = o.extract::<f64>() {
                return Ok(vec![x; default.len()]);
            }
            vec_arg(&o, what, default.len())
        }
    }
}

#[pymethods]
impl PyController {
    /// PD with model gravity compensation, `tau_bar = -Kp e - Kd e_dot + G_bar`.
    /// Gains are scalars or one per free coordinate; by default 10 rad/s critically
    /// damped on the diagonal of the model's M_bar.
    #[staticmethod]
    #[pyo3(signature = (system, *, kp = None, kd = None, gravity_compensation = true))]
    fn pd(system: PyRef<'_, PyDualArm>, kp: Option<Bound<'_, PyAny>>, kd: Option<Bound<'_, PyAny>>, gravity_compensation: bool) -> PyResult<Self> {
        let model = system.model.clone();
        let mut gains = PdGains::default_for(&model).py_err()?;
        gains.kp = gains_arg(kp, "kp", &gains.kp)?;
        gains.kd = gains_arg(kd, "kd", &gains.kd)?;
        gains.gravity_compensation = if gravity_compensation {
            pd::GravityCompensation::Model
        } else {
            pd::GravityCompensation::None
        };
        let k = model.free.free.len();
        let n = model.joint_count();
        Ok(PyController::wrap(Box::new(Pd::new(model, gains).py_err()?), k, n))
    }

    /// Name of the law.
    #[getter]
    fn name(&self) -> &'static str {
        self.with(|c| c.name())
    }

    /// Adaptive estimates (parameters or bounds); empty for static laws.
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.with(|c| array1(py, c.estimates()))
    }

    /// Joint torques (tau1, tau2) for the plant's current measured state and the desired
    /// free-coordinate motion (each (k,)); `dt` is the control period in s.
    fn compute<'py>(
        &self,
        py: Python<'py>,
        plant: &Bound<'py, PyPlant>,
        xi_d: &Bound<'py, PyAny>,
        xi_d_dot: &Bound<'py, PyAny>,
        xi_d_ddot: &Bound<'py, PyAny>,
        dt: f64,
    ) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>)> {
        let xd = vec_arg(xi_d, "xi_d", self.k)?;
        let xdd = vec_arg(xi_d_dot, "xi_d_dot", self.k)?;
        let xddd = vec_arg(xi_d_ddot, "xi_d_ddot", self.k)?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!("dt: must be a positive finite period in s, got {dt}")));
        }
        let mut p = plant.borrow_mut();
        let plant = p.plant_mut();
        if plant.joint_count() != self.joints {
            return Err(pyo3::exceptions::PyValueError::new_err("plant: its system has another number of joints than the controller's"));
        }
        let (x0, x0_dot) = plant.object_state().py_err()?;
        let n1 = plant.model.arms[0].dof();
        let q = plant.state.q.as_slice();
        let qd = plant.state.qd.as_slice();
        let meas = Measurement {
            t: plant.state.t,
            x0: &x0,
            x0_dot: &x0_dot,
            q: [&q[..n1], &q[n1..]],
            qd: [&qd[..n1], &qd[n1..]],
        };
        let reference = Reference {
            xi: &xd,
            xi_dot: &xdd,
            xi_ddot: &xddd,
        };
        let mut tau = vec![0.0; self.joints];
        self.with(|c| c.compute(&meas, &reference, dt, &mut tau)).py_err()?;
        Ok((array1(py, &tau[..n1]), array1(py, &tau[n1..])))
    }

    fn __repr__(&self) -> String {
        format!("Controller({})", self.with(|c| c.name()))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    Ok(())
}
