//! The objectives and families linear in their weights: `DecayFamily`, `FeatureBased`,
//! `WeightedCoverage` and `CoverageFamily` (the landing family), and the reading of a family, or
//! a list of them (one per row), from a Python argument.

use dol_submod::{
    Concave, CoverageFamily, DecayFamily, FeatureBased, LinearObjective, Objective,
    WeightedCoverage,
};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use crate::args::{
    bad, check_weights, lib, matrix, selection, shown, text, vector, weights_of, whole_lists,
    whole_matrix,
};

/// The `#[pymethods]` of a family class (weights given per call): its own methods, then
/// `n_items`, `n_params` (the inner family's `$n_params`), `features` and `value`.
macro_rules! family_class {
    ($ty:ty, $n_params:ident, $params_doc:literal, $features_doc:literal, { $($own:tt)* }) => {
        #[pymethods]
        impl $ty {
            $($own)*

            /// Number of items.
            #[getter]
            fn n_items(&self) -> usize {
                self.inner.n_items()
            }

            #[doc = $params_doc]
            #[getter]
            fn n_params(&self) -> usize {
                self.inner.$n_params()
            }

            #[doc = $features_doc]
            fn features<'py>(
                &self,
                py: Python<'py>,
                selection: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                Ok(family_features(&self.inner, selection)?.into_pyarray(py))
            }

            /// `f(S, w)`.
            fn value(&self, selection: &Bound<'_, PyAny>, w: &Bound<'_, PyAny>) -> PyResult<f64> {
                family_value(&self.inner, selection, w)
            }
        }
    };
}

/// The `#[pymethods]` of an objective class (weights its own): its own methods, then
/// `n_items`, `n_params` (the inner objective's `$n_params`), `value` and `features`.
macro_rules! objective_class {
    ($ty:ty, $n_params:ident, $params_doc:literal, $features_doc:literal, { $($own:tt)* }) => {
        #[pymethods]
        impl $ty {
            $($own)*

            /// Number of items.
            #[getter]
            fn n_items(&self) -> usize {
                Objective::n_items(&self.inner)
            }

            #[doc = $params_doc]
            #[getter]
            fn n_params(&self) -> usize {
                self.inner.$n_params()
            }

            /// `f(S)`.
            fn value(&self, selection: &Bound<'_, PyAny>) -> PyResult<f64> {
                let s = self::selection(selection, "selection", Objective::n_items(&self.inner))?;
                self.inner.value(&s).map_err(lib("selection"))
            }

            #[doc = $features_doc]
            fn features<'py>(
                &self,
                py: Python<'py>,
                selection: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                let s = self::selection(selection, "selection", Objective::n_items(&self.inner))?;
                Ok(self
                    .inner
                    .features(&s)
                    .map_err(lib("selection"))?
                    .into_pyarray(py))
            }
        }
    };
}

/// What the four family classes are called in messages.
const FAMILIES: &str = "a dol.DecayFamily, FeatureBased, WeightedCoverage or CoverageFamily";

/// The families behind a Python argument, all of one class: one family (for every row) or one
/// per row. Each borrows its Python object, which the caller keeps alive.
pub(crate) enum Families<'a> {
    Decay(Vec<&'a DecayFamily>),
    Feature(Vec<&'a FeatureBased>),
    Coverage(Vec<&'a WeightedCoverage>),
    Landing(Vec<&'a CoverageFamily>),
}

/// The objects of `x`: its items if it is a list or tuple (one family per row), else `x` alone.
pub(crate) fn family_objects<'py>(
    x: &Bound<'py, PyAny>,
    arg: &str,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if x.is_instance_of::<PyList>() || x.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'py, PyAny>> = x.try_iter()?.collect::<PyResult<_>>()?;
        if items.is_empty() {
            return Err(bad(arg, "is an empty list: give a family, or one per row"));
        }
        Ok(items)
    } else {
        Ok(vec![x.clone()])
    }
}

impl<'a> Families<'a> {
    /// The families `objects` (from [`family_objects`]) stand for; an error naming `arg` (and the
    /// index in a list) for an object of another class, or a list mixing classes.
    pub(crate) fn of<'py>(objects: &'a [Bound<'py, PyAny>], arg: &str) -> PyResult<Self> {
        let name = |i: usize| {
            if objects.len() == 1 {
                arg.to_string()
            } else {
                format!("{arg}[{i}]")
            }
        };
        let first = &objects[0];
        macro_rules! all {
            ($class:ty, $variant:ident) => {
                Self::$variant(
                    objects
                        .iter()
                        .enumerate()
                        .map(|(i, o)| {
                            o.cast::<$class>().map(|f| &f.get().inner).map_err(|_| {
                                bad(
                                    &name(i),
                                    format!(
                                        "{} is not a {}, as {} is: one class of family per call",
                                        shown(o),
                                        stringify!($variant),
                                        name(0)
                                    ),
                                )
                            })
                        })
                        .collect::<PyResult<_>>()?,
                )
            };
        }
        Ok(if first.cast::<PyDecayFamily>().is_ok() {
            all!(PyDecayFamily, Decay)
        } else if first.cast::<PyFeatureBased>().is_ok() {
            all!(PyFeatureBased, Feature)
        } else if first.cast::<PyCoverage>().is_ok() {
            all!(PyCoverage, Coverage)
        } else if first.cast::<PyCoverageFamily>().is_ok() {
            all!(PyCoverageFamily, Landing)
        } else {
            return Err(bad(&name(0), format!("{} is not {FAMILIES}", shown(first))));
        })
    }
}

/// Runs `$body` with `$fams` bound to the `Vec<&F>` of the families, `F: LinearFamily`.
macro_rules! with_families {
    ($families:expr, |$fams:ident| $body:expr) => {
        match $families {
            $crate::objectives::Families::Decay($fams) => $body,
            $crate::objectives::Families::Feature($fams) => $body,
            $crate::objectives::Families::Coverage($fams) => $body,
            $crate::objectives::Families::Landing($fams) => $body,
        }
    };
}
pub(crate) use with_families;

/// `φ(S)` of a family's `selection` (its objective under unit weights: features do not depend
/// on the weights).
fn family_features<F: dol_submod::LinearFamily>(
    family: &F,
    selection: &Bound<'_, PyAny>,
) -> PyResult<Vec<f64>> {
    let s = self::selection(selection, "selection", family.n_items())?;
    let ones = vec![1.0; family.n_params()];
    let f = family.with_weights(&ones).map_err(lib("weights"))?;
    f.features(&s).map_err(lib("selection"))
}

/// `f(S, w)` of a family's `selection`.
fn family_value<F: dol_submod::LinearFamily>(
    family: &F,
    selection: &Bound<'_, PyAny>,
    w: &Bound<'_, PyAny>,
) -> PyResult<f64> {
    let s = self::selection(selection, "selection", family.n_items())?;
    let w = weights_of(w, "w", family.n_params())?;
    let f = family.with_weights(&w).map_err(lib("w"))?;
    f.value(&s).map_err(lib("selection"))
}

/// The paper's family `f(S, w) = Σ_i Σ_j w_ij h_γj(ψ_i(S))` over the parts of a partition:
/// `counts[t, i]` is how many vertices of part `i` item `t` covers; weights are part-major,
/// `w[i * len(gammas) + j]`.
#[pyclass(name = "DecayFamily", module = "dol", frozen)]
pub(crate) struct PyDecayFamily {
    pub(crate) inner: DecayFamily,
}

family_class!(
    PyDecayFamily,
    n_params,
    "Number of parameters, `n_parts · len(gammas)`.",
    "`φ(S)`, so that `f(S, w) = w · φ(S)`.",
    {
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

        /// Number of parts.
        #[getter]
        fn n_parts(&self) -> usize {
            self.inner.n_parts()
        }

        /// The decays Γ.
        #[getter]
        fn gammas(&self) -> Vec<f64> {
            self.inner.gammas().to_vec()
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
);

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

objective_class!(
    PyFeatureBased,
    n_dims,
    "Number of dimensions: the length of a weight vector.",
    "`φ(S)`, so that `f(S) = weights · φ(S)`.",
    {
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
            let mut f =
                FeatureBased::new(x.iter().copied().collect(), d, concave).map_err(lib("x"))?;
            if let Some(w) = weights {
                f = f
                    .with_weights(vector(w, "weights")?)
                    .map_err(lib("weights"))?;
            }
            Ok(Self { inner: f })
        }
    }
);

/// Weighted coverage `f(S) = Σ_{e ∈ ∪_{t∈S} covers[t]} weights[e]`.
#[pyclass(name = "WeightedCoverage", module = "dol", frozen)]
pub(crate) struct PyCoverage {
    pub(crate) inner: WeightedCoverage,
}

objective_class!(
    PyCoverage,
    n_elements,
    "Number of elements: the length of a weight vector.",
    "`φ(S)`: 1 for each element `S` covers, so that `f(S) = weights · φ(S)`.",
    {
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
    }
);

/// A family of weighted coverages over `n_elements` elements, with no weights of its own: item
/// `t` covers `covers[t]`, and `f(S, w) = Σ_{e covered by S} w[e]`. The landing family
/// (`World.landing_family()`) is one: tours covering the road vertices they visit, weighted by
/// the UAVs expected to land there.
#[pyclass(name = "CoverageFamily", module = "dol", frozen)]
pub(crate) struct PyCoverageFamily {
    pub(crate) inner: CoverageFamily,
}

family_class!(
    PyCoverageFamily,
    n_elements,
    "Number of elements: the length of a weight vector.",
    "`φ(S)`: 1 for each element `S` covers, so that `f(S, w) = w · φ(S)`.",
    {
        #[new]
        fn new(covers: &Bound<'_, PyAny>, n_elements: &Bound<'_, PyAny>) -> PyResult<Self> {
            let n = crate::args::whole(n_elements, "n_elements", 1, u64::from(u32::MAX))? as usize;
            let covers: Vec<Vec<u32>> = whole_lists(covers, "covers", n as u64 - 1)?
                .into_iter()
                .map(|c| c.into_iter().map(|e| e as u32).collect())
                .collect();
            Ok(Self {
                inner: CoverageFamily::new(covers, n).map_err(lib("covers"))?,
            })
        }

        fn __repr__(&self) -> String {
            format!(
                "CoverageFamily(n_items={}, n_elements={})",
                self.inner.n_items(),
                self.inner.n_elements()
            )
        }
    }
);
