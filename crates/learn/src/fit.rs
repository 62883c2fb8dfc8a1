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

/// From this many parameters on, [`fit_weights`] solves the normal equations.
pub const NORMAL_EQUATIONS_FROM: usize = 200;

/// `argmin_{w ≥ 0} Σ_i (φ_i · w − f_i)² + ξ ‖w‖²` (the paper's §Generate Training Data).
///
/// Below [`NORMAL_EQUATIONS_FROM`] parameters (the paper's 27, the clustered scenario's 153), and
/// whenever `ξ = 0`, by the Lawson–Hanson NNLS of the `nnls` crate on the augmented system
/// ([`fit_weights_augmented`]). From there on (the large world's 300 and beyond), by the same
/// active-set method on the normal equations (Bro & de Jong 1997): `G = ΦᵀΦ + ξI` and `b = Φᵀf`
/// are built once, and the Cholesky factor of the passive block is updated as weights enter and
/// leave it (a row added by one triangular solve, a row removed by Givens rotations), so a step
/// costs `O(|P|²)` instead of a least-squares solve on the `(m + d) × d` system. The two agree to
/// 1e-8 in objective (tested).
///
/// # Errors
/// [`LearnError::Data`] for empty, ragged or non-finite input or a bad `xi`.
pub fn fit_weights(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<Fit> {
    let d = check(features, values, xi)?;
    if d >= NORMAL_EQUATIONS_FROM {
        fit_weights_normal(features, values, xi)
    } else {
        fit_weights_augmented(features, values, xi)
    }
}

/// The fit on the normal equations at any size (see [`fit_weights`]); with `ξ = 0`, or a passive
/// block that is not positive definite, the augmented system instead.
///
/// # Errors
/// As [`fit_weights`].
pub fn fit_weights_normal(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<Fit> {
    let d = check(features, values, xi)?;
    if xi > 0.0 {
        let (gram, rhs) = normal_equations(features, values, xi, d);
        if let Some(w) = active_set(&gram, &rhs, d) {
            return Ok(quality(features, values, w));
        }
    }
    fit_weights_augmented(features, values, xi)
}

/// `G = ΦᵀΦ + ξI` (row-major, `d × d`) and `b = Φᵀf`, from each row's nonzero entries.
fn normal_equations(
    features: &[Vec<f64>],
    values: &[f64],
    xi: f64,
    d: usize,
) -> (Vec<f64>, Vec<f64>) {
    let mut gram = vec![0.0; d * d];
    let mut rhs = vec![0.0; d];
    let mut nz: Vec<(usize, f64)> = Vec::with_capacity(d);
    for (row, &f) in features.iter().zip(values) {
        nz.clear();
        nz.extend(row.iter().copied().enumerate().filter(|&(_, v)| v != 0.0));
        for (a, &(j, vj)) in nz.iter().enumerate() {
            rhs[j] += vj * f;
            let line = &mut gram[j * d..(j + 1) * d];
            // The upper triangle only (nz is in column order); mirrored below.
            for &(k, vk) in &nz[a..] {
                line[k] += vj * vk;
            }
        }
    }
    for j in 0..d {
        gram[j * d + j] += xi;
        for k in 0..j {
            gram[j * d + k] = gram[k * d + j];
        }
    }
    (gram, rhs)
}

/// The lower Cholesky factor `L` of `G[P, P]` for an ordered passive set `P`, kept up to date
/// as indices enter (appended) and leave (deleted, then Givens rotations restore the shape).
/// Row `i` of `L` holds its `i + 1` entries.
struct Factor {
    idx: Vec<usize>,
    rows: Vec<Vec<f64>>,
}

impl Factor {
    /// Appends `j`; `false` if `G[P ∪ {j}]` is not numerically positive definite.
    fn push(&mut self, gram: &[f64], d: usize, j: usize) -> bool {
        let k = self.idx.len();
        let mut y = vec![0.0; k + 1];
        for i in 0..k {
            let mut s = gram[self.idx[i] * d + j];
            for (t, &l) in self.rows[i][..i].iter().enumerate() {
                s -= l * y[t];
            }
            y[i] = s / self.rows[i][i];
        }
        let diag = gram[j * d + j] - y[..k].iter().map(|v| v * v).sum::<f64>();
        // Not positive definite (or NaN): `diag > 0` fails.
        if diag.partial_cmp(&(1e-12 * gram[j * d + j])) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        y[k] = diag.sqrt();
        self.rows.push(y);
        self.idx.push(j);
        true
    }

    /// Deletes the index at `pos`; `false` if the factor became singular.
    fn remove(&mut self, pos: usize) -> bool {
        self.rows.remove(pos);
        self.idx.remove(pos);
        for i in pos..self.rows.len() {
            let (a, b) = (self.rows[i][i], self.rows[i][i + 1]);
            let r = a.hypot(b);
            if r <= 0.0 {
                return false;
            }
            let (c, s) = (a / r, b / r);
            for t in i..self.rows.len() {
                let (x, y) = (self.rows[t][i], self.rows[t][i + 1]);
                self.rows[t][i] = c * x + s * y;
                self.rows[t][i + 1] = c * y - s * x;
            }
            self.rows[i].truncate(i + 1);
        }
        true
    }

    /// `G[P, P]⁻¹ b[P]`, in the order of `idx`.
    fn solve(&self, rhs: &[f64]) -> Vec<f64> {
        let n = self.idx.len();
        let mut y: Vec<f64> = self.idx.iter().map(|&k| rhs[k]).collect();
        for i in 0..n {
            for t in 0..i {
                y[i] -= self.rows[i][t] * y[t];
            }
            y[i] /= self.rows[i][i];
        }
        for i in (0..n).rev() {
            for t in i + 1..n {
                y[i] -= self.rows[t][i] * y[t];
            }
            y[i] /= self.rows[i][i];
        }
        y
    }
}

/// Bro & de Jong's active-set NNLS on `min ½ wᵀGw − bᵀw, w ≥ 0`; `None` if a passive block is
/// not positive definite (the caller then uses the augmented system).
fn active_set(gram: &[f64], rhs: &[f64], d: usize) -> Option<Vec<f64>> {
    let scale = rhs
        .iter()
        .map(|v| v.abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let tol = 1e-12 * scale * d as f64;
    let mut w = vec![0.0; d];
    let mut passive = vec![false; d];
    let mut factor = Factor {
        idx: Vec::new(),
        rows: Vec::new(),
    };
    // g = b − G w over the passive columns (w is zero elsewhere); G is symmetric, so column k
    // is row k, read contiguously.
    let gradient = |w: &[f64], idx: &[usize]| -> Vec<f64> {
        let mut g = rhs.to_vec();
        for &k in idx {
            let wk = w[k];
            for (gj, &gkj) in g.iter_mut().zip(&gram[k * d..(k + 1) * d]) {
                *gj -= gkj * wk;
            }
        }
        g
    };
    // Warm start: the support of the unconstrained ridge solution, shrunk until the solution on
    // it is positive (a few factorisations); the active-set steps below then reach the optimum
    // from this feasible point in a few iterations instead of one per weight.
    let mut support: Vec<usize> = (0..d).collect();
    for _ in 0..20 {
        let mut f = Factor {
            idx: Vec::new(),
            rows: Vec::new(),
        };
        if !support.iter().all(|&j| f.push(gram, d, j)) {
            support.clear();
            break;
        }
        let sol = f.solve(rhs);
        let positive: Vec<usize> = support
            .iter()
            .zip(&sol)
            .filter(|(_, v)| **v > 0.0)
            .map(|(&j, _)| j)
            .collect();
        if positive.len() == support.len() {
            for (&j, &v) in support.iter().zip(&sol) {
                w[j] = v;
                passive[j] = true;
            }
            factor = f;
            break;
        }
        support = positive;
    }
    let mut g = gradient(&w, &factor.idx);
    for _ in 0..3 * d + 10 {
        let Some((j, &gj)) = g
            .iter()
            .enumerate()
            .filter(|(j, _)| !passive[*j])
            .max_by(|a, b| a.1.total_cmp(b.1))
        else {
            break;
        };
        if gj <= tol {
            break;
        }
        if !factor.push(gram, d, j) {
            return None;
        }
        passive[j] = true;
        loop {
            let s = factor.solve(rhs);
            if s.iter().all(|&v| v > 0.0) {
                for (&k, &v) in factor.idx.iter().zip(&s) {
                    w[k] = v;
                }
                break;
            }
            // Step from w towards s as far as feasibility allows; free what reaches zero.
            let mut alpha = f64::INFINITY;
            for (&k, &v) in factor.idx.iter().zip(&s) {
                if v <= 0.0 {
                    alpha = alpha.min(w[k] / (w[k] - v));
                }
            }
            let mut leaving = Vec::new();
            for (&k, &v) in factor.idx.iter().zip(&s) {
                w[k] += alpha * (v - w[k]);
                if w[k] <= 1e-15 * scale || (v <= 0.0 && w[k] <= 0.0) {
                    leaving.push(k);
                }
            }
            for k in leaving {
                w[k] = 0.0;
                passive[k] = false;
                let pos = factor.idx.iter().position(|&x| x == k)?;
                if !factor.remove(pos) {
                    return None;
                }
            }
            if factor.idx.is_empty() {
                break;
            }
        }
        g = gradient(&w, &factor.idx);
    }
    Some(w)
}

/// The same problem by the Lawson–Hanson NNLS of the `nnls` crate on the augmented system
/// `[Φ; √ξ I] w ≈ [f; 0]`: what [`fit_weights`] uses below [`NORMAL_EQUATIONS_FROM`]
/// parameters, and the reference of its tests and of `dol bench fit`.
///
/// # Errors
/// As [`fit_weights`].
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
