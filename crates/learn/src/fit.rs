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
    if d < NORMAL_EQUATIONS_FROM || xi == 0.0 {
        fit_weights_augmented(features, values, xi)
    } else if d > features.len() {
        // The dual's Newton iteration has always settled; should it not, the primal.
        fit_weights_dual(features, values, xi).or_else(|_| fit_weights_normal(features, values, xi))
    } else {
        fit_weights_normal(features, values, xi)
    }
}

/// The fit through its dual, for more parameters than rows (a per-vertex family: 7200 weights
/// from 560 selections), where the `d × d` Gram matrix is the wrong tool.
///
/// With `α = f − Φw` the optimality conditions read `w = max(Φᵀα, 0)/ξ` and
/// `F(α) = α + Φ max(Φᵀα, 0)/ξ − f = 0`: `F` is the gradient of the strongly convex, piecewise
/// quadratic `θ(α) = ½‖α‖² + ‖max(Φᵀα, 0)‖²/(2ξ) − fᵀα` over `m` variables. Semismooth Newton
/// solves it: the step solves `(I + Φ_A Φ_Aᵀ/ξ) Δ = −F` for the columns `A` with `(Φᵀα)_j > 0`
/// (an `m × m` system, built from each column's nonzeros, `O(Σ_j nnz(φ_j)²)`), with a backtracking
/// line search on `θ`; once `A` stops changing, a full step solves the problem exactly. Φ is
/// read column by column through its nonzeros (a tour touches a few dozen of the vertices).
///
/// # Errors
/// As [`fit_weights`], and [`LearnError::Data`] for `ξ = 0` (the dual needs `ξ > 0`) or an
/// iteration that does not settle within 200 steps (not seen; [`fit_weights`] then solves the
/// primal).
pub fn fit_weights_dual(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<Fit> {
    let d = check(features, values, xi)?;
    if xi == 0.0 {
        return Err(LearnError::Data("the dual fit needs a ridge ξ > 0".into()));
    }
    let w = dual_newton(features, values, xi, d).ok_or_else(|| {
        LearnError::Data("the dual fit's Newton iteration did not settle in 200 steps".into())
    })?;
    Ok(quality(features, values, w))
}

/// Φ by columns: each column's `(row, value)` nonzeros.
fn columns(features: &[Vec<f64>], d: usize) -> Vec<Vec<(usize, f64)>> {
    let mut cols = vec![Vec::new(); d];
    for (i, row) in features.iter().enumerate() {
        for (col, &v) in cols.iter_mut().zip(row) {
            if v != 0.0 {
                col.push((i, v));
            }
        }
    }
    cols
}

/// Semismooth Newton on the dual of [`fit_weights_dual`]; `None` if it does not settle within its
/// iteration budget or a system is not positive definite.
fn dual_newton(features: &[Vec<f64>], values: &[f64], xi: f64, d: usize) -> Option<Vec<f64>> {
    let m = values.len();
    let cols = columns(features, d);
    let inv_xi = 1.0 / xi;
    // u = Φᵀα.
    let project = |alpha: &[f64]| -> Vec<f64> {
        cols.iter()
            .map(|c| c.iter().map(|&(i, v)| v * alpha[i]).sum())
            .collect()
    };
    // θ(α) and F(α) = ∇θ(α), from u = Φᵀα.
    let theta = |alpha: &[f64], u: &[f64]| -> f64 {
        let quad: f64 = u.iter().map(|&x| x.max(0.0).powi(2)).sum();
        alpha
            .iter()
            .zip(values)
            .map(|(a, f)| 0.5 * a * a - f * a)
            .sum::<f64>()
            + 0.5 * inv_xi * quad
    };
    // F(α) and the size of its terms (‖α − f‖ + ‖Φw‖), against which it is small.
    let residual = |alpha: &[f64], u: &[f64]| -> (Vec<f64>, f64) {
        let mut g: Vec<f64> = alpha.iter().zip(values).map(|(a, f)| a - f).collect();
        let mut fitted = vec![0.0; m];
        for (c, &uj) in cols.iter().zip(u) {
            if uj > 0.0 {
                let wj = uj * inv_xi;
                for &(i, v) in c {
                    fitted[i] += v * wj;
                }
            }
        }
        let size = g.iter().chain(&fitted).map(|x| x * x).sum::<f64>().sqrt();
        for (gi, fi) in g.iter_mut().zip(&fitted) {
            *gi += fi;
        }
        (g, size.max(f64::MIN_POSITIVE))
    };
    // Adds `sign · φ_j φ_jᵀ / ξ` to the upper triangle of `j` (rows of a column are increasing).
    let add_column = |jac: &mut [f64], c: &[(usize, f64)], sign: f64| {
        for (k, &(i, vi)) in c.iter().enumerate() {
            let line = &mut jac[i * m..(i + 1) * m];
            let scale = sign * inv_xi * vi;
            for &(l, vl) in &c[k..] {
                line[l] += scale * vl;
            }
        }
    };
    let mut alpha = values.to_vec();
    let mut u = project(&alpha);
    let mut active = vec![false; d];
    // Σ_{j∈A} φ_j φ_jᵀ / ξ (upper triangle), kept up to date as columns enter and leave A.
    let mut gram_a = vec![0.0; m * m];
    let mut jac = vec![0.0; m * m];
    let mut settled = false;
    for _ in 0..200 {
        let (g, size) = residual(&alpha, &u);
        let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if settled || norm <= 1e-15 * size {
            break;
        }
        // J = I + Φ_A Φ_Aᵀ / ξ: the columns that entered or left A since the last step update
        // the kept sum (the rounding this accumulates can only slow the iteration, not move its
        // answer: F is computed afresh from Φ), then it is copied, mirrored.
        for ((c, was), &uj) in cols.iter().zip(active.iter_mut()).zip(&u) {
            let now = uj > 0.0;
            if now != *was {
                add_column(&mut gram_a, c, if now { 1.0 } else { -1.0 });
                *was = now;
            }
        }
        for i in 0..m {
            jac[i * m + i] = 1.0 + gram_a[i * m + i];
            for l in i + 1..m {
                let v = gram_a[i * m + l];
                jac[i * m + l] = v;
                jac[l * m + i] = v;
            }
        }
        let step = cholesky_solve(&mut jac, m, &g)?;
        // Backtracking on θ along −step (a descent direction: J is positive definite).
        let slope: f64 = -g.iter().zip(&step).map(|(a, b)| a * b).sum::<f64>();
        let here = theta(&alpha, &u);
        let mut t = 1.0;
        let (next, next_u) = loop {
            let trial: Vec<f64> = alpha.iter().zip(&step).map(|(a, s)| a - t * s).collect();
            let trial_u = project(&trial);
            if theta(&trial, &trial_u) <= here + 1e-4 * t * slope || t < 1e-12 {
                break (trial, trial_u);
            }
            t *= 0.5;
        };
        alpha = next;
        u = next_u;
        // A full step that leaves the active set as it was solved the problem on it exactly.
        settled = t == 1.0 && u.iter().zip(&active).all(|(&x, &a)| (x > 0.0) == a);
    }
    let (g, size) = residual(&alpha, &u);
    let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    (norm <= 1e-9 * size).then(|| u.iter().map(|&x| x.max(0.0) * inv_xi).collect())
}

/// `a · b` with four partial sums, so that the additions are not one chain of latencies.
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// Solves `A x = b` for a symmetric positive definite `A` (`n × n`, row-major, overwritten by its
/// lower Cholesky factor); `None` if a pivot is not positive.
fn cholesky_solve(a: &mut [f64], n: usize, b: &[f64]) -> Option<Vec<f64>> {
    for j in 0..n {
        let (done, rest) = a.split_at_mut(j * n);
        let row_j = &mut rest[..n];
        // L[j][k] for k < j, from the rows above; then the pivot.
        for k in 0..j {
            let row_k = &done[k * n..k * n + k];
            let dot = dot4(&row_j[..k], row_k);
            row_j[k] = (row_j[k] - dot) / done[k * n + k];
        }
        let pivot = row_j[j] - dot4(&row_j[..j], &row_j[..j]);
        if pivot.is_nan() || pivot <= 0.0 {
            return None;
        }
        row_j[j] = pivot.sqrt();
    }
    // L y = b, then Lᵀ x = y.
    let mut y = b.to_vec();
    for i in 0..n {
        let dot: f64 = a[i * n..i * n + i]
            .iter()
            .zip(&y[..i])
            .map(|(l, v)| l * v)
            .sum();
        y[i] = (y[i] - dot) / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = y[i];
        for k in i + 1..n {
            v -= a[k * n + i] * y[k];
        }
        y[i] = v / a[i * n + i];
    }
    Some(y)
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
    // it is positive (one factorisation, then the dropped weights taken out of the factor by
    // Givens rotations); the active-set steps below then reach the optimum from this feasible
    // point in a few iterations instead of one per weight.
    let mut start = Factor {
        idx: Vec::new(),
        rows: Vec::new(),
    };
    if (0..d).all(|j| start.push(gram, d, j)) {
        for _ in 0..20 {
            let sol = start.solve(rhs);
            if sol.iter().all(|&v| v > 0.0) {
                for (&j, &v) in start.idx.iter().zip(&sol) {
                    w[j] = v;
                    passive[j] = true;
                }
                factor = start;
                break;
            }
            // From the back, so that the positions still to remove do not shift.
            let dropped: Vec<usize> = (0..sol.len()).filter(|&i| sol[i] <= 0.0).collect();
            if !dropped.into_iter().rev().all(|pos| start.remove(pos)) || start.idx.is_empty() {
                break;
            }
        }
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
