//! The paper's concave-over-modular family (Shi & Tokekar, Eq. 7): the family and its layouts
//! chosen at construction (here), the per-part look-up layouts (`layout.rs`), the objective of one
//! weight vector (`objective.rs`) and its factored softmax step (`softmax.rs`).

mod layout;
pub mod objective;
mod softmax;

use self::layout::{Groups, Lanes};
use crate::error::{Error, Result, check_len};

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
/// ## Layouts and costs
/// The counts are always stored sparsely (CSR). A marginal gain then costs `O(nnz(c_u) · |Γ|)`
/// multiply-adds (`≤ O(P · |Γ|)`). Two faster layouts are chosen automatically ([`Layout::Auto`]) by
/// an operation-count model, or forced with [`DecayFamily::with_layout`]:
/// - [`Layout::Lookup`] (counts ≤ 255): the state keeps, per part `i`, the table
///   `T_i[c] = Σ_j w_ij γ_j^{ψ_i} g_{γ_j}(c)` over the count values `c ≤ c_max`, so a gain is
///   `Σ_i T_i[c_ui]`: `P` table look-ups and adds, no multiplications, over one byte per count; the
///   smoothed greedy's expectation `Σ_u p_u Δ(u)` becomes a histogram of `p` over `(i, c_ui)`.
///   Inserting an item refreshes the tables of the parts it touches (`(c_max + 1) |Γ|` each).
///   When `(c_max + 1)³ ≤ 256` (or `²`) and there are enough items, the counts of three (or two)
///   consecutive parts are also packed into one byte: a batch of gains ([`Objective::gains`](crate::Objective::gains))
///   builds each group's table of code gains once and then costs one look-up per group (3
///   instead of 9 for the paper's 9 parts with counts ≤ 5), and the expectation's histogram takes
///   one update per group.
/// - [`Layout::Dense`]: an `n × P|Γ|` table of basis values, so gains are dense dot products that
///   the compiler vectorises.
///
/// All layouts give the same values up to rounding (the tests check this).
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
    /// The faster layout, if any.
    storage: Storage,
}

/// How a [`DecayFamily`] evaluates gains; see its "Layouts and costs".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Layout {
    /// Choose by the operation-count model (the default of [`DecayFamily::new`]).
    Auto,
    /// Sparse counts only.
    Sparse,
    /// A dense `n × P|Γ|` table of basis values.
    Dense,
    /// Per-part tables indexed by count (counts must be ≤ 255).
    Lookup,
}

#[derive(Debug, Clone)]
enum Storage {
    Sparse,
    /// `g_{γ_j}(c_ui)` for every item and (part, γ), zeros included: `n × P|Γ|`, row-major.
    Dense(Vec<f64>),
    /// `i · (max_count + 1) + c_ui` for every item and part (`n × P`): the position of the count in
    /// the per-part tables, and `g_{γ_j}(c)` for `c ≤ max_count` (`|Γ| × (max_count + 1)`).
    Lookup {
        offsets: Vec<u32>,
        max_count: usize,
        basis_by_count: Vec<f64>,
        groups: Option<Groups>,
        lanes: Option<Lanes>,
    },
}

/// Dense tables above this many entries are never built.
const DENSE_MAX_ENTRIES: usize = 1 << 24;

/// The lookup layout stores each item's per-part counts as bytes: counts up to `u8::MAX`.
const LOOKUP_MAX_COUNT: usize = u8::MAX as usize;

impl DecayFamily {
    /// Builds the family from one count vector per item (all of the same length `P ≥ 1`) and the
    /// decay parameters `Γ` (each in `(0, 1]`).
    ///
    /// # Errors
    /// [`Error::Empty`] for no items, no parts or no gammas; [`Error::Length`] for a count vector of
    /// another length than the first; [`Error::Gamma`] for a `γ` outside `(0, 1]` or NaN.
    pub fn new(counts: &[Vec<u32>], gammas: &[f64]) -> Result<Self> {
        Self::with_layout(counts, gammas, Layout::Auto)
    }

    /// As [`DecayFamily::new`], with the gain layout forced (or [`Layout::Auto`]).
    ///
    /// # Errors
    /// As [`DecayFamily::new`], and [`Error::Parameter`] for [`Layout::Lookup`] with a count above
    /// 255 or [`Layout::Dense`] above 2²⁴ table entries.
    pub fn with_layout(counts: &[Vec<u32>], gammas: &[f64], layout: Layout) -> Result<Self> {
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
        let mut family = Self::sparse(counts, gammas, n_parts)?;
        family.storage = match family.resolve(layout)? {
            Layout::Dense => family.dense_table(),
            Layout::Lookup => family.lookup_tables(),
            Layout::Sparse | Layout::Auto => Storage::Sparse,
        };
        Ok(family)
    }

    /// The family in its sparse layout: every item's nonzero counts (CSR), with each one's
    /// basis values and decays.
    fn sparse(counts: &[Vec<u32>], gammas: &[f64], n_parts: usize) -> Result<Self> {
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
            storage: Storage::Sparse,
        })
    }

    /// The largest nonzero count (0 for none).
    fn max_count(&self) -> usize {
        self.counts.iter().copied().max().unwrap_or(0) as usize
    }

    /// The layout `layout` asks for, [`Layout::Auto`] resolved by the operation-count model;
    /// a forced layout the family cannot take is an error.
    fn resolve(&self, layout: Layout) -> Result<Layout> {
        let (n_items, n_parts, n_gammas) = (self.n_items, self.n_parts, self.gammas.len());
        let stride = n_parts * n_gammas;
        let max_count = self.max_count();
        // Operation counts per step of a greedy over all items: CSR multiply-adds, dense
        // multiply-adds (vectorised: counted at half), look-ups plus the table refresh.
        let sparse_ops = (self.parts.len() * n_gammas) as f64;
        let dense_ops = 0.5 * (n_items * stride) as f64;
        let lookup_ops = (n_items * n_parts + n_parts * (max_count + 1) * n_gammas) as f64;
        Ok(match layout {
            Layout::Auto
                if max_count <= LOOKUP_MAX_COUNT && lookup_ops <= sparse_ops.min(dense_ops) =>
            {
                Layout::Lookup
            }
            Layout::Auto if dense_ops < sparse_ops && n_items * stride <= DENSE_MAX_ENTRIES => {
                Layout::Dense
            }
            Layout::Auto => Layout::Sparse,
            Layout::Lookup if max_count > LOOKUP_MAX_COUNT => {
                return Err(Error::Parameter {
                    what: "largest count",
                    value: max_count as f64,
                    reason: "the lookup layout stores counts as bytes (at most 255)",
                });
            }
            Layout::Dense if n_items * stride > DENSE_MAX_ENTRIES => {
                return Err(Error::Parameter {
                    what: "dense table entries",
                    value: (n_items * stride) as f64,
                    reason: "the dense layout is limited to 2^24 entries",
                });
            }
            other => other,
        })
    }

    /// The dense layout: every item's basis values for every (part, γ), zeros included.
    fn dense_table(&self) -> Storage {
        let n_gammas = self.gammas.len();
        let stride = self.n_parts * n_gammas;
        let mut table = vec![0.0; self.n_items * stride];
        for item in 0..self.n_items {
            for nz in self.row_start[item]..self.row_start[item + 1] {
                let at = item * stride + self.parts[nz] as usize * n_gammas;
                table[at..at + n_gammas]
                    .copy_from_slice(&self.basis[nz * n_gammas..(nz + 1) * n_gammas]);
            }
        }
        Storage::Dense(table)
    }

    /// The lookup layout: each (item, part)'s position in the per-part tables of basis values
    /// by count, and the tables.
    fn lookup_tables(&self) -> Storage {
        let (n_items, n_parts) = (self.n_items, self.n_parts);
        let max_count = self.max_count();
        let width = max_count + 1;
        let mut offsets: Vec<u32> = (0..n_items * n_parts)
            .map(|k| ((k % n_parts) * width) as u32)
            .collect();
        for item in 0..n_items {
            for nz in self.row_start[item]..self.row_start[item + 1] {
                offsets[item * n_parts + self.parts[nz] as usize] += self.counts[nz];
            }
        }
        let basis_by_count = self
            .gammas
            .iter()
            .flat_map(|&g| (0..=max_count).map(move |c| geometric_basis(g, c as f64)))
            .collect();
        let groups = Groups::pack(&offsets, n_items, n_parts, width);
        let lanes = Lanes::new(&offsets, n_items, n_parts, width);
        Storage::Lookup {
            offsets,
            max_count,
            basis_by_count,
            groups,
            lanes,
        }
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

    /// The layout chosen for the gains.
    #[must_use]
    pub fn layout(&self) -> Layout {
        match self.storage {
            Storage::Sparse => Layout::Sparse,
            Storage::Dense(_) => Layout::Dense,
            Storage::Lookup { .. } => Layout::Lookup,
        }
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

#[cfg(test)]
#[expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::objective::traits::{LinearObjective as _, Objective as _};

    /// The same family with its lanes dropped: every part's offset read, as before them.
    fn without_lanes(family: &DecayFamily) -> DecayFamily {
        let mut plain = family.clone();
        if let Storage::Lookup { lanes, .. } = &mut plain.storage {
            *lanes = None;
        }
        plain
    }

    #[test]
    fn lanes_give_the_full_rows_sums_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (n, p) in [(40, 5), (60, 9), (200, 100), (150, 103)] {
            // Mostly zero counts, as a tour's over many parts.
            let counts: Vec<Vec<u32>> = (0..n)
                .map(|_| {
                    (0..p)
                        .map(|_| {
                            if rng.random_range(0..4) == 0 {
                                rng.random_range(1..=7)
                            } else {
                                0
                            }
                        })
                        .collect()
                })
                .collect();
            let fam =
                DecayFamily::with_layout(&counts, &[0.001, 0.5, 1.0], Layout::Lookup).unwrap();
            assert!(
                matches!(&fam.storage, Storage::Lookup { lanes: Some(_), .. }),
                "n {n} p {p}"
            );
            let plain = without_lanes(&fam);
            let w: Vec<f64> = (0..fam.n_params())
                .map(|_| rng.random_range(0.0..2.0))
                .collect();
            let (f, g) = (
                fam.with_weights(&w).unwrap(),
                plain.with_weights(&w).unwrap(),
            );
            let mut state = f.empty_state();
            let items: Vec<usize> = (0..n).collect();
            let scales: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
            for step in 0..4 {
                for u in 0..n {
                    assert_eq!(f.gain(&state, u).to_bits(), g.gain(&state, u).to_bits());
                }
                let (mut a, mut b) = (vec![0.0; w.len()], vec![0.0; w.len()]);
                f.add_gain_features_sum(&state, &items, &scales, &mut a);
                g.add_gain_features_sum(&state, &items, &scales, &mut b);
                assert_eq!(a, b, "n {n} p {p} step {step}");
                f.insert(&mut state, step * 7 % n);
            }
        }
        // Features on a state without tables are the features on a full state, to the bit.
        for layout in [Layout::Sparse, Layout::Dense, Layout::Lookup] {
            let counts: Vec<Vec<u32>> = (0..20)
                .map(|_| (0..7).map(|_| rng.random_range(0..4)).collect())
                .collect();
            let fam = DecayFamily::with_layout(&counts, &[0.001, 0.5, 1.0], layout).unwrap();
            let w: Vec<f64> = (0..fam.n_params())
                .map(|_| rng.random_range(0.0..2.0))
                .collect();
            let f = fam.with_weights(&w).unwrap();
            let selection = [3, 17, 0, 9, 12];
            let (mut state, mut phi) = (f.empty_state(), vec![0.0; w.len()]);
            for &u in &selection {
                f.add_gain_features(&state, u, 1.0, &mut phi);
                f.insert(&mut state, u);
            }
            assert_eq!(f.features(&selection).unwrap(), phi, "{layout:?}");
        }
        // Dense counts keep the full rows.
        let dense: Vec<Vec<u32>> = (0..30)
            .map(|u| (0..9).map(|i| 1 + (u + i) as u32 % 5).collect())
            .collect();
        let fam = DecayFamily::with_layout(&dense, &[0.5], Layout::Lookup).unwrap();
        assert!(matches!(&fam.storage, Storage::Lookup { lanes: None, .. }));
    }
}
