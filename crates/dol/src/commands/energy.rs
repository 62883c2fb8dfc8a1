//! `dol energy`: the energy model at one operating point.

use anyhow::{Result, bail};
use clap::Args;
use dol_sim::{EnergyModel, Polynomial, Sorbelli};
use serde::Serialize;

use crate::args::ModelArg;

/// Arguments of `dol energy`.
#[derive(Debug, Args)]
pub struct EnergyArgs {
    /// Energy model.
    #[arg(long, value_enum, default_value_t = ModelArg::Sorbelli)]
    model: ModelArg,
    /// Ground speed (m/s).
    #[arg(long, default_value_t = 10.0)]
    speed_mps: f64,
    /// Wind speed (m/s).
    #[arg(long, default_value_t = 0.0)]
    wind_mps: f64,
    /// Angle between heading and the direction the wind blows toward (degrees; 0 = tailwind).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    relative_wind_deg: f64,
    /// Payload (kg; Sorbelli model only; default 0).
    #[arg(long)]
    payload_kg: Option<f64>,
    /// UAV mass (kg; polynomial model only; default 2.3).
    #[arg(long)]
    mass_kg: Option<f64>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct EnergyReport {
    model: ModelArg,
    speed_mps: f64,
    wind_mps: f64,
    relative_wind_deg: f64,
    power_w: f64,
    energy_per_m_j: f64,
    battery_j: f64,
    range_m: f64,
    hover_power_w: Option<f64>,
}

/// Runs `dol energy`.
pub fn run(args: &EnergyArgs) -> Result<()> {
    use dol_sim::config::limits::{PAYLOAD_KG, SPEED_MPS};
    let check = |name: &str, v: f64, (lo, hi): (f64, f64)| {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            bail!("--{name} = {v} must lie in [{lo}, {hi}]");
        }
        Ok(())
    };
    check("speed-mps", args.speed_mps, SPEED_MPS)?;
    check("wind-mps", args.wind_mps, (0.0, 100.0))?;
    match (args.model, args.payload_kg, args.mass_kg) {
        (ModelArg::Sorbelli, _, Some(_)) => {
            bail!(
                "--mass-kg applies to the polynomial model (--model polynomial); the Sorbelli model takes --payload-kg"
            )
        }
        (ModelArg::Polynomial, Some(_), _) => {
            bail!(
                "--payload-kg applies to the Sorbelli model; the polynomial model takes --mass-kg"
            )
        }
        _ => {}
    }
    let payload_kg = args.payload_kg.unwrap_or(0.0);
    let mass_kg = args.mass_kg.unwrap_or(Polynomial::MASS_MEAN_KG);
    check("payload-kg", payload_kg, PAYLOAD_KG)?;
    check("mass-kg", mass_kg, (0.1, 100.0))?;
    if !args.relative_wind_deg.is_finite() {
        bail!("--relative-wind-deg must be finite");
    }
    let theta = args.relative_wind_deg.to_radians();
    let (model, hover): (Box<dyn EnergyModel>, Option<f64>) = match args.model {
        ModelArg::Sorbelli => {
            let m = Sorbelli {
                payload_kg,
                ..Sorbelli::default()
            };
            let hover = m.hover_power_w();
            (Box::new(m), Some(hover))
        }
        ModelArg::Polynomial => (Box::new(Polynomial::default().with_mass(mass_kg)), None),
    };
    let power_w = model.power_w(args.speed_mps, args.wind_mps, theta);
    let per_m = model.energy_per_m_j(args.speed_mps, args.wind_mps, theta);
    if !(power_w.is_finite() && per_m.is_finite() && per_m > 0.0) {
        bail!(
            "the {:?} model gives no finite positive power at this operating point ({power_w} W): the rotors cannot hold it in the air",
            args.model
        );
    }
    let report = EnergyReport {
        model: args.model,
        speed_mps: args.speed_mps,
        wind_mps: args.wind_mps,
        relative_wind_deg: args.relative_wind_deg,
        power_w,
        energy_per_m_j: per_m,
        battery_j: model.battery_j(),
        range_m: model.battery_j() / per_m,
        hover_power_w: hover,
    };
    if args.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        outln!(
            "{:?} model, {} m/s with {} m/s wind at {}° (0 = tailwind)",
            args.model,
            args.speed_mps,
            args.wind_mps,
            args.relative_wind_deg
        );
        outln!("  power          {power_w:10.1} W");
        outln!("  energy/metre   {per_m:10.2} J/m");
        outln!(
            "  battery        {:10.0} J (range {:.2} km at this point)",
            report.battery_j,
            report.range_m / 1000.0
        );
        if let Some(h) = hover {
            outln!("  hover power    {h:10.1} W");
        }
    }
    Ok(())
}
