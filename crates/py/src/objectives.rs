//! The objectives and families: `DecayFamily`, `FeatureBased`, `WeightedCoverage`.

use dol_submod::{
    Concave, DecayFamily, FeatureBased, LinearObjective, Objective, WeightedCoverage,
};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;

use crate::args::{
    bad, check_weights, lib, matrix, selection, shown, text, vector, weights_of, whole_lists,
    whole_matrix,
};

/// The `DecayFamily` behind `x`: a `ValueError` naming `family` for anything else.
pub(crate) fn decay<'a, 'py>(x: &'a Bound<'py, PyAny>) -> PyResult<&'a Bound<'py, PyDecayFamily>> {
    x.cast::<PyDecayFamily>()
        .map_err(|_| bad("family", format!("{} is not a dol.DecayFamily", shown(x))))
}

/// The paper's family `f(S, w) = Σ_i Σ_j w_ij h_γj(ψ_i(S))` over the parts of a partition:
/// `counts[t, i]` is how many vertices of part `i` item `t` covers; weights are part-major,
/// `w[i * len(gammas) + j]`.
#[pyclass(name = "DecayFamily", module = "dol", frozen)]
pub(crate) struct PyDecayFamily {
    pub(crate) inner: DecayFamily,
}

#[pymethods]
impl PyDecayFamily {
    #[new]
    #[pyo3(signature = (counts, gammas = None))]
    fn new(counts: &Bound<'_, PyAny>, gammas: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let c = whole_matrix(counts, "counts")?;
        let rows: Vec<Vec<u32>> = c
            .outer_iter()
            .map(|r| r.iter().map(|&v| v as u32).collect())
            .collect();
        let g = match gammas {
            Some(g) => vector(g, "gammas")?,
            None => dol_experiment::pipeline::GAMMAS.to_vec(),
        };
        Ok(Self {
            inner: DecayFamily::new(&rows, &g).map_err(lib("counts/gammas"))?,
        })
    }

    /// Number of items (tours).
    #[getter]
    fn n_items(&self) -> usize {
        self.inner.n_items()
    }

    /// Number of parts.
    #[getter]
    fn n_parts(&self) -> usize {
        self.inner.n_parts()
    }

    /// Number of parameters, `n_parts · len(gammas)`.
    #[getter]
    fn n_params(&self) -> usize {
        self.inner.n_params()
    }

    /// The decays Γ.
    #[getter]
    fn gammas(&self) -> Vec<f64> {
        self.inner.gammas().to_vec()
    }

    /// `φ(S)`, so that `f(S, w) = w · φ(S)`.
    fn features<'py>(
        &self,
        py: Python<'py>,
        selection: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = self::selection(selection, "selection", self.inner.n_items())?;
        let ones = vec![1.0; self.inner.n_params()];
        let f = self.inner.with_weights(&ones).map_err(lib("weights"))?;
        Ok(f.features(&s).map_err(lib("selection"))?.into_pyarray(py))
    }

    /// `f(S, w)`.
    fn value(&self, selection: &Bound<'_, PyAny>, w: &Bound<'_, PyAny>) -> PyResult<f64> {
        let s = self::selection(selection, "selection", self.inner.n_items())?;
        let w = weights_of(w, "w", self.inner.n_params())?;
        let f = self.inner.with_weights(&w).map_err(lib("w"))?;
        f.value(&s).map_err(lib("selection"))
    }

    fn __repr__(&self) -> String {
        format!(
            "DecayFamily(n_items={}, n_parts={}, gammas={:?})",
            self.inner.n_items(),
            self.inner.n_parts(),
            self.inner.gammas()
        )
    }
}

pub(crate) fn concave_of(name: &str) -> PyResult<Concave> {
    Ok(match name {
        "sqrt" => Concave::Sqrt,
        "log1p" => Concave::Log1p,
        "linear" => Concave::Linear,
        other => {
            if let Some(g) = other.strip_prefix("geometric:") {
                let g: f64 = g
                    .parse()
                    .map_err(|_| bad("concave", format!("`{other}`: γ is not a number")))?;
                if !(g > 0.0 && g <= 1.0) {
                    return Err(bad("concave", format!("`{other}`: γ must lie in (0, 1]")));
                }
                Concave::Geometric(g)
            } else if let Some(c) = other.strip_prefix("saturate:") {
                let c: f64 = c
                    .parse()
                    .map_err(|_| bad("concave", format!("`{other}`: c is not a number")))?;
                if !(c > 0.0 && c.is_finite()) {
                    return Err(bad(
                        "concave",
                        format!("`{other}`: c must be finite and > 0"),
                    ));
                }
                Concave::Saturate(c)
            } else {
                return Err(bad(
                    "concave",
                    format!("`{other}`: expected sqrt, log1p, linear, geometric:γ or saturate:c"),
                ));
            }
        }
    })
}

/// A feature-based function `f(S) = Σ_d w_d h(Σ_{t ∈ S} x[t, d])` with a concave `h`
/// (`"sqrt"`, `"log1p"`, `"linear"`, `"geometric:γ"`, `"saturate:c"`).
#[pyclass(name = "FeatureBased", module = "dol", frozen)]
pub(crate) struct PyFeatureBased {
    pub(crate) inner: FeatureBased,
}

#[pymethods]
impl PyFeatureBased {
    #[new]
    #[pyo3(signature = (x, concave = None, weights = None))]
    fn new(
        x: &Bound<'_, PyAny>,
        concave: Option<&Bound<'_, PyAny>>,
        weights: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let concave = match concave {
            Some(c) => concave_of(&text(c, "concave")?)?,
            None => Concave::Sqrt,
        };
        let x = matrix(x, "x")?;
        let d = x.ncols();
        let mut f = FeatureBased::new(x.iter().copied().collect(), d, concave).map_err(lib("x"))?;
        if let Some(w) = weights {
            f = f
                .with_weights(vector(w, "weights")?)
                .map_err(lib("weights"))?;
        }
        Ok(Self { inner: f })
    }

    /// Number of items.
    #[getter]
    fn n_items(&self) -> usize {
        self.inner.n_items()
    }

    /// `f(S)`.
    fn value(&self, selection: &Bound<'_, PyAny>) -> PyResult<f64> {
        let s = self::selection(selection, "selection", self.inner.n_items())?;
        self.inner.value(&s).map_err(lib("selection"))
    }

    /// `φ(S)`, so that `f(S) = weights · φ(S)`.
    fn features<'py>(
        &self,
        py: Python<'py>,
        selection: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = self::selection(selection, "selection", self.inner.n_items())?;
        Ok(self
            .inner
            .features(&s)
            .map_err(lib("selection"))?
            .into_pyarray(py))
    }
}

/// Weighted coverage `f(S) = Σ_{e ∈ ∪_{t∈S} covers[t]} weights[e]`.
#[pyclass(name = "WeightedCoverage", module = "dol", frozen)]
pub(crate) struct PyCoverage {
    pub(crate) inner: WeightedCoverage,
}

#[pymethods]
impl PyCoverage {
    #[new]
    fn new(covers: &Bound<'_, PyAny>, weights: &Bound<'_, PyAny>) -> PyResult<Self> {
        let covers: Vec<Vec<u32>> = whole_lists(covers, "covers", u64::from(u32::MAX))?
            .into_iter()
            .map(|c| c.into_iter().map(|e| e as u32).collect())
            .collect();
        let w = vector(weights, "weights")?;
        check_weights(w.iter(), "weights")?;
        Ok(Self {
            inner: WeightedCoverage::new(covers, w).map_err(lib("covers/weights"))?,
        })
    }

    /// Number of items.
    #[getter]
    fn n_items(&self) -> usize {
        self.inner.n_items()
    }

    /// `f(S)`.
    fn value(&self, selection: &Bound<'_, PyAny>) -> PyResult<f64> {
        let s = self::selection(selection, "selection", self.inner.n_items())?;
        self.inner.value(&s).map_err(lib("selection"))
    }
}
