//! The maximisers: greedy, lazy greedy, exact, local search and stochastic greedy, under a
//! cardinality or a partition-matroid constraint.

use dol_submod::{Cardinality, Objective, PartitionMatroid, lazy_greedy, stochastic_greedy};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::args::{bad, lib, real, weights_of, whole, whole_list, whole_lists, whole_or};
use crate::objectives::{PyCoverage, PyDecayFamily, PyFeatureBased};

/// The maximiser a `how` argument names (`"greedy"`, `"local-search"` or `"exact"`), `default`
/// when it is not given.
pub(crate) fn maximizer(
    how: Option<&Bound<'_, PyAny>>,
    default: dol_submod::Maximizer,
) -> PyResult<dol_submod::Maximizer> {
    crate::args::kind(how, "how", default)
}

/// A cardinality or partition-matroid constraint.
pub(crate) enum AnyConstraint {
    Cardinality(Cardinality),
    Partition(PartitionMatroid),
}

pub(crate) fn constraint(
    n: usize,
    k: Option<&Bound<'_, PyAny>>,
    blocks: Option<&Bound<'_, PyAny>>,
    capacities: Option<&Bound<'_, PyAny>>,
) -> PyResult<AnyConstraint> {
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
            Ok(AnyConstraint::Cardinality(
                Cardinality::new(n, k).map_err(lib("k"))?,
            ))
        }
        (None, Some(b), Some(c)) => Ok(AnyConstraint::Partition(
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
                AnyConstraint::Cardinality($c) => $body,
                AnyConstraint::Partition($c) => $body,
            }
        } else if let Ok(f) = $obj.cast::<PyFeatureBased>() {
            let $o = &f.get().inner;
            match &cons {
                AnyConstraint::Cardinality($c) => $body,
                AnyConstraint::Partition($c) => $body,
            }
        } else if let Ok(f) = $obj.cast::<PyCoverage>() {
            let $o = &f.get().inner;
            match &cons {
                AnyConstraint::Cardinality($c) => $body,
                AnyConstraint::Partition($c) => $body,
            }
        } else {
            return Err(bad(
                "objective",
                "must be a DecayFamily, FeatureBased or WeightedCoverage",
            ));
        }
    }};
}

pub(crate) fn n_items_of(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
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
pub(crate) fn greedy(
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
pub(crate) fn maximize(
    objective: &Bound<'_, PyAny>,
    k: Option<&Bound<'_, PyAny>>,
    w: Option<&Bound<'_, PyAny>>,
    blocks: Option<&Bound<'_, PyAny>>,
    capacities: Option<&Bound<'_, PyAny>>,
    how: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Vec<usize>, f64)> {
    let how = maximizer(how, dol_submod::Maximizer::Exact)?;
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
pub(crate) fn stochastic(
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
