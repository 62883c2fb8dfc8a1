//! The mobile-charging world: its contexts, rollouts and recharges, from a config or a data
//! folder.

use dol_sim::{Context, RechargeTable, Rollouts};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::args::{
    bad, chain, floats, lib, matrix, selection, shown, text, whole, whole_list, whole_or,
};
use crate::objectives::{PyCoverageFamily, PyDecayFamily};

/// A mobile-charging world: the road network, its partition, the candidate tours; one setting
/// (UAVs, UGVs) of an experiment config.
#[pyclass(name = "World", module = "dol", frozen)]
pub(crate) struct PyWorld {
    world: dol_sim::World,
    config: dol_experiment::config::ReproConfig,
    setting: dol_experiment::config::Setting,
    /// What its rollouts carry to be recognised: a hash of the world's config and setting.
    fingerprint: u64,
}

/// A context: the UAVs' circles and the wind.
#[pyclass(name = "Context", module = "dol", frozen)]
#[derive(Clone)]
pub(crate) struct PyContext {
    inner: Context,
}

#[pymethods]
impl PyContext {
    /// The context vector `z = [C_x¹, C_y¹, r¹, …, C_xⁿ, C_yⁿ, rⁿ, a, b, ω_o]`.
    fn features<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.features().into_pyarray(py)
    }

    /// The circles `(n_uavs, 3)`: centre x, centre y, radius (m).
    fn circles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = &self.inner.circles;
        Array2::from_shape_fn((c.len(), 3), |(i, j)| match j {
            0 => c[i].centre_m[0],
            1 => c[i].centre_m[1],
            _ => c[i].radius_m,
        })
        .into_pyarray(py)
    }
}

/// Rollouts of one context: where and when each UAV landed.
#[pyclass(name = "Rollouts", module = "dol", frozen)]
pub(crate) struct PyRollouts {
    inner: Rollouts,
    /// The fingerprint of the world that simulated them.
    world: u64,
}

#[pymethods]
impl PyRollouts {
    /// `(rollouts, uavs)` landing vertex, −1 where a UAV was stranded or never triggered.
    fn landing_vertex<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let r = &self.inner;
        Array2::from_shape_fn((r.n_rollouts, r.n_uavs), |(i, u)| {
            r.landings[i * r.n_uavs + u].vertex.map_or(-1, |v| v as i64)
        })
        .into_pyarray(py)
    }

    /// `(rollouts, uavs)` landing time (s).
    fn landing_time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let r = &self.inner;
        Array2::from_shape_fn((r.n_rollouts, r.n_uavs), |(i, u)| {
            r.landings[i * r.n_uavs + u].time_s
        })
        .into_pyarray(py)
    }
}

/// An experiment config read from the file `path`, errors naming `arg`.
pub(crate) fn config_file(
    path: &str,
    arg: &'static str,
) -> PyResult<dol_experiment::config::ReproConfig> {
    dol_experiment::config::load(Some(std::path::Path::new(path)), false)
        .map_err(|e| bad(arg, chain(&e)))
}

impl PyWorld {
    /// A selection of this world's tours: distinct indices, at most `n_g` (its UGVs).
    fn tours_of(&self, selection: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
        let s = self::selection(selection, "selection", self.world.tours().len())?;
        if s.len() > self.setting.n_g {
            return Err(bad(
                "selection",
                format!(
                    "{} tours, but this World has n_g = {} UGVs to drive them",
                    s.len(),
                    self.setting.n_g
                ),
            ));
        }
        Ok(s)
    }

    /// The timed family's events up to `horizon_s`, which must be a positive finite number.
    fn events(&self, horizon_s: &Bound<'_, PyAny>) -> PyResult<dol_learn::TimeEvents> {
        let h: f64 = horizon_s
            .extract()
            .map_err(|_| bad("horizon_s", format!("{} is not a number", shown(horizon_s))))?;
        if !(h.is_finite() && h > 0.0 && h <= 1e9) {
            return Err(bad(
                "horizon_s",
                format!("{h} is out of range: a horizon is in (0, 1e9] seconds"),
            ));
        }
        dol_experiment::pipeline::timed_events(&self.world, h)
            .map_err(|e| bad("horizon_s", chain(&e)))
    }

    /// `rollouts` as rollouts this World simulated; an error naming `rollouts` for another
    /// object, or another World's rollouts.
    fn own<'a>(&self, rollouts: &'a Bound<'_, PyAny>) -> PyResult<&'a PyRollouts> {
        let rollouts = rollouts.cast::<PyRollouts>().map_err(|_| {
            bad(
                "rollouts",
                format!("{} is not a dol.Rollouts", shown(rollouts)),
            )
        })?;
        let rollouts = rollouts.get();
        let n = self.world.road().n_vertices();
        if rollouts.world != self.fingerprint
            || rollouts.inner.n_uavs != self.setting.n_a
            || rollouts
                .inner
                .landings
                .iter()
                .any(|l| l.vertex.is_some_and(|v| v >= n))
        {
            return Err(bad(
                "rollouts",
                format!(
                    "these rollouts were simulated by a World of another config or setting ({} UAVs; this World has {} UAVs over {n} road vertices); simulate them with this World",
                    rollouts.inner.n_uavs, self.setting.n_a
                ),
            ));
        }
        Ok(rollouts)
    }

    /// The world of `setting` (default `(10, 3)`) in `cfg`, checked as the CLI checks it.
    fn build(
        cfg: dol_experiment::config::ReproConfig,
        setting: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let setting: (usize, usize) = match setting {
            None => (10, 3),
            Some(s) => {
                let v = whole_list(s, "setting", u64::MAX)?;
                let [a, g] = v.as_slice() else {
                    return Err(bad(
                        "setting",
                        format!("{} is not a pair (n_a, n_g)", shown(s)),
                    ));
                };
                (*a as usize, *g as usize)
            }
        };
        Self::of_setting(cfg, setting)
    }

    /// An experiment config given as `World(config=…)` takes it: TOML text, a path, or `None`.
    fn config_of(
        config: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<dol_experiment::config::ReproConfig> {
        let config = config.map(|c| text(c, "config")).transpose()?;
        // A string of one line ending in `.toml` is meant as a path: a missing file is then
        // named as such, not parsed as TOML.
        if let Some(c) = config.as_deref()
            && !c.contains('\n')
            && c.trim_end().ends_with(".toml")
            && !std::path::Path::new(c).is_file()
        {
            return Err(bad("config", format!("{c} is not a file")));
        }
        Ok(match config.as_deref() {
            None => dol_experiment::config::ReproConfig::default(),
            Some(c) if std::path::Path::new(c).is_file() => config_file(c, "config")?,
            Some(text) => toml::from_str(text).map_err(|e| bad("config", e))?,
        })
    }

    /// The world of `(n_a, n_g)` in `cfg`, checked as the CLI checks it.
    fn of_setting(
        cfg: dol_experiment::config::ReproConfig,
        setting: (usize, usize),
    ) -> PyResult<Self> {
        cfg.validate().map_err(|e| bad("config", chain(&e)))?;
        let s = dol_experiment::config::Setting {
            n_a: setting.0,
            n_g: setting.1,
        };
        if s.n_a == 0 || s.n_g == 0 {
            return Err(bad("setting", "n_a and n_g must be at least 1"));
        }
        cfg.check_setting(s)
            .map_err(|e| bad("setting", chain(&e)))?;
        let world = s.world(&cfg).map_err(|e| bad("config", chain(&e)))?;
        // Within one process: std's SipHash with its fixed keys, over the config as Debug prints it.
        let mut h = std::hash::DefaultHasher::new();
        std::hash::Hash::hash(&format!("{:?} {:?}", world.config(), s), &mut h);
        Ok(Self {
            world,
            config: cfg,
            setting: s,
            fingerprint: std::hash::Hasher::finish(&h),
        })
    }
}

#[pymethods]
impl PyWorld {
    /// The world of `setting = (n_a, n_g)` in an experiment config: TOML text, a path to a TOML
    /// file, or `None` for the bundled paper scenario (as `dol generate --config`). A string is
    /// a path when a file of that name exists (or when it is one line ending in `.toml`), else
    /// TOML text; `World.from_file` and `World.from_toml` say which without guessing.
    #[new]
    #[pyo3(signature = (config = None, setting = None))]
    fn new(
        config: Option<&Bound<'_, PyAny>>,
        setting: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let cfg = Self::config_of(config)?;
        Self::build(cfg, setting)
    }

    /// The world of `setting` in the experiment config file `path` (a `str` or `os.PathLike`);
    /// road CSV paths in it are relative to the file, as for `dol reproduce --config`.
    #[staticmethod]
    #[pyo3(signature = (path, setting = None))]
    fn from_file(path: &Bound<'_, PyAny>, setting: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let os = path.py().import("os")?;
        let fspath = os
            .call_method1("fspath", (path,))
            .map_err(|_| bad("path", format!("{} is not a path", shown(path))))?;
        let p = text(&fspath, "path")?;
        if !std::path::Path::new(&p).is_file() {
            return Err(bad("path", format!("{p} is not a file")));
        }
        Self::build(config_file(&p, "path")?, setting)
    }

    /// The world of `setting` on the road network of an OpenStreetMap extract (`.osm.pbf` or
    /// `.osm` XML, a `str` or `os.PathLike`), as `dol import-osm` reads it: the experiment
    /// `config` (as `World(config=…)`; default: the bundled paper scenario) with `road.osm` set
    /// to `path`, the depot at the vertex `depot` (an OSM node id; default: the vertex nearest
    /// the centre), `highways` the classes a UGV may drive (default: osmnx's `drive` classes)
    /// and `bbox = (lon_min, lat_min, lon_max, lat_max)` a crop.
    #[staticmethod]
    #[pyo3(signature = (path, setting = None, config = None, depot = None, highways = None, bbox = None))]
    fn from_osm(
        path: &Bound<'_, PyAny>,
        setting: Option<&Bound<'_, PyAny>>,
        config: Option<&Bound<'_, PyAny>>,
        depot: Option<&Bound<'_, PyAny>>,
        highways: Option<&Bound<'_, PyAny>>,
        bbox: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let os = path.py().import("os")?;
        let fspath = os
            .call_method1("fspath", (path,))
            .map_err(|_| bad("path", format!("{} is not a path", shown(path))))?;
        let p = std::path::PathBuf::from(text(&fspath, "path")?);
        if !p.is_file() {
            return Err(bad("path", format!("{} is not a file", p.display())));
        }
        let mut cfg = Self::config_of(config)?;
        let road = &mut cfg.world.road;
        road.osm = Some(std::path::absolute(&p).map_err(|e| bad("path", e))?);
        road.nodes_csv = None;
        road.edges_csv = None;
        road.depot_id = match depot {
            None => 0,
            Some(d) => d.extract::<i64>().map_err(|_| {
                bad(
                    "depot",
                    format!(
                        "{} is not an OSM node id (a whole number in [{}, {}])",
                        shown(d),
                        i64::MIN,
                        i64::MAX
                    ),
                )
            })?,
        };
        road.osm_highways = highways
            .map(|h| {
                h.extract::<Vec<String>>()
                    .map_err(|_| bad("highways", format!("{} is not a list of str", shown(h))))
            })
            .transpose()?;
        road.osm_bbox = bbox
            .map(|b| {
                let (_, v) = floats(b, "bbox", 1)?;
                <[f64; 4]>::try_from(v.as_slice()).map_err(|_| {
                    bad(
                        "bbox",
                        format!(
                            "{} numbers: bbox is (lon_min, lat_min, lon_max, lat_max)",
                            v.len()
                        ),
                    )
                })
            })
            .transpose()?;
        Self::build(cfg, setting)
    }

    /// The world of `setting` in an experiment config given as TOML text.
    #[staticmethod]
    #[pyo3(signature = (text, setting = None))]
    fn from_toml(text: &Bound<'_, PyAny>, setting: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let t = self::text(text, "text")?;
        let cfg = toml::from_str(&t).map_err(|e| bad("text", dol_sim::config::toml_reason(&e)))?;
        Self::build(cfg, setting)
    }

    /// The world a data folder of `dol generate` was made in: its `config.toml` (the config,
    /// `n_a`, `n_g`), with the road CSVs it names.
    #[staticmethod]
    fn from_data_folder(path: &Bound<'_, PyAny>) -> PyResult<Self> {
        let dir = check_data_folder(path)?;
        let file = std::path::Path::new(&dir).join("config.toml");
        let t = dol_sim::config::read_config_text(&file)
            .map_err(|e| bad("path", format!("cannot read {}: {e}", file.display())))?;
        let made = dol_experiment::store::data::DataConfig::from_toml(&t).map_err(|e| {
            bad(
                "path",
                format!("{}: {}", file.display(), dol_sim::config::toml_reason(&e)),
            )
        })?;
        Self::of_setting(made.config, (made.n_a, made.n_g))
    }

    /// The expected number of UAVs recharged by the tours `selection` over landings given as
    /// arrays (rollouts × UAVs: the vertex, −1 where stranded, and the time in seconds), under
    /// this world's `recharge.mode`, exactly as `dol evaluate` counts them.
    fn recharged(
        &self,
        landing_vertex: &Bound<'_, PyAny>,
        landing_time_s: &Bound<'_, PyAny>,
        selection: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let vertex = matrix(landing_vertex, "landing_vertex")?;
        let time = matrix(landing_time_s, "landing_time_s")?;
        if vertex.dim() != time.dim() {
            return Err(bad(
                "landing_time_s",
                format!(
                    "has shape {:?}, landing_vertex {:?}",
                    time.shape(),
                    vertex.shape()
                ),
            ));
        }
        let (r, u) = vertex.dim();
        if r == 0 {
            return Err(bad(
                "landing_vertex",
                "holds no rollout: an expected number recharged needs at least one",
            ));
        }
        if u != self.setting.n_a {
            return Err(bad(
                "landing_vertex",
                format!(
                    "has {u} UAVs per rollout; this World has {}",
                    self.setting.n_a
                ),
            ));
        }
        let n = self.world.road().n_vertices();
        let mut landings = Vec::with_capacity(r * u);
        for ((&v, &t), k) in vertex.iter().zip(&time).zip(0..) {
            if v.fract() != 0.0 || v < -1.0 || v >= n as f64 {
                return Err(bad(
                    "landing_vertex",
                    format!("entry {k} (flat) = {v} is neither a vertex in 0..{n} nor −1"),
                ));
            }
            if t < 0.0 {
                return Err(bad(
                    "landing_time_s",
                    format!("entry {k} (flat) = {t} is negative"),
                ));
            }
            landings.push(dol_sim::Landing::recorded(
                (v >= 0.0).then_some(v as usize),
                t,
            ));
        }
        let rollouts = Rollouts {
            n_rollouts: r,
            n_uavs: u,
            landings,
        };
        let s = self.tours_of(selection)?;
        let rc = &self.world.config().recharge;
        Ok(RechargeTable::new(&self.world, &rollouts, rc.mode, rc.max_wait_s).expected(&s))
    }

    /// Number of road vertices.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.world.road().n_vertices()
    }

    /// Number of candidate tours.
    #[getter]
    fn n_tours(&self) -> usize {
        self.world.tours().len()
    }

    /// UGVs: tours chosen per context.
    #[getter]
    fn n_g(&self) -> usize {
        self.setting.n_g
    }

    /// The vertices' coordinates `(V, 2)` (m).
    fn vertex_xy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let xy = self.world.road().xy();
        Array2::from_shape_fn((xy.len(), 2), |(i, j)| xy[i][j]).into_pyarray(py)
    }

    /// The part of each vertex `(V,)`.
    fn vertex_part<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        Array1::from_iter(self.world.partition().part.iter().map(|&p| p as i64)).into_pyarray(py)
    }

    /// The road vertices each tour visits (sorted, distinct), one array per tour.
    fn tour_vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let arrays: Vec<Bound<'py, PyArray1<i64>>> = self
            .world
            .tours()
            .iter()
            .map(|t| Array1::from_iter(t.vertices.iter().map(|&v| v as i64)).into_pyarray(py))
            .collect();
        PyList::new(py, arrays)
    }

    /// The tours' counts per part `(tours, parts)`: what `DecayFamily` is built from.
    fn counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let c = self.world.count_vectors();
        let parts = c.first().map_or(0, Vec::len);
        Array2::from_shape_fn((c.len(), parts), |(t, p)| i64::from(c[t][p])).into_pyarray(py)
    }

    /// The objective family of this world (the paper's Γ).
    fn family(&self) -> PyResult<PyDecayFamily> {
        Ok(PyDecayFamily {
            inner: dol_experiment::pipeline::family_of(&self.world).map_err(|e| bad("world", e))?,
        })
    }

    /// The contexts of a cell with seed `seed`, as `dol generate` draws them:
    /// `(train, val, test)` lists with the config's sizes.
    fn contexts(
        &self,
        seed: &Bound<'_, PyAny>,
    ) -> PyResult<(Vec<PyContext>, Vec<PyContext>, Vec<PyContext>)> {
        let seed = whole(seed, "seed", 0, u64::MAX)?;
        let [a, b, c] =
            dol_experiment::pipeline::contexts(&self.world, &self.config.experiment, seed);
        let wrap = |v: Vec<Context>| v.into_iter().map(|inner| PyContext { inner }).collect();
        Ok((wrap(a), wrap(b), wrap(c)))
    }

    /// Rollouts of `context`: `rollouts` flights of every UAV from the stream `(seed, index)`.
    /// `dol generate` uses index `2 (first + i)` for the fit rollouts of context `i` of a split and
    /// `2 (first + i) + 1` for the test contexts' evaluation, with `first` = 0, 2²⁰, 2²¹ for
    /// train, val, test (`split_offset`).
    #[pyo3(signature = (context, rollouts, seed = None, index = None))]
    fn simulate(
        &self,
        py: Python<'_>,
        context: &Bound<'_, PyAny>,
        rollouts: &Bound<'_, PyAny>,
        seed: Option<&Bound<'_, PyAny>>,
        index: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyRollouts> {
        let context = context.cast::<PyContext>().map_err(|_| {
            bad(
                "context",
                format!("{} is not a dol.Context", shown(context)),
            )
        })?;
        let (lo, hi) = dol_sim::config::limits::ROLLOUTS;
        let rollouts = whole(rollouts, "rollouts", lo as u64, hi as u64)? as usize;
        let seed = whole_or(seed, "seed", 0, (0, u64::MAX))?;
        let index = whole_or(index, "index", 0, (0, u64::MAX))?;
        let ctx = context.get().inner.clone();
        if let Err((i, why)) = self.world.check_features(&ctx.features(), self.setting.n_a) {
            return Err(bad(
                "context",
                format!(
                    "not a context of this World (entry {i} of its features: {why}); draw it with this World's contexts()"
                ),
            ));
        }
        let landings = rollouts as u128 * ctx.circles.len() as u128;
        if landings > dol_experiment::config::limits::LANDINGS {
            return Err(bad(
                "rollouts",
                format!(
                    "{rollouts} rollouts of {} UAVs are {landings} landings, more than {} (as dol's configs)",
                    ctx.circles.len(),
                    dol_experiment::config::limits::LANDINGS
                ),
            ));
        }
        let r = py
            .detach(|| dol_sim::simulate(&self.world, &ctx, rollouts, seed, index))
            .map_err(|e| bad("context", e))?;
        Ok(PyRollouts {
            inner: r,
            world: self.fingerprint,
        })
    }

    /// The landing family of this world: its tours (the items) covering the road vertices they
    /// visit (the elements), so that `f(S, w)` is the weight of the vertices `S` visits.
    fn landing_family(&self) -> PyResult<PyCoverageFamily> {
        Ok(PyCoverageFamily {
            inner: dol_experiment::pipeline::landing_family(&self.world)
                .map_err(|e| bad("world", e))?,
        })
    }

    /// The landing family's true weights over `rollouts` of one context: the expected number
    /// of UAVs landing at each road vertex (stranded UAVs left out). In coverage mode,
    /// `landing_family().value(S, w)` is then the expected number recharged by `S` exactly.
    fn landing_weights<'py>(
        &self,
        rollouts: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let py = rollouts.py();
        let rollouts = self.own(rollouts)?;
        let n = self.world.road().n_vertices();
        let vertices: Vec<Option<usize>> =
            rollouts.inner.landings.iter().map(|l| l.vertex).collect();
        let landings = dol_learn::Landings::from_rollouts(&vertices, rollouts.inner.n_uavs, n)
            .map_err(lib("rollouts"))?;
        Ok(landings.expected_per_vertex(n).into_pyarray(py))
    }

    /// The timed landing family of this world (recharge mode "timed"): per road vertex, events
    /// of landing time between the moments any tour's service of the vertex starts or stops
    /// (up to `horizon_s`; a later landing counts in the vertex's last event), each tour
    /// covering the events it serves under `recharge.max_wait_s`. With `timed_landing_weights`
    /// as weights, `value(S, w)` is the expected number `S` recharges, exactly, for landings
    /// before the horizon (the pipeline's horizon is 1.5 × the latest training landing).
    /// Returns the family and each vertex's cuts of time (seconds; events are the intervals
    /// between consecutive cuts, vertex after vertex).
    fn timed_landing_family<'py>(
        &self,
        py: Python<'py>,
        horizon_s: &Bound<'py, PyAny>,
    ) -> PyResult<(PyCoverageFamily, Bound<'py, PyList>)> {
        let events = self.events(horizon_s)?;
        let family = dol_experiment::pipeline::timed_family(&self.world, &events)
            .map_err(|e| bad("world", chain(&e)))?;
        let cuts: Vec<Bound<'py, PyArray1<f64>>> = (0..events.n_vertices())
            .map(|v| events.cuts(v).to_vec().into_pyarray(py))
            .collect();
        Ok((PyCoverageFamily { inner: family }, PyList::new(py, cuts)?))
    }

    /// The timed landing family's true weights over `rollouts` of one context: per event, the
    /// expected number of UAVs landing at its vertex within its interval of time.
    fn timed_landing_weights<'py>(
        &self,
        rollouts: &Bound<'py, PyAny>,
        horizon_s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let py = rollouts.py();
        let rollouts = self.own(rollouts)?;
        let events = self.events(horizon_s)?;
        let r = rollouts.inner.n_rollouts.max(1) as f64;
        let mut w = vec![0.0; events.n_events()];
        for l in &rollouts.inner.landings {
            if let Some(v) = l.vertex {
                w[events.event(v, l.time_s)] += 1.0 / r;
            }
        }
        Ok(w.into_pyarray(py))
    }

    /// The expected number of UAVs recharged by the tours `selection` over `rollouts`.
    fn expected_recharged(
        &self,
        rollouts: &Bound<'_, PyAny>,
        selection: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let rollouts = self.own(rollouts)?;
        let s = self.tours_of(selection)?;
        let r = &self.world.config().recharge;
        let table = RechargeTable::new(&self.world, &rollouts.inner, r.mode, r.max_wait_s);
        Ok(table.expected(&s))
    }
}

/// Checks a data folder of `dol generate` as the CLI's steps check it before reading it (every
/// file listed in its manifest, labelled by the step that writes it, unchanged, and the road
/// files it was made from unchanged), and returns its path; a `ValueError` naming the file
/// otherwise. `dol.data.DataFolder` and `World.from_data_folder` read through it.
#[pyfunction]
pub(crate) fn check_data_folder(path: &Bound<'_, PyAny>) -> PyResult<String> {
    let os = path.py().import("os")?;
    let fspath = os
        .call_method1("fspath", (path,))
        .map_err(|_| bad("path", format!("{} is not a path", shown(path))))?;
    let dir = text(&fspath, "path")?;
    dol_experiment::store::folder::verify_data_folder(std::path::Path::new(&dir))
        .map_err(|e| bad("path", chain(&e)))?;
    Ok(dir)
}

/// The stream offset of a split's first context (`"train"`, `"val"`, `"test"`).
#[pyfunction]
pub(crate) fn split_offset(split: &Bound<'_, PyAny>) -> PyResult<u64> {
    use dol_experiment::pipeline::Split;
    match text(split, "split")?.as_str() {
        "train" => Split::Train,
        "val" => Split::Val,
        "test" => Split::Test,
        other => return Err(bad("split", format!("`{other}`: train, val or test"))),
    }
    .context_number(0)
    .map_err(|e| bad("split", e))
}
