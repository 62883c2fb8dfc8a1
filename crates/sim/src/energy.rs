//! UAV energy models behind one trait: Sorbelli et al. (2020) and the authors' polynomial model.

use std::f64::consts::PI;

use crate::config::EnergyModelKind;

/// Power drawn by a UAV flying at a ground speed in a wind, and its battery.
///
/// `relative_wind_rad` is the angle between the UAV's heading and the direction the wind blows
/// *toward*: 0 is a tailwind, π a headwind.
pub trait EnergyModel: Sync {
    /// Electrical power (W) at ground speed `speed_mps` in a wind of `wind_mps`, the relative
    /// angle given by its cosine and sine (the simulator has them from the leg's direction
    /// vector, without an angle).
    fn power_w_cs(&self, speed_mps: f64, wind_mps: f64, cos_rel: f64, sin_rel: f64) -> f64;

    /// Usable battery energy (J).
    fn battery_j(&self) -> f64;

    /// Electrical power (W) at ground speed `speed_mps` in a wind of `wind_mps`.
    fn power_w(&self, speed_mps: f64, wind_mps: f64, relative_wind_rad: f64) -> f64 {
        let (s, c) = relative_wind_rad.sin_cos();
        self.power_w_cs(speed_mps, wind_mps, c, s)
    }

    /// Energy per metre travelled (J/m): `power / speed`.
    fn energy_per_m_j(&self, speed_mps: f64, wind_mps: f64, relative_wind_rad: f64) -> f64 {
        self.power_w(speed_mps, wind_mps, relative_wind_rad) / speed_mps
    }

    /// [`energy_per_m_j`](Self::energy_per_m_j) with the relative angle's cosine and sine.
    fn energy_per_m_j_cs(&self, speed_mps: f64, wind_mps: f64, cos_rel: f64, sin_rel: f64) -> f64 {
        self.power_w_cs(speed_mps, wind_mps, cos_rel, sin_rel) / speed_mps
    }
}

/// The multirotor model of Sorbelli, Corò, Das, Pinotti et al. (2020), "Energy-constrained
/// delivery of goods with drones under varying wind conditions" (IEEE T-ITS), as their code
/// computes it:
///
/// - airspeed `v_air = √((v − w cos θ)² + (w sin θ)²)`;
/// - drag `F_d = ½ ρ v_air² (C_body A_body + C_batt A_batt + C_pkg A_pkg)`;
/// - weight `W = (m_drone + m_batt + m_payload) g`, pitch `α = atan(F_d / W)`, thrust `T = W + F_d`;
/// - induced velocity `v_i`: the largest real root of
///   `v_i⁴ + 2 v sin α v_i³ + v² v_i² − (2T / (π n D² ρ))² = 0`;
/// - power `P = T (v sin α + v_i) / η`; hover `P = T^{3/2} / √(½ π n D² ρ) / η` with `T = W`.
///
/// Defaults: the octocopter of that paper (m_drone 7 kg, m_batt 10 kg, 8 rotors of 0.432 m,
/// η = 0.7, ρ = 1.2177 kg/m³), battery 10 kg × 540 kJ/kg × 0.5 depth of discharge = 2.7 MJ. The
/// package drag term is kept even at zero payload, as in that code.
#[derive(Debug, Clone, PartialEq)]
pub struct Sorbelli {
    /// Frame mass (kg).
    pub drone_kg: f64,
    /// Battery mass (kg).
    pub battery_kg: f64,
    /// Payload mass (kg).
    pub payload_kg: f64,
    /// Number of rotors.
    pub rotors: f64,
    /// Rotor diameter (m).
    pub rotor_diameter_m: f64,
    /// `C·A` of the body (m²).
    pub body_drag_m2: f64,
    /// `C·A` of the battery (m²).
    pub battery_drag_m2: f64,
    /// `C·A` of the package (m²).
    pub package_drag_m2: f64,
    /// Power efficiency η.
    pub efficiency: f64,
    /// Air density (kg/m³).
    pub air_density: f64,
    /// Gravity (m/s²).
    pub gravity: f64,
    /// Usable battery energy (J).
    pub battery_energy_j: f64,
}

impl Default for Sorbelli {
    fn default() -> Self {
        Self {
            drone_kg: 7.0,
            battery_kg: 10.0,
            payload_kg: 0.0,
            rotors: 8.0,
            rotor_diameter_m: 0.432,
            body_drag_m2: 1.49 * 0.224,
            battery_drag_m2: 1.0 * 0.015,
            package_drag_m2: 2.2 * 0.0929,
            efficiency: 0.7,
            air_density: 1.2177,
            gravity: 9.81,
            battery_energy_j: 10.0 * 540e3 * 0.5,
        }
    }
}

impl Sorbelli {
    fn weight_n(&self) -> f64 {
        (self.drone_kg + self.battery_kg + self.payload_kg) * self.gravity
    }

    fn disc(&self) -> f64 {
        PI * self.rotors * self.rotor_diameter_m.powi(2) * self.air_density
    }

    /// Hover power (W).
    #[must_use]
    pub fn hover_power_w(&self) -> f64 {
        self.weight_n().powf(1.5) / (0.5 * self.disc()).sqrt() / self.efficiency
    }
}

/// The largest real root of `x⁴ + a x³ + b x² − c` for `a, b ≥ 0`, `c > 0`: the polynomial is
/// increasing and convex on `x > 0` with one positive root, so Newton's method from any point
/// above the root decreases monotonically onto it. It starts from the root of the polynomial
/// without its `a x³` term, `x₀² = (√(b² + 4c) − b)/2` (written `2c/(√(b² + 4c) + b)`, without
/// cancellation), which lies above the root (the dropped term is `≥ 0` there) and, as `a` is small
/// in forward flight, close to it: two or three steps instead of six from `c^{1/4}`.
fn induced_velocity(a: f64, b: f64, c: f64) -> f64 {
    newton_root((2.0 * c / ((b * b + 4.0 * c).sqrt() + b)).sqrt(), a, b, c)
}

/// Newton's method for the positive root of `x⁴ + a x³ + b x² − c` from `x > 0`, until a step is
/// below `10⁻¹⁴ x`. From below the root the first step lands above it; from above it decreases
/// monotonically onto it (the polynomial is increasing and convex on `x > 0`).
fn newton_root(mut x: f64, a: f64, b: f64, c: f64) -> f64 {
    for _ in 0..100 {
        let f = ((x + a) * x + b) * x * x - c;
        let df = ((4.0 * x + 3.0 * a) * x + 2.0 * b) * x;
        if df <= 0.0 {
            break;
        }
        let step = f / df;
        x -= step;
        if step.abs() <= 1e-14 * x.abs().max(1e-300) {
            break;
        }
    }
    x
}

/// The terms of Sorbelli's power at one ground speed and squared airspeed.
struct FlightTerms {
    /// Thrust `T = W + F_d` (N).
    thrust: f64,
    /// `v sin α` (m/s).
    vs: f64,
    /// The induced velocity's quartic `x⁴ + a x³ + b x² − c`.
    a: f64,
    b: f64,
    c: f64,
}

/// The constants of Sorbelli's power, computed once per model.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Constants {
    /// `F_d / v_air² = ½ ρ Σ C A`.
    drag_per_sq: f64,
    /// `W` and `1/W`.
    weight: f64,
    inv_weight: f64,
    /// `2 / (π n D² ρ)`.
    two_over_disc: f64,
    /// `1/η`.
    inv_efficiency: f64,
}

impl Sorbelli {
    fn constants(&self) -> Constants {
        let weight = self.weight_n();
        Constants {
            drag_per_sq: 0.5
                * self.air_density
                * (self.body_drag_m2 + self.battery_drag_m2 + self.package_drag_m2),
            weight,
            inv_weight: 1.0 / weight,
            two_over_disc: 2.0 / self.disc(),
            inv_efficiency: 1.0 / self.efficiency,
        }
    }
}

impl Constants {
    /// The terms at ground speed `v` and squared airspeed `v_air_sq`.
    fn flight_terms(&self, v: f64, v_air_sq: f64) -> FlightTerms {
        let drag = self.drag_per_sq * v_air_sq;
        // α = atan(F_d / W), so sin α = t / √(1 + t²) with t = F_d / W: no trigonometry.
        let t = drag * self.inv_weight;
        let thrust = self.weight + drag;
        let vs = v * t / (1.0 + t * t).sqrt();
        let k = thrust * self.two_over_disc;
        FlightTerms {
            thrust,
            vs,
            a: 2.0 * vs,
            b: v * v,
            c: k * k,
        }
    }

    /// The power from the terms and the induced velocity.
    fn power_from(&self, terms: &FlightTerms, induced: f64) -> f64 {
        terms.thrust * (terms.vs + induced) * self.inv_efficiency
    }
}

/// The squared airspeed `(v − w cos θ)² + (w sin θ)²`.
fn airspeed_sq(v: f64, w: f64, cos_rel: f64, sin_rel: f64) -> f64 {
    (v - w * cos_rel).powi(2) + (w * sin_rel).powi(2)
}

impl EnergyModel for Sorbelli {
    fn power_w_cs(&self, speed_mps: f64, wind_mps: f64, c: f64, s: f64) -> f64 {
        let k = self.constants();
        let terms = k.flight_terms(speed_mps, airspeed_sq(speed_mps, wind_mps, c, s));
        k.power_from(&terms, induced_velocity(terms.a, terms.b, terms.c))
    }

    fn battery_j(&self) -> f64 {
        self.battery_energy_j
    }
}

/// [`Sorbelli`] at one ground speed (the simulator's UAVs fly at one), with the induced velocity
/// tabulated over the squared airspeed: the power depends on the wind only through `s = v_air²`,
/// so a table of the quartic's root `x(s)` and its slope on `[0, (v + 50 m/s)²]` (4097 points,
/// cubic Hermite interpolation) gives Newton's method a start so close to the root that its first
/// step is usually below the `10⁻¹⁴` criterion: one step instead of five or six. Airspeeds beyond
/// the table (a wind draw above 50 m/s) and other ground speeds start as [`Sorbelli`] does. The
/// stopping rule is Newton's own, so a poor start costs steps, never accuracy: agrees with
/// [`Sorbelli`] within `10⁻¹³` relative (tested).
#[derive(Debug, Clone, PartialEq)]
pub struct SorbelliAtSpeed {
    model: Sorbelli,
    constants: Constants,
    speed_mps: f64,
    /// The root and `h · dx/ds` at `s = i h`, `h = 1 / inv_step`.
    nodes: Vec<[f64; 2]>,
    inv_step: f64,
}

impl SorbelliAtSpeed {
    /// Points of the table.
    const POINTS: usize = 4097;

    /// The table for `model` at ground speed `speed_mps`.
    #[must_use]
    pub fn new(model: Sorbelli, speed_mps: f64) -> Self {
        let v = speed_mps;
        let top = (v + 50.0).powi(2);
        let step = top / (Self::POINTS - 1) as f64;
        // d/ds of the quartic's coefficients: with F_d = q s, t = F_d / W and k = 2 (W + F_d) / D,
        // a = 2 v t / √(1 + t²) gives a' = 2 v (q / W) (1 + t²)^{−3/2}, and c = k² gives
        // c' = 2 k (2 q / D).
        let constants = model.constants();
        let q = constants.drag_per_sq;
        let (weight, disc) = (model.weight_n(), model.disc());
        let nodes = (0..Self::POINTS)
            .map(|i| {
                let s = i as f64 * step;
                let terms = constants.flight_terms(v, s);
                let x = induced_velocity(terms.a, terms.b, terms.c);
                let t = q * s / weight;
                let da = 2.0 * v * (q / weight) * (1.0 + t * t).powf(-1.5);
                let dc = 2.0 * (2.0 * (weight + q * s) / disc) * (2.0 * q / disc);
                let df_dx = ((4.0 * x + 3.0 * terms.a) * x + 2.0 * terms.b) * x;
                let dx_ds = (dc - da * x * x * x) / df_dx;
                [x, step * dx_ds]
            })
            .collect();
        Self {
            model,
            constants,
            speed_mps,
            nodes,
            inv_step: 1.0 / step,
        }
    }
}

impl EnergyModel for SorbelliAtSpeed {
    fn power_w_cs(&self, speed_mps: f64, wind_mps: f64, c: f64, s: f64) -> f64 {
        if speed_mps != self.speed_mps {
            return self.model.power_w_cs(speed_mps, wind_mps, c, s);
        }
        let v_air_sq = airspeed_sq(speed_mps, wind_mps, c, s);
        let terms = self.constants.flight_terms(speed_mps, v_air_sq);
        let at = v_air_sq * self.inv_step;
        let start = if at >= 0.0 && at < (Self::POINTS - 1) as f64 {
            // Cubic Hermite on [s_i, s_{i+1}] from the roots and slopes at both ends.
            let i = at as usize;
            let u = at - i as f64;
            let ([x0, d0], [x1, d1]) = (self.nodes[i], self.nodes[i + 1]);
            let (u2, u3) = (u * u, u * u * u);
            (2.0 * u3 - 3.0 * u2 + 1.0) * x0
                + (u3 - 2.0 * u2 + u) * d0
                + (3.0 * u2 - 2.0 * u3) * x1
                + (u3 - u2) * d1
        } else {
            (2.0 * terms.c / ((terms.b * terms.b + 4.0 * terms.c).sqrt() + terms.b)).sqrt()
        };
        self.constants
            .power_from(&terms, newton_root(start, terms.a, terms.b, terms.c))
    }

    fn battery_j(&self) -> f64 {
        self.model.battery_j()
    }
}

/// The empirical model of the authors' related code (GuangyaoSHI/rendezvous-with-CMDP):
/// `P(V, W) = b0 + b1 V + b2 V² + b3 V³ + b4 W + b5 V W` with `W` the mass (kg) and
/// `V = |v + U cos(heading − ω_o)|` for a wind of speed `U` blowing toward `ω_o` (so
/// `cos(relative angle)` here); battery 240 kJ. The mass is drawn per UAV from N(2.3, 0.05²) kg by
/// the caller ([`Polynomial::with_mass`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Polynomial {
    /// The coefficients `b0 … b5`.
    pub coefficients: [f64; 6],
    /// The UAV's mass (kg).
    pub mass_kg: f64,
    /// Usable battery energy (J).
    pub battery_energy_j: f64,
}

impl Default for Polynomial {
    fn default() -> Self {
        Self {
            coefficients: [
                -88.766_147_710_945_7,
                3.531_787_190_171_77,
                -0.420_567_520_590_965,
                0.042_752_186_668_390_7,
                107.473_389_967_445,
                -2.736_190_874_921_12,
            ],
            mass_kg: 2.3,
            battery_energy_j: 240e3,
        }
    }
}

impl Polynomial {
    /// Mean of the mass distribution (kg).
    pub const MASS_MEAN_KG: f64 = 2.3;
    /// Standard deviation of the mass distribution (kg).
    pub const MASS_SD_KG: f64 = 0.05;

    /// The same model for a UAV of another mass.
    #[must_use]
    pub fn with_mass(&self, mass_kg: f64) -> Self {
        Self {
            mass_kg,
            ..self.clone()
        }
    }
}

impl EnergyModel for Polynomial {
    fn power_w_cs(&self, speed_mps: f64, wind_mps: f64, cos_rel: f64, _sin_rel: f64) -> f64 {
        let b = &self.coefficients;
        let v = (speed_mps + wind_mps * cos_rel).abs();
        let w = self.mass_kg;
        b[0] + b[1] * v + b[2] * v * v + b[3] * v * v * v + b[4] * w + b[5] * v * w
    }

    fn battery_j(&self) -> f64 {
        self.battery_energy_j
    }
}

/// The energy model of a config (the polynomial model's mass drawn per flight; Sorbelli's
/// tabulated at the UAVs' speed).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Model {
    Sorbelli(SorbelliAtSpeed),
    Polynomial(Polynomial),
}

impl Model {
    pub(crate) fn new(kind: EnergyModelKind, payload_kg: f64, speed_mps: f64) -> Self {
        match kind {
            EnergyModelKind::Sorbelli => Self::Sorbelli(SorbelliAtSpeed::new(
                Sorbelli {
                    payload_kg,
                    ..Sorbelli::default()
                },
                speed_mps,
            )),
            EnergyModelKind::Polynomial => Self::Polynomial(Polynomial::default()),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::TAU;

    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn sorbelli_reference_values() {
        let m = Sorbelli::default();
        for (wind, theta, expected) in [
            (0.0, 0.0, 218.5),
            (5.0, 0.0, 145.5),
            (5.0, PI, 357.3),
            (10.0, PI, 567.7),
        ] {
            let e = m.energy_per_m_j(10.0, wind, theta);
            assert!(
                close(e, expected, 0.005),
                "wind {wind} θ {theta}: {e} J/m vs {expected}"
            );
        }
        assert!(
            close(m.hover_power_w(), 1821.0, 0.005),
            "{}",
            m.hover_power_w()
        );
    }

    #[test]
    fn sorbelli_energy_rises_with_headwind_and_falls_with_tailwind() {
        let m = Sorbelli::default();
        let calm = m.energy_per_m_j(10.0, 0.0, 0.0);
        let mut last_head = calm;
        let mut last_tail = calm;
        for w in [1.0, 2.0, 4.0, 6.0] {
            let head = m.energy_per_m_j(10.0, w, PI);
            let tail = m.energy_per_m_j(10.0, w, 0.0);
            assert!(head > last_head && tail < last_tail, "w = {w}");
            (last_head, last_tail) = (head, tail);
        }
    }

    /// Sorbelli's power as first written here: the angle's `sin_cos`, `α = atan(F_d/W)` and
    /// `sin α`, Newton from `c^{1/4}`.
    fn sorbelli_direct(m: &Sorbelli, v: f64, w: f64, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        let v_air_sq = (v - w * c).powi(2) + (w * s).powi(2);
        let drag = 0.5
            * m.air_density
            * v_air_sq
            * (m.body_drag_m2 + m.battery_drag_m2 + m.package_drag_m2);
        let weight = m.weight_n();
        let alpha = (drag / weight).atan();
        let thrust = weight + drag;
        let vs = v * alpha.sin();
        let k = 2.0 * thrust / m.disc();
        let (a, b, cc) = (2.0 * vs, v * v, k * k);
        let mut x = cc.powf(0.25);
        for _ in 0..100 {
            let f = ((x + a) * x + b) * x * x - cc;
            let df = ((4.0 * x + 3.0 * a) * x + 2.0 * b) * x;
            let step = f / df;
            x -= step;
            if step.abs() <= 1e-14 * x {
                break;
            }
        }
        thrust * (vs + x) / m.efficiency
    }

    #[test]
    fn sorbelli_agrees_with_the_direct_formula() {
        let mut worst: f64 = 0.0;
        for payload in [0.0, 2.0, 10.0, 100.0] {
            let m = Sorbelli {
                payload_kg: payload,
                ..Sorbelli::default()
            };
            for v in [0.1, 1.0, 5.0, 10.0, 20.0, 50.0, 100.0] {
                for w in [0.0, 0.5, 3.0, 8.0, 20.0, 50.0] {
                    for i in 0..24 {
                        let theta = -PI + TAU * f64::from(i) / 24.0;
                        let (fast, direct) =
                            (m.power_w(v, w, theta), sorbelli_direct(&m, v, w, theta));
                        let rel = (fast - direct).abs() / direct;
                        assert!(
                            rel < 1e-12,
                            "v {v} w {w} θ {theta} payload {payload}: {fast} vs {direct}"
                        );
                        worst = worst.max(rel);
                        // The cosine/sine form is the angle form.
                        let (s, c) = theta.sin_cos();
                        assert_eq!(m.power_w_cs(v, w, c, s), fast);
                    }
                }
            }
        }
        assert!(worst > 0.0, "the two forms round differently somewhere");
    }

    #[test]
    fn the_tabulated_start_changes_nothing_but_rounding() {
        for (payload, v) in [(0.0, 10.0), (5.0, 3.0), (100.0, 40.0)] {
            let m = Sorbelli {
                payload_kg: payload,
                ..Sorbelli::default()
            };
            let table = SorbelliAtSpeed::new(m.clone(), v);
            // Winds inside the table, at its edge and beyond it; every direction.
            for w in [0.0, 0.3, 2.5, 7.0, 13.0, 31.0, 49.9, 50.0, 60.0, 200.0] {
                for i in 0..36 {
                    let (s, c) = (TAU * f64::from(i) / 36.0).sin_cos();
                    let (fast, direct) = (table.power_w_cs(v, w, c, s), m.power_w_cs(v, w, c, s));
                    assert!(
                        (fast - direct).abs() <= 1e-13 * direct,
                        "payload {payload} v {v} w {w}: {fast} vs {direct}"
                    );
                }
            }
            // Another ground speed is the direct model's.
            assert_eq!(
                table.power_w(v + 1.0, 3.0, 0.4),
                m.power_w(v + 1.0, 3.0, 0.4)
            );
            assert_eq!(table.battery_j(), m.battery_j());
        }
    }

    #[test]
    fn induced_velocity_is_a_root() {
        for (a, b, c) in [(3.96, 100.0, 4927.0), (0.0, 0.0, 16.0), (10.0, 400.0, 1e6)] {
            let x = induced_velocity(a, b, c);
            let f = x.powi(4) + a * x.powi(3) + b * x * x - c;
            assert!(f.abs() < 1e-9 * c, "residual {f}");
            assert!(x > 0.0);
        }
        assert!((induced_velocity(0.0, 0.0, 16.0) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn polynomial_matches_its_formula() {
        let m = Polynomial::default();
        let (v, u, theta) = (10.0, 3.0, 0.5f64);
        let vv = v + u * theta.cos();
        let b = m.coefficients;
        let expect =
            b[0] + b[1] * vv + b[2] * vv * vv + b[3] * vv.powi(3) + b[4] * 2.3 + b[5] * vv * 2.3;
        assert!((m.power_w(v, u, theta) - expect).abs() < 1e-9);
        assert!(m.energy_per_m_j(v, 0.0, 0.0) > 0.0);
    }
}
