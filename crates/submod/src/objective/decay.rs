//! The paper's concave-over-modular family (Shi & Tokekar, Eq. 7).

use super::{LinearObjective, Objective, SoftmaxStep, plain_softmax_step};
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
///   consecutive parts are also packed into one byte: a batch of gains ([`Objective::gains`])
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

/// The nonzero counts' offsets of each item, split by the partial sum of [`lookup_sum`] they
/// fall in (part `i` in lane `i mod 4`, the parts past the last whole four in lane 0), each lane in
/// part order: a gain is then a look-up per nonzero count instead of one per part, and equals
/// `lookup_sum` over every part to the bit (a zero count's entry is `±0.0`, and each lane adds
/// the same terms in the same order). Kept when at most 3/4 of the counts are nonzero.
///
/// For the gains, the four lanes are interleaved and padded to the longest with the offset of a
/// zero count (part 0's), so that one loop carries four independent sums: a lane's running sum
/// starts at `+0.0` and adding `±0.0` to it leaves it unchanged, so the padding changes no bit.
#[derive(Debug, Clone)]
struct Lanes {
    /// `starts[u]..starts[u + 1]`: item `u`'s nonzero offsets in `at`, lane after lane.
    starts: Vec<u32>,
    at: Vec<u32>,
    /// `rows[u]..rows[u + 1]`: item `u`'s rows of four offsets (one per lane) in `padded`.
    rows: Vec<u32>,
    padded: Vec<[u32; 4]>,
}

impl Lanes {
    fn new(offsets: &[u32], n_items: usize, n_parts: usize, width: usize) -> Option<Self> {
        let nonzero = offsets
            .iter()
            .enumerate()
            .filter(|&(k, &at)| at as usize != (k % n_parts) * width)
            .count();
        if 4 * nonzero > 3 * n_items * n_parts {
            return None;
        }
        let whole = n_parts - n_parts % 4;
        let lane = |part: usize| if part < whole { part % 4 } else { 0 };
        let mut lanes = Self {
            starts: Vec::with_capacity(n_items + 1),
            at: Vec::with_capacity(nonzero),
            rows: Vec::with_capacity(n_items + 1),
            padded: Vec::with_capacity(nonzero / 3),
        };
        lanes.starts.push(0);
        lanes.rows.push(0);
        let mut split: [Vec<u32>; 4] = Default::default();
        for row in offsets.chunks_exact(n_parts) {
            split.iter_mut().for_each(Vec::clear);
            for (part, &o) in row.iter().enumerate() {
                if o as usize != part * width {
                    split[lane(part)].push(o);
                }
            }
            let longest = split.iter().map(Vec::len).max().unwrap_or(0);
            for j in 0..longest {
                // Offset 0 is part 0's zero count.
                lanes
                    .padded
                    .push([0, 1, 2, 3].map(|l| split[l].get(j).copied().unwrap_or(0)));
            }
            split.iter().for_each(|l| lanes.at.extend_from_slice(l));
            lanes.starts.push(u32::try_from(lanes.at.len()).ok()?);
            lanes.rows.push(u32::try_from(lanes.padded.len()).ok()?);
        }
        Some(lanes)
    }

    /// `lookup_sum` of the item's whole row.
    #[inline]
    fn sum(&self, item: usize, table: &[f64]) -> f64 {
        let rows = &self.padded[self.rows[item] as usize..self.rows[item + 1] as usize];
        let (mut a0, mut a1, mut a2, mut a3) = (0.0, 0.0, 0.0, 0.0);
        for r in rows {
            a0 += table[r[0] as usize];
            a1 += table[r[1] as usize];
            a2 += table[r[2] as usize];
            a3 += table[r[3] as usize];
        }
        (a0 + a2) + (a1 + a3)
    }

    /// The item's nonzero offsets, in any order.
    #[inline]
    fn row(&self, item: usize) -> &[u32] {
        &self.at[self.starts[item] as usize..self.starts[item + 1] as usize]
    }
}

/// Counts of consecutive parts packed into one byte per group, for [`Objective::gains`]: a batch
/// builds, per group, the table of every code's gain (the sum of its parts' table entries) and a
/// gain is then one look-up per group (3 instead of 9 for the paper's 9 parts with counts ≤ 5).
#[derive(Debug, Clone)]
struct Groups {
    /// `n_items × n_groups` codes `Σ_k c_(g·size+k) · width^k`.
    codes: Vec<u8>,
    /// Parts per group (2 or 3).
    size: usize,
    n_groups: usize,
    /// Codes per group: `width^size`.
    span: usize,
}

impl Groups {
    /// Packs the counts when `width^size ≤ 256` for a group size of 3 or 2 and the batch tables
    /// (`n_groups · span` entries, built once per batch) are no larger than the item count.
    fn pack(offsets: &[u32], n_items: usize, n_parts: usize, width: usize) -> Option<Self> {
        let size = [3usize, 2].into_iter().find(|&size| {
            let span = width.pow(size as u32);
            span <= 256 && n_parts > 1 && n_parts.div_ceil(size) * span <= n_items
        })?;
        let n_groups = n_parts.div_ceil(size);
        let mut codes = vec![0u8; n_items * n_groups];
        for (row, out) in offsets
            .chunks_exact(n_parts)
            .zip(codes.chunks_exact_mut(n_groups))
        {
            for (g, (parts, code)) in row.chunks(size).zip(out.iter_mut()).enumerate() {
                // Offsets are `part · width + count`; the code keeps the counts.
                let packed = parts
                    .iter()
                    .enumerate()
                    .rev()
                    .fold(0usize, |acc, (k, &at)| {
                        acc * width + (at as usize - (g * size + k) * width)
                    });
                // Each count is below `width` and `width^size ≤ 256`.
                *code = packed as u8;
            }
        }
        Some(Self {
            codes,
            size,
            n_groups,
            span: width.pow(size as u32),
        })
    }

    /// Adds `scales[t]` to `hist[i][c_(items[t], i)]` for every part `i` (`hist` is
    /// `n_parts × width`, zeroed): one update per group and item into a histogram over codes, whose
    /// cells are far apart enough that consecutive updates rarely touch the same one, then summed
    /// out onto each part's counts.
    fn histogram(
        &self,
        items: &[usize],
        scales: &[f64],
        n_parts: usize,
        width: usize,
        hist: &mut [f64],
    ) {
        with_zeroed(self.n_groups * self.span, |by_code| {
            self.histogram_by_code(items, scales, n_parts, width, by_code, hist);
        });
    }

    /// [`Groups::histogram`] with its code histogram `by_code` (`n_groups × span`, zeroed).
    fn histogram_by_code(
        &self,
        items: &[usize],
        scales: &[f64],
        n_parts: usize,
        width: usize,
        by_code: &mut [f64],
        hist: &mut [f64],
    ) {
        for (&item, &scale) in items.iter().zip(scales) {
            if scale != 0.0 {
                self.scatter(item, self.span, scale, by_code);
            }
        }
        self.sum_out(by_code, self.span, n_parts, width, hist);
    }

    /// Adds the code histogram `by_code` (`n_groups × span`) onto the parts' count histograms
    /// `hist` (`n_parts × width`): code `a + width·b (+ width²·c)` counts once for each of its
    /// parts, at that part's count.
    /// Group `j`'s histogram starts at `j · stride`.
    fn sum_out(
        &self,
        by_code: &[f64],
        stride: usize,
        n_parts: usize,
        width: usize,
        hist: &mut [f64],
    ) {
        for (j, h) in by_code.chunks(stride).take(self.n_groups).enumerate() {
            let h = &h[..self.span];
            let (mut ha, mut hb, mut hc) = ([0.0; 16], [0.0; 16], [0.0; 16]);
            if self.size == 2 {
                for (row, b) in h.chunks_exact(width).zip(&mut hb) {
                    for (&v, a) in row.iter().zip(&mut ha) {
                        *a += v;
                        *b += v;
                    }
                }
            } else {
                for (plane, c) in h.chunks_exact(width * width).zip(&mut hc) {
                    for (row, b) in plane.chunks_exact(width).zip(&mut hb) {
                        let mut sum = 0.0;
                        for (&v, a) in row.iter().zip(&mut ha) {
                            *a += v;
                            sum += v;
                        }
                        *b += sum;
                        *c += sum;
                    }
                }
            }
            let first = j * self.size;
            for (k, local) in [ha, hb, hc].iter().take(self.size).enumerate() {
                if first + k < n_parts {
                    let part = &mut hist[(first + k) * width..(first + k + 1) * width];
                    for (o, &v) in part.iter_mut().zip(local) {
                        *o += v;
                    }
                }
            }
        }
    }

    /// `out[t]` = the gain of `items[t]` from the groups' code tables (`n_groups × span`).
    fn gains(&self, tables: &[f64], items: &[usize], out: &mut [f64]) {
        let g = self.n_groups;
        if g == 3 {
            // The paper's 9 parts, unrolled.
            let (t0, rest) = tables.split_at(self.span);
            let (t1, t2) = rest.split_at(self.span);
            for (o, &item) in out.iter_mut().zip(items) {
                let c = &self.codes[item * 3..item * 3 + 3];
                *o = t0[usize::from(c[0])] + t1[usize::from(c[1])] + t2[usize::from(c[2])];
            }
            return;
        }
        for (o, &item) in out.iter_mut().zip(items) {
            let codes = &self.codes[item * g..(item + 1) * g];
            *o = codes
                .iter()
                .zip(tables.chunks_exact(self.span))
                .map(|(&c, t)| t[usize::from(c)])
                .sum();
        }
    }

    /// The factored pass of [`DecayObjective::softmax_step`] for three groups (the paper's 9
    /// parts), from the groups' product tables padded to [`PAD`] entries: per item its weight
    /// (the product of its three entries) and the running sum. Returns the largest weight.
    #[inline(never)]
    fn weights3(&self, products: &[f64; 3 * PAD], items: &[usize], run: Run<'_>) -> f64 {
        let (codes, _) = self.codes.as_chunks::<3>();
        run.fill(items, |item| {
            let [a, b, d] = codes[item].map(usize::from);
            (products[a] * products[PAD + b]) * products[2 * PAD + d]
        })
    }

    /// [`weights3`](Self::weights3) for any number of groups (product tables of stride `span`).
    fn weights_any(&self, products: &[f64], items: &[usize], run: Run<'_>) -> f64 {
        let g = self.n_groups;
        run.fill(items, |item| {
            let mut v = 1.0;
            for (j, &c) in self.codes[item * g..(item + 1) * g].iter().enumerate() {
                v *= products[j * self.span + usize::from(c)];
            }
            v
        })
    }

    /// Zeroes the weights below `threshold` and adds the others to the code histogram of three
    /// groups padded to [`PAD`] entries.
    #[inline(never)]
    fn keep3(
        &self,
        items: &[usize],
        weights: &mut [f64],
        threshold: f64,
        by_code: &mut [f64; 3 * PAD],
    ) {
        let (codes, _) = self.codes.as_chunks::<3>();
        // Without a branch (which items fall below is unpredictable): a flushed weight adds
        // `+0.0`, which leaves a sum of nonnegative terms from `+0.0` unchanged.
        for (w, &item) in weights.iter_mut().zip(items) {
            let kept = if *w < threshold { 0.0 } else { *w };
            *w = kept;
            let [a, b, d] = codes[item].map(usize::from);
            by_code[a] += kept;
            by_code[PAD + b] += kept;
            by_code[2 * PAD + d] += kept;
        }
    }

    /// Adds `scale` to `item`'s cell of each group's code histogram (group `j`'s at `j · stride`).
    #[inline(always)]
    fn scatter(&self, item: usize, stride: usize, scale: f64, by_code: &mut [f64]) {
        let g = self.n_groups;
        for (j, &code) in self.codes[item * g..(item + 1) * g].iter().enumerate() {
            by_code[j * stride + usize::from(code)] += scale;
        }
    }

    /// Fills `out` (`n_groups · span`) with each group's code gains from the per-part tables
    /// `table` (`n_parts × width`): entry `a + width·b (+ width²·c)` is `T_a + T_b (+ T_c)`.
    fn tables(&self, table: &[f64], n_parts: usize, width: usize, out: &mut [f64]) {
        self.combine((table, n_parts, width), (out, self.span), 0.0, |a, b| a + b);
    }

    /// [`tables`](Self::tables) with the parts' entries combined by `op` (`identity` standing for
    /// the parts past the last, which no code names): `(T_c op T_b) op T_a`, from the per-part
    /// tables `(table, n_parts, width)` into `(out, stride)`.
    #[inline(always)]
    fn combine(
        &self,
        (table, n_parts, width): (&[f64], usize, usize),
        (out, stride): (&mut [f64], usize),
        identity: f64,
        op: impl Fn(f64, f64) -> f64,
    ) {
        let pad = [identity; 16];
        // Part `part`'s table, or the identity past the last part (codes naming it never occur).
        let part_table = |part: usize| -> &[f64] {
            if part < n_parts {
                &table[part * width..(part + 1) * width]
            } else {
                &pad[..width]
            }
        };
        for (g, t) in out.chunks_mut(stride).take(self.n_groups).enumerate() {
            let t = &mut t[..self.span];
            let first = g * self.size;
            let (ta, tb) = (part_table(first), part_table(first + 1));
            if self.size == 2 {
                for (row, &b) in t.chunks_exact_mut(width).zip(tb) {
                    for (entry, &a) in row.iter_mut().zip(ta) {
                        *entry = op(b, a);
                    }
                }
                continue;
            }
            let tc = part_table(first + 2);
            for (plane, &c) in t.chunks_exact_mut(width * width).zip(tc) {
                for (row, &b) in plane.chunks_exact_mut(width).zip(tb) {
                    let cb = op(c, b);
                    for (entry, &a) in row.iter_mut().zip(ta) {
                        *entry = op(cb, a);
                    }
                }
            }
        }
    }
}

/// The padded length of a code table in [`DecayObjective::softmax_step`]: one entry per byte value.
const PAD: usize = 256;

/// The per-item outputs of the factored pass of [`DecayObjective::softmax_step`].
struct Run<'a> {
    weights: &'a mut [f64],
    cumulative: &'a mut [f64],
}

impl Run<'_> {
    /// Each item's weight from `weight`, and the running sums; returns the largest weight.
    #[inline(always)]
    fn fill(self, items: &[usize], weight: impl Fn(usize) -> f64) -> f64 {
        let (mut total, mut top) = (0.0, 0.0_f64);
        for ((w, cum), &item) in self
            .weights
            .iter_mut()
            .zip(self.cumulative.iter_mut())
            .zip(items)
        {
            let v = weight(item);
            // Not `f64::max`, whose NaN handling lengthens the loop-carried chain (the weights
            // are never NaN).
            top = if v > top { v } else { top };
            *w = v;
            total += v;
            *cum = total;
        }
        top
    }
}

/// Dense tables above this many entries are never built.
const DENSE_MAX_ENTRIES: usize = 1 << 24;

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
        let max_count = nonzero.iter().copied().max().unwrap_or(0) as usize;
        // Operation counts per step of a greedy over all items: CSR multiply-adds, dense
        // multiply-adds (vectorised: counted at half), look-ups plus the table refresh.
        let sparse_ops = (parts.len() * n_gammas) as f64;
        let dense_ops = 0.5 * (n_items * stride) as f64;
        let lookup_ops = (n_items * n_parts + n_parts * (max_count + 1) * n_gammas) as f64;
        let layout = match layout {
            Layout::Auto if max_count <= 255 && lookup_ops <= sparse_ops.min(dense_ops) => {
                Layout::Lookup
            }
            Layout::Auto if dense_ops < sparse_ops && n_items * stride <= DENSE_MAX_ENTRIES => {
                Layout::Dense
            }
            Layout::Auto => Layout::Sparse,
            Layout::Lookup if max_count > 255 => {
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
        };
        let storage = match layout {
            Layout::Dense => {
                let mut table = vec![0.0; n_items * stride];
                for item in 0..n_items {
                    for nz in row_start[item]..row_start[item + 1] {
                        let at = item * stride + parts[nz] as usize * n_gammas;
                        table[at..at + n_gammas]
                            .copy_from_slice(&basis[nz * n_gammas..(nz + 1) * n_gammas]);
                    }
                }
                Storage::Dense(table)
            }
            Layout::Lookup => {
                let width = max_count + 1;
                let mut offsets: Vec<u32> = (0..n_items * n_parts)
                    .map(|k| ((k % n_parts) * width) as u32)
                    .collect();
                for item in 0..n_items {
                    for nz in row_start[item]..row_start[item + 1] {
                        offsets[item * n_parts + parts[nz] as usize] += nonzero[nz];
                    }
                }
                let basis_by_count = gammas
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
            Layout::Sparse | Layout::Auto => Storage::Sparse,
        };
        Ok(Self {
            n_items,
            n_parts,
            gammas: gammas.to_vec(),
            row_start,
            parts,
            counts: nonzero,
            basis,
            decay,
            storage,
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
#[derive(Debug)]
pub struct DecayState {
    /// `ψ_i(S)` for each part.
    pub psi: Vec<u64>,
    /// `γ_j^{ψ_i}`, part-major.
    pow: Vec<f64>,
    /// `w_ij γ_j^{ψ_i}`, part-major.
    wpow: Vec<f64>,
    /// Lookup layout: `T_i[c] = Σ_j w_ij γ_j^{ψ_i} g_{γ_j}(c)`, `P × (c_max + 1)`; else empty.
    table: Vec<f64>,
}

impl Clone for DecayState {
    fn clone(&self) -> Self {
        Self {
            psi: self.psi.clone(),
            pow: self.pow.clone(),
            wpow: self.wpow.clone(),
            table: self.table.clone(),
        }
    }

    /// Copies into the buffers already held: the sampler resets one state per sample this way.
    fn clone_from(&mut self, source: &Self) {
        self.psi.clone_from(&source.psi);
        self.pow.clone_from(&source.pow);
        self.wpow.clone_from(&source.wpow);
        self.table.clone_from(&source.table);
    }
}

impl<'a> DecayObjective<'a> {
    /// The family this objective belongs to.
    #[must_use]
    pub fn family(&self) -> &'a DecayFamily {
        self.family
    }

    /// Lookup layout: recomputes `T_part[c]` for every count value `c`.
    fn refresh_table(&self, state: &mut DecayState, part: usize) {
        let Storage::Lookup {
            max_count,
            basis_by_count,
            ..
        } = &self.family.storage
        else {
            return;
        };
        let width = max_count + 1;
        let g = self.family.gammas.len();
        let wp = &state.wpow[part * g..(part + 1) * g];
        let t = &mut state.table[part * width..(part + 1) * width];
        if let [w0, w1, w2] = wp {
            let [b0, b1, b2] = [0, 1, 2].map(|j| &basis_by_count[j * width..(j + 1) * width]);
            // The paper's |Γ| = 3 in one pass: ((0 + w₀b₀) + w₁b₁) + w₂b₂, as the loop below
            // adds them (0 + x is x exactly).
            for (((tc, x0), x1), x2) in t.iter_mut().zip(b0).zip(b1).zip(b2) {
                *tc = (w0 * x0 + w1 * x1) + w2 * x2;
            }
            return;
        }
        t.fill(0.0);
        for (j, &w) in wp.iter().enumerate() {
            for (tc, b) in t
                .iter_mut()
                .zip(&basis_by_count[j * width..(j + 1) * width])
            {
                *tc += w * b;
            }
        }
    }
}

impl Objective for DecayObjective<'_> {
    type State = DecayState;

    fn n_items(&self) -> usize {
        self.family.n_items
    }

    fn empty_state(&self) -> DecayState {
        let mut state = DecayState {
            psi: vec![0; self.family.n_parts],
            pow: vec![1.0; self.weights.len()],
            wpow: self.weights.to_vec(),
            table: Vec::new(),
        };
        if let Storage::Lookup { max_count, .. } = self.family.storage {
            state.table = vec![0.0; self.family.n_parts * (max_count + 1)];
            for part in 0..self.family.n_parts {
                self.refresh_table(&mut state, part);
            }
        }
        state
    }

    /// `Σ_{i: c_ui > 0} Σ_j w_ij γ_j^{ψ_i} g_{γ_j}(c_ui)`: `O(nnz(c_u) · |Γ|)`.
    #[inline]
    fn gain(&self, state: &DecayState, item: usize) -> f64 {
        let fam = self.family;
        match &fam.storage {
            Storage::Lookup { offsets, lanes, .. } => {
                if let Some(lanes) = lanes {
                    return lanes.sum(item, &state.table);
                }
                let p = fam.n_parts;
                return lookup_sum(&offsets[item * p..(item + 1) * p], &state.table);
            }
            Storage::Dense(table) => {
                let stride = state.wpow.len();
                return dot(&state.wpow, &table[item * stride..(item + 1) * stride]);
            }
            Storage::Sparse => {}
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

    /// Lookup layout with packed groups: builds each group's code table once, then one look-up
    /// per group and item.
    fn gains(&self, state: &DecayState, items: &[usize], out: &mut [f64]) {
        let fam = self.family;
        let Storage::Lookup {
            max_count,
            groups: Some(groups),
            ..
        } = &fam.storage
        else {
            for (o, &item) in out.iter_mut().zip(items) {
                *o = self.gain(state, item);
            }
            return;
        };
        with_zeroed(groups.n_groups * groups.span, |tables| {
            groups.tables(&state.table, fam.n_parts, max_count + 1, tables);
            groups.gains(tables, items, out);
        });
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
            if !state.table.is_empty() {
                self.refresh_table(state, part);
            }
        }
    }
}

impl DecayObjective<'_> {
    /// Lookup layout: `out_ij += γ_j^{ψ_i} Σ_c hist[i][c] g_{γ_j}(c)` from a histogram of scales
    /// over `(part, count)` (`P × width`).
    fn add_from_histogram(
        &self,
        state: &DecayState,
        hist: &[f64],
        width: usize,
        basis_by_count: &[f64],
        out: &mut [f64],
    ) {
        let g = self.family.gammas.len();
        if g == 3 {
            // The paper's |Γ| = 3: the three sums of a part in one pass, each in the order of the
            // loop below (from `-0.0`, as `Iterator::sum`), so that they do not wait on each other.
            let [b0, b1, b2] = [0, 1, 2].map(|j| &basis_by_count[j * width + 1..(j + 1) * width]);
            for ((h, o), pw) in hist
                .chunks_exact(width)
                .zip(out.chunks_exact_mut(3))
                .zip(state.pow.chunks_exact(3))
            {
                let (mut s0, mut s1, mut s2) = (-0.0, -0.0, -0.0);
                for (((x, y0), y1), y2) in h[1..].iter().zip(b0).zip(b1).zip(b2) {
                    s0 += x * y0;
                    s1 += x * y1;
                    s2 += x * y2;
                }
                o[0] += pw[0] * s0;
                o[1] += pw[1] * s1;
                o[2] += pw[2] * s2;
            }
            return;
        }
        for (i, h) in hist.chunks_exact(width).enumerate() {
            for j in 0..g {
                let b = &basis_by_count[j * width..(j + 1) * width];
                // c = 0 contributes g(0) = 0.
                let sum: f64 = h[1..].iter().zip(&b[1..]).map(|(x, y)| x * y).sum();
                out[i * g + j] += state.pow[i * g + j] * sum;
            }
        }
    }
}

impl LinearObjective for DecayObjective<'_> {
    fn weights(&self) -> &[f64] {
        self.weights
    }

    /// As the default (the gain features added item by item), on a state without the lookup
    /// layout's tables: the features read only `γ^ψ`, so the tables' refresh at every insertion
    /// is skipped and the sums are the default's to the bit.
    fn features(&self, selection: &[usize]) -> Result<Vec<f64>> {
        crate::error::check_selection(selection, self.family.n_items)?;
        let mut phi = vec![0.0; self.weights.len()];
        let mut state = DecayState {
            psi: vec![0; self.family.n_parts],
            pow: vec![1.0; self.weights.len()],
            wpow: self.weights.to_vec(),
            table: Vec::new(),
        };
        for &item in selection {
            self.add_gain_features(&state, item, 1.0, &mut phi);
            self.insert(&mut state, item);
        }
        Ok(phi)
    }

    /// Lookup layout with packed groups: one pass over the candidates, with no `exp` per item.
    ///
    /// The weights factor: the gain of `u` is `Σ_i T_i[c_ui]`, so `e^{m_u/ε}` is the product over
    /// parts of `e^{T_i[c_ui]/ε}`. Taken against each part's largest entry, the factors
    /// `X_i[c] = e^{(T_i[c] − max T_i)/ε}` are at most 1 and the product for `u` is
    /// `e^{(m_u − S)/ε}`, `S = Σ_i max T_i`: the weight up to the common scale `e^{(m − S)/ε}`
    /// (`m` the largest gain), which the sampler never sees. That is `P (c_max + 1)` exponentials
    /// (54 for the paper's family) per step instead of one per item; then the groups' product
    /// tables, and per item one look-up and one histogram update per group (as for the gains)
    /// and its running sum.
    ///
    /// Range: gains are `≥ 0`, so every product is at least `e^{−S/ε}`; the factored pass runs
    /// when `S/ε ≤ 600` (every product above `e^{−600}`, a kept one above `e^{−650}`, far from
    /// underflow) and `flush_log ≥ −50`, else the default's exponentials. Accuracy: each factor's
    /// argument carries the rounding of one table entry over `ε`, as the direct `(m_u − m)/ε`
    /// carries that of the gain's sum: the weights agree with the default's to about `10⁻¹⁴`
    /// relative (tested to 10⁻¹²).
    ///
    /// The flush test compares each weight with the largest, after the pass: the flushed ones are
    /// zeroed and taken out of the histogram, and stay in the running sums (together below half
    /// an ulp of any sum they reach, for fewer than 10⁵ items), as
    /// [`SoftmaxStep::cumulative`] allows.
    fn softmax_step(&self, state: &DecayState, items: &[usize], step: SoftmaxStep<'_>) -> f64 {
        let fam = self.family;
        let Storage::Lookup {
            max_count,
            basis_by_count,
            groups: Some(groups),
            ..
        } = &fam.storage
        else {
            return plain_softmax_step(self, state, items, step);
        };
        let (p, width) = (fam.n_parts, max_count + 1);
        let part_max = |part: usize| {
            state.table[part * width..(part + 1) * width]
                .iter()
                .copied()
                .fold(0.0, f64::max)
        };
        let top_sum: f64 = (0..p).map(part_max).sum();
        if !(top_sum * step.inv_eps <= 600.0 && step.flush_log >= -50.0) {
            return plain_softmax_step(self, state, items, step);
        }
        let SoftmaxStep {
            inv_eps,
            flush_log,
            weights,
            cumulative,
            expected,
            work,
            ..
        } = step;
        // Working space: the product tables and the code histogram (each group's padded to
        // `PAD` entries for three groups, so that a code byte indexes them unchecked), the
        // factors and the count histogram.
        let stride = if groups.n_groups == 3 {
            PAD
        } else {
            groups.span
        };
        let codes_len = groups.n_groups * stride;
        work.clear();
        work.resize(2 * (codes_len + p * width), 0.0);
        let (products, rest) = work.split_at_mut(codes_len);
        let (by_code, rest) = rest.split_at_mut(codes_len);
        let (factors, hist) = rest.split_at_mut(p * width);
        for (part, x) in factors.chunks_exact_mut(width).enumerate() {
            let high = part_max(part);
            for (xc, &tc) in x.iter_mut().zip(&state.table[part * width..]) {
                *xc = ((tc - high) * inv_eps).exp();
            }
        }
        groups.combine((factors, p, width), (products, stride), 1.0, |a, b| a * b);
        let run = Run {
            weights: &mut *weights,
            cumulative: &mut *cumulative,
        };
        let three = <&[f64; 3 * PAD]>::try_from(&*products);
        let top = match three {
            Ok(products) => groups.weights3(products, items, run),
            Err(_) => groups.weights_any(products, items, run),
        };
        // Flush against the largest weight; the histogram of the kept ones.
        let threshold = top * flush_log.exp();
        match <&mut [f64; 3 * PAD]>::try_from(&mut *by_code) {
            Ok(by_code) => groups.keep3(items, weights, threshold, by_code),
            Err(_) => {
                for (w, &item) in weights.iter_mut().zip(items) {
                    if *w < threshold {
                        *w = 0.0;
                    } else {
                        groups.scatter(item, stride, *w, by_code);
                    }
                }
            }
        }
        groups.sum_out(by_code, stride, p, width, hist);
        self.add_from_histogram(state, hist, width, basis_by_count, expected);
        cumulative.last().copied().unwrap_or(0.0)
    }

    /// Dense and lookup layouts: `out += γ^ψ ⊙ Σ_t scales[t] · g(c_{items[t]})`, with the sum
    /// formed without the `γ^ψ` factor (applied once at the end): one multiply-add per entry and
    /// item (dense), or one add per part and item into a histogram over `(part, count)` (lookup).
    fn add_gain_features_sum(
        &self,
        state: &DecayState,
        items: &[usize],
        scales: &[f64],
        out: &mut [f64],
    ) {
        let fam = self.family;
        let stride = state.pow.len();
        match &fam.storage {
            Storage::Sparse => {
                for (&item, &scale) in items.iter().zip(scales) {
                    if scale != 0.0 {
                        self.add_gain_features(state, item, scale, out);
                    }
                }
            }
            Storage::Dense(table) => with_zeroed(stride, |acc| {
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
            }),
            Storage::Lookup {
                offsets,
                max_count,
                basis_by_count,
                groups,
                lanes,
            } => {
                let (p, width) = (fam.n_parts, max_count + 1);
                let size = p * width;
                if let Some(groups) = groups {
                    with_zeroed(size, |hist| {
                        groups.histogram(items, scales, p, width, hist);
                        self.add_from_histogram(state, hist, width, basis_by_count, out);
                    });
                    return;
                }
                // Two histograms, for alternate items, so that updates of one cell by consecutive
                // items do not wait on each other.
                with_zeroed(2 * size, |hist| {
                    let (even, odd) = hist.split_at_mut(size);
                    let mut flip = false;
                    for (&item, &scale) in items.iter().zip(scales) {
                        if scale == 0.0 {
                            continue;
                        }
                        let h: &mut [f64] = if flip { odd } else { even };
                        flip = !flip;
                        // The zero counts' cells are never read (g(0) = 0): the nonzero ones
                        // suffice, and each cell gets the same additions in the same order.
                        let row = match lanes {
                            Some(lanes) => lanes.row(item),
                            None => &offsets[item * p..(item + 1) * p],
                        };
                        for &at in row {
                            h[at as usize] += scale;
                        }
                    }
                    for (e, o) in even.iter_mut().zip(odd.iter()) {
                        *e += o;
                    }
                    self.add_from_histogram(state, even, width, basis_by_count, out);
                });
            }
        }
    }

    /// `Δ_ij(u | S) = γ_j^{ψ_i(S)} g_{γ_j}(c_ui)`.
    #[inline]
    fn add_gain_features(&self, state: &DecayState, item: usize, scale: f64, out: &mut [f64]) {
        let fam = self.family;
        if let Storage::Dense(table) = &fam.storage {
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

/// Runs `f` on a zeroed buffer of `len` entries, on the stack up to 1024 entries (the tables and
/// histograms here have a few hundred), else on the heap.
fn with_zeroed<R>(len: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    if len <= 64 {
        f(&mut [0.0; 64][..len])
    } else if len <= 1024 {
        f(&mut [0.0; 1024][..len])
    } else {
        f(&mut vec![0.0; len])
    }
}

/// `Σ_k table[offsets[k]]` with four independent partial sums.
#[inline]
fn lookup_sum(offsets: &[u32], table: &[f64]) -> f64 {
    let (mut a0, mut a1, mut a2, mut a3) = (0.0, 0.0, 0.0, 0.0);
    let mut chunks = offsets.chunks_exact(4);
    for c in &mut chunks {
        a0 += table[c[0] as usize];
        a1 += table[c[1] as usize];
        a2 += table[c[2] as usize];
        a3 += table[c[3] as usize];
    }
    for &c in chunks.remainder() {
        a0 += table[c as usize];
    }
    (a0 + a2) + (a1 + a3)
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

#[cfg(test)]
#[expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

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
