//! The predictor `g_θ(z) → ŵ`: a one-hidden-layer MLP with a softplus output, and Adam.

use crate::error::{LearnError, Result};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A differentiable map from a context vector to nonnegative weights.
pub trait Predictor: Clone + Send + Sync {
    /// Whether `z` is an input this predictor reads: its length (a flat network's inputs, or a
    /// context vector of whole UAVs for the per-UAV ones) and finite entries. The trainers check
    /// every training and validation context with it before the first epoch; the passes below
    /// take its word (on an input it refuses their output is unspecified, though they do not
    /// panic).
    ///
    /// # Errors
    /// [`LearnError::Data`] saying what is wrong with `z`.
    fn check_input(&self, z: &[f64]) -> Result<()>;
    /// `ŵ = g_θ(z)`.
    fn predict(&self, z: &[f64]) -> Vec<f64>;
    /// Adds `∂(u · g_θ(z)) / ∂θ` to `grad` for the upstream gradient `u = ∂L/∂ŵ`.
    fn accumulate_gradient(&self, z: &[f64], upstream: &[f64], grad: &mut [f64]);
    /// Predicts `ŵ`, asks `upstream` for `u = ∂L/∂ŵ` at it, and adds `∂(u · g_θ(z)) / ∂θ` to
    /// `grad`: one training step's forward and backward pass. The default calls
    /// [`predict`](Self::predict) and [`accumulate_gradient`](Self::accumulate_gradient); a
    /// predictor whose forward pass is costly overrides it to run that pass once.
    ///
    /// # Errors
    /// `upstream`'s.
    fn chain<E>(
        &self,
        z: &[f64],
        upstream: impl FnOnce(&[f64]) -> Result<Vec<f64>, E>,
        grad: &mut [f64],
    ) -> Result<(), E> {
        let u = upstream(&self.predict(z))?;
        self.accumulate_gradient(z, &u, grad);
        Ok(())
    }
    /// The parameters θ, flat.
    fn params(&self) -> &[f64];
    /// The parameters θ, flat and mutable.
    fn params_mut(&mut self) -> &mut [f64];
}

/// `Ok` if every entry of `z` is finite, else the first that is not.
///
/// # Errors
/// [`LearnError::Data`] naming the entry.
pub(crate) fn finite_input(z: &[f64]) -> Result<()> {
    match z.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(LearnError::Data(format!(
            "entry {i} of the input is {}",
            z[i]
        ))),
    }
}

/// `z → W₂ relu(W₁ z + b₁) + b₂ → softplus`: the paper's network (one hidden layer of 64 ReLU
/// units), with a softplus output so the weights stay nonnegative. Written by hand in `f64`
/// (ARCHITECTURE.md says why). Parameters are laid out `[W₁ (h×d), b₁ (h), W₂ (o×h), b₂ (o)]`.
///
/// Its fields are private: a saved network is checked when it is read (`theta` must have
/// `h·d + h + o·h + o` finite entries), so a loaded one cannot index out of bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MlpFile")]
pub struct Mlp {
    inputs: usize,
    hidden: usize,
    outputs: usize,
    theta: Vec<f64>,
}

/// The saved form of an [`Mlp`], validated into one by `TryFrom`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MlpFile {
    inputs: usize,
    hidden: usize,
    outputs: usize,
    theta: Vec<f64>,
}

impl TryFrom<MlpFile> for Mlp {
    type Error = LearnError;
    fn try_from(f: MlpFile) -> Result<Self> {
        let expected = f
            .hidden
            .checked_mul(f.inputs)
            .and_then(|a| a.checked_add(f.hidden))
            .and_then(|a| {
                f.outputs
                    .checked_mul(f.hidden)
                    .and_then(|b| a.checked_add(b))
            })
            .and_then(|a| a.checked_add(f.outputs));
        if f.inputs == 0 || f.hidden == 0 || f.outputs == 0 {
            return Err(LearnError::Invalid(
                "inputs, hidden and outputs must be at least 1".into(),
            ));
        }
        if expected != Some(f.theta.len()) {
            return Err(LearnError::Invalid(format!(
                "theta has {} entries; {} inputs, {} hidden and {} outputs need h·d + h + o·h + o",
                f.theta.len(),
                f.inputs,
                f.hidden,
                f.outputs
            )));
        }
        if let Some(i) = f.theta.iter().position(|v| !v.is_finite()) {
            return Err(LearnError::Invalid(format!(
                "theta[{i}] = {} is not finite",
                f.theta[i]
            )));
        }
        Ok(Self {
            inputs: f.inputs,
            hidden: f.hidden,
            outputs: f.outputs,
            theta: f.theta,
        })
    }
}

/// The parameters `[W₁ (h×d), b₁ (h), W₂ (o×h), b₂ (o)]` of a one-hidden-layer network:
/// Glorot-uniform weights (W₁ then W₂, row-major, from the ChaCha8 generator of `seed`) and zero
/// biases. Every network of the crate starts this way.
pub(crate) fn glorot(d: usize, h: usize, o: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut theta = Vec::with_capacity(h * d + h + o * h + o);
    let a1 = (6.0 / (d + h) as f64).sqrt();
    theta.extend((0..h * d).map(|_| rng.random_range(-a1..a1)));
    theta.extend(std::iter::repeat_n(0.0, h));
    let a2 = (6.0 / (h + o) as f64).sqrt();
    theta.extend((0..o * h).map(|_| rng.random_range(-a2..a2)));
    theta.extend(std::iter::repeat_n(0.0, o));
    theta
}

/// The backward pass of a softplus output layer `softplus(W₂ x + b₂)` of `o` outputs over `h`
/// hidden activations `x`: adds `∂/∂W₂` and `∂/∂b₂` of `upstream · output` to `g_w2` and `g_b2`,
/// and returns its gradient with respect to `x`. `out` holds the layer's pre-activations.
pub(crate) fn softplus_layer_backward(
    out: &[f64],
    upstream: &[f64],
    x: &[f64],
    w2: &[f64],
    g_w2: &mut [f64],
    g_b2: &mut [f64],
) -> Vec<f64> {
    let h = x.len();
    let mut g_x = vec![0.0; h];
    for (k, (&a, &u)) in out.iter().zip(upstream).enumerate() {
        // δ₂ = u ⊙ softplus'(a₂).
        let delta = u * sigmoid(a);
        g_b2[k] += delta;
        let (g_row, w_row) = (&mut g_w2[k * h..(k + 1) * h], &w2[k * h..(k + 1) * h]);
        for i in 0..h {
            g_row[i] += delta * x[i];
            g_x[i] += delta * w_row[i];
        }
    }
    g_x
}

/// `ln(1 + eᵃ)`, stable for large `|a|`.
#[must_use]
pub fn softplus(a: f64) -> f64 {
    a.max(0.0) + (-a.abs()).exp().ln_1p()
}

pub(crate) fn sigmoid(a: f64) -> f64 {
    if a >= 0.0 {
        1.0 / (1.0 + (-a).exp())
    } else {
        let e = a.exp();
        e / (1.0 + e)
    }
}

impl Mlp {
    /// A network with Glorot-uniform weights and zero biases from `seed`.
    #[must_use]
    pub fn new(inputs: usize, hidden: usize, outputs: usize, seed: u64) -> Self {
        Self {
            inputs,
            hidden,
            outputs,
            theta: glorot(inputs, hidden, outputs, seed),
        }
    }

    /// Inputs `d`.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Hidden units `h`.
    #[must_use]
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// Outputs `o`.
    #[must_use]
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    fn split(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        let (d, h, o) = (self.inputs, self.hidden, self.outputs);
        let (w1, rest) = self.theta.split_at(h * d);
        let (b1, rest) = rest.split_at(h);
        let (w2, b2) = rest.split_at(o * h);
        (w1, b1, w2, &b2[..o])
    }

    /// Hidden pre-activations and output pre-activations.
    fn forward(&self, z: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (w1, b1, w2, b2) = self.split();
        let (d, h) = (self.inputs, self.hidden);
        let pre: Vec<f64> = (0..h)
            .map(|i| {
                b1[i]
                    + w1[i * d..(i + 1) * d]
                        .iter()
                        .zip(z)
                        .map(|(w, x)| w * x)
                        .sum::<f64>()
            })
            .collect();
        let out: Vec<f64> = (0..self.outputs)
            .map(|k| {
                b2[k]
                    + w2[k * h..(k + 1) * h]
                        .iter()
                        .zip(&pre)
                        .map(|(w, &p)| w * p.max(0.0))
                        .sum::<f64>()
            })
            .collect();
        (pre, out)
    }
}

impl Predictor for Mlp {
    fn check_input(&self, z: &[f64]) -> Result<()> {
        if z.len() != self.inputs {
            return Err(LearnError::Data(format!(
                "an input of {} numbers for a network of {} inputs",
                z.len(),
                self.inputs
            )));
        }
        finite_input(z)
    }

    fn predict(&self, z: &[f64]) -> Vec<f64> {
        self.forward(z).1.into_iter().map(softplus).collect()
    }

    fn accumulate_gradient(&self, z: &[f64], upstream: &[f64], grad: &mut [f64]) {
        let (d, h, o) = (self.inputs, self.hidden, self.outputs);
        let (pre, out) = self.forward(z);
        let (_, _, w2, _) = self.split();
        let (g_w1, rest) = grad.split_at_mut(h * d);
        let (g_b1, rest) = rest.split_at_mut(h);
        let (g_w2, g_b2) = rest.split_at_mut(o * h);
        let hidden: Vec<f64> = pre.iter().map(|&a| a.max(0.0)).collect();
        let delta1 = softplus_layer_backward(&out, upstream, &hidden, w2, g_w2, g_b2);
        for i in 0..h {
            if pre[i] <= 0.0 {
                continue;
            }
            g_b1[i] += delta1[i];
            for j in 0..d {
                g_w1[i * d + j] += delta1[i] * z[j];
            }
        }
    }

    fn params(&self) -> &[f64] {
        &self.theta
    }

    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.theta
    }
}

/// Adam (Kingma & Ba 2015) on a flat parameter vector.
#[derive(Debug, Clone)]
pub struct Adam {
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl Adam {
    /// Adam with the usual β₁ = 0.9, β₂ = 0.999, ε = 1e-8.
    #[must_use]
    pub fn new(n_params: usize, lr: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            m: vec![0.0; n_params],
            v: vec![0.0; n_params],
            t: 0,
        }
    }

    /// Its step size.
    #[must_use]
    pub fn lr(&self) -> f64 {
        self.lr
    }

    /// One descent step on `params` along `grad`.
    pub fn step(&mut self, params: &mut [f64], grad: &[f64]) {
        self.t += 1;
        let c1 = 1.0 - self.beta1.powi(self.t);
        let c2 = 1.0 - self.beta2.powi(self.t);
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grad)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            *m = self.beta1 * *m + (1.0 - self.beta1) * g;
            *v = self.beta2 * *v + (1.0 - self.beta2) * g * g;
            *p -= self.lr * (*m / c1) / ((*v / c2).sqrt() + self.eps);
        }
    }
}

/// Per-feature standardisation `(z − mean) / sd`, fitted on training contexts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Standardizer {
    mean: Vec<f64>,
    sd: Vec<f64>,
}

impl Standardizer {
    /// Fits means and standard deviations; `rows` must be nonempty and of equal length.
    #[must_use]
    pub fn fit(rows: &[Vec<f64>]) -> Self {
        let d = rows.first().map_or(0, Vec::len);
        let n = rows.len().max(1) as f64;
        let mean: Vec<f64> = (0..d)
            .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n)
            .collect();
        let sd = (0..d)
            .map(|j| {
                let var = rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n;
                if var > 1e-24 { var.sqrt() } else { 1.0 }
            })
            .collect();
        Self { mean, sd }
    }

    /// Means, one per feature.
    #[must_use]
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Standard deviations, one per feature (1 where a feature is constant).
    #[must_use]
    pub fn sd(&self) -> &[f64] {
        &self.sd
    }

    /// Standardises one row.
    #[must_use]
    pub fn apply(&self, z: &[f64]) -> Vec<f64> {
        z.iter()
            .zip(&self.mean)
            .zip(&self.sd)
            .map(|((x, m), s)| (x - m) / s)
            .collect()
    }
}
