//! The fit with more weights than rows: the dual, an `m`-variable strongly convex piecewise
//! quadratic in the residual, solved by semismooth Newton (with a dense Cholesky solve per step).

use crate::error::{LearnError, Result};
use crate::kernels::dot_alternate_pairs;

use super::problem::{Fit, check, quality};
use super::triangular::{Dense, backward, forward};

/// The fit through its dual, for more parameters than rows (a per-vertex family: 7200 weights
/// from 560 selections), where the `d × d` Gram matrix is the wrong tool.
///
/// With `α = f − Φw` the optimality conditions read `w = max(Φᵀα, 0)/ξ` and
/// `F(α) = α + Φ max(Φᵀα, 0)/ξ − f = 0`: `F` is the gradient of the strongly convex, piecewise
/// quadratic `θ(α) = ½‖α‖² + ‖max(Φᵀα, 0)‖²/(2ξ) − fᵀα` over `m` variables. Semismooth Newton
/// solves it: the step solves `(I + Φ_A Φ_Aᵀ/ξ) Δ = −F` for the columns `A` with `(Φᵀα)_j > 0`
/// (an `m × m` system, built from each column's nonzeros, `O(Σ_j nnz(φ_j)²)`), with a backtracking
/// line search on `θ`; once `A` stops changing, a full step solves the problem on it, up to the
/// rounding of the solve. When `J` is ill-conditioned (a small `ξ` against large features) that
/// rounding can leave the residual above its `1e-9` tolerance, so the iteration goes on with the
/// same `A` — a step of iterative refinement each — until it is below. Φ is read column by column
/// through its nonzeros (a tour touches a few dozen of the vertices).
///
/// # Errors
/// As [`fit_weights`](crate::fit::fit_weights), and [`LearnError::Data`] for `ξ = 0` (the dual
/// needs `ξ > 0`), a Newton system that is not positive definite in floating point, or an
/// iteration whose residual is not below `1e-9` of its terms within 200 steps, with that
/// residual ([`fit_weights`](crate::fit::fit_weights) then solves the primal).
pub fn fit_weights_dual(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<Fit> {
    let d = check(features, values, xi)?;
    if xi == 0.0 {
        return Err(LearnError::Data("the dual fit needs a ridge ξ > 0".into()));
    }
    let w = dual_newton(features, values, xi, d).map_err(LearnError::Data)?;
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

/// The dual problem of one fit: the columns of `Φ` (sparse), the values `f` and `1/ξ`.
struct Dual<'a> {
    cols: Vec<Vec<(usize, f64)>>,
    values: &'a [f64],
    inv_xi: f64,
}

impl Dual<'_> {
    /// `u = Φᵀα`.
    fn project(&self, alpha: &[f64]) -> Vec<f64> {
        self.cols
            .iter()
            .map(|c| c.iter().map(|&(i, v)| v * alpha[i]).sum())
            .collect()
    }

    /// `θ(α)`, from `u = Φᵀα`.
    fn theta(&self, alpha: &[f64], u: &[f64]) -> f64 {
        let quad: f64 = u.iter().map(|&x| x.max(0.0).powi(2)).sum();
        alpha
            .iter()
            .zip(self.values)
            .map(|(a, f)| 0.5 * a * a - f * a)
            .sum::<f64>()
            + 0.5 * self.inv_xi * quad
    }

    /// `F(α) = ∇θ(α)` and the size of its terms (`‖α − f‖ + ‖Φw‖`), against which it is small.
    fn residual(&self, alpha: &[f64], u: &[f64]) -> (Vec<f64>, f64) {
        let m = self.values.len();
        let mut g: Vec<f64> = alpha.iter().zip(self.values).map(|(a, f)| a - f).collect();
        let mut fitted = vec![0.0; m];
        for (c, &uj) in self.cols.iter().zip(u) {
            if uj > 0.0 {
                let wj = uj * self.inv_xi;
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
    }

    /// `J = I + Φ_A Φ_Aᵀ / ξ` into `jac` (full, `m × m`), `A` the columns with `u_j > 0`: the
    /// columns that entered or left `A` since the last call (`active`) update the kept upper
    /// triangle `gram_a` (the rounding this accumulates can only slow the iteration, not move
    /// its answer: `F` is computed afresh from `Φ`), which is then copied, mirrored.
    fn jacobian(&self, u: &[f64], active: &mut [bool], gram_a: &mut [f64], jac: &mut [f64]) {
        let m = self.values.len();
        for ((c, was), &uj) in self.cols.iter().zip(active.iter_mut()).zip(u) {
            let now = uj > 0.0;
            if now != *was {
                // `± φ_j φ_jᵀ / ξ` on the upper triangle (rows of a column are increasing).
                let sign = if now { 1.0 } else { -1.0 };
                for (k, &(i, vi)) in c.iter().enumerate() {
                    let line = &mut gram_a[i * m..(i + 1) * m];
                    let scale = sign * self.inv_xi * vi;
                    for &(l, vl) in &c[k..] {
                        line[l] += scale * vl;
                    }
                }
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
    }

    /// Backtracking on `θ` from `alpha` along `−step` (a descent direction: `J` is positive
    /// definite): the point reached, its `u`, and the step length taken.
    fn line_search(
        &self,
        alpha: &[f64],
        u: &[f64],
        g: &[f64],
        step: &[f64],
    ) -> (Vec<f64>, Vec<f64>, f64) {
        let slope: f64 = -g.iter().zip(step).map(|(a, b)| a * b).sum::<f64>();
        let here = self.theta(alpha, u);
        let mut t = 1.0;
        loop {
            let trial: Vec<f64> = alpha.iter().zip(step).map(|(a, s)| a - t * s).collect();
            let trial_u = self.project(&trial);
            if self.theta(&trial, &trial_u) <= here + 1e-4 * t * slope || t < 1e-12 {
                return (trial, trial_u, t);
            }
            t *= 0.5;
        }
    }
}

/// The relative residual `‖F(α)‖ / (‖α − f‖ + ‖Φw‖)` the dual's answer must reach.
const TOLERANCE: f64 = 1e-9;

/// Semismooth Newton on the dual of [`fit_weights_dual`]: `w`, or why there is none (a system
/// that is not positive definite, or a residual above [`TOLERANCE`] after the iteration budget).
fn dual_newton(
    features: &[Vec<f64>],
    values: &[f64],
    xi: f64,
    d: usize,
) -> std::result::Result<Vec<f64>, String> {
    let m = values.len();
    let dual = Dual {
        cols: columns(features, d),
        values,
        inv_xi: 1.0 / xi,
    };
    let mut alpha = values.to_vec();
    let mut u = dual.project(&alpha);
    let mut active = vec![false; d];
    // Σ_{j∈A} φ_j φ_jᵀ / ξ (upper triangle), kept up to date as columns enter and leave A.
    let mut gram_a = vec![0.0; m * m];
    let mut jac = vec![0.0; m * m];
    let mut settled = false;
    for _ in 0..STEPS {
        let (g, size) = dual.residual(&alpha, &u);
        let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        // Settled and within tolerance, or exact to rounding: done. Settled but above the
        // tolerance (an ill-conditioned `J`): refine with another step on the same `A`.
        if (settled && norm <= TOLERANCE * size) || norm <= 1e-15 * size {
            break;
        }
        dual.jacobian(&u, &mut active, &mut gram_a, &mut jac);
        let step = cholesky_solve(&mut jac, m, &g).ok_or_else(|| {
            "the dual fit's Newton system is not positive definite in floating point".to_string()
        })?;
        let (next, next_u, t) = dual.line_search(&alpha, &u, &g, &step);
        alpha = next;
        u = next_u;
        // A full step that leaves the active set as it was solved the problem on it exactly.
        settled = t == 1.0 && u.iter().zip(&active).all(|(&x, &a)| (x > 0.0) == a);
    }
    let (g, size) = dual.residual(&alpha, &u);
    let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm <= TOLERANCE * size {
        Ok(u.iter().map(|&x| x.max(0.0) * dual.inv_xi).collect())
    } else {
        Err(format!(
            "after {STEPS} steps the dual fit's Newton iteration has a relative residual of {:.1e}, above {TOLERANCE:.0e}",
            norm / size
        ))
    }
}

/// The Newton steps [`dual_newton`] takes at most.
const STEPS: usize = 200;

/// Solves `A x = b` for a symmetric positive definite `A` (`n × n`, row-major, overwritten by its
/// lower Cholesky factor); `None` if a pivot is not positive.
fn cholesky_solve(a: &mut [f64], n: usize, b: &[f64]) -> Option<Vec<f64>> {
    for j in 0..n {
        let (done, rest) = a.split_at_mut(j * n);
        let row_j = &mut rest[..n];
        // L[j][k] for k < j, from the rows above; then the pivot.
        for k in 0..j {
            let row_k = &done[k * n..k * n + k];
            let dot = dot_alternate_pairs(&row_j[..k], row_k);
            row_j[k] = (row_j[k] - dot) / done[k * n + k];
        }
        let pivot = row_j[j] - dot_alternate_pairs(&row_j[..j], &row_j[..j]);
        if pivot.is_nan() || pivot <= 0.0 {
            return None;
        }
        row_j[j] = pivot.sqrt();
    }
    // L y = b, then Lᵀ x = y.
    let mut y = b.to_vec();
    let l = Dense { a, n };
    forward(&l, &mut y);
    backward(&l, &mut y);
    Some(y)
}
