//! The experiment's configuration: one place that loads it, checks it, and names its settings.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use dol_learn::TrainConfig;
use dol_sim::{World, WorldConfig};
use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result};

/// The experiment's own options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentConfig {
    /// `(n_a, n_g)` settings: UAVs and UGVs.
    #[serde(deserialize_with = "pairs")]
    pub settings: Vec<[usize; 2]>,
    /// Independent seeds per setting (contexts, rollouts, initialisation).
    pub seeds: usize,
    /// First seed.
    pub first_seed: u64,
    /// Training contexts per seed.
    pub train_contexts: usize,
    /// Validation contexts per seed (early stopping).
    pub val_contexts: usize,
    /// Test contexts per seed.
    pub test_contexts: usize,
    /// Rollouts per context for the fit and the training values.
    pub fit_rollouts: usize,
    /// Fresh rollouts per test context for evaluation (never used in fitting or training).
    pub eval_rollouts: usize,
    /// Random feasible selections evaluated per context for the fit (plus every single tour).
    pub fit_selections: usize,
    /// Ridge ξ of the fit.
    pub ridge: f64,
    /// Random selections averaged for the random baseline, per test context.
    pub random_selections: usize,
    /// How the full-strength rows decide (`"auto"`, `"exact"`, `"local-search"`, `"greedy"`);
    /// the paper's rows decide by greedy whatever this says.
    pub decide: Decide,
    /// Whether to train and evaluate the structured rows: the landing model (per-UAV
    /// cross-entropy on the raw landings) and DOL on the landing family, started from it.
    pub structured: bool,
}

/// How the full-strength rows of a table turn weights into a decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Decide {
    /// Exact enumeration where there are at most [`limits::EXACT_SELECTIONS`] selections of
    /// `n_g` tours, greedy followed by swap local search beyond.
    #[default]
    Auto,
    /// Exact enumeration of every selection (refused beyond [`limits::EXACT_SELECTIONS`]).
    Exact,
    /// Greedy, then swap local search.
    LocalSearch,
    /// Greedy (the paper's maximiser).
    Greedy,
}

impl Decide {
    /// The maximiser for choosing `n_g` of `n_tours` tours.
    ///
    /// # Errors
    /// `exact` with more than [`limits::EXACT_SELECTIONS`] selections.
    pub fn maximizer(self, n_tours: usize, n_g: usize) -> Result<dol_submod::Maximizer> {
        use dol_submod::Maximizer;
        // What exact search walks: every set of at most n_g tours (one counting for both).
        let count = dol_submod::subsets_up_to(n_tours, n_g, limits::EXACT_SELECTIONS + 1);
        Ok(match self {
            Self::Auto if count <= limits::EXACT_SELECTIONS => Maximizer::Exact,
            Self::Auto | Self::LocalSearch => Maximizer::LocalSearch,
            Self::Greedy => Maximizer::Greedy,
            Self::Exact if count <= limits::EXACT_SELECTIONS => Maximizer::Exact,
            Self::Exact => {
                return Err(ExperimentError::config(
                    "experiment.decide",
                    format!(
                        "\"exact\" would walk more than {} sets (every set of at most {n_g} of {n_tours} tours); use \"auto\" or \"local-search\", or a setting with fewer UGVs",
                        limits::EXACT_SELECTIONS
                    ),
                ));
            }
        })
    }
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        Self {
            settings: vec![[6, 3], [10, 3], [15, 4]],
            seeds: 10,
            first_seed: 0,
            train_contexts: 200,
            val_contexts: 50,
            test_contexts: 100,
            fit_rollouts: 100,
            eval_rollouts: 200,
            fit_selections: 60,
            ridge: 0.01,
            random_selections: 100,
            decide: Decide::Auto,
            structured: true,
        }
    }
}

/// `experiment.settings`: a list of `[n_a, n_g]` pairs, each exactly two numbers (a third would
/// otherwise be dropped without a word).
fn pairs<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<[usize; 2]>, D::Error> {
    let lists = Vec::<Vec<usize>>::deserialize(d)?;
    lists
        .into_iter()
        .enumerate()
        .map(|(i, l)| {
            <[usize; 2]>::try_from(l.as_slice()).map_err(|_| {
                serde::de::Error::custom(format!(
                    "settings[{i}] = {l:?}: each setting is a pair [n_a, n_g]"
                ))
            })
        })
        .collect()
}

/// The range of every size an experiment config may give (see also
/// [`dol_sim::config::limits`] for the world's).
pub mod limits {
    /// `experiment.seeds`.
    pub const SEEDS: (usize, usize) = (1, 10_000);
    /// `experiment.train_contexts`, `val_contexts`, `test_contexts`.
    pub const CONTEXTS: (usize, usize) = (1, 100_000);
    /// `experiment.fit_rollouts`, `eval_rollouts`.
    pub const ROLLOUTS: (usize, usize) = (1, 100_000);
    /// `experiment.fit_selections` (0: single tours only), `random_selections`.
    pub const SELECTIONS: (usize, usize) = (0, 100_000);
    /// `experiment.ridge`.
    pub const RIDGE: (f64, f64) = (0.0, 1e6);
    /// `experiment.settings`: how many (each a table of its own).
    pub const SETTINGS: usize = 100;
    /// Selections of `n_g` tours beyond which `experiment.decide` does not enumerate (C(30, 4) =
    /// 27 405 is within; each decision then visits every selection once).
    pub const EXACT_SELECTIONS: u128 = 100_000;
    /// Landings a cell keeps in memory: contexts × rollouts × UAVs over the splits and the test
    /// contexts' fresh rollouts (each about 64 bytes): the simulator's own limit of one
    /// simulation, [`dol_sim::config::limits::LANDINGS`] (2 × 10⁷, 1.3 GB).
    pub const LANDINGS: u128 = dol_sim::config::limits::LANDINGS;
}

impl ExperimentConfig {
    /// Checks the options against their [`limits`].
    pub fn validate(&self) -> Result<()> {
        use limits::*;
        let counts = [
            ("experiment.seeds", self.seeds, SEEDS),
            ("experiment.train_contexts", self.train_contexts, CONTEXTS),
            ("experiment.val_contexts", self.val_contexts, CONTEXTS),
            ("experiment.test_contexts", self.test_contexts, CONTEXTS),
            ("experiment.fit_rollouts", self.fit_rollouts, ROLLOUTS),
            ("experiment.eval_rollouts", self.eval_rollouts, ROLLOUTS),
            ("experiment.fit_selections", self.fit_selections, SELECTIONS),
            (
                "experiment.random_selections",
                self.random_selections,
                (1, SELECTIONS.1),
            ),
        ];
        for (field, v, (lo, hi)) in counts {
            if !(lo..=hi).contains(&v) {
                return Err(ExperimentError::config(
                    field.to_string(),
                    format!("{v} must be a whole number in [{lo}, {hi}]"),
                ));
            }
        }
        if self.first_seed.checked_add(self.seeds as u64 - 1).is_none() {
            return Err(ExperimentError::config(
                "experiment.first_seed",
                format!(
                    "{} + {} seeds runs past the largest seed {}",
                    self.first_seed,
                    self.seeds,
                    u64::MAX
                ),
            ));
        }
        if self.settings.is_empty() {
            return Err(ExperimentError::config(
                "experiment.settings",
                "needs at least one [n_a, n_g] pair".to_string(),
            ));
        }
        if self.settings.len() > SETTINGS {
            return Err(ExperimentError::config(
                "experiment.settings",
                format!("{} settings, more than {SETTINGS}", self.settings.len()),
            ));
        }
        for (i, s) in self.settings.iter().enumerate() {
            if let Some(j) = self.settings[..i].iter().position(|t| t == s) {
                return Err(ExperimentError::config(
                    format!("experiment.settings[{i}]"),
                    format!(
                        "{s:?} is settings[{j}] again (each setting is run once; give it more seeds instead)"
                    ),
                ));
            }
        }
        let (lo, hi) = dol_sim::config::limits::UAVS;
        for (i, s) in self.settings.iter().enumerate() {
            if s[0] == 0 || s[1] == 0 {
                return Err(ExperimentError::config(
                    format!("experiment.settings[{i}]"),
                    "n_a and n_g must be at least 1".to_string(),
                ));
            }
            if !(lo..=hi).contains(&s[0]) {
                return Err(ExperimentError::config(
                    format!("experiment.settings[{i}]"),
                    format!("n_a = {} must lie in [{lo}, {hi}]", s[0]),
                ));
            }
            let contexts = (self.train_contexts + self.val_contexts + self.test_contexts) as u128;
            let landings = (contexts * self.fit_rollouts as u128
                + self.test_contexts as u128 * self.eval_rollouts as u128)
                * s[0] as u128;
            if landings > LANDINGS {
                return Err(ExperimentError::Config {
                    field: format!(
                        "experiment.*_contexts`, `fit_rollouts`, `eval_rollouts` and `settings[{i}]"
                    ),
                    reason: format!(
                        "a cell would hold {landings} landings in memory, more than {LANDINGS}"
                    ),
                });
            }
        }
        let (lo, hi) = RIDGE;
        if !(self.ridge.is_finite() && (lo..=hi).contains(&self.ridge)) {
            return Err(ExperimentError::config(
                "experiment.ridge",
                format!("{:?} must lie in [{lo}, {hi}]", self.ridge),
            ));
        }
        Ok(())
    }
}

/// Everything `dol reproduce` runs from: the world, the experiment and the training options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ReproConfig {
    /// The world (`n_uavs` and `n_ugvs` are set per setting).
    pub world: WorldConfig,
    /// The experiment.
    pub experiment: ExperimentConfig,
    /// Training, identical for every method.
    pub train: TrainConfig,
}

impl ReproConfig {
    /// The `--quick` variant: small enough for CI.
    #[must_use]
    pub fn quick(mut self) -> Self {
        let e = &mut self.experiment;
        e.seeds = e.seeds.min(2);
        e.train_contexts = 40;
        e.val_contexts = 10;
        e.test_contexts = 10;
        e.fit_rollouts = 20;
        e.eval_rollouts = 30;
        e.fit_selections = 30;
        e.random_selections = 20;
        self.train.epochs = self.train.epochs.min(5);
        self
    }

    /// Validates every part; the world's fields are named with their `world.` table.
    pub fn validate(&self) -> Result<()> {
        self.world.validate().map_err(|e| match e {
            dol_sim::SimError::Config { field, reason } => {
                ExperimentError::config(format!("world.{field}"), reason)
            }
            other => other.into(),
        })?;
        self.experiment.validate()?;
        self.train.validate()?;
        for (i, s) in self.experiment.settings.iter().enumerate() {
            self.check_setting(Setting::of(*s))
                .map_err(|e| ExperimentError::InField {
                    field: format!("experiment.settings[{i}]"),
                    inner: Box::new(e),
                })?;
        }
        Ok(())
    }

    /// Checks that `setting` fits the world: `n_g` tours can be chosen from the candidates, and
    /// `experiment.decide` can decide among them.
    ///
    /// # Errors
    /// `n_g` above `world.tours().n_candidates`; `decide = "exact"` beyond its limit.
    pub fn check_setting(&self, setting: Setting) -> Result<()> {
        let (lo, hi) = dol_sim::config::limits::UAVS;
        if !(lo..=hi).contains(&setting.n_a) {
            return Err(ExperimentError::Setting {
                n_a: setting.n_a,
                n_g: setting.n_g,
                reason: format!(
                    "n_a = {} must be a whole number in [{lo}, {hi}]",
                    setting.n_a
                ),
            });
        }
        if setting.n_g > self.world.tours.n_candidates {
            return Err(ExperimentError::Setting {
                n_a: setting.n_a,
                n_g: setting.n_g,
                reason: format!(
                    "n_g = {} exceeds the {} candidate tours (`world.tours.n_candidates`)",
                    setting.n_g, self.world.tours.n_candidates
                ),
            });
        }
        self.experiment
            .decide
            .maximizer(self.world.tours.n_candidates, setting.n_g)?;
        Ok(())
    }

    /// The settings of `experiment.settings`.
    #[must_use]
    pub fn settings(&self) -> Vec<Setting> {
        self.experiment
            .settings
            .iter()
            .map(|&s| Setting::of(s))
            .collect()
    }
}

/// The bundled clustered scenario (`configs/clustered.toml`).
pub const CLUSTERED_CONFIG: &str = include_str!("../../../configs/clustered.toml");

/// The bundled scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Scenario {
    /// The paper's: UAV circles anywhere in the area, 9 parts (`configs/reproduce.toml`).
    Paper,
    /// Circles within 3 km of a mission centre, one part per road vertex
    /// (`configs/clustered.toml`).
    Clustered,
}

impl Scenario {
    /// Both, in the order `dol reproduce` runs them.
    pub const ALL: [Self; 2] = [Self::Paper, Self::Clustered];

    /// The name of its output folder and table.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Clustered => "clustered",
        }
    }

    /// Its config.
    ///
    /// # Errors
    /// A bundled file that does not parse (a test keeps them parsing).
    pub fn config(self) -> Result<ReproConfig> {
        Ok(match self {
            Self::Paper => ReproConfig::default(),
            Self::Clustered => {
                toml::from_str(CLUSTERED_CONFIG).map_err(|e| ExperimentError::Parse {
                    name: "the bundled configs/clustered.toml".into(),
                    reason: dol_sim::config::toml_reason(&e),
                })?
            }
        })
    }
}

/// The name and config of a run: `--config FILE` (named after the file) or a bundled scenario.
///
/// # Errors
/// As [`load`] and [`Scenario::config`].
pub fn named(
    path: Option<&Path>,
    scenario: Scenario,
    quick: bool,
) -> Result<(String, ReproConfig)> {
    let (name, config) = match path {
        Some(p) => (
            p.file_stem()
                .map_or_else(|| "custom".into(), |s| s.to_string_lossy().into_owned()),
            load(Some(p), false)?,
        ),
        None => (scenario.name().into(), scenario.config()?),
    };
    Ok((name, if quick { config.quick() } else { config }))
}

/// `reason` with a word for the usual mix-ups: a world config (`dol simulate`'s, tables `[road]`,
/// `[uav]`, …) given where an experiment config is read, or the removed `train.seed`.
fn with_hint(reason: String) -> String {
    let world_table = [
        "road",
        "partition",
        "tours",
        "uav",
        "wind",
        "energy",
        "recharge",
    ]
    .iter()
    .find(|t| reason.contains(&format!("unknown field `{t}`")));
    // `train.seed` was a field until the seed became the trainers' argument: the pipeline
    // replaced it by the cell's seed, so it never did anything.
    let train_seed = reason.contains("unknown field `seed`") && reason.contains("`warm_start`");
    match world_table {
        Some(t) => format!(
            "{reason}\nthis looks like a world config (`dol simulate --config` reads those): in an experiment config its tables go under [world], e.g. [world.{t}] instead of [{t}]"
        ),
        None if train_seed => format!(
            "{reason}\ntrain.seed is gone: every network, shuffle and sample of a cell draws from the cell's seed (experiment.first_seed plus its index), which train.seed never changed; delete the line"
        ),
        None => reason,
    }
}

/// Reads an experiment config from `path` (TOML), or the bundled defaults without one; `--quick`
/// shrinks it. Validation is the caller's, after its own overrides ([`ReproConfig::validate`]).
///
/// # Errors
/// An unreadable file or a TOML error (naming the file, the line and the field).
pub fn load(path: Option<&Path>, quick: bool) -> Result<ReproConfig> {
    let config = match path {
        Some(p) => {
            let text =
                dol_sim::config::read_config_text(p).map_err(|source| ExperimentError::Io {
                    path: p.to_path_buf(),
                    source,
                })?;
            let mut c =
                toml::from_str::<ReproConfig>(&text).map_err(|e| ExperimentError::Parse {
                    name: format!("config {}", p.display()),
                    reason: with_hint(dol_sim::config::toml_reason(&e)),
                })?;
            c.world.resolve_paths(p, "world.")?;
            c
        }
        None => ReproConfig::default(),
    };
    Ok(if quick { config.quick() } else { config })
}

/// One `(n_a, n_g)` setting: UAVs and UGVs. On the command line, `n_a,n_g` (`--setting 10,3`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Setting {
    /// UAVs.
    pub n_a: usize,
    /// UGVs: tours chosen per context.
    pub n_g: usize,
}

impl Setting {
    /// The setting of a config's `experiment.settings` entry.
    #[must_use]
    pub fn of(pair: [usize; 2]) -> Self {
        Self {
            n_a: pair[0],
            n_g: pair[1],
        }
    }

    /// The world of this setting: `config.world` with `n_uavs = n_a` and `n_ugvs = n_g`.
    ///
    /// # Errors
    /// Any world-building error (naming the config field).
    pub fn world(self, config: &ReproConfig) -> Result<World> {
        let mut w = config.world.clone();
        w.uav.n_uavs = self.n_a;
        w.recharge.n_ugvs = self.n_g;
        Ok(World::new(&w)?)
    }
}

impl FromStr for Setting {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let parse = |p: &str| p.parse::<usize>().ok().filter(|&v| v > 0);
        match parts.as_slice() {
            [a, g] => match (parse(a), parse(g)) {
                (Some(n_a), Some(n_g)) => Ok(Self { n_a, n_g }),
                _ => Err(format!("`{s}`: n_a and n_g must be positive whole numbers")),
            },
            _ => Err(format!("`{s}`: expected two numbers n_a,n_g (e.g. 10,3)")),
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "n_a = {}, n_g = {}", self.n_a, self.n_g)
    }
}

#[cfg(test)]
mod tests {
    //! Fuzzing experiment configs: TOML with every experiment and training field in and out of
    //! its range, and world fields beside them.

    use proptest::prelude::*;

    use super::*;

    /// Every numeric field of an experiment config, with its table.
    const FIELDS: [(&str, &str); 25] = [
        ("experiment", "seeds"),
        ("experiment", "first_seed"),
        ("experiment", "train_contexts"),
        ("experiment", "val_contexts"),
        ("experiment", "test_contexts"),
        ("experiment", "fit_rollouts"),
        ("experiment", "eval_rollouts"),
        ("experiment", "fit_selections"),
        ("experiment", "ridge"),
        ("experiment", "random_selections"),
        ("train", "epochs"),
        ("train", "batch"),
        ("train", "lr"),
        ("train", "samples"),
        ("train", "epsilon"),
        ("train", "hidden"),
        ("train", "mse_weight"),
        ("train", "exact_max_outcomes"),
        ("train", "pfyl_sigma"),
        ("train", "landing_lr"),
        ("train", "landing_hidden"),
        ("train", "landing_reach_margin_m"),
        ("world.uav", "radius_min_m"),
        ("world.road", "grid_size"),
        ("world.tours", "n_candidates"),
    ];

    fn value() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("0".to_string()),
            Just("1".to_string()),
            Just("-1".to_string()),
            Just("2.5".to_string()),
            Just("1e300".to_string()),
            Just("nan".to_string()),
            Just("inf".to_string()),
            Just("18446744073709551615".to_string()),
            Just("100000000".to_string()),
            Just("\"text\"".to_string()),
            Just("[1, 2]".to_string()),
            (1u64..500).prop_map(|v| v.to_string()),
        ]
    }

    fn settings() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("[[6, 3]]".to_string()),
            Just("[[6, 3, 1]]".to_string()),
            Just("[[0, 3]]".to_string()),
            Just("[[10000000, 3]]".to_string()),
            Just("[[6, 100]]".to_string()),
            Just("[]".to_string()),
            Just("[6, 3]".to_string()),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(500)
        ))]

        #[test]
        fn experiment_configs_are_accepted_or_refused_naming_a_field(
            picks in proptest::collection::vec((0..FIELDS.len(), value()), 0..6),
            setting in proptest::option::of(settings()),
        ) {
            let mut tables: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
            for (i, v) in &picks {
                let (table, key) = FIELDS[*i];
                let lines = tables.entry(table).or_default();
                if !lines.iter().any(|l| l.starts_with(&format!("{key} ="))) {
                    lines.push(format!("{key} = {v}"));
                }
            }
            if let Some(s) = &setting {
                tables.entry("experiment").or_default().push(format!("settings = {s}"));
            }
            let text: String = tables
                .iter()
                .map(|(t, lines)| format!("[{t}]\n{}\n", lines.join("\n")))
                .collect();
            match toml::from_str::<ReproConfig>(&text) {
                Err(e) => {
                    let m = e.to_string();
                    prop_assert!(m.contains("TOML parse error at line"), "{text}\n{m}");
                }
                Ok(config) => {
                    if let Err(e) = config.validate() {
                        let m = format!("{e:#}");
                        prop_assert!(m.contains("config field `"), "{text}\n{m}");
                    } else {
                        // Accepted: every size within its limits, so a cell fits in memory.
                        let e = &config.experiment;
                        prop_assert!(e.seeds <= limits::SEEDS.1);
                        prop_assert!(config.train.hidden <= 4096);
                        prop_assert!(e.first_seed.checked_add(e.seeds as u64 - 1).is_some());
                    }
                }
            }
        }
    }
}
