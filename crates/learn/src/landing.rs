//! The landing model: one small network shared by every UAV maps that UAV's circle and the wind
//! to a distribution over where it lands (each road vertex, or stranded); a context's predicted
//! weight of a vertex is the sum over its UAVs of their probabilities of landing there.
//!
//! The prediction is a set function of the UAVs (the same whatever their order, for any number
//! of them), and it is exactly the weight vector of a [`CoverageFamily`] over the road vertices:
//! `f(S, ŵ)` is then the predicted expected number of UAVs whose landing vertex a selected tour
//! visits. Trained two ways: by cross-entropy on the raw landings ([`train_landing_model`], the
//! two-stage way) and, as any [`Predictor`], on a decision loss through the smoothed greedy
//! ([`crate::train()`]).
//!
//! [`CoverageFamily`]: dol_submod::CoverageFamily

use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2, ArrayViewMut2, Axis};
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use wide::f64x4;

use crate::error::{LearnError, Result};
use crate::mlp::{Adam, Predictor, Standardizer};
use crate::reach::Reach;
use crate::spec::{Example, LinearFamily, TrainConfig};
use crate::train::{EpochLog, Trained};

/// Numbers describing one UAV in its context: its circle's centre and radius, and the wind's
/// shape, scale, and direction as cosine and sine.
pub const UAV_FEATURES: usize = 7;

/// The per-UAV rows of a context vector `z = [C_x¹, C_y¹, r¹, …, C_xⁿ, C_yⁿ, rⁿ, a, b, ω]`:
/// `[C_x, C_y, r, a, b, cos ω, sin ω]` for each UAV.
///
/// # Errors
/// A `z` whose length is not `3 n + 3` for some `n ≥ 1`.
pub fn uav_rows(z: &[f64]) -> Result<Vec<[f64; UAV_FEATURES]>> {
    if z.len() < 6 || !z.len().is_multiple_of(3) {
        return Err(LearnError::Data(format!(
            "a context vector of {} numbers is not 3 per UAV and 3 for the wind",
            z.len()
        )));
    }
    let n = z.len() / 3 - 1;
    let (a, b, omega) = (z[3 * n], z[3 * n + 1], z[3 * n + 2]);
    Ok((0..n)
        .map(|u| {
            [
                z[3 * u],
                z[3 * u + 1],
                z[3 * u + 2],
                a,
                b,
                omega.cos(),
                omega.sin(),
            ]
        })
        .collect())
}

/// Every UAV row of `contexts` (raw context vectors): what a per-UAV network's inputs are
/// standardised over.
///
/// # Errors
/// A malformed context vector.
pub(crate) fn all_uav_rows(contexts: &[&[f64]]) -> Result<Vec<Vec<f64>>> {
    let mut rows = Vec::new();
    for z in contexts {
        rows.extend(uav_rows(z)?.into_iter().map(|r| r.to_vec()));
    }
    Ok(rows)
}

/// Checks a per-UAV network's saved standardiser: [`UAV_FEATURES`] finite means and standard
/// deviations of at least `1e-12`.
///
/// # Errors
/// A description of the fault.
pub(crate) fn check_uav_standardizer(st: &Standardizer) -> std::result::Result<(), String> {
    let d = UAV_FEATURES;
    if st.mean.len() != d
        || st.sd.len() != d
        || st.mean.iter().any(|v| !v.is_finite())
        || st.sd.iter().any(|v| !(v.is_finite() && *v >= 1e-12))
    {
        return Err(format!(
            "the standardizer must have {d} finite means and {d} standard deviations of at least 1e-12"
        ));
    }
    Ok(())
}

/// Where the UAVs of one training context landed: for each UAV, the share of rollouts ending at
/// each outcome (vertex index, or `n_vertices` for stranded), as sparse `(outcome, share)` pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct Landings {
    /// Per UAV, `(outcome, share)` with shares summing to 1.
    pub per_uav: Vec<Vec<(usize, f64)>>,
}

impl Landings {
    /// From the landing vertex of every (rollout, UAV), rollout-major (`None`: stranded).
    ///
    /// # Errors
    /// No rollouts, a length that is not a multiple of `n_uavs`, or a vertex out of range.
    pub fn from_rollouts(
        vertices: &[Option<usize>],
        n_uavs: usize,
        n_vertices: usize,
    ) -> Result<Self> {
        if n_uavs == 0 || vertices.is_empty() || !vertices.len().is_multiple_of(n_uavs) {
            return Err(LearnError::Data(format!(
                "{} landings are not whole rollouts of {n_uavs} UAVs",
                vertices.len()
            )));
        }
        let rollouts = vertices.len() / n_uavs;
        let mut per_uav: Vec<std::collections::BTreeMap<usize, f64>> =
            vec![std::collections::BTreeMap::new(); n_uavs];
        for (i, v) in vertices.iter().enumerate() {
            let outcome = match *v {
                Some(v) if v < n_vertices => v,
                Some(v) => {
                    return Err(LearnError::Data(format!(
                        "landing vertex {v} is not one of the {n_vertices} vertices"
                    )));
                }
                None => n_vertices,
            };
            *per_uav[i % n_uavs].entry(outcome).or_insert(0.0) += 1.0 / rollouts as f64;
        }
        Ok(Self {
            per_uav: per_uav
                .into_iter()
                .map(|m| m.into_iter().collect())
                .collect(),
        })
    }

    /// The expected landings per vertex (the landing family's true weights): the sum over UAVs
    /// of their shares, stranded left out.
    #[must_use]
    pub fn expected_per_vertex(&self, n_vertices: usize) -> Vec<f64> {
        let mut w = vec![0.0; n_vertices];
        for uav in &self.per_uav {
            for &(o, share) in uav {
                if o < n_vertices {
                    w[o] += share;
                }
            }
        }
        w
    }
}

/// The landing model: per UAV, `x → W₂ relu(W₁ x̂ + b₁) + b₂ → softmax` over the road vertices
/// and stranded (`x̂` the UAV's [`uav_rows`] standardised); `ŵ_v = Σ_UAVs p(v)`. Parameters are
/// laid out `[W₁ (h×7), b₁ (h), W₂ (o×h), b₂ (o)]`, `o = n_vertices + 1`. It takes the raw
/// (unstandardised) context vector.
///
/// With a [`Reach`] ([`with_reach`](Self::with_reach)), each UAV's softmax runs over only the
/// vertices it can land at (and stranded): the others have probability 0, and their logits are
/// never computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingModel {
    standardizer: Standardizer,
    hidden: usize,
    n_vertices: usize,
    theta: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reach: Option<Reach>,
}

/// A forward pass over one context's UAVs.
struct Forward {
    x: Array2<f64>,
    pre: Array2<f64>,
    probs: Array2<f64>,
}

/// A forward pass over one context's UAVs, each over its reach: UAV `a`'s outcomes (ascending,
/// stranded `n_vertices` last) and their probabilities at `start[a]..start[a + 1]`.
struct SparseForward {
    x: Array2<f64>,
    pre: Array2<f64>,
    start: Vec<usize>,
    outcomes: Vec<u32>,
    probs: Vec<f64>,
}

impl LandingModel {
    /// A model for `n_vertices` road vertices with `hidden` units, Glorot-uniform weights and
    /// zero biases from `seed`, its inputs standardised over every UAV of `contexts` (raw
    /// context vectors).
    ///
    /// # Errors
    /// A malformed context vector, or no contexts.
    pub fn new(contexts: &[&[f64]], n_vertices: usize, hidden: usize, seed: u64) -> Result<Self> {
        let rows = all_uav_rows(contexts)?;
        if rows.is_empty() || n_vertices == 0 || hidden == 0 {
            return Err(LearnError::Data(
                "the landing model needs contexts, vertices and hidden units".into(),
            ));
        }
        let (d, h, o) = (UAV_FEATURES, hidden, n_vertices + 1);
        let theta = crate::mlp::glorot(d, h, o, seed);
        Ok(Self {
            standardizer: Standardizer::fit(&rows),
            hidden,
            n_vertices,
            theta,
            reach: None,
        })
    }

    /// The same model with each UAV's softmax over `reach`'s vertices for it.
    ///
    /// # Errors
    /// A reach over another number of vertices.
    pub fn with_reach(mut self, reach: Reach) -> Result<Self> {
        if reach.n_vertices() != self.n_vertices {
            return Err(LearnError::Data(format!(
                "a reach over {} vertices for a model over {}",
                reach.n_vertices(),
                self.n_vertices
            )));
        }
        self.reach = Some(reach);
        Ok(self)
    }

    /// Whether each UAV's softmax runs over its reach only.
    #[must_use]
    pub fn has_reach(&self) -> bool {
        self.reach.is_some()
    }

    /// Road vertices it predicts over.
    #[must_use]
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Hidden units.
    #[must_use]
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// Checks a model read from a file: its parameter count and finiteness, its standardiser.
    ///
    /// # Errors
    /// A description of the first fault.
    pub fn check(&self) -> std::result::Result<(), String> {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.n_vertices + 1);
        let expected = h
            .checked_mul(d + 1)
            .and_then(|a| o.checked_mul(h + 1).and_then(|b| a.checked_add(b)));
        if h == 0 || self.n_vertices == 0 || expected != Some(self.theta.len()) {
            return Err(format!(
                "theta has {} entries; {h} hidden units over {} vertices need h·8 + (v+1)·(h+1)",
                self.theta.len(),
                self.n_vertices
            ));
        }
        if let Some(i) = self.theta.iter().position(|v| !v.is_finite()) {
            return Err(format!("theta[{i}] is not finite"));
        }
        if let Some(reach) = &self.reach {
            if reach.n_vertices() != self.n_vertices {
                return Err(format!(
                    "its reach lists {} vertices, the model predicts over {}",
                    reach.n_vertices(),
                    self.n_vertices
                ));
            }
            reach.check().map_err(|e| format!("reach: {e}"))?;
        }
        check_uav_standardizer(&self.standardizer)
    }

    fn views(&self) -> (ArrayView2<'_, f64>, &[f64], ArrayView2<'_, f64>, &[f64]) {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.n_vertices + 1);
        let (w1, rest) = self.theta.split_at(h * d);
        let (b1, rest) = rest.split_at(h);
        let (w2, b2) = rest.split_at(o * h);
        (
            ArrayView2::from_shape((h, d), w1).unwrap_or_else(|_| unreachable!("h·d entries")),
            b1,
            ArrayView2::from_shape((o, h), w2).unwrap_or_else(|_| unreachable!("o·h entries")),
            b2,
        )
    }

    /// The standardised UAV rows of a raw context vector (an empty matrix if it is malformed,
    /// which the pipeline never gives: it checks `z` when it reads it).
    fn inputs(&self, z: &[f64]) -> Array2<f64> {
        let rows = uav_rows(z).unwrap_or_default();
        let mut x = Array2::zeros((rows.len(), UAV_FEATURES));
        for (a, r) in rows.iter().enumerate() {
            for (j, &v) in self.standardizer.apply(r).iter().enumerate() {
                x[[a, j]] = v;
            }
        }
        x
    }

    /// The standardised inputs and the hidden layer's pre-activations of `z`'s UAVs.
    fn hidden_layer(&self, z: &[f64]) -> (Array2<f64>, Array2<f64>) {
        let (w1, b1, _, _) = self.views();
        let x = self.inputs(z);
        let mut pre = x.dot(&w1.t());
        for mut row in pre.rows_mut() {
            for (p, b) in row.iter_mut().zip(b1) {
                *p += b;
            }
        }
        (x, pre)
    }

    fn forward(&self, z: &[f64]) -> Forward {
        let (_, _, w2, b2) = self.views();
        let (x, pre) = self.hidden_layer(z);
        let hidden = pre.mapv(|v| v.max(0.0));
        let mut probs = hidden.dot(&w2.t());
        for mut row in probs.rows_mut() {
            let Some(row) = row.as_slice_mut() else {
                unreachable!("a matrix product's rows are contiguous")
            };
            for (l, b) in row.iter_mut().zip(b2) {
                *l += b;
            }
            let total = exp_below(row, largest(row));
            let inv = 1.0 / total;
            row.iter_mut().for_each(|p| *p *= inv);
        }
        Forward { x, pre, probs }
    }

    /// [`forward`](Self::forward) with each UAV's softmax over its reach only.
    fn sparse_forward(&self, z: &[f64], reach: &Reach) -> SparseForward {
        let (x, pre) = self.hidden_layer(z);
        let stranded = self.n_vertices as u32;
        let mut start = vec![0];
        let mut outcomes = Vec::new();
        for r in uav_rows(z).unwrap_or_default() {
            reach.vertices_into([r[0], r[1]], r[2], &mut outcomes);
            outcomes.push(stranded);
            start.push(outcomes.len());
        }
        let mut probs = vec![0.0; outcomes.len()];
        self.output_layer()
            .dispatch_softmax(&pre, &start, &outcomes, &mut probs);
        SparseForward {
            x,
            pre,
            start,
            outcomes,
            probs,
        }
    }

    /// `W₂` (row-major, `o × h`) and `b₂`, borrowed from the parameters.
    fn output_layer(&self) -> OutputLayer<'_> {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.n_vertices + 1);
        let (w2, b2) = self.theta[h * d + h..].split_at(o * h);
        OutputLayer { w2, b2, h }
    }

    /// Each UAV's distribution over the vertices and stranded (rows: UAVs).
    #[must_use]
    pub fn distributions(&self, z: &[f64]) -> Array2<f64> {
        let Some(reach) = &self.reach else {
            return self.forward(z).probs;
        };
        let f = self.sparse_forward(z, reach);
        let mut probs = Array2::zeros((f.start.len() - 1, self.n_vertices + 1));
        for (a, w) in f.start.windows(2).enumerate() {
            for i in w[0]..w[1] {
                probs[[a, f.outcomes[i] as usize]] = f.probs[i];
            }
        }
        probs
    }

    /// [`backward`](Self::backward) for a [`SparseForward`]: `g_logits[i]` is the upstream of
    /// the logit of `f.outcomes[i]`.
    fn sparse_backward(&self, f: &SparseForward, g_logits: &[f64], grad: &mut [f64]) {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.n_vertices + 1);
        let (g_w1, rest) = grad.split_at_mut(h * d);
        let (g_b1, rest) = rest.split_at_mut(h);
        let (g_w2, g_b2) = rest.split_at_mut(o * h);
        let mut g_pre = Array2::<f64>::zeros(f.pre.raw_dim());
        self.output_layer()
            .dispatch_scatter(f, g_logits, g_w2, g_b2, &mut g_pre);
        let mut g_w1 =
            ArrayViewMut2::from_shape((h, d), g_w1).unwrap_or_else(|_| unreachable!("h·d entries"));
        general_mat_mul(1.0, &g_pre.t(), &f.x, 1.0, &mut g_w1);
        for (g, v) in g_b1.iter_mut().zip(g_pre.sum_axis(Axis(0)).iter()) {
            *g += v;
        }
    }

    /// Adds `∂/∂θ` of `Σ_a Σ_o g_logits[a, o] · logit_a(o)` to `grad`, given the forward pass.
    /// The weight blocks are accumulated by matrix products straight into `grad` (at a few
    /// thousand vertices `W₂`'s block is megabytes, which a temporary would fault in afresh).
    fn backward(&self, f: &Forward, g_logits: &Array2<f64>, grad: &mut [f64]) {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.n_vertices + 1);
        let (_, _, w2, _) = self.views();
        let hidden = f.pre.mapv(|v| v.max(0.0));
        let (g_w1, rest) = grad.split_at_mut(h * d);
        let (g_b1, rest) = rest.split_at_mut(h);
        let (g_w2, g_b2) = rest.split_at_mut(o * h);
        let mut g_w2 =
            ArrayViewMut2::from_shape((o, h), g_w2).unwrap_or_else(|_| unreachable!("o·h entries"));
        general_mat_mul(1.0, &g_logits.t(), &hidden, 1.0, &mut g_w2);
        for (g, v) in g_b2.iter_mut().zip(g_logits.sum_axis(Axis(0)).iter()) {
            *g += v;
        }
        let mut g_hidden = g_logits.dot(&w2);
        g_hidden.zip_mut_with(&f.pre, |g, &p| {
            if p <= 0.0 {
                *g = 0.0;
            }
        });
        let mut g_w1 =
            ArrayViewMut2::from_shape((h, d), g_w1).unwrap_or_else(|_| unreachable!("h·d entries"));
        general_mat_mul(1.0, &g_hidden.t(), &f.x, 1.0, &mut g_w1);
        for (g, v) in g_b1.iter_mut().zip(g_hidden.sum_axis(Axis(0)).iter()) {
            *g += v;
        }
    }

    /// The mean over UAVs of the cross-entropy `−Σ_o q(o) ln p(o)` of the model's distributions
    /// against the observed `landings`, and (if `grad` is given) its gradient added to `grad`,
    /// scaled by `scale`.
    ///
    /// # Errors
    /// Landings of another number of UAVs than `z` describes.
    pub fn cross_entropy(
        &self,
        z: &[f64],
        landings: &Landings,
        scale: f64,
        grad: Option<&mut [f64]>,
    ) -> Result<f64> {
        if let Some(reach) = &self.reach {
            return self.sparse_cross_entropy(z, reach, landings, scale, grad);
        }
        let f = self.forward(z);
        let n = f.probs.nrows();
        if landings.per_uav.len() != n {
            return Err(LearnError::Data(format!(
                "landings of {} UAVs for a context of {n}",
                landings.per_uav.len()
            )));
        }
        let mut loss = 0.0;
        for (a, uav) in landings.per_uav.iter().enumerate() {
            for &(o, q) in uav {
                loss -= q * f.probs[[a, o]].max(f64::MIN_POSITIVE).ln();
            }
        }
        let per = 1.0 / n as f64;
        if let Some(grad) = grad {
            // ∂/∂logits of the mean cross-entropy: (p − q) / n, formed in place of p.
            let mut f = f;
            let mut g = std::mem::take(&mut f.probs);
            for (a, uav) in landings.per_uav.iter().enumerate() {
                for &(o, q) in uav {
                    g[[a, o]] -= q;
                }
            }
            g.mapv_inplace(|v| v * per * scale);
            self.backward(&f, &g, grad);
        }
        Ok(loss * per)
    }

    /// [`cross_entropy`](Self::cross_entropy) with each UAV's softmax over its reach.
    fn sparse_cross_entropy(
        &self,
        z: &[f64],
        reach: &Reach,
        landings: &Landings,
        scale: f64,
        grad: Option<&mut [f64]>,
    ) -> Result<f64> {
        let mut f = self.sparse_forward(z, reach);
        let n = f.start.len() - 1;
        if landings.per_uav.len() != n {
            return Err(LearnError::Data(format!(
                "landings of {} UAVs for a context of {n}",
                landings.per_uav.len()
            )));
        }
        // Each observed outcome's place among its UAV's (ascending) outcomes.
        let mut observed = Vec::new();
        for (a, uav) in landings.per_uav.iter().enumerate() {
            let outcomes = &f.outcomes[f.start[a]..f.start[a + 1]];
            for &(o, q) in uav {
                let at = u32::try_from(o)
                    .ok()
                    .and_then(|o| outcomes.binary_search(&o).ok())
                    .ok_or_else(|| {
                        LearnError::Data(format!(
                            "UAV {a} landed at vertex {o}, which no point of its circle's disc has as its nearest vertex: the landings are not this context's"
                        ))
                    })?;
                observed.push((f.start[a] + at, q));
            }
        }
        let loss: f64 = observed
            .iter()
            .map(|&(i, q)| -q * f.probs[i].max(f64::MIN_POSITIVE).ln())
            .sum();
        let per = 1.0 / n as f64;
        if let Some(grad) = grad {
            // ∂/∂logits of the mean cross-entropy: (p − q) / n, formed in place of p.
            let mut g = std::mem::take(&mut f.probs);
            for &(i, q) in &observed {
                g[i] -= q;
            }
            g.iter_mut().for_each(|v| *v *= per * scale);
            self.sparse_backward(&f, &g, grad);
        }
        Ok(loss * per)
    }
}

/// `W₂` (row-major, outcomes × `h`) and `b₂` of a landing model, for the sparse passes' kernels.
struct OutputLayer<'a> {
    w2: &'a [f64],
    b2: &'a [f64],
    h: usize,
}

impl OutputLayer<'_> {
    /// [`softmax_rows`](Self::softmax_rows) through pulp's dispatch ([`Softmax`]).
    fn dispatch_softmax(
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
    fn dispatch_scatter(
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
                *l = b2[o as usize] + dot(w(o), &hidden);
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

/// `Σ aᵢ bᵢ` in four running parts.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut parts = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            parts[k] += x[k] * y[k];
        }
    }
    (parts[0] + parts[1]) + (parts[2] + parts[3]) + tail
}

/// A 4-lane vector of a chunk of 4.
#[inline(always)]
fn lanes(chunk: &[f64]) -> f64x4 {
    let Ok(&x) = <&[f64; 4]>::try_from(chunk) else {
        unreachable!("chunks of 4")
    };
    f64x4::new(x)
}

/// [`dot`] of four rows with the same `b`, each summed exactly as [`dot`] sums it (the same
/// bits): its four running parts are one 4-lane vector, and the four rows' vectors interleave,
/// so that no addition waits on the one before it. Rows of another length than `b` fall back to
/// [`dot`].
#[inline(always)]
fn dots4(rows: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
    if rows.iter().any(|r| r.len() != b.len()) {
        return rows.map(|r| dot(r, b));
    }
    let n = b.len() / 4 * 4;
    let mut parts = [f64x4::ZERO; 4];
    let [r0, r1, r2, r3] = rows.map(|r| r[..n].chunks_exact(4));
    for ((((y, x0), x1), x2), x3) in b[..n].chunks_exact(4).zip(r0).zip(r1).zip(r2).zip(r3) {
        let y = lanes(y);
        parts[0] += lanes(x0) * y;
        parts[1] += lanes(x1) * y;
        parts[2] += lanes(x2) * y;
        parts[3] += lanes(x3) * y;
    }
    let mut out = [0.0; 4];
    for ((o, p), r) in out.iter_mut().zip(parts).zip(&rows) {
        let p = p.to_array();
        let tail: f64 = r[n..].iter().zip(&b[n..]).map(|(x, y)| x * y).sum();
        *o = (p[0] + p[1]) + (p[2] + p[3]) + tail;
    }
    out
}

/// The largest entry (`−∞` for none), in four running maxima so that the loop vectorises.
#[inline(always)]
fn largest(xs: &[f64]) -> f64 {
    let mut m = [f64::NEG_INFINITY; 4];
    let mut chunks = xs.chunks_exact(4);
    for c in &mut chunks {
        for (m, &v) in m.iter_mut().zip(c) {
            *m = m.max(v);
        }
    }
    let tail = chunks
        .remainder()
        .iter()
        .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
    m[0].max(m[1]).max(m[2].max(m[3])).max(tail)
}

/// `2^{j/64}` for `j = 0..64`: the table of [`exp_below`].
static EXP2_64THS: std::sync::LazyLock<[f64; 64]> =
    std::sync::LazyLock::new(|| std::array::from_fn(|j| (j as f64 / 64.0).exp2()));

/// Replaces each `l ≤ max` of `xs` by `e^{l − max}` and returns their sum: the softmax's
/// exponentials, `max` the largest logit. One branch-free loop the compiler vectorises but for the
/// table look-up (glibc's `exp` is a call per entry): `x = (64 m + j) ln 2 / 64 + r` with
/// `|r| ≤ ln 2 / 128` (Cody and Waite's two-part `ln 2`), `e^x = 2^m · 2^{j/64} · e^r` with
/// `2^{j/64}` from a table and `e^r` by its degree-5 Taylor polynomial (truncation below
/// `4·10⁻¹⁷`), and `2^m` built from its exponent bits. Within a few ulp of `f64::exp` (the test
/// checks 4); `l − max < −708` gives 0, a weight below `10⁻³⁰⁷` of the largest. Plain
/// multiplications and additions (no fused ones), so its bits are the same on every x86-64.
/// `exp_below`'s lower end: below it the weight is 0 (`e^{−708}` ≈ 3·10⁻³⁰⁸, `f64`'s smallest
/// normal number is 2.2·10⁻³⁰⁸, and `2^m` is built as a normal number).
const EXP_UNDERFLOW: f64 = -708.0;

#[inline(always)]
fn exp_below(xs: &mut [f64], max: f64) -> f64 {
    // ln 2 = LN2_HI + LN2_LO, the first with 21 trailing zero bits (k · LN2_HI / 64 is exact).
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    // 1.5 · 2⁵²: adding it rounds to an integer, which the low bits then hold.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let table = &*EXP2_64THS;
    let to_k = 64.0 * std::f64::consts::LOG2_E;
    let (hi, lo) = (LN2_HI / 64.0, LN2_LO / 64.0);
    // By blocks: the arithmetic in one vectorised pass, the table in a second.
    let mut js = [0u8; 64];
    for block in xs.chunks_mut(64) {
        for (x, j_out) in block.iter_mut().zip(js.iter_mut()) {
            let d = *x - max;
            let v = d.max(EXP_UNDERFLOW);
            let t = v * to_k + SHIFT;
            let k = t - SHIFT;
            let r = (v - k * hi) - k * lo;
            let p = r + r * r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0))));
            // k = 64 m + j with m ∈ [−1022, 0]: 2^m is a normal number with biased exponent
            // m + 1023.
            let k_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
            *j_out = (k_bits & 63) as u8;
            let m_bits = ((k_bits as i64 >> 6) + 1023) as u64;
            *x = if d < EXP_UNDERFLOW {
                0.0
            } else {
                (1.0 + p) * f64::from_bits(m_bits << 52)
            };
        }
        for (x, &j) in block.iter_mut().zip(&js) {
            *x *= table[usize::from(j)];
        }
    }
    // The sum in four running parts (a sum in one chain would keep the loop above scalar).
    let mut parts = [0.0; 4];
    let mut chunks = xs.chunks_exact(4);
    for c in &mut chunks {
        for (s, &v) in parts.iter_mut().zip(c) {
            *s += v;
        }
    }
    let tail: f64 = chunks.remainder().iter().sum();
    (parts[0] + parts[1]) + (parts[2] + parts[3]) + tail
}

impl Predictor for LandingModel {
    fn predict(&self, z: &[f64]) -> Vec<f64> {
        match &self.reach {
            None => self.vertex_sums(&self.forward(z).probs),
            Some(reach) => self.sparse_vertex_sums(&self.sparse_forward(z, reach)),
        }
    }

    fn accumulate_gradient(&self, z: &[f64], upstream: &[f64], grad: &mut [f64]) {
        match &self.reach {
            None => self.backward_through_sum(self.forward(z), upstream, grad),
            Some(reach) => {
                self.sparse_backward_through_sum(self.sparse_forward(z, reach), upstream, grad);
            }
        }
    }

    /// One forward pass for the prediction and the backward pass both.
    fn chain<E>(
        &self,
        z: &[f64],
        upstream: impl FnOnce(&[f64]) -> std::result::Result<Vec<f64>, E>,
        grad: &mut [f64],
    ) -> std::result::Result<(), E> {
        if let Some(reach) = &self.reach {
            let f = self.sparse_forward(z, reach);
            let u = upstream(&self.sparse_vertex_sums(&f))?;
            self.sparse_backward_through_sum(f, &u, grad);
            return Ok(());
        }
        let f = self.forward(z);
        let u = upstream(&self.vertex_sums(&f.probs))?;
        self.backward_through_sum(f, &u, grad);
        Ok(())
    }

    fn params(&self) -> &[f64] {
        &self.theta
    }

    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.theta
    }
}

impl LandingModel {
    /// Adds `∂/∂θ` of `Σ_a Σ_o upstream[a, o] · p_a(o)` to `grad`: the gradient through each
    /// UAV's own distribution (rows: the UAVs of `z`; columns: the vertices and stranded), where
    /// the [`Predictor`]'s gradient gives every UAV the same upstream (through `ŵ = Σ_a p_a`).
    /// A prediction that weighs each UAV's landings by something of its own (when it lands,
    /// [`TimedLanding`](crate::TimedLanding)) goes through here. Outcomes outside a UAV's
    /// reach have probability 0 and get no gradient.
    ///
    /// # Errors
    /// An `upstream` that is not UAVs × (vertices + 1).
    pub fn accumulate_probability_gradient(
        &self,
        z: &[f64],
        upstream: &Array2<f64>,
        grad: &mut [f64],
    ) -> Result<()> {
        let n_uavs = uav_rows(z)?.len();
        if upstream.dim() != (n_uavs, self.n_vertices + 1) {
            return Err(LearnError::Data(format!(
                "an upstream of shape {:?} for {n_uavs} UAVs over {} outcomes",
                upstream.dim(),
                self.n_vertices + 1
            )));
        }
        match &self.reach {
            None => {
                let f = self.forward(z);
                let mut g = f.probs.clone();
                for (mut row, u) in g.rows_mut().into_iter().zip(upstream.rows()) {
                    let mean: f64 = row.iter().zip(u).map(|(p, u)| p * u).sum();
                    for (p, u) in row.iter_mut().zip(u) {
                        *p *= u - mean;
                    }
                }
                self.backward(&f, &g, grad);
            }
            Some(reach) => {
                let mut f = self.sparse_forward(z, reach);
                let mut g = std::mem::take(&mut f.probs);
                for (a, w) in f.start.windows(2).enumerate() {
                    let (p, outcomes) = (&mut g[w[0]..w[1]], &f.outcomes[w[0]..w[1]]);
                    let u = |o: u32| upstream[[a, o as usize]];
                    let mean: f64 = p.iter().zip(outcomes).map(|(p, &o)| p * u(o)).sum();
                    for (p, &o) in p.iter_mut().zip(outcomes) {
                        *p *= u(o) - mean;
                    }
                }
                self.sparse_backward(&f, &g, grad);
            }
        }
        Ok(())
    }

    /// `ŵ_v = Σ_a p_a(v)`: the expected landings per vertex of the UAVs' distributions `probs`.
    fn vertex_sums(&self, probs: &Array2<f64>) -> Vec<f64> {
        (0..self.n_vertices)
            .map(|v| probs.column(v).sum())
            .collect()
    }

    /// Adds `∂(u · ŵ)/∂θ` to `grad`, given the forward pass `f` that gave `ŵ`.
    fn backward_through_sum(&self, mut f: Forward, upstream: &[f64], grad: &mut [f64]) {
        // ∂ŵ_v/∂p_a(v) = 1 for the vertices; then through each UAV's softmax:
        // ∂L/∂logit_a(o) = p_a(o) (g(o) − Σ_o' p_a(o') g(o')), g = upstream (0 for stranded),
        // formed in place of p.
        let mut g = std::mem::take(&mut f.probs);
        for mut row in g.rows_mut() {
            let mean: f64 = row.iter().zip(upstream).map(|(p, u)| p * u).sum();
            for (o, p) in row.iter_mut().enumerate() {
                let u = upstream.get(o).copied().unwrap_or(0.0);
                *p *= u - mean;
            }
        }
        self.backward(&f, &g, grad);
    }

    /// [`vertex_sums`](Self::vertex_sums) of a [`SparseForward`] (UAV by UAV).
    fn sparse_vertex_sums(&self, f: &SparseForward) -> Vec<f64> {
        let mut w = vec![0.0; self.n_vertices];
        for (&o, &p) in f.outcomes.iter().zip(&f.probs) {
            if let Some(w) = w.get_mut(o as usize) {
                *w += p;
            }
        }
        w
    }

    /// [`backward_through_sum`](Self::backward_through_sum) of a [`SparseForward`].
    fn sparse_backward_through_sum(
        &self,
        mut f: SparseForward,
        upstream: &[f64],
        grad: &mut [f64],
    ) {
        let mut g = std::mem::take(&mut f.probs);
        for w in f.start.windows(2) {
            let (p, outcomes) = (&mut g[w[0]..w[1]], &f.outcomes[w[0]..w[1]]);
            let u = |o: u32| upstream.get(o as usize).copied().unwrap_or(0.0);
            let mean: f64 = p.iter().zip(outcomes).map(|(p, &o)| p * u(o)).sum();
            for (p, &o) in p.iter_mut().zip(outcomes) {
                *p *= u(o) - mean;
            }
        }
        self.sparse_backward(&f, &g, grad);
    }
}

/// A predictor with a landing model's place network as its parameters, trained by that
/// network's cross-entropy ([`train_landing_model`]).
pub trait PlaceModel: Predictor {
    /// The place network.
    fn place(&self) -> &LandingModel;
}

impl PlaceModel for LandingModel {
    fn place(&self) -> &LandingModel {
        self
    }
}

/// One context for [`train_landing_model`]: its raw context vector and where its UAVs landed.
pub struct LandingExample<'a> {
    /// The decision-side example (raw `z`, the landing family's true weights, the oracle).
    pub example: Example<'a>,
    /// The observed landings of its fit rollouts.
    pub landings: Landings,
}

/// Trains `init`'s place network ([`PlaceModel`]: a landing model, or one
/// deciding through a timed family) by cross-entropy on the training contexts' raw landings (Adam, batches of
/// `config.batch` contexts, gradients summed in context order), keeping the epoch whose
/// validation decisions (`config.maximizer` on `family` with the predicted weights) recharge
/// most on average — the rule every method shares ([`EarlyStopping`](crate::EarlyStopping)). `observe` sees each
/// epoch's log; its regret and MSE columns are those of the decisions and weights, as for the
/// other trainers.
///
/// # Errors
/// Invalid options, empty data, malformed landings, or a diverging network.
pub fn train_landing_model<F: LinearFamily, M: PlaceModel>(
    family: &F,
    k: usize,
    init: M,
    train: &[LandingExample<'_>],
    val: &[Example<'_>],
    config: &TrainConfig,
    observe: &mut dyn FnMut(&EpochLog),
) -> Result<Trained<M>> {
    config.validate()?;
    if train.is_empty() || val.is_empty() {
        return Err(LearnError::Data(
            "training and validation sets must be nonempty".into(),
        ));
    }
    let train_ex: Vec<&Example<'_>> = train.iter().map(|t| &t.example).collect();
    let val_ex: Vec<&Example<'_>> = val.iter().collect();
    let lr = config.landing_lr;
    let mut adam = Adam::new(init.params().len(), lr);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut shuffle_rng = dol_streams::Purpose::Shuffle.rng(config.seed, 0);
    let n_params = init.params().len();
    let mut gradient = crate::train::BatchGradient::new(n_params, config.batch.min(order.len()));
    crate::train::fit_epochs(
        (family, k),
        init,
        (&train_ex, &val_ex),
        config,
        observe,
        &mut |model: &mut M, epoch| {
            order.shuffle(&mut shuffle_rng);
            for (b, batch) in order.chunks(config.batch).enumerate() {
                let scale = 1.0 / batch.len() as f64;
                let current = &*model;
                let total = gradient.sum(batch, |i, grad| {
                    current.place().cross_entropy(
                        &train[i].example.z,
                        &train[i].landings,
                        scale,
                        Some(grad),
                    )?;
                    Ok(())
                })?;
                adam.step(model.params_mut(), total);
                if model.params().iter().any(|p| !p.is_finite()) {
                    return Err(LearnError::Diverged {
                        field: "landing_lr",
                        epoch,
                        batch: b,
                        lr,
                    });
                }
            }
            Ok(())
        },
    )
}

#[cfg(test)]
mod tests {
    use super::{OutputLayer, SparseForward, dot, dots4, exp_below};
    use ndarray::Array2;

    /// A generator of uniform draws in `[−1, 1)` (a fixed LCG: the tests need no seed crate).
    fn draws(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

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

    /// `dots4` gives each row `dot`'s bits (lengths with and without a remainder, rows of
    /// another length falling back), and `dot` is within rounding of the plain sum.
    #[test]
    fn dots4_has_the_bits_of_dot() {
        let mut draw = draws(0x9e37_79b9_7f4a_7c15);
        for n in [0, 1, 3, 4, 5, 8, 63, 64, 67] {
            let b: Vec<f64> = (0..n).map(|_| draw() * 1e3).collect();
            let rows: Vec<Vec<f64>> = (0..4)
                .map(|_| (0..n).map(|_| draw() * 1e-3).collect())
                .collect();
            let got = dots4([&rows[0], &rows[1], &rows[2], &rows[3]], &b);
            for (g, r) in got.iter().zip(&rows) {
                assert_eq!(g.to_bits(), dot(r, &b).to_bits(), "n = {n}");
                let plain: f64 = r.iter().zip(&b).map(|(x, y)| x * y).sum();
                assert!((g - plain).abs() <= 1e-12 * (1.0 + plain.abs()), "n = {n}");
            }
        }
        let (long, short) = (vec![1.5; 9], vec![2.0; 8]);
        let got = dots4([&long, &short, &short, &short], &short);
        assert_eq!(got, [dot(&long, &short), 32.0, 32.0, 32.0]);
    }

    /// Within 4 ulp of `f64::exp` from −708 to 0 (a fine grid, the ends, and the points where
    /// the rounding of `x / ln 2` changes), 0 below −708, and the sum returned.
    #[test]
    fn exp_below_agrees_with_exp() {
        let mut xs: Vec<f64> = (0..=200_000)
            .map(|i| -708.0 * f64::from(i) / 200_000.0)
            .collect();
        xs.extend((0..1000).map(|k| -(f64::from(k) + 0.5) * std::f64::consts::LN_2));
        xs.extend([0.0, -0.0, -1e-300, -1e-17, -708.0, -707.999_999]);
        let mut ys = xs.clone();
        let total = exp_below(&mut ys, 0.0);
        let mut sum = 0.0;
        for (&x, &y) in xs.iter().zip(&ys) {
            let e = x.exp();
            assert!(
                (y - e).abs() <= 4.0 * f64::EPSILON * e,
                "exp({x}) = {e}, got {y}"
            );
            sum += y;
        }
        assert!(
            (total - sum).abs() <= 1e-12 * sum,
            "sum {total} against {sum}"
        );
        let mut low = [-708.5, -745.0, -1e6, f64::NEG_INFINITY];
        assert_eq!(exp_below(&mut low, 0.0), 0.0);
        assert_eq!(low, [0.0; 4]);
        // Shifted: e^{l − max}.
        let mut shifted = [3.0, 2.5, 3.0 - 700.0];
        exp_below(&mut shifted, 3.0);
        for (y, d) in shifted.iter().zip([0.0f64, -0.5, -700.0]) {
            assert!((y - d.exp()).abs() <= 4.0 * f64::EPSILON * d.exp());
        }
    }
}
