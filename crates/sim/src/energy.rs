//! UAV energy models behind one trait: Sorbelli et al. (2020) and the authors' polynomial model.

use std::f64::consts::PI;

/// Power drawn by a UAV flying at a ground speed in a wind, and its battery.
///
/// `relative_wind_rad` is the angle between the UAV's heading and the direction the wind blows
/// *toward*: 0 is a tailwind, π a headwind.
pub trait EnergyModel: Sync {
    /// Electrical power (W) at ground speed `speed_mps` in a wind of `wind_mps`.
    fn power_w(&self, speed_mps: f64, wind_mps: f64, relative_wind_rad: f64) -> f64;

    /// Usable battery energy (J).
    fn battery_j(&self) -> f64;

    /// Energy per metre travelled (J/m): `power / speed`.
    fn energy_per_m_j(&self, speed_mps: f64, wind_mps: f64, relative_wind_rad: f64) -> f64 {
        self.power_w(speed_mps, wind_mps, relative_wind_rad) / speed_mps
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
/// increasing on `x > 0` with one positive root, below `c^{1/4}`; Newton's method from there
/// decreases monotonically onto it (the function is convex there).
fn induced_velocity(a: f64, b: f64, c: f64) -> f64 {
    let mut x = c.powf(0.25);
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

impl EnergyModel for Sorbelli {
    fn power_w(&self, speed_mps: f64, wind_mps: f64, relative_wind_rad: f64) -> f64 {
        let v = speed_mps;
        let (s, c) = relative_wind_rad.sin_cos();
        let v_air_sq = (v - wind_mps * c).powi(2) + (wind_mps * s).powi(2);
        let drag = 0.5
            * self.air_density
            * v_air_sq
            * (self.body_drag_m2 + self.battery_drag_m2 + self.package_drag_m2);
        let weight = self.weight_n();
        let alpha = (drag / weight).atan();
        let thrust = weight + drag;
        let vs = v * alpha.sin();
        let k = 2.0 * thrust / self.disc();
        let vi = induced_velocity(2.0 * vs, v * v, k * k);
        thrust * (vs + vi) / self.efficiency
    }

    fn battery_j(&self) -> f64 {
        self.battery_energy_j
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
    fn power_w(&self, speed_mps: f64, wind_mps: f64, relative_wind_rad: f64) -> f64 {
        let b = &self.coefficients;
        let v = (speed_mps + wind_mps * relative_wind_rad.cos()).abs();
        let w = self.mass_kg;
        b[0] + b[1] * v + b[2] * v * v + b[3] * v * v * v + b[4] * w + b[5] * v * w
    }

    fn battery_j(&self) -> f64 {
        self.battery_energy_j
    }
}

#[cfg(test)]
mod tests {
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
