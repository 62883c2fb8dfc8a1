//! What the decision-focused losses of `dol.torch` (SPO+, PFYL) and the PyEPO model are built
//! from: the batched decision `decide` (a maximiser per row, without the GIL), the Gaussian draws
//! of the Rust trainers (`standard_normal`), and the Rust trainers' own gradient of one example
//! (`trainer_gradient`), the reference the torch losses are tested against.

use dol_learn::{Example, Loss, Method, SelectionValue, TrainConfig};
use dol_submod::{LinearFamily, LinearObjective, Maximizer};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::args::{bad, keywords, lib, matrix, real, text, vector, weights_of, whole, whole_or};
use crate::maximize::maximizer;
use crate::objectives::{Families, family_objects, with_families};
use crate::smoothed::{Rows, rng_of};

/// `(items (B, k), features (B, P), values (B,))` of [`decide`].
type Decisions<'py> = (
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// The decision under weights `w` for every row: `(items (B, k) int64, features (B, P),
/// values (B,))`, the selection `S` the maximiser `how` picks for `f(·, w[b])`, its features
/// `φ(S)` and its value `w[b] · φ(S)`. `family` is one family for every row or a list of B (row
/// `b` reads the first `families[b].n_params` columns; its other feature columns are 0); `w` of
/// shape (P,) is one row. `how`: `"greedy"` (lazy greedy, as the trainers decide),
/// `"local-search"` or `"exact"`. Rows run on Rust threads without the GIL.
#[pyfunction]
#[pyo3(signature = (family, w, k, how = None))]
pub(crate) fn decide<'py>(
    family: &Bound<'py, PyAny>,
    w: &Bound<'py, PyAny>,
    k: &Bound<'py, PyAny>,
    how: Option<&Bound<'py, PyAny>>,
) -> PyResult<Decisions<'py>> {
    let py = family.py();
    let how = maximizer(how, Maximizer::Greedy)?;
    let weights = if w.getattr("ndim").and_then(|d| d.extract::<usize>()).ok() == Some(1) {
        let v = vector(w, "w")?;
        Array2::from_shape_vec((1, v.len()), v).map_err(lib("w"))?
    } else {
        matrix(w, "w")?
    };
    let objects = family_objects(family, "family")?;
    let rows = with_families!(Families::of(&objects, "family")?, |fams| {
        let rows = Rows::new(&fams, &weights, "w", k)?;
        let (p, k) = (rows.p, rows.k);
        let solved = py
            .detach(|| {
                (0..weights.nrows())
                    .into_par_iter()
                    .map(|i| {
                        let (fam, cons) = rows.of(i);
                        let row = weights.row(i).to_vec();
                        let f = fam.with_weights(&row[..fam.n_params()])?;
                        let chosen = dol_submod::maximize(&f, cons, how)?;
                        let mut phi = f.features(&chosen.items)?;
                        phi.resize(p, 0.0);
                        Ok((chosen.items, phi, chosen.value))
                    })
                    .collect::<Result<Vec<_>, dol_submod::Error>>()
            })
            .map_err(lib("w"))?;
        (p, k, solved)
    });
    let (p, k, solved) = rows;
    let b = solved.len();
    let items = Array2::from_shape_fn((b, k), |(i, j)| {
        solved[i].0.get(j).map_or(-1, |&v| v as i64)
    });
    let features = Array2::from_shape_fn((b, p), |(i, j)| solved[i].1[j]);
    let values = Array1::from_iter(solved.iter().map(|s| s.2));
    Ok((
        items.into_pyarray(py),
        features.into_pyarray(py),
        values.into_pyarray(py),
    ))
}

/// `(samples, n)` standard normal draws from ChaCha8 stream `stream` of `seed`, sample-major:
/// the perturbations the Rust PFYL trainer draws for an example with that stream.
#[pyfunction]
#[pyo3(signature = (seed, stream, samples, n))]
pub(crate) fn standard_normal<'py>(
    seed: &Bound<'py, PyAny>,
    stream: &Bound<'py, PyAny>,
    samples: &Bound<'py, PyAny>,
    n: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let py = seed.py();
    let seed = whole(seed, "seed", 0, u64::MAX)?;
    let stream = whole(stream, "stream", 0, u64::MAX)?;
    let samples = whole(samples, "samples", 1, 100_000)? as usize;
    let n = whole(n, "n", 1, 10_000_000)? as usize;
    if samples as u128 * n as u128 > 100_000_000 {
        return Err(bad(
            "samples",
            format!("{samples} × {n} draws are more than 10⁸"),
        ));
    }
    let mut rng = rng_of(seed, stream);
    let z = Array2::from_shape_simple_fn((samples, n), || StandardNormal.sample(&mut rng));
    Ok(z.into_pyarray(py))
}

/// No simulator behind an example: the losses given here never ask for one.
struct NoOracle;

impl SelectionValue for NoOracle {
    fn value(&self, _selection: &[usize]) -> f64 {
        f64::NAN
    }
}

/// The Rust trainers' `∂L/∂ŵ` of one example (`dol_learn::Loss`) for `method` (`"spo+"`,
/// `"pfyl"`, `"dol"` or `"two-stage"`) at `w_hat`, with true weights `w_true`: the reference the
/// torch losses are tested against. PFYL perturbs with absolute scale `sigma` and DOL smooths
/// with `epsilon`, each drawing `samples` times from ChaCha8 stream `stream` of `seed`.
#[pyfunction]
#[pyo3(
    signature = (method, family, w_hat, w_true, k, **options),
    text_signature = "(method, family, w_hat, w_true, k, *, samples=10, sigma=0.5, epsilon=0.2, seed=0, stream=0)"
)]
pub(crate) fn trainer_gradient<'py>(
    method: &Bound<'py, PyAny>,
    family: &Bound<'py, PyAny>,
    w_hat: &Bound<'py, PyAny>,
    w_true: &Bound<'py, PyAny>,
    k: &Bound<'py, PyAny>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let options = keywords(
        "trainer_gradient",
        options,
        &["samples", "sigma", "epsilon", "seed", "stream"],
    )?;
    let samples = options.get("samples");
    let sigma = options.get("sigma");
    let epsilon = options.get("epsilon");
    let seed = options.get("seed");
    let stream = options.get("stream");
    let py = method.py();
    let method = match text(method, "method")?.as_str() {
        "spo+" => Method::SpoPlus,
        "pfyl" => Method::Pfyl,
        "dol" => Method::Dol,
        "two-stage" => Method::TwoStage,
        other => {
            return Err(bad(
                "method",
                format!("`{other}`: spo+, pfyl, dol or two-stage"),
            ));
        }
    };
    let config = TrainConfig {
        samples: whole_or(samples, "samples", 10, (2, 100_000))? as usize,
        ..TrainConfig::default()
    };
    let seed = whole_or(seed, "seed", 0, (0, u64::MAX))?;
    let sigma = sigma.map_or(Ok(0.5), |s| real(s, "sigma"))?;
    if !(sigma > 0.0 && sigma <= 1e6) {
        return Err(bad(
            "sigma",
            format!(
                "{} is out of range (0, 1e6]: PFYL's perturbation needs a positive scale (the trainer's train.pfyl_sigma)",
                dol_text::number(sigma)
            ),
        ));
    }
    let epsilon = epsilon.map_or(Ok(config.epsilon), |e| real(e, "epsilon"))?;
    let (lo, hi) = dol_submod::EPSILON;
    if !(lo..=hi).contains(&epsilon) {
        return Err(bad(
            "epsilon",
            format!(
                "{} is out of range [1e-6, 1e6] (the smoothed greedy's, as train.epsilon)",
                dol_text::number(epsilon)
            ),
        ));
    }
    let stream = whole_or(stream, "stream", 0, (0, u64::MAX))?;
    let objects = family_objects(family, "family")?;
    if objects.len() != 1 {
        return Err(bad("family", "one family: this is one example's gradient"));
    }
    let g = with_families!(Families::of(&objects, "family")?, |fams| {
        let fam = fams[0];
        let wh = weights_of(w_hat, "w_hat", fam.n_params())?;
        let wt = weights_of(w_true, "w_true", fam.n_params())?;
        let k = whole(k, "k", 1, fam.n_items() as u64)? as usize;
        let loss = Loss::new(fam, k, method, &config, seed, epsilon, sigma).map_err(lib("k"))?;
        let example = Example {
            z: Vec::new(),
            w_true: wt,
            oracle: &NoOracle,
        };
        loss.gradient(&wh, &example, stream).map_err(lib("w_hat"))?
    });
    Ok(g.into_pyarray(py))
}
