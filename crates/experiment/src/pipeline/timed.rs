//! The timed landing family: rendezvous in time. Under `recharge.mode = "timed"` a UGV leaves
//! the depot at t = 0 and loops its tour, and a UAV that lands at vertex `v` at time `s` is
//! recharged by the tour if the UGV passes `v` within `[s, s + max_wait_s]`. Whether a tour
//! serves `(v, s)` changes with `s` only at the times `a − max_wait_s` and `a` of its arrivals
//! `a` at `v`; between two such times of any tour through `v` it is fixed. So the events of
//! vertex `v` are the intervals between those times (up to a horizon; neighbours that every
//! tour serves alike merged), each tour covers the events it serves, and with a context's
//! expected landings per event as weights the family's value is the simulator's expected
//! number recharged, exactly, for every landing before the horizon.

use dol_learn::{LandingTimes, TimeEvents};
use dol_sim::{World, next_arrival};
use dol_submod::CoverageFamily;

use super::data::Prepared;
use crate::error::{ExperimentError, Result};

/// The most events one vertex may have (a guard on worlds whose tours are far shorter than
/// the wait and the horizon far longer than a mission; such a vertex has a few dozen).
pub const MAX_EVENTS_PER_VERTEX: usize = 100_000;

/// The horizon of a cell's events: one and a half times the latest landing of its training
/// contexts' fit rollouts (at least 1 s). Later landings fall in each vertex's last event.
#[must_use]
pub fn horizon_of(train: &[Prepared]) -> f64 {
    let latest = train
        .iter()
        .flat_map(|c| {
            c.landings
                .iter()
                .zip(&c.landing_times)
                .filter(|(v, _)| v.is_some())
                .map(|(_, &t)| t)
        })
        .fold(0.0f64, f64::max);
    (1.5 * latest).max(1.0)
}

/// Each tour's visits of each vertex: `visits[v]` lists `(tour, time of the visit along one
/// loop)`, tour by tour.
fn visits(world: &World) -> Vec<Vec<(usize, f64)>> {
    let mut visits = vec![Vec::new(); world.road().n_vertices()];
    for (t, tour) in world.tours().iter().enumerate() {
        for (&v, &time) in tour.path.iter().zip(&tour.times_s) {
            visits[v].push((t, time));
        }
    }
    visits
}

/// Whether tour `t` (period `period`, visits of the vertex at `taus`) serves a UAV landing at
/// the vertex at `s`: the simulator's rule ([`dol_sim::RechargeTable`]).
fn serves(taus: &[f64], period: f64, s: f64, wait: f64) -> bool {
    taus.iter()
        .any(|&tau| next_arrival(tau, period, s) - s <= wait)
}

/// The events of `world`'s vertices up to `horizon_s` under its `recharge.max_wait_s` (see the
/// module's description).
///
/// # Errors
/// A horizon that is not positive and finite, or a vertex with more than
/// [`MAX_EVENTS_PER_VERTEX`] events.
pub fn timed_events(world: &World, horizon_s: f64) -> Result<TimeEvents> {
    if !(horizon_s.is_finite() && horizon_s > 0.0) {
        return Err(ExperimentError::Data(format!(
            "the landing events' horizon {horizon_s} s must be positive and finite"
        )));
    }
    let wait = world.config().recharge.max_wait_s;
    let tours = world.tours();
    let mut cuts = Vec::with_capacity(world.road().n_vertices());
    for (v, here) in visits(world).iter().enumerate() {
        let mut c = vec![0.0, horizon_s];
        let mut by_tour: Vec<(usize, Vec<f64>)> = Vec::new();
        for &(t, tau) in here {
            match by_tour.last_mut() {
                Some((u, taus)) if *u == t => taus.push(tau),
                _ => by_tour.push((t, vec![tau])),
            }
            let period = tours[t].duration_s;
            // A tour that comes round within the wait serves the vertex at every time.
            if period > 0.0 && period <= wait {
                continue;
            }
            let mut a = tau;
            loop {
                for x in [a - wait, a] {
                    if x > 0.0 && x < horizon_s {
                        c.push(x);
                    }
                }
                if period <= 0.0 || a - wait >= horizon_s {
                    break;
                }
                a += period;
                if c.len() > 2 * MAX_EVENTS_PER_VERTEX {
                    return Err(ExperimentError::Data(format!(
                        "road vertex {v} has more than {MAX_EVENTS_PER_VERTEX} landing events before the horizon of {horizon_s} s; shorten the mission or lengthen recharge.max_wait_s"
                    )));
                }
            }
        }
        c.sort_by(f64::total_cmp);
        c.dedup();
        // Neighbouring intervals that every tour through v serves alike are one event.
        let pattern = |lo: f64, hi: f64| -> Vec<bool> {
            let mid = 0.5 * (lo + hi);
            by_tour
                .iter()
                .map(|(t, taus)| serves(taus, tours[*t].duration_s, mid, wait))
                .collect()
        };
        let mut kept = vec![c[0]];
        let mut last = pattern(c[0], c[1]);
        for w in c.windows(2).skip(1) {
            let p = pattern(w[0], w[1]);
            if p != last {
                kept.push(w[0]);
                last = p;
            }
        }
        kept.push(c[c.len() - 1]);
        if kept.len() - 1 > MAX_EVENTS_PER_VERTEX {
            return Err(ExperimentError::Data(format!(
                "road vertex {v} has {} landing events, more than {MAX_EVENTS_PER_VERTEX}",
                kept.len() - 1
            )));
        }
        cuts.push(kept);
    }
    Ok(TimeEvents::new(cuts)?)
}

/// The timed landing family of `world` over `events`: each tour covers the events it serves
/// (judged at each event's middle; the last event, which runs past the horizon, at the middle
/// of its part before it).
///
/// # Errors
/// Events of another number of vertices, or a world without tours.
pub fn timed_family(world: &World, events: &TimeEvents) -> Result<CoverageFamily> {
    let n = world.road().n_vertices();
    if events.n_vertices() != n {
        return Err(ExperimentError::Data(format!(
            "landing events over {} vertices for a world of {n}",
            events.n_vertices()
        )));
    }
    let wait = world.config().recharge.max_wait_s;
    let tours = world.tours();
    let mut covers: Vec<Vec<u32>> = vec![Vec::new(); tours.len()];
    for (v, here) in visits(world).iter().enumerate() {
        let cuts = events.cuts(v);
        let mut by_tour: Vec<(usize, Vec<f64>)> = Vec::new();
        for &(t, tau) in here {
            match by_tour.last_mut() {
                Some((u, taus)) if *u == t => taus.push(tau),
                _ => by_tour.push((t, vec![tau])),
            }
        }
        for (k, e) in events.of_vertex(v).enumerate() {
            let mid = 0.5 * (cuts[k] + cuts[k + 1]);
            for (t, taus) in &by_tour {
                if serves(taus, tours[*t].duration_s, mid, wait) {
                    covers[*t].push(e as u32);
                }
            }
        }
    }
    for c in &mut covers {
        c.sort_unstable();
    }
    Ok(CoverageFamily::new(covers, events.n_events())?)
}

/// A context's expected landings per event (its fit rollouts': each landing counts `1/R` at
/// the event of its vertex and time): the timed family's true weights.
///
/// # Errors
/// Landings and times of different lengths, or a vertex the events do not have.
pub fn timed_landing_weights(c: &Prepared, events: &TimeEvents, n_uavs: usize) -> Result<Vec<f64>> {
    if c.landings.len() != c.landing_times.len() || n_uavs == 0 || c.landings.is_empty() {
        return Err(ExperimentError::Data(format!(
            "{} landing vertices and {} landing times of {n_uavs} UAVs",
            c.landings.len(),
            c.landing_times.len()
        )));
    }
    let rollouts = (c.landings.len() / n_uavs) as f64;
    let mut w = vec![0.0; events.n_events()];
    for (v, &t) in c.landings.iter().zip(&c.landing_times) {
        if let Some(v) = *v {
            if v >= events.n_vertices() {
                return Err(ExperimentError::Data(format!(
                    "landing vertex {v} is not one of the {} vertices",
                    events.n_vertices()
                )));
            }
            w[events.event(v, t)] += 1.0 / rollouts;
        }
    }
    Ok(w)
}

/// A context's landing times per UAV (the landed ones), the landing-time model's data.
///
/// # Errors
/// Landings that are not whole rollouts of `n_uavs`.
pub fn landing_times_of(c: &Prepared, n_uavs: usize) -> Result<LandingTimes> {
    let times: Vec<Option<f64>> = c
        .landings
        .iter()
        .zip(&c.landing_times)
        .map(|(v, &t)| v.map(|_| t))
        .collect();
    Ok(LandingTimes::from_rollouts(&times, n_uavs)?)
}
