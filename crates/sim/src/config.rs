//! The world's configuration: a plain struct with documented defaults, read from TOML.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, config_err};

/// Everything that defines a mobile-charging world and how contexts are drawn. Every field has a
/// default (the paper's setting where it gives one, the authors' code otherwise); unknown fields in
/// a file are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// The road network.
    pub road: RoadConfig,
    /// The partition of road vertices.
    pub partition: PartitionConfig,
    /// The candidate UGV tours.
    pub tours: ToursConfig,
    /// The UAVs and their task circles.
    pub uav: UavConfig,
    /// The wind distribution of a context.
    pub wind: WindConfig,
    /// The energy model.
    pub energy: EnergyConfig,
    /// How recharges are counted.
    pub recharge: RechargeConfig,
}

/// The road network: the default grid, or a user's files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadConfig {
    /// Nodes CSV (`id,x_m,y_m`); empty for the synthetic grid.
    pub nodes_csv: Option<PathBuf>,
    /// Edges CSV (`from,to[,length_m]`); required with `nodes_csv`.
    pub edges_csv: Option<PathBuf>,
    /// Depot node id for a user's network.
    pub depot_id: i64,
    /// Grid: nodes per side (11 → 121 nodes).
    pub grid_size: usize,
    /// Grid: spacing between neighbours (m).
    pub spacing_m: f64,
    /// Grid: random nodes removed, keeping the graph connected and the depot.
    pub removed_nodes: usize,
    /// Seed of the grid's node removal.
    pub seed: u64,
}

impl Default for RoadConfig {
    fn default() -> Self {
        Self {
            nodes_csv: None,
            edges_csv: None,
            depot_id: 0,
            grid_size: 11,
            spacing_m: 2000.0,
            removed_nodes: 70,
            seed: 0,
        }
    }
}

/// The partition into the parts `W_i` of the objective.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PartitionConfig {
    /// Number of parts (the paper: 9).
    pub n_parts: usize,
    /// METIS seed.
    pub seed: u64,
}

impl Default for PartitionConfig {
    fn default() -> Self {
        Self {
            n_parts: 9,
            seed: 0,
        }
    }
}

/// The candidate tours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ToursConfig {
    /// Number of candidate tours.
    pub n_candidates: usize,
    /// Fewest random stops besides the depot.
    pub min_stops: usize,
    /// Most random stops besides the depot.
    pub max_stops: usize,
    /// UGV speed (m/s; the authors' code: 4.5).
    pub ugv_speed_mps: f64,
    /// Seed of the tours.
    pub seed: u64,
}

impl Default for ToursConfig {
    fn default() -> Self {
        Self {
            n_candidates: 30,
            min_stops: 3,
            max_stops: 6,
            ugv_speed_mps: 4.5,
            seed: 0,
        }
    }
}

/// The UAVs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavConfig {
    /// Number of UAVs `n_a`.
    pub n_uavs: usize,
    /// Task points per circle.
    pub task_points: usize,
    /// Smallest circle radius (m).
    pub radius_min_m: f64,
    /// Largest circle radius (m).
    pub radius_max_m: f64,
    /// Area for circle centres `[x_min, y_min, x_max, y_max]` (m); empty: the road network's
    /// bounding box. Must contain the depot.
    pub area_m: Option<[f64; 4]>,
    /// A clustered mission: each context first draws a mission centre uniformly in the area, then
    /// every circle centre uniformly in the disc of this radius around it (clipped to the area).
    /// Empty: every circle centre uniformly in the area (the paper).
    pub mission_radius_m: Option<f64>,
    /// Ground speed (m/s).
    pub speed_mps: f64,
    /// State of charge that triggers the flight to a recharging vertex.
    pub soc_trigger: f64,
    /// Draw the task-point angles uniformly per rollout (the paper); `false`: equally spaced.
    pub random_angles: bool,
}

impl Default for UavConfig {
    fn default() -> Self {
        Self {
            n_uavs: 10,
            task_points: 8,
            radius_min_m: 1000.0,
            radius_max_m: 3000.0,
            area_m: None,
            mission_radius_m: None,
            speed_mps: 10.0,
            soc_trigger: 0.3,
            random_angles: true,
        }
    }
}

/// The distribution of a context's wind: direction uniform on [0, 2π), Weibull shape and scale
/// uniform in their ranges; each flight leg then draws its own speed from Weibull(shape, scale).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    /// Smallest Weibull shape `a`.
    pub shape_min: f64,
    /// Largest Weibull shape `a`.
    pub shape_max: f64,
    /// Smallest Weibull scale `b` (m/s).
    pub scale_min_mps: f64,
    /// Largest Weibull scale `b` (m/s).
    pub scale_max_mps: f64,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self {
            shape_min: 1.5,
            shape_max: 3.0,
            scale_min_mps: 2.0,
            scale_max_mps: 8.0,
        }
    }
}

/// Which energy model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum EnergyModelKind {
    /// Sorbelli et al. 2020 (the paper's choice).
    #[default]
    Sorbelli,
    /// The authors' empirical polynomial.
    Polynomial,
}

/// The energy model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EnergyConfig {
    /// `sorbelli` or `polynomial`.
    pub model: EnergyModelKind,
    /// Payload (kg), Sorbelli model.
    pub payload_kg: f64,
}

/// How a recharge is counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RechargeMode {
    /// The landing vertex lies on a chosen tour (the paper's view).
    #[default]
    Coverage,
    /// A UGV looping its tour from t = 0 reaches the landing vertex within `max_wait_s`.
    Timed,
}

/// Recharge counting and Monte Carlo.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RechargeConfig {
    /// `coverage` or `timed`.
    pub mode: RechargeMode,
    /// Timed mode: longest wait (s).
    pub max_wait_s: f64,
    /// Rollouts per context.
    pub n_rollouts: usize,
    /// UGVs `n_g`: tours chosen per context.
    pub n_ugvs: usize,
}

impl Default for RechargeConfig {
    fn default() -> Self {
        Self {
            mode: RechargeMode::Coverage,
            max_wait_s: 3600.0,
            n_rollouts: 100,
            n_ugvs: 3,
        }
    }
}

impl WorldConfig {
    /// Parses a TOML config (unknown fields are errors) and validates it.
    ///
    /// # Errors
    /// [`SimError::ConfigParse`] for bad TOML, [`SimError::Config`] for an invalid value.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| SimError::ConfigParse {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and parses a TOML file.
    ///
    /// # Errors
    /// [`SimError::Io`] and the errors of [`WorldConfig::from_toml`].
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Checks every field that does not depend on the road network (see also
    /// [`World::new`](crate::World::new)).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first invalid field.
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(config_err(field, format!("{v} must be finite and > 0")))
            }
        };
        if self.road.nodes_csv.is_some() != self.road.edges_csv.is_some() {
            return Err(config_err(
                "road.edges_csv",
                "nodes_csv and edges_csv must be given together",
            ));
        }
        positive("road.spacing_m", self.road.spacing_m)?;
        if self.partition.n_parts == 0 {
            return Err(config_err("partition.n_parts", "must be at least 1"));
        }
        let t = &self.tours;
        if t.n_candidates == 0 {
            return Err(config_err("tours.n_candidates", "must be at least 1"));
        }
        if t.min_stops == 0 || t.min_stops > t.max_stops {
            return Err(config_err(
                "tours.min_stops",
                format!(
                    "need 1 ≤ min_stops ≤ max_stops, got {} and {}",
                    t.min_stops, t.max_stops
                ),
            ));
        }
        positive("tours.ugv_speed_mps", t.ugv_speed_mps)?;
        let u = &self.uav;
        if u.n_uavs == 0 {
            return Err(config_err("uav.n_uavs", "must be at least 1"));
        }
        if u.task_points < 2 {
            return Err(config_err("uav.task_points", "must be at least 2"));
        }
        positive("uav.radius_min_m", u.radius_min_m)?;
        positive("uav.radius_max_m", u.radius_max_m)?;
        if u.radius_min_m > u.radius_max_m {
            return Err(config_err(
                "uav.radius_min_m",
                "must not exceed uav.radius_max_m",
            ));
        }
        if let Some(r) = u.mission_radius_m {
            positive("uav.mission_radius_m", r)?;
        }
        positive("uav.speed_mps", u.speed_mps)?;
        if !(u.soc_trigger > 0.0 && u.soc_trigger < 1.0) {
            return Err(config_err(
                "uav.soc_trigger",
                format!("{} must lie in (0, 1)", u.soc_trigger),
            ));
        }
        if let Some(a) = u.area_m
            && (a.iter().any(|v| !v.is_finite()) || a[0] >= a[2] || a[1] >= a[3])
        {
            return Err(config_err(
                "uav.area_m",
                "must be [x_min, y_min, x_max, y_max] with min < max",
            ));
        }
        let w = &self.wind;
        positive("wind.shape_min", w.shape_min)?;
        positive("wind.shape_max", w.shape_max)?;
        if w.shape_min > w.shape_max {
            return Err(config_err(
                "wind.shape_min",
                "must not exceed wind.shape_max",
            ));
        }
        positive("wind.scale_min_mps", w.scale_min_mps)?;
        positive("wind.scale_max_mps", w.scale_max_mps)?;
        if w.scale_min_mps > w.scale_max_mps {
            return Err(config_err(
                "wind.scale_min_mps",
                "must not exceed wind.scale_max_mps",
            ));
        }
        if !(self.energy.payload_kg >= 0.0 && self.energy.payload_kg.is_finite()) {
            return Err(config_err("energy.payload_kg", "must be finite and ≥ 0"));
        }
        let r = &self.recharge;
        positive("recharge.max_wait_s", r.max_wait_s)?;
        if r.n_rollouts == 0 {
            return Err(config_err("recharge.n_rollouts", "must be at least 1"));
        }
        if r.n_ugvs == 0 {
            return Err(config_err("recharge.n_ugvs", "must be at least 1"));
        }
        if r.n_ugvs > t.n_candidates {
            return Err(config_err(
                "recharge.n_ugvs",
                format!(
                    "{} UGVs but only {} candidate tours",
                    r.n_ugvs, t.n_candidates
                ),
            ));
        }
        Ok(())
    }
}
