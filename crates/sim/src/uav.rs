//! UAVs: task circles, the context of a scenario, wind, and one UAV's flight to its landing.

use std::f64::consts::TAU;

use rand::distr::OpenClosed01;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal, Weibull};
use serde::{Deserialize, Serialize};

use crate::config::UavConfig;
use crate::energy::{EnergyModel, Model, Polynomial};
use crate::error::SimError;
use crate::road::{RoadNetwork, distance};

pub use dol_context::{Circle, Wind};

/// The per-leg speed distribution of `wind`, `None` for invalid parameters (rejected by
/// [`Context::validate`]). `rand_distr::Weibull::new` takes the scale first.
fn speeds(wind: &Wind) -> Option<Weibull<f64>> {
    Weibull::new(wind.scale_mps, wind.shape).ok()
}

/// The unit vector `(cos ω_o, sin ω_o)` of the direction `wind` blows toward.
pub(crate) fn unit(wind: &Wind) -> [f64; 2] {
    let (s, c) = wind.direction_rad.sin_cos();
    [c, s]
}

/// Per-leg wind speeds: Weibull(shape, scale) by its inverse CDF, `scale · (−ln u)^{1/shape}` for
/// `u` uniform on (0, 1], as `rand_distr::Weibull` draws it (the same uniform from the stream),
/// with the power written `exp(ln(−ln u) / shape)`: one `ln` and one `exp` in place of glibc's
/// `pow`, the simulator's costliest call per leg. The speeds agree with the crate's to a few ulps
/// (tested).
#[derive(Debug, Clone, Copy)]
struct LegWinds {
    scale: f64,
    inv_shape: f64,
}

impl LegWinds {
    /// `None` where [`speeds`] is `None`.
    fn new(wind: &Wind) -> Option<Self> {
        speeds(wind).map(|_| Self {
            scale: wind.scale_mps,
            inv_shape: 1.0 / wind.shape,
        })
    }

    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let u: f64 = rng.sample(OpenClosed01);
        self.scale * ((-u.ln()).ln() * self.inv_shape).exp()
    }
}

/// What can be observed of a scenario: the UAVs' task circles and the wind parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Context {
    /// One circle per UAV.
    pub circles: Vec<Circle>,
    /// The wind.
    pub wind: Wind,
    /// The mission centre the circles were drawn around (`uav.mission_radius_m`); not part of
    /// the context vector.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mission_centre_m: Option<[f64; 2]>,
}

impl Context {
    /// Checks the context's numbers (for contexts built by hand or read from files).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the field.
    pub fn validate(&self) -> crate::error::Result<()> {
        let bad = |field: String, reason: &str| Err(crate::error::config_err(&field, reason));
        if self.circles.is_empty() {
            return bad("context.circles".into(), "needs at least one UAV");
        }
        for (i, c) in self.circles.iter().enumerate() {
            if !(c.centre_m.iter().all(|v| v.is_finite())) {
                return bad(format!("context.circles[{i}].centre_m"), "must be finite");
            }
            if !(c.radius_m > 0.0 && c.radius_m.is_finite()) {
                return bad(
                    format!("context.circles[{i}].radius_m"),
                    "must be finite and > 0",
                );
            }
        }
        let w = &self.wind;
        if !(w.shape > 0.0 && w.shape.is_finite()) {
            return bad("context.wind.shape".into(), "must be finite and > 0");
        }
        if !(w.scale_mps > 0.0 && w.scale_mps.is_finite()) {
            return bad("context.wind.scale_mps".into(), "must be finite and > 0");
        }
        if !w.direction_rad.is_finite() {
            return bad("context.wind.direction_rad".into(), "must be finite");
        }
        Ok(())
    }

    /// The context vector `z = [C_x¹, C_y¹, r¹, …, C_xⁿ, C_yⁿ, rⁿ, a, b, ω_o]` (the paper's
    /// §Experiments; the layout is [`dol_context`]'s), in metres, m/s and radians (standardise
    /// before feeding a network).
    #[must_use]
    pub fn features(&self) -> Vec<f64> {
        dol_context::encode(&self.circles, self.wind)
    }
}

/// Sorts angles in `[0, 2π)` ascending. Up to 16 (the usual handful of task points) by odd–even
/// transposition, `n` rounds of compare-exchanges as `min`/`max` with no branch to mispredict
/// (the same order as `total_cmp` for these finite, non-negative values); more by the library sort.
fn sort_angles(angles: &mut [f64]) {
    let n = angles.len();
    if n > 16 {
        angles.sort_unstable_by(f64::total_cmp);
        return;
    }
    for round in 0..n {
        let mut i = round % 2;
        while i + 1 < n {
            let (a, b) = (angles[i], angles[i + 1]);
            angles[i] = a.min(b);
            angles[i + 1] = a.max(b);
            i += 2;
        }
    }
}

/// How a flight ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fate {
    /// Reached its recharging vertex and landed.
    Landed,
    /// Triggered, but could not reach the nearest vertex on its remaining energy.
    Stranded,
    /// Never reached the trigger within the flight limit (energy per metre ≤ 0).
    NeverTriggered,
}

/// Where and when a UAV came down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Landing {
    /// How the flight ended.
    pub fate: Fate,
    /// Time from the start of the mission to the landing (or to the trigger if stranded) (s).
    pub time_s: f64,
    /// Where the state of charge reached the trigger.
    pub trigger_m: [f64; 2],
    /// The landing vertex (the vertex nearest the trigger point), if reached.
    pub vertex: Option<usize>,
    /// State of charge at the landing (at the trigger if stranded).
    pub soc: f64,
    /// Energy used from the full battery to the landing (J).
    pub energy_used_j: f64,
    /// Task legs flown (the last one partly).
    pub legs: usize,
}

impl Landing {
    /// A slot's content before its flight is simulated.
    pub(crate) const UNSET: Self = Self {
        fate: Fate::NeverTriggered,
        time_s: 0.0,
        trigger_m: [0.0; 2],
        vertex: None,
        soc: 0.0,
        energy_used_j: 0.0,
        legs: 0,
    };

    /// A landing as data folders record it: its vertex (`None` where stranded) and time; the
    /// flight's other fields are zero. Enough to count recharges ([`RechargeTable`](crate::montecarlo::RechargeTable)).
    #[must_use]
    pub fn recorded(vertex: Option<usize>, time_s: f64) -> Self {
        Self {
            fate: if vertex.is_some() {
                Fate::Landed
            } else {
                Fate::Stranded
            },
            time_s,
            vertex,
            ..Self::UNSET
        }
    }
}

/// Longest flight simulated, in legs.
pub const MAX_LEGS: usize = 1_000_000;

/// Simulates one UAV: the task points are `task_points` angles drawn uniformly on [0, 2π) (equally
/// spaced from 0 if `random_angles` is off), visited
/// counter-clockwise from the first, repeatedly; each leg draws a wind speed. When the state of
/// charge reaches `soc_trigger` — at the exact point along the leg — the UAV flies straight to the
/// nearest road vertex in the same leg's wind, paying for it, and lands.
///
/// `wind_unit` is [`Wind::unit`] of `wind` (computed once per context by the caller).
#[inline]
pub(crate) fn fly<R: Rng + ?Sized>(
    circle: &Circle,
    wind: &Wind,
    wind_unit: [f64; 2],
    uav: &UavConfig,
    model: &Model,
    road: &RoadNetwork,
    rng: &mut R,
) -> crate::error::Result<Landing> {
    // The angles, on the stack for the usual handful of task points.
    const ON_STACK: usize = 32;
    let n_points = uav.task_points;
    let mut angles_stack = [0.0; ON_STACK];
    let mut angles_heap = Vec::new();
    let angles: &mut [f64] = if n_points <= ON_STACK {
        &mut angles_stack[..n_points]
    } else {
        angles_heap.resize(n_points, 0.0);
        &mut angles_heap
    };
    for (i, a) in angles.iter_mut().enumerate() {
        *a = if uav.random_angles {
            rng.random_range(0.0..TAU)
        } else {
            TAU * i as f64 / n_points as f64
        };
    }
    sort_angles(angles);
    let angles = &*angles;
    let sortie = Sortie {
        circle,
        wind,
        wind_unit,
    };
    match model {
        Model::Sorbelli(m) => flight(m, angles, &sortie, uav, road, rng),
        Model::Polynomial(m) => {
            let mass = Normal::new(Polynomial::MASS_MEAN_KG, Polynomial::MASS_SD_KG)
                .map(|n| n.sample(rng))
                .unwrap_or(Polynomial::MASS_MEAN_KG);
            let energy = m.with_mass(mass);
            flight(&energy, angles, &sortie, uav, road, rng)
        }
    }
}

/// One UAV's circle and the context's wind (with [`Wind::unit`], computed once per context).
struct Sortie<'a> {
    circle: &'a Circle,
    wind: &'a Wind,
    wind_unit: [f64; 2],
}

/// A lap's task points, each computed when the flight first reaches it (a flight often ends
/// within its first lap); on the stack up to 32 points.
struct TaskPoints<'a> {
    circle: &'a Circle,
    angles: &'a [f64],
    stack: [Option<[f64; 2]>; TaskPoints::ON_STACK],
    heap: Vec<Option<[f64; 2]>>,
}

impl<'a> TaskPoints<'a> {
    const ON_STACK: usize = 32;

    fn new(circle: &'a Circle, angles: &'a [f64]) -> Self {
        let heap = if angles.len() > Self::ON_STACK {
            vec![None; angles.len()]
        } else {
            Vec::new()
        };
        Self {
            circle,
            angles,
            stack: [None; Self::ON_STACK],
            heap,
        }
    }

    /// Task point `i`'s position.
    #[inline]
    fn get(&mut self, i: usize) -> [f64; 2] {
        let (circle, a) = (self.circle, self.angles[i]);
        let slot = if self.heap.is_empty() {
            &mut self.stack[i]
        } else {
            &mut self.heap[i]
        };
        *slot.get_or_insert_with(|| {
            [
                circle.centre_m[0] + circle.radius_m * a.cos(),
                circle.centre_m[1] + circle.radius_m * a.sin(),
            ]
        })
    }
}

/// A flight at the moment its charge reaches the trigger.
struct Triggered {
    at: [f64; 2],
    time_s: f64,
    left: f64,
    battery: f64,
    legs: usize,
}

impl Triggered {
    /// The flight from the trigger point to the nearest road vertex at `v` m/s, `per_m(d, l)`
    /// the energy per metre along direction `d` of length `l` (in the trigger leg's wind):
    /// landed there if the charge left covers it, stranded at the trigger point otherwise.
    #[inline]
    fn glide(self, road: &RoadNetwork, per_m: impl Fn([f64; 2], f64) -> f64, v: f64) -> Landing {
        let Self {
            at,
            time_s,
            left,
            battery,
            legs,
        } = self;
        let (vertex, to_vertex) = road.nearest(at);
        let target = road.xy()[vertex];
        let cost = if to_vertex > 0.0 {
            per_m([target[0] - at[0], target[1] - at[1]], to_vertex).max(0.0) * to_vertex
        } else {
            0.0
        };
        if cost > left {
            return Landing {
                fate: Fate::Stranded,
                time_s,
                trigger_m: at,
                vertex: None,
                soc: left / battery,
                energy_used_j: battery - left,
                legs,
            };
        }
        let left = left - cost;
        Landing {
            fate: Fate::Landed,
            time_s: time_s + to_vertex / v,
            trigger_m: at,
            vertex: Some(vertex),
            soc: left / battery,
            energy_used_j: battery - left,
            legs,
        }
    }
}

/// The flight of [`fly`] once its sorted task angles are drawn, for one energy model (a type
/// parameter, so that the model's power is inlined into the leg loop).
#[inline]
fn flight<E: EnergyModel, R: Rng + ?Sized>(
    energy: &E,
    angles: &[f64],
    sortie: &Sortie<'_>,
    uav: &UavConfig,
    road: &RoadNetwork,
    rng: &mut R,
) -> crate::error::Result<Landing> {
    let &Sortie {
        circle,
        wind,
        wind_unit,
    } = sortie;
    let mut points = TaskPoints::new(circle, angles);
    let mut point = |i: usize| points.get(i);
    let speeds = LegWinds::new(wind);
    let battery = energy.battery_j();
    let trigger = uav.soc_trigger * battery;
    let v = uav.speed_mps;
    let mut left = battery;
    let mut time = 0.0;
    let m = angles.len();
    // A lap of zero length (every task point the same `f64`) never drains the battery: no flight
    // to simulate. The config's limits keep this from happening; a library caller may still ask.
    // (A first leg of positive length settles it without computing the lap.)
    let first = distance(point(0), point(1 % m));
    let lap_m: f64 = if first > 0.0 {
        first
    } else {
        (0..m).map(|i| distance(point(i), point((i + 1) % m))).sum()
    };
    let legs = if lap_m > 0.0 { MAX_LEGS } else { 0 };
    // The wind's direction as a unit vector: a leg's relative angle comes from its direction
    // vector by a dot and a cross product, without `atan2` and `sin_cos`.
    let [wind_cos, wind_sin] = wind_unit;
    let relative = |d: [f64; 2], length: f64| {
        (
            (d[0] * wind_cos + d[1] * wind_sin) / length,
            (d[1] * wind_cos - d[0] * wind_sin) / length,
        )
    };
    for leg in 0..legs {
        let (p, q) = (point(leg % m), point((leg + 1) % m));
        let d = [q[0] - p[0], q[1] - p[1]];
        let length = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let w = speeds.as_ref().map_or(0.0, |d| d.sample(rng));
        // A zero-length leg costs nothing whatever its direction: any unit vector does.
        let (c, s) = if length > 0.0 {
            relative(d, length)
        } else {
            (1.0, 0.0)
        };
        let per_m = energy.energy_per_m_j_cs(v, w, c, s);
        if !(per_m.is_finite() && per_m > 0.0) {
            return Err(SimError::Physics(format!(
                "the energy model gives {per_m} J/m at {v} m/s in a {w:.3} m/s wind; check uav.speed_mps, energy.payload_kg and the wind ranges"
            )));
        }
        let need = per_m * length;
        if left - need > trigger {
            left -= need;
            time += length / v;
            continue;
        }
        // The trigger lies on this leg.
        let d = ((left - trigger) / per_m).clamp(0.0, length);
        let f = if length > 0.0 { d / length } else { 0.0 };
        let at = [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])];
        let end = Triggered {
            at,
            time_s: time + d / v,
            left: trigger,
            battery,
            legs: leg + 1,
        };
        return Ok(end.glide(
            road,
            |d, l| {
                let (c, s) = relative(d, l);
                energy.energy_per_m_j_cs(v, w, c, s)
            },
            v,
        ));
    }
    Ok(Landing {
        fate: Fate::NeverTriggered,
        time_s: time,
        trigger_m: point(0),
        vertex: None,
        soc: left / battery,
        energy_used_j: battery - left,
        legs,
    })
}

#[cfg(test)]
#[expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn leg_winds_are_the_crates_weibull_draws_to_a_few_ulps() {
        for (shape, scale) in [
            (0.5, 0.001),
            (1.0, 1.0),
            (2.0, 3.5),
            (7.3, 12.0),
            (20.0, 50.0),
        ] {
            let wind = Wind {
                shape,
                scale_mps: scale,
                direction_rad: 0.0,
            };
            let (ours, crate_) = (LegWinds::new(&wind).unwrap(), speeds(&wind).unwrap());
            let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
            let mut worst: f64 = 0.0;
            for _ in 0..20_000 {
                let (x, y) = (ours.sample(&mut a), crate_.sample(&mut b));
                let rel = if y == 0.0 { x.abs() } else { (x - y).abs() / y };
                worst = worst.max(rel);
            }
            // The same uniform each time (the streams stay in step), and the same value to a few
            // ulps: ln(−ln u)/k carries an absolute rounding of a few ulps of its size.
            assert!(worst < 1e-13, "shape {shape} scale {scale}: {worst:e}");
            assert_eq!(a.random::<u64>(), b.random::<u64>());
        }
    }

    #[test]
    fn the_angle_sort_is_the_library_sort() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for n in 0..=20 {
            for _ in 0..50 {
                let mut a: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..TAU)).collect();
                if n > 3 {
                    a[1] = a[3]; // a tie
                }
                let mut b = a.clone();
                sort_angles(&mut a);
                b.sort_by(f64::total_cmp);
                assert_eq!(a, b);
            }
        }
    }
}
