//! The fit from 200 parameters on: the active-set method on the normal equations, with an
//! updatable Cholesky factor of the passive block.

use crate::error::Result;

use super::problem::{Fit, check, quality};
use super::reference::fit_weights_augmented;
use super::triangular::{backward, forward};

/// The fit on the normal equations at any size (see [`fit_weights`](crate::fit::fit_weights)); with `ξ = 0`, or a passive
/// block that is not positive definite, the augmented system instead.
///
/// # Errors
/// As [`fit_weights`](crate::fit::fit_weights).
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
        let mut y: Vec<f64> = self.idx.iter().map(|&i| gram[i * d + j]).collect();
        forward(&self.rows, &mut y);
        y.push(0.0);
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
        let mut y: Vec<f64> = self.idx.iter().map(|&k| rhs[k]).collect();
        forward(&self.rows, &mut y);
        backward(&self.rows, &mut y);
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
    let mut factor = warm_start(gram, rhs, d, &mut w, &mut passive);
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
            step_towards(&mut factor, &s, &mut w, &mut passive, scale)?;
            if factor.idx.is_empty() {
                break;
            }
        }
        g = gradient(&w, &factor.idx);
    }
    Some(w)
}

/// The warm start of [`active_set`]: the support of the unconstrained ridge solution, shrunk
/// until the solution on it is positive (one factorisation, then the dropped weights taken out
/// of the factor by Givens rotations), so that the active-set steps reach the optimum from this
/// feasible point in a few iterations instead of one per weight. Sets `w` and `passive` on the
/// support and returns its factor; an empty factor (and `w` untouched) if none is found in 20
/// rounds.
fn warm_start(gram: &[f64], rhs: &[f64], d: usize, w: &mut [f64], passive: &mut [bool]) -> Factor {
    let empty = || Factor {
        idx: Vec::new(),
        rows: Vec::new(),
    };
    let mut start = empty();
    if !(0..d).all(|j| start.push(gram, d, j)) {
        return empty();
    }
    for _ in 0..20 {
        let sol = start.solve(rhs);
        if sol.iter().all(|&v| v > 0.0) {
            for (&j, &v) in start.idx.iter().zip(&sol) {
                w[j] = v;
                passive[j] = true;
            }
            return start;
        }
        // From the back, so that the positions still to remove do not shift.
        let dropped: Vec<usize> = (0..sol.len()).filter(|&i| sol[i] <= 0.0).collect();
        if !dropped.into_iter().rev().all(|pos| start.remove(pos)) || start.idx.is_empty() {
            break;
        }
    }
    empty()
}

/// One inner step of [`active_set`]: from `w` towards `s` (the solution on the passive set,
/// not all positive) as far as feasibility allows; the weights that reach zero leave the passive
/// set and the factor. `None` if the factor cannot be updated.
fn step_towards(
    factor: &mut Factor,
    s: &[f64],
    w: &mut [f64],
    passive: &mut [bool],
    scale: f64,
) -> Option<()> {
    let mut alpha = f64::INFINITY;
    for (&k, &v) in factor.idx.iter().zip(s) {
        if v <= 0.0 {
            alpha = alpha.min(w[k] / (w[k] - v));
        }
    }
    let mut leaving = Vec::new();
    for (&k, &v) in factor.idx.iter().zip(s) {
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
    Some(())
}
