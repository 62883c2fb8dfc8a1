//! Per-example losses: the gradient `∂L/∂ŵ` that each trainer back-propagates through the network.
//!
//! The trainers differ only here; the loop around it ([`Trainer`](crate::Trainer)) is shared. Every
//! decision-focused loss may add `λ · ‖ŵ − w‖² / d` (`mse_weight`), the combined loss of the
//! decision-focused-learning literature.

use dol_streams::Purpose;
use dol_submod::{
    Baseline, Cardinality, GradSample, LinearObjective, Regularizer, Scratch, SmoothedGreedy,
    lazy_greedy, score_function,
};
use rand_distr::{Distribution, StandardNormal};

use crate::error::Result;
use crate::spec::{Example, GradientKind, LinearFamily, Method, TrainConfig};

thread_local! {
    /// [`Loss`]'s smoothed-greedy scratch and samples, one set per thread.
    static SAMPLER_BUFFERS: std::cell::RefCell<(Scratch, Vec<GradSample>)> =
        std::cell::RefCell::new((Scratch::new(), Vec::new()));
}

/// The per-example loss of one method: everything [`Loss::gradient`] needs besides `ŵ` and the
/// example.
pub struct Loss<'a, F> {
    family: &'a F,
    method: Method,
    constraint: Cardinality,
    sampler: SmoothedGreedy,
    samples: usize,
    seed: u64,
    gradient: GradientKind,
    exact_max_outcomes: usize,
    mse_weight: f64,
    sigma: f64,
}

impl<'a, F: LinearFamily> Loss<'a, F> {
    /// The loss of `method` for selections of at most `k` items of `family`, with the options of
    /// `config`, its random draws from the streams of `seed` ([`Purpose::Gradient`]), smoothing
    /// `epsilon` (the epoch's, under a schedule) and, for PFYL, the absolute perturbation scale
    /// `sigma`.
    ///
    /// # Errors
    /// A bad `k` or ε.
    pub fn new(
        family: &'a F,
        k: usize,
        method: Method,
        config: &TrainConfig,
        seed: u64,
        epsilon: f64,
        sigma: f64,
    ) -> Result<Self> {
        Ok(Self {
            family,
            method,
            constraint: Cardinality::new(family.n_items(), k)?,
            sampler: SmoothedGreedy::new(Regularizer::Entropy, epsilon)?,
            samples: config.samples,
            seed,
            gradient: config.gradient,
            exact_max_outcomes: config.exact_max_outcomes,
            mse_weight: config.mse_weight,
            sigma,
        })
    }

    /// `∂L/∂ŵ` at `w_hat` for `example`; random draws come from the ChaCha8 stream `stream` of the
    /// seed, so the result does not depend on which thread computes it.
    ///
    /// - two-stage: `L = ‖ŵ − w‖² / d`;
    /// - DOL and model-free DOL: `L = −E_{S ~ p(·; ŵ)}[Q(S)]` under the smoothed greedy, with
    ///   `Q(S) = w · φ(S)` (DOL) or the simulator's value (model-free); the gradient is the
    ///   score-function estimate over `samples` draws with the leave-one-out baseline, or exact
    ///   (by enumeration) when `gradient = "exact"` and the support has at most
    ///   `exact_max_outcomes` sequences;
    /// - PFYL (Berthet et al. 2020): the Fenchel–Young loss of the perturbed maximiser,
    ///   `F(ŵ) − ŵ·φ(S*(w))` with `F(θ) = E_Z[max_S (θ + σZ)₊·φ(S)]` (perturbed weights clamped at
    ///   zero, since the objective needs nonnegative weights), gradient
    ///   `E_Z[1{θ + σZ > 0} ⊙ φ(greedy((ŵ + σZ)₊))] − φ(greedy(w))` over `samples` draws;
    /// - SPO+ (Elmachtoub & Grigas 2022), for maximisation:
    ///   `max_S (2ŵ − w)₊·φ(S) − 2ŵ·φ(S*(w)) + w·φ(S*(w))`, subgradient
    ///   `2·1{2ŵ − w > 0} ⊙ φ(greedy((2ŵ − w)₊)) − 2 φ(greedy(w))`.
    ///
    /// Greedy stands in for every maximiser (`S*`), as the approximate oracle.
    ///
    /// # Errors
    /// Weights the family rejects.
    pub fn gradient(&self, w_hat: &[f64], example: &Example<'_>, stream: u64) -> Result<Vec<f64>> {
        let target = self.target(example)?;
        self.gradient_given(w_hat, example, &target, stream)
    }

    /// The decision PFYL and SPO+ compare against, `φ(greedy(w))` of the example's true weights
    /// (empty for the other methods). It is the same at every step: a trainer computes it once
    /// per example and passes it to [`gradient_given`](Self::gradient_given).
    ///
    /// # Errors
    /// Weights the family rejects.
    pub fn target(&self, example: &Example<'_>) -> Result<Vec<f64>> {
        match self.method {
            Method::Pfyl | Method::SpoPlus => self.decision_features(&example.w_true),
            Method::Dol | Method::ModelFree | Method::TwoStage => Ok(Vec::new()),
        }
    }

    /// [`gradient`](Self::gradient) with the example's [`target`](Self::target) already computed.
    ///
    /// # Errors
    /// Weights the family rejects.
    pub fn gradient_given(
        &self,
        w_hat: &[f64],
        example: &Example<'_>,
        target: &[f64],
        stream: u64,
    ) -> Result<Vec<f64>> {
        let mut g = match self.method {
            Method::TwoStage => return Ok(mse_gradient(w_hat, &example.w_true, 1.0)),
            Method::Dol | Method::ModelFree => self.smoothed_gradient(w_hat, example, stream)?,
            Method::Pfyl => self.pfyl_gradient(w_hat, target, stream)?,
            Method::SpoPlus => self.spo_plus_gradient(w_hat, example, target)?,
        };
        if self.mse_weight > 0.0 {
            for (gi, m) in g
                .iter_mut()
                .zip(mse_gradient(w_hat, &example.w_true, self.mse_weight))
            {
                *gi += m;
            }
        }
        Ok(g)
    }

    /// `−∇_ŵ E[Q(S)]` for DOL and model-free DOL.
    fn smoothed_gradient(
        &self,
        w_hat: &[f64],
        example: &Example<'_>,
        stream: u64,
    ) -> Result<Vec<f64>> {
        let objective = self.family.with_weights(w_hat)?;
        let q = |items: &[usize], phi: &[f64]| match self.method {
            Method::ModelFree => example.oracle.value(items),
            _ => dot(phi, &example.w_true),
        };
        if self.gradient == GradientKind::Exact
            && let Some(exact) = self.sampler.exact_expectation(
                &objective,
                &self.constraint,
                q,
                self.exact_max_outcomes,
            )?
        {
            return Ok(exact.gradient.iter().map(|v| -v).collect());
        }
        let mut rng = Purpose::Gradient.rng(self.seed, stream);
        // The sampler's buffers are the thread's, kept from call to call (the sampler resets what
        // it reads): at thousands of weights, fresh ones cost page faults at every example.
        SAMPLER_BUFFERS.with_borrow_mut(|(scratch, samples)| {
            samples.resize(self.samples, GradSample::default());
            self.sampler.sample_many_with_gradient(
                &objective,
                &self.constraint,
                &mut rng,
                scratch,
                samples,
            )?;
            let values: Vec<f64> = samples.iter().map(|s| q(&s.items, &s.features)).collect();
            let scores: Vec<&[f64]> = samples.iter().map(|s| s.grad_ln_prob.as_slice()).collect();
            let mut g = vec![0.0; w_hat.len()];
            score_function(&values, &scores, Baseline::LeaveOneOut, &mut g)?;
            Ok(g.iter().map(|v| -v).collect())
        })
    }

    /// `φ(greedy(w))`: the features of the decision under weights `w`.
    fn decision_features(&self, w: &[f64]) -> Result<Vec<f64>> {
        let objective = self.family.with_weights(w)?;
        let chosen = lazy_greedy(&objective, &self.constraint)?;
        Ok(objective.features(&chosen.items)?)
    }

    fn pfyl_gradient(&self, w_hat: &[f64], target: &[f64], stream: u64) -> Result<Vec<f64>> {
        let mut rng = Purpose::Gradient.rng(self.seed, stream);
        let mut g: Vec<f64> = target.iter().map(|v| -v).collect();
        let scale = 1.0 / self.samples as f64;
        let mut perturbed = vec![0.0; w_hat.len()];
        for _ in 0..self.samples {
            for (p, &w) in perturbed.iter_mut().zip(w_hat) {
                let z: f64 = StandardNormal.sample(&mut rng);
                *p = (w + self.sigma * z).max(0.0);
            }
            let features = self.decision_features(&perturbed)?;
            for ((gi, f), &p) in g.iter_mut().zip(features).zip(&perturbed) {
                // Through the clamp: no gradient where the perturbed weight was cut to zero.
                if p > 0.0 {
                    *gi += scale * f;
                }
            }
        }
        Ok(g)
    }

    fn spo_plus_gradient(
        &self,
        w_hat: &[f64],
        example: &Example<'_>,
        target: &[f64],
    ) -> Result<Vec<f64>> {
        let shifted: Vec<f64> = w_hat
            .iter()
            .zip(&example.w_true)
            .map(|(&a, &b)| (2.0 * a - b).max(0.0))
            .collect();
        Ok(self
            .decision_features(&shifted)?
            .iter()
            .zip(target)
            .zip(&shifted)
            // Through the clamp: no gradient where 2ŵ − w was cut to zero.
            .map(|((a, b), &s)| 2.0 * if s > 0.0 { *a } else { 0.0 } - 2.0 * b)
            .collect())
    }
}

/// `∂(λ ‖ŵ − w‖² / d)/∂ŵ = 2λ(ŵ − w)/d`.
fn mse_gradient(w_hat: &[f64], w: &[f64], lambda: f64) -> Vec<f64> {
    let d = w_hat.len() as f64;
    w_hat
        .iter()
        .zip(w)
        .map(|(a, b)| lambda * (2.0 * (a - b) / d))
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
