//! `coopctl.Arm`, `coopctl.DH`, `coopctl.Link`: one serial arm and its kinematics.

use std::sync::Mutex;

use pyo3::prelude::*;

use super::{array1, array2, matrix_array, pose_arg, pose_array, pose_rows, vec_arg, Floats, IntoPy};
use crate::kinematics::{self, ArmData};
use crate::model::{ArmModel, ArmSpec, DhJoint, JointLimit, Link};
use crate::spatial::{Mat3, Pose, Vec3};

/// One standard DH row: `T = Rz(q + offset) Tz(d) Tx(a) Rx(alpha)`; m and rad.
#[pyclass(name = "DH", module = "coopctl", frozen, get_all)]
#[derive(Clone)]
pub struct PyDh {
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    pub offset: f64,
}

#[pymethods]
impl PyDh {
    #[new]
    #[pyo3(signature = (*, d, a, alpha, offset = None))]
    #[pyo3(text_signature = "(*, d, a, alpha, offset=0.0)")]
    fn new(d: &Bound<'_, PyAny>, a: &Bound<'_, PyAny>, alpha: &Bound<'_, PyAny>, offset: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let row = PyDh {
            d: super::real_arg(d, "d")?,
            a: super::real_arg(a, "a")?,
            alpha: super::real_arg(alpha, "alpha")?,
            offset: super::opt_real(offset.as_ref(), "offset")?.unwrap_or(0.0),
        };
        // The rule `Arm` applies (one home), at the row that breaks it.
        crate::model::arm::check_dh_row(row.d, row.a, row.alpha, row.offset)
            .map_err(|(field, reason)| pyo3::exceptions::PyValueError::new_err(format!("DH: {field}: {reason}")))?;
        Ok(row)
    }

    fn __repr__(&self) -> String {
        use crate::error::Num;
        format!("DH(d={}, a={}, alpha={}, offset={})", Num(self.d), Num(self.a), Num(self.alpha), Num(self.offset))
    }
}

/// Inertial data of one link in its DH frame: mass (kg), centre of mass (m) and the
/// 3x3 inertia about the centre of mass (kg m^2).
#[pyclass(name = "Link", module = "coopctl", frozen)]
#[derive(Clone)]
pub struct PyLink {
    pub link: Link,
}

#[pymethods]
impl PyLink {
    #[new]
    #[pyo3(signature = (*, mass, com, inertia))]
    fn new(mass: &Bound<'_, PyAny>, com: &Bound<'_, PyAny>, inertia: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mass = super::real_arg(mass, "mass")?;
        let c = vec_arg(com, "com", 3)?;
        let i = super::array_arg(inertia, "inertia", &[3, 3])?;
        let link = Link {
            mass,
            com: Vec3::from_row_slice(&c),
            inertia: Mat3::from_row_slice(&i),
        };
        // The checks `Arm` and `Payload` apply (one home), where the link is made.
        crate::model::arm::check_rigid_body(link.mass, &link.com, &link.inertia)
            .map_err(|(field, reason)| pyo3::exceptions::PyValueError::new_err(format!("Link: {field}: {reason}")))?;
        Ok(PyLink { link })
    }

    #[getter]
    fn mass(&self) -> f64 {
        self.link.mass
    }

    #[getter]
    fn com<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.link.com.as_slice())
    }

    #[getter]
    fn inertia<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        array2(py, 3, 3, self.link.inertia.transpose().as_slice().to_vec())
    }
}

/// A validated serial arm of revolute joints with its own reusable workspace.
///
/// `Arm(*, dh, links, base=None, limits=None, name='arm')` builds one from its DH rows
/// (`DH`, one per joint) and links (`Link`, one per joint, in the DH frames); `base` is
/// its base pose in the world (a (4, 4) transform; identity by
/// default), `limits` one `(lower, upper)` pair of joint limits (rad) per joint or None.
/// Every field is validated. `Arm.paper()` and `Arm.puma560()` are the presets.
#[pyclass(name = "Arm", module = "coopctl", frozen)]
pub struct PyArm {
    pub model: ArmModel,
    pub data: Mutex<ArmData>,
}

impl PyArm {
    pub fn from_model(model: ArmModel) -> PyArm {
        let data = Mutex::new(ArmData::new(&model));
        PyArm { model, data }
    }

    /// Runs `f` on this arm's workspace (a poisoned lock is recovered: the workspace
    /// holds no invariant across calls). The lock is only tried: if another thread holds
    /// it, `f` gets a fresh workspace of its own, so a call never waits (and can never
    /// deadlock against the GIL).
    pub fn with_data<R>(&self, f: impl FnOnce(&ArmModel, &mut ArmData) -> R) -> R {
        match self.data.try_lock() {
            Ok(mut g) => f(&self.model, &mut g),
            Err(std::sync::TryLockError::Poisoned(p)) => f(&self.model, &mut p.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => f(&self.model, &mut ArmData::new(&self.model)),
        }
    }

    /// [`with_data`](Self::with_data) under [`guarded`](super::guarded): a panic (a bug)
    /// is a `coopctl.InternalError` naming `during`, never a `PanicException`.
    pub fn guarded_data<R>(&self, during: &'static str, f: impl FnOnce(&ArmModel, &mut ArmData) -> R) -> PyResult<R> {
        super::guarded(during, || Ok(self.with_data(f)))
    }

    /// A joint vector of this arm (n,), read without allocating (see `floats_arg`).
    pub fn q_arg(&self, obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Floats> {
        super::floats_arg(obj, what, &[self.model.dof()])
    }
}

#[pymethods]
impl PyArm {
    // (The constructor's arguments are described in the class's doc, which pyo3 shows.)
    #[new]
    #[pyo3(signature = (*, dh, links, base = None, limits = None, name = None))]
    #[pyo3(text_signature = "(*, dh, links, base=None, limits=None, name='arm')")]
    fn new(
        dh: &Bound<'_, PyAny>,
        links: &Bound<'_, PyAny>,
        base: Option<&Bound<'_, PyAny>>,
        limits: Option<Bound<'_, PyAny>>,
        name: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let limits = match limits.filter(|l| !l.is_none()) {
            None => None,
            Some(l) => Some(limit_pairs(&l)?),
        };
        let name = super::opt_str(name.as_ref(), "name")?.unwrap_or_else(|| "arm".into());
        let dh: Vec<PyRef<'_, PyDh>> = object_list(dh, "dh", "coopctl.DH")?;
        let links: Vec<PyRef<'_, PyLink>> = object_list(links, "links", "coopctl.Link")?;
        let base = match base {
            Some(b) => pose_arg(b, "base")?,
            None => Pose::identity(),
        };
        let spec = ArmSpec {
            name,
            joints: dh
                .iter()
                .map(|r| DhJoint {
                    offset: r.offset,
                    d: r.d,
                    a: r.a,
                    alpha: r.alpha,
                })
                .collect(),
            links: links.iter().map(|l| l.link).collect(),
            limits: limits.map(|l| {
                l.into_iter()
                    .map(|(lower, upper)| JointLimit { lower, upper })
                    .collect()
            }),
            base,
        };
        Ok(PyArm::from_model(ArmModel::new(spec).py_err()?))
    }

    /// The paper's RRRRR arm (Tables 1 and 2, DESIGN.md §3.3), base at the world origin.
    #[staticmethod]
    fn paper() -> Self {
        PyArm::from_model(ArmModel::paper())
    }

    /// A PUMA-560-like 6-DOF arm (Corke's standard-DH table), base at the world origin.
    #[staticmethod]
    fn puma560() -> Self {
        PyArm::from_model(ArmModel::puma560())
    }

    /// The same arm with its base at `base` (4x4, in the world).
    fn with_base(&self, base: &Bound<'_, PyAny>) -> PyResult<Self> {
        let b = pose_arg(base, "base")?;
        Ok(PyArm::from_model(self.model.with_base(b).py_err()?))
    }

    #[getter]
    fn name(&self) -> String {
        self.model.name.clone()
    }

    /// Number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// Gravity along world -z the arm's dynamics apply, m/s^2: 9.81 for an arm built
    /// here, the system's value for one read from `DualArm.arms` (`gravity(q)` is the
    /// gravity torque).
    #[getter]
    fn gravity_acceleration(&self) -> f64 {
        self.model.gravity()
    }

    /// Base pose in the world, (4, 4).
    #[getter]
    fn base<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        array2(py, 4, 4, pose_rows(&self.model.base))
    }

    /// DH rows.
    #[getter]
    fn dh(&self) -> Vec<PyDh> {
        self.model
            .joints
            .iter()
            .map(|j| PyDh {
                d: j.d,
                a: j.a,
                alpha: j.alpha,
                offset: j.offset,
            })
            .collect()
    }

    /// Links.
    #[getter]
    fn links(&self) -> Vec<PyLink> {
        self.model.links.iter().map(|l| PyLink { link: *l }).collect()
    }

    /// Joint limits as (lower, upper) pairs, or None.
    #[getter]
    fn limits(&self) -> Option<Vec<(f64, f64)>> {
        self.model
            .limits
            .as_ref()
            .map(|l| l.iter().map(|j| (j.lower, j.upper)).collect())
    }

    /// Tool pose (DH frame n) in the base frame, (4, 4).
    fn fk<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let q = self.q_arg(q, "q")?;
        self.guarded_data("Arm.fk", |m, d| {
            kinematics::forward_kinematics(m, d, &q);
            pose_array(py, d.tool())
        })
    }

    /// Every DH frame 0..n in the base frame, (n+1, 4, 4).
    fn frames<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        use numpy::IntoPyArray;
        let q = self.q_arg(q, "q")?;
        let n = self.model.dof();
        let rows: Vec<f64> = self.guarded_data("Arm.frames", |m, d| {
            kinematics::forward_kinematics(m, d, &q);
            d.frame.iter().flat_map(pose_rows).collect()
        })?;
        match numpy::ndarray::Array3::from_shape_vec((n + 1, 4, 4), rows) {
            Ok(a) => Ok(a.into_pyarray(py)),
            Err(e) => unreachable!("frames shape: {e}"),
        }
    }

    /// Geometric Jacobian in the base frame, (6, n), rows `[v of the tool origin; omega]`.
    fn jacobian<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let q = self.q_arg(q, "q")?;
        self.guarded_data("Arm.jacobian", |m, d| {
            kinematics::forward_kinematics(m, d, &q);
            kinematics::jacobian(m, d);
            matrix_array(py, &d.jacobian)
        })
    }

    /// Acceleration bias `Jdot qd` in the base frame, (6,).
    fn jacobian_dot_qd<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let q = self.q_arg(q, "q")?;
        let qd = self.q_arg(qd, "qd")?;
        self.guarded_data("Arm.jacobian_dot_qd", |m, d| {
            kinematics::forward_kinematics(m, d, &q);
            kinematics::jacobian_dot(m, d, &qd);
            array1(py, kinematics::jacobian_dot_qd(d, &qd).to_vector().as_slice())
        })
    }

    fn __repr__(&self) -> String {
        format!("Arm(name={:?}, dof={})", self.model.name, self.model.dof())
    }
}

/// A sequence of coopctl objects (`dh`, `links`), each checked: the message names the
/// argument and the index of the first entry that is not one.
fn object_list<'py, T: pyo3::PyClass>(obj: &Bound<'py, PyAny>, what: &str, kind: &str) -> PyResult<Vec<PyRef<'py, T>>> {
    if obj.is_instance_of::<pyo3::types::PyString>() || !super::is_sequence(obj) {
        let tname = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(pyo3::exceptions::PyTypeError::new_err(format!("{what}: expected a list of {kind}, got {tname}")));
    }
    let mut out = Vec::new();
    for (i, item) in obj.try_iter()?.enumerate() {
        let item = item?;
        match item.extract::<PyRef<'py, T>>() {
            Ok(r) => out.push(r),
            Err(_) => {
                let tname = item.get_type().name().map(|n| n.to_string()).unwrap_or_default();
                return Err(pyo3::exceptions::PyTypeError::new_err(format!("{what}[{i}]: expected a {kind}, got {tname}")));
            }
        }
    }
    Ok(out)
}

/// Joint limits: a sequence of (lower, upper) pairs of real numbers, rad; the message
/// names the entry that is not one.
fn limit_pairs(obj: &Bound<'_, PyAny>) -> PyResult<Vec<(f64, f64)>> {
    if obj.is_instance_of::<pyo3::types::PyString>() || !super::is_sequence(obj) {
        let tname = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(pyo3::exceptions::PyTypeError::new_err(format!("limits: expected a list of (lower, upper) pairs, got {tname}")));
    }
    let mut out = Vec::new();
    for (i, pair) in obj.try_iter()?.enumerate() {
        let pair = pair?;
        let items: Vec<Bound<'_, PyAny>> = if super::is_sequence(&pair) && !pair.is_instance_of::<pyo3::types::PyString>() {
            pair.try_iter()?.collect::<PyResult<_>>()?
        } else {
            Vec::new()
        };
        if items.len() != 2 {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!("limits[{i}]: expected a (lower, upper) pair")));
        }
        let lower = super::real_arg(&items[0], &format!("limits[{i}] lower"))?;
        let upper = super::real_arg(&items[1], &format!("limits[{i}] upper"))?;
        out.push((lower, upper));
    }
    Ok(out)
}
