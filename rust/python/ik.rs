//! Inverse kinematics methods of `coopctl.Arm` (filled by the IK work).

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
