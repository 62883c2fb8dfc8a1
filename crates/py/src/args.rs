//! Reading Python arguments: each checked and converted, a `ValueError` naming the argument
//! for anything else.

use std::collections::BTreeMap;
use std::fmt::Display;

use ndarray::Array2;
use numpy::PyReadonlyArrayDyn;
use pyo3::exceptions::PyTypeError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A `ValueError` naming the argument.
pub(crate) fn bad(arg: &str, reason: impl Display) -> PyErr {
    PyValueError::new_err(dol_text::shorten_numbers(&format!("{arg}: {reason}")))
}

/// A library error as a `ValueError`, with the argument it concerns.
pub(crate) fn lib<E: Display>(arg: &'static str) -> impl Fn(E) -> PyErr {
    move |e| bad(arg, e)
}

/// An error and its causes, as anyhow's `{:#}` prints them: `reading x.toml: No such file`.
pub(crate) fn chain(e: &dyn std::error::Error) -> String {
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
pub(crate) fn shown(x: &Bound<'_, PyAny>) -> String {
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
pub(crate) fn whole(x: &Bound<'_, PyAny>, arg: &str, lo: u64, hi: u64) -> PyResult<u64> {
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
    // Every u64, 2⁶⁴ − 1 included (a seed); beyond, or negative, out of range.
    match index.extract::<u64>() {
        Ok(v) if v >= lo && v <= hi => Ok(v),
        _ => Err(not()),
    }
}

/// [`whole`] of an optional argument, `default` when it is left out.
pub(crate) fn whole_or(
    x: Option<&Bound<'_, PyAny>>,
    arg: &str,
    default: u64,
    (lo, hi): (u64, u64),
) -> PyResult<u64> {
    x.map_or(Ok(default), |x| whole(x, arg, lo, hi))
}

/// A finite float from any Python real number: a `ValueError` naming `arg` otherwise.
pub(crate) fn real(x: &Bound<'_, PyAny>, arg: &str) -> PyResult<f64> {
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
pub(crate) fn text(x: &Bound<'_, PyAny>, arg: &str) -> PyResult<String> {
    x.extract::<String>()
        .map_err(|_| bad(arg, format!("{} is not a string", shown(x))))
}

/// A kind named by a string (a regularizer, a maximizer), `default` when it is not given; an
/// unknown name is a `ValueError` listing the names the kind takes.
pub(crate) fn kind<T: std::str::FromStr<Err = dol_submod::UnknownKind>>(
    x: Option<&Bound<'_, PyAny>>,
    arg: &str,
    default: T,
) -> PyResult<T> {
    match x {
        None => Ok(default),
        Some(x) => text(x, arg)?.parse().map_err(|e| bad(arg, e)),
    }
}

/// Lists of whole numbers in `[0, hi]` (covers, blocks).
pub(crate) fn whole_lists(x: &Bound<'_, PyAny>, arg: &str, hi: u64) -> PyResult<Vec<Vec<u64>>> {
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
pub(crate) fn whole_list(x: &Bound<'_, PyAny>, arg: &str, hi: u64) -> PyResult<Vec<u64>> {
    let it = x
        .try_iter()
        .map_err(|_| bad(arg, format!("{} is not a list", shown(x))))?;
    it.enumerate()
        .map(|(i, v)| whole(&v?, &format!("{arg}[{i}]"), 0, hi))
        .collect()
}

/// The largest weight the Python API accepts: sums of weights near `f64`'s largest overflow,
/// and decisions do not depend on the weights' scale.
pub(crate) const MAX_WEIGHT: f64 = 1e100;

/// Smoothed-greedy samples per row or call, as the trainer's `samples` (memory is rows ×
/// samples × parameters).
pub(crate) const MAX_SAMPLES: u64 = 10_000;

/// Entries (rows × samples × parameters) one `dol_step` may hold.
pub(crate) const MAX_STEP_ENTRIES: u128 = 200_000_000;

/// `x` as a float64 array of `ndim` dimensions, every entry finite.
pub(crate) fn floats(
    x: &Bound<'_, PyAny>,
    name: &str,
    ndim: usize,
) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let np = x.py().import("numpy")?;
    // A masked array's mask, or a complex array's imaginary part, would be dropped silently by
    // the conversion to float64: refused instead.
    let ma = np.getattr("ma")?;
    if ma.call_method1("isMaskedArray", (x,))?.is_truthy()? {
        return Err(bad(
            name,
            "is a masked array; dol does not read masks: fill it (a.filled(value)) or drop the masked entries",
        ));
    }
    if np.call_method1("iscomplexobj", (x,))?.is_truthy()? {
        return Err(bad(
            name,
            "holds complex numbers; dol reads real numbers only",
        ));
    }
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

pub(crate) fn vector(x: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    Ok(floats(x, name, 1)?.1)
}

pub(crate) fn matrix(x: &Bound<'_, PyAny>, name: &str) -> PyResult<Array2<f64>> {
    let (shape, data) = floats(x, name, 2)?;
    Array2::from_shape_vec((shape[0], shape[1]), data).map_err(|e| bad(name, e))
}

/// A matrix of non-negative whole numbers (counts, item indices).
pub(crate) fn whole_matrix(x: &Bound<'_, PyAny>, name: &str) -> PyResult<Array2<u64>> {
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
pub(crate) fn selection(x: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<usize>> {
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

pub(crate) fn weights_of(w: &Bound<'_, PyAny>, name: &str, p: usize) -> PyResult<Vec<f64>> {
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
pub(crate) fn check_weights<'a>(w: impl Iterator<Item = &'a f64>, name: &str) -> PyResult<()> {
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
pub(crate) fn finite_result<'a>(v: impl IntoIterator<Item = &'a f64>, arg: &str) -> PyResult<()> {
    if v.into_iter().any(|x| !x.is_finite()) {
        return Err(bad(
            arg,
            "the result is not finite (weights too large against epsilon?): scale the weights down or raise epsilon",
        ));
    }
    Ok(())
}

/// The keyword arguments `options` of `function` (its `**options`), each one of `allowed`; a
/// keyword given as `None` counts as not given. A `TypeError` for any other keyword, as Python
/// gives for any function.
pub(crate) fn keywords<'py>(
    function: &str,
    options: Option<&Bound<'py, PyDict>>,
    allowed: &[&str],
) -> PyResult<BTreeMap<String, Bound<'py, PyAny>>> {
    let mut out = BTreeMap::new();
    let Some(options) = options else {
        return Ok(out);
    };
    for (key, value) in options.iter() {
        let key: String = key.extract()?;
        if !allowed.contains(&key.as_str()) {
            return Err(PyTypeError::new_err(format!(
                "{function}() got an unexpected keyword argument '{key}'"
            )));
        }
        if !value.is_none() {
            out.insert(key, value);
        }
    }
    Ok(out)
}
