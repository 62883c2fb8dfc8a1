//! The structured rows: the landing family (weighted coverage of the road vertices, weighted by
//! expected landings), the landing model trained on the raw landings by per-UAV cross-entropy,
//! and DOL on the landing family started from it.

use crate::error::{ExperimentError, Result};
use dol_learn::{
    EpochLog, Example, LandingExample, LandingModel, Landings, Method, Predictor, Reach,
    SelectionValue, Trainer, decide_with, train_landing_model,
};
use dol_sim::World;
use dol_submod::{CoverageFamily, Maximizer};
use serde::{Deserialize, Serialize};

use super::data::Prepared;
use super::model::{Splits, TableValue, TrainingRecord};
use crate::config::ReproConfig;

/// The landing family of a world: each tour covers the road vertices it visits. With a
/// context's expected landings per vertex as weights, `f(S, w)` is the expected number of UAVs
/// a selection recharges in coverage mode, exactly.
///
/// # Errors
/// A world without tours.
pub fn landing_family(world: &World) -> Result<CoverageFamily> {
    let covers = world
        .tours()
        .iter()
        .map(|t| t.vertices.iter().map(|&v| v as u32).collect())
        .collect();
    Ok(CoverageFamily::new(covers, world.road().n_vertices())?)
}

/// A context's expected landings per vertex from its fit rollouts: the landing family's true
/// weights.
///
/// # Errors
/// Landings that are not whole rollouts of the context's UAVs.
pub fn landing_weights(c: &Prepared, n_vertices: usize) -> Result<Vec<f64>> {
    Ok(landings_of(c, n_vertices)?.expected_per_vertex(n_vertices))
}

fn landings_of(c: &Prepared, n_vertices: usize) -> Result<Landings> {
    let n_uavs = dol_learn::uav_rows(&c.z)?.len();
    Ok(Landings::from_rollouts(&c.landings, n_uavs, n_vertices)?)
}

/// A trained structured predictor: the landing model by cross-entropy (`method` two-stage) or
/// by DOL on the landing family from there (`method` DOL).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LandingTrained {
    /// How it was trained.
    pub method: Method,
    /// The network.
    pub model: LandingModel,
    /// The epoch kept (0: the start).
    pub best_epoch: usize,
    /// The kept network's validation value (its decisions by the full-strength maximiser).
    pub val_value: f64,
}

impl LandingTrained {
    /// The decision on a raw context vector.
    ///
    /// # Errors
    /// Weights the family refuses (cannot happen for a softmax), or an enumeration too large.
    pub fn decide(
        &self,
        family: &CoverageFamily,
        n_g: usize,
        z: &[f64],
        how: Maximizer,
    ) -> Result<Vec<usize>> {
        Ok(decide_with(family, n_g, &self.model.predict(z), how)?)
    }
}

/// The structured rows' examples: raw `z`, the landing family's true weights, the fit table as
/// the oracle, and the raw landings.
struct StructuredData<'a> {
    train_ce: Vec<LandingExample<'a>>,
    train: Vec<Example<'a>>,
    val: Vec<Example<'a>>,
}

fn example<'o>(c: &Prepared, o: &'o TableValue<'o>, n_vertices: usize) -> Result<Example<'o>> {
    Ok(Example {
        z: c.z.clone(),
        w_true: landing_weights(c, n_vertices)?,
        oracle: o as &dyn SelectionValue,
    })
}

impl<'a> StructuredData<'a> {
    fn new(
        data: Splits<'_>,
        oracles_train: &'a [TableValue<'a>],
        oracles_val: &'a [TableValue<'a>],
        n_vertices: usize,
    ) -> Result<Self> {
        let Splits { train, val } = data;
        Ok(Self {
            train_ce: train
                .iter()
                .zip(oracles_train)
                .map(|(c, o)| {
                    Ok(LandingExample {
                        example: example(c, o, n_vertices)?,
                        landings: landings_of(c, n_vertices)?,
                    })
                })
                .collect::<Result<_>>()?,
            train: train
                .iter()
                .zip(oracles_train)
                .map(|(c, o)| example(c, o, n_vertices))
                .collect::<Result<_>>()?,
            val: val
                .iter()
                .zip(oracles_val)
                .map(|(c, o)| example(c, o, n_vertices))
                .collect::<Result<_>>()?,
        })
    }
}

/// The decision-side inputs every structured trainer shares.
#[derive(Clone, Copy)]
pub struct StructuredSetup<'a> {
    /// The world (its recharge mode must be coverage).
    pub world: &'a World,
    /// Its landing family.
    pub family: &'a CoverageFamily,
    /// Tours chosen per context.
    pub n_g: usize,
    /// The experiment's config (`config.train` is every trainer's options).
    pub config: &'a ReproConfig,
    /// The cell's seed.
    pub seed: u64,
    /// How validation decisions are made.
    pub how: Maximizer,
}

impl StructuredSetup<'_> {
    fn check(&self) -> Result<()> {
        if self.world.config().recharge.mode != dol_sim::config::RechargeMode::Coverage {
            return Err(ExperimentError::Data("the structured rows need `world.recharge.mode = \"coverage\"` (set `experiment.structured = false` for timed recharging)".to_string()));
        }
        Ok(())
    }

    fn train_config(&self) -> dol_learn::TrainConfig {
        let mut tc = self.config.train.clone();
        tc.seed = self.seed;
        tc.maximizer = self.how;
        tc
    }
}

/// Trains the landing model by per-UAV cross-entropy on the fit rollouts' raw landings, with
/// `config.train`'s options (epochs, batch, patience; `landing_hidden` units, `landing_lr`,
/// `landing_reach`) and
/// the early-stopping rule every row shares, its validation decisions by `setup.how`.
///
/// # Errors
/// Training errors, or a recharge mode the family does not model.
pub fn train_landing(
    setup: &StructuredSetup<'_>,
    data: Splits<'_>,
    observe: &mut dyn FnMut(&EpochLog),
) -> Result<(LandingTrained, TrainingRecord)> {
    setup.check()?;
    let n_vertices = setup.family.n_elements();
    let oracles_train: Vec<TableValue<'_>> = data
        .train
        .iter()
        .map(|c| TableValue(&c.fit_table))
        .collect();
    let oracles_val: Vec<TableValue<'_>> =
        data.val.iter().map(|c| TableValue(&c.fit_table)).collect();
    let d = StructuredData::new(data, &oracles_train, &oracles_val, n_vertices)?;
    let zs: Vec<&[f64]> = data.train.iter().map(|c| c.z.as_slice()).collect();
    let mut init = LandingModel::new(
        &zs,
        n_vertices,
        setup.config.train.landing_hidden,
        setup.seed ^ 0x1a4d,
    )?;
    if setup.config.train.landing_reach {
        let mut discs = Vec::new();
        for z in &zs {
            discs.extend(dol_learn::uav_rows(z)?.iter().map(|r| ([r[0], r[1]], r[2])));
        }
        let reach = Reach::new(setup.world.road().xy().to_vec(), discs)
            .map_err(|e| ExperimentError::Data(format!("the landing model's reach: {e}")))?
            .with_margin(setup.config.train.landing_reach_margin_m);
        init = init.with_reach(reach)?;
    }
    let tc = setup.train_config();
    let ce = train_landing_model(
        setup.family,
        setup.n_g,
        init,
        &d.train_ce,
        &d.val,
        &tc,
        observe,
    )?;
    Ok(finish(Method::TwoStage, ce))
}

/// Trains DOL on the landing family from `start` (the landing model: this row is defined as its
/// fine-tuning, whatever `train.warm_start` says), with `config.train`'s options.
///
/// # Errors
/// Training errors, or a recharge mode the family does not model.
pub fn train_landing_dol(
    setup: &StructuredSetup<'_>,
    data: Splits<'_>,
    start: &LandingTrained,
    observe: &mut dyn FnMut(&EpochLog),
) -> Result<(LandingTrained, TrainingRecord)> {
    setup.check()?;
    let n_vertices = setup.family.n_elements();
    if start.model.n_vertices() != n_vertices {
        return Err(ExperimentError::Data(format!(
            "the landing model to start from predicts over {} vertices, the world has {n_vertices}",
            start.model.n_vertices()
        )));
    }
    let oracles_train: Vec<TableValue<'_>> = data
        .train
        .iter()
        .map(|c| TableValue(&c.fit_table))
        .collect();
    let oracles_val: Vec<TableValue<'_>> =
        data.val.iter().map(|c| TableValue(&c.fit_table)).collect();
    let d = StructuredData::new(data, &oracles_train, &oracles_val, n_vertices)?;
    let tc = setup.train_config();
    let dol = Trainer::new(setup.family, setup.n_g, &tc)
        .observe(observe)
        .run(Method::Dol, start.model.clone(), &d.train, &d.val)?;
    Ok(finish(Method::Dol, dol))
}

fn finish(method: Method, t: dol_learn::Trained<LandingModel>) -> (LandingTrained, TrainingRecord) {
    (
        LandingTrained {
            method,
            model: t.model,
            best_epoch: t.best_epoch,
            val_value: t.best_val_value,
        },
        TrainingRecord {
            method,
            log: t.log,
            best_epoch: t.best_epoch,
            val_value: t.best_val_value,
            landing: true,
            val_value_full: Some(t.best_val_value),
        },
    )
}

/// Both structured rows: [`train_landing`], then [`train_landing_dol`] from it.
///
/// # Errors
/// As theirs.
pub fn train_structured(
    setup: &StructuredSetup<'_>,
    data: Splits<'_>,
) -> Result<(Vec<LandingTrained>, Vec<TrainingRecord>)> {
    let (lm, lr) = train_landing(setup, data, &mut |_| {})?;
    let (ld, dr) = train_landing_dol(setup, data, &lm, &mut |_| {})?;
    Ok((vec![lm, ld], vec![lr, dr]))
}
