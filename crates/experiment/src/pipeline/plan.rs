//! How one (setting, seed) cell decides, decided once: the maximiser of its full-strength and
//! structured rows, whether it has full-strength rows at all, and the family the structured rows
//! decide through (with its time events in timed mode). [`run_cell`](super::run_cell),
//! `dol train` and `dol evaluate` each build a [`CellPlan`] and read it; none of them makes these
//! choices itself, so the step-by-step commands cannot drift from the in-memory run.

use dol_learn::TimeEvents;
use dol_sim::{RechargeTable, World};
use dol_submod::{CoverageFamily, DecayFamily, Maximizer};

use super::data::Prepared;
use super::evaluate::EvalSetup;
use super::structured::{StructuredSetup, structured_events, structured_family};
use crate::config::ReproConfig;
use crate::error::Result;

/// A cell's decisions, made from the config, the world and the training contexts.
#[derive(Debug)]
pub struct CellPlan {
    n_g: usize,
    maximizer: Maximizer,
    full: Option<Maximizer>,
    events: Option<TimeEvents>,
    landing: CoverageFamily,
}

impl CellPlan {
    /// The plan of a cell choosing `n_g` tours in `world`, with `train` its training contexts
    /// (timed mode's events span their landing times).
    ///
    /// - The maximiser is `experiment.decide` at this size (exact where the selections can be
    ///   enumerated, under `auto`).
    /// - The table has full-strength rows when that maximiser is not the paper's greedy, or when
    ///   the structured rows (which always decide at full strength) are on.
    /// - The structured rows decide through the landing family over the road vertices (coverage
    ///   mode) or the timed family over vertex × time events (timed mode).
    ///
    /// # Errors
    /// `experiment.decide = "exact"` beyond its limit, or a world whose landing family cannot be
    /// built.
    pub fn new(
        config: &ReproConfig,
        world: &World,
        n_g: usize,
        train: &[Prepared],
    ) -> Result<Self> {
        let maximizer = config
            .experiment
            .decide
            .maximizer(world.tours().len(), n_g)?;
        let full =
            (maximizer != Maximizer::Greedy || config.experiment.structured).then_some(maximizer);
        let events = structured_events(world, train)?;
        let landing = structured_family(world, events.as_ref())?;
        Ok(Self {
            n_g,
            maximizer,
            full,
            events,
            landing,
        })
    }

    /// How the full-strength and structured rows decide.
    #[must_use]
    pub fn maximizer(&self) -> Maximizer {
        self.maximizer
    }

    /// The full-strength rows' maximiser, or `None` when the table has only the paper's rows.
    #[must_use]
    pub fn full(&self) -> Option<Maximizer> {
        self.full
    }

    /// The timed family's events (timed recharging), or `None` (coverage).
    #[must_use]
    pub fn events(&self) -> Option<&TimeEvents> {
        self.events.as_ref()
    }

    /// The family the structured rows decide through.
    #[must_use]
    pub fn landing(&self) -> &CoverageFamily {
        &self.landing
    }

    /// The structured rows' training set-up for the cell's `seed`.
    #[must_use]
    pub fn structured<'a>(
        &'a self,
        world: &'a World,
        config: &'a ReproConfig,
        seed: u64,
    ) -> StructuredSetup<'a> {
        StructuredSetup {
            world,
            family: &self.landing,
            events: self.events.as_ref(),
            n_g: self.n_g,
            config,
            seed,
            maximizer: self.maximizer,
        }
    }

    /// The evaluation's set-up: `family` the paper's, `test` the test contexts, `train_tables`
    /// the training contexts' fit tables (context-free's data).
    #[must_use]
    pub fn evaluation<'a>(
        &'a self,
        family: &'a DecayFamily,
        test: &'a [Prepared],
        train_tables: &'a [&'a RechargeTable],
        config: &ReproConfig,
        seed: u64,
    ) -> EvalSetup<'a> {
        EvalSetup {
            family,
            n_g: self.n_g,
            test,
            train_tables,
            random_selections: config.experiment.random_selections,
            seed,
            full: self.full,
            landing: Some(&self.landing),
        }
    }
}
