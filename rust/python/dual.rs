//! `coopctl.DualArm`, `coopctl.ObjectModel` and `coopctl.Plant`: the closed chain.

use std::sync::Mutex;

use nalgebra::{DVector, Vector6};
use pyo3::prelude::*;

use super::arm::PyArm;
use super::payload::PyPayload;
use super::{array1, array2, pose_arg, pose_rows, vec_arg, IntoPy};
use crate::closed_chain::{self, DualArmData, DualArmModel, DualArmSpec};
use crate::object_model::{self, ObjectModelData};
use crate::plant::{self, Plant};

type Arr1<'py> = Bound<'py, numpy::PyArray1<f64>>;
type Arr2<'py> = Bound<'py, numpy::PyArray2<f64>>;

/// A pose given as a (4, 4) rigid transform or as `[x, y, z, roll, pitch, yaw]` (6,).
fn any_pose_arg(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<crate::spatial::Pose> {
    if obj.len().map(|n| n == 6).unwrap_or(false) {
        let v = vec_arg(obj, what, 6)?;
        return Ok(crate::system::pose_from_coordinates(&[v[0], v[1], v[2], v[3], v[4], v[5]]));
    }
    pose_arg(obj, what)
}

/// A 1-D array of any length (checked against the arm by the model).
fn free_len_vec(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Vec<f64>> {
    let n = obj
        .len()
        .map_err(|_| pyo3::exceptions::PyTypeError::new_err(format!("{what}: expected a 1-D array of joint angles")))?;
    vec_arg(obj, what, n)
}

fn col_major_to_rows(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

/// Two arms rigidly holding one payload. Immutable; validated at construction.
///
/// `DualArm(*, arms, payload, grasps, home, reference_pose)` builds a system from
/// `arms`, two `Arm`s (each with its base pose in the world), the `payload` (a
/// `Payload`) and:
///
/// - `grasps`: each tool frame (DH frame n, 4x4) in the object frame, a rigid grasp.
/// - `home`: one joint vector per arm, the *branch reference*. An arm generally
///   reaches a pose in several ways (elbow up or down, wrist flipped, base turned);
///   `joints`, `Plant` and the controllers' models take the inverse-kinematics
///   solution nearest `home` (numeric arms: the solution the solver reaches from
///   `home`). Choose it as a rough sketch of how the arm should hold the plate at
///   `reference_pose`, e.g. the joints of a solution you found with `Arm.ik` /
///   `Arm.ik_numeric`: within about 0.5 rad of it, away from joint singularities.
/// - `reference_pose`: an object pose `[x, y, z, roll, pitch, yaw]` both arms can
///   hold from their `home` branches, not singular. The free object coordinates are
///   computed there (null space of the system Jacobian, eq. 10), the controllers'
///   default gains are scaled by the model's inertia there, and workspaces start
///   there. Take the start of the motion you mean to simulate, or the middle of it.
///
/// `DualArm.paper(...)` builds the presets (`arm="paper"`, `"puma560"`) with these
/// chosen; read them back with `home` and `reference_pose`.
#[pyclass(name = "DualArm", module = "coopctl", frozen)]
pub struct PyDualArm {
    pub model: DualArmModel,
}

#[pymethods]
impl PyDualArm {
    // (pyo3 shows the class's doc for the constructor: its arguments are described there.)
    #[new]
    #[pyo3(signature = (*, arms, payload, grasps, home, reference_pose))]
    fn new(
        arms: &Bound<'_, PyAny>,
        payload: super::PayloadArg<'_>,
        grasps: &Bound<'_, PyAny>,
        home: &Bound<'_, PyAny>,
        reference_pose: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let arm = |a: Bound<'_, PyAny>, what: &str| -> PyResult<crate::model::ArmModel> {
            let name = a.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            a.cast::<PyArm>()
                .map(|a| a.borrow().model.clone())
                .map_err(|_| pyo3::exceptions::PyTypeError::new_err(format!("{what}: expected a coopctl.Arm, got {name}")))
        };
        let arms = super::two(arms, "arms")?;
        let (a1, a2) = (arm(arms.0, "arms[0]")?, arm(arms.1, "arms[1]")?);
        let (grasps, home) = (super::two(grasps, "grasps")?, super::two(home, "home")?);
        let h1 = vec_arg(&home.0, "home[0]", a1.dof())?;
        let h2 = vec_arg(&home.1, "home[1]", a2.dof())?;
        // A (4, 4) transform or [x, y, z, roll, pitch, yaw], as DualArm.paper takes them.
        let g1 = any_pose_arg(&grasps.0, "grasps[0]")?;
        let g2 = any_pose_arg(&grasps.1, "grasps[1]")?;
        let x0 = vec_arg(reference_pose, "reference_pose", 6)?;
        let spec = DualArmSpec {
            arms: [a1, a2],
            payload: payload.model.clone(),
            grasps: [g1, g2],
            home: [h1, h2],
            reference_pose: [x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]],
        };
        Ok(PyDualArm {
            model: super::guarded("DualArm", || DualArmModel::new(spec).py_err())?,
        })
    }

    /// A preset system; with no argument the paper's set-up (section 5; DESIGN.md §3.2
    /// for the grasps). `arm`: `"paper"` (robot 2 at (0.5, 0, 0) turned by pi, the
    /// 0.16 x 0.10 x 0.005 m, 0.25 kg plate held at its ends), `"puma560"` (two
    /// PUMA-560-like 6-DOF arms facing each other, robot 2 at (1.2, 0, 0) turned by pi,
    /// a 0.20 x 0.15 x 0.012 m, 1 kg plate held at its ends, reference pose
    /// `[0.6, 0, -0.15, 0, 0, 0]`: all six object coordinates free), or an `Arm` (a DH
    /// table; then `home` and `reference_pose` are required, bases (not the `Arm`'s own
    /// `base`: give `base1`, `base2`) and grasps default to
    /// the paper's). Every keyword replaces one part of the preset: `payload` (a
    /// `Payload`), or `plate_mass` (kg), `plate_size` ((3,) m: a uniform cuboid of the
    /// plate's mass, the preset's unless `plate_mass` is given; it sets the inertia
    /// only: the grasps stay the preset's unless `grasps` moves them) and
    /// `plate_inertia` ((3, 3) about the centre of mass, kg m^2); `base1`, `base2` (each
    /// robot's base in the world) and `grasps` (tool frames in the object frame), each
    /// pose a (4, 4) transform or `[x, y, z, roll, pitch, yaw]`; `home`, `reference_pose`
    /// as for `DualArm(...)`. `arm2` gives robot 2 another arm (a preset name or an
    /// `Arm`; by default robot 1's): two different arms need `home` and
    /// `reference_pose`, as an `Arm` does. Robots are named `robot1` and `robot2`.
    #[staticmethod]
    #[pyo3(signature = (*, arm = None, payload = None, plate_mass = None, plate_size = None, plate_inertia = None, base1 = None, base2 = None, grasps = None, home = None, reference_pose = None, arm2 = None))]
    #[allow(clippy::too_many_arguments)]
    fn paper(
        arm: Option<&Bound<'_, PyAny>>,
        payload: Option<super::PayloadArg<'_>>,
        plate_mass: Option<Bound<'_, PyAny>>,
        plate_size: Option<&Bound<'_, PyAny>>,
        plate_inertia: Option<&Bound<'_, PyAny>>,
        base1: Option<&Bound<'_, PyAny>>,
        base2: Option<&Bound<'_, PyAny>>,
        grasps: Option<Bound<'_, PyAny>>,
        home: Option<Bound<'_, PyAny>>,
        reference_pose: Option<&Bound<'_, PyAny>>,
        arm2: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        use crate::system::{ArmChoice, SystemOptions};
        let choice = |a: &Bound<'_, PyAny>, what: &str| -> PyResult<ArmChoice> {
            match a.cast::<PyArm>() {
                Ok(a) => Ok(ArmChoice::Custom(a.borrow().model.clone())),
                Err(_) => a.extract::<String>().map(ArmChoice::Preset).map_err(|_| {
                    pyo3::exceptions::PyTypeError::new_err(format!("{what}: expected a preset name ('paper', 'puma560') or a coopctl.Arm"))
                }),
            }
        };
        let arm = match arm {
            None => ArmChoice::Preset("paper".into()),
            Some(a) => choice(a, "arm")?,
        };
        let arm2 = arm2.filter(|a| !a.is_none()).map(|a| choice(a, "arm2")).transpose()?;
        let mut o = SystemOptions {
            arm,
            arm2,
            payload: payload.map(|p| p.model.clone()),
            plate_mass: super::opt_real(plate_mass.as_ref(), "plate_mass")?,
            ..Default::default()
        };
        if let Some(s) = plate_size {
            let v = vec_arg(s, "plate_size", 3)?;
            o.plate_size = Some([v[0], v[1], v[2]]);
        }
        if let Some(i) = plate_inertia {
            o.plate_inertia = Some(crate::spatial::Mat3::from_row_slice(&super::array_arg(i, "plate_inertia", &[3, 3])?));
        }
        o.bases = [base1.map(|b| any_pose_arg(b, "base1")).transpose()?, base2.map(|b| any_pose_arg(b, "base2")).transpose()?];
        if let Some((g1, g2)) = grasps.filter(|g| !g.is_none()).map(|g| super::two(&g, "grasps")).transpose()? {
            o.grasps = [Some(any_pose_arg(&g1, "grasps[0]")?), Some(any_pose_arg(&g2, "grasps[1]")?)];
        }
        if let Some((h1, h2)) = home.filter(|h| !h.is_none()).map(|h| super::two(&h, "home")).transpose()? {
            o.home = [Some(free_len_vec(&h1, "home[0]")?), Some(free_len_vec(&h2, "home[1]")?)];
        }
        if let Some(r) = reference_pose {
            let x = vec_arg(r, "reference_pose", 6)?;
            o.reference_pose = Some([x[0], x[1], x[2], x[3], x[4], x[5]]);
        }
        Ok(PyDualArm {
            model: super::guarded("DualArm.paper", || crate::system::build(&o).py_err())?,
        })
    }

    /// The branch references (home[0], home[1]): the joint vectors the IK solution of
    /// each arm is chosen nearest to (see `DualArm(...)`).
    #[getter]
    fn home<'py>(&self, py: Python<'py>) -> (Arr1<'py>, Arr1<'py>) {
        (array1(py, &self.model.home[0]), array1(py, &self.model.home[1]))
    }

    /// The same system under gravity `g` m/s^2 along world -z (0 switches it off).
    fn with_gravity(&self, g: &Bound<'_, PyAny>) -> PyResult<Self> {
        let g = super::real_arg(g, "g")?;
        Ok(PyDualArm {
            model: super::guarded("DualArm.with_gravity", || self.model.with_gravity(g).py_err())?,
        })
    }

    #[getter]
    fn gravity(&self) -> f64 {
        self.model.gravity()
    }

    /// The two arms.
    #[getter]
    fn arms(&self) -> (PyArm, PyArm) {
        (
            PyArm::from_model(self.model.arms[0].clone()),
            PyArm::from_model(self.model.arms[1].clone()),
        )
    }

    #[getter]
    fn payload(&self) -> PyPayload {
        PyPayload {
            model: self.model.payload.clone(),
        }
    }

    /// Tool frames in the object frame, two (4, 4).
    #[getter]
    fn grasps<'py>(&self, py: Python<'py>) -> (Arr2<'py>, Arr2<'py>) {
        (
            array2(py, 4, 4, pose_rows(&self.model.grasps[0])),
            array2(py, 4, 4, pose_rows(&self.model.grasps[1])),
        )
    }

    /// Names of the free object coordinates (computed), e.g. ['x', 'z', 'roll', 'pitch'].
    #[getter]
    fn free_coordinates(&self) -> Vec<&'static str> {
        self.model.free.names()
    }

    /// Indices into x0 of the free coordinates.
    #[getter]
    fn free_indices(&self) -> Vec<usize> {
        self.model.free.free.clone()
    }

    /// Whether the dependent object coordinates move with the free ones (at the
    /// reference pose): False for the paper pair (its y and yaw stay 0), True for a paper
    /// arm facing a PUMA (y sways with yaw). Paths and poses of such a pair are completed
    /// on the closed chain, not held at their dependent coordinates.
    #[getter]
    fn dependent_coordinates_move(&self) -> bool {
        self.model.dependent_coordinates_move()
    }

    /// Feasible reference pose the free coordinates were computed at, (6,).
    #[getter]
    fn reference_pose<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, self.model.reference_pose.as_slice())
    }

    /// Inertial parameters of every body, (10 n1 + 10 n2 + 10,): arm 1's links, arm 2's
    /// links, the payload, each `[m, m c, I about the frame origin]`.
    fn parameters<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        array1(py, &object_model::system_parameters(&self.model))
    }

    /// Both arms' joints for object pose `x0` (6,): the IK branch nearest `seeds`
    /// (q1, q2) or the model's home. Raises if an arm cannot take the pose.
    #[pyo3(signature = (x0, seeds = None))]
    fn joints<'py>(
        &self,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        seeds: Option<Bound<'py, PyAny>>,
    ) -> PyResult<(Arr1<'py>, Arr1<'py>)> {
        let x = Vector6::from_row_slice(&vec_arg(x0, "x0", 6)?);
        let s = match seeds.filter(|s| !s.is_none()).map(|s| super::two(&s, "seeds")).transpose()? {
            Some((s1, s2)) => Some((
                vec_arg(&s1, "seeds[0]", self.model.arms[0].dof())?,
                vec_arg(&s2, "seeds[1]", self.model.arms[1].dof())?,
            )),
            None => None,
        };
        let j = match &s {
            Some((a, b)) => self.model.joints(&x, Some([a.as_slice(), b.as_slice()])),
            None => self.model.joints(&x, None),
        }
        .py_err()?;
        Ok((array1(py, &j[0]), array1(py, &j[1])))
    }

    /// The system Jacobian J(x) of eq. (11), (12, n1 + n2 + 6), at joints q1, q2 and
    /// object pose x0 (columns: q1, q2, x0_dot).
    fn system_jacobian<'py>(
        &self,
        py: Python<'py>,
        q1: &Bound<'py, PyAny>,
        q2: &Bound<'py, PyAny>,
        x0: &Bound<'py, PyAny>,
    ) -> PyResult<Arr2<'py>> {
        let d = self.chain_at(q1, q2, x0)?;
        let j = &d.system_jacobian;
        Ok(array2(py, j.nrows(), j.ncols(), col_major_to_rows(j)))
    }

    /// Orthonormal basis (6, k) of the feasible object velocities at (q1, q2, x0),
    /// computed from the null space of the system Jacobian.
    fn feasible_velocities<'py>(
        &self,
        py: Python<'py>,
        q1: &Bound<'py, PyAny>,
        q2: &Bound<'py, PyAny>,
        x0: &Bound<'py, PyAny>,
    ) -> PyResult<Arr2<'py>> {
        let d = self.chain_at(q1, q2, x0)?;
        let b = closed_chain::feasible_object_velocities(&d).py_err()?;
        Ok(array2(py, b.nrows(), b.ncols(), col_major_to_rows(&b)))
    }

    /// The object-space model (eqs. 29-33 on the free coordinates) at `xi`, `xi_dot` (k).
    /// `seeds` (q1, q2) picks the branch the pose is completed on.
    #[pyo3(signature = (xi, xi_dot, seeds = None))]
    fn object_model(
        &self,
        xi: &Bound<'_, PyAny>,
        xi_dot: &Bound<'_, PyAny>,
        seeds: Option<Bound<'_, PyAny>>,
    ) -> PyResult<PyObjectModel> {
        let k = self.model.free.free.len();
        let xi = vec_arg(xi, "xi", k)?;
        let xid = vec_arg(xi_dot, "xi_dot", k)?;
        let mut data = ObjectModelData::new(&self.model);
        if let Some((s1, s2)) = seeds.filter(|s| !s.is_none()).map(|s| super::two(&s, "seeds")).transpose()? {
            let a = vec_arg(&s1, "seeds[0]", self.model.arms[0].dof())?;
            let b = vec_arg(&s2, "seeds[1]", self.model.arms[1].dof())?;
            data.chain.q[0].copy_from_slice(&a);
            data.chain.q[1].copy_from_slice(&b);
        }
        super::guarded("DualArm.object_model", || object_model::object_model(&self.model, &mut data, &xi, &xid).py_err())?;
        Ok(PyObjectModel {
            data: Mutex::new(data),
            xi_dot: xid,
        })
    }

    /// The object-space model at a `Measurement` (what a Python controller receives):
    /// at its free coordinates and rates, the pose completed from its x0 and joints,
    /// exactly as a built-in law evaluates its own model at a sample.
    fn object_model_at(&self, measurement: super::MeasurementArg<'_>) -> PyResult<PyObjectModel> {
        let m: &super::pylaw::PyMeasurement = &measurement;
        let (n1, n2) = (self.model.arms[0].dof(), self.model.arms[1].dof());
        if m.n1 != n1 || m.q.len() != n1 + n2 || m.free != self.model.free.free {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "measurement: of a system with {} + {} joints and free indices {:?}, this one has {n1} + {n2} and {:?}",
                m.n1,
                m.q.len() - m.n1,
                m.free,
                self.model.free.free
            )));
        }
        let xi: Vec<f64> = m.free.iter().map(|&i| m.x0[i]).collect();
        let xid: Vec<f64> = m.free.iter().map(|&i| m.x0_dot[i]).collect();
        let mut data = ObjectModelData::new(&self.model);
        data.chain.q[0].copy_from_slice(&m.q[..n1]);
        data.chain.q[1].copy_from_slice(&m.q[n1..]);
        data.chain.x0 = m.x0;
        object_model::object_model(&self.model, &mut data, &xi, &xid).py_err()?;
        Ok(PyObjectModel {
            data: Mutex::new(data),
            xi_dot: xid,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "DualArm(arms=({}, {}), free_coordinates={:?})",
            self.model.arms[0].name,
            self.model.arms[1].name,
            self.model.free.names()
        )
    }
}

impl PyDualArm {
    fn chain_at(&self, q1: &Bound<'_, PyAny>, q2: &Bound<'_, PyAny>, x0: &Bound<'_, PyAny>) -> PyResult<DualArmData> {
        let q1 = vec_arg(q1, "q1", self.model.arms[0].dof())?;
        let q2 = vec_arg(q2, "q2", self.model.arms[1].dof())?;
        let x0 = vec_arg(x0, "x0", 6)?;
        let mut d = DualArmData::new(&self.model);
        d.q = [DVector::from_vec(q1), DVector::from_vec(q2)];
        d.x0 = Vector6::from_row_slice(&x0);
        closed_chain::system_jacobian(&self.model, &mut d);
        Ok(d)
    }
}

/// A snapshot of the object-space model at one state.
#[pyclass(name = "ObjectModel", module = "coopctl", frozen)]
pub struct PyObjectModel {
    data: Mutex<ObjectModelData>,
    xi_dot: Vec<f64>,
}

impl PyObjectModel {
    /// Runs `f` on the snapshot; the lock is only tried (`BusyError` if another thread
    /// holds it), so a call never waits for it with the GIL.
    fn with<R>(&self, f: impl FnOnce(&mut ObjectModelData) -> R) -> PyResult<R> {
        let mut g = super::try_lock(&self.data, "object model")?;
        Ok(f(&mut g))
    }

    /// The matrix `pick` chooses, copied out under the lock and made an array after it
    /// (numpy may release the GIL allocating it: no lock is held across that).
    fn matrix<'py>(&self, py: Python<'py>, pick: impl FnOnce(&ObjectModelData) -> &nalgebra::DMatrix<f64>) -> PyResult<Arr2<'py>> {
        let (r, c, rows) = self.with(|d| {
            let m = pick(d);
            (m.nrows(), m.ncols(), col_major_to_rows(m))
        })?;
        Ok(array2(py, r, c, rows))
    }

    /// The vector `pick` chooses, as [`PyObjectModel::matrix`] does.
    fn vector<'py>(&self, py: Python<'py>, pick: impl FnOnce(&ObjectModelData) -> &[f64]) -> PyResult<Arr1<'py>> {
        let v = self.with(|d| pick(d).to_vec())?;
        Ok(array1(py, &v))
    }
}

#[pymethods]
impl PyObjectModel {
    /// M_bar (k, k), eq. (29).
    #[getter]
    fn m_bar<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        self.matrix(py, |d| &d.m_bar)
    }
    /// C_bar (k, k), eq. (30) with the d/dt Gamma term.
    #[getter]
    fn c_bar<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        self.matrix(py, |d| &d.c_bar)
    }
    /// G_bar (k,), eq. (31).
    #[getter]
    fn g_bar<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        self.vector(py, |d| d.g_bar.as_slice())
    }
    /// Input map B (k, n1 + n2) from the joint torques to the generalised object force.
    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        self.matrix(py, |d| &d.b)
    }
    /// Completed object pose x0 (6,).
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        self.vector(py, |d| d.chain.x0.as_slice())
    }
    /// Joints of both arms on the completed pose.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<(Arr1<'py>, Arr1<'py>)> {
        let (q1, q2) = self.with(|d| (d.chain.q[0].as_slice().to_vec(), d.chain.q[1].as_slice().to_vec()))?;
        Ok((array1(py, &q1), array1(py, &q2)))
    }
    /// [q1_dot; q2_dot; x0_dot] = Gamma xi_dot.
    #[getter]
    fn velocity<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        self.vector(py, |d| d.velocity.as_slice())
    }
    /// Gamma (n1 + n2 + 6, k).
    #[getter]
    fn gamma<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        self.matrix(py, |d| &d.chain.gamma)
    }
    /// Joint torques (n1 + n2,) of least norm producing `tau_bar` (k,), eq. (36):
    /// `B tau = tau_bar` with the least `sum_i tau_i^2`, or with `weights` (n1 + n2, positive)
    /// the least `sum_i weights_i tau_i^2` (a larger weight spares that joint).
    #[pyo3(signature = (tau_bar, weights = None))]
    fn distribute<'py>(&self, py: Python<'py>, tau_bar: &Bound<'py, PyAny>, weights: Option<Bound<'py, PyAny>>) -> PyResult<Arr1<'py>> {
        let (k, nq) = self.with(|d| d.b.shape())?;
        let tb = vec_arg(tau_bar, "tau_bar", k)?;
        let w = match weights {
            Some(w) => Some(vec_arg(&w, "weights", nq)?),
            None => None,
        };
        let mut out = vec![0.0; nq];
        self.with(|d| object_model::distribute(d, &tb, w.as_deref(), &mut out))?.py_err()?;
        Ok(array1(py, &out))
    }
    /// Orthonormal basis (n1 + n2, n1 + n2 - k) of torques that only squeeze the plate.
    fn squeeze_directions<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        let (r, c, rows) = self.with(|d| {
            let s = object_model::squeeze_directions(d);
            (s.nrows(), s.ncols(), col_major_to_rows(&s))
        })?;
        Ok(array2(py, r, c, rows))
    }
    /// Object-space regressor `Y_bar` (k, 10 n1 + 10 n2 + 10) for reference rates `zeta`
    /// and `zeta_dot` (k,): `Y_bar @ system.parameters() = M_bar zeta_dot + C_bar zeta + G_bar`.
    fn regressor<'py>(&self, py: Python<'py>, system: super::SystemArg<'py>, zeta: &Bound<'py, PyAny>, zeta_dot: &Bound<'py, PyAny>) -> PyResult<Arr2<'py>> {
        let k = self.with(|d| d.b.nrows())?;
        let z = vec_arg(zeta, "zeta", k)?;
        let zd = vec_arg(zeta_dot, "zeta_dot", k)?;
        if system.model.joint_count() != self.with(|d| d.b.ncols())? || system.model.free.free.len() != k {
            return Err(pyo3::exceptions::PyValueError::new_err("system: not the dual-arm system this object model was evaluated for"));
        }
        // One lock for the update and the read: another thread cannot interleave. The
        // array is built after it (numpy may release the GIL allocating it, and a lock
        // held across that makes the other threads' reads BusyError).
        let (r, c, rows) = self.with(|d| -> PyResult<_> {
            object_model::regressor(&system.model, d, &z, &zd).py_err()?;
            Ok((d.y_bar.nrows(), d.y_bar.ncols(), col_major_to_rows(&d.y_bar)))
        })??;
        Ok(array2(py, r, c, rows))
    }

    /// xi_ddot the model predicts under joint torques `tau` (n1 + n2,).
    fn predicted_acceleration<'py>(&self, py: Python<'py>, tau: &Bound<'py, PyAny>) -> PyResult<Arr1<'py>> {
        let nq = self.with(|d| d.b.ncols())?;
        let t = vec_arg(tau, "tau", nq)?;
        let a = self.with(|d| object_model::predicted_acceleration(d, &self.xi_dot, &t))?.py_err()?;
        Ok(array1(py, a.as_slice()))
    }
}

/// The exact plant: both arms and the plate, RK4 with projection onto the grasps.
///
/// Shared across threads by a lock that is only tried: while a simulation or `run`
/// advances it in another thread, any call on it raises `coopctl.BusyError` at once.
#[pyclass(name = "Plant", module = "coopctl", frozen)]
pub struct PyPlant {
    plant: Mutex<Plant>,
}

#[pymethods]
impl PyPlant {
    /// A plant at object pose `pose` (6,) moving with `velocity` (6,) (feasible
    /// directions only); joints on the branch nearest `seeds` or the home.
    #[new]
    #[pyo3(signature = (system, pose, velocity = None, seeds = None))]
    fn new(
        system: super::SystemArg<'_>,
        pose: &Bound<'_, PyAny>,
        velocity: Option<Bound<'_, PyAny>>,
        seeds: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let m = system.model.clone();
        let x0 = vec_arg(pose, "pose", 6)?;
        let v = match velocity {
            Some(v) => vec_arg(&v, "velocity", 6)?,
            None => vec![0.0; 6],
        };
        let s = match seeds.filter(|s| !s.is_none()).map(|s| super::two(&s, "seeds")).transpose()? {
            Some((a, b)) => Some((vec_arg(&a, "seeds[0]", m.arms[0].dof())?, vec_arg(&b, "seeds[1]", m.arms[1].dof())?)),
            None => None,
        };
        let plant = super::guarded("Plant", || {
            match &s {
                Some((a, b)) => Plant::new(m, &x0, &v, Some([a.as_slice(), b.as_slice()])),
                None => Plant::new(m, &x0, &v, None),
            }
            .py_err()
        })?;
        Ok(PyPlant { plant: Mutex::new(plant) })
    }

    /// One RK4 step of `dt` s under joint torques tau1, tau2 (held constant). On error
    /// (NaN torques, a singularity) the state is unchanged.
    fn step(&self, tau1: &Bound<'_, PyAny>, tau2: &Bound<'_, PyAny>, dt: &Bound<'_, PyAny>) -> PyResult<()> {
        let dt = super::real_arg(dt, "dt")?;
        let tau = self.tau_of(tau1, tau2)?;
        let mut plant = self.lock()?;
        super::guarded("Plant.step", || plant.step(&tau, dt).py_err())
    }

    /// `steps` RK4 steps under constant torques, without the GIL.
    fn run(&self, py: Python<'_>, tau1: &Bound<'_, PyAny>, tau2: &Bound<'_, PyAny>, dt: &Bound<'_, PyAny>, steps: &Bound<'_, PyAny>) -> PyResult<()> {
        let dt = super::real_arg(dt, "dt")?;
        let steps = super::count_arg(steps, "steps")?;
        if steps > crate::sim::MAX_STEPS {
            return Err(super::to_py(crate::Error::ResourceLimit {
                what: "steps",
                reason: format!("{steps} is above the cap of {} plant steps per call", crate::sim::MAX_STEPS),
            }));
        }
        let tau = self.tau_of(tau1, tau2)?;
        let mut guard = self.lock()?;
        let plant: &mut Plant = &mut guard;
        super::guarded("Plant.run", || run_steps(py, plant, &tau, dt, steps))
    }

    /// Time, s.
    #[getter]
    fn t(&self) -> PyResult<f64> {
        Ok(self.lock()?.state.t)
    }

    /// The state: dict with t, q1, q2, qd1, qd2, x0, x0_dot.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let mut plant = self.lock()?;
        let n1 = plant.model.arms[0].dof();
        let (x0, xd) = plant.object_state().py_err()?;
        let d = pyo3::types::PyDict::new(py);
        let s = &plant.state;
        d.set_item("t", s.t)?;
        d.set_item("q1", array1(py, &s.q.as_slice()[..n1]))?;
        d.set_item("q2", array1(py, &s.q.as_slice()[n1..]))?;
        d.set_item("qd1", array1(py, &s.qd.as_slice()[..n1]))?;
        d.set_item("qd2", array1(py, &s.qd.as_slice()[n1..]))?;
        d.set_item("x0", array1(py, x0.as_slice()))?;
        d.set_item("x0_dot", array1(py, xd.as_slice()))?;
        Ok(d)
    }

    /// (kinetic, potential) energy, J.
    fn energy(&self) -> PyResult<(f64, f64)> {
        Ok(self.lock()?.energy())
    }

    /// (grasp pose error, grasp velocity error): max of m and rad, and of m/s and rad/s.
    fn constraint_violation(&self) -> PyResult<(f64, f64)> {
        Ok(self.lock()?.constraint_violation())
    }

    /// (F1, F2): the wrench [force; moment] (6,) the payload exerts on each tool, world
    /// frame, moment about the tool origin, at the current state under torques tau1, tau2
    /// (default: the torques of the last step).
    #[pyo3(signature = (tau1 = None, tau2 = None))]
    fn grasp_wrenches<'py>(&self, py: Python<'py>, tau1: Option<Bound<'py, PyAny>>, tau2: Option<Bound<'py, PyAny>>) -> PyResult<(Arr1<'py>, Arr1<'py>)> {
        let tau = self.opt_tau_of(tau1, tau2)?;
        let f = wrenches(&mut *self.lock()?, tau.as_deref())?;
        Ok((array1(py, f[0].to_vector().as_slice()), array1(py, f[1].to_vector().as_slice())))
    }

    /// (squeeze force N, internal part of [F1; F2] (12,)) under tau1, tau2 (default: the
    /// torques of the last step).
    #[pyo3(signature = (tau1 = None, tau2 = None))]
    fn internal_wrench<'py>(&self, py: Python<'py>, tau1: Option<Bound<'py, PyAny>>, tau2: Option<Bound<'py, PyAny>>) -> PyResult<(f64, Arr1<'py>)> {
        let tau = self.opt_tau_of(tau1, tau2)?;
        let (s, w) = {
            let mut plant = self.lock()?;
            let f = wrenches(&mut plant, tau.as_deref())?;
            plant::internal_wrench(&plant.data, &f)
        };
        Ok((s, array1(py, &w)))
    }

    /// Object acceleration x0_ddot (6,) at the current state under tau1, tau2.
    fn object_acceleration<'py>(&self, py: Python<'py>, tau1: &Bound<'py, PyAny>, tau2: &Bound<'py, PyAny>) -> PyResult<Arr1<'py>> {
        let tau = self.tau_of(tau1, tau2)?;
        let a = {
            let mut plant = self.lock()?;
            super::guarded("Plant.object_acceleration", || {
                plant.evaluate(&tau).py_err()?;
                plant::object_acceleration(&plant.data).py_err()
            })?
        };
        Ok(array1(py, a.as_slice()))
    }
}

impl PyPlant {
    /// Wraps a core plant (unpickling, copies).
    pub fn from_plant(plant: Plant) -> PyPlant {
        PyPlant { plant: Mutex::new(plant) }
    }

    /// The plant itself, for other bound types (controllers, simulations): locked
    /// without waiting, `coopctl.BusyError` if another thread is running it.
    pub fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Plant>> {
        super::try_lock(&self.plant, "plant")
    }
}

/// `steps` RK4 steps in chunks without the GIL, checking for signals between chunks.
fn run_steps(py: Python<'_>, plant: &mut Plant, tau: &[f64], dt: f64, steps: usize) -> PyResult<()> {
    let chunk = 10_000;
    let mut done = 0;
    while done < steps {
        let todo = chunk.min(steps - done);
        py.detach(|| -> crate::Result<()> {
            for _ in 0..todo {
                plant.step(tau, dt)?;
            }
            Ok(())
        })
        .py_err()?;
        done += todo;
        py.check_signals()?;
    }
    Ok(())
}

/// The grasp wrenches under `tau` (both arms', robot 1 first), or under the torques of
/// the last step.
fn wrenches(plant: &mut Plant, tau: Option<&[f64]>) -> PyResult<[crate::spatial::Force; 2]> {
    match tau {
        None => plant.grasp_wrenches().py_err(),
        Some(tau) => plant.grasp_wrenches_under(tau).py_err(),
    }
}

impl PyPlant {
    /// Both arms' torques, robot 1 first, read without allocating and before the plant
    /// is locked for the work (reading an argument may run Python code, which may
    /// release the GIL: no lock is held across it).
    fn tau_of(&self, tau1: &Bound<'_, PyAny>, tau2: &Bound<'_, PyAny>) -> PyResult<super::Floats> {
        let (n1, n2) = {
            let p = self.lock()?;
            (p.model.arms[0].dof(), p.model.arms[1].dof())
        };
        read_torques(n1, n2, tau1, tau2)
    }

    /// [`PyPlant::tau_of`] of both torques or neither (None: the last step's).
    fn opt_tau_of(&self, tau1: Option<Bound<'_, PyAny>>, tau2: Option<Bound<'_, PyAny>>) -> PyResult<Option<super::Floats>> {
        match (tau1, tau2) {
            (Some(a), Some(b)) => Ok(Some(self.tau_of(&a, &b)?)),
            (None, None) => Ok(None),
            _ => Err(pyo3::exceptions::PyValueError::new_err("tau1, tau2: give both or neither")),
        }
    }
}

/// Both arms' torques (n1 and n2 of them), robot 1 first, read without allocating.
fn read_torques(n1: usize, n2: usize, tau1: &Bound<'_, PyAny>, tau2: &Bound<'_, PyAny>) -> PyResult<super::Floats> {
    let mut t = super::Floats::zeroed(n1 + n2);
    let (t1, t2) = t.split_at_mut(n1);
    super::read_into(tau1, "tau1", &[n1], t1)?;
    super::read_into(tau2, "tau2", &[n2], t2)?;
    Ok(t)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDualArm>()?;
    m.add_class::<PyObjectModel>()?;
    m.add_class::<PyPlant>()?;
    Ok(())
}
