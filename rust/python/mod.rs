//! The Python edge: `coopctl._core`. Conversions, the exception tree and the error map
//! live here; each bound concept has its own file (`arm.rs`, ...), each adding its own
//! `#[pymethods]` blocks (pyo3's `multiple-pymethods`).

use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::error::Error;

mod arm;
mod control;
mod disturbance;
mod dual;
mod dynamics;
mod ik;
mod payload;
mod pickle;
mod pylaw;
mod sim;
mod trajectory;

pub use arm::PyArm;

create_exception!(coopctl, CoopctlError, PyException, "Base of every coopctl error.");
create_exception!(coopctl, UnreachableError, CoopctlError, "A pose is out of an arm's reach.");
create_exception!(
    coopctl,
    OrientationError,
    CoopctlError,
    "An orientation a 5-DOF arm cannot take (approach axis out of the arm's vertical plane)."
);
create_exception!(coopctl, JointLimitError, CoopctlError, "Every solution violates the joint limits.");
create_exception!(coopctl, ConvergenceError, CoopctlError, "An iterative solver did not converge.");
create_exception!(coopctl, SingularityError, CoopctlError, "A singular configuration.");
create_exception!(coopctl, InfeasibleError, CoopctlError, "The closed chain cannot take a pose or velocity.");
create_exception!(coopctl, UnsupportedError, CoopctlError, "No closed form for this model.");
create_exception!(coopctl, DivergenceError, CoopctlError, "A simulation diverged.");
create_exception!(
    coopctl,
    ControllerError,
    CoopctlError,
    "A controller failed during a run (a Python controller raised, or returned torques the run cannot read)."
);
create_exception!(
    coopctl,
    BusyError,
    CoopctlError,
    "An object is in use by another thread (e.g. a controller or plant inside a running simulation)."
);
create_exception!(
    coopctl,
    InternalError,
    CoopctlError,
    "A bug in coopctl (an internal invariant failed); the message says where. Please report it."
);

/// Maps every error variant to its Python exception. Exhaustive on purpose: a new
/// variant must choose its exception here.
pub fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::InvalidLink { .. }
        | Error::InvalidModel { .. }
        | Error::Shape { .. }
        | Error::NonFinite { .. }
        | Error::InvalidArgument { .. } => PyValueError::new_err(msg),
        Error::Unreachable { .. } | Error::BeyondReach { .. } => UnreachableError::new_err(msg),
        Error::OrientationUnattainable { .. } => OrientationError::new_err(msg),
        Error::JointLimits { .. } => JointLimitError::new_err(msg),
        Error::NoConvergence { .. } => ConvergenceError::new_err(msg),
        Error::Singular { .. } => SingularityError::new_err(msg),
        Error::Infeasible { .. } => InfeasibleError::new_err(msg),
        Error::Unsupported { .. } => UnsupportedError::new_err(msg),
        Error::Diverged { .. } => DivergenceError::new_err(msg),
        Error::ControllerFailed { .. } => ControllerError::new_err(msg),
        Error::ResourceLimit { .. } => PyValueError::new_err(msg),
        Error::Busy { .. } => BusyError::new_err(msg),
        Error::Internal { .. } => InternalError::new_err(msg),
    }
}

/// Extension to turn a crate `Result` into a `PyResult`.
pub trait IntoPy<T> {
    fn py_err(self) -> PyResult<T>;
}

impl<T> IntoPy<T> for crate::Result<T> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

fn shape_str(shape: &[usize]) -> String {
    let inner: Vec<String> = shape.iter().map(|s| s.to_string()).collect();
    if inner.len() == 1 {
        format!("({},)", inner[0])
    } else {
        format!("({})", inner.join(", "))
    }
}

/// Reads an array-like of floats with exactly `shape`, all finite, in row-major order.
/// A wrong shape or a NaN is a `ValueError` naming `what`; anything that is not real
/// numbers (complex, strings, bools, datetimes, objects, a masked array whose mask would
/// be ignored) is a `TypeError` naming `what`.
pub fn array_arg(obj: &Bound<'_, PyAny>, what: &'static str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let mut v = vec![0.0; shape.iter().product()];
    if read_fast(obj, shape, &mut v) {
        check_values(what, &v)?;
        return Ok(v);
    }
    array_arg_general(obj, what, shape)
}

/// Like [`array_arg`], into a [`Floats`] (no heap allocation for short vectors): the
/// per-call methods read their arguments with this.
pub fn floats_arg(obj: &Bound<'_, PyAny>, what: &'static str, shape: &[usize]) -> PyResult<Floats> {
    let mut v = Floats::zeroed(shape.iter().product());
    read_into(obj, what, shape, &mut v)?;
    Ok(v)
}

/// Like [`array_arg`], into `out` (of length the product of `shape`).
pub fn read_into(obj: &Bound<'_, PyAny>, what: &'static str, shape: &[usize], out: &mut [f64]) -> PyResult<()> {
    if read_fast(obj, shape, out) {
        return check_values(what, out);
    }
    let general = array_arg_general(obj, what, shape)?;
    out.copy_from_slice(&general);
    Ok(())
}

/// Up to `Floats::INLINE` floats on the stack (more on the heap): an argument vector
/// read without allocating.
pub struct Floats {
    inline: [f64; Floats::INLINE],
    heap: Vec<f64>,
    len: usize,
}

impl Floats {
    pub const INLINE: usize = 16;

    pub fn zeroed(len: usize) -> Floats {
        Floats {
            inline: [0.0; Floats::INLINE],
            heap: if len > Floats::INLINE { vec![0.0; len] } else { Vec::new() },
            len,
        }
    }
}

impl std::ops::Deref for Floats {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        if self.len > Floats::INLINE {
            &self.heap
        } else {
            &self.inline[..self.len]
        }
    }
}

impl std::ops::DerefMut for Floats {
    fn deref_mut(&mut self) -> &mut [f64] {
        if self.len > Floats::INLINE {
            &mut self.heap
        } else {
            &mut self.inline[..self.len]
        }
    }
}

/// The checks every array argument passes after it is read: finite, and not so large
/// that the dynamics overflow. The messages name `what` and the entry.
fn check_values(what: &'static str, v: &[f64]) -> PyResult<()> {
    crate::error::check_finite(what, v).py_err()?;
    if let Some(i) = v.iter().position(|x| x.abs() > MAX_MAGNITUDE) {
        return Err(to_py(Error::InvalidArgument {
            what,
            reason: format!(
                "entry {i} is {:e}; coopctl takes values up to {MAX_MAGNITUDE:e} in magnitude, beyond which the quadratic and cubic terms of the dynamics overflow double precision",
                v[i]
            ),
        }));
    }
    Ok(())
}

/// The fast path of the array arguments, for the two common cases: an exact
/// `numpy.ndarray` of native float64 with exactly `shape` (any strides), and, for a 1-D
/// `shape`, a list or tuple of exactly that many Python floats and ints (no bools).
/// Copies the values into `out` in row-major order and returns true; returns false,
/// having read nothing that matters, for anything else (subclasses such as masked
/// arrays, other dtypes, wrong shapes, other element types), which the general path
/// then accepts or rejects with its message. It accepts only what the general path
/// accepts, with the same values, so it changes no result.
fn read_fast(obj: &Bound<'_, PyAny>, shape: &[usize], out: &mut [f64]) -> bool {
    use numpy::{PyArrayDyn, PyArrayMethods};
    use pyo3::type_object::PyTypeInfo;
    use pyo3::types::{PyFloat, PyFloatMethods, PyInt, PyList, PyListMethods, PyTuple, PyTupleMethods};
    if PyArrayDyn::<f64>::is_exact_type_of(obj) {
        // SAFETY: the exact type and the dtype were just checked.
        let arr = unsafe { obj.cast_unchecked::<PyArrayDyn<f64>>() };
        // Misaligned data (e.g. `np.frombuffer` at an odd offset) cannot be read as `f64`s.
        if arr.shape() != shape || !arr.is_aligned() {
            return false;
        }
        let Ok(ro) = arr.try_readonly() else {
            return false;
        };
        // A C-contiguous array is its row-major data; any other layout is walked in
        // logical (row-major) order.
        match ro.as_slice() {
            Ok(s) if arr.is_c_contiguous() => out.copy_from_slice(s),
            _ => {
                for (o, x) in out.iter_mut().zip(ro.as_array().iter()) {
                    *o = *x;
                }
            }
        }
        return true;
    }
    if shape.len() != 1 {
        return false;
    }
    let item = |o: Borrowed<'_, '_, PyAny>| -> Option<f64> {
        if let Ok(f) = o.cast::<PyFloat>() {
            Some(f.value())
        } else if o.is_exact_instance_of::<PyInt>() {
            // Exact int: never a bool. Beyond i64 the general path decides.
            o.extract::<i64>().ok().map(|i| i as f64)
        } else {
            None
        }
    };
    if let Ok(list) = obj.cast_exact::<PyList>() {
        if list.len() != out.len() {
            return false;
        }
        for (i, o) in out.iter_mut().enumerate() {
            match list.get_item(i).ok().and_then(|x| item(x.as_borrowed())) {
                Some(v) => *o = v,
                None => return false,
            }
        }
        return true;
    }
    if let Ok(tuple) = obj.cast_exact::<PyTuple>() {
        if tuple.len() != out.len() {
            return false;
        }
        for (i, o) in out.iter_mut().enumerate() {
            match tuple.get_borrowed_item(i).ok().and_then(item) {
                Some(v) => *o = v,
                None => return false,
            }
        }
        return true;
    }
    false
}

/// The general path of [`array_arg`]: anything numpy can read, every rejection with
/// its message.
fn array_arg_general(obj: &Bound<'_, PyAny>, what: &'static str, shape: &[usize]) -> PyResult<Vec<f64>> {
    if obj.hasattr("mask")? && obj.hasattr("filled")? {
        return Err(PyTypeError::new_err(format!(
            "{what}: a masked array is not accepted (its mask would be ignored); pass a.filled(value) or a.compressed()"
        )));
    }
    // numpy casts a bool among numbers to 1.0 or 0.0: look for one first.
    if let Some(at) = bool_entry(obj, 0)? {
        return Err(PyTypeError::new_err(format!("{what}{at}: expected a real number, got a bool")));
    }
    let np = obj.py().import("numpy")?;
    let asarray = np.getattr("asarray")?.call1((obj,)).map_err(|e| {
        PyTypeError::new_err(format!("{what}: expected an array of real numbers with shape {}: {e}", shape_str(shape)))
    })?;
    let kind: String = asarray.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        let dtype = asarray.getattr("dtype")?.str()?.to_string();
        let described = match kind.as_str() {
            "c" => "a complex array".to_string(),
            "b" => "booleans".to_string(),
            "U" | "S" => "strings".to_string(),
            "m" | "M" => "datetimes or time deltas".to_string(),
            _ => format!("dtype {dtype}"),
        };
        return Err(PyTypeError::new_err(format!(
            "{what}: expected real numbers (int or float) with shape {}, got {described}",
            shape_str(shape)
        )));
    }
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = asarray.extract().map_err(|_| {
        PyTypeError::new_err(format!("{what}: expected an array of floats with shape {}", shape_str(shape)))
    })?;
    if arr.shape() != shape {
        return Err(to_py(Error::Shape {
            what,
            expected: format!("shape {}", shape_str(shape)),
            got: format!("shape {}", shape_str(arr.shape())),
        }));
    }
    let v: Vec<f64> = arr.as_array().iter().copied().collect();
    check_values(what, &v)?;
    Ok(v)
}

/// Where a Python or numpy bool sits in nested lists and tuples (`[i][j]`), if one does.
pub fn bool_entry(obj: &Bound<'_, PyAny>, depth: usize) -> PyResult<Option<String>> {
    use pyo3::types::{PyBool, PyList, PyTuple};
    // Deeper nesting than any argument's shape is numpy's to refuse.
    if depth > 8 || !(obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>()) {
        return Ok(None);
    }
    for (i, item) in obj.try_iter()?.enumerate() {
        let item = item?;
        // A numpy bool, scalar or array (a row among number rows): numpy casts it too.
        let numpy_bool = || item.getattr("dtype").and_then(|d| d.getattr("kind")).and_then(|k| k.extract::<String>()).is_ok_and(|k| k == "b");
        if item.is_instance_of::<PyBool>() || numpy_bool() {
            return Ok(Some(format!("[{i}]")));
        }
        if let Some(inner) = bool_entry(&item, depth + 1)? {
            return Ok(Some(format!("[{i}]{inner}")));
        }
    }
    Ok(None)
}

/// A real number: a Python int or float, or a numpy integer or floating scalar (or a 0-d
/// array of one). Bools, complex numbers, strings, datetimes and time deltas are a
/// `TypeError` naming `what`; an int too large for a float is a `ValueError`.
pub fn real_arg(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    use pyo3::types::{PyBool, PyFloat, PyInt};
    let type_name = || obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    if obj.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!("{what}: expected a real number, got a bool ({obj})")));
    }
    if obj.is_instance_of::<PyFloat>() || obj.is_instance_of::<PyInt>() {
        return obj
            .extract::<f64>()
            .map_err(|e| PyValueError::new_err(format!("{what}: not representable as a float: {e}")));
    }
    // numpy scalars and 0-d arrays: only real kinds.
    if let Ok(dtype) = obj.getattr("dtype") {
        let kind: String = dtype.getattr("kind").and_then(|k| k.extract()).unwrap_or_default();
        let ndim: usize = obj.getattr("ndim").and_then(|n| n.extract()).unwrap_or(0);
        if ndim == 0 && matches!(kind.as_str(), "f" | "i" | "u") && !obj.hasattr("mask")? {
            return obj
                .call_method0("__float__")
                .and_then(|f| f.extract::<f64>())
                .map_err(|e| PyValueError::new_err(format!("{what}: not representable as a float: {e}")));
        }
        return Err(PyTypeError::new_err(format!(
            "{what}: expected a real number (int or float), got {} of dtype {}",
            type_name(),
            dtype.str().map(|d| d.to_string()).unwrap_or_default()
        )));
    }
    Err(PyTypeError::new_err(format!("{what}: expected a real number (int or float), got {}", type_name())))
}

/// Whether `obj` is a sequence or an array of at least one dimension (a per-entry
/// value), as opposed to one scalar to broadcast.
pub fn is_sequence(obj: &Bound<'_, PyAny>) -> bool {
    use pyo3::types::{PyList, PyTuple};
    obj.is_instance_of::<PyList>()
        || obj.is_instance_of::<PyTuple>()
        || obj.getattr("ndim").and_then(|n| n.extract::<usize>()).map(|n| n >= 1).unwrap_or(false)
}

/// An optional flag (None or absent: `None`): exactly `True` or `False` (a Python or
/// numpy bool), never a number or a string read as truthy; the message names `what`.
pub fn opt_bool(obj: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<bool>> {
    let Some(o) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    if let Ok(b) = o.cast::<pyo3::types::PyBool>() {
        return Ok(Some(b.is_true()));
    }
    let tname = o.get_type().name().map(|n| n.to_string()).unwrap_or_default();
    if tname == "bool" || tname == "bool_" {
        return Ok(Some(o.is_truthy()?));
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!("{what}: expected True or False, got {tname}")))
}

/// An optional string option (None or absent: `None`); the message names `what`.
pub fn opt_str(obj: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<String>> {
    let Some(o) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    match o.cast::<pyo3::types::PyString>() {
        Ok(s) => Ok(Some(s.to_str()?.to_string())),
        Err(_) => {
            let tname = o.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            Err(pyo3::exceptions::PyTypeError::new_err(format!("{what}: expected a string, got {tname}")))
        }
    }
}

/// An optional real number (None or absent: `None`).
pub fn opt_real(obj: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<f64>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => real_arg(o, what).map(Some),
    }
}

/// A non-negative integer (a Python int or numpy integer; not a bool or a float).
/// Whether `obj` is one integer: a Python int (not a bool) or a numpy integer scalar
/// (what `rng.integers` draws); a count or a seed.
pub fn is_integer(obj: &Bound<'_, PyAny>) -> bool {
    use pyo3::types::{PyBool, PyInt};
    if obj.is_instance_of::<PyBool>() {
        return false;
    }
    obj.is_instance_of::<PyInt>()
        || obj
            .getattr("dtype")
            .and_then(|d| d.getattr("kind"))
            .and_then(|k| k.extract::<String>())
            .map(|k| (k == "i" || k == "u") && obj.getattr("ndim").and_then(|n| n.extract::<usize>()).map(|n| n == 0).unwrap_or(false))
            .unwrap_or(false)
}

pub fn count_arg(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    if !is_integer(obj) {
        let name = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(PyTypeError::new_err(format!("{what}: expected a non-negative integer, got {name}")));
    }
    let i: i128 = obj
        .call_method0("__index__")
        .and_then(|i| i.extract())
        .map_err(|_| PyValueError::new_err(format!("{what}: must be a non-negative integer below 2**64, got {obj}")))?;
    usize::try_from(i).map_err(|_| PyValueError::new_err(format!("{what}: must be a non-negative integer below 2**64, got {i}")))
}

/// Runs `f`, turning a Rust panic (a bug) into `coopctl.InternalError` naming `during`,
/// so that no `PanicException` (a `BaseException`) ever reaches a user.
pub fn guarded<T>(during: &'static str, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let detail = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a Rust panic".to_string());
            Err(to_py(Error::Internal { during, detail }))
        }
    }
}

/// Locks `m` without waiting: a lock held by another thread (a simulation running on
/// the object without the GIL) is a `BusyError` at once, never a wait that could
/// deadlock against the GIL. A poisoned lock is recovered: a failed call leaves the
/// object's state consistent.
pub fn try_lock<'a, T: ?Sized>(m: &'a std::sync::Mutex<T>, what: &'static str) -> PyResult<std::sync::MutexGuard<'a, T>> {
    match m.try_lock() {
        Ok(g) => Ok(g),
        Err(std::sync::TryLockError::Poisoned(p)) => Ok(p.into_inner()),
        Err(std::sync::TryLockError::WouldBlock) => Err(to_py(Error::Busy { what })),
    }
}

/// Largest magnitude an array argument may have: squares and cubes of it stay finite.
pub const MAX_MAGNITUDE: f64 = 1e100;

/// A 1-D array-like of length `n`.
pub fn vec_arg(obj: &Bound<'_, PyAny>, what: &'static str, n: usize) -> PyResult<Vec<f64>> {
    array_arg(obj, what, &[n])
}

/// A 4x4 homogeneous transform.
pub fn pose_arg(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<crate::spatial::Pose> {
    let v = array_arg(obj, what, &[4, 4])?;
    let m = nalgebra::Matrix4::from_row_slice(&v);
    crate::spatial::Pose::from_matrix(what, &m, 1e-9).py_err()
}

/// A `(rows, cols)` numpy array from row-major data.
pub fn array2<'py>(py: Python<'py>, rows: usize, cols: usize, data: Vec<f64>) -> Bound<'py, numpy::PyArray2<f64>> {
    debug_assert_eq!(data.len(), rows * cols);
    array2_with(py, rows, cols, |r, c| data[r * cols + c])
}

/// A new `(rows, cols)` numpy array with entry `(r, c)` = `entry(r, c)`, written in place
/// (no intermediate buffer, no owning container object).
pub fn array2_with<'py>(py: Python<'py>, rows: usize, cols: usize, entry: impl Fn(usize, usize) -> f64) -> Bound<'py, numpy::PyArray2<f64>> {
    use numpy::PyArrayMethods;
    let a = numpy::PyArray2::<f64>::zeros(py, [rows, cols], false);
    // SAFETY: `a` was created just above and is not shared yet: no other reference to
    // its data exists while this slice lives.
    match unsafe { a.as_slice_mut() } {
        Ok(s) => {
            for r in 0..rows {
                for c in 0..cols {
                    s[r * cols + c] = entry(r, c);
                }
            }
        }
        Err(e) => unreachable!("a new C-ordered array is contiguous: {e}"),
    }
    a
}

/// A nalgebra matrix (any size, column-major) as a new row-major numpy array.
pub fn matrix_array<'py, R, C, S>(py: Python<'py>, m: &nalgebra::Matrix<f64, R, C, S>) -> Bound<'py, numpy::PyArray2<f64>>
where
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: nalgebra::RawStorage<f64, R, C>,
{
    array2_with(py, m.nrows(), m.ncols(), |r, c| m[(r, c)])
}

/// A pose as a new 4x4 homogeneous numpy array.
pub fn pose_array<'py>(py: Python<'py>, p: &crate::spatial::Pose) -> Bound<'py, numpy::PyArray2<f64>> {
    matrix_array(py, &p.to_matrix())
}

/// A 1-D numpy array.
pub fn array1<'py>(py: Python<'py>, data: &[f64]) -> Bound<'py, numpy::PyArray1<f64>> {
    numpy::PyArray1::from_slice(py, data)
}

/// Row-major copy of a 4x4 pose matrix.
pub fn pose_rows(p: &crate::spatial::Pose) -> Vec<f64> {
    let m = p.to_matrix();
    let mut out = Vec::with_capacity(16);
    for r in 0..4 {
        for c in 0..4 {
            out.push(m[(r, c)]);
        }
    }
    out
}

/// Test hook: panics inside the edge's guard, to show that a panic reaches Python as
/// `coopctl.InternalError` (never `PanicException`). Not part of the API.
#[pyfunction]
fn _test_panic() -> PyResult<()> {
    guarded("_test_panic", || -> PyResult<()> {
        let v: Vec<u8> = Vec::new();
        // An out-of-bounds index: a genuine Rust panic.
        let i = std::hint::black_box(v.len());
        std::hint::black_box(v[i]);
        Ok(())
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("CoopctlError", py.get_type::<CoopctlError>())?;
    m.add("UnreachableError", py.get_type::<UnreachableError>())?;
    m.add("OrientationError", py.get_type::<OrientationError>())?;
    m.add("JointLimitError", py.get_type::<JointLimitError>())?;
    m.add("ConvergenceError", py.get_type::<ConvergenceError>())?;
    m.add("SingularityError", py.get_type::<SingularityError>())?;
    m.add("InfeasibleError", py.get_type::<InfeasibleError>())?;
    m.add("UnsupportedError", py.get_type::<UnsupportedError>())?;
    m.add("DivergenceError", py.get_type::<DivergenceError>())?;
    m.add("ControllerError", py.get_type::<ControllerError>())?;
    m.add("BusyError", py.get_type::<BusyError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    // The bound's one home is the model; Python's scenario checks read it from here.
    m.add("MAX_GRAVITY", crate::model::arm::MAX_GRAVITY)?;
    // Likewise the defaults: gravity's home is `spatial::GRAVITY`, a run's is
    // `SimConfig::default()`; the scenario's dataclass and reader take theirs from here.
    m.add("GRAVITY", crate::spatial::GRAVITY)?;
    let d = crate::sim::SimConfig::default();
    let defaults = pyo3::types::PyDict::new(py);
    let seconds = [("duration", d.duration), ("plant_step", d.plant_step), ("control_period", d.control_period), ("log_period", d.log_period)];
    for (key, value) in seconds.into_iter().chain([("max_joint_speed", d.max_joint_speed), ("settling_tolerance", d.settling_tolerance)]) {
        defaults.set_item(key, value)?;
    }
    defaults.set_item("max_log_bytes", d.max_log_bytes)?;
    // Read-only: a user's write would reach the reader's defaults but neither simulate's
    // nor the dataclass's.
    m.add("SIM_DEFAULTS", py.import("types")?.getattr("MappingProxyType")?.call1((defaults,))?)?;
    m.add_function(wrap_pyfunction!(_test_panic, m)?)?;
    m.add_class::<arm::PyDh>()?;
    m.add_class::<arm::PyLink>()?;
    m.add_class::<PyArm>()?;
    ik::register(m)?;
    dynamics::register(m)?;
    payload::register(m)?;
    dual::register(m)?;
    control::register(m)?;
    sim::register(m)?;
    trajectory::register(m)?;
    disturbance::register(m)?;
    pylaw::register(m)?;
    pickle::register(m)?;
    Ok(())
}

/// One value per robot: any sequence of two (a tuple, a list, an array of two rows), its
/// items; else a `TypeError` naming `what` (pyo3's tuple extraction took lists for a
/// mistake and named no argument).
pub fn two<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let type_name = || obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
    if obj.is_instance_of::<pyo3::types::PyString>() || obj.is_instance_of::<pyo3::types::PyBytes>() {
        return Err(PyTypeError::new_err(format!("{what}: expected two values, one per robot (a tuple or a list), got {}", type_name())));
    }
    match obj.len() {
        Ok(2) => Ok((obj.get_item(0)?, obj.get_item(1)?)),
        Ok(n) => Err(PyValueError::new_err(format!("{what}: expected two values, one per robot, got {n}"))),
        Err(_) => Err(PyTypeError::new_err(format!("{what}: expected two values, one per robot (a tuple or a list), got {}", type_name()))),
    }
}

/// An argument of a coopctl type, extracted with a `TypeError` that names the
/// argument ("system: expected a coopctl.DualArm, got NoneType"): pyo3's own message
/// names it only in an exception note.
macro_rules! typed_arg {
    ($name:ident, $ty:ty, $what:literal, $desc:literal) => {
        pub struct $name<'py>(pub Bound<'py, $ty>);

        impl<'a, 'py> FromPyObject<'a, 'py> for $name<'py> {
            type Error = PyErr;
            fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
                let owned = obj.to_owned();
                let type_name = owned.get_type().name().map(|n| n.to_string()).unwrap_or_default();
                owned
                    .cast_into::<$ty>()
                    .map($name)
                    .map_err(|_| PyTypeError::new_err(format!(concat!($what, ": expected ", $desc, ", got {}"), type_name)))
            }
        }
    };
}

typed_arg!(SystemArg, dual::PyDualArm, "system", "a coopctl.DualArm");
typed_arg!(PlantArg, dual::PyPlant, "plant", "a coopctl.Plant");
typed_arg!(TrajectoryArg, trajectory::PyTrajectory, "trajectory", "a coopctl.Trajectory");
typed_arg!(PayloadArg, payload::PyPayload, "payload", "a coopctl.Payload");
typed_arg!(MeasurementArg, pylaw::PyMeasurement, "measurement", "a coopctl.Measurement");
typed_arg!(ReferenceArg, pylaw::PyReference, "reference", "a coopctl.Reference");

/// Read-only access to a frozen class's value behind its typed argument.
macro_rules! deref_frozen {
    ($name:ident, $ty:ty) => {
        impl std::ops::Deref for $name<'_> {
            type Target = $ty;
            fn deref(&self) -> &$ty {
                self.0.get()
            }
        }
    };
}
deref_frozen!(SystemArg, dual::PyDualArm);
deref_frozen!(PayloadArg, payload::PyPayload);
deref_frozen!(MeasurementArg, pylaw::PyMeasurement);
deref_frozen!(ReferenceArg, pylaw::PyReference);


impl<'py> std::ops::Deref for PlantArg<'py> {
    type Target = Bound<'py, dual::PyPlant>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl<'py> std::ops::Deref for TrajectoryArg<'py> {
    type Target = Bound<'py, trajectory::PyTrajectory>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}
