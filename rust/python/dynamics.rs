//! Dynamics methods of `coopctl.Arm` (RNEA, CRBA, Coriolis, regressor).

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
