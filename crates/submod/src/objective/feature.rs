//! Feature-based objectives `Σ_d w_d h_d(Σ_{i∈S} x_id)`.

use super::decay::geometric_basis;
use std::sync::Arc;

use super::traits::{LinearFamily, LinearObjective, Objective};
use crate::error::{Error, Result, check_len, check_nonnegative};

/// A concave, nondecreasing `h : [0, ∞) → [0, ∞)` with `h(0) = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Concave {
    /// `h(x) = (1 − γ^x)/(1 − γ)` (`x` for `γ = 1`): the paper's basis, `Σ_{a=1..x} γ^(a−1)` at
    /// integer `x`. `γ ∈ (0, 1]`.
    Geometric(f64),
    /// `h(x) = √x`.
    Sqrt,
    /// `h(x) = ln(1 + x)`.
    Log1p,
    /// `h(x) = x` (a modular objective).
    Linear,
    /// `h(x) = min(x, c)` for a cap `c > 0`.
    Saturate(f64),
}

impl Concave {
    /// `h(x)`.
    #[inline]
    #[must_use]
    pub fn eval(self, x: f64) -> f64 {
        match self {
            Self::Geometric(gamma) => geometric_basis(gamma, x),
            Self::Sqrt => x.sqrt(),
            Self::Log1p => x.ln_1p(),
            Self::Linear => x,
            Self::Saturate(cap) => x.min(cap),
        }
    }

    fn validate(self, index: usize) -> Result<()> {
        match self {
            Self::Geometric(value) if !(value > 0.0 && value <= 1.0) => {
                Err(Error::Gamma { index, value })
            }
            Self::Saturate(value) if !(value > 0.0 && value.is_finite()) => Err(Error::Parameter {
                what: "Saturate cap",
                value,
                reason: "must be finite and > 0",
            }),
            _ => Ok(()),
        }
    }
}

/// `f(S) = Σ_d w_d h_d(Σ_{i∈S} x_id)` with item features `x_id ≥ 0`, weights `w_d ≥ 0` and concave
/// nondecreasing `h_d`: monotone submodular (a sum of concave-over-modular terms).
///
/// The paper's [`DecayFamily`](crate::DecayFamily) is the special case with one dimension per
/// (part, γ) pair, `x = counts`, `h = Geometric(γ)`. A gain costs `O(D)` evaluations of `h`.
///
/// # Example
/// ```
/// use dol_submod::{Cardinality, Concave, FeatureBased, lazy_greedy};
///
/// // 3 items, 2 dimensions, f(S) = Σ_d √(Σ x_id).
/// let f = FeatureBased::new(vec![4.0, 0.0, 0.0, 4.0, 1.0, 1.0], 2, Concave::Sqrt)?;
/// let pick = lazy_greedy(&f, &Cardinality::new(3, 2)?)?;
/// assert_eq!(pick.items, vec![0, 1]);
/// assert!((pick.value - 4.0).abs() < 1e-12);
/// # Ok::<(), dol_submod::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct FeatureBased {
    n_items: usize,
    n_dims: usize,
    /// The features and their functions, shared by the copies with other weights (a
    /// [`LinearFamily`] row costs its weights, not its features).
    x: Arc<[f64]>,
    h: Arc<[Concave]>,
    /// `Some(h)` when every dimension uses the same `h` (a faster loop).
    uniform: Option<Concave>,
    weights: Vec<f64>,
    /// Features as bytes when they are all small integers (see [`FeatureBased::new`]).
    lookup: Option<Arc<Lookup>>,
}

/// Small-integer features packed for table look-ups: `group` consecutive dimensions share one
/// byte code `Σ_j x_(d+j) · width^j`, so a gain is one look-up per group.
#[derive(Debug, Clone)]
struct Lookup {
    /// `n_items × n_groups` codes.
    codes: Vec<u8>,
    /// Values per dimension: `max + 1`.
    width: usize,
    /// Dimensions per group (1, 2 or 3).
    group: usize,
    n_groups: usize,
    /// Table entries per group: `width^group`.
    span: usize,
}
/// Incremental state of a [`FeatureBased`]: the sums `s_d = Σ_{i∈S} x_id` and `h_d(s_d)`.
#[derive(Debug, Clone)]
pub struct FeatureState {
    /// `s_d` per dimension.
    pub sums: Vec<f64>,
    h_sums: Vec<f64>,
    /// Lookup mode: `w_d (h_d(s_d + v) − h_d(s_d))` for `v = 0..=max`, `D × width`.
    dim_table: Vec<f64>,
    /// Lookup mode: per group, the gain of every code (the sum of its dimensions' entries of
    /// `dim_table`), `n_groups × span`.
    table: Vec<f64>,
}

impl FeatureBased {
    /// Builds `Σ_d h(Σ_{i∈S} x_id)` with unit weights and one `h` for all dimensions; `x` is
    /// row-major `n_items × n_dims`.
    ///
    /// When every feature is a small integer (counts, ratings), the features are also kept as
    /// bytes and the state holds, per dimension, the gains `w_d (h_d(s_d + v) − h_d(s_d))` of every
    /// value `v`: a marginal gain is then `D` table look-ups with no evaluation of `h`, and an
    /// insert refreshes the tables of the dimensions it changes. Values agree with the direct
    /// evaluation up to rounding.
    ///
    /// # Errors
    /// [`Error::Empty`] for no dimensions or no items, [`Error::Length`] if `x.len()` is not a multiple
    /// of `n_dims`, [`Error::NotFinite`]/[`Error::Negative`] for bad features, and the errors of an
    /// invalid `h` ([`Error::Gamma`], [`Error::Parameter`]).
    pub fn new(x: Vec<f64>, n_dims: usize, h: Concave) -> Result<Self> {
        Self::per_dim(x, n_dims, vec![h; n_dims])
    }

    /// As [`FeatureBased::new`] with its own `h_d` for each dimension (`h.len() == n_dims`).
    ///
    /// # Errors
    /// As [`FeatureBased::new`], and [`Error::Length`] naming `h`.
    pub fn per_dim(x: Vec<f64>, n_dims: usize, h: Vec<Concave>) -> Result<Self> {
        if n_dims == 0 {
            return Err(Error::Empty { what: "dimensions" });
        }
        if x.is_empty() {
            return Err(Error::Empty { what: "items" });
        }
        let n_items = x.len() / n_dims;
        check_len("features", x.len(), n_items * n_dims)?;
        check_nonnegative("features", &x)?;
        check_len("h", h.len(), n_dims)?;
        for (d, hd) in h.iter().enumerate() {
            hd.validate(d)?;
        }
        let uniform = h.iter().all(|&hd| hd == h[0]).then_some(h[0]);
        let lookup = Self::small_integers(&x, n_items, n_dims).map(Arc::new);
        Ok(Self {
            n_items,
            n_dims,
            x: x.into(),
            h: h.into(),
            uniform,
            weights: vec![1.0; n_dims],
            lookup,
        })
    }

    /// The packed codes of `x` when every feature is an integer `v ≤ 255` and the per-state tables
    /// (refreshed on each insert) are small next to the item count. Dimensions are packed three to
    /// a byte when `width³ ≤ 256`, two when `width² ≤ 256`, as long as the tables stay smaller than
    /// the codes: a gain then costs `⌈D/3⌉` look-ups instead of `D` (9 instead of 27 for counts
    /// 0..=5 over 27 dimensions).
    fn small_integers(x: &[f64], n_items: usize, n_dims: usize) -> Option<Lookup> {
        let mut max = 0.0f64;
        for &v in x {
            if v.fract() != 0.0 || v > 255.0 {
                return None;
            }
            max = max.max(v);
        }
        let width = max as usize + 1;
        if width > 16.max(n_items / 8) {
            return None;
        }
        let group = (1..=3usize)
            .rev()
            .find(|&g| {
                let span = width.pow(g as u32);
                span <= 256 && (g == 1 || n_dims.div_ceil(g) * span <= n_items)
            })
            .unwrap_or(1);
        let n_groups = n_dims.div_ceil(group);
        let mut codes = vec![0u8; n_items * n_groups];
        for (row, out) in x.chunks_exact(n_dims).zip(codes.chunks_exact_mut(n_groups)) {
            for (dims, code) in row.chunks(group).zip(out.iter_mut()) {
                // Each value is below `width` and `width^group ≤ 256`, so the code fits a byte.
                *code = dims
                    .iter()
                    .rev()
                    .fold(0usize, |c, &v| c * width + v as usize) as u8;
            }
        }
        Some(Lookup {
            codes,
            width,
            group,
            n_groups,
            span: width.pow(group as u32),
        })
    }

    /// Lookup mode: recomputes the gain table of dimension `d`.
    fn refresh_dim(&self, state: &mut FeatureState, d: usize, width: usize) {
        let (h, w, s, hs) = (self.h[d], self.weights[d], state.sums[d], state.h_sums[d]);
        for (v, t) in state.dim_table[d * width..(d + 1) * width]
            .iter_mut()
            .enumerate()
        {
            *t = w * (h.eval(s + v as f64) - hs);
        }
    }

    /// Lookup mode: recomputes the code table of group `j` from the dimension tables.
    fn refresh_group(&self, state: &mut FeatureState, lookup: &Lookup, j: usize) {
        let width = lookup.width;
        let dims = j * lookup.group..((j + 1) * lookup.group).min(self.n_dims);
        let table = &mut state.table[j * lookup.span..(j + 1) * lookup.span];
        for (code, t) in table.iter_mut().enumerate() {
            let mut rest = code;
            let mut total = 0.0;
            for d in dims.clone() {
                total += state.dim_table[d * width + rest % width];
                rest /= width;
            }
            // Codes that use a dimension past the last one never occur; keep them finite.
            *t = if rest == 0 { total } else { 0.0 };
        }
    }

    /// Replaces the weights `w_d` (length `n_dims`, finite, `≥ 0`).
    ///
    /// # Errors
    /// [`Error::Length`], [`Error::NotFinite`] or [`Error::Negative`] naming `weights`.
    pub fn with_weights(mut self, weights: Vec<f64>) -> Result<Self> {
        check_len("weights", weights.len(), self.n_dims)?;
        check_nonnegative("weights", &weights)?;
        self.weights = weights;
        Ok(self)
    }

    /// Number of dimensions `D`.
    #[must_use]
    pub fn n_dims(&self) -> usize {
        self.n_dims
    }

    /// The gain by evaluating `h` (features that are not small integers).
    #[inline(never)]
    fn direct_gain(&self, state: &FeatureState, item: usize) -> f64 {
        let x = self.row(item);
        match self.uniform {
            Some(h) => uniform_gain(h, &self.weights, &state.sums, &state.h_sums, x),
            None => (0..self.n_dims)
                .map(|d| self.weights[d] * (self.h[d].eval(state.sums[d] + x[d]) - state.h_sums[d]))
                .sum(),
        }
    }

    fn row(&self, item: usize) -> &[f64] {
        &self.x[item * self.n_dims..(item + 1) * self.n_dims]
    }
}

/// `Σ_d w_d (h(s_d + x_d) − h(s_d))` with `h` fixed, so the match is outside the loop.
#[inline]
fn uniform_gain(h: Concave, w: &[f64], sums: &[f64], h_sums: &[f64], x: &[f64]) -> f64 {
    #[inline(always)]
    fn kernel(f: impl Fn(f64) -> f64, w: &[f64], s: &[f64], hs: &[f64], x: &[f64]) -> f64 {
        let mut total = 0.0;
        for d in 0..x.len() {
            total += w[d] * (f(s[d] + x[d]) - hs[d]);
        }
        total
    }
    match h {
        Concave::Sqrt => kernel(f64::sqrt, w, sums, h_sums, x),
        Concave::Log1p => kernel(f64::ln_1p, w, sums, h_sums, x),
        Concave::Linear => (0..x.len()).map(|d| w[d] * x[d]).sum(),
        other => kernel(|v| other.eval(v), w, sums, h_sums, x),
    }
}

/// `Σ_j table[j · span + row[j]]`, in four independent sums.
#[inline(always)]
fn lookup_gain(table: &[f64], span: usize, row: &[u8]) -> f64 {
    let mut chunks = row.chunks_exact(4);
    let (mut a, mut b, mut c, mut d) = (0.0, 0.0, 0.0, 0.0);
    let mut base = 0;
    for q in &mut chunks {
        a += table[base + usize::from(q[0])];
        b += table[base + span + usize::from(q[1])];
        c += table[base + 2 * span + usize::from(q[2])];
        d += table[base + 3 * span + usize::from(q[3])];
        base += 4 * span;
    }
    for &code in chunks.remainder() {
        a += table[base + usize::from(code)];
        base += span;
    }
    (a + c) + (b + d)
}

impl Objective for FeatureBased {
    type State = FeatureState;

    fn n_items(&self) -> usize {
        self.n_items
    }

    fn empty_state(&self) -> FeatureState {
        let mut state = FeatureState {
            sums: vec![0.0; self.n_dims],
            h_sums: vec![0.0; self.n_dims],
            dim_table: Vec::new(),
            table: Vec::new(),
        };
        if let Some(lookup) = &self.lookup {
            state.dim_table = vec![0.0; self.n_dims * lookup.width];
            state.table = vec![0.0; lookup.n_groups * lookup.span];
            for d in 0..self.n_dims {
                self.refresh_dim(&mut state, d, lookup.width);
            }
            for j in 0..lookup.n_groups {
                self.refresh_group(&mut state, lookup, j);
            }
        }
        state
    }

    #[inline(always)]
    fn gain(&self, state: &FeatureState, item: usize) -> f64 {
        if let Some(lookup) = &self.lookup {
            let g = lookup.n_groups;
            return lookup_gain(
                &state.table,
                lookup.span,
                &lookup.codes[item * g..(item + 1) * g],
            );
        }
        self.direct_gain(state, item)
    }

    fn gains(&self, state: &FeatureState, items: &[usize], out: &mut [f64]) {
        let Some(lookup) = &self.lookup else {
            for (o, &item) in out.iter_mut().zip(items) {
                *o = self.direct_gain(state, item);
            }
            return;
        };
        let g = lookup.n_groups;
        for (o, &item) in out.iter_mut().zip(items) {
            *o = lookup_gain(
                &state.table,
                lookup.span,
                &lookup.codes[item * g..(item + 1) * g],
            );
        }
    }

    fn insert(&self, state: &mut FeatureState, item: usize) {
        let x = self.row(item);
        for (((s, hs), &xd), h) in state
            .sums
            .iter_mut()
            .zip(&mut state.h_sums)
            .zip(x)
            .zip(self.h.iter())
        {
            *s += xd;
            *hs = h.eval(*s);
        }
        if let Some(lookup) = &self.lookup {
            for (j, dims) in x.chunks(lookup.group).enumerate() {
                if dims.iter().any(|&v| v != 0.0) {
                    for (offset, &v) in dims.iter().enumerate() {
                        if v != 0.0 {
                            self.refresh_dim(state, j * lookup.group + offset, lookup.width);
                        }
                    }
                    self.refresh_group(state, lookup, j);
                }
            }
        }
    }
}

/// The family of feature-based functions over the same features: this one with its weights
/// replaced (each objective shares the features and owns a copy of its weights).
impl LinearFamily for FeatureBased {
    type Objective<'a> = FeatureBased;

    fn n_items(&self) -> usize {
        self.n_items
    }

    fn n_params(&self) -> usize {
        self.n_dims
    }

    fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<FeatureBased> {
        self.clone().with_weights(weights.to_vec())
    }
}

impl LinearObjective for FeatureBased {
    fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn add_gain_features(&self, state: &FeatureState, item: usize, scale: f64, out: &mut [f64]) {
        let x = self.row(item);
        for (d, o) in out.iter_mut().enumerate().take(self.n_dims) {
            *o += scale * (self.h[d].eval(state.sums[d] + x[d]) - state.h_sums[d]);
        }
    }
}
