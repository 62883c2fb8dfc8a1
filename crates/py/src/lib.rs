//! `dol._core`: the Python bindings of `dol` (`import dol`). numpy in, numpy out; every bad
//! argument is a `ValueError` naming it. The heavy calls (`SmoothedGreedy.dol_step`,
//! `World.simulate`) release the GIL and run on Rust threads.

use std::fmt::Display;

use dol_sim::{Context, RechargeTable, Rollouts};
use dol_submod::{
    Baseline, Cardinality, Concave, DecayFamily, FeatureBased, GradSample, LinearObjective,
    Objective, PartitionMatroid, Regularizer, Scratch, WeightedCoverage, lazy_greedy,
    score_function, stochastic_greedy,
};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A `ValueError` naming the argument.
fn bad(arg: &str, reason: impl Display) -> PyErr {
    PyValueError::new_err(format!("{arg}: {reason}"))
}

/// A library error as a `ValueError`, with the argument it concerns.
fn lib<E: Display>(arg: &'static str) -> impl Fn(E) -> PyErr {
    move |e| bad(arg, e)
}

/// An error and its causes, as anyhow's `{:#}` prints them: `reading x.toml: No such file`.
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// A short `repr` of `x` for messages.
fn shown(x: &Bound<'_, PyAny>) -> String {
    let r = x.repr().map_or_else(|_| "?".to_string(), |r| r.to_string());
    if r.chars().count() > 60 {
        format!("{}…", r.chars().take(60).collect::<String>())
    } else {
        r
    }
}

/// A whole number in `[lo, hi]` from any Python object with `__index__` (an `int`, a numpy
/// integer): a `ValueError` naming `arg` otherwise — negative, too large, a float, a string — not
/// the `OverflowError` or `TypeError` a plain conversion raises.
fn whole(x: &Bound<'_, PyAny>, arg: &str, lo: u64, hi: u64) -> PyResult<u64> {
    let not = || {
        bad(
            arg,
            format!("{} is not a whole number in [{lo}, {hi}]", shown(x)),
        )
    };
    if x.is_instance_of::<pyo3::types::PyBool>() {
        return Err(not());
    }
    let index = x.call_method0("__index__").map_err(|_| not())?;
    match index.extract::<i64>() {
        Ok(v) if v >= 0 && (v as u64) >= lo && (v as u64) <= hi => Ok(v as u64),
        _ => Err(not()),
    }
}

/// [`whole`] of an optional argument, `default` when it is left out.
fn whole_or(
    x: Option<&Bound<'_, PyAny>>,
    arg: &str,
    default: u64,
    (lo, hi): (u64, u64),
) -> PyResult<u64> {
    x.map_or(Ok(default), |x| whole(x, arg, lo, hi))
}

/// A finite float from any Python real number: a `ValueError` naming `arg` otherwise.
fn real(x: &Bound<'_, PyAny>, arg: &str) -> PyResult<f64> {
    if x.is_instance_of::<pyo3::types::PyBool>() || x.is_instance_of::<pyo3::types::PyString>() {
        return Err(bad(arg, format!("{} is not a number", shown(x))));
    }
    let v: f64 = x
        .extract()
        .map_err(|_| bad(arg, format!("{} is not a number", shown(x))))?;
    if !v.is_finite() {
        return Err(bad(arg, format!("{v} is not a finite number")));
    }
    Ok(v)
}

/// A `str` argument: a `ValueError` naming `arg` for anything else.
fn text(x: &Bound<'_, PyAny>, arg: &str) -> PyResult<String> {
    x.extract::<String>()
        .map_err(|_| bad(arg, format!("{} is not a string", shown(x))))
}

/// Lists of whole numbers in `[0, hi]` (covers, blocks).
fn whole_lists(x: &Bound<'_, PyAny>, arg: &str, hi: u64) -> PyResult<Vec<Vec<u64>>> {
    let outer = x
        .try_iter()
        .map_err(|_| bad(arg, format!("{} is not a list of lists", shown(x))))?;
    let mut out = Vec::new();
    for (i, row) in outer.enumerate() {
        let row = row?;
        let inner = row
            .try_iter()
            .map_err(|_| bad(arg, format!("entry {i} = {} is not a list", shown(&row))))?;
        let mut v = Vec::new();
        for item in inner {
            v.push(whole(&item?, &format!("{arg}[{i}]"), 0, hi)?);
        }
        out.push(v);
    }
    Ok(out)
}

/// A list of whole numbers in `[0, hi]` (capacities).
fn whole_list(x: &Bound<'_, PyAny>, arg: &str, hi: u64) -> PyResult<Vec<u64>> {
    let it = x
        .try_iter()
        .map_err(|_| bad(arg, format!("{} is not a list", shown(x))))?;
    it.enumerate()
        .map(|(i, v)| whole(&v?, &format!("{arg}[{i}]"), 0, hi))
        .collect()
}

/// The `DecayFamily` behind `x`: a `ValueError` naming `family` for anything else.
fn decay<'a, 'py>(x: &'a Bound<'py, PyAny>) -> PyResult<&'a Bound<'py, PyDecayFamily>> {
    x.cast::<PyDecayFamily>()
        .map_err(|_| bad("family", format!("{} is not a dol.DecayFamily", shown(x))))
}

/// The largest weight the Python API accepts: sums of weights near `f64`'s largest overflow,
/// and decisions do not depend on the weights' scale.
const MAX_WEIGHT: f64 = 1e100;

/// Smoothed-greedy samples per row or call, as the trainer's `samples` (memory is rows ×
/// samples × parameters).
const MAX_SAMPLES: u64 = 10_000;

/// Entries (rows × samples × parameters) one `dol_step` may hold.
const MAX_STEP_ENTRIES: u128 = 200_000_000;

/// `x` as a float64 array of `ndim` dimensions, every entry finite.
fn floats(x: &Bound<'_, PyAny>, name: &str, ndim: usize) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let np = x.py().import("numpy")?;
    let arr = np
        .call_method1("asarray", (x, "float64"))
        .map_err(|e| bad(name, format!("cannot be read as numbers ({e})")))?;
    let arr: PyReadonlyArrayDyn<'_, f64> = arr
        .extract()
        .map_err(|e| bad(name, format!("cannot be read as a float64 array ({e})")))?;
    let view = arr.as_array();
    if view.ndim() != ndim {
        return Err(bad(
            name,
            format!(
                "must have {ndim} dimension(s), got shape {:?}",
                view.shape()
            ),
        ));
    }
    if let Some((i, v)) = view.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(bad(
            name,
            format!("entry {i} (flat) is {v}, not a finite number"),
        ));
    }
    Ok((view.shape().to_vec(), view.iter().copied().collect()))
}

fn vector(x: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    Ok(floats(x, name, 1)?.1)
}

fn matrix(x: &Bound<'_, PyAny>, name: &str) -> PyResult<Array2<f64>> {
    let (shape, data) = floats(x, name, 2)?;
    Array2::from_shape_vec((shape[0], shape[1]), data).map_err(|e| bad(name, e))
}

/// A matrix of non-negative whole numbers (counts, item indices).
fn whole_matrix(x: &Bound<'_, PyAny>, name: &str) -> PyResult<Array2<u64>> {
    let m = matrix(x, name)?;
    if let Some(v) = m
        .iter()
        .find(|v| v.fract() != 0.0 || **v < 0.0 || **v > u32::MAX as f64)
    {
        return Err(bad(name, format!("{v} is not a non-negative whole number")));
    }
    Ok(m.mapv(|v| v as u64))
}

/// A selection: distinct item indices below `n`.
fn selection(x: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<usize>> {
    let v = vector(x, name)?;
    let mut items = Vec::with_capacity(v.len());
    for (i, &x) in v.iter().enumerate() {
        if x.fract() != 0.0 || x < 0.0 || x >= n as f64 {
            return Err(bad(
                name,
                format!("entry {i} = {x} is not an item in 0..{n}"),
            ));
        }
        let item = x as usize;
        if items.contains(&item) {
            return Err(bad(name, format!("item {item} appears twice")));
        }
        items.push(item);
    }
    Ok(items)
}

fn weights_of(w: &Bound<'_, PyAny>, name: &str, p: usize) -> PyResult<Vec<f64>> {
    let w = vector(w, name)?;
    if w.len() != p {
        return Err(bad(
            name,
            format!("has length {}, the objective has {p} parameters", w.len()),
        ));
    }
    check_weights(w.iter(), name)?;
    Ok(w)
}

/// Weights must lie in `[0, MAX_WEIGHT]`.
fn check_weights<'a>(w: impl Iterator<Item = &'a f64>, name: &str) -> PyResult<()> {
    for &v in w {
        if v < 0.0 {
            return Err(bad(name, format!("weights must be ≥ 0, got {v}")));
        }
        if v > MAX_WEIGHT {
            return Err(bad(
                name,
                format!(
                    "{v:e} exceeds {MAX_WEIGHT:e}, where sums of weights overflow; divide the weights by a common factor (the decisions do not change)"
                ),
            ));
        }
    }
    Ok(())
}

/// Refuses a result that is not finite, which finite inputs in range should never give.
fn finite_result<'a>(v: impl IntoIterator<Item = &'a f64>, arg: &str) -> PyResult<()> {
    if v.into_iter().any(|x| !x.is_finite()) {
        return Err(bad(
            arg,
            "the result is not finite (weights too large against epsilon?): scale the weights down or raise epsilon",
        ));
    }
    Ok(())
}

/// The paper's family `f(S, w) = Σ_i Σ_j w_ij h_γj(ψ_i(S))` over the parts of a partition:
/// `counts[t, i]` is how many vertices of part `i` item `t` covers; weights are part-major,
/// `w[i * len(gammas) + j]`.
#[pyclass(name = "DecayFamily", module = "dol", frozen)]
struct PyDecayFamily {
    inner: DecayFamily,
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

fn concave_of(name: &str) -> PyResult<Concave> {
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
struct PyFeatureBased {
    inner: FeatureBased,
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
struct PyCoverage {
    inner: WeightedCoverage,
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

/// A cardinality or partition-matroid constraint.
enum Cons {
    Card(Cardinality),
    Part(PartitionMatroid),
}

fn constraint(
    n: usize,
    k: Option<&Bound<'_, PyAny>>,
    blocks: Option<&Bound<'_, PyAny>>,
    capacities: Option<&Bound<'_, PyAny>>,
) -> PyResult<Cons> {
    let k = k
        .map(|k| whole(k, "k", 0, n as u64))
        .transpose()?
        .map(|k| k as usize);
    let blocks = blocks
        .map(|b| whole_lists(b, "blocks", n.saturating_sub(1) as u64))
        .transpose()?
        .map(|b| {
            b.into_iter()
                .map(|v| v.into_iter().map(|x| x as usize).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        });
    let capacities = capacities
        .map(|c| whole_list(c, "capacities", n as u64))
        .transpose()?
        .map(|c| c.into_iter().map(|x| x as usize).collect::<Vec<_>>());
    match (k, blocks, capacities) {
        (Some(k), None, None) => {
            if k > n {
                return Err(bad("k", format!("{k} exceeds the {n} items")));
            }
            Ok(Cons::Card(Cardinality::new(n, k).map_err(lib("k"))?))
        }
        (None, Some(b), Some(c)) => Ok(Cons::Part(
            PartitionMatroid::new(&b, &c).map_err(lib("blocks/capacities"))?,
        )),
        _ => Err(bad(
            "k",
            "give either k (a cardinality constraint) or blocks and capacities (a partition matroid)",
        )),
    }
}

/// Runs `$body` with `$o` bound to the objective behind `$obj` (with weights `$w` for a
/// `DecayFamily`) and `$c` to the constraint.
macro_rules! dispatch {
    ($obj:expr, $w:expr, $cons:expr, |$o:ident, $c:ident| $body:expr) => {{
        let cons = $cons;
        if let Ok(f) = $obj.cast::<PyDecayFamily>() {
            let f = f.get();
            let Some(w) = $w else {
                return Err(bad("w", "a DecayFamily needs its weights w"));
            };
            let w = weights_of(w, "w", f.inner.n_params())?;
            let decay = f.inner.with_weights(&w).map_err(lib("w"))?;
            let $o = &decay;
            match &cons {
                Cons::Card($c) => $body,
                Cons::Part($c) => $body,
            }
        } else if let Ok(f) = $obj.cast::<PyFeatureBased>() {
            let $o = &f.get().inner;
            match &cons {
                Cons::Card($c) => $body,
                Cons::Part($c) => $body,
            }
        } else if let Ok(f) = $obj.cast::<PyCoverage>() {
            let $o = &f.get().inner;
            match &cons {
                Cons::Card($c) => $body,
                Cons::Part($c) => $body,
            }
        } else {
            return Err(bad(
                "objective",
                "must be a DecayFamily, FeatureBased or WeightedCoverage",
            ));
        }
    }};
}

fn n_items_of(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    if let Ok(f) = obj.cast::<PyDecayFamily>() {
        Ok(f.get().inner.n_items())
    } else if let Ok(f) = obj.cast::<PyFeatureBased>() {
        Ok(f.get().inner.n_items())
    } else if let Ok(f) = obj.cast::<PyCoverage>() {
        Ok(f.get().inner.n_items())
    } else {
        Err(bad(
            "objective",
            "must be a DecayFamily, FeatureBased or WeightedCoverage",
        ))
    }
}

/// Greedy (`lazy = True`: lazy greedy, the same selection) under `k` or a partition matroid.
/// Returns `(items, value)`.
#[pyfunction]
#[pyo3(signature = (objective, k = None, *, w = None, blocks = None, capacities = None, lazy = false))]
fn greedy(
    objective: &Bound<'_, PyAny>,
    k: Option<&Bound<'_, PyAny>>,
    w: Option<&Bound<'_, PyAny>>,
    blocks: Option<&Bound<'_, PyAny>>,
    capacities: Option<&Bound<'_, PyAny>>,
    lazy: bool,
) -> PyResult<(Vec<usize>, f64)> {
    let n = n_items_of(objective)?;
    dispatch!(
        objective,
        w,
        constraint(n, k, blocks, capacities)?,
        |o, c| {
            let s = if lazy {
                lazy_greedy(o, c)
            } else {
                dol_submod::greedy(o, c)
            }
            .map_err(lib("objective"))?;
            Ok((s.items, s.value))
        }
    )
}

/// The best selection by `how`: `"exact"` (every feasible selection, by branch and bound;
/// refused beyond 2·10⁷ candidate sets), `"local-search"` (greedy, then best-improvement swaps) or
/// `"greedy"`, under `k` or a partition matroid. Returns `(items, value)`.
#[pyfunction]
#[pyo3(signature = (objective, k = None, *, w = None, blocks = None, capacities = None, how = None))]
fn maximize(
    objective: &Bound<'_, PyAny>,
    k: Option<&Bound<'_, PyAny>>,
    w: Option<&Bound<'_, PyAny>>,
    blocks: Option<&Bound<'_, PyAny>>,
    capacities: Option<&Bound<'_, PyAny>>,
    how: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Vec<usize>, f64)> {
    let how = match how.map(|h| text(h, "how")).transpose()?.as_deref() {
        None | Some("exact") => dol_submod::Maximizer::Exact,
        Some("local-search") => dol_submod::Maximizer::LocalSearch,
        Some("greedy") => dol_submod::Maximizer::Greedy,
        Some(other) => {
            return Err(bad(
                "how",
                format!("`{other}`: exact, local-search or greedy"),
            ));
        }
    };
    let n = n_items_of(objective)?;
    dispatch!(
        objective,
        w,
        constraint(n, k, blocks, capacities)?,
        |o, c| {
            let s = dol_submod::maximize(o, c, how).map_err(lib("k"))?;
            Ok((s.items, s.value))
        }
    )
}

/// Stochastic greedy (Mirzasoleiman et al. 2015) with sample error `delta`.
#[pyfunction]
#[pyo3(signature = (objective, k, *, w = None, delta = None, seed = None))]
fn stochastic(
    objective: &Bound<'_, PyAny>,
    k: &Bound<'_, PyAny>,
    w: Option<&Bound<'_, PyAny>>,
    delta: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Vec<usize>, f64)> {
    let n = n_items_of(objective)?;
    let delta = delta.map_or(Ok(0.1), |d| real(d, "delta"))?;
    if !(delta > 0.0 && delta < 1.0) {
        return Err(bad("delta", format!("{delta} must lie in (0, 1)")));
    }
    let seed = whole_or(seed, "seed", 0, (0, u64::MAX))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    dispatch!(objective, w, constraint(n, Some(k), None, None)?, |o, c| {
        let s = stochastic_greedy(o, c, delta, &mut rng).map_err(lib("objective"))?;
        Ok((s.items, s.value))
    })
}

/// The smoothed greedy of Sakaue (AISTATS 2021) on a `DecayFamily` under a cardinality
/// constraint: each step draws an item with probability `softmax(gains / ε)` (entropy) or its
/// sparse analogue (quadratic), which makes `E[f(S, w_true)]` differentiable in `ŵ`.
#[pyclass(name = "SmoothedGreedy", module = "dol", frozen)]
struct PySmoothed {
    inner: dol_submod::SmoothedGreedy,
}

/// The per-instance ChaCha8 generator of `dol_step` and `sample`: `seed`, stream `b`.
fn rng_of(seed: u64, b: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(b);
    rng
}

#[pymethods]
impl PySmoothed {
    #[new]
    #[pyo3(signature = (epsilon, regularizer = None))]
    fn new(epsilon: &Bound<'_, PyAny>, regularizer: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let epsilon = real(epsilon, "epsilon")?;
        let regularizer = match regularizer {
            Some(r) => text(r, "regularizer")?,
            None => "entropy".into(),
        };
        let reg = match regularizer.as_str() {
            "entropy" => Regularizer::Entropy,
            "quadratic" => Regularizer::Quadratic,
            other => {
                return Err(bad(
                    "regularizer",
                    format!("`{other}`: entropy or quadratic"),
                ));
            }
        };
        // Below 1e-6 the softmax's 1/ε overflows gains of ordinary size (the trainer's bound).
        if !(1e-6..=1e6).contains(&epsilon) {
            return Err(bad(
                "epsilon",
                format!("{epsilon:e} must lie in [1e-6, 1e6]"),
            ));
        }
        Ok(Self {
            inner: dol_submod::SmoothedGreedy::new(reg, epsilon).map_err(lib("epsilon"))?,
        })
    }

    /// ε.
    #[getter]
    fn epsilon(&self) -> f64 {
        self.inner.epsilon()
    }

    /// `n` samples: `(items (n, k) int64, ln_prob (n,), grad_ln_prob (n, P), features (n, P))`.
    #[pyo3(signature = (family, w, k, n = None, seed = None))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        family: &Bound<'py, PyAny>,
        w: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        n: Option<&Bound<'py, PyAny>>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let fam = &decay(family)?.get().inner;
        let w = weights_of(w, "w", fam.n_params())?;
        let k = whole(k, "k", 1, fam.n_items() as u64)? as usize;
        let cons = card(fam.n_items(), k)?;
        let n = whole_or(n, "n", 10, (1, MAX_SAMPLES))? as usize;
        let seed = whole_or(seed, "seed", 0, (0, u64::MAX))?;
        let f = fam.with_weights(&w).map_err(lib("w"))?;
        let mut samples = vec![GradSample::default(); n];
        let mut rng = rng_of(seed, 0);
        self.inner
            .sample_many_with_gradient(&f, &cons, &mut rng, &mut Scratch::new(), &mut samples)
            .map_err(lib("w"))?;
        let p = fam.n_params();
        finite_result(samples.iter().map(|s| &s.ln_prob), "w")?;
        finite_result(samples.iter().flat_map(|s| &s.grad_ln_prob), "w")?;
        let items = Array2::from_shape_fn((n, k), |(i, j)| samples[i].items[j] as i64);
        let ln = Array1::from_iter(samples.iter().map(|s| s.ln_prob));
        let g = Array2::from_shape_fn((n, p), |(i, j)| samples[i].grad_ln_prob[j]);
        let phi = Array2::from_shape_fn((n, p), |(i, j)| samples[i].features[j]);
        Ok((
            items.into_pyarray(py),
            ln.into_pyarray(py),
            g.into_pyarray(py),
            phi.into_pyarray(py),
        )
            .into_pyobject(py)?
            .into_any())
    }

    /// Every sequence of positive probability: `(items (m, k) int64, prob (m,))`. Small instances
    /// only (at most 10⁶ sequences).
    fn distribution<'py>(
        &self,
        py: Python<'py>,
        family: &Bound<'py, PyAny>,
        w: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let fam = &decay(family)?.get().inner;
        let w = weights_of(w, "w", fam.n_params())?;
        let k = whole(k, "k", 1, fam.n_items() as u64)? as usize;
        let cons = card(fam.n_items(), k)?;
        check_enumerable(fam.n_items(), k)?;
        let f = fam.with_weights(&w).map_err(lib("w"))?;
        let out = self.inner.distribution(&f, &cons).map_err(lib("w"))?;
        let total: f64 = out.iter().map(|o| o.prob).sum();
        finite_result(out.iter().map(|o| &o.prob), "w")?;
        if (total - 1.0).abs() > 1e-6 {
            return Err(bad(
                "w",
                format!(
                    "the probabilities sum to {total}, not 1 (weights too large against epsilon?)"
                ),
            ));
        }
        let items = Array2::from_shape_fn((out.len(), k), |(i, j)| {
            out[i].items.get(j).map_or(-1, |&v| v as i64)
        });
        let prob = Array1::from_iter(out.iter().map(|o| o.prob));
        Ok((items.into_pyarray(py), prob.into_pyarray(py))
            .into_pyobject(py)?
            .into_any())
    }

    /// The exact `E[f(S, w_true)]` for `S` drawn under `w_hat`, and its gradient in `w_hat`
    /// (by enumeration; small instances only).
    fn expected_value<'py>(
        &self,
        py: Python<'py>,
        family: &Bound<'py, PyAny>,
        w_hat: &Bound<'py, PyAny>,
        w_true: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        let fam = &decay(family)?.get().inner;
        let wh = weights_of(w_hat, "w_hat", fam.n_params())?;
        let wt = weights_of(w_true, "w_true", fam.n_params())?;
        let k = whole(k, "k", 1, fam.n_items() as u64)? as usize;
        let cons = card(fam.n_items(), k)?;
        check_enumerable(fam.n_items(), k)?;
        let f = fam.with_weights(&wh).map_err(lib("w_hat"))?;
        let truth = fam.with_weights(&wt).map_err(lib("w_true"))?;
        let (v, g) = dol_submod::exact_gradient(&self.inner, &f, &cons, |s| {
            truth.value(s).unwrap_or(f64::NAN)
        })
        .map_err(lib("w_hat"))?;
        finite_result(std::iter::once(&v).chain(&g), "w_hat")?;
        Ok((v, g.into_pyarray(py)))
    }

    /// One batched decision-oriented step: for each row `b` of `w_hat` (B, P), `samples`
    /// smoothed-greedy selections of `k` items, their values `Q` (`w_true[b] · φ(S)`, or
    /// `value(b, selections)` from a Python callable), and the score-function gradient with the
    /// leave-one-out baseline. Returns `(loss (B,), grad (B, P))` with `loss = −mean Q` (to
    /// minimise) and `grad = ∂loss/∂ŵ`. Row `b` draws from ChaCha8 stream `b` of `seed`, so the
    /// result does not depend on the number of threads. The GIL is released while sampling.
    #[pyo3(signature = (family, w_hat, k, *, w_true = None, value = None, samples = None, seed = None))]
    #[expect(clippy::too_many_arguments, reason = "Python keyword arguments")]
    fn dol_step<'py>(
        &self,
        py: Python<'py>,
        family: &Bound<'py, PyAny>,
        w_hat: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        w_true: Option<&Bound<'py, PyAny>>,
        value: Option<&Bound<'py, PyAny>>,
        samples: Option<&Bound<'py, PyAny>>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<LossAndGradient<'py>> {
        let fam = &decay(family)?.get().inner;
        let p = fam.n_params();
        let k = whole(k, "k", 1, fam.n_items() as u64)? as usize;
        let samples = whole_or(samples, "samples", 10, (2, MAX_SAMPLES))? as usize;
        let seed = whole_or(seed, "seed", 0, (0, u64::MAX))?;
        if let Some(v) = value
            && !v.is_callable()
        {
            return Err(bad("value", format!("{} is not callable", shown(v))));
        }
        let wh = matrix(w_hat, "w_hat")?;
        if wh.ncols() != p {
            return Err(bad(
                "w_hat",
                format!("has {} columns, the family has {p} parameters", wh.ncols()),
            ));
        }
        check_weights(wh.iter(), "w_hat")?;
        let cons = card(fam.n_items(), k)?;
        let b = wh.nrows();
        let entries = b as u128 * samples as u128 * (p + k) as u128;
        if entries > MAX_STEP_ENTRIES {
            return Err(bad(
                "samples",
                format!(
                    "{b} rows × {samples} samples × {p} parameters is {entries} numbers in memory, more than {MAX_STEP_ENTRIES}; split the batch"
                ),
            ));
        }
        let wt = match (w_true, value) {
            (Some(t), None) => {
                let t = matrix(t, "w_true")?;
                if t.dim() != (b, p) {
                    return Err(bad(
                        "w_true",
                        format!("has shape {:?}, w_hat has ({b}, {p})", t.dim()),
                    ));
                }
                check_weights(t.iter(), "w_true")?;
                Some(t)
            }
            (None, Some(_)) => None,
            _ => return Err(bad("w_true", "give exactly one of w_true and value")),
        };
        let sg = &self.inner;
        let threads = rayon::current_num_threads();
        // At most four pieces per thread: a row takes a few µs, and finer splits cost more in
        // stealing than they gain (as `dol bench smoothed-greedy` measured).
        let min_len = b.div_ceil(4 * threads).max(1);
        // Row i's samples, from ChaCha8 stream i of the seed, into `out`.
        let draw = |i: usize, scratch: &mut Scratch, out: &mut [GradSample]| {
            let row = wh.row(i).to_vec();
            let f = fam.with_weights(&row)?;
            sg.sample_many_with_gradient(&f, &cons, &mut rng_of(seed, i as u64), scratch, out)
        };
        // Rows go in chunks, each without the GIL, with Ctrl-C checked between them (a long
        // step stops within a chunk's time, not at its end).
        let chunk = (16 * threads).max(16);
        let grads: Vec<(f64, Vec<f64>)> = if let Some(t) = &wt {
            let mut grads = Vec::with_capacity(b);
            for start in (0..b).step_by(chunk) {
                let rows = start..(start + chunk).min(b);
                // One pass without the GIL: sample, value, score function, per row.
                let part: Vec<(f64, Vec<f64>)> = py
                    .detach(|| {
                        rows.into_par_iter()
                            .with_min_len(min_len)
                            .map_init(
                                || {
                                    (
                                        Scratch::new(),
                                        vec![GradSample::default(); samples],
                                        Vec::new(),
                                    )
                                },
                                |(scratch, drawn, q), i| {
                                    draw(i, scratch, drawn)?;
                                    q.clear();
                                    q.extend(drawn.iter().map(|x| {
                                        x.features
                                            .iter()
                                            .zip(t.row(i))
                                            .map(|(a, b)| a * b)
                                            .sum::<f64>()
                                    }));
                                    loss_and_gradient(q, drawn, p)
                                },
                            )
                            .collect::<Result<_, dol_submod::Error>>()
                    })
                    .map_err(lib("w_hat"))?;
                grads.extend(part);
                py.check_signals()?;
            }
            grads
        } else {
            let Some(cb) = value else {
                return Err(bad("w_true", "give exactly one of w_true and value"));
            };
            // Sampling without the GIL, the values from Python, then the gradients.
            let mut drawn: Vec<Vec<GradSample>> = Vec::with_capacity(b);
            for start in (0..b).step_by(chunk) {
                let rows = start..(start + chunk).min(b);
                let part: Vec<Vec<GradSample>> = py
                    .detach(|| {
                        rows.into_par_iter()
                            .with_min_len(min_len)
                            .map_init(Scratch::new, |scratch, i| {
                                let mut s = vec![GradSample::default(); samples];
                                draw(i, scratch, &mut s)?;
                                Ok(s)
                            })
                            .collect::<Result<_, dol_submod::Error>>()
                    })
                    .map_err(lib("w_hat"))?;
                drawn.extend(part);
                py.check_signals()?;
            }
            let mut q = Vec::with_capacity(b);
            for (i, s) in drawn.iter().enumerate() {
                let sel = Array2::from_shape_fn((samples, k), |(r, j)| s[r].items[j] as i64);
                let got = cb.call1((i, sel.into_pyarray(py)))?;
                let v = vector(&got, "value(b, selections)")?;
                if v.len() != samples {
                    return Err(bad(
                        "value(b, selections)",
                        format!("returned {} values for {samples} selections", v.len()),
                    ));
                }
                q.push(v);
            }
            py.detach(|| {
                drawn
                    .par_iter()
                    .zip(&q)
                    .map(|(s, q)| loss_and_gradient(q, s, p))
                    .collect::<Result<_, dol_submod::Error>>()
            })
            .map_err(lib("value"))?
        };
        let culprit = if wt.is_some() { "w_hat" } else { "value" };
        finite_result(grads.iter().map(|g| &g.0), culprit)?;
        finite_result(grads.iter().flat_map(|g| &g.1), culprit)?;
        let loss = Array1::from_iter(grads.iter().map(|g| g.0));
        let grad = Array2::from_shape_fn((b, p), |(i, j)| grads[i].1[j]);
        Ok((loss.into_pyarray(py), grad.into_pyarray(py)))
    }
}

/// `(−mean Q, −∇ mean Q)` of one row from its samples and their values.
fn loss_and_gradient(
    q: &[f64],
    drawn: &[GradSample],
    p: usize,
) -> Result<(f64, Vec<f64>), dol_submod::Error> {
    let scores: Vec<&[f64]> = drawn.iter().map(|x| x.grad_ln_prob.as_slice()).collect();
    let mut g = vec![0.0; p];
    score_function(q, &scores, Baseline::LeaveOneOut, &mut g)?;
    let mean = q.iter().sum::<f64>() / q.len() as f64;
    Ok((-mean, g.into_iter().map(|v| -v).collect()))
}

/// `(loss (B,), grad (B, P))` of [`PySmoothed::dol_step`].
type LossAndGradient<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

fn card(n: usize, k: usize) -> PyResult<Cardinality> {
    if k == 0 || k > n {
        return Err(bad(
            "k",
            format!("{k} must lie in 1..={n} (the number of items)"),
        ));
    }
    Cardinality::new(n, k).map_err(lib("k"))
}

fn check_enumerable(n: usize, k: usize) -> PyResult<()> {
    let count = (0..k).map(|i| (n - i) as f64).product::<f64>();
    if count > 1e6 {
        return Err(bad(
            "k",
            format!(
                "{count:.0} sequences of {k} of {n} items: too many to enumerate (at most 10⁶)"
            ),
        ));
    }
    Ok(())
}

/// A mobile-charging world: the road network, its partition, the candidate tours; one setting
/// (UAVs, UGVs) of an experiment config.
#[pyclass(name = "World", module = "dol", frozen)]
struct PyWorld {
    world: dol_sim::World,
    config: dol_experiment::config::ReproConfig,
    setting: dol_experiment::config::Setting,
    /// What its rollouts carry to be recognised: a hash of the world's config and setting.
    fingerprint: u64,
}

/// A context: the UAVs' circles and the wind.
#[pyclass(name = "Context", module = "dol", frozen)]
#[derive(Clone)]
struct PyContext {
    inner: Context,
}

#[pymethods]
impl PyContext {
    /// The context vector `z = [C_x¹, C_y¹, r¹, …, C_xⁿ, C_yⁿ, rⁿ, a, b, ω_o]`.
    fn features<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.features().into_pyarray(py)
    }

    /// The circles `(n_uavs, 3)`: centre x, centre y, radius (m).
    fn circles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = &self.inner.circles;
        Array2::from_shape_fn((c.len(), 3), |(i, j)| match j {
            0 => c[i].centre_m[0],
            1 => c[i].centre_m[1],
            _ => c[i].radius_m,
        })
        .into_pyarray(py)
    }
}

/// Rollouts of one context: where and when each UAV landed.
#[pyclass(name = "Rollouts", module = "dol", frozen)]
struct PyRollouts {
    inner: Rollouts,
    /// The fingerprint of the world that simulated them.
    world: u64,
}

#[pymethods]
impl PyRollouts {
    /// `(rollouts, uavs)` landing vertex, −1 where a UAV was stranded or never triggered.
    fn landing_vertex<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let r = &self.inner;
        Array2::from_shape_fn((r.n_rollouts, r.n_uavs), |(i, u)| {
            r.landings[i * r.n_uavs + u].vertex.map_or(-1, |v| v as i64)
        })
        .into_pyarray(py)
    }

    /// `(rollouts, uavs)` landing time (s).
    fn landing_time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let r = &self.inner;
        Array2::from_shape_fn((r.n_rollouts, r.n_uavs), |(i, u)| {
            r.landings[i * r.n_uavs + u].time_s
        })
        .into_pyarray(py)
    }
}

/// An experiment config read from the file `path`, errors naming `arg`.
fn config_file(path: &str, arg: &'static str) -> PyResult<dol_experiment::config::ReproConfig> {
    dol_experiment::config::load(Some(std::path::Path::new(path)), false)
        .map_err(|e| bad(arg, chain(&e)))
}

impl PyWorld {
    /// The world of `setting` (default `(10, 3)`) in `cfg`, checked as the CLI checks it.
    fn build(
        cfg: dol_experiment::config::ReproConfig,
        setting: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let setting: (usize, usize) = match setting {
            None => (10, 3),
            Some(s) => {
                let v = whole_list(s, "setting", u64::MAX)?;
                let [a, g] = v.as_slice() else {
                    return Err(bad(
                        "setting",
                        format!("{} is not a pair (n_a, n_g)", shown(s)),
                    ));
                };
                (*a as usize, *g as usize)
            }
        };
        Self::of_setting(cfg, setting)
    }

    /// The world of `(n_a, n_g)` in `cfg`, checked as the CLI checks it.
    fn of_setting(
        cfg: dol_experiment::config::ReproConfig,
        setting: (usize, usize),
    ) -> PyResult<Self> {
        cfg.validate().map_err(|e| bad("config", chain(&e)))?;
        let s = dol_experiment::config::Setting {
            n_a: setting.0,
            n_g: setting.1,
        };
        if s.n_a == 0 || s.n_g == 0 {
            return Err(bad("setting", "n_a and n_g must be at least 1"));
        }
        cfg.check_setting(s)
            .map_err(|e| bad("setting", chain(&e)))?;
        let world = s.world(&cfg).map_err(|e| bad("config", chain(&e)))?;
        // Within one process: std's SipHash with its fixed keys, over the config as Debug prints it.
        let mut h = std::hash::DefaultHasher::new();
        std::hash::Hash::hash(&format!("{:?} {:?}", world.config(), s), &mut h);
        Ok(Self {
            world,
            config: cfg,
            setting: s,
            fingerprint: std::hash::Hasher::finish(&h),
        })
    }
}

#[pymethods]
impl PyWorld {
    /// The world of `setting = (n_a, n_g)` in an experiment config: TOML text, a path to a TOML
    /// file, or `None` for the bundled paper scenario (as `dol generate --config`). A string is
    /// a path when a file of that name exists (or when it is one line ending in `.toml`), else
    /// TOML text; `World.from_file` and `World.from_toml` say which without guessing.
    #[new]
    #[pyo3(signature = (config = None, setting = None))]
    fn new(
        config: Option<&Bound<'_, PyAny>>,
        setting: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let config = config.map(|c| text(c, "config")).transpose()?;
        // A string of one line ending in `.toml` is meant as a path: a missing file is then
        // named as such, not parsed as TOML.
        if let Some(c) = config.as_deref()
            && !c.contains('\n')
            && c.trim_end().ends_with(".toml")
            && !std::path::Path::new(c).is_file()
        {
            return Err(bad("config", format!("{c} is not a file")));
        }
        let cfg = match config.as_deref() {
            None => dol_experiment::config::ReproConfig::default(),
            Some(c) if std::path::Path::new(c).is_file() => config_file(c, "config")?,
            Some(text) => toml::from_str(text).map_err(|e| bad("config", e))?,
        };
        Self::build(cfg, setting)
    }

    /// The world of `setting` in the experiment config file `path` (a `str` or `os.PathLike`);
    /// road CSV paths in it are relative to the file, as for `dol reproduce --config`.
    #[staticmethod]
    #[pyo3(signature = (path, setting = None))]
    fn from_file(path: &Bound<'_, PyAny>, setting: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let os = path.py().import("os")?;
        let fspath = os
            .call_method1("fspath", (path,))
            .map_err(|_| bad("path", format!("{} is not a path", shown(path))))?;
        let p = text(&fspath, "path")?;
        if !std::path::Path::new(&p).is_file() {
            return Err(bad("path", format!("{p} is not a file")));
        }
        Self::build(config_file(&p, "path")?, setting)
    }

    /// The world of `setting` in an experiment config given as TOML text.
    #[staticmethod]
    #[pyo3(signature = (text, setting = None))]
    fn from_toml(text: &Bound<'_, PyAny>, setting: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let t = self::text(text, "text")?;
        let cfg = toml::from_str(&t).map_err(|e| bad("text", dol_sim::config::toml_reason(&e)))?;
        Self::build(cfg, setting)
    }

    /// The world a data folder of `dol generate` was made in: its `config.toml` (the config,
    /// `n_a`, `n_g`), with the road CSVs it names.
    #[staticmethod]
    fn from_data_folder(path: &Bound<'_, PyAny>) -> PyResult<Self> {
        /// What `dol generate` writes as a data folder's `config.toml`.
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Made {
            n_a: usize,
            n_g: usize,
            #[expect(dead_code, reason = "read to check the file; the world needs no seed")]
            seed: u64,
            config: dol_experiment::config::ReproConfig,
        }
        let os = path.py().import("os")?;
        let fspath = os
            .call_method1("fspath", (path,))
            .map_err(|_| bad("path", format!("{} is not a path", shown(path))))?;
        let file = std::path::Path::new(&text(&fspath, "path")?).join("config.toml");
        let t = std::fs::read_to_string(&file)
            .map_err(|e| bad("path", format!("cannot read {}: {e}", file.display())))?;
        let made: Made = toml::from_str(&t).map_err(|e| {
            bad(
                "path",
                format!("{}: {}", file.display(), dol_sim::config::toml_reason(&e)),
            )
        })?;
        Self::of_setting(made.config, (made.n_a, made.n_g))
    }

    /// The expected number of UAVs recharged by the tours `selection` over landings given as
    /// arrays (rollouts × UAVs: the vertex, −1 where stranded, and the time in seconds), under
    /// this world's `recharge.mode`, exactly as `dol evaluate` counts them.
    fn recharged(
        &self,
        landing_vertex: &Bound<'_, PyAny>,
        landing_time_s: &Bound<'_, PyAny>,
        selection: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let vertex = matrix(landing_vertex, "landing_vertex")?;
        let time = matrix(landing_time_s, "landing_time_s")?;
        if vertex.dim() != time.dim() {
            return Err(bad(
                "landing_time_s",
                format!(
                    "has shape {:?}, landing_vertex {:?}",
                    time.shape(),
                    vertex.shape()
                ),
            ));
        }
        let (r, u) = vertex.dim();
        if u != self.setting.n_a {
            return Err(bad(
                "landing_vertex",
                format!(
                    "has {u} UAVs per rollout; this World has {}",
                    self.setting.n_a
                ),
            ));
        }
        let n = self.world.road().n_vertices();
        let mut landings = Vec::with_capacity(r * u);
        for ((&v, &t), k) in vertex.iter().zip(&time).zip(0..) {
            if v.fract() != 0.0 || v < -1.0 || v >= n as f64 {
                return Err(bad(
                    "landing_vertex",
                    format!("entry {k} (flat) = {v} is neither a vertex in 0..{n} nor −1"),
                ));
            }
            if t < 0.0 {
                return Err(bad(
                    "landing_time_s",
                    format!("entry {k} (flat) = {t} is negative"),
                ));
            }
            landings.push(dol_sim::Landing::recorded(
                (v >= 0.0).then_some(v as usize),
                t,
            ));
        }
        let rollouts = Rollouts {
            n_rollouts: r,
            n_uavs: u,
            landings,
        };
        let s = self::selection(selection, "selection", self.world.tours().len())?;
        let rc = &self.world.config().recharge;
        Ok(RechargeTable::new(&self.world, &rollouts, rc.mode, rc.max_wait_s).expected(&s))
    }

    /// Number of road vertices.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.world.road().n_vertices()
    }

    /// Number of candidate tours.
    #[getter]
    fn n_tours(&self) -> usize {
        self.world.tours().len()
    }

    /// UGVs: tours chosen per context.
    #[getter]
    fn n_g(&self) -> usize {
        self.setting.n_g
    }

    /// The vertices' coordinates `(V, 2)` (m).
    fn vertex_xy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let xy = self.world.road().xy();
        Array2::from_shape_fn((xy.len(), 2), |(i, j)| xy[i][j]).into_pyarray(py)
    }

    /// The part of each vertex `(V,)`.
    fn vertex_part<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        Array1::from_iter(self.world.partition().part.iter().map(|&p| p as i64)).into_pyarray(py)
    }

    /// The road vertices each tour visits (sorted, distinct), one array per tour.
    fn tour_vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let arrays: Vec<Bound<'py, PyArray1<i64>>> = self
            .world
            .tours()
            .iter()
            .map(|t| Array1::from_iter(t.vertices.iter().map(|&v| v as i64)).into_pyarray(py))
            .collect();
        PyList::new(py, arrays)
    }

    /// The tours' counts per part `(tours, parts)`: what `DecayFamily` is built from.
    fn counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let c = self.world.count_vectors();
        let parts = c.first().map_or(0, Vec::len);
        Array2::from_shape_fn((c.len(), parts), |(t, p)| i64::from(c[t][p])).into_pyarray(py)
    }

    /// The objective family of this world (the paper's Γ).
    fn family(&self) -> PyResult<PyDecayFamily> {
        Ok(PyDecayFamily {
            inner: dol_experiment::pipeline::family_of(&self.world).map_err(|e| bad("world", e))?,
        })
    }

    /// The contexts of a cell with seed `seed`, as `dol generate` draws them:
    /// `(train, val, test)` lists with the config's sizes.
    fn contexts(
        &self,
        seed: &Bound<'_, PyAny>,
    ) -> PyResult<(Vec<PyContext>, Vec<PyContext>, Vec<PyContext>)> {
        let seed = whole(seed, "seed", 0, u64::MAX)?;
        let [a, b, c] =
            dol_experiment::pipeline::contexts(&self.world, &self.config.experiment, seed);
        let wrap = |v: Vec<Context>| v.into_iter().map(|inner| PyContext { inner }).collect();
        Ok((wrap(a), wrap(b), wrap(c)))
    }

    /// Rollouts of `context`: `rollouts` flights of every UAV from the stream `(seed, index)`.
    /// `dol generate` uses index `2 (first + i)` for the fit rollouts of context `i` of a split and
    /// `2 (first + i) + 1` for the test contexts' evaluation, with `first` = 0, 2²⁰, 2²¹ for
    /// train, val, test (`split_offset`).
    #[pyo3(signature = (context, rollouts, seed = None, index = None))]
    fn simulate(
        &self,
        py: Python<'_>,
        context: &Bound<'_, PyAny>,
        rollouts: &Bound<'_, PyAny>,
        seed: Option<&Bound<'_, PyAny>>,
        index: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyRollouts> {
        let context = context.cast::<PyContext>().map_err(|_| {
            bad(
                "context",
                format!("{} is not a dol.Context", shown(context)),
            )
        })?;
        let (lo, hi) = dol_sim::config::limits::ROLLOUTS;
        let rollouts = whole(rollouts, "rollouts", lo as u64, hi as u64)? as usize;
        let seed = whole_or(seed, "seed", 0, (0, u64::MAX))?;
        let index = whole_or(index, "index", 0, (0, u64::MAX))?;
        let ctx = context.get().inner.clone();
        let landings = rollouts as u128 * ctx.circles.len() as u128;
        if landings > dol_experiment::config::limits::LANDINGS {
            return Err(bad(
                "rollouts",
                format!(
                    "{rollouts} rollouts of {} UAVs are {landings} landings, more than {} (as dol's configs)",
                    ctx.circles.len(),
                    dol_experiment::config::limits::LANDINGS
                ),
            ));
        }
        let r = py
            .detach(|| dol_sim::simulate(&self.world, &ctx, rollouts, seed, index))
            .map_err(|e| bad("context", e))?;
        Ok(PyRollouts {
            inner: r,
            world: self.fingerprint,
        })
    }

    /// The expected number of UAVs recharged by the tours `selection` over `rollouts`.
    fn expected_recharged(
        &self,
        rollouts: &Bound<'_, PyAny>,
        selection: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let rollouts = rollouts.cast::<PyRollouts>().map_err(|_| {
            bad(
                "rollouts",
                format!("{} is not a dol.Rollouts", shown(rollouts)),
            )
        })?;
        let rollouts = rollouts.get();
        let n = self.world.road().n_vertices();
        if rollouts.world != self.fingerprint
            || rollouts.inner.n_uavs != self.setting.n_a
            || rollouts
                .inner
                .landings
                .iter()
                .any(|l| l.vertex.is_some_and(|v| v >= n))
        {
            return Err(bad(
                "rollouts",
                format!(
                    "these rollouts were simulated by a World of another config or setting ({} UAVs; this World has {} UAVs over {n} road vertices); simulate them with this World",
                    rollouts.inner.n_uavs, self.setting.n_a
                ),
            ));
        }
        let s = self::selection(selection, "selection", self.world.tours().len())?;
        let r = &self.world.config().recharge;
        let table = RechargeTable::new(&self.world, &rollouts.inner, r.mode, r.max_wait_s);
        Ok(table.expected(&s))
    }
}

/// The stream offset of a split's first context (`"train"`, `"val"`, `"test"`).
#[pyfunction]
fn split_offset(split: &Bound<'_, PyAny>) -> PyResult<u64> {
    use dol_experiment::pipeline::Split;
    Ok(match text(split, "split")?.as_str() {
        "train" => Split::Train,
        "val" => Split::Val,
        "test" => Split::Test,
        other => return Err(bad("split", format!("`{other}`: train, val or test"))),
    }
    .first_index())
}

/// The nonnegative ridge fit `min_{w ≥ 0} ‖Φw − f‖² + ξ‖w‖²` of `dol fit`: `features` (m, P),
/// `values` (m,). Returns `(w, r2)` (`r2` is NaN when the values do not vary).
#[pyfunction]
#[pyo3(signature = (features, values, ridge = None))]
fn fit_weights<'py>(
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

/// The Rust core of the `dol` Python package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDecayFamily>()?;
    m.add_class::<PyFeatureBased>()?;
    m.add_class::<PyCoverage>()?;
    m.add_class::<PySmoothed>()?;
    m.add_class::<PyWorld>()?;
    m.add_class::<PyContext>()?;
    m.add_class::<PyRollouts>()?;
    m.add_function(wrap_pyfunction!(greedy, m)?)?;
    m.add_function(wrap_pyfunction!(stochastic, m)?)?;
    m.add_function(wrap_pyfunction!(maximize, m)?)?;
    m.add_function(wrap_pyfunction!(fit_weights, m)?)?;
    m.add_function(wrap_pyfunction!(split_offset, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
