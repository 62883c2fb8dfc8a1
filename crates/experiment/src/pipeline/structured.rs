//! The structured rows: the landing family (weighted coverage of the road vertices, weighted by
//! expected landings), the landing model trained on the raw landings by per-UAV cross-entropy,
//! and DOL on the landing family started from it. Under timed recharging the family is the
//! timed one ([`super::timed`]: events of vertex × time interval), and the landing model also
//! predicts when each UAV lands ([`LandingTimeModel`]).

use crate::error::{ExperimentError, Result};
use dol_context::ContextVector;
use dol_learn::{
    EpochLog, Example, LandingExample, LandingModel, LandingTimeModel, Landings, Method,
    PlaceModel, Predictor, Reach, SelectionValue, TimeEvents, TimedLanding, Trainer, decide_with,
    timed_weights, train_landing_model,
};
use dol_sim::World;
use dol_streams::Purpose;
use dol_submod::{CoverageFamily, Maximizer};
use serde::{Deserialize, Serialize};

use super::data::Prepared;
use super::model::{RolloutValue, Splits, TrainingRecord};
use super::timed::{landing_times_of, timed_landing_weights};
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

/// The events of `world`'s structured rows: the timed family's, from the training contexts
/// `train` ([`horizon_of`](super::horizon_of)), under timed recharging; `None` in coverage mode.
///
/// # Errors
/// As [`timed_events`](super::timed_events).
pub fn structured_events(world: &World, train: &[Prepared]) -> Result<Option<TimeEvents>> {
    Ok(match world.config().recharge.mode {
        dol_sim::RechargeMode::Timed => Some(super::timed::timed_events(
            world,
            super::timed::horizon_of(train),
        )?),
        dol_sim::RechargeMode::Coverage => None,
    })
}

/// The family the structured rows decide through: the landing family over the vertices, or with
/// `events` (timed recharging) the timed family over them.
///
/// # Errors
/// As [`landing_family`] and [`timed_family`](super::timed_family).
pub fn structured_family(world: &World, events: Option<&TimeEvents>) -> Result<CoverageFamily> {
    match events {
        None => landing_family(world),
        Some(e) => super::timed::timed_family(world, e),
    }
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
    let n_uavs = ContextVector::new(&c.z)?.n_uavs();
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
    /// Under timed recharging: when the UAVs land, and the events the family is over.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timed: Option<TimedParts>,
}

/// What a landing model deciding through a timed family adds to the place network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimedParts {
    /// When each UAV lands.
    pub time: LandingTimeModel,
    /// The timed family's events.
    pub events: TimeEvents,
}

impl LandingTrained {
    /// The predicted weights of the family it decides through: expected landings per vertex,
    /// or per event under timed recharging.
    #[must_use]
    pub fn predict(&self, z: &[f64]) -> Vec<f64> {
        match &self.timed {
            None => self.model.predict(z),
            Some(t) => timed_weights(&self.model, &t.time, &t.events, z),
        }
    }

    /// The decision on a raw context vector.
    ///
    /// # Errors
    /// Weights the family refuses (cannot happen for a softmax), or an enumeration too large.
    pub fn decide(
        &self,
        family: &CoverageFamily,
        n_g: usize,
        z: &[f64],
        maximizer: Maximizer,
    ) -> Result<Vec<usize>> {
        Ok(decide_with(family, n_g, &self.predict(z), maximizer)?)
    }
}

/// The structured rows' examples: raw `z`, the landing family's true weights, the fit table as
/// the oracle, and the raw landings.
struct StructuredData<'a> {
    train_ce: Vec<LandingExample<'a>>,
    train: Vec<Example<'a>>,
    val: Vec<Example<'a>>,
}

/// The family's true weights of a context: its expected landings per vertex, or per event.
type TrueWeights<'a> = &'a dyn Fn(&Prepared) -> Result<Vec<f64>>;

fn example<'o>(
    c: &Prepared,
    o: &'o RolloutValue<'o>,
    w_true: TrueWeights<'_>,
) -> Result<Example<'o>> {
    Ok(Example {
        z: c.z.clone(),
        w_true: w_true(c)?,
        oracle: o as &dyn SelectionValue,
    })
}

impl<'a> StructuredData<'a> {
    fn new(
        data: Splits<'_>,
        oracles_train: &'a [RolloutValue<'a>],
        oracles_val: &'a [RolloutValue<'a>],
        n_vertices: usize,
        w_true: TrueWeights<'_>,
    ) -> Result<Self> {
        let Splits { train, val } = data;
        Ok(Self {
            train_ce: train
                .iter()
                .zip(oracles_train)
                .map(|(c, o)| {
                    Ok(LandingExample {
                        example: example(c, o, w_true)?,
                        landings: landings_of(c, n_vertices)?,
                    })
                })
                .collect::<Result<_>>()?,
            train: train
                .iter()
                .zip(oracles_train)
                .map(|(c, o)| example(c, o, w_true))
                .collect::<Result<_>>()?,
            val: val
                .iter()
                .zip(oracles_val)
                .map(|(c, o)| example(c, o, w_true))
                .collect::<Result<_>>()?,
        })
    }
}

/// The decision-side inputs every structured trainer shares.
#[derive(Clone, Copy)]
pub struct StructuredSetup<'a> {
    /// The world.
    pub world: &'a World,
    /// Its landing family: over the vertices in coverage mode, over `events` in timed mode.
    pub family: &'a CoverageFamily,
    /// The timed family's events (timed recharging), or `None` (coverage).
    pub events: Option<&'a TimeEvents>,
    /// Tours chosen per context.
    pub n_g: usize,
    /// The experiment's config (`config.train` is every trainer's options).
    pub config: &'a ReproConfig,
    /// The cell's seed.
    pub seed: u64,
    /// How validation decisions are made.
    pub maximizer: Maximizer,
}

impl StructuredSetup<'_> {
    fn check(&self) -> Result<()> {
        let timed = self.world.config().recharge.mode == dol_sim::config::RechargeMode::Timed;
        if timed != self.events.is_some() {
            return Err(ExperimentError::Data(format!(
                "the structured rows of a world with {} recharging need {}",
                if timed { "timed" } else { "coverage" },
                if timed {
                    "the timed family's events"
                } else {
                    "the landing family over the vertices, without events"
                }
            )));
        }
        let n = self
            .events
            .map_or(self.world.road().n_vertices(), TimeEvents::n_events);
        if self.family.n_elements() != n {
            return Err(ExperimentError::Data(format!(
                "a landing family over {} elements for {n} vertices or events",
                self.family.n_elements()
            )));
        }
        Ok(())
    }

    /// The family's true weights of a context.
    fn true_weights(&self) -> impl Fn(&Prepared) -> Result<Vec<f64>> + '_ {
        let n = self.world.road().n_vertices();
        move |c: &Prepared| match self.events {
            None => landing_weights(c, n),
            Some(e) => timed_landing_weights(c, e, ContextVector::new(&c.z)?.n_uavs()),
        }
    }
}

/// The training and validation contexts' simulator oracles: each context's selections valued by
/// its fit rollouts.
fn oracles_of<'a>(data: Splits<'a>) -> (Vec<RolloutValue<'a>>, Vec<RolloutValue<'a>>) {
    let of = |split: &'a [Prepared]| split.iter().map(|c| RolloutValue(&c.fit_table)).collect();
    (of(data.train), of(data.val))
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
    let n_vertices = setup.world.road().n_vertices();
    let (oracles_train, oracles_val) = oracles_of(data);
    let w_true = setup.true_weights();
    let d = StructuredData::new(data, &oracles_train, &oracles_val, n_vertices, &w_true)?;
    let zs: Vec<&[f64]> = data.train.iter().map(|c| c.z.as_slice()).collect();
    let mut init = LandingModel::new(
        &zs,
        n_vertices,
        setup.config.train.landing_hidden,
        Purpose::LandingNetwork.seed(setup.seed),
    )?;
    if setup.config.train.landing_reach {
        let mut discs = Vec::new();
        for z in &zs {
            discs.extend(
                ContextVector::new(z)?
                    .circles()
                    .map(|c| (c.centre_m, c.radius_m)),
            );
        }
        let reach = Reach::new(setup.world.road().xy().to_vec(), discs)
            .map_err(|e| ExperimentError::Data(format!("the landing model's reach: {e}")))?
            .with_margin(setup.config.train.landing_reach_margin_m)?;
        init = init.with_reach(reach)?;
    }
    let train_config = (&setup.config.train, setup.seed);
    let Some(events) = setup.events else {
        let ce = train_landing_model(
            (setup.family, setup.n_g, setup.maximizer),
            init,
            &d.train_ce,
            &d.val,
            train_config,
            observe,
        )?;
        return Ok(finish(Method::TwoStage, ce));
    };
    // Timed: first when the UAVs land (by its own likelihood on validation), then where, with
    // the validation decisions through the timed family.
    let times = |split: &[Prepared]| -> Result<Vec<dol_learn::LandingTimes>> {
        split
            .iter()
            .map(|c| landing_times_of(c, ContextVector::new(&c.z)?.n_uavs()))
            .collect()
    };
    let (train_times, val_times) = (times(data.train)?, times(data.val)?);
    fn pairs<'b>(
        split: &'b [Prepared],
        t: &'b [dol_learn::LandingTimes],
    ) -> Vec<(&'b [f64], &'b dol_learn::LandingTimes)> {
        split.iter().map(|c| c.z.as_slice()).zip(t).collect()
    }
    let time = LandingTimeModel::new(
        &zs,
        &train_times,
        setup.config.train.landing_hidden,
        Purpose::LandingTimeNetwork.seed(setup.seed),
    )?
    .fit(
        &pairs(data.train, &train_times),
        &pairs(data.val, &val_times),
        &setup.config.train,
        setup.seed,
    )?
    .0;
    let init = TimedLanding::new(init, time, events.clone())?;
    let ce = train_landing_model(
        (setup.family, setup.n_g, setup.maximizer),
        init,
        &d.train_ce,
        &d.val,
        train_config,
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
    let n_vertices = setup.world.road().n_vertices();
    if start.model.n_vertices() != n_vertices {
        return Err(ExperimentError::Data(format!(
            "the landing model to start from predicts over {} vertices, the world has {n_vertices}",
            start.model.n_vertices()
        )));
    }
    let (oracles_train, oracles_val) = oracles_of(data);
    let w_true = setup.true_weights();
    let d = StructuredData::new(data, &oracles_train, &oracles_val, n_vertices, &w_true)?;
    let trainer = Trainer::new(setup.family, setup.n_g, &setup.config.train, setup.seed)
        .deciding_by(setup.maximizer)
        .observe(observe);
    match (&start.timed, setup.events) {
        (None, None) => {
            let dol = trainer.run(Method::Dol, start.model.clone(), &d.train, &d.val)?;
            Ok(finish(Method::Dol, dol))
        }
        (Some(t), Some(events)) if t.events == *events => {
            let init = TimedLanding::new(start.model.clone(), t.time.clone(), t.events.clone())?;
            let dol = trainer.run(Method::Dol, init, &d.train, &d.val)?;
            Ok(finish(Method::Dol, dol))
        }
        _ => Err(ExperimentError::Data(
            "the landing model to start from was trained for another recharge mode or other landing events; retrain it (`dol train --method landing`)".into(),
        )),
    }
}

/// What a place model trained as `M` keeps: its network, and its timed parts.
trait Kept: PlaceModel {
    fn into_parts(self) -> (LandingModel, Option<TimedParts>);
}

impl Kept for LandingModel {
    fn into_parts(self) -> (LandingModel, Option<TimedParts>) {
        (self, None)
    }
}

impl Kept for TimedLanding {
    fn into_parts(self) -> (LandingModel, Option<TimedParts>) {
        (
            self.place,
            Some(TimedParts {
                time: self.time,
                events: self.events,
            }),
        )
    }
}

fn finish<M: Kept>(method: Method, t: dol_learn::Trained<M>) -> (LandingTrained, TrainingRecord) {
    let (model, timed) = t.model.into_parts();
    (
        LandingTrained {
            method,
            model,
            best_epoch: t.best_epoch,
            val_value: t.best_val_value,
            timed,
        },
        TrainingRecord {
            method,
            log: t.log,
            best_epoch: t.best_epoch,
            val_value: t.best_val_value,
            landing: true,
            val_value_full: Some(t.best_val_value),
            starts_at: 0,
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
