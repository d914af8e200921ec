//! `coopctl.Trajectory`: desired motions of the free object coordinates, from Python.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use super::dual::PyDualArm;
use super::{array1, opt_real, real_arg, vec_arg, IntoPy};
use crate::closed_chain::COORDINATE_NAMES;
use crate::trajectory::Trajectory;

type Arr1<'py> = Bound<'py, numpy::PyArray1<f64>>;

/// Most samples `Trajectory.from_callable` takes: ten million calls of a Python function
/// (about a minute) and under 1 GB of samples with their rates. Beyond it the grid only
/// allocated until the process aborted.
const MAX_CALLABLE_SAMPLES: usize = 10_000_000;

/// A desired motion of the free object coordinates. Build it with `Trajectory.quintic`,
/// `Trajectory.hold`, `Trajectory.via`, `Trajectory.sampled` or
/// `Trajectory.from_callable`; `sample(t)` gives (xi_d, xi_d_dot, xi_d_ddot), and
/// `len()` is the number of free coordinates it moves (not of samples).
#[pyclass(name = "Trajectory", module = "coopctl", frozen)]
pub struct PyTrajectory {
    pub inner: Trajectory,
}

#[pymethods]
impl PyTrajectory {
    /// Rest-to-rest minimum-jerk motion over `duration` s, at rest before and after.
    /// Without `system`, `start` and `end` are free-coordinate vectors (k,); with it, they
    /// are full object poses x0 (6,) whose dependent coordinates must be the closed
    /// chain's at their free ones (equal for a pair whose dependent coordinates stay
    /// still, as the paper pair's `y` and `yaw`).
    #[staticmethod]
    #[pyo3(signature = (start, end, duration, *, system = None))]
    fn quintic(start: &Bound<'_, PyAny>, end: &Bound<'_, PyAny>, duration: &Bound<'_, PyAny>, system: Option<super::SystemArg<'_>>) -> PyResult<Self> {
        let duration = real_arg(duration, "duration")?;
        let inner = match system {
            Some(s) => {
                let a = vec_arg(start, "start", 6)?;
                let b = vec_arg(end, "end", 6)?;
                if s.model.dependent_coordinates_move() {
                    super::guarded("Trajectory.quintic", || s.model.check_poses_on_manifold(&[&a, &b], "[start, end]").py_err())?;
                    let pick = |x: &[f64]| s.model.free.free.iter().map(|&i| x[i]).collect::<Vec<f64>>();
                    Trajectory::quintic(&pick(&a), &pick(&b), duration)
                } else {
                    Trajectory::quintic_between_poses(&s.model.free, &a, &b, duration)
                }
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

    /// Rest-to-rest minimum-jerk motion through via-points: `points[i]` reached at
    /// `times[i]` (s, strictly increasing; at rest before the first and after the last),
    /// with velocity and acceleration continuous through every via-point (quintic
    /// segments, C4). `points` is (m, k) free-coordinate rows, or with `system` (m, 6)
    /// full object poses whose dependent coordinates are the closed chain's at their
    /// free ones (equal, for a pair whose dependent coordinates stay still).
    #[staticmethod]
    #[pyo3(signature = (points, times, *, system = None))]
    fn via(points: &Bound<'_, PyAny>, times: &Bound<'_, PyAny>, system: Option<super::SystemArg<'_>>) -> PyResult<Self> {
        let t = free_vector(times, "times")?;
        let rows = path_rows(points, "points", t.len(), system.as_deref())?;
        Ok(PyTrajectory { inner: Trajectory::via(&rows, &t).py_err()? })
    }

    /// The natural cubic spline through samples `xi[i]` at `t[i]` (strictly increasing):
    /// position, velocity and acceleration continuous, zero acceleration at both ends;
    /// held at the first sample before `t[0]` and the last after `t[-1]`. `xi` is (m, k),
    /// or (m, 6) poses with `system`.
    #[staticmethod]
    #[pyo3(signature = (t, xi, *, system = None))]
    fn sampled(t: &Bound<'_, PyAny>, xi: &Bound<'_, PyAny>, system: Option<super::SystemArg<'_>>) -> PyResult<Self> {
        let t = free_vector(t, "t")?;
        let rows = path_rows(xi, "xi", t.len(), system.as_deref())?;
        Ok(PyTrajectory { inner: Trajectory::sampled(&t, &rows).py_err()? })
    }

    /// A path from a Python function of time, sampled once here (the run itself stays
    /// native) every `dt` s (default 0.01; at most ten million samples) over
    /// `[0, duration]`: `f(t)` returns `xi` (k,), then the
    /// samples are splined as `Trajectory.sampled`, or `(xi, xi_dot, xi_ddot)`, then
    /// they are interpolated by quintic Hermite segments (exact at the samples, C2).
    #[staticmethod]
    #[pyo3(signature = (f, duration, *, dt = None))]
    fn from_callable(f: &Bound<'_, PyAny>, duration: &Bound<'_, PyAny>, dt: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let duration = real_arg(duration, "duration")?;
        let dt = opt_real(dt.as_ref(), "dt")?.unwrap_or(0.01);
        if !(duration.is_finite() && duration > 0.0) {
            return Err(PyValueError::new_err(format!("duration: must be a positive finite time in s, got {duration}")));
        }
        if !(dt.is_finite() && dt > 0.0 && dt <= duration) {
            return Err(PyValueError::new_err(format!("dt: must be a positive time up to duration = {duration} s, got {dt}")));
        }
        if !f.is_callable() {
            return Err(PyTypeError::new_err("f: expected a callable f(t) -> xi or (xi, xi_dot, xi_ddot)"));
        }
        let intervals = (duration / dt).round().max(1.0);
        if !(intervals <= MAX_CALLABLE_SAMPLES as f64) {
            return Err(PyValueError::new_err(format!(
                "dt: duration / dt = {intervals:e} samples (one call of f each), above the {MAX_CALLABLE_SAMPLES:e} from_callable takes; raise dt"
            )));
        }
        let n = intervals as usize;
        let times: Vec<f64> = (0..=n).map(|i| duration * i as f64 / n as f64).collect();
        let (mut x, mut v, mut a) = (Vec::new(), Vec::new(), Vec::new());
        let mut with_rates: Option<bool> = None;
        for &t in &times {
            let ret = f.call1((t,)).inspect_err(|e| {
                let _ = e.value(f.py()).call_method1("add_note", (format!("raised by f at t = {t} s (Trajectory.from_callable samples f over [0, duration])"),));
            })?;
            let triple = ret.cast::<pyo3::types::PyTuple>().map(|tp| tp.len() == 3).unwrap_or(false);
            if *with_rates.get_or_insert(triple) != triple {
                return Err(PyTypeError::new_err(format!("f: returned a different kind of value at t = {t} than at t = 0")));
            }
            if triple {
                x.push(free_vector(&ret.get_item(0)?, "f(t)[0] (xi)")?);
                v.push(free_vector(&ret.get_item(1)?, "f(t)[1] (xi_dot)")?);
                a.push(free_vector(&ret.get_item(2)?, "f(t)[2] (xi_ddot)")?);
            } else {
                // A (2, k) array or a pair (xi, xi_dot) is neither form: say which two are.
                x.push(free_vector(&ret, "f(t)").map_err(|e| {
                    let cls = if e.is_instance_of::<PyTypeError>(f.py()) { PyTypeError::new_err } else { PyValueError::new_err };
                    cls(format!("f(t) at t = {t}: expected xi, a (k,) array of the free coordinates, or a tuple (xi, xi_dot, xi_ddot); {}", e.value(f.py())))
                })?);
            }
        }
        let inner = if with_rates == Some(true) {
            Trajectory::hermite(&times, &x, &v, &a)
        } else {
            Trajectory::sampled(&times, &x)
        }
        .py_err()?;
        Ok(PyTrajectory { inner })
    }

    /// Time (s) from which the path is at rest (the hold phase of the metrics).
    #[getter]
    fn end_time(&self) -> f64 {
        self.inner.end_time()
    }

    /// Number of coordinates k.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// (xi_d, xi_d_dot, xi_d_ddot) at time `t` s, each (k,).
    fn sample<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<(Arr1<'py>, Arr1<'py>, Arr1<'py>)> {
        let t = real_arg(t, "t")?;
        let k = self.inner.len();
        let (mut a, mut b, mut c) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        self.inner.sample(t, &mut a, &mut b, &mut c).py_err()?;
        Ok((array1(py, &a), array1(py, &b), array1(py, &c)))
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            Trajectory::Quintic(q) => format!("Trajectory.quintic({:?}, {:?}, {})", q.start(), q.end(), q.duration()),
            Trajectory::Hold(x) => format!("Trajectory.hold({x:?})"),
            Trajectory::Piecewise(p) => format!(
                "Trajectory.{}(<{} knots from {} to {} s>)",
                match p.kind {
                    crate::trajectory::PiecewiseKind::Via => "via",
                    crate::trajectory::PiecewiseKind::Sampled => "sampled",
                    crate::trajectory::PiecewiseKind::Hermite => "from_callable",
                },
                p.times().len(),
                p.times()[0],
                p.times()[p.times().len() - 1]
            ),
        }
    }
}

/// Rows of a path: (m, k) free coordinates, or with `system` (m, 6) poses whose
/// dependent coordinates agree with the first row's (a pair whose dependent coordinates
/// stay still) or with the closed chain at their free ones (one whose move).
fn path_rows(obj: &Bound<'_, PyAny>, what: &'static str, m: usize, system: Option<&PyDualArm>) -> PyResult<Vec<Vec<f64>>> {
    // The width from numpy's own reading (an np.matrix's row is 2-D, an empty array has
    // no row 0): a shape that is not 2-D is left to array_arg's message.
    let shape: Option<Vec<usize>> = obj.py().import("numpy")?.call_method1("shape", (obj,)).and_then(|s| s.extract()).ok();
    let width = match shape.as_deref() {
        Some([_, w]) => *w,
        Some(other) => {
            return Err(PyValueError::new_err(format!("{what}: expected a 2-D array of {m} rows, got shape {other:?}")));
        }
        // Ragged rows: array_arg says what numpy made of them.
        None => obj.get_item(0).and_then(|r| r.len()).unwrap_or(0),
    };
    // Rows that are all empty (numpy's shape (m, 0)); ragged rows, an empty one among
    // them, are array_arg's to describe.
    if width == 0 && shape.is_some() {
        return Err(PyValueError::new_err(format!(
            "{what}: rows of no coordinates; a path moves a system's free coordinates, 1 to 6 of them"
        )));
    }
    let flat = super::array_arg(obj, what, &[m, width])?;
    if width == 0 {
        // (chunks(0) below panicked.)
        return Err(PyValueError::new_err(format!("{what}: expected {m} rows of the same length")));
    }
    let rows: Vec<Vec<f64>> = flat.chunks(width).map(|c| c.to_vec()).collect();
    let Some(s) = system else {
        return Ok(rows);
    };
    if width != 6 {
        return Err(PyValueError::new_err(format!("{what}: with system, rows are object poses x0 of 6, got {width}")));
    }
    let free = &s.model.free;
    if s.model.dependent_coordinates_move() {
        let poses: Vec<&[f64]> = rows.iter().map(|r| r.as_slice()).collect();
        super::guarded(what, || s.model.check_poses_on_manifold(&poses, what).py_err())?;
        return Ok(rows.iter().map(|row| free.free.iter().map(|&i| row[i]).collect()).collect());
    }
    for (r, row) in rows.iter().enumerate() {
        for &i in &free.dependent {
            if (row[i] - rows[0][i]).abs() > 1e-12 {
                return Err(crate::error::Error::Infeasible {
                    what: "trajectory",
                    detail: format!(
                        "{what}[{r}]: {} is not a free coordinate of this system (free: {:?}) but changes from {} to {}",
                        COORDINATE_NAMES[i],
                        free.names(),
                        rows[0][i],
                        row[i]
                    ),
                })
                .py_err();
            }
        }
    }
    Ok(rows.iter().map(|row| free.free.iter().map(|&i| row[i]).collect()).collect())
}

/// A 1-D float vector of any length.
fn free_vector(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Vec<f64>> {
    // The length only: vec_arg reads and checks the entries (see joint_values).
    let n = obj.len().map_err(|_| PyTypeError::new_err(format!("{what}: expected a 1-D sequence of floats")))?;
    vec_arg(obj, what, n)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTrajectory>()?;
    Ok(())
}
