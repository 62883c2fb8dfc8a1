//! Where *and when* each UAV lands: a model of the landing time (a Gaussian per UAV from its
//! row), the landing events a timed family is made of (per vertex, intervals of time), and the
//! timed landing predictor: UAV `a` lands at vertex `v` in event `k` with probability
//! `p_a(v) · q_a(v, k)`, `p_a` the [`LandingModel`]'s place distribution and `q_a` the
//! Gaussian's mass over the event's interval, and `ŵ_(v,k) = Σ_a p_a(v) q_a(v, k)`.
//!
//! Place and time are taken as independent given the context (each UAV's time of landing is
//! mostly how long its battery lasts in its wind, whichever vertex it lands at); a timed
//! family's value is linear in these weights, so the prediction is the expected number of UAVs
//! recharged under the model, exactly.

use ndarray::Array2;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::landing::{LandingModel, PlaceModel, all_uav_rows, uav_rows};
use crate::mlp::{Adam, Mlp, Predictor, Standardizer};
use crate::spec::TrainConfig;

/// The landing events of a timed family: per road vertex, the cuts `0 = c₀ < c₁ < … < c_m = H`
/// of time (seconds) into intervals `[c_k, c_{k+1})`, on each of which every tour either serves
/// a UAV landing at that vertex or does not. Events are numbered vertex by vertex. A landing
/// before 0 counts in the first event, one at or after the horizon `H` in the last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Vec<f64>>", into = "Vec<Vec<f64>>")]
pub struct TimeEvents {
    cuts: Vec<Vec<f64>>,
    offsets: Vec<usize>,
}

impl TryFrom<Vec<Vec<f64>>> for TimeEvents {
    type Error = LearnError;
    fn try_from(cuts: Vec<Vec<f64>>) -> Result<Self> {
        Self::new(cuts)
    }
}

impl From<TimeEvents> for Vec<Vec<f64>> {
    fn from(e: TimeEvents) -> Self {
        e.cuts
    }
}

impl TimeEvents {
    /// Events from each vertex's cuts (at least two, finite, strictly increasing).
    ///
    /// # Errors
    /// Cuts that are not so, or no vertex.
    pub fn new(cuts: Vec<Vec<f64>>) -> Result<Self> {
        if cuts.is_empty() {
            return Err(LearnError::Data("landing events of no vertex".into()));
        }
        for (v, c) in cuts.iter().enumerate() {
            if c.len() < 2 || c.iter().any(|x| !x.is_finite()) || c.windows(2).any(|w| w[0] >= w[1])
            {
                return Err(LearnError::Data(format!(
                    "the landing events of vertex {v}: {} cuts, which must be at least two finite, strictly increasing times",
                    c.len()
                )));
            }
        }
        let mut offsets = Vec::with_capacity(cuts.len() + 1);
        offsets.push(0);
        for c in &cuts {
            offsets.push(offsets[offsets.len() - 1] + c.len() - 1);
        }
        Ok(Self { cuts, offsets })
    }

    /// Road vertices.
    #[must_use]
    pub fn n_vertices(&self) -> usize {
        self.cuts.len()
    }

    /// Events in all.
    #[must_use]
    pub fn n_events(&self) -> usize {
        self.offsets[self.cuts.len()]
    }

    /// The cuts of vertex `v`.
    #[must_use]
    pub fn cuts(&self, v: usize) -> &[f64] {
        &self.cuts[v]
    }

    /// The events of vertex `v`: their global indices.
    #[must_use]
    pub fn of_vertex(&self, v: usize) -> std::ops::Range<usize> {
        self.offsets[v]..self.offsets[v + 1]
    }

    /// The event of a landing at vertex `v` at `time_s`.
    #[must_use]
    pub fn event(&self, v: usize, time_s: f64) -> usize {
        let c = &self.cuts[v];
        // The interval [c_k, c_{k+1}) holding the time, clamped to the first and last.
        let k = c
            .partition_point(|&x| x <= time_s)
            .saturating_sub(1)
            .min(c.len() - 2);
        self.offsets[v] + k
    }
}

/// The standard normal distribution function, `Φ(x) = erfc(−x/√2)/2`.
fn phi(x: f64) -> f64 {
    0.5 * libm::erfc(-x * std::f64::consts::FRAC_1_SQRT_2)
}

/// The landing-time model: per UAV, a Gaussian `N(μ, σ²)` of the time it lands (seconds) from its
/// row (circle, wind), through a small network: `x̂ → relu → softplus (2)`, `μ = m · out₀ / ln 2`
/// and `σ = 1 s + s · out₁ / ln 2`, with `m` and `s` the training landings' mean and standard
/// deviation (so the untrained network predicts about them). Trained by the Gaussian negative
/// log-likelihood of the observed landing times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingTimeModel {
    standardizer: Standardizer,
    net: Mlp,
    mean_s: f64,
    scale_s: f64,
}

/// Every UAV's landing times in one context: per UAV, the times of the rollouts it landed in.
#[derive(Debug, Clone, PartialEq)]
pub struct LandingTimes {
    /// Per UAV, the landing times (seconds) of its landed rollouts.
    pub per_uav: Vec<Vec<f64>>,
    /// Rollouts (a UAV's landed share is `per_uav[a].len() / rollouts`).
    pub rollouts: usize,
}

impl LandingTimes {
    /// From every (rollout, UAV)'s landing time, rollout-major, `None` where it was stranded.
    ///
    /// # Errors
    /// No rollouts, a length that is not a multiple of `n_uavs`, or a time that is not finite.
    pub fn from_rollouts(times: &[Option<f64>], n_uavs: usize) -> Result<Self> {
        if n_uavs == 0 || times.is_empty() || !times.len().is_multiple_of(n_uavs) {
            return Err(LearnError::Data(format!(
                "{} landing times are not whole rollouts of {n_uavs} UAVs",
                times.len()
            )));
        }
        let mut per_uav = vec![Vec::new(); n_uavs];
        for (i, t) in times.iter().enumerate() {
            if let Some(t) = *t {
                if !t.is_finite() {
                    return Err(LearnError::Data(format!("landing time {t} is not finite")));
                }
                per_uav[i % n_uavs].push(t);
            }
        }
        Ok(Self {
            per_uav,
            rollouts: times.len() / n_uavs,
        })
    }
}

impl LandingTimeModel {
    /// An untrained model with `hidden` units from `seed`, its inputs standardised over every
    /// UAV of `contexts` (raw context vectors) and its scales from `times` (the same contexts'
    /// landings).
    ///
    /// # Errors
    /// Malformed contexts, no landing at all, or no hidden unit.
    pub fn new(
        contexts: &[&[f64]],
        times: &[LandingTimes],
        hidden: usize,
        seed: u64,
    ) -> Result<Self> {
        let rows = all_uav_rows(contexts)?;
        let all: Vec<f64> = times
            .iter()
            .flat_map(|t| t.per_uav.iter().flatten().copied())
            .collect();
        if rows.is_empty() || all.is_empty() || hidden == 0 {
            return Err(LearnError::Data(
                "the landing-time model needs contexts, landings and hidden units".into(),
            ));
        }
        let n = all.len() as f64;
        let mean = all.iter().sum::<f64>() / n;
        let sd = (all.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / n).sqrt();
        Ok(Self {
            standardizer: Standardizer::fit(&rows),
            net: Mlp::new(crate::landing::UAV_FEATURES, hidden, 2, seed),
            mean_s: mean.abs().max(1.0),
            scale_s: sd.max(1.0),
        })
    }

    /// `(μ, σ)` of the landing time of the UAV with `row` (seconds).
    #[must_use]
    pub fn gaussian(&self, row: &[f64]) -> (f64, f64) {
        let out = self.net.predict(&self.standardizer.apply(row));
        (
            self.mean_s * out[0] / std::f64::consts::LN_2,
            1.0 + self.scale_s * out[1] / std::f64::consts::LN_2,
        )
    }

    /// Checks a model read from a file.
    ///
    /// # Errors
    /// A description of the first fault.
    pub fn check(&self) -> Result<()> {
        if self.net.inputs() != crate::landing::UAV_FEATURES || self.net.outputs() != 2 {
            return Err(LearnError::Invalid(format!(
                "its network maps {} inputs to {} outputs, not a UAV's {} features to (μ, σ)",
                self.net.inputs(),
                self.net.outputs(),
                crate::landing::UAV_FEATURES
            )));
        }
        if !(self.mean_s.is_finite()
            && self.mean_s > 0.0
            && self.scale_s.is_finite()
            && self.scale_s > 0.0)
        {
            return Err(LearnError::Invalid(
                "its time scales must be positive and finite".into(),
            ));
        }
        crate::landing::check_uav_standardizer(&self.standardizer)
    }

    /// The mean over UAVs of `(1/R) Σ_landed −ln N(t; μ, σ)` (stranded rollouts add nothing),
    /// and with `grad` its gradient, scaled by `scale`, added to it.
    ///
    /// # Errors
    /// Times of another number of UAVs than `z` describes.
    pub fn nll(
        &self,
        z: &[f64],
        times: &LandingTimes,
        scale: f64,
        mut grad: Option<&mut [f64]>,
    ) -> Result<f64> {
        let rows = uav_rows(z)?;
        if rows.len() != times.per_uav.len() {
            return Err(LearnError::Data(format!(
                "landing times of {} UAVs for a context of {}",
                times.per_uav.len(),
                rows.len()
            )));
        }
        let r = times.rollouts.max(1) as f64;
        let mut total = 0.0;
        for (row, ts) in rows.iter().zip(&times.per_uav) {
            if ts.is_empty() {
                continue;
            }
            let x = self.standardizer.apply(row);
            let out = self.net.predict(&x);
            let mu = self.mean_s * out[0] / std::f64::consts::LN_2;
            let sigma = 1.0 + self.scale_s * out[1] / std::f64::consts::LN_2;
            let (mut l, mut d_mu, mut d_sigma) = (0.0, 0.0, 0.0);
            for &t in ts {
                let e = t - mu;
                l += sigma.ln() + 0.5 * (e / sigma).powi(2) + 0.5 * (std::f64::consts::TAU).ln();
                d_mu -= e / (sigma * sigma);
                d_sigma += 1.0 / sigma - e * e / (sigma * sigma * sigma);
            }
            let per_uav = 1.0 / (r * rows.len() as f64);
            total += l * per_uav;
            if let Some(g) = grad.as_deref_mut() {
                let up = [
                    scale * per_uav * d_mu * self.mean_s / std::f64::consts::LN_2,
                    scale * per_uav * d_sigma * self.scale_s / std::f64::consts::LN_2,
                ];
                self.net.accumulate_gradient(&x, &up, g);
            }
        }
        Ok(total)
    }

    /// Trains `self` by the negative log-likelihood of `train`'s landing times (Adam at
    /// `config.landing_lr`, `config.epochs` passes in batches of `config.batch` contexts in an
    /// order shuffled by the stream of `seed`), keeping the epoch of lowest validation likelihood loss
    /// (stopping after `config.patience` epochs without a better one). Returns the model and its
    /// validation loss.
    ///
    /// # Errors
    /// No data, or a diverging network.
    pub fn fit(
        mut self,
        train: &[(&[f64], &LandingTimes)],
        val: &[(&[f64], &LandingTimes)],
        config: &TrainConfig,
        seed: u64,
    ) -> Result<(Self, f64)> {
        if train.is_empty() || val.is_empty() {
            return Err(LearnError::Data(
                "the landing-time model needs training and validation contexts".into(),
            ));
        }
        let val_loss = |m: &Self| -> Result<f64> {
            let mut s = 0.0;
            for (z, t) in val {
                s += m.nll(z, t, 1.0, None)?;
            }
            Ok(s / val.len() as f64)
        };
        let mut adam = Adam::new(self.net.params().len(), config.landing_lr);
        let mut rng = dol_streams::Purpose::LandingTimeShuffle.rng(seed, 0);
        let mut order: Vec<usize> = (0..train.len()).collect();
        let (mut best, mut best_loss, mut since) = (self.clone(), val_loss(&self)?, 0);
        let mut grad = vec![0.0; self.net.params().len()];
        for epoch in 1..=config.epochs {
            order.shuffle(&mut rng);
            for (b, batch) in order.chunks(config.batch).enumerate() {
                grad.iter_mut().for_each(|g| *g = 0.0);
                let scale = 1.0 / batch.len() as f64;
                for &i in batch {
                    self.nll(train[i].0, train[i].1, scale, Some(&mut grad))?;
                }
                adam.step(self.net.params_mut(), &grad);
                if self.net.params().iter().any(|p| !p.is_finite()) {
                    return Err(LearnError::Diverged {
                        field: "landing_lr",
                        epoch,
                        batch: b,
                        lr: config.landing_lr,
                    });
                }
            }
            let loss = val_loss(&self)?;
            if loss < best_loss {
                (best, best_loss, since) = (self.clone(), loss, 0);
            } else {
                since += 1;
                if since >= config.patience {
                    break;
                }
            }
        }
        Ok((best, best_loss))
    }
}

/// Each UAV's mass of its landing-time Gaussian over each event of `events` (rows: the UAVs of
/// `z`; columns: the events).
fn event_masses(time: &LandingTimeModel, events: &TimeEvents, z: &[f64]) -> Array2<f64> {
    let rows = uav_rows(z).unwrap_or_default();
    let mut q = Array2::zeros((rows.len(), events.n_events()));
    let mut cdf = Vec::new();
    for (a, row) in rows.iter().enumerate() {
        let (mu, sigma) = time.gaussian(row);
        for v in 0..events.n_vertices() {
            let cuts = events.cuts(v);
            cdf.clear();
            cdf.push(0.0);
            cdf.extend(
                cuts[1..cuts.len() - 1]
                    .iter()
                    .map(|&c| phi((c - mu) / sigma)),
            );
            cdf.push(1.0);
            for (k, e) in events.of_vertex(v).enumerate() {
                q[[a, e]] = cdf[k + 1] - cdf[k];
            }
        }
    }
    q
}

/// `ŵ_e = Σ_a p_a(v_e) q_a(e)` over every event `e` of `events`, for the place distributions
/// `probs` and the time masses `q`.
fn event_weights(probs: &Array2<f64>, q: &Array2<f64>, events: &TimeEvents) -> Vec<f64> {
    let mut w = vec![0.0; events.n_events()];
    for (p, qa) in probs.rows().into_iter().zip(q.rows()) {
        for v in 0..events.n_vertices() {
            let pv = p[v];
            if pv == 0.0 {
                continue;
            }
            for e in events.of_vertex(v) {
                w[e] += pv * qa[e];
            }
        }
    }
    w
}

/// The timed prediction of `place` and `time` over `events`: the expected number of UAVs that
/// land at each event's vertex within its interval.
#[must_use]
pub fn timed_weights(
    place: &LandingModel,
    time: &LandingTimeModel,
    events: &TimeEvents,
    z: &[f64],
) -> Vec<f64> {
    event_weights(
        &place.distributions(z),
        &event_masses(time, events, z),
        events,
    )
}

/// The landing model deciding through a timed family: its place network (whose parameters are
/// this predictor's, so DOL fine-tunes where the UAVs land) and a fixed landing-time model.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedLanding {
    /// Where each UAV lands.
    pub place: LandingModel,
    /// When it lands (fixed here).
    pub time: LandingTimeModel,
    /// The events the prediction is over.
    pub events: TimeEvents,
}

impl TimedLanding {
    /// The place model, the time model and the events, checked against each other.
    ///
    /// # Errors
    /// Events over another number of vertices than the place model's.
    pub fn new(place: LandingModel, time: LandingTimeModel, events: TimeEvents) -> Result<Self> {
        if events.n_vertices() != place.n_vertices() {
            return Err(LearnError::Data(format!(
                "landing events over {} vertices for a landing model over {}",
                events.n_vertices(),
                place.n_vertices()
            )));
        }
        Ok(Self {
            place,
            time,
            events,
        })
    }

    fn backward(
        &self,
        z: &[f64],
        probs: &Array2<f64>,
        q: &Array2<f64>,
        upstream: &[f64],
        grad: &mut [f64],
    ) {
        // ∂(u · ŵ)/∂p_a(v) = Σ_{e of v} u_e q_a(e); stranded gets 0.
        let mut up = Array2::zeros(probs.raw_dim());
        for (a, qa) in q.rows().into_iter().enumerate() {
            for v in 0..self.events.n_vertices() {
                up[[a, v]] = self.events.of_vertex(v).map(|e| upstream[e] * qa[e]).sum();
            }
        }
        // The shapes agree by construction; an error here would be a bug, not bad input.
        let _ = self.place.accumulate_probability_gradient(z, &up, grad);
    }
}

impl Predictor for TimedLanding {
    fn check_input(&self, z: &[f64]) -> Result<()> {
        self.place.check_input(z)
    }

    fn predict(&self, z: &[f64]) -> Vec<f64> {
        timed_weights(&self.place, &self.time, &self.events, z)
    }

    fn accumulate_gradient(&self, z: &[f64], upstream: &[f64], grad: &mut [f64]) {
        let probs = self.place.distributions(z);
        let q = event_masses(&self.time, &self.events, z);
        self.backward(z, &probs, &q, upstream, grad);
    }

    fn chain<E>(
        &self,
        z: &[f64],
        upstream: impl FnOnce(&[f64]) -> std::result::Result<Vec<f64>, E>,
        grad: &mut [f64],
    ) -> std::result::Result<(), E> {
        let probs = self.place.distributions(z);
        let q = event_masses(&self.time, &self.events, z);
        let u = upstream(&event_weights(&probs, &q, &self.events))?;
        self.backward(z, &probs, &q, &u, grad);
        Ok(())
    }

    fn params(&self) -> &[f64] {
        self.place.params()
    }

    fn params_mut(&mut self) -> &mut [f64] {
        self.place.params_mut()
    }
}

impl PlaceModel for TimedLanding {
    fn place(&self) -> &LandingModel {
        &self.place
    }
}
