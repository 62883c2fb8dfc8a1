//! A data folder's contents: the config that made it, the shapes its arrays must have, and the
//! reading and writing of those arrays, each checked against the manifest and the shapes before
//! use. The step commands (`generate`, `fit`, `train`, `evaluate`) share it.
//!
//! A data folder holds, per split (`train`, `val`, `test`): `{split}_z.npy` (contexts × dim z),
//! `{split}_selections.npy` (contexts × F × n_g, item indices, −1 padding for single tours),
//! `{split}_values.npy` (contexts × F, the simulator's expected recharges),
//! `{split}_landing_vertex.npy` (contexts × rollouts × UAVs, −1 if stranded) and
//! `{split}_landing_time_s.npy`; for `test` also `test_eval_landing_*` from fresh rollouts;
//! `counts.npy` (tours × parts); after `fit`, `{split}_w.npy` and `{split}_r2.npy`; after `train`,
//! `model_{method}.json` and `log_{method}.csv`; after `evaluate`, `evaluation.{md,csv,json}`.
//! `config.toml` records the config that made the folder, and `manifest.json` the SHA-256 of every
//! file and the step that wrote it: each step checks every file against it before reading any
//! ([`DataFolder`](crate::store::folder::DataFolder)), and `generate` refuses a folder of another config unless `--overwrite`.

use std::path::Path;

use crate::Result;
use crate::config::{ReproConfig, Setting};
use crate::pipeline::{self, Evaluated, Model, Prepared, Split, family_of};
use crate::store::{ErrorContext as _, bail};
use dol_learn::Method;
use dol_sim::{Landing, RechargeTable, Rollouts, World};
use ndarray::{Array1, Array2, Array3};
use ndarray_npy::write_npy;
use serde::{Deserialize, Serialize};

use crate::ExperimentError;
use crate::store::output::render_atomic;

/// What a data folder was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// The UAVs.
    pub n_a: usize,
    /// The UGVs.
    pub n_g: usize,
    /// The seed of the contexts and rollouts.
    pub seed: u64,
    /// The experiment's config.
    pub config: ReproConfig,
}

impl DataConfig {
    /// A folder's `config.toml`. One written before `train.seed` was removed (it never changed a
    /// run: the cell's seed replaced it) still reads: that line is dropped.
    ///
    /// # Errors
    /// A TOML error.
    pub fn from_toml(text: &str) -> std::result::Result<Self, toml::de::Error> {
        let first = toml::from_str(text);
        let Ok(mut table) = toml::from_str::<toml::Table>(text) else {
            return first;
        };
        let train = table
            .get_mut("config")
            .and_then(|c| c.as_table_mut())
            .and_then(|c| c.get_mut("train"))
            .and_then(|t| t.as_table_mut());
        // `deny_unknown_fields`: a text with `train.seed` never parsed, so the fallback is taken
        // only for such a text (any other error keeps the line and column of the text).
        match train.and_then(|t| t.remove("seed")) {
            Some(_) => Self::deserialize(table),
            None => first,
        }
    }

    /// The folder's (n_a, n_g).
    pub fn setting(&self) -> Setting {
        Setting {
            n_a: self.n_a,
            n_g: self.n_g,
        }
    }
}

/// The file-name key of a structured row's model (`model_landing.json`,
/// `model_landing-dol.json`).
pub fn landing_key(method: Method) -> &'static str {
    if method == Method::Dol {
        "landing-dol"
    } else {
        "landing"
    }
}

/// Reads the folder's `config.toml`, rebuilds its world, and checks the world against the
/// folder's `counts.npy` (a config edited with its hash, or another version's tours, would
/// otherwise score one world's data on another).
pub fn read_data_config(data: &Path) -> Result<(DataConfig, World)> {
    let path = data.join("config.toml");
    let text = dol_sim::config::read_config_text(&path).with_context(|| {
        format!(
            "reading {} (run `dol generate --data {}` first)",
            path.display(),
            data.display()
        )
    })?;
    let cfg =
        DataConfig::from_toml(&text).with_context(|| format!("parsing {}", path.display()))?;
    cfg.config.validate()?;
    cfg.config
        .check_setting(cfg.setting())
        .with_context(|| format!("{}", path.display()))?;
    let world = cfg.setting().world(&cfg.config)?;
    let counts: Array2<i64> = npy(data, "counts.npy")?;
    let expected = world.count_vectors();
    let same = counts.nrows() == expected.len()
        && counts.outer_iter().zip(&expected).all(|(row, e)| {
            row.len() == e.len() && row.iter().zip(e).all(|(&a, &b)| a == i64::from(b))
        });
    if !same {
        bail!(
            "{} (shape {:?}) is not the tours × parts counts of the world that {} builds ({} × {}): the folder's data were simulated on another world; rerun `dol generate --data {} --overwrite`",
            data.join("counts.npy").display(),
            counts.dim(),
            path.display(),
            expected.len(),
            expected.first().map_or(0, Vec::len),
            data.display()
        );
    }
    Shapes::of(&cfg, &world).check_folder(data, family_of(&world)?.n_params())?;
    Ok((cfg, world))
}

/// The shapes that a data folder's config implies for its arrays.
pub struct Shapes {
    /// The UAVs.
    pub n_a: usize,
    /// The UGVs (the size of a selection).
    pub n_g: usize,
    /// The world's candidate tours.
    pub n_tours: usize,
    /// The selections simulated per context for the fit (the singletons and the random ones).
    pub candidates: usize,
    /// Rollouts per selection for the fit.
    pub fit_rollouts: usize,
    /// Fresh rollouts per test context for the evaluation.
    pub eval_rollouts: usize,
    /// Contexts of the train, validation and test splits.
    pub contexts: [usize; 3],
}

impl Shapes {
    /// The shapes of the folder made by `cfg` on `world`.
    pub fn of(cfg: &DataConfig, world: &World) -> Self {
        let e = &cfg.config.experiment;
        Self {
            n_a: cfg.n_a,
            n_g: cfg.n_g,
            n_tours: world.tours().len(),
            candidates: world.tours().len() + e.fit_selections,
            fit_rollouts: e.fit_rollouts,
            eval_rollouts: e.eval_rollouts,
            contexts: [e.train_contexts, e.val_contexts, e.test_contexts],
        }
    }

    /// Checks the header of every array in the folder against the shapes the config implies
    /// (`n_params`: the family's parameters, for the fitted weights), before a step reads any.
    pub fn check_folder(&self, data: &Path, n_params: usize) -> Result<()> {
        let mut expected: Vec<(String, Vec<usize>)> = Vec::new();
        for split in Split::ALL {
            let (name, n) = (split.name(), self.contexts(split));
            let (f, r, u) = (self.candidates, self.fit_rollouts, self.n_a);
            expected.extend([
                (format!("{name}_z.npy"), vec![n, self.dz()]),
                (format!("{name}_selections.npy"), vec![n, f, self.n_g]),
                (format!("{name}_values.npy"), vec![n, f]),
                (format!("{name}_landing_vertex.npy"), vec![n, r, u]),
                (format!("{name}_landing_time_s.npy"), vec![n, r, u]),
                (format!("{name}_w.npy"), vec![n, n_params]),
                (format!("{name}_r2.npy"), vec![n]),
            ]);
        }
        let test = [self.contexts(Split::Test), self.eval_rollouts, self.n_a];
        expected.push(("test_eval_landing_vertex.npy".into(), test.to_vec()));
        expected.push(("test_eval_landing_time_s.npy".into(), test.to_vec()));
        for (name, shape) in expected {
            let path = data.join(&name);
            if path.exists() {
                let what = path.display().to_string();
                let found = super::npy::shape_of(&path, &what)?;
                let want: Vec<Option<usize>> = shape.into_iter().map(Some).collect();
                super::npy::expect_dims(&found, &want, &what, FROM_CONFIG)?;
            }
        }
        Ok(())
    }

    /// The contexts of `split`.
    pub fn contexts(&self, split: Split) -> usize {
        match split {
            Split::Train => self.contexts[0],
            Split::Val => self.contexts[1],
            Split::Test => self.contexts[2],
        }
    }

    /// The length of `z`: a circle (x, y, r) per UAV and the wind's three numbers.
    pub fn dz(&self) -> usize {
        dol_context::len(self.n_a)
    }
}

/// Why a shape is expected, for messages.
pub const FROM_CONFIG: &str = "the folder's config.toml";

/// Reads `name` from the data folder, its header checked against its size before reading
/// ([`super::npy::read`]). The error names the file.
pub fn npy<A: super::npy::Element, D: ndarray::Dimension>(
    data: &Path,
    name: &str,
) -> Result<ndarray::Array<A, D>> {
    let path = data.join(name);
    if !path.exists() {
        bail!("{} does not exist", path.display());
    }
    super::npy::read(&path, &path.display().to_string())
}

/// Reads `name` from the data folder and checks its shape against `expected`.
pub fn npy_shaped<A, D>(
    data: &Path,
    name: &str,
    expected: &[Option<usize>],
) -> Result<ndarray::Array<A, D>>
where
    A: super::npy::Element,
    D: ndarray::Dimension,
{
    let a: ndarray::Array<A, D> = npy(data, name)?;
    super::npy::expect_shape(
        &a,
        expected,
        &data.join(name).display().to_string(),
        FROM_CONFIG,
    )?;
    Ok(a)
}

/// Writes `name` into the folder and notes it for the manifest.
pub fn save<T: ndarray_npy::WriteNpyExt>(
    data: &Path,
    name: &str,
    array: &T,
    written: &mut Vec<String>,
) -> Result<()> {
    render_atomic(&data.join(name), |tmp| {
        write_npy(tmp, array).with_context(|| format!("writing {}", tmp.display()))
    })?;
    written.push(name.into());
    Ok(())
}

/// Rebuilds a context's rollouts from the saved landing vertices and times (all a recharge table
/// reads).
pub fn rollouts_of(
    vertex: &Array3<i64>,
    time: &Array3<f64>,
    c: usize,
    n_vertices: usize,
) -> Result<Rollouts> {
    let (_, r, u) = vertex.dim();
    let mut landings = Vec::with_capacity(r * u);
    for i in 0..r {
        for k in 0..u {
            let v = vertex[[c, i, k]];
            if v >= n_vertices as i64 || v < -1 {
                bail!("landing vertex {v} is not a vertex of the world (context {c})");
            }
            landings.push(Landing::recorded(
                (v >= 0).then_some(v as usize),
                time[[c, i, k]],
            ));
        }
    }
    Ok(Rollouts {
        n_rollouts: r,
        n_uavs: u,
        landings,
    })
}

/// A split's evaluated selections and values, read back: every row is distinct tour indices
/// followed by `-1` padding, and every value finite.
pub fn read_evaluated(data: &Path, split: Split, shapes: &Shapes) -> Result<Vec<Evaluated>> {
    let name = split.name();
    let (n, f) = (shapes.contexts(split), shapes.candidates);
    let sel_file = format!("{name}_selections.npy");
    let sel: Array3<i64> = npy_shaped(data, &sel_file, &[Some(n), Some(f), Some(shapes.n_g)])?;
    let val_file = format!("{name}_values.npy");
    let vals: Array2<f64> = npy_shaped(data, &val_file, &[Some(n), Some(f)])?;
    finite(data, &val_file, &vals)?;
    // A value is an expected number of UAVs recharged: within [0, n_a].
    if let Some(((i, j), v)) = vals
        .indexed_iter()
        .find(|(_, v)| !(0.0..=shapes.n_a as f64).contains(*v))
    {
        bail!(
            "{}: entry [{i}, {j}] = {} is out of range [0, {}]: a value is the expected number of the {} UAVs recharged",
            data.join(&val_file).display(),
            super::npy::number(*v),
            shapes.n_a,
            shapes.n_a
        );
    }
    (0..n)
        .map(|i| {
            let selections = (0..f)
                .map(|k| {
                    let row: Vec<i64> = (0..shapes.n_g).map(|j| sel[[i, k, j]]).collect();
                    selection_of(&row, shapes.n_tours).map_err(|why| {
                        ExperimentError::Store(format!(
                            "{}: selection [{i}, {k}] = {row:?} {why}",
                            data.join(&sel_file).display()
                        ))
                    })
                })
                .collect::<Result<_>>()?;
            Ok(Evaluated {
                selections,
                values: vals.row(i).to_vec(),
            })
        })
        .collect()
}

/// The tours of one saved selection: distinct indices in `0..n_tours`, at least one, followed
/// only by `-1` padding.
pub fn selection_of(row: &[i64], n_tours: usize) -> Result<Vec<usize>, String> {
    let used = row.iter().take_while(|&&x| x != -1).count();
    if used == 0 {
        return Err("holds no tour".into());
    }
    if row[used..].iter().any(|&x| x != -1) {
        return Err("has a tour after its -1 padding".into());
    }
    let mut out = Vec::with_capacity(used);
    for &x in &row[..used] {
        if x < 0 || x as u64 >= n_tours as u64 {
            return Err(format!(
                "holds {x}, which is neither a tour index in 0..{n_tours} nor the padding -1"
            ));
        }
        if out.contains(&(x as usize)) {
            return Err(format!("holds tour {x} twice"));
        }
        out.push(x as usize);
    }
    Ok(out)
}

/// The recharge tables of the saved landings `{prefix}_landing_{vertex,time_s}.npy`, of shape
/// `shape` (contexts × rollouts × UAVs).
pub fn tables(
    data: &Path,
    world: &World,
    prefix: &str,
    shape: [usize; 3],
) -> Result<Vec<RechargeTable>> {
    let expected = shape.map(Some);
    let v: Array3<i64> = npy_shaped(data, &format!("{prefix}_landing_vertex.npy"), &expected)?;
    let time_file = format!("{prefix}_landing_time_s.npy");
    let t: Array3<f64> = npy_shaped(data, &time_file, &expected)?;
    if let Some(((c, r, u), x)) = t.indexed_iter().find(|(_, x)| !x.is_finite() || **x < 0.0) {
        bail!(
            "{}: entry [{c}, {r}, {u}] = {num} is not a landing time (finite, non-negative seconds)",
            data.join(&time_file).display(),
            num = super::npy::number(*x),
        );
    }
    let (mode, wait) = (
        world.config().recharge.mode,
        world.config().recharge.max_wait_s,
    );
    (0..v.dim().0)
        .map(|c| {
            let rollouts = rollouts_of(&v, &t, c, world.road().n_vertices())
                .with_context(|| format!("{prefix}_landing_vertex.npy"))?;
            Ok(RechargeTable::new(world, &rollouts, mode, wait))
        })
        .collect()
}

/// Refuses a context vector the world cannot draw ([`World::check_features`]), naming the file,
/// the row, the column and the range.
///
/// # Errors
/// The first entry out of its range.
pub fn check_contexts(
    data: &Path,
    name: &str,
    z: &Array2<f64>,
    world: &World,
    n_a: usize,
) -> Result<()> {
    for (i, row) in z.outer_iter().enumerate() {
        if let Err((j, why)) = world.check_features(&row.to_vec(), n_a) {
            bail!("{}: entry [{i}, {j}]: {why}", data.join(name).display());
        }
    }
    Ok(())
}

/// Refuses a NaN or infinite entry of `name`, naming the file, the row and the column.
pub fn finite(data: &Path, name: &str, a: &Array2<f64>) -> Result<()> {
    if let Some(((i, j), v)) = a.indexed_iter().find(|(_, v)| !v.is_finite()) {
        bail!(
            "{}: entry [{i}, {j}] = {num} is not a finite number",
            data.join(name).display(),
            num = super::npy::number(*v),
        );
    }
    Ok(())
}

/// The rows of `a`, each as a vector.
pub fn rows(a: &Array2<f64>) -> Vec<Vec<f64>> {
    a.outer_iter().map(|r| r.to_vec()).collect()
}

/// A split's prepared contexts, read back: `z`, the fitted `w` and R², the fit rollouts' tables
/// and, for the test split, the evaluation rollouts' tables.
pub fn read_prepared(
    data: &Path,
    world: &World,
    shapes: &Shapes,
    split: Split,
) -> Result<Vec<Prepared>> {
    let name = split.name();
    let n = shapes.contexts(split);
    let z_file = format!("{name}_z.npy");
    let z_arr: Array2<f64> = npy_shaped(data, &z_file, &[Some(n), Some(shapes.dz())])?;
    finite(data, &z_file, &z_arr)?;
    check_contexts(data, &z_file, &z_arr, world, shapes.n_a)?;
    let w_file = format!("{name}_w.npy");
    if !data.join(&w_file).exists() {
        bail!(
            "{} does not exist: run `dol fit` first",
            data.join(&w_file).display()
        );
    }
    let params = family_of(world)?.n_params();
    let w_arr: Array2<f64> = npy_shaped(data, &w_file, &[Some(n), Some(params)])?;
    finite(data, &w_file, &w_arr)?;
    if let Some(((i, j), x)) = w_arr.indexed_iter().find(|(_, x)| **x < 0.0) {
        bail!(
            "{}: entry [{i}, {j}] = {num} is negative (fitted weights are non-negative)",
            data.join(&w_file).display(),
            num = super::npy::number(*x),
        );
    }
    let (z, w) = (rows(&z_arr), rows(&w_arr));
    let r2: Array1<f64> = npy_shaped(data, &format!("{name}_r2.npy"), &[Some(n)])?;
    let fit_tables = tables(data, world, name, [n, shapes.fit_rollouts, shapes.n_a])?;
    let eval_tables: Vec<Option<RechargeTable>> = if split == Split::Test {
        tables(
            data,
            world,
            "test_eval",
            [n, shapes.eval_rollouts, shapes.n_a],
        )?
        .into_iter()
        .map(Some)
        .collect()
    } else {
        vec![None; z.len()]
    };
    let vertex: Array3<i64> = npy(data, &format!("{name}_landing_vertex.npy"))?;
    let time: Array3<f64> = npy(data, &format!("{name}_landing_time_s.npy"))?;
    let landings = (0..n).map(|c| {
        let times = time
            .index_axis(ndarray::Axis(0), c)
            .iter()
            .copied()
            .collect();
        let vertices = vertex
            .index_axis(ndarray::Axis(0), c)
            .iter()
            .map(|&v| usize::try_from(v).ok())
            .collect::<Vec<_>>();
        (vertices, times)
    });
    Ok(z.into_iter()
        .zip(w)
        .zip(r2)
        .zip(fit_tables.into_iter().zip(eval_tables))
        .zip(landings)
        .map(
            |((((z, w_true), r2), (fit_table, eval_table)), (landings, landing_times))| Prepared {
                z,
                w_true,
                r2,
                fit_table,
                eval_table,
                landings,
                landing_times,
            },
        )
        .collect())
}

/// Reads `model_landing.json` or `model_landing-dol.json` and checks it: its parameters, its
/// standardiser, that it predicts over the world's `n_vertices`, and that it decides through
/// the family of the folder's recharge mode (`events`: the timed family's, or `None`).
pub fn read_landing(
    data: &Path,
    method: Method,
    n_vertices: usize,
    events: Option<&dol_learn::TimeEvents>,
) -> Result<pipeline::LandingTrained> {
    let path = data.join(format!("model_{}.json", landing_key(method)));
    let model: pipeline::LandingTrained = serde_json::from_slice(
        &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("parsing {}", path.display()))?;
    if model.method != method {
        bail!("{} holds a {} model", path.display(), model.method.label());
    }
    model
        .model
        .check()
        .map_err(|e| ExperimentError::Store(format!("{}: {e}", path.display())))?;
    if model.model.n_vertices() != n_vertices {
        bail!(
            "{} predicts over {} vertices, but the world of this folder has {n_vertices}; retrain it",
            path.display(),
            model.model.n_vertices()
        );
    }
    match (&model.timed, events) {
        (None, None) => {}
        (Some(t), Some(e)) if t.events == *e => t
            .time
            .check()
            .map_err(|e| ExperimentError::Store(format!("{}: {e}", path.display())))?,
        (t, _) => bail!(
            "{} was trained {}, not for this folder's {}; retrain it (`dol train --method {}`)",
            path.display(),
            if t.is_some() {
                "for timed recharging or on other landings"
            } else {
                "for coverage recharging"
            },
            if events.is_some() {
                "timed recharging"
            } else {
                "coverage recharging"
            },
            landing_key(method)
        ),
    }
    Ok(model)
}

/// The structured models present in `data`, in table order.
pub fn read_landings(
    data: &Path,
    n_vertices: usize,
    events: Option<&dol_learn::TimeEvents>,
) -> Result<Vec<pipeline::LandingTrained>> {
    let mut out = Vec::new();
    for method in [Method::TwoStage, Method::Dol] {
        if data
            .join(format!("model_{}.json", landing_key(method)))
            .exists()
        {
            out.push(read_landing(data, method, n_vertices, events)?);
        }
    }
    Ok(out)
}

/// Reads `model_{method}.json` and checks it against the folder: its inputs are the contexts'
/// `z`, its outputs the family's parameters, its standardiser one finite mean and one positive
/// standard deviation per input.
pub fn read_model(data: &Path, method: Method, shapes: &Shapes, n_params: usize) -> Result<Model> {
    let path = data.join(format!("model_{}.json", method.key()));
    let model: Model = serde_json::from_slice(
        &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("parsing {}", path.display()))?;
    if model.method != method {
        bail!("{} holds a {} model", path.display(), model.method.label());
    }
    let dz = shapes.dz();
    let retrain = || format!("retrain it (`dol train --method {}`)", method.key());
    model
        .network
        .check()
        .map_err(|e| ExperimentError::Store(format!("{}: {e}; {}", path.display(), retrain())))?;
    if model.network.inputs().is_some_and(|i| i != dz) || model.network.outputs() != n_params {
        bail!(
            "{} maps {} inputs to {} outputs, but the contexts of this folder have {dz} numbers and its family {n_params} parameters; {}",
            path.display(),
            model
                .network
                .inputs()
                .map_or_else(|| "any".to_string(), |i| i.to_string()),
            model.network.outputs(),
            retrain()
        );
    }
    let st = &model.standardizer;
    if st.mean().len() != dz || st.sd().len() != dz {
        bail!(
            "{}: the standardizer has {} means and {} standard deviations for {dz} inputs; {}",
            path.display(),
            st.mean().len(),
            st.sd().len(),
            retrain()
        );
    }
    if let Some((j, v)) = st.mean().iter().enumerate().find(|(_, v)| !v.is_finite()) {
        bail!(
            "{}: standardizer.mean[{j}] = {num} is not finite; {}",
            path.display(),
            retrain(),
            num = super::npy::number(*v),
        );
    }
    if let Some((j, v)) = st
        .sd()
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 1e-12))
    {
        bail!(
            "{}: standardizer.sd[{j}] = {num} is not a standard deviation dol writes (finite, at least 1e-12); {}",
            path.display(),
            retrain(),
            num = super::npy::number(*v),
        );
    }
    Ok(model)
}

/// Reads the trained models present in `data`, in table order.
pub fn read_models(data: &Path, shapes: &Shapes, n_params: usize) -> Result<Vec<Model>> {
    let mut models = Vec::new();
    for method in Method::ALL {
        if data.join(format!("model_{}.json", method.key())).exists() {
            models.push(read_model(data, method, shapes, n_params)?);
        }
    }
    Ok(models)
}

#[cfg(test)]
mod tests {
    //! Fuzzing the `.npy` reader with damaged files: headers, shapes, dtypes and truncations.
    #![expect(
        clippy::unwrap_used,
        reason = "a test fails loudly on an unexpected error"
    )]

    use proptest::prelude::*;

    use super::*;

    #[test]
    fn a_data_config_with_the_removed_train_seed_still_reads_and_other_errors_keep_their_line() {
        let made = DataConfig {
            n_a: 6,
            n_g: 3,
            seed: 4,
            config: ReproConfig::default(),
        };
        let text = toml::to_string(&made).unwrap();
        assert_eq!(DataConfig::from_toml(&text).unwrap(), made);
        let old = text.replace("[config.train]\n", "[config.train]\nseed = 7\n");
        assert_ne!(old, text, "the test must add the line");
        assert_eq!(DataConfig::from_toml(&old).unwrap(), made);
        let bad = text.replace("[config.train]\n", "[config.train]\nsead = 7\n");
        let e = DataConfig::from_toml(&bad).unwrap_err().to_string();
        assert!(
            e.contains("unknown field `sead`") && e.contains("line"),
            "{e}"
        );
    }

    /// A valid 2-D `f64` file, and a valid 3-D `i64` one, as bytes.
    fn valid() -> (Vec<u8>, Vec<u8>) {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.npy"), dir.path().join("b.npy"));
        write_npy(
            &a,
            &Array2::from_shape_fn((4, 3), |(i, j)| (i * 3 + j) as f64),
        )
        .unwrap();
        write_npy(
            &b,
            &Array3::from_shape_fn((2, 3, 2), |(i, j, k)| (i + j + k) as i64),
        )
        .unwrap();
        (std::fs::read(a).unwrap(), std::fs::read(b).unwrap())
    }

    /// A damaged copy of `bytes`: bytes overwritten, the file cut, or a header field replaced.
    fn damage() -> impl Strategy<Value = (usize, Vec<(usize, u8)>, Option<usize>, usize)> {
        (
            0usize..2,
            proptest::collection::vec((0usize..160, any::<u8>()), 0..6),
            proptest::option::of(0usize..160),
            0usize..HEADER_EDITS.len(),
        )
    }

    /// Header edits: huge or negative shapes, other dtypes, Fortran order, junk.
    const HEADER_EDITS: [(&str, &str); 8] = [
        ("", ""),
        ("(4, 3)", "(4000000000000, 3000000000000)"),
        ("(4, 3)", "(18446744073709551615, 2)"),
        ("(4, 3)", "(-4, 3)"),
        ("<f8", "<f4"),
        ("<f8", "|O"),
        ("False", "True"),
        ("'shape'", "'shap'"),
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(300)
        ))]

        #[test]
        fn damaged_npy_files_are_errors_naming_the_file((which, edits, cut, header) in damage()) {
            let (f2, i3) = valid();
            let mut bytes = if which == 0 { f2 } else { i3 };
            let (from, to) = HEADER_EDITS[header];
            if !from.is_empty() {
                let text = String::from_utf8_lossy(&bytes).into_owned();
                if let Some(pos) = text.find(from) {
                    let mut b = bytes[..pos].to_vec();
                    b.extend_from_slice(to.as_bytes());
                    b.extend_from_slice(&bytes[pos + from.len()..]);
                    bytes = b;
                }
            }
            for (i, v) in edits {
                if i < bytes.len() {
                    bytes[i] = v;
                }
            }
            if let Some(n) = cut {
                bytes.truncate(n);
            }
            let dir = tempfile::tempdir().unwrap();
            std::fs::write(dir.path().join("under_test.npy"), &bytes).unwrap();
            let a: Result<Array2<f64>> = npy(dir.path(), "under_test.npy");
            let b: Result<Array3<i64>> = npy(dir.path(), "under_test.npy");
            for e in [a.err(), b.err()].into_iter().flatten() {
                prop_assert!(format!("{e:#}").contains("under_test.npy"), "{e:#}");
            }
        }
    }
}
