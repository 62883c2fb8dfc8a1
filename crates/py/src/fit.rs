//! The nonnegative ridge fit of `dol fit`.

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;

use crate::args::{bad, lib, matrix, real, vector};

/// The nonnegative ridge fit `min_{w ≥ 0} ‖Φw − f‖² + ξ‖w‖²` of `dol fit`: `features` (m, P),
/// `values` (m,). Returns `(w, r2)` (`r2` is NaN when the values do not vary).
#[pyfunction]
#[pyo3(signature = (features, values, ridge = None))]
pub(crate) fn fit_weights<'py>(
    py: Python<'py>,
    features: &Bound<'py, PyAny>,
    values: &Bound<'py, PyAny>,
    ridge: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
    let ridge = ridge.map_or(Ok(0.01), |r| real(r, "ridge"))?;
    let (lo, hi) = dol_experiment::config::limits::RIDGE;
    if !(lo..=hi).contains(&ridge) {
        return Err(bad("ridge", format!("{ridge} must lie in [{lo}, {hi}]")));
    }
    let phi = matrix(features, "features")?;
    // The dual method's m × m system and the normal equations' P × P one bound what a fit may
    // hold: as dol's largest family (7200 weights from 560 selections) and no more.
    let (m, p) = phi.dim();
    if p > 10_000 || m > 100_000 || (m.min(p) as u128).pow(2) > 100_000_000 {
        return Err(bad(
            "features",
            format!(
                "{m} × {p} is too large to fit here (at most 100 000 rows, 10 000 columns, and min(rows, columns) ≤ 10 000)"
            ),
        ));
    }
    let f = vector(values, "values")?;
    let rows: Vec<Vec<f64>> = phi.outer_iter().map(|r| r.to_vec()).collect();
    let fit = dol_learn::fit_weights(&rows, &f, ridge).map_err(lib("features/values"))?;
    Ok((fit.w.into_pyarray(py), fit.r2))
}
