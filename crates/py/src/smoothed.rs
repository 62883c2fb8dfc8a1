//! The smoothed greedy: its samples, its exact distribution and expected value, and the batched
//! decision-oriented step.

use dol_submod::{
    Baseline, Cardinality, GradSample, Objective, Regularizer, Scratch, score_function,
};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::args::{
    MAX_SAMPLES, MAX_STEP_ENTRIES, bad, check_weights, finite_result, lib, matrix, real, shown,
    text, vector, weights_of, whole, whole_or,
};
use crate::objectives::decay;

/// The smoothed greedy of Sakaue (AISTATS 2021) on a `DecayFamily` under a cardinality
/// constraint: each step draws an item with probability `softmax(gains / ε)` (entropy) or its
/// sparse analogue (quadratic), which makes `E[f(S, w_true)]` differentiable in `ŵ`.
#[pyclass(name = "SmoothedGreedy", module = "dol", frozen)]
pub(crate) struct PySmoothed {
    inner: dol_submod::SmoothedGreedy,
}

/// The per-instance ChaCha8 generator of `dol_step` and `sample`: `seed`, stream `b`.
pub(crate) fn rng_of(seed: u64, b: u64) -> ChaCha8Rng {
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

pub(crate) fn card(n: usize, k: usize) -> PyResult<Cardinality> {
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
