//! The decay family's objective for one weight vector ([`DecayObjective`]) and its incremental
//! state ([`DecayState`]).

use super::layout::{dot, lookup_sum, with_zeroed};
use super::{DecayFamily, Storage};
use crate::error::{Result, check_len, check_nonnegative};
use crate::objective::traits::{LinearFamily, LinearObjective, Objective, SoftmaxStep};

impl LinearFamily for DecayFamily {
    type Objective<'a> = DecayObjective<'a>;

    fn n_items(&self) -> usize {
        DecayFamily::n_items(self)
    }

    fn n_params(&self) -> usize {
        DecayFamily::n_params(self)
    }

    fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<DecayObjective<'a>> {
        DecayFamily::with_weights(self, weights)
    }
}

impl DecayFamily {
    /// The objective with weights `w` (length `P · |Γ|`, part-major, finite and `≥ 0`).
    ///
    /// # Errors
    /// [`Error::Length`](crate::Error::Length), [`Error::NotFinite`](crate::Error::NotFinite) or
    /// [`Error::Negative`](crate::Error::Negative) naming `weights`.
    pub fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<DecayObjective<'a>> {
        check_len("weights", weights.len(), self.n_params())?;
        check_nonnegative("weights", weights)?;
        Ok(DecayObjective {
            family: self,
            weights,
        })
    }
}

/// The paper's objective `f(·, w)` for one weight vector; see [`DecayFamily`].
#[derive(Debug, Clone, Copy)]
pub struct DecayObjective<'a> {
    pub(super) family: &'a DecayFamily,
    pub(super) weights: &'a [f64],
}

/// Incremental state of a [`DecayObjective`]: part totals `ψ`, `γ_j^{ψ_i}` and `w_ij γ_j^{ψ_i}`.
#[derive(Debug)]
pub struct DecayState {
    /// `ψ_i(S)` for each part.
    pub psi: Vec<u64>,
    /// `γ_j^{ψ_i}`, part-major.
    pub(super) pow: Vec<f64>,
    /// `w_ij γ_j^{ψ_i}`, part-major.
    pub(super) wpow: Vec<f64>,
    /// Lookup layout: `T_i[c] = Σ_j w_ij γ_j^{ψ_i} g_{γ_j}(c)`, `P × (c_max + 1)`; else empty.
    pub(super) table: Vec<f64>,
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
    pub(super) fn add_from_histogram(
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

    /// The factored one-pass step of the lookup layout with packed groups (`softmax.rs`), the
    /// default composition otherwise.
    fn softmax_step(&self, state: &DecayState, items: &[usize], step: SoftmaxStep<'_>) -> f64 {
        self.factored_softmax_step(state, items, step)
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
