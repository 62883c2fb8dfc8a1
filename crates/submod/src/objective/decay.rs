//! The paper's concave-over-modular family (Shi & Tokekar, Eq. 7).

use super::{LinearObjective, Objective};
use crate::error::{Error, Result, check_len, check_nonnegative};

/// `g_γ(x) = Σ_{a=1..x} γ^(a−1)`, extended to real `x ≥ 0` as `(1 − γ^x)/(1 − γ)` (`x` for `γ = 1`).
///
/// Computed with `expm1` so that it stays accurate for `γ` close to 1.
#[must_use]
pub fn geometric_basis(gamma: f64, x: f64) -> f64 {
    if gamma == 1.0 {
        x
    } else {
        let ln_gamma = gamma.ln();
        (x * ln_gamma).exp_m1() / ln_gamma.exp_m1()
    }
}

/// The structure of the paper's objective family: per-item count vectors over `P` parts and the set
/// `Γ` of decay parameters; weights are supplied separately by [`DecayFamily::with_weights`].
///
/// For an item set `S`, `ψ_i(S) = Σ_{u∈S} c_ui` is the total count of part `i`, and
///
/// `f(S, w) = Σ_i Σ_j w_ij g_{γ_j}(ψ_i(S))`,  `g_γ(ψ) = Σ_{a=1..ψ} γ^(a−1)`,
///
/// a nonnegative combination of concave functions of modular functions: monotone submodular for
/// `w ≥ 0`. In the paper the items are candidate UGV tours and `c_ui` counts the tour's road vertices in
/// partition `W_i`. Weights are laid out part-major: `w[i * |Γ| + j]`.
///
/// Counts are stored sparsely (only nonzero `c_ui`), so a marginal gain costs
/// `O(nnz(c_u) · |Γ|) ≤ O(P · |Γ|)`, and inserting an item costs the same. When at least a quarter
/// of the counts are nonzero (and the table is below 2²⁴ entries), the basis values are also kept
/// as a dense `n × P|Γ|` table: gains become dense dot products that the compiler vectorises,
/// which is faster at that density. Both layouts give the same values up to rounding.
///
/// # Example
/// ```
/// use dol_submod::{DecayFamily, Objective};
///
/// // Two parts, Γ = {0.5, 1}; item 0 has counts (2, 0), item 1 has (1, 1).
/// let family = DecayFamily::new(&[vec![2, 0], vec![1, 1]], &[0.5, 1.0])?;
/// let w = [1.0, 0.0, 0.0, 1.0]; // w_{0,γ=0.5} = 1, w_{1,γ=1} = 1
/// let f = family.with_weights(&w)?;
/// // ψ = (3, 1): 1 + 0.5 + 0.25 from part 0, plus 1 from part 1.
/// assert!((f.value(&[0, 1])? - 2.75).abs() < 1e-12);
/// # Ok::<(), dol_submod::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct DecayFamily {
    n_items: usize,
    n_parts: usize,
    gammas: Vec<f64>,
    /// CSR row starts into `parts`/`counts` (length `n_items + 1`).
    row_start: Vec<usize>,
    /// Part of each nonzero count.
    parts: Vec<u32>,
    /// Each nonzero count.
    counts: Vec<u32>,
    /// `g_{γ_j}(c)` for each nonzero `c`, `|Γ|` entries per nonzero.
    basis: Vec<f64>,
    /// `γ_j^c` for each nonzero `c`, `|Γ|` entries per nonzero.
    decay: Vec<f64>,
    /// `g_{γ_j}(c_ui)` for every item and (part, γ), zeros included: `n × P|Γ|`, row-major, when
    /// the counts are dense enough for it to pay.
    dense: Option<Vec<f64>>,
}

/// Dense storage is used from this fraction of nonzero counts on.
const DENSE_MIN_DENSITY: f64 = 0.25;
/// … and up to this many table entries.
const DENSE_MAX_ENTRIES: usize = 1 << 24;

impl DecayFamily {
    /// Builds the family from one count vector per item (all of the same length `P ≥ 1`) and the
    /// decay parameters `Γ` (each in `(0, 1]`).
    ///
    /// # Errors
    /// [`Error::Empty`] for no items, no parts or no gammas; [`Error::Length`] for a count vector of
    /// another length than the first; [`Error::Gamma`] for a `γ` outside `(0, 1]` or NaN.
    pub fn new(counts: &[Vec<u32>], gammas: &[f64]) -> Result<Self> {
        let first = counts.first().ok_or(Error::Empty { what: "counts" })?;
        let n_parts = first.len();
        if n_parts == 0 {
            return Err(Error::Empty {
                what: "count vector",
            });
        }
        if gammas.is_empty() {
            return Err(Error::Empty { what: "gammas" });
        }
        for (index, &value) in gammas.iter().enumerate() {
            if !(value > 0.0 && value <= 1.0) {
                return Err(Error::Gamma { index, value });
            }
        }
        let n_gammas = gammas.len();
        let mut row_start = Vec::with_capacity(counts.len() + 1);
        let (mut parts, mut nonzero, mut basis, mut decay) = (vec![], vec![], vec![], vec![]);
        row_start.push(0);
        for row in counts {
            check_len("count vector", row.len(), n_parts)?;
            for (part, &c) in row.iter().enumerate() {
                if c == 0 {
                    continue;
                }
                parts.push(part as u32);
                nonzero.push(c);
                for &gamma in gammas {
                    basis.push(geometric_basis(gamma, f64::from(c)));
                    decay.push(gamma.powi(c as i32));
                }
            }
            row_start.push(parts.len());
        }
        debug_assert_eq!(basis.len(), parts.len() * n_gammas);
        let n_items = counts.len();
        let stride = n_parts * n_gammas;
        let density = parts.len() as f64 / (n_items * n_parts) as f64;
        let dense =
            (density >= DENSE_MIN_DENSITY && n_items * stride <= DENSE_MAX_ENTRIES).then(|| {
                let mut table = vec![0.0; n_items * stride];
                for item in 0..n_items {
                    for nz in row_start[item]..row_start[item + 1] {
                        let at = item * stride + parts[nz] as usize * n_gammas;
                        table[at..at + n_gammas]
                            .copy_from_slice(&basis[nz * n_gammas..(nz + 1) * n_gammas]);
                    }
                }
                table
            });
        Ok(Self {
            n_items,
            n_parts,
            gammas: gammas.to_vec(),
            row_start,
            parts,
            counts: nonzero,
            basis,
            decay,
            dense,
        })
    }

    /// Number of items (the ground set is `0..n_items`).
    #[must_use]
    pub fn n_items(&self) -> usize {
        self.n_items
    }

    /// Number of parts `P`.
    #[must_use]
    pub fn n_parts(&self) -> usize {
        self.n_parts
    }

    /// The decay parameters `Γ`.
    #[must_use]
    pub fn gammas(&self) -> &[f64] {
        &self.gammas
    }

    /// Length of the weight vector, `P · |Γ|`.
    #[must_use]
    pub fn n_params(&self) -> usize {
        self.n_parts * self.gammas.len()
    }

    /// The nonzero counts of `item` as `(part, count)` pairs, in increasing part order.
    ///
    /// # Panics
    /// If `item >= n_items()`.
    pub fn counts(&self, item: usize) -> impl Iterator<Item = (usize, u32)> + '_ {
        let range = self.row_start[item]..self.row_start[item + 1];
        self.parts[range.clone()]
            .iter()
            .zip(&self.counts[range])
            .map(|(&p, &c)| (p as usize, c))
    }

    /// The objective with weights `w` (length `P · |Γ|`, part-major, finite and `≥ 0`).
    ///
    /// # Errors
    /// [`Error::Length`], [`Error::NotFinite`] or [`Error::Negative`] naming `weights`.
    pub fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<DecayObjective<'a>> {
        check_len("weights", weights.len(), self.n_params())?;
        check_nonnegative("weights", weights)?;
        Ok(DecayObjective {
            family: self,
            weights,
        })
    }

    /// `φ(S)` computed directly from the part totals `ψ(S)` (length `P`):
    /// `φ_ij = g_{γ_j}(ψ_i)`. An independent check of the incremental features.
    #[must_use]
    pub fn features_from_totals(&self, psi: &[u64]) -> Vec<f64> {
        psi.iter()
            .flat_map(|&p| {
                self.gammas
                    .iter()
                    .map(move |&g| geometric_basis(g, p as f64))
            })
            .collect()
    }
}

/// The paper's objective `f(·, w)` for one weight vector; see [`DecayFamily`].
#[derive(Debug, Clone, Copy)]
pub struct DecayObjective<'a> {
    family: &'a DecayFamily,
    weights: &'a [f64],
}

/// Incremental state of a [`DecayObjective`]: part totals `ψ`, `γ_j^{ψ_i}` and `w_ij γ_j^{ψ_i}`.
#[derive(Debug, Clone)]
pub struct DecayState {
    /// `ψ_i(S)` for each part.
    pub psi: Vec<u64>,
    /// `γ_j^{ψ_i}`, part-major.
    pow: Vec<f64>,
    /// `w_ij γ_j^{ψ_i}`, part-major.
    wpow: Vec<f64>,
}

impl<'a> DecayObjective<'a> {
    /// The family this objective belongs to.
    #[must_use]
    pub fn family(&self) -> &'a DecayFamily {
        self.family
    }
}

impl Objective for DecayObjective<'_> {
    type State = DecayState;

    fn n_items(&self) -> usize {
        self.family.n_items
    }

    fn empty_state(&self) -> DecayState {
        DecayState {
            psi: vec![0; self.family.n_parts],
            pow: vec![1.0; self.weights.len()],
            wpow: self.weights.to_vec(),
        }
    }

    /// `Σ_{i: c_ui > 0} Σ_j w_ij γ_j^{ψ_i} g_{γ_j}(c_ui)`: `O(nnz(c_u) · |Γ|)`.
    #[inline]
    fn gain(&self, state: &DecayState, item: usize) -> f64 {
        let fam = self.family;
        if let Some(table) = &fam.dense {
            let stride = state.wpow.len();
            return dot(&state.wpow, &table[item * stride..(item + 1) * stride]);
        }
        let g = fam.gammas.len();
        let (lo, hi) = (fam.row_start[item], fam.row_start[item + 1]);
        let mut total = 0.0;
        if g == 3 {
            // The paper's |Γ| = 3, unrolled.
            for nz in lo..hi {
                let p = fam.parts[nz] as usize * 3;
                let b = &fam.basis[nz * 3..nz * 3 + 3];
                let wp = &state.wpow[p..p + 3];
                total += wp[0] * b[0] + wp[1] * b[1] + wp[2] * b[2];
            }
        } else {
            for nz in lo..hi {
                let p = fam.parts[nz] as usize * g;
                let b = &fam.basis[nz * g..nz * g + g];
                total += state.wpow[p..p + g]
                    .iter()
                    .zip(b)
                    .map(|(w, b)| w * b)
                    .sum::<f64>();
            }
        }
        total
    }

    fn insert(&self, state: &mut DecayState, item: usize) {
        let fam = self.family;
        let g = fam.gammas.len();
        for nz in fam.row_start[item]..fam.row_start[item + 1] {
            let part = fam.parts[nz] as usize;
            state.psi[part] += u64::from(fam.counts[nz]);
            for j in 0..g {
                let k = part * g + j;
                state.pow[k] *= fam.decay[nz * g + j];
                state.wpow[k] = self.weights[k] * state.pow[k];
            }
        }
    }
}

impl LinearObjective for DecayObjective<'_> {
    fn weights(&self) -> &[f64] {
        self.weights
    }

    /// Dense layout: `out += γ^ψ ⊙ Σ_t scales[t] · g(c_{items[t]})`, one multiply-add per entry and
    /// item (the `γ^ψ` factor is applied once at the end).
    fn add_gain_features_sum(
        &self,
        state: &DecayState,
        items: &[usize],
        scales: &[f64],
        out: &mut [f64],
    ) {
        const STACK: usize = 64;
        let Some(table) = &self.family.dense else {
            for (&item, &scale) in items.iter().zip(scales) {
                if scale != 0.0 {
                    self.add_gain_features(state, item, scale, out);
                }
            }
            return;
        };
        let stride = state.pow.len();
        let mut heap;
        let mut stack = [0.0; STACK];
        let acc: &mut [f64] = if stride <= STACK {
            &mut stack[..stride]
        } else {
            heap = vec![0.0; stride];
            &mut heap
        };
        for (&item, &scale) in items.iter().zip(scales) {
            if scale != 0.0 {
                let row = &table[item * stride..(item + 1) * stride];
                for (a, b) in acc.iter_mut().zip(row) {
                    *a += scale * b;
                }
            }
        }
        for ((o, pw), a) in out.iter_mut().zip(&state.pow).zip(acc.iter()) {
            *o += pw * a;
        }
    }

    /// `Δ_ij(u | S) = γ_j^{ψ_i(S)} g_{γ_j}(c_ui)`.
    #[inline]
    fn add_gain_features(&self, state: &DecayState, item: usize, scale: f64, out: &mut [f64]) {
        let fam = self.family;
        if let Some(table) = &fam.dense {
            let stride = state.pow.len();
            let row = &table[item * stride..(item + 1) * stride];
            for ((o, pw), b) in out.iter_mut().zip(&state.pow).zip(row) {
                *o += scale * pw * b;
            }
            return;
        }
        let g = fam.gammas.len();
        for nz in fam.row_start[item]..fam.row_start[item + 1] {
            let p = fam.parts[nz] as usize * g;
            let b = &fam.basis[nz * g..nz * g + g];
            for ((o, pw), b) in out[p..p + g].iter_mut().zip(&state.pow[p..p + g]).zip(b) {
                *o += scale * pw * b;
            }
        }
    }
}

/// `a · b` with four independent partial sums, so that the loop vectorises.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let mut chunks_a = a.chunks_exact(4);
    let mut chunks_b = b.chunks_exact(4);
    for (x, y) in (&mut chunks_a).zip(&mut chunks_b) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut total = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in chunks_a.remainder().iter().zip(chunks_b.remainder()) {
        total += x * y;
    }
    total
}
