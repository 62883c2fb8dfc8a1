//! `dol._core`: the Python bindings of `dol` (`import dol`). numpy in, numpy out; every bad
//! argument is a `ValueError` naming it. The heavy calls (`SmoothedGreedy.dol_step`,
//! `World.simulate`) release the GIL and run on Rust threads.

mod args;
mod fit;
mod losses;
mod maximize;
mod objectives;
mod smoothed;
mod world;

use pyo3::prelude::*;

use crate::objectives::{PyCoverage, PyCoverageFamily, PyDecayFamily, PyFeatureBased};
use crate::smoothed::PySmoothed;
use crate::world::{PyContext, PyRollouts, PyWorld};

/// The Rust core of the `dol` Python package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDecayFamily>()?;
    m.add_class::<PyFeatureBased>()?;
    m.add_class::<PyCoverage>()?;
    m.add_class::<PyCoverageFamily>()?;
    m.add_class::<PySmoothed>()?;
    m.add_class::<PyWorld>()?;
    m.add_class::<PyContext>()?;
    m.add_class::<PyRollouts>()?;
    m.add_function(wrap_pyfunction!(maximize::greedy, m)?)?;
    m.add_function(wrap_pyfunction!(maximize::stochastic, m)?)?;
    m.add_function(wrap_pyfunction!(maximize::maximize, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_weights, m)?)?;
    m.add_function(wrap_pyfunction!(losses::decide, m)?)?;
    m.add_function(wrap_pyfunction!(losses::standard_normal, m)?)?;
    m.add_function(wrap_pyfunction!(losses::trainer_gradient, m)?)?;
    m.add_function(wrap_pyfunction!(world::split_offset, m)?)?;
    m.add_function(wrap_pyfunction!(world::check_data_folder, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
