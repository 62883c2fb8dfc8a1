//! Decision-quality metrics: regret and normalised regret.

use crate::error::{Error, Result, check_len};

/// Regret `f(S*, w) − f(Ŝ, w)`: the value lost by deciding with `Ŝ` instead of the reference
/// decision `S*` (the paper's Eq. 3), both evaluated under the true objective.
#[must_use]
pub fn regret(optimum: f64, achieved: f64) -> f64 {
    optimum - achieved
}

/// Normalised regret as PyEPO reports it: `Σ_i regret_i / Σ_i optimum_i`, computed as
/// `(Σ_i optimum_i − Σ_i achieved_i) / Σ_i optimum_i` (the sums in index order).
///
/// # Errors
/// [`Error::Empty`], [`Error::Length`], [`Error::NotFinite`] for bad inputs, and
/// [`Error::Parameter`] if `Σ optimum ≤ 0`.
pub fn normalized_regret_total(optimum: &[f64], achieved: &[f64]) -> Result<f64> {
    check_pairs(optimum, achieved)?;
    let total_opt: f64 = optimum.iter().sum();
    if total_opt <= 0.0 {
        return Err(Error::Parameter {
            what: "sum of optimum values",
            value: total_opt,
            reason: "must be > 0 to normalise",
        });
    }
    let total_achieved: f64 = achieved.iter().sum();
    Ok((total_opt - total_achieved) / total_opt)
}

/// Normalised regret as the mean of per-instance ratios, `(1/n) Σ_i regret_i / optimum_i`
/// (Mandi et al., "Decision-focused learning: foundations, state of the art, benchmark").
///
/// # Errors
/// As [`normalized_regret_total`], with [`Error::Parameter`] if any `optimum_i ≤ 0`.
pub fn normalized_regret_mean(optimum: &[f64], achieved: &[f64]) -> Result<f64> {
    check_pairs(optimum, achieved)?;
    let mut total = 0.0;
    for (&o, &a) in optimum.iter().zip(achieved) {
        if o <= 0.0 {
            return Err(Error::Parameter {
                what: "optimum value",
                value: o,
                reason: "must be > 0 for a per-instance ratio",
            });
        }
        total += (o - a) / o;
    }
    Ok(total / optimum.len() as f64)
}

fn check_pairs(optimum: &[f64], achieved: &[f64]) -> Result<()> {
    if optimum.is_empty() {
        return Err(Error::Empty { what: "instances" });
    }
    check_len("achieved", achieved.len(), optimum.len())?;
    for (what, values) in [("optimum", optimum), ("achieved", achieved)] {
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NotFinite { what, index, value });
        }
    }
    Ok(())
}
