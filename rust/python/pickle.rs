//! Pickling and copying: every model and result type reduces to
//! `coopctl._core._restore(bytes)` with its serialised form (`crate::codec`, the bytes
//! are stable across processes and machines of one format version), so `pickle`,
//! `copy.copy`, `copy.deepcopy`, `multiprocessing` and dask all work; `Plant.copy()`
//! branches a plant in place. Each class adds its own `#[pymethods]` block here
//! (`multiple-pymethods`), leaving the classes' files alone.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use super::arm::{PyArm, PyDh, PyLink};
use super::control::PyController;
use super::dual::{PyDualArm, PyPlant};
use super::payload::PyPayload;
use super::pylaw::{PyMeasurement, PyReference};
use super::disturbance::{PyDisturbance, PyMeasurementNoise};
use super::sim::PySimResult;
use super::trajectory::PyTrajectory;
use super::IntoPy;
use crate::codec::{self, Codec, Reader, Writer};
use crate::error::{Error, Result};
use crate::model::{DhJoint, Link};

fn corrupt(reason: String) -> Error {
    Error::InvalidArgument { what: "state", reason }
}

/// `(coopctl._core._restore, (bytes,))`: what `__reduce__` returns.
fn reduce<'py>(py: Python<'py>, bytes: Vec<u8>) -> PyResult<Bound<'py, PyTuple>> {
    let restore = py.import("coopctl._core")?.getattr("_restore")?;
    let args = PyTuple::new(py, [PyBytes::new(py, &bytes)])?;
    PyTuple::new(py, [restore, args.into_any()])
}

/// A header and custom fields written by `f` (types whose form is not one core `Codec`).
fn custom(tag: &str, f: impl FnOnce(&mut Writer) -> Result<()>) -> Result<Vec<u8>> {
    // A header with the empty core tag and this tag, then the fields.
    let mut bytes = codec::to_bytes(&Tagged(tag));
    let mut w = Writer::new();
    f(&mut w)?;
    bytes.extend_from_slice(&w.into_bytes());
    Ok(bytes)
}

/// Writes nothing: only its header is used, with the tag of the custom type.
struct Tagged<'a>(&'a str);

impl Codec for Tagged<'_> {
    const TAG: &'static str = "";
    fn encode(&self, w: &mut Writer) {
        w.str(self.0);
    }
    fn decode(_r: &mut Reader<'_>) -> Result<Self> {
        Err(corrupt("a header is not a value".into()))
    }
}

const CONTROLLER: &str = "Controller";
const SIM_RESULT: &str = "SimResult+n1";
const MEASUREMENT: &str = "Measurement";
const REFERENCE: &str = "Reference";

/// Rebuilds any coopctl object from `state`, the bytes its `__reduce__` returned
/// (ValueError naming `state` for bytes that are not such a form).
#[pyfunction]
#[pyo3(name = "_restore")]
pub fn restore(py: Python<'_>, state: &[u8]) -> PyResult<Py<PyAny>> {
    let (tag, r) = codec::read_header(state).py_err()?;
    // Custom forms carry an empty core tag followed by their own.
    let (tag, r) = if tag.is_empty() {
        let mut r = r;
        let t = r.string().py_err()?;
        (t, r)
    } else {
        (tag, r)
    };
    let obj: Py<PyAny> = match tag.as_str() {
        "DH" => {
            let j: DhJoint = codec::decode_rest(r, |r| r.get()).py_err()?;
            Py::new(py, PyDh { d: j.d, a: j.a, alpha: j.alpha, offset: j.offset })?.into_any()
        }
        "Link" => {
            let link: Link = codec::decode_rest(r, |r| r.get()).py_err()?;
            Py::new(py, PyLink { link })?.into_any()
        }
        "Arm" => Py::new(py, PyArm::from_model(codec::decode_rest(r, |r| r.get()).py_err()?))?.into_any(),
        "Payload" => Py::new(py, PyPayload { model: codec::decode_rest(r, |r| r.get()).py_err()? })?.into_any(),
        "DualArm" => Py::new(py, PyDualArm { model: codec::decode_rest(r, |r| r.get()).py_err()? })?.into_any(),
        "Plant" => Py::new(py, PyPlant::from_plant(codec::decode_rest(r, |r| r.get()).py_err()?))?.into_any(),
        "Trajectory" => Py::new(py, PyTrajectory { inner: codec::decode_rest(r, |r| r.get()).py_err()? })?.into_any(),
        "Disturbance" => Py::new(py, PyDisturbance { inner: codec::decode_rest(r, |r| r.get()).py_err()? })?.into_any(),
        "MeasurementNoise" => {
            Py::new(py, PyMeasurementNoise { inner: codec::decode_rest(r, |r| r.get()).py_err()? })?.into_any()
        }
        CONTROLLER => {
            let (law, k, joints) = codec::decode_rest(r, |r| {
                let k = r.usize()?;
                let joints = r.usize()?;
                let law = crate::control::codec::decode_controller(r)?;
                if law.tau_bar().len() != k {
                    return Err(corrupt(format!("controller: {k} free coordinates recorded, its model has {}", law.tau_bar().len())));
                }
                Ok((law, k, joints))
            })
            .py_err()?;
            Py::new(py, PyController::wrap(law, k, joints))?.into_any()
        }
        SIM_RESULT => {
            let (result, n1) = codec::decode_rest(r, |r| {
                let n1 = r.usize()?;
                let result: crate::sim::SimResult = r.get()?;
                if n1 > result.log.tau.width() {
                    return Err(corrupt(format!("result: {n1} joints of robot 1 of {}", result.log.tau.width())));
                }
                Ok((result, n1))
            })
            .py_err()?;
            Py::new(py, PySimResult::from_parts(result, n1))?.into_any()
        }
        MEASUREMENT => {
            let m = codec::decode_rest(r, |r| {
                let t = r.f64()?;
                let x0 = nalgebra::Vector6::from_row_slice(&r.f64s_len("x0", 6)?);
                let x0_dot = nalgebra::Vector6::from_row_slice(&r.f64s_len("x0_dot", 6)?);
                let q = r.f64s()?;
                let qd = r.f64s_len("qd", q.len())?;
                let n1 = r.usize()?;
                let free = r.usizes()?;
                if n1 > q.len() || free.iter().any(|&i| i >= 6) {
                    return Err(corrupt("measurement: inconsistent sizes".into()));
                }
                Ok(PyMeasurement { t, x0, x0_dot, q, qd, n1, free })
            })
            .py_err()?;
            Py::new(py, m)?.into_any()
        }
        REFERENCE => {
            let m = codec::decode_rest(r, |r| {
                let xi = r.f64s()?;
                let k = xi.len();
                Ok(PyReference { xi, xi_dot: r.f64s_len("xi_dot", k)?, xi_ddot: r.f64s_len("xi_ddot", k)? })
            })
            .py_err()?;
            Py::new(py, m)?.into_any()
        }
        o => return Err(corrupt(format!("unknown serialised type {o:?}"))).py_err(),
    };
    Ok(obj)
}

#[pymethods]
impl PyDh {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let j = DhJoint { offset: self.offset, d: self.d, a: self.a, alpha: self.alpha };
        reduce(py, codec::to_bytes(&j))
    }
}

#[pymethods]
impl PyLink {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        reduce(py, codec::to_bytes(&self.link))
    }
}

#[pymethods]
impl PyArm {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        reduce(py, codec::to_bytes(&self.model))
    }
}

#[pymethods]
impl PyPayload {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        reduce(py, codec::to_bytes(&self.model))
    }
}

#[pymethods]
impl PyDualArm {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        reduce(py, codec::to_bytes(&self.model))
    }
}

#[pymethods]
impl PyPlant {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let bytes = codec::to_bytes(&*self.lock()?);
        reduce(py, bytes)
    }

    /// An independent copy of the plant (state, step count, held torques, integrator):
    /// stepping either leaves the other alone, and both step bit for bit alike (a branch
    /// point, a checkpoint). `copy.copy`, `copy.deepcopy` and `pickle` give the same.
    fn copy(&self) -> PyResult<PyPlant> {
        Ok(PyPlant::from_plant(self.lock()?.clone()))
    }
}

#[pymethods]
impl PyController {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let (k, joints) = (self.k, self.joints);
        let bytes = self.with(|c| {
            custom(CONTROLLER, |w| {
                w.usize(k);
                w.usize(joints);
                c.encode(w)
            })
        })?
        .py_err()?;
        reduce(py, bytes)
    }

    /// An independent copy of the law with its current state (adaptive estimates, eps,
    /// bias, squeeze setting): the same as `pickle.loads(pickle.dumps(self))`.
    fn copy(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let r = self.__reduce__(py)?;
        let args = r.get_item(1)?;
        let bytes: Vec<u8> = args.get_item(0)?.extract()?;
        restore(py, &bytes)
    }
}

#[pymethods]
impl PyTrajectory {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        reduce(py, codec::to_bytes(&self.inner))
    }
}

#[pymethods]
impl PyDisturbance {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        reduce(py, codec::to_bytes(&self.inner))
    }
}

#[pymethods]
impl PyMeasurementNoise {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        reduce(py, codec::to_bytes(&self.inner))
    }
}

#[pymethods]
impl PySimResult {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let (result, n1) = self.parts();
        let bytes = custom(SIM_RESULT, |w| {
            w.usize(n1);
            w.put(result);
            Ok(())
        })
        .py_err()?;
        reduce(py, bytes)
    }
}

#[pymethods]
impl PyMeasurement {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let bytes = custom(MEASUREMENT, |w| {
            w.f64(self.t);
            w.f64s(self.x0.as_slice());
            w.f64s(self.x0_dot.as_slice());
            w.f64s(&self.q);
            w.f64s(&self.qd);
            w.usize(self.n1);
            w.usizes(&self.free);
            Ok(())
        })
        .py_err()?;
        reduce(py, bytes)
    }
}

#[pymethods]
impl PyReference {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let bytes = custom(REFERENCE, |w| {
            w.f64s(&self.xi);
            w.f64s(&self.xi_dot);
            w.f64s(&self.xi_ddot);
            Ok(())
        })
        .py_err()?;
        reduce(py, bytes)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(restore, m)?)?;
    Ok(())
}
