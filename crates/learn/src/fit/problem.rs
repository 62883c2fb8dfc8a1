//! The fit's problem and answer: checking the rows and values, and the answer with its R².

use crate::error::{LearnError, Result};

/// A fitted weight vector and the quality of the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// `w ≥ 0`.
    pub w: Vec<f64>,
    /// Coefficient of determination of `φ·w` against the values, `1 − SS_res / SS_tot`. `NaN`
    /// when the values have no variance (`SS_tot ≤ 10⁻¹² · max(1, Σ f²)`, e.g. a context whose
    /// landings no tour reaches): R² is undefined there, and summaries leave such contexts out
    /// and count them (a nearly constant context once gave R² = −3.5·10²², ruining the mean).
    pub r2: f64,
    /// Root mean squared residual.
    pub rmse: f64,
}

/// The largest magnitude of a feature or value the fit takes.
pub const MAX_MAGNITUDE: f64 = 1e150;

pub(super) fn check(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<usize> {
    if features.is_empty() {
        return Err(LearnError::Data("no evaluated selections to fit".into()));
    }
    if features.len() != values.len() {
        return Err(LearnError::Data(format!(
            "{} feature rows but {} values",
            features.len(),
            values.len()
        )));
    }
    let d = features[0].len();
    if d == 0 || features.iter().any(|r| r.len() != d) {
        return Err(LearnError::Data(
            "feature rows must share one nonzero length".into(),
        ));
    }
    if features
        .iter()
        .flatten()
        .chain(values)
        .any(|v| !v.is_finite())
    {
        return Err(LearnError::Data(
            "features and values must be finite".into(),
        ));
    }
    // Squares and sums of squares of larger magnitudes overflow f64 (the fit would give ∞ or
    // NaN weights): an expected count is far below this.
    if let Some(v) = features
        .iter()
        .flatten()
        .chain(values)
        .find(|v| v.abs() > MAX_MAGNITUDE)
    {
        return Err(LearnError::Data(format!(
            "a feature or value of {} is out of range [-1e150, 1e150], past which the fit's sums of squares overflow",
            dol_text::number(*v)
        )));
    }
    if !(xi >= 0.0 && xi.is_finite()) {
        return Err(LearnError::Data(format!(
            "ridge ξ = {xi} must be finite and ≥ 0"
        )));
    }
    Ok(d)
}

pub(super) fn quality(features: &[Vec<f64>], values: &[f64], w: Vec<f64>) -> Fit {
    let m = values.len() as f64;
    let mean = values.iter().sum::<f64>() / m;
    let (mut ss_res, mut ss_tot) = (0.0, 0.0);
    for (row, &f) in features.iter().zip(values) {
        let pred: f64 = row.iter().zip(&w).map(|(a, b)| a * b).sum();
        ss_res += (pred - f).powi(2);
        ss_tot += (f - mean).powi(2);
    }
    let scale = values.iter().map(|f| f * f).sum::<f64>().max(1.0);
    let r2 = if ss_tot > 1e-12 * scale {
        1.0 - ss_res / ss_tot
    } else {
        f64::NAN
    };
    Fit {
        w,
        r2,
        rmse: (ss_res / m).sqrt(),
    }
}
