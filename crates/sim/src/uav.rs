//! UAVs: task circles, the context of a scenario, wind, and one UAV's flight to its landing.

use std::f64::consts::TAU;

use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal, Weibull};
use serde::{Deserialize, Serialize};

use crate::config::{EnergyModelKind, UavConfig};
use crate::energy::{EnergyModel, Polynomial, Sorbelli};
use crate::error::SimError;
use crate::road::{RoadNetwork, distance};
use crate::world::World;

/// A UAV's task circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Circle {
    /// Centre `[x, y]` (m).
    pub centre_m: [f64; 2],
    /// Radius (m).
    pub radius_m: f64,
}

/// A context's wind: per-leg speeds are Weibull(shape, scale), blowing toward `direction_rad`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wind {
    /// Weibull shape `a`.
    pub shape: f64,
    /// Weibull scale `b` (m/s).
    pub scale_mps: f64,
    /// Direction the wind blows toward, `ω_o` (rad).
    pub direction_rad: f64,
}

impl Wind {
    /// The per-leg speed distribution, `None` for invalid parameters (rejected by
    /// [`Context::validate`]). `rand_distr::Weibull::new` takes the scale first.
    fn speeds(&self) -> Option<Weibull<f64>> {
        Weibull::new(self.scale_mps, self.shape).ok()
    }
}

/// A point uniform in the intersection of the disc (`centre`, `r`) and the box `a` (which holds
/// `centre`), by rejection from the box's part of the disc's bounding square: each quadrant of
/// that part lies at least π/4 inside the disc, so a draw is accepted with probability ≥ π/4.
/// After 256 rejections (probability below 10⁻¹⁷⁰) the centre itself is returned.
fn uniform_in_disc_and_box<R: Rng + ?Sized>(
    rng: &mut R,
    centre: [f64; 2],
    r: f64,
    a: [f64; 4],
) -> [f64; 2] {
    let (x0, x1) = ((centre[0] - r).max(a[0]), (centre[0] + r).min(a[2]));
    let (y0, y1) = ((centre[1] - r).max(a[1]), (centre[1] + r).min(a[3]));
    for _ in 0..256 {
        let p = [uniform(rng, x0, x1), uniform(rng, y0, y1)];
        if distance(p, centre) <= r {
            return p;
        }
    }
    centre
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
    /// Draws a context: centres uniform in the world's area (or, with `uav.mission_radius_m`,
    /// uniform in the disc of that radius around a mission centre drawn uniformly in the area,
    /// clipped to the area), radii uniform in the configured range, wind shape and scale uniform in
    /// their ranges, direction uniform on [0, 2π).
    pub fn sample<R: Rng + ?Sized>(world: &World, rng: &mut R) -> Self {
        let (u, w) = (&world.config().uav, &world.config().wind);
        let a = world.area_m();
        let mission = u
            .mission_radius_m
            .map(|r| ([uniform(rng, a[0], a[2]), uniform(rng, a[1], a[3])], r));
        let circles = (0..u.n_uavs)
            .map(|_| Circle {
                centre_m: match mission {
                    None => [uniform(rng, a[0], a[2]), uniform(rng, a[1], a[3])],
                    Some((centre, r)) => uniform_in_disc_and_box(rng, centre, r, a),
                },
                radius_m: uniform(rng, u.radius_min_m, u.radius_max_m),
            })
            .collect();
        let wind = Wind {
            shape: uniform(rng, w.shape_min, w.shape_max),
            scale_mps: uniform(rng, w.scale_min_mps, w.scale_max_mps),
            direction_rad: rng.random_range(0.0..TAU),
        };
        Self {
            circles,
            wind,
            mission_centre_m: mission.map(|m| m.0),
        }
    }

    /// Checks the context's numbers (for contexts built by hand or read from files).
    ///
    /// # Errors
    /// [`SimError::Config`](crate::SimError::Config) naming the field.
    pub fn validate(&self) -> crate::Result<()> {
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
    /// §Experiments), in metres, m/s and radians (standardise before feeding a network).
    #[must_use]
    pub fn features(&self) -> Vec<f64> {
        let mut z: Vec<f64> = self
            .circles
            .iter()
            .flat_map(|c| [c.centre_m[0], c.centre_m[1], c.radius_m])
            .collect();
        z.extend([
            self.wind.shape,
            self.wind.scale_mps,
            self.wind.direction_rad,
        ]);
        z
    }
}

fn uniform<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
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

/// Longest flight simulated, in legs.
pub const MAX_LEGS: usize = 1_000_000;

/// The energy model of a config (the polynomial model's mass drawn per flight).
pub(crate) enum Model {
    Sorbelli(Sorbelli),
    Polynomial(Polynomial),
}

impl Model {
    pub(crate) fn new(kind: EnergyModelKind, payload_kg: f64) -> Self {
        match kind {
            EnergyModelKind::Sorbelli => Self::Sorbelli(Sorbelli {
                payload_kg,
                ..Sorbelli::default()
            }),
            EnergyModelKind::Polynomial => Self::Polynomial(Polynomial::default()),
        }
    }
}

/// Simulates one UAV: the task points are `task_points` angles drawn uniformly on [0, 2π) (equally
/// spaced from 0 if `random_angles` is off), visited
/// counter-clockwise from the first, repeatedly; each leg draws a wind speed. When the state of
/// charge reaches `soc_trigger` — at the exact point along the leg — the UAV flies straight to the
/// nearest road vertex in the same leg's wind, paying for it, and lands.
pub(crate) fn fly<R: Rng + ?Sized>(
    circle: &Circle,
    wind: &Wind,
    uav: &UavConfig,
    model: &Model,
    road: &RoadNetwork,
    rng: &mut R,
) -> crate::error::Result<Landing> {
    let mut angles: Vec<f64> = if uav.random_angles {
        (0..uav.task_points)
            .map(|_| rng.random_range(0.0..TAU))
            .collect()
    } else {
        (0..uav.task_points)
            .map(|i| TAU * i as f64 / uav.task_points as f64)
            .collect()
    };
    angles.sort_by(f64::total_cmp);
    let points: Vec<[f64; 2]> = angles
        .iter()
        .map(|&a| {
            [
                circle.centre_m[0] + circle.radius_m * a.cos(),
                circle.centre_m[1] + circle.radius_m * a.sin(),
            ]
        })
        .collect();
    let polynomial;
    let energy: &dyn EnergyModel = match model {
        Model::Sorbelli(m) => m,
        Model::Polynomial(m) => {
            let mass = Normal::new(Polynomial::MASS_MEAN_KG, Polynomial::MASS_SD_KG)
                .map(|n| n.sample(rng))
                .unwrap_or(Polynomial::MASS_MEAN_KG);
            polynomial = m.with_mass(mass);
            &polynomial
        }
    };
    let speeds = wind.speeds();
    let battery = energy.battery_j();
    let trigger = uav.soc_trigger * battery;
    let v = uav.speed_mps;
    let mut left = battery;
    let mut time = 0.0;
    let m = points.len();
    let lap_m: f64 = (0..m)
        .map(|i| distance(points[i], points[(i + 1) % m]))
        .sum();
    // A lap of zero length (every task point the same `f64`) never drains the battery: no flight
    // to simulate. The config's limits keep this from happening; a library caller may still ask.
    let legs = if lap_m > 0.0 { MAX_LEGS } else { 0 };
    for leg in 0..legs {
        let (p, q) = (points[leg % m], points[(leg + 1) % m]);
        let length = distance(p, q);
        let w = speeds.as_ref().map_or(0.0, |d| d.sample(rng));
        let heading = (q[1] - p[1]).atan2(q[0] - p[0]);
        let per_m = energy.energy_per_m_j(v, w, heading - wind.direction_rad);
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
        time += d / v;
        left = trigger;
        let (vertex, to_vertex) = road.nearest(at);
        let target = road.xy()[vertex];
        let cost = if to_vertex > 0.0 {
            let h = (target[1] - at[1]).atan2(target[0] - at[0]);
            energy.energy_per_m_j(v, w, h - wind.direction_rad).max(0.0) * to_vertex
        } else {
            0.0
        };
        if cost > left {
            return Ok(Landing {
                fate: Fate::Stranded,
                time_s: time,
                trigger_m: at,
                vertex: None,
                soc: left / battery,
                energy_used_j: battery - left,
                legs: leg + 1,
            });
        }
        left -= cost;
        time += to_vertex / v;
        return Ok(Landing {
            fate: Fate::Landed,
            time_s: time,
            trigger_m: at,
            vertex: Some(vertex),
            soc: left / battery,
            energy_used_j: battery - left,
            legs: leg + 1,
        });
    }
    Ok(Landing {
        fate: Fate::NeverTriggered,
        time_s: time,
        trigger_m: points[0],
        vertex: None,
        soc: left / battery,
        energy_used_j: battery - left,
        legs,
    })
}
