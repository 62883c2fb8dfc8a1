//! A context vector's per-UAV rows: what the landing model and the set network read.

use crate::error::{LearnError, Result};
use crate::mlp::Standardizer;

/// Numbers describing one UAV in its context: its circle's centre and radius, and the wind's
/// shape, scale, and direction as cosine and sine.
pub const UAV_FEATURES: usize = 7;

/// The per-UAV rows of a context vector `z = [C_x¹, C_y¹, r¹, …, C_xⁿ, C_yⁿ, rⁿ, a, b, ω]`:
/// `[C_x, C_y, r, a, b, cos ω, sin ω]` for each UAV.
///
/// # Errors
/// A `z` whose length is not `3 n + 3` for some `n ≥ 1`.
pub fn uav_rows(z: &[f64]) -> Result<Vec<[f64; UAV_FEATURES]>> {
    if z.len() < 6 || !z.len().is_multiple_of(3) {
        return Err(LearnError::Data(format!(
            "a context vector of {} numbers is not 3 per UAV and 3 for the wind",
            z.len()
        )));
    }
    let n = z.len() / 3 - 1;
    let (a, b, omega) = (z[3 * n], z[3 * n + 1], z[3 * n + 2]);
    Ok((0..n)
        .map(|u| {
            [
                z[3 * u],
                z[3 * u + 1],
                z[3 * u + 2],
                a,
                b,
                omega.cos(),
                omega.sin(),
            ]
        })
        .collect())
}

/// Every UAV row of `contexts` (raw context vectors): what a per-UAV network's inputs are
/// standardised over.
///
/// # Errors
/// A malformed context vector.
pub(crate) fn all_uav_rows(contexts: &[&[f64]]) -> Result<Vec<Vec<f64>>> {
    let mut rows = Vec::new();
    for z in contexts {
        rows.extend(uav_rows(z)?.into_iter().map(|r| r.to_vec()));
    }
    Ok(rows)
}

/// Checks a per-UAV network's saved standardiser: [`UAV_FEATURES`] finite means and standard
/// deviations of at least `1e-12`.
///
/// # Errors
/// A description of the fault.
pub(crate) fn check_uav_standardizer(st: &Standardizer) -> Result<()> {
    let d = UAV_FEATURES;
    if st.mean().len() != d
        || st.sd().len() != d
        || st.mean().iter().any(|v| !v.is_finite())
        || st.sd().iter().any(|v| !(v.is_finite() && *v >= 1e-12))
    {
        return Err(LearnError::Invalid(format!(
            "the standardizer must have {d} finite means and {d} standard deviations of at least 1e-12"
        )));
    }
    Ok(())
}
