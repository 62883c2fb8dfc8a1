//! Per-example losses: the gradient `∂L/∂ŵ` that each trainer back-propagates through the network.
//!
//! The trainers differ only here; the loop around it ([`train`](crate::train())) is shared.

use dol_submod::{
    Baseline, Cardinality, GradSample, Regularizer, Scratch, SmoothedGreedy, score_function,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::train::{Example, LinearFamily, Method, TrainConfig};

/// The per-example loss of one method: everything [`Loss::gradient`] needs besides `ŵ` and the
/// example.
pub struct Loss<'a, F> {
    family: &'a F,
    method: Method,
    constraint: Cardinality,
    sampler: SmoothedGreedy,
    samples: usize,
    seed: u64,
}

impl<'a, F: LinearFamily> Loss<'a, F> {
    /// The loss of `method` for selections of at most `k` items of `family`, with the sampler
    /// options of `config`.
    ///
    /// # Errors
    /// A bad `k` or ε.
    pub fn new(family: &'a F, k: usize, method: Method, config: &TrainConfig) -> Result<Self> {
        Ok(Self {
            family,
            method,
            constraint: Cardinality::new(family.n_items(), k)?,
            sampler: SmoothedGreedy::new(Regularizer::Entropy, config.epsilon)?,
            samples: config.samples,
            seed: config.seed,
        })
    }

    /// `∂L/∂ŵ` at `w_hat` for `example`. Two-stage: `L = ‖ŵ − w‖² / d`. DOL and model-free DOL:
    /// `L = −E_{S ~ p(·; ŵ)}[Q(S)]`, estimated by the score function over `samples` smoothed-greedy
    /// draws with the leave-one-out baseline, the draws from the ChaCha8 stream `stream` of the
    /// seed (so the result does not depend on which thread computes it); `Q(S) = w_true · φ(S)`
    /// for DOL, the simulator's value for model-free DOL.
    ///
    /// # Errors
    /// Weights the family rejects.
    pub fn gradient(&self, w_hat: &[f64], example: &Example<'_>, stream: u64) -> Result<Vec<f64>> {
        match self.method {
            Method::TwoStage => {
                let d = w_hat.len() as f64;
                Ok(w_hat
                    .iter()
                    .zip(&example.w_true)
                    .map(|(a, b)| 2.0 * (a - b) / d)
                    .collect())
            }
            Method::Dol | Method::ModelFree => {
                let objective = self.family.objective(w_hat)?;
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
                rng.set_stream(stream);
                let mut samples = vec![GradSample::default(); self.samples];
                self.sampler.sample_many_with_gradient(
                    &objective,
                    &self.constraint,
                    &mut rng,
                    &mut Scratch::new(),
                    &mut samples,
                )?;
                let q: Vec<f64> = samples
                    .iter()
                    .map(|s| match self.method {
                        Method::ModelFree => example.oracle.value(&s.items),
                        _ => dot(&s.features, &example.w_true),
                    })
                    .collect();
                let scores: Vec<&[f64]> =
                    samples.iter().map(|s| s.grad_ln_prob.as_slice()).collect();
                let mut g = vec![0.0; w_hat.len()];
                score_function(&q, &scores, Baseline::LeaveOneOut, &mut g)?;
                Ok(g.iter().map(|v| -v).collect())
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
