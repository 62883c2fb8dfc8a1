//! The fits kept as references: the `nnls` crate on the augmented system (the fit below 200
//! parameters), and an independent projected-gradient solver for the tests.

use ndarray::{Array1, Array2};

use crate::error::Result;

use super::problem::{Fit, check, quality};

/// The same problem by the Lawson–Hanson NNLS of the `nnls` crate on the augmented system
/// `[Φ; √ξ I] w ≈ [f; 0]`: what [`fit_weights`](crate::fit::fit_weights) uses below [`NORMAL_EQUATIONS_FROM`](crate::fit::NORMAL_EQUATIONS_FROM)
/// parameters, and the reference of its tests and of `dol bench fit`.
///
/// # Errors
/// As [`fit_weights`](crate::fit::fit_weights).
pub fn fit_weights_augmented(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<Fit> {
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
/// As [`fit_weights`](crate::fit::fit_weights).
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
