//! A context vector's per-UAV rows: what the landing model and the set network read.

use dol_context::{ContextVector, UavRow};

use crate::error::{LearnError, Result};
use crate::mlp::Standardizer;

/// Numbers describing one UAV to a per-UAV network: its circle's centre and radius, and the
/// wind's shape, scale, and direction as cosine and sine.
pub const UAV_FEATURES: usize = 7;

/// A per-UAV network's input for `row`: `[C_x, C_y, r, a, b, cos ω, sin ω]` (the direction as
/// a point on the circle, so that 0 and 2π are one input).
#[must_use]
pub fn network_input(row: &UavRow) -> [f64; UAV_FEATURES] {
    let (sin, cos) = row.wind.direction_rad.sin_cos();
    let c = row.circle;
    [
        c.centre_m[0],
        c.centre_m[1],
        c.radius_m,
        row.wind.shape,
        row.wind.scale_mps,
        cos,
        sin,
    ]
}

/// The per-UAV network inputs ([`network_input`]) of a context vector ([`dol_context`]'s
/// layout), one per UAV.
///
/// # Errors
/// A `z` whose length is not `3 n + 3` for some `n ≥ 1`.
pub fn uav_rows(z: &[f64]) -> Result<Vec<[f64; UAV_FEATURES]>> {
    let v = ContextVector::new(z).map_err(|e| LearnError::Data(e.to_string()))?;
    Ok(v.rows().iter().map(network_input).collect())
}

/// A context vector a per-UAV network reads: whole UAVs and the wind ([`dol_context`]'s
/// layout), every entry finite.
///
/// # Errors
/// [`LearnError::Data`] saying what is wrong.
pub(crate) fn check_context_input(z: &[f64]) -> Result<()> {
    ContextVector::new(z).map_err(|e| LearnError::Data(e.to_string()))?;
    crate::mlp::finite_input(z)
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
