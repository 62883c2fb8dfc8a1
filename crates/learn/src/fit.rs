//! Fitting the objective's weights to simulated values: nonnegative ridge least squares.

use ndarray::{Array1, Array2};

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

fn check(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<usize> {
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
    if !(xi >= 0.0 && xi.is_finite()) {
        return Err(LearnError::Data(format!(
            "ridge ξ = {xi} must be finite and ≥ 0"
        )));
    }
    Ok(d)
}

/// `argmin_{w ≥ 0} Σ_i (φ_i · w − f_i)² + ξ ‖w‖²` (the paper's §Generate Training Data), by the
/// Lawson–Hanson active-set NNLS of the `nnls` crate on the augmented system
/// `[Φ; √ξ I] w ≈ [f; 0]`.
///
/// # Errors
/// [`LearnError::Data`] for empty, ragged or non-finite input or a bad `xi`.
pub fn fit_weights(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<Fit> {
    let d = check(features, values, xi)?;
    let m = features.len();
    let mut a = Array2::<f64>::zeros((m + d, d));
    let mut b = Array1::<f64>::zeros(m + d);
    for (i, row) in features.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            a[[i, j]] = v;
        }
        b[i] = values[i];
    }
    let root = xi.sqrt();
    for j in 0..d {
        a[[m + j, j]] = root;
    }
    let (w, _) = nnls::nnls(a.view(), b.view());
    let w: Vec<f64> = w.iter().map(|&x| x.max(0.0)).collect();
    Ok(quality(features, values, w))
}

/// The same problem by projected gradient descent with a fixed step `1/L` (`L` the largest
/// eigenvalue of `2(ΦᵀΦ + ξI)`, bounded by its trace): slow, simple, independent of the active-set
/// method — the tests compare the two.
///
/// # Errors
/// As [`fit_weights`].
pub fn fit_weights_projected_gradient(
    features: &[Vec<f64>],
    values: &[f64],
    xi: f64,
    iterations: usize,
) -> Result<Fit> {
    let d = check(features, values, xi)?;
    let mut gram = vec![0.0; d * d];
    let mut rhs = vec![0.0; d];
    for (row, &f) in features.iter().zip(values) {
        for j in 0..d {
            rhs[j] += row[j] * f;
            for k in 0..d {
                gram[j * d + k] += row[j] * row[k];
            }
        }
    }
    for j in 0..d {
        gram[j * d + j] += xi;
    }
    let trace: f64 = (0..d).map(|j| gram[j * d + j]).sum();
    let step = 1.0 / (2.0 * trace.max(1e-300));
    let mut w = vec![0.0; d];
    for _ in 0..iterations {
        let grad: Vec<f64> = (0..d)
            .map(|j| 2.0 * ((0..d).map(|k| gram[j * d + k] * w[k]).sum::<f64>() - rhs[j]))
            .collect();
        for j in 0..d {
            w[j] = (w[j] - step * grad[j]).max(0.0);
        }
    }
    Ok(quality(features, values, w))
}

fn quality(features: &[Vec<f64>], values: &[f64], w: Vec<f64>) -> Fit {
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
