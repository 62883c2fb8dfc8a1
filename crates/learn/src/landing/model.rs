//! The landing model itself: its parameters, forward and backward passes, and cross-entropy.

use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2, ArrayViewMut2, Axis};
use serde::{Deserialize, Serialize};

use super::data::Landings;
use super::output::{OutputLayer, SparseForward};
use super::rows::{UAV_FEATURES, all_uav_rows, check_uav_standardizer, uav_rows};
use crate::error::{LearnError, Result};
use crate::kernels::{exp_below, largest};
use crate::mlp::{Predictor, Standardizer};
use crate::reach::Reach;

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
    pub fn check(&self) -> Result<()> {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.n_vertices + 1);
        let expected = h
            .checked_mul(d + 1)
            .and_then(|a| o.checked_mul(h + 1).and_then(|b| a.checked_add(b)));
        if h == 0 || self.n_vertices == 0 || expected != Some(self.theta.len()) {
            return Err(LearnError::Invalid(format!(
                "theta has {} entries; {h} hidden units over {} vertices need h·8 + (v+1)·(h+1)",
                self.theta.len(),
                self.n_vertices
            )));
        }
        if let Some(i) = self.theta.iter().position(|v| !v.is_finite()) {
            return Err(LearnError::Invalid(format!("theta[{i}] is not finite")));
        }
        if let Some(reach) = &self.reach {
            if reach.n_vertices() != self.n_vertices {
                return Err(LearnError::Invalid(format!(
                    "its reach lists {} vertices, the model predicts over {}",
                    reach.n_vertices(),
                    self.n_vertices
                )));
            }
            reach
                .check()
                .map_err(|e| LearnError::Invalid(format!("reach: {e}")))?;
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
    /// which [`Predictor::check_input`] refuses before training, and the pipeline before it
    /// reads a `z`).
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

impl Predictor for LandingModel {
    fn check_input(&self, z: &[f64]) -> Result<()> {
        super::rows::check_context_input(z)
    }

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
