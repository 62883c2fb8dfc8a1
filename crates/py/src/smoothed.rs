//! The smoothed greedy: its samples, its exact distribution and expected value, and the batched
//! decision-oriented step.

use dol_submod::{
    Baseline, Cardinality, GradSample, LinearFamily, Objective, Regularizer, Scratch,
    score_function,
};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::args::{
    MAX_SAMPLES, MAX_STEP_ENTRIES, bad, check_weights, finite_result, keywords, kind, lib, matrix,
    real, shown, vector, weights_of, whole, whole_or,
};
use crate::objectives::{Families, family_objects, with_families};

/// The smoothed greedy of Sakaue (AISTATS 2021) on a `DecayFamily` under a cardinality
/// constraint: each step draws an item with probability `softmax(gains / ε)` (entropy) or its
/// sparse analogue (quadratic), which makes `E[f(S, w_true)]` differentiable in `ŵ`.
#[pyclass(name = "SmoothedGreedy", module = "dol", frozen)]
pub(crate) struct PySmoothed {
    inner: dol_submod::SmoothedGreedy,
}

/// The per-instance ChaCha8 generator of `dol_step` and `sample`: `seed`, stream `b`.
pub(crate) fn rng_of(seed: u64, b: u64) -> ChaCha8Rng {
    dol_streams::Purpose::Caller.rng(seed, b)
}

#[pymethods]
impl PySmoothed {
    #[new]
    #[pyo3(signature = (epsilon, regularizer = None))]
    fn new(epsilon: &Bound<'_, PyAny>, regularizer: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let epsilon = real(epsilon, "epsilon")?;
        let reg = kind(regularizer, "regularizer", Regularizer::Entropy)?;
        // Below 1e-6 the softmax's 1/ε overflows gains of ordinary size (the trainer's bound).
        let (lo, hi) = dol_submod::EPSILON;
        if !(lo..=hi).contains(&epsilon) {
            return Err(bad(
                "epsilon",
                format!(
                    "{} is out of range [1e-6, 1e6] (the smoothed greedy's)",
                    dol_text::number(epsilon)
                ),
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
        family: &Bound<'py, PyAny>,
        w: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        n: Option<&Bound<'py, PyAny>>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let objects = one_family(family)?;
        let n = whole_or(n, "n", 10, (1, MAX_SAMPLES))? as usize;
        let seed = whole_or(seed, "seed", 0, (0, u64::MAX))?;
        with_families!(Families::of(&objects, "family")?, |fams| self
            .sample_of(fams[0], w, k, n, seed))
    }

    /// Every sequence of positive probability: `(items (m, k) int64, prob (m,))`. Small instances
    /// only (at most 10⁶ sequences).
    fn distribution<'py>(
        &self,
        family: &Bound<'py, PyAny>,
        w: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let objects = one_family(family)?;
        with_families!(Families::of(&objects, "family")?, |fams| self
            .distribution_of(fams[0], w, k))
    }

    /// The exact `E[f(S, w_true)]` for `S` drawn under `w_hat`, and its gradient in `w_hat`
    /// (by enumeration; small instances only).
    fn expected_value<'py>(
        &self,
        family: &Bound<'py, PyAny>,
        w_hat: &Bound<'py, PyAny>,
        w_true: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        let objects = one_family(family)?;
        with_families!(Families::of(&objects, "family")?, |fams| self
            .expected_value_of(fams[0], w_hat, w_true, k))
    }

    /// One batched decision-oriented step: for each row `b` of `w_hat` (B, P), `samples`
    /// smoothed-greedy selections of `k` items, their values `Q` (`w_true[b] · φ(S)`, or
    /// `value(b, selections)` from a Python callable), and the score-function gradient with the
    /// leave-one-out baseline. Returns `(loss (B,), grad (B, P))` with `loss = −mean Q` (to
    /// minimise) and `grad = ∂loss/∂ŵ`. `family` is one family for every row, or a list of B
    /// families of one class (one instance per row, of any sizes): row `b` then reads the first
    /// `families[b].n_params` columns of `w_hat` and `w_true` (P is the largest), and its other
    /// columns get a zero gradient. Row `b` draws from ChaCha8 stream `b` of `seed`, so the
    /// result does not depend on the number of threads. The GIL is released while sampling.
    ///
    /// Keywords (all optional but one of `w_true` and `value`): `w_true`, `value`, `samples`
    /// (default 10), `seed` (default 0).
    #[pyo3(
        signature = (family, w_hat, k, **options),
        text_signature = "($self, family, w_hat, k, *, w_true=None, value=None, samples=10, seed=0)"
    )]
    fn dol_step<'py>(
        &self,
        family: &Bound<'py, PyAny>,
        w_hat: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<LossAndGradient<'py>> {
        let py = family.py();
        let options = StepOptions::of(options)?;
        let objects = family_objects(family, "family")?;
        let (b, grads) = with_families!(Families::of(&objects, "family")?, |fams| {
            let wh = matrix(w_hat, "w_hat")?;
            let rows = Rows::new(&fams, &wh, "w_hat", k)?;
            let grads = self.step_of(py, &rows, &wh, &options)?;
            (rows.p, grads)
        });
        let culprit = if options.value.is_some() {
            "value"
        } else {
            "w_hat"
        };
        finite_result(grads.iter().map(|g| &g.0), culprit)?;
        finite_result(grads.iter().flat_map(|g| &g.1), culprit)?;
        let loss = Array1::from_iter(grads.iter().map(|g| g.0));
        let grad = Array2::from_shape_fn((grads.len(), b), |(i, j)| {
            grads[i].1.get(j).copied().unwrap_or(0.0)
        });
        Ok((loss.into_pyarray(py), grad.into_pyarray(py)))
    }
}

/// The one family of `family` (the single-instance methods take no list).
fn one_family<'py>(family: &Bound<'py, PyAny>) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let objects = family_objects(family, "family")?;
    if objects.len() != 1 {
        return Err(bad(
            "family",
            "a list of families: this method takes one (dol_step takes one per row)",
        ));
    }
    Ok(objects)
}

/// The keywords of [`PySmoothed::dol_step`], read from its `**options`.
struct StepOptions<'py> {
    w_true: Option<Bound<'py, PyAny>>,
    value: Option<Bound<'py, PyAny>>,
    samples: usize,
    seed: u64,
}

impl StepOptions<'_> {
    /// `w_true` as a `(b, p)` matrix of valid weights, if given.
    fn w_true_of(&self, b: usize, p: usize) -> PyResult<Option<Array2<f64>>> {
        let Some(t) = &self.w_true else {
            return Ok(None);
        };
        let t = matrix(t, "w_true")?;
        if t.dim() != (b, p) {
            return Err(bad(
                "w_true",
                format!("has shape {:?}, w_hat has ({b}, {p})", t.dim()),
            ));
        }
        check_weights(t.iter(), "w_true")?;
        Ok(Some(t))
    }
}

/// Each row's values of its drawn selections, from the Python callback `value(b, selections)`
/// (`selections` a `samples × k` integer array), checked to be one per selection.
fn values_from(
    py: Python<'_>,
    value: &Bound<'_, PyAny>,
    drawn: &[Vec<GradSample>],
    samples: usize,
    k: usize,
) -> PyResult<Vec<Vec<f64>>> {
    let mut q = Vec::with_capacity(drawn.len());
    for (i, s) in drawn.iter().enumerate() {
        let sel = Array2::from_shape_fn((samples, k), |(r, j)| s[r].items[j] as i64);
        let got = value.call1((i, sel.into_pyarray(py)))?;
        let v = vector(&got, "value(b, selections)")?;
        if v.len() != samples {
            return Err(bad(
                "value(b, selections)",
                format!("returned {} values for {samples} selections", v.len()),
            ));
        }
        q.push(v);
    }
    Ok(q)
}

impl<'py> StepOptions<'py> {
    /// The keywords given, each checked; a `TypeError` for a keyword `dol_step` does not take,
    /// as Python gives for any function.
    fn of(options: Option<&Bound<'py, PyDict>>) -> PyResult<Self> {
        let mut given = keywords("dol_step", options, &["w_true", "value", "samples", "seed"])?;
        let out = Self {
            samples: whole_or(given.get("samples"), "samples", 10, (2, MAX_SAMPLES))? as usize,
            seed: whole_or(given.get("seed"), "seed", 0, (0, u64::MAX))?,
            w_true: given.remove("w_true"),
            value: given.remove("value"),
        };
        if let Some(v) = &out.value
            && !v.is_callable()
        {
            return Err(bad("value", format!("{} is not callable", shown(v))));
        }
        if out.w_true.is_some() == out.value.is_some() {
            return Err(bad("w_true", "give exactly one of w_true and value"));
        }
        Ok(out)
    }
}

/// The rows of a batch: each row's family (one for all, or one each) and the selection size.
pub(crate) struct Rows<'f, F> {
    families: &'f [&'f F],
    /// The widest row's parameters: the columns of the weights.
    pub(crate) p: usize,
    pub(crate) k: usize,
    cardinalities: Vec<Cardinality>,
}

impl<F: LinearFamily> Rows<'_, F> {
    /// Refuses a step whose samples' gradients would hold more than [`MAX_STEP_ENTRIES`]
    /// numbers: `b` rows of `samples` samples, each its family's parameters and `k` items.
    fn check_step_size(&self, b: usize, samples: usize) -> PyResult<()> {
        let entries: u128 = (0..b)
            .map(|i| samples as u128 * (self.of(i).0.n_params() + self.k) as u128)
            .sum();
        if entries > MAX_STEP_ENTRIES {
            return Err(bad(
                "samples",
                format!(
                    "{b} rows × {samples} samples × {} parameters is {entries} numbers in memory, more than {MAX_STEP_ENTRIES}; split the batch",
                    self.p
                ),
            ));
        }
        Ok(())
    }
}

impl<'f, F: LinearFamily> Rows<'f, F> {
    /// Checks `families` against the weights `w_hat` (B rows, as many columns as the widest
    /// family, named `arg` in errors) and `k`.
    pub(crate) fn new(
        families: &'f [&'f F],
        w_hat: &Array2<f64>,
        arg: &str,
        k: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let b = w_hat.nrows();
        if families.len() != 1 && families.len() != b {
            return Err(bad(
                "family",
                format!(
                    "{} families for {b} rows of {arg}: give one family, or one per row",
                    families.len()
                ),
            ));
        }
        let p = families.iter().map(|f| f.n_params()).max().unwrap_or(0);
        if w_hat.ncols() != p {
            let what = if families.len() == 1 {
                format!("the family has {p} parameters")
            } else {
                format!("the widest family has {p} parameters")
            };
            return Err(bad(arg, format!("has {} columns, {what}", w_hat.ncols())));
        }
        check_weights(w_hat.iter(), arg)?;
        let fewest = families.iter().map(|f| f.n_items()).min().unwrap_or(0);
        let k = whole(k, "k", 1, fewest as u64)? as usize;
        let cardinalities = families
            .iter()
            .map(|f| card(f.n_items(), k))
            .collect::<PyResult<_>>()?;
        Ok(Self {
            families,
            p,
            k,
            cardinalities,
        })
    }

    /// Row `i`'s family and its constraint.
    pub(crate) fn of(&self, i: usize) -> (&F, &Cardinality) {
        let at = if self.families.len() == 1 { 0 } else { i };
        (self.families[at], &self.cardinalities[at])
    }
}

impl PySmoothed {
    fn sample_of<'py, F: LinearFamily>(
        &self,
        fam: &F,
        w: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        n: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = w.py();
        let w = weights_of(w, "w", fam.n_params())?;
        let k = whole(k, "k", 1, fam.n_items() as u64)? as usize;
        let cons = card(fam.n_items(), k)?;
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

    fn distribution_of<'py, F: LinearFamily>(
        &self,
        fam: &F,
        w: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = w.py();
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

    fn expected_value_of<'py, F: LinearFamily>(
        &self,
        fam: &F,
        w_hat: &Bound<'py, PyAny>,
        w_true: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        let py = w_hat.py();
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

    /// The loss and gradient of every row of `w_hat` (each as long as its family's parameters).
    fn step_of<F: LinearFamily>(
        &self,
        py: Python<'_>,
        rows: &Rows<'_, F>,
        wh: &Array2<f64>,
        options: &StepOptions<'_>,
    ) -> PyResult<Vec<(f64, Vec<f64>)>> {
        let b = wh.nrows();
        let samples = options.samples;
        rows.check_step_size(b, samples)?;
        let wt = options.w_true_of(b, rows.p)?;
        let sg = &self.inner;
        let seed = options.seed;
        // Row i's samples, from ChaCha8 stream i of the seed, into `out`.
        let draw = |i: usize, scratch: &mut Scratch, out: &mut [GradSample]| {
            let (fam, cons) = rows.of(i);
            let row = wh.row(i).slice(ndarray::s![..fam.n_params()]).to_vec();
            let f = fam.with_weights(&row)?;
            sg.sample_many_with_gradient(&f, cons, &mut rng_of(seed, i as u64), scratch, out)
        };
        if let Some(t) = &wt {
            in_chunks(
                py,
                b,
                |i, state: &mut (Scratch, Vec<GradSample>, Vec<f64>)| {
                    let (scratch, drawn, q) = state;
                    draw(i, scratch, drawn)?;
                    let p = rows.of(i).0.n_params();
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
                || {
                    (
                        Scratch::new(),
                        vec![GradSample::default(); samples],
                        Vec::new(),
                    )
                },
            )
            .map_err(|e| e.into_py("w_hat"))
        } else {
            let Some(cb) = &options.value else {
                return Err(bad("w_true", "give exactly one of w_true and value"));
            };
            // Sampling without the GIL, the values from Python, then the gradients.
            let drawn: Vec<Vec<GradSample>> = in_chunks(
                py,
                b,
                |i, scratch| {
                    let mut s = vec![GradSample::default(); samples];
                    draw(i, scratch, &mut s)?;
                    Ok(s)
                },
                Scratch::new,
            )
            .map_err(|e| e.into_py("w_hat"))?;
            let q = values_from(py, cb, &drawn, samples, rows.k)?;
            py.detach(|| {
                drawn
                    .par_iter()
                    .zip(&q)
                    .enumerate()
                    .map(|(i, (s, q))| loss_and_gradient(q, s, rows.of(i).0.n_params()))
                    .collect::<Result<_, dol_submod::Error>>()
            })
            .map_err(lib("value"))
        }
    }
}

/// Why a chunked pass stopped: the library refused a row, or Python raised (Ctrl-C).
enum Stopped {
    Library(dol_submod::Error),
    Python(PyErr),
}

impl Stopped {
    /// The error as Python sees it; a library error names `arg`.
    fn into_py(self, arg: &'static str) -> PyErr {
        match self {
            Self::Library(e) => lib(arg)(e),
            Self::Python(e) => e,
        }
    }
}

/// `row(i, scratch)` for every row `0..b` on the rayon pool, without the GIL, in chunks with
/// Ctrl-C checked between them (a long step stops within a chunk's time, not at its end). Each
/// worker keeps one `init()` scratch.
fn in_chunks<T: Send, S>(
    py: Python<'_>,
    b: usize,
    row: impl Fn(usize, &mut S) -> Result<T, dol_submod::Error> + Sync,
    init: impl Fn() -> S + Sync,
) -> Result<Vec<T>, Stopped> {
    let threads = rayon::current_num_threads();
    // At most four pieces per thread: a row takes a few µs, and finer splits cost more in
    // stealing than they gain (as `dol bench smoothed-greedy` measured).
    let min_len = b.div_ceil(4 * threads).max(1);
    let chunk = (16 * threads).max(16);
    let mut out = Vec::with_capacity(b);
    for start in (0..b).step_by(chunk) {
        let rows = start..(start + chunk).min(b);
        let part: Vec<T> = py
            .detach(|| {
                rows.into_par_iter()
                    .with_min_len(min_len)
                    .map_init(&init, |scratch, i| row(i, scratch))
                    .collect::<Result<_, dol_submod::Error>>()
            })
            .map_err(Stopped::Library)?;
        out.extend(part);
        py.check_signals().map_err(Stopped::Python)?;
    }
    Ok(out)
}

/// `(−mean Q, −∇ mean Q)` of one row from its samples and their values.
pub(crate) fn loss_and_gradient(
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
pub(crate) type LossAndGradient<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

fn card(n: usize, k: usize) -> PyResult<Cardinality> {
    if k == 0 || k > n {
        return Err(bad(
            "k",
            format!("{k} must lie in 1..={n} (the number of items)"),
        ));
    }
    Cardinality::new(n, k).map_err(lib("k"))
}

pub(crate) fn check_enumerable(n: usize, k: usize) -> PyResult<()> {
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
