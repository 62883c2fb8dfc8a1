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
/// `O(nnz(c_u) · |Γ|) ≤ O(P · |Γ|)`, and inserting an item costs the same.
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
}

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
        Ok(Self {
            n_items: counts.len(),
            n_parts,
            gammas: gammas.to_vec(),
            row_start,
            parts,
            counts: nonzero,
            basis,
            decay,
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

    /// `Δ_ij(u | S) = γ_j^{ψ_i(S)} g_{γ_j}(c_ui)`.
    #[inline]
    fn add_gain_features(&self, state: &DecayState, item: usize, scale: f64, out: &mut [f64]) {
        let fam = self.family;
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
