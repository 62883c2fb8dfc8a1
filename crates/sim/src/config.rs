//! The world's configuration: a plain struct with documented defaults, read from TOML.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, config_err};

/// The range of every size and physical quantity a config may give, checked by
/// [`WorldConfig::validate`] before any work. Sizes are bounded so that a world fits in memory and
/// builds in seconds; lengths, speeds and masses so that the physics stays meaningful in `f64`
/// (a circle of 1 mm at 10²⁰ m from the origin has legs of length 0 and would never drain the
/// battery).
pub mod limits {
    /// `road.grid_size`: nodes per side of the synthetic grid (about 10⁵ nodes at most; a 316²
    /// world builds in about 4 s here, a 600² one took 37 s and 1.5 GB).
    pub const GRID_SIZE: (usize, usize) = (2, 316);
    /// `road.spacing_m`: grid spacing (m).
    pub const SPACING_M: (f64, f64) = (1.0, 1e5);
    /// Road vertices of a user's network (rows of the nodes CSV), as many as the largest grid.
    pub const VERTICES: usize = 100_000;
    /// Road edges of a user's network (rows of the edges CSV).
    pub const EDGES: usize = 1_000_000;
    /// Bytes of a road CSV file (a file without newlines would otherwise be one record read
    /// into memory whole).
    pub const CSV_BYTES: u64 = 256 << 20;
    /// `|x_m|`, `|y_m|` of a road vertex and of `uav.area_m` (m).
    pub const COORDINATE_M: f64 = 1e8;
    /// `length_m` of a road edge (m).
    pub const EDGE_LENGTH_M: (f64, f64) = (1e-3, 1e9);
    /// `partition.n_parts`.
    pub const PARTS: (usize, usize) = (1, 100_000);
    /// `tours.n_candidates`.
    pub const CANDIDATES: (usize, usize) = (1, 10_000);
    /// `tours.max_stops`.
    pub const STOPS: (usize, usize) = (1, 1000);
    /// `tours.ugv_speed_mps` and `uav.speed_mps` (m/s).
    pub const SPEED_MPS: (f64, f64) = (0.1, 100.0);
    /// `uav.n_uavs` (and `n_a` of an experiment's settings).
    pub const UAVS: (usize, usize) = (1, 10_000);
    /// `uav.task_points`.
    pub const TASK_POINTS: (usize, usize) = (2, 1000);
    /// `uav.radius_min_m`, `uav.radius_max_m` (m).
    pub const RADIUS_M: (f64, f64) = (10.0, 1e5);
    /// `uav.mission_radius_m` (m).
    pub const MISSION_RADIUS_M: (f64, f64) = (10.0, 1e7);
    /// `wind.shape_min`, `wind.shape_max` (Weibull shape).
    pub const WIND_SHAPE: (f64, f64) = (0.5, 20.0);
    /// `wind.scale_min_mps`, `wind.scale_max_mps` (m/s).
    pub const WIND_SCALE_MPS: (f64, f64) = (1e-3, 50.0);
    /// `energy.payload_kg` (kg).
    pub const PAYLOAD_KG: (f64, f64) = (0.0, 100.0);
    /// `recharge.max_wait_s` (s).
    pub const WAIT_S: (f64, f64) = (1.0, 1e7);
    /// `recharge.n_rollouts`.
    pub const ROLLOUTS: (usize, usize) = (1, 100_000);
    /// Landings one simulation holds: rollouts × UAVs, of about 64 bytes each (2 × 10⁷ is
    /// 1.3 GB and about 12 s of flights on 2 cores here). Every simulation is checked against
    /// it ([`simulate`](crate::simulate)), and so every config and command that asks for one.
    pub const LANDINGS: u128 = 20_000_000;
}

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

/// `uav.area_m`: exactly four numbers.
fn four_numbers<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[f64; 4]>, D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; 4]>::try_from(v.as_slice()).map(Some).map_err(|_| {
        serde::de::Error::custom(format!(
            "{} numbers {v:?}: uav.area_m is [x_min, y_min, x_max, y_max], four numbers",
            v.len()
        ))
    })
}

/// The most bytes a config file may have (the bundled ones are a few kilobytes).
pub const CONFIG_BYTES: u64 = 16 << 20;

/// Reads a config file's text: a regular file of at most [`CONFIG_BYTES`], so that a FIFO or a
/// device in its place is an error, not a wait without end. Every config reader (world and
/// experiment configs, a data folder's `config.toml`, Python's) reads through here.
///
/// # Errors
/// A file that cannot be read, is not a regular file, is too large or is not UTF-8.
pub fn read_config_text(path: &Path) -> std::io::Result<String> {
    use std::io::Read as _;
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::other(
            "not a regular file (a FIFO, a device or a folder)",
        ));
    }
    if meta.len() > CONFIG_BYTES {
        return Err(std::io::Error::other(format!(
            "{} bytes, more than the {CONFIG_BYTES} a config may have",
            meta.len()
        )));
    }
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(CONFIG_BYTES + 1)
        .read_to_string(&mut text)?;
    Ok(text)
}

/// `road.osm_bbox`: exactly four numbers.
fn four_degrees<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[f64; 4]>, D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; 4]>::try_from(v.as_slice()).map(Some).map_err(|_| {
        serde::de::Error::custom(format!(
            "{} numbers {v:?}: road.osm_bbox is [lon_min, lat_min, lon_max, lat_max], four numbers",
            v.len()
        ))
    })
}

/// The road network: the default grid, or a user's files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadConfig {
    /// Nodes CSV (`id,x_m,y_m`); empty for the synthetic grid.
    pub nodes_csv: Option<PathBuf>,
    /// Edges CSV (`from,to[,length_m[,shape]]`); required with `nodes_csv`.
    pub edges_csv: Option<PathBuf>,
    /// An OpenStreetMap extract (`.osm.pbf` or `.osm` XML), instead of the CSV files: its
    /// drivable ways, largest component, chains merged (see `RoadNetwork::from_osm`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub osm: Option<PathBuf>,
    /// The `highway` classes a UGV may drive in `osm`; leave out for the default (osmnx's
    /// `drive` classes, `road::osm::DEFAULT_HIGHWAYS`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub osm_highways: Option<Vec<String>>,
    /// A crop of `osm`, `[lon_min, lat_min, lon_max, lat_max]` in degrees.
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "four_degrees"
    )]
    pub osm_bbox: Option<[f64; 4]>,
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

impl RoadConfig {
    /// Whether the network is a user's (CSV files or an OpenStreetMap file), not the grid.
    #[must_use]
    pub fn is_users(&self) -> bool {
        self.nodes_csv.is_some() || self.osm.is_some()
    }

    /// The user's files the network is read from, with their fields.
    #[must_use]
    pub fn files(&self) -> Vec<(&'static str, &Path)> {
        [
            ("road.nodes_csv", &self.nodes_csv),
            ("road.edges_csv", &self.edges_csv),
            ("road.osm", &self.osm),
        ]
        .into_iter()
        .filter_map(|(f, p)| p.as_deref().map(|p| (f, p)))
        .collect()
    }

    /// The options of an OpenStreetMap import.
    #[must_use]
    pub fn osm_options(&self) -> crate::road::osm::OsmOptions {
        let mut o = crate::road::osm::OsmOptions::default();
        if let Some(h) = &self.osm_highways {
            o.highways.clone_from(h);
        }
        o.bbox = self.osm_bbox;
        o
    }
}

impl Default for RoadConfig {
    fn default() -> Self {
        Self {
            nodes_csv: None,
            edges_csv: None,
            osm: None,
            osm_highways: None,
            osm_bbox: None,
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
    /// bounding box. Must contain the depot. Exactly four numbers (a fifth would otherwise be
    /// dropped without a word).
    #[serde(deserialize_with = "four_numbers", default)]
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

/// `v` within `[lo, hi]` and finite, or an error naming `field`.
fn within(field: &str, v: f64, (lo, hi): (f64, f64)) -> Result<()> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(config_err(field, format!("{v:?} must lie in [{lo}, {hi}]")))
    }
}

/// A whole number within `[lo, hi]`, or an error naming `field`.
fn count(field: &str, v: usize, (lo, hi): (usize, usize)) -> Result<()> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(config_err(
            field,
            format!("{v} must be a whole number in [{lo}, {hi}]"),
        ))
    }
}

/// A TOML error as a user reads it: toml reports a date-time or a table where a number or a
/// string belongs as "invalid type: map", which names neither.
#[must_use]
pub fn toml_reason(e: &toml::de::Error) -> String {
    dol_text::shorten_numbers(&e.to_string()).replace(
        "invalid type: map, expected",
        "found a table or a date-time where the config expects",
    )
}

impl WorldConfig {
    /// Parses a TOML config (unknown fields are errors) and validates it.
    ///
    /// # Errors
    /// [`SimError::ConfigParse`] for bad TOML, [`SimError::Config`] for an invalid value.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| {
            let mut reason = toml_reason(&e);
            if ["world", "experiment", "train"]
                .iter()
                .any(|t| reason.contains(&format!("unknown field `{t}`")))
            {
                reason.push_str("\nthis looks like an experiment config (`dol reproduce`, `dol generate` and the other steps read those); `dol simulate` takes a world config: the tables of its [world] (e.g. [road] for [world.road]), as `dol config` prints");
            }
            SimError::ConfigParse {
                path: path.to_path_buf(),
                reason,
            }
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and parses a TOML file.
    ///
    /// # Errors
    /// [`SimError::Io`] and the errors of [`WorldConfig::from_toml`].
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = read_config_text(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut config = Self::from_toml(&text, path)?;
        config.resolve_paths(path, "")?;
        Ok(config)
    }

    /// Resolves relative road-file paths against the folder of the config file `file` (so a
    /// config and its network travel together), and checks that they exist. `prefix` is the
    /// table the world sits under in the file (`"world."` in an experiment config).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the field and the config file, for a file that is not there.
    pub fn resolve_paths(&mut self, file: &Path, prefix: &str) -> Result<()> {
        let base = file.parent().unwrap_or_else(|| Path::new(""));
        for (field, slot) in [
            ("road.nodes_csv", &mut self.road.nodes_csv),
            ("road.edges_csv", &mut self.road.edges_csv),
            ("road.osm", &mut self.road.osm),
        ] {
            if let Some(p) = slot.as_mut() {
                if p.is_relative() {
                    *p = base.join(&*p);
                }
                // Absolute, so that the resolved config (a data folder's config.toml) works from
                // any folder.
                if let Ok(abs) = std::path::absolute(&*p) {
                    *p = abs;
                }
                if !p.is_file() {
                    return Err(config_err(
                        &format!("{prefix}{field}"),
                        format!(
                            "{} (in {}, relative paths are resolved against its folder) is not a file",
                            p.display(),
                            file.display()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Checks every field that does not depend on the road network (see also
    /// [`World::new`](crate::World::new)).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first invalid field.
    pub fn validate(&self) -> Result<()> {
        self.check_road()?;
        count("partition.n_parts", self.partition.n_parts, limits::PARTS)?;
        self.check_tours()?;
        self.check_uav()?;
        self.check_wind()?;
        self.check_energy_and_depot()?;
        self.check_recharge()
    }

    fn check_road(&self) -> Result<()> {
        let road = &self.road;
        if road.nodes_csv.is_some() != road.edges_csv.is_some() {
            return Err(config_err(
                "road.edges_csv",
                "nodes_csv and edges_csv must be given together",
            ));
        }
        if road.osm.is_some() && road.nodes_csv.is_some() {
            return Err(config_err(
                "road.osm",
                "give either an OpenStreetMap file (road.osm) or CSV files (road.nodes_csv and road.edges_csv), not both",
            ));
        }
        if road.osm.is_none() && (road.osm_highways.is_some() || road.osm_bbox.is_some()) {
            return Err(config_err(
                if road.osm_bbox.is_some() {
                    "road.osm_bbox"
                } else {
                    "road.osm_highways"
                },
                "applies to an OpenStreetMap network (road.osm)",
            ));
        }
        if road.osm.is_some() {
            road.osm_options().validate()?;
        }
        count("road.grid_size", road.grid_size, limits::GRID_SIZE)?;
        within("road.spacing_m", road.spacing_m, limits::SPACING_M)
    }

    fn check_tours(&self) -> Result<()> {
        let t = &self.tours;
        count("tours.n_candidates", t.n_candidates, limits::CANDIDATES)?;
        count("tours.max_stops", t.max_stops, limits::STOPS)?;
        if t.min_stops == 0 || t.min_stops > t.max_stops {
            return Err(config_err(
                "tours.min_stops",
                format!(
                    "need 1 ≤ min_stops ≤ max_stops, got {} and {}",
                    t.min_stops, t.max_stops
                ),
            ));
        }
        within("tours.ugv_speed_mps", t.ugv_speed_mps, limits::SPEED_MPS)
    }

    fn check_uav(&self) -> Result<()> {
        use limits::{COORDINATE_M, MISSION_RADIUS_M, RADIUS_M, SPEED_MPS, TASK_POINTS, UAVS};
        let u = &self.uav;
        count("uav.n_uavs", u.n_uavs, UAVS)?;
        count("uav.task_points", u.task_points, TASK_POINTS)?;
        within("uav.radius_min_m", u.radius_min_m, RADIUS_M)?;
        within("uav.radius_max_m", u.radius_max_m, RADIUS_M)?;
        if u.radius_min_m > u.radius_max_m {
            return Err(config_err(
                "uav.radius_min_m",
                "must not exceed uav.radius_max_m",
            ));
        }
        if let Some(r) = u.mission_radius_m {
            within("uav.mission_radius_m", r, MISSION_RADIUS_M)?;
        }
        within("uav.speed_mps", u.speed_mps, SPEED_MPS)?;
        if !(u.soc_trigger > 0.0 && u.soc_trigger < 1.0) {
            return Err(config_err(
                "uav.soc_trigger",
                format!("{} must lie in (0, 1)", u.soc_trigger),
            ));
        }
        if let Some(a) = u.area_m {
            for v in a {
                within("uav.area_m", v, (-COORDINATE_M, COORDINATE_M))?;
            }
            if a[0] >= a[2] || a[1] >= a[3] {
                return Err(config_err(
                    "uav.area_m",
                    "must be [x_min, y_min, x_max, y_max] with min < max",
                ));
            }
        }
        Ok(())
    }

    fn check_wind(&self) -> Result<()> {
        use limits::{WIND_SCALE_MPS, WIND_SHAPE};
        let w = &self.wind;
        within("wind.shape_min", w.shape_min, WIND_SHAPE)?;
        within("wind.shape_max", w.shape_max, WIND_SHAPE)?;
        if w.shape_min > w.shape_max {
            return Err(config_err(
                "wind.shape_min",
                "must not exceed wind.shape_max",
            ));
        }
        within("wind.scale_min_mps", w.scale_min_mps, WIND_SCALE_MPS)?;
        within("wind.scale_max_mps", w.scale_max_mps, WIND_SCALE_MPS)?;
        if w.scale_min_mps > w.scale_max_mps {
            return Err(config_err(
                "wind.scale_min_mps",
                "must not exceed wind.scale_max_mps",
            ));
        }
        Ok(())
    }

    /// The fields that apply to one choice only: a payload to the Sorbelli model, a depot to a
    /// user's network.
    fn check_energy_and_depot(&self) -> Result<()> {
        within(
            "energy.payload_kg",
            self.energy.payload_kg,
            limits::PAYLOAD_KG,
        )?;
        if self.energy.payload_kg != 0.0 && self.energy.model == EnergyModelKind::Polynomial {
            return Err(config_err(
                "energy.payload_kg",
                "applies to the Sorbelli model only; the polynomial model is fitted at one payload (leave payload_kg out, or use model = \"sorbelli\")",
            ));
        }
        if self.road.depot_id != 0 && !self.road.is_users() {
            return Err(config_err(
                "road.depot_id",
                "applies to a user's network (road.nodes_csv or road.osm); the synthetic grid's depot is fixed",
            ));
        }
        Ok(())
    }

    fn check_recharge(&self) -> Result<()> {
        let r = &self.recharge;
        within("recharge.max_wait_s", r.max_wait_s, limits::WAIT_S)?;
        count("recharge.n_rollouts", r.n_rollouts, limits::ROLLOUTS)?;
        let landings = r.n_rollouts as u128 * self.uav.n_uavs as u128;
        if landings > limits::LANDINGS {
            return Err(config_err(
                "recharge.n_rollouts",
                format!(
                    "{} rollouts of uav.n_uavs = {} UAVs are {landings} landings, more than the {} one simulation may hold (about {:.1} GB); lower either",
                    r.n_rollouts,
                    self.uav.n_uavs,
                    limits::LANDINGS,
                    limits::LANDINGS as f64 * 64e-9
                ),
            ));
        }
        if r.n_ugvs == 0 {
            return Err(config_err("recharge.n_ugvs", "must be at least 1"));
        }
        if r.n_ugvs > self.tours.n_candidates {
            return Err(config_err(
                "recharge.n_ugvs",
                format!(
                    "{} UGVs but only {} candidate tours",
                    r.n_ugvs, self.tours.n_candidates
                ),
            ));
        }
        Ok(())
    }
}
