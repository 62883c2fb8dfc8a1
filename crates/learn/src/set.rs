//! A permutation-invariant set encoder for any family's weights: one network applied to each
//! UAV's row (its circle and the wind, the direction as cos/sin), mean-pooled over the UAVs, then
//! an output layer with a softplus. The same weights whatever the order of the UAVs, for any
//! number of them; a drop-in [`Predictor`] for every trainer, beside the flat [`Mlp`] on `z`.
//!
//! [`Mlp`]: crate::Mlp

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::landing::{UAV_FEATURES, all_uav_rows, check_uav_standardizer, uav_rows};
use crate::mlp::{Mlp, Predictor, Standardizer, softplus, softplus_layer_backward};

/// `ŵ = softplus(W₂ mean_a relu(W₁ x̂_a + b₁) + b₂)` over the UAVs `a` of a context (`x̂_a` the
/// UAV's [`uav_rows`] standardised). Parameters `[W₁ (h×7), b₁ (h), W₂ (o×h), b₂ (o)]`. It takes
/// the raw (unstandardised) context vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetEncoder {
    standardizer: Standardizer,
    hidden: usize,
    outputs: usize,
    theta: Vec<f64>,
}

impl SetEncoder {
    /// An encoder with `hidden` units and `outputs` weights, Glorot-uniform weights and zero
    /// biases from `seed`, its inputs standardised over every UAV of `contexts` (raw vectors).
    ///
    /// # Errors
    /// A malformed context vector, no contexts, or zero units or outputs.
    pub fn new(contexts: &[&[f64]], hidden: usize, outputs: usize, seed: u64) -> Result<Self> {
        let rows = all_uav_rows(contexts)?;
        if rows.is_empty() || hidden == 0 || outputs == 0 {
            return Err(LearnError::Data(
                "the set encoder needs contexts, hidden units and outputs".into(),
            ));
        }
        let (d, h, o) = (UAV_FEATURES, hidden, outputs);
        let theta = crate::mlp::glorot(d, h, o, seed);
        Ok(Self {
            standardizer: Standardizer::fit(&rows),
            hidden,
            outputs,
            theta,
        })
    }

    /// Outputs (the family's parameters).
    #[must_use]
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Checks an encoder read from a file: its parameter count and finiteness, its standardiser.
    ///
    /// # Errors
    /// A description of the first fault.
    pub fn check(&self) -> Result<()> {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.outputs);
        let expected = h
            .checked_mul(d + 1)
            .and_then(|a| o.checked_mul(h + 1).and_then(|b| a.checked_add(b)));
        if h == 0 || o == 0 || expected != Some(self.theta.len()) {
            return Err(LearnError::Invalid(format!(
                "theta has {} entries; {h} hidden units and {o} outputs need h·8 + o·(h+1)",
                self.theta.len()
            )));
        }
        if let Some(i) = self.theta.iter().position(|v| !v.is_finite()) {
            return Err(LearnError::Invalid(format!("theta[{i}] is not finite")));
        }
        check_uav_standardizer(&self.standardizer)
    }

    fn split(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.outputs);
        let (w1, rest) = self.theta.split_at(h * d);
        let (b1, rest) = rest.split_at(h);
        let (w2, b2) = rest.split_at(o * h);
        (w1, b1, w2, &b2[..o])
    }

    /// The forward pass over a raw context vector.
    fn forward(&self, z: &[f64]) -> Forward {
        let (w1, b1, w2, b2) = self.split();
        let (d, h) = (UAV_FEATURES, self.hidden);
        let rows: Vec<Vec<f64>> = uav_rows(z)
            .unwrap_or_default()
            .iter()
            .map(|r| self.standardizer.apply(r))
            .collect();
        let n = rows.len().max(1) as f64;
        let mut pooled = vec![0.0; h];
        let pre: Vec<Vec<f64>> = rows
            .iter()
            .map(|x| {
                let p: Vec<f64> = (0..h)
                    .map(|i| {
                        b1[i]
                            + w1[i * d..(i + 1) * d]
                                .iter()
                                .zip(x)
                                .map(|(w, v)| w * v)
                                .sum::<f64>()
                    })
                    .collect();
                for (q, v) in pooled.iter_mut().zip(&p) {
                    *q += v.max(0.0) / n;
                }
                p
            })
            .collect();
        let out = (0..self.outputs)
            .map(|k| {
                b2[k]
                    + w2[k * h..(k + 1) * h]
                        .iter()
                        .zip(&pooled)
                        .map(|(w, p)| w * p)
                        .sum::<f64>()
            })
            .collect();
        Forward {
            rows,
            pre,
            pooled,
            out,
        }
    }
}

/// A forward pass of the set encoder.
struct Forward {
    /// The standardised UAV rows.
    rows: Vec<Vec<f64>>,
    /// The hidden pre-activations per UAV.
    pre: Vec<Vec<f64>>,
    /// The mean of the hidden activations over the UAVs.
    pooled: Vec<f64>,
    /// The output pre-activations.
    out: Vec<f64>,
}

impl Predictor for SetEncoder {
    fn check_input(&self, z: &[f64]) -> Result<()> {
        crate::landing::check_context_input(z)
    }

    fn predict(&self, z: &[f64]) -> Vec<f64> {
        self.forward(z).out.into_iter().map(softplus).collect()
    }

    fn accumulate_gradient(&self, z: &[f64], upstream: &[f64], grad: &mut [f64]) {
        let (d, h, o) = (UAV_FEATURES, self.hidden, self.outputs);
        let Forward {
            rows,
            pre,
            pooled,
            out,
        } = self.forward(z);
        let (_, _, w2, _) = self.split();
        let (g_w1, rest) = grad.split_at_mut(h * d);
        let (g_b1, rest) = rest.split_at_mut(h);
        let (g_w2, g_b2) = rest.split_at_mut(o * h);
        let g_pooled = softplus_layer_backward(&out, upstream, &pooled, w2, g_w2, g_b2);
        let n = rows.len().max(1) as f64;
        for (x, p) in rows.iter().zip(&pre) {
            for i in 0..h {
                if p[i] <= 0.0 {
                    continue;
                }
                let g = g_pooled[i] / n;
                g_b1[i] += g;
                for j in 0..d {
                    g_w1[i * d + j] += g * x[j];
                }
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

/// The predictor of a row of the paper's family: the flat network on the standardised `z` (the
/// paper's) or the set encoder on the raw `z`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Network {
    /// The paper's one-hidden-layer network on `z` (standardised by its model).
    Mlp(Mlp),
    /// The permutation-invariant set encoder (standardising its own inputs).
    Set(SetEncoder),
}

impl Network {
    /// Outputs (the family's parameters).
    #[must_use]
    pub fn outputs(&self) -> usize {
        match self {
            Self::Mlp(m) => m.outputs(),
            Self::Set(s) => s.outputs(),
        }
    }

    /// The length of `z` it takes (`None`: any, the set encoder reads the UAVs one by one).
    #[must_use]
    pub fn inputs(&self) -> Option<usize> {
        match self {
            Self::Mlp(m) => Some(m.inputs()),
            Self::Set(_) => None,
        }
    }

    /// Checks a network read from a file (the flat network is checked as it is read).
    ///
    /// # Errors
    /// A description of the first fault.
    pub fn check(&self) -> Result<()> {
        match self {
            Self::Mlp(_) => Ok(()),
            Self::Set(s) => s.check(),
        }
    }

    /// Whether it reads the raw context vector (the set encoder) rather than a standardised one.
    #[must_use]
    pub fn takes_raw_z(&self) -> bool {
        matches!(self, Self::Set(_))
    }
}

impl Predictor for Network {
    fn check_input(&self, z: &[f64]) -> Result<()> {
        match self {
            Self::Mlp(m) => m.check_input(z),
            Self::Set(s) => s.check_input(z),
        }
    }

    fn predict(&self, z: &[f64]) -> Vec<f64> {
        match self {
            Self::Mlp(m) => m.predict(z),
            Self::Set(s) => s.predict(z),
        }
    }

    fn accumulate_gradient(&self, z: &[f64], upstream: &[f64], grad: &mut [f64]) {
        match self {
            Self::Mlp(m) => m.accumulate_gradient(z, upstream, grad),
            Self::Set(s) => s.accumulate_gradient(z, upstream, grad),
        }
    }

    fn params(&self) -> &[f64] {
        match self {
            Self::Mlp(m) => m.params(),
            Self::Set(s) => s.params(),
        }
    }

    fn params_mut(&mut self) -> &mut [f64] {
        match self {
            Self::Mlp(m) => m.params_mut(),
            Self::Set(s) => s.params_mut(),
        }
    }
}
