//! The sparse passes' output layer: each UAV's logits over its reach, their softmax, and the
//! scatter of their gradient, dispatched to the CPU's widest vectors by pulp.

use ndarray::Array2;

use crate::kernels::{dot_adjacent_pairs, dots4, exp_below, largest};

/// A forward pass over one context's UAVs, each over its reach: UAV `a`'s outcomes (ascending,
/// stranded `n_vertices` last) and their probabilities at `start[a]..start[a + 1]`.
pub(super) struct SparseForward {
    pub(super) x: Array2<f64>,
    pub(super) pre: Array2<f64>,
    pub(super) start: Vec<usize>,
    pub(super) outcomes: Vec<u32>,
    pub(super) probs: Vec<f64>,
}

/// `W₂` (row-major, outcomes × `h`) and `b₂` of a landing model, for the sparse passes' kernels.
pub(super) struct OutputLayer<'a> {
    pub(super) w2: &'a [f64],
    pub(super) b2: &'a [f64],
    pub(super) h: usize,
}

impl OutputLayer<'_> {
    /// [`softmax_rows`](Self::softmax_rows) through pulp's dispatch ([`Softmax`]).
    pub(super) fn dispatch_softmax(
        &self,
        pre: &Array2<f64>,
        start: &[usize],
        outcomes: &[u32],
        probs: &mut [f64],
    ) {
        pulp::Arch::new().dispatch(Softmax {
            layer: self,
            pre,
            start,
            outcomes,
            probs,
        });
    }

    /// [`scatter_rows`](Self::scatter_rows) through pulp's dispatch ([`Scatter`]).
    pub(super) fn dispatch_scatter(
        &self,
        f: &SparseForward,
        g_logits: &[f64],
        g_w2: &mut [f64],
        g_b2: &mut [f64],
        g_pre: &mut Array2<f64>,
    ) {
        pulp::Arch::new().dispatch(Scatter {
            layer: self,
            f,
            g_logits,
            g_w2,
            g_b2,
            g_pre,
        });
    }

    /// Each UAV's logits over its outcomes (`outcomes[start[a]..start[a + 1]]`) from the hidden
    /// pre-activations `pre`, and their softmax, into `probs` (laid out as `outcomes`).
    #[inline(always)]
    fn softmax_rows(
        &self,
        pre: &Array2<f64>,
        start: &[usize],
        outcomes: &[u32],
        probs: &mut [f64],
    ) {
        let (w2, b2, h) = (self.w2, self.b2, self.h);
        let mut hidden = vec![0.0; h];
        for (a, pre) in pre.rows().into_iter().enumerate() {
            for (u, &p) in hidden.iter_mut().zip(pre) {
                *u = p.max(0.0);
            }
            let range = start[a]..start[a + 1];
            let row = &mut probs[range.clone()];
            let outs = &outcomes[range];
            let w = |o: u32| &w2[o as usize * h..(o as usize + 1) * h];
            let mut ls = row.chunks_exact_mut(4);
            let mut os = outs.chunks_exact(4);
            for (l, o) in (&mut ls).zip(&mut os) {
                let d = dots4([w(o[0]), w(o[1]), w(o[2]), w(o[3])], &hidden);
                for k in 0..4 {
                    l[k] = b2[o[k] as usize] + d[k];
                }
            }
            for (l, &o) in ls.into_remainder().iter_mut().zip(os.remainder()) {
                *l = b2[o as usize] + dot_adjacent_pairs(w(o), &hidden);
            }
            let total = exp_below(row, largest(row));
            let inv = 1.0 / total;
            row.iter_mut().for_each(|p| *p *= inv);
        }
    }

    /// The backward pass's scatter: `W₂`'s and `b₂`'s gradients (`g_w2`, `g_b2`) and the hidden
    /// pre-activations' (`g_pre`, zero where the ReLU is off), given each logit's upstream
    /// `g_logits` (laid out as `f.outcomes`).
    #[inline(always)]
    fn scatter_rows(
        &self,
        f: &SparseForward,
        g_logits: &[f64],
        g_w2: &mut [f64],
        g_b2: &mut [f64],
        g_pre: &mut Array2<f64>,
    ) {
        let (w2, h) = (self.w2, self.h);
        let mut hidden = vec![0.0; h];
        for (a, (pre, mut g_h)) in f.pre.rows().into_iter().zip(g_pre.rows_mut()).enumerate() {
            for (u, &p) in hidden.iter_mut().zip(pre) {
                *u = p.max(0.0);
            }
            let Some(g_h) = g_h.as_slice_mut() else {
                unreachable!("a new matrix's rows are contiguous")
            };
            let range = f.start[a]..f.start[a + 1];
            for (&g, &o) in g_logits[range.clone()].iter().zip(&f.outcomes[range]) {
                let o = o as usize;
                g_b2[o] += g;
                let w = &w2[o * h..(o + 1) * h];
                for ((gw, gh), (&u, &w)) in g_w2[o * h..(o + 1) * h]
                    .iter_mut()
                    .zip(g_h.iter_mut())
                    .zip(hidden.iter().zip(w))
                {
                    *gw += g * u;
                    *gh += g * w;
                }
            }
            for (gh, &p) in g_h.iter_mut().zip(pre) {
                if p <= 0.0 {
                    *gh = 0.0;
                }
            }
        }
    }
}

/// [`OutputLayer::softmax_rows`] as a [`pulp::WithSimd`] operation: `pulp::Arch::dispatch` runs
/// it in a function compiled for AVX2 where the CPU has it (and for the build's target, SSE2 on
/// baseline x86-64, elsewhere). Everything it calls is `#[inline(always)]`, so that all of it is
/// compiled there. The kernels' arithmetic is lane-wise products and sums, never fused
/// multiply-adds, so their bits are the same on either path.
struct Softmax<'a> {
    layer: &'a OutputLayer<'a>,
    pre: &'a Array2<f64>,
    start: &'a [usize],
    outcomes: &'a [u32],
    probs: &'a mut [f64],
}

impl pulp::WithSimd for Softmax<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        self.layer
            .softmax_rows(self.pre, self.start, self.outcomes, self.probs);
    }
}

/// [`OutputLayer::scatter_rows`] as a [`pulp::WithSimd`] operation, as [`Softmax`].
struct Scatter<'a> {
    layer: &'a OutputLayer<'a>,
    f: &'a SparseForward,
    g_logits: &'a [f64],
    g_w2: &'a mut [f64],
    g_b2: &'a mut [f64],
    g_pre: &'a mut Array2<f64>,
}

impl pulp::WithSimd for Scatter<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        self.layer
            .scatter_rows(self.f, self.g_logits, self.g_w2, self.g_b2, self.g_pre);
    }
}

#[cfg(test)]
mod tests {
    use super::{OutputLayer, SparseForward};
    use crate::kernels::tests::draws;
    use ndarray::Array2;

    /// The sparse passes' kernels give the same bits through pulp's dispatch (AVX2 on a CPU
    /// that has it) as called directly (compiled for the build's target): the softmax rows and
    /// every gradient entry of the scatter, at a hidden width with and without a remainder.
    #[test]
    fn dispatched_kernels_have_the_bits_of_direct_calls() {
        let mut draw = draws(0x2545_f491_4f6c_dd1d);
        for h in [5, 64] {
            let (n_uavs, n_out) = (9, 40);
            let w2: Vec<f64> = (0..n_out * h).map(|_| draw()).collect();
            let b2: Vec<f64> = (0..n_out).map(|_| draw()).collect();
            let pre = Array2::from_shape_fn((n_uavs, h), |_| 3.0 * draw());
            let mut start = vec![0];
            let mut outcomes = Vec::new();
            for _ in 0..n_uavs {
                outcomes.extend((0..n_out as u32).filter(|_| draw() > 0.2));
                start.push(outcomes.len());
            }
            let layer = OutputLayer {
                w2: &w2,
                b2: &b2,
                h,
            };
            let mut direct = vec![0.0; outcomes.len()];
            layer.softmax_rows(&pre, &start, &outcomes, &mut direct);
            let mut probs = vec![0.0; outcomes.len()];
            layer.dispatch_softmax(&pre, &start, &outcomes, &mut probs);
            assert_eq!(
                probs.iter().map(|p| p.to_bits()).collect::<Vec<_>>(),
                direct.iter().map(|p| p.to_bits()).collect::<Vec<_>>(),
                "h = {h}"
            );
            let g_logits: Vec<f64> = (0..outcomes.len()).map(|_| draw()).collect();
            let f = SparseForward {
                x: Array2::zeros((n_uavs, 1)),
                pre,
                start,
                outcomes,
                probs,
            };
            let grads = |dispatched: bool| {
                let (mut g_w2, mut g_b2) = (vec![0.5; n_out * h], vec![0.25; n_out]);
                let mut g_pre = Array2::zeros(f.pre.raw_dim());
                if dispatched {
                    layer.dispatch_scatter(&f, &g_logits, &mut g_w2, &mut g_b2, &mut g_pre);
                } else {
                    layer.scatter_rows(&f, &g_logits, &mut g_w2, &mut g_b2, &mut g_pre);
                }
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                (
                    bits(&g_w2),
                    bits(&g_b2),
                    g_pre.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                )
            };
            assert_eq!(grads(true), grads(false), "h = {h}");
        }
    }
}
