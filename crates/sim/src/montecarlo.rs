//! Monte Carlo rollouts of a context and the expected number of UAVs recharged by a selection.

use dol_streams::Purpose;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::config::RechargeMode;
use crate::error::Result;
use crate::uav::{Context, Fate, Landing, fly};
use crate::world::World;

/// The landings of `n_rollouts` independent rollouts of one context (rollout-major:
/// `landings[r * n_uavs + u]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Rollouts {
    /// Rollouts.
    pub n_rollouts: usize,
    /// UAVs per rollout.
    pub n_uavs: usize,
    /// The landings.
    pub landings: Vec<Landing>,
}

/// The random stream of rollout `rollout` of context `context_index` under `seed`: one ChaCha8
/// stream per (context, rollout) ([`dol_streams::rollout`]), so results do not depend on how
/// rollouts are spread over threads.
///
/// # Errors
/// [`SimError::Stream`](crate::SimError::Stream) past 2⁴⁰ contexts or 2²⁴ rollouts.
pub fn rollout_rng(seed: u64, context_index: u64, rollout: u64) -> Result<ChaCha8Rng> {
    let stream = dol_streams::rollout(context_index, rollout)?;
    Ok(Purpose::Rollouts.rng(seed, stream))
}

/// Runs `n_rollouts` rollouts of `context` in parallel (each: every UAV flies its circle with
/// fresh task angles and per-leg winds until it lands).
///
/// # Errors
/// [`SimError::Config`](crate::SimError::Config) for an invalid context.
pub fn simulate(
    world: &World,
    context: &Context,
    n_rollouts: usize,
    seed: u64,
    context_index: u64,
) -> Result<Rollouts> {
    context.validate()?;
    let landings = n_rollouts as u128 * context.circles.len() as u128;
    if landings > crate::config::limits::LANDINGS {
        return Err(crate::error::SimError::TooLarge {
            reason: format!(
                "{n_rollouts} rollouts of {} UAVs are {landings} landings, more than the {} one simulation may hold (about {:.1} GB)",
                context.circles.len(),
                crate::config::limits::LANDINGS,
                crate::config::limits::LANDINGS as f64 * 64e-9
            ),
        });
    }
    if n_rollouts as u64 > 1 << dol_streams::ROLLOUT_BITS {
        return Err(crate::error::SimError::TooLarge {
            reason: format!(
                "{n_rollouts} rollouts of one context: at most {} (each rollout has its own random stream, numbered in {} bits)",
                1u64 << dol_streams::ROLLOUT_BITS,
                dol_streams::ROLLOUT_BITS
            ),
        });
    }
    let model = world.model();
    let wind_unit = crate::uav::unit(&context.wind);
    // Each rollout writes its UAVs' landings into its own stretch of one buffer.
    let n_uavs = context.circles.len();
    let mut landings = vec![Landing::UNSET; n_rollouts * n_uavs];
    landings
        .par_chunks_mut(n_uavs.max(1))
        .enumerate()
        .try_for_each(|(r, out)| {
            let mut rng = rollout_rng(seed, context_index, r as u64)?;
            for (slot, c) in out.iter_mut().zip(&context.circles) {
                *slot = fly(
                    c,
                    &context.wind,
                    wind_unit,
                    &world.config().uav,
                    model,
                    world.road(),
                    &mut rng,
                )?;
            }
            Ok::<(), crate::error::SimError>(())
        })?;
    Ok(Rollouts {
        n_rollouts,
        n_uavs,
        landings,
    })
}

impl Rollouts {
    /// Fraction of landings with each fate: `(landed, stranded, never triggered)`.
    #[must_use]
    pub fn fate_fractions(&self) -> (f64, f64, f64) {
        let n = self.landings.len().max(1) as f64;
        let count = |f: Fate| self.landings.iter().filter(|l| l.fate == f).count() as f64 / n;
        (
            count(Fate::Landed),
            count(Fate::Stranded),
            count(Fate::NeverTriggered),
        )
    }

    /// Mean landing time over landed UAVs (s), `NaN` if none landed.
    #[must_use]
    pub fn mean_landing_time_s(&self) -> f64 {
        let landed: Vec<f64> = self
            .landings
            .iter()
            .filter(|l| l.fate == Fate::Landed)
            .map(|l| l.time_s)
            .collect();
        landed.iter().sum::<f64>() / landed.len() as f64
    }
}

/// For each tour, the set of landings (over all rollouts) it recharges, as a bitset: the expected
/// number of UAVs recharged by a selection is the size of the union of its tours' sets divided by
/// the number of rollouts. Built once per context (common random numbers across selections); a
/// selection then costs `|S| · ⌈landings / 64⌉` word operations.
#[derive(Debug, Clone)]
pub struct RechargeTable {
    n_rollouts: usize,
    n_landings: usize,
    words: usize,
    bits: Vec<u64>,
}

impl RechargeTable {
    /// Which landings each tour of `world` recharges, under `mode`: coverage (the landing vertex
    /// is on the tour) or timed (a UGV leaving the depot at t = 0 and looping its tour reaches the
    /// landing vertex within `max_wait_s` after the landing).
    #[must_use]
    pub fn new(world: &World, rollouts: &Rollouts, mode: RechargeMode, max_wait_s: f64) -> Self {
        let n_landings = rollouts.landings.len();
        let words = n_landings.div_ceil(64).max(1);
        let tours = world.tours();
        let mut bits = vec![0u64; tours.len() * words];
        // Per vertex, its visits `(tour, time of the visit along one loop)`, tour by tour in
        // order: a landing then looks at the few tours through its vertex instead of every tour.
        let mut visits: Vec<Vec<(u32, f64)>> = vec![Vec::new(); world.road().n_vertices()];
        for (t, tour) in tours.iter().enumerate() {
            for (&v, &time) in tour.path.iter().zip(&tour.times_s) {
                visits[v].push((t as u32, time));
            }
        }
        for (l, landing) in rollouts.landings.iter().enumerate() {
            let Some(v) = landing.vertex else { continue };
            let mut rest = visits[v].as_slice();
            while let Some(&(t, _)) = rest.first() {
                // This tour's visits of v.
                let same = rest.iter().take_while(|&&(u, _)| u == t).count();
                let (here, after) = rest.split_at(same);
                rest = after;
                let tour = &tours[t as usize];
                let hit = match mode {
                    RechargeMode::Coverage => true,
                    RechargeMode::Timed => here.iter().any(|&(_, tau)| {
                        let arrival = next_arrival(tau, tour.duration_s, landing.time_s);
                        arrival - landing.time_s <= max_wait_s
                    }),
                };
                if hit {
                    bits[t as usize * words + l / 64] |= 1 << (l % 64);
                }
            }
        }
        Self {
            n_rollouts: rollouts.n_rollouts,
            n_landings,
            words,
            bits,
        }
    }

    /// Number of tours.
    #[must_use]
    pub fn n_tours(&self) -> usize {
        self.bits.len() / self.words
    }

    /// Expected number of UAVs recharged by the tours `selection` (mean over rollouts).
    #[must_use]
    pub fn expected(&self, selection: &[usize]) -> f64 {
        let mut total = 0u64;
        for w in 0..self.words {
            let mut word = 0;
            for &t in selection {
                word |= self.bits[t * self.words + w];
            }
            total += u64::from(word.count_ones());
        }
        total as f64 / self.n_rollouts as f64
    }

    /// The landings (indices `r * n_uavs + u`) that tour `tour` recharges.
    #[must_use]
    pub fn landings_of(&self, tour: usize) -> Vec<u32> {
        let row = &self.bits[tour * self.words..(tour + 1) * self.words];
        let mut out = Vec::with_capacity(row.iter().map(|w| w.count_ones() as usize).sum());
        // The set bits of each word, lowest first (bits past `n_landings` are never set).
        for (k, &word) in row.iter().enumerate() {
            let mut rest = word;
            while rest != 0 {
                out.push((64 * k) as u32 + rest.trailing_zeros());
                rest &= rest - 1;
            }
        }
        out
    }

    /// Number of landings (rollouts × UAVs).
    #[must_use]
    pub fn n_landings(&self) -> usize {
        self.n_landings
    }

    /// Number of rollouts.
    #[must_use]
    pub fn n_rollouts(&self) -> usize {
        self.n_rollouts
    }
}

/// The first time ≥ `t` at which a UGV that passes a point at `tau + j · period` (j ≥ 0) is there.
#[must_use]
pub fn next_arrival(tau: f64, period: f64, t: f64) -> f64 {
    if t <= tau {
        return tau;
    }
    if period <= 0.0 {
        return f64::INFINITY;
    }
    let loops = ((t - tau) / period).ceil();
    tau + loops * period
}
