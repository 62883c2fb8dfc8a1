//! The decay family's softmax step, factored: a gain is a sum of per-part table entries, so a
//! softmax weight is a product of per-part exponentials (PERFORMANCE.md).

use super::Storage;
use super::layout::{PAD, Run};
use super::objective::{DecayObjective, DecayState};
use crate::objective::traits::{FLUSH_LOG, SoftmaxStep, plain_softmax_step};

/// The factored pass runs while `S/ε` (the sum of the parts' largest table entries over `ε`)
/// stays at most this: every product of factors is then above `e^{−600}`, a kept one above
/// `e^{−650}`, far from `f64`'s underflow at `e^{−708}`.
const FACTORED_EXPONENT_MAX: f64 = 600.0;

impl DecayObjective<'_> {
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
    pub(super) fn factored_softmax_step(
        &self,
        state: &DecayState,
        items: &[usize],
        step: SoftmaxStep<'_>,
    ) -> f64 {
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
        if !(top_sum * step.inv_eps <= FACTORED_EXPONENT_MAX && step.flush_log >= FLUSH_LOG) {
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
}
