//! Step 4: every row of the table on the test contexts, through their fresh rollouts.

use std::collections::HashMap;

use crate::error::{ExperimentError, Result};
use dol_learn::{decide, decide_with};
use dol_sim::RechargeTable;
use dol_streams::Purpose;
use dol_submod::{
    Cardinality, CoverageFamily, DecayFamily, Maximizer, WeightedCoverage, lazy_greedy, maximize,
};
use rand::seq::index::sample;
use serde::{Deserialize, Serialize};

use super::data::Prepared;
use super::model::Model;
use super::structured::LandingTrained;

use super::row::Row;

/// What step 4 needs besides the trained models: the family and setting, the test contexts,
/// the training contexts' tables (for context-free), and how the full-strength rows decide.
pub struct EvalSetup<'a> {
    /// The paper's family (the networks' weights, the fitted `w`).
    pub family: &'a DecayFamily,
    /// Tours chosen per context.
    pub n_g: usize,
    /// The test contexts (with their fresh rollouts' tables).
    pub test: &'a [Prepared],
    /// The training contexts' fit tables (context-free's data).
    pub train_tables: &'a [&'a RechargeTable],
    /// Random selections averaged per test context.
    pub random_selections: usize,
    /// The cell's seed (the random baseline's stream).
    pub seed: u64,
    /// The full-strength rows' maximiser (`None`: the paper's rows only).
    pub full: Option<Maximizer>,
    /// The landing family (for the structured rows).
    pub landing: Option<&'a CoverageFamily>,
}

/// Each row's expected number of UAVs recharged on each test context.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Evaluation {
    rows: Vec<(Row, Vec<f64>)>,
}

impl Evaluation {
    /// The rows evaluated, in table order.
    pub fn rows(&self) -> impl Iterator<Item = Row> + '_ {
        self.rows.iter().map(|r| r.0)
    }

    /// A row's per-context values (empty if the row was not evaluated).
    #[must_use]
    pub fn values(&self, row: Row) -> &[f64] {
        self.rows
            .iter()
            .find(|r| r.0 == row)
            .map_or(&[], |r| r.1.as_slice())
    }
}

/// Step 4: every trained model in `models` (in table order) and every baseline, on the fresh
/// rollouts of the `test` contexts; then, with `setup.full`, the same networks and baselines
/// decided at full strength and the structured `landing` models. The random baseline draws
/// from the generator of [`Purpose::RandomRow`], context after context; the context-free
/// selection is greedy (or at full strength, the maximiser's) on the average of the
/// `train_tables`.
///
/// # Errors
/// A test context without evaluation rollouts, or weights the family rejects.
pub fn evaluate(
    setup: &EvalSetup<'_>,
    models: &[Model],
    landing: &[LandingTrained],
) -> Result<Evaluation> {
    let EvalSetup {
        family,
        n_g,
        test,
        train_tables,
        random_selections,
        seed,
        ..
    } = *setup;
    let eval: Vec<&RechargeTable> = test
        .iter()
        .map(|c| {
            c.eval_table.as_ref().ok_or_else(|| {
                ExperimentError::Data("a test context has no evaluation rollouts".into())
            })
        })
        .collect::<Result<_>>()?;
    let mut rows = Vec::new();
    for m in models {
        rows.push((
            Row::Trained(m.method),
            evaluate_model(family, n_g, test, m)?,
        ));
    }
    let n_tours = family.n_items();
    let mut rng = Purpose::RandomRow.rng(seed, 0);
    let random = eval
        .iter()
        .map(|t| {
            (0..random_selections)
                .map(|_| t.expected(&sample(&mut rng, n_tours, n_g).into_vec()))
                .sum::<f64>()
                / random_selections as f64
        })
        .collect();
    rows.push((Row::Random, random));
    let fixed = simulator_greedy(train_tables, n_g)?;
    rows.push((
        Row::ContextFree,
        eval.iter().map(|t| t.expected(&fixed)).collect(),
    ));
    let fitted = test
        .iter()
        .zip(&eval)
        .map(|(c, t)| Ok(t.expected(&decide(family, n_g, &c.w_true)?)))
        .collect::<Result<_>>()?;
    rows.push((Row::OracleFittedW, fitted));
    let simulator = test
        .iter()
        .zip(&eval)
        .map(|(c, t)| Ok(t.expected(&simulator_greedy(&[&c.fit_table], n_g)?)))
        .collect::<Result<_>>()?;
    rows.push((Row::OracleSimulator, simulator));
    if let Some(maximizer) = setup.full {
        full_strength_rows(setup, maximizer, models, landing, &eval, &mut rows)?;
    }
    Ok(Evaluation { rows })
}

/// The full-strength rows: every network decided by `maximizer`, the structured models, context-free
/// and both oracles by `maximizer`. Test contexts in parallel; the values are in context order.
fn full_strength_rows(
    setup: &EvalSetup<'_>,
    maximizer: Maximizer,
    models: &[Model],
    landing: &[LandingTrained],
    eval: &[&RechargeTable],
    rows: &mut Vec<(Row, Vec<f64>)>,
) -> Result<()> {
    use rayon::prelude::*;
    let EvalSetup {
        family, n_g, test, ..
    } = *setup;
    let per_context = |f: &(dyn Fn(&Prepared) -> Result<Vec<usize>> + Sync)| -> Result<Vec<f64>> {
        test.par_iter()
            .zip(eval)
            .map(|(c, t)| Ok(t.expected(&f(c)?)))
            .collect()
    };
    for m in models {
        let values = per_context(&|c| Ok(decide_with(family, n_g, &m.predict(&c.z), maximizer)?))?;
        rows.push((Row::Full(m.method), values));
    }
    if let Some(landing_family) = setup.landing {
        for l in landing {
            let values = per_context(&|c| l.decide(landing_family, n_g, &c.z, maximizer))?;
            rows.push((Row::Landing(l.method), values));
        }
    }
    let fixed = simulator_best(setup.train_tables, n_g, maximizer)?;
    rows.push((
        Row::ContextFreeFull,
        eval.iter().map(|t| t.expected(&fixed)).collect(),
    ));
    let fitted = per_context(&|c| Ok(decide_with(family, n_g, &c.w_true, maximizer)?))?;
    rows.push((Row::OracleFittedWFull, fitted));
    let simulator = per_context(&|c| simulator_best(&[&c.fit_table], n_g, maximizer))?;
    rows.push((Row::OracleSimulatorFull, simulator));
    Ok(())
}

/// A trained model's expected number recharged on each test context (fresh rollouts).
///
/// # Errors
/// A test context without evaluation rollouts, or weights the family rejects.
pub fn evaluate_model(
    family: &DecayFamily,
    n_g: usize,
    test: &[Prepared],
    model: &Model,
) -> Result<Vec<f64>> {
    test.iter()
        .map(|c| {
            let t = c.eval_table.as_ref().ok_or_else(|| {
                ExperimentError::Data("a test context has no evaluation rollouts".into())
            })?;
            Ok(t.expected(&decide(family, n_g, &model.predict(&c.z))?))
        })
        .collect()
}

/// The simulator's expected value averaged over contexts as a weighted coverage of their landings
/// (each landing weighs 1 / (rollouts · contexts)): with one table, that context's expected number
/// recharged; with the training tables, the average over the training contexts.
///
/// # Errors
/// Tables of different tour counts.
pub fn coverage_of(tables: &[&RechargeTable]) -> Result<WeightedCoverage> {
    let n_tours = tables.first().map_or(0, |t| t.n_tours());
    let mut covers: Vec<Vec<u32>> = vec![Vec::new(); n_tours];
    let mut weights = Vec::new();
    for t in tables {
        let offset = weights.len() as u32;
        for (k, cover) in covers.iter_mut().enumerate() {
            cover.extend(t.landings_of(k).into_iter().map(|l| l + offset));
        }
        let w = 1.0 / (t.n_rollouts() as f64 * tables.len() as f64);
        weights.extend(std::iter::repeat_n(w, t.n_landings()));
    }
    Ok(WeightedCoverage::new(covers, weights)?)
}

/// [`coverage_of`] with the landings that the same tours recharge merged into one element of
/// their summed weight: the same function (to rounding), far fewer elements (in coverage mode
/// at most one per road vertex), so that an exact enumeration over it is cheap.
///
/// # Errors
/// Tables of different tour counts.
pub fn merged_coverage_of(tables: &[&RechargeTable]) -> Result<WeightedCoverage> {
    let n_tours = tables.first().map_or(0, |t| t.n_tours());
    let mut groups: HashMap<Vec<u32>, usize> = HashMap::new();
    let mut weights: Vec<f64> = Vec::new();
    let mut covers: Vec<Vec<u32>> = vec![Vec::new(); n_tours];
    for t in tables {
        if t.n_tours() != n_tours {
            return Err(ExperimentError::Data(format!(
                "recharge tables of {} and {n_tours} tours",
                t.n_tours()
            )));
        }
        let mut by_landing: Vec<Vec<u32>> = vec![Vec::new(); t.n_landings()];
        for k in 0..n_tours {
            for l in t.landings_of(k) {
                by_landing[l as usize].push(k as u32);
            }
        }
        let w = 1.0 / (t.n_rollouts() as f64 * tables.len() as f64);
        for tours in by_landing {
            if tours.is_empty() {
                continue;
            }
            let next = groups.len();
            let g = *groups.entry(tours.clone()).or_insert_with(|| {
                weights.push(0.0);
                for &k in &tours {
                    covers[k as usize].push(next as u32);
                }
                next
            });
            weights[g] += w;
        }
    }
    Ok(WeightedCoverage::new(covers, weights)?)
}

/// The maximiser `maximizer` on [`merged_coverage_of`]: the full-strength simulator oracle (one table)
/// or context-free selection (the training tables).
///
/// # Errors
/// As [`merged_coverage_of`], `n_g` larger than the tours, or an enumeration too large.
pub fn simulator_best(
    tables: &[&RechargeTable],
    n_g: usize,
    maximizer: Maximizer,
) -> Result<Vec<usize>> {
    let objective = merged_coverage_of(tables)?;
    let n_tours = tables.first().map_or(0, |t| t.n_tours());
    Ok(maximize(&objective, &Cardinality::new(n_tours, n_g)?, maximizer)?.items)
}

/// Lazy greedy on [`coverage_of`]: the simulator oracle's selection (one table) or the
/// context-free selection (the training tables).
///
/// # Errors
/// As [`coverage_of`], or `n_g` larger than the tours.
pub fn simulator_greedy(tables: &[&RechargeTable], n_g: usize) -> Result<Vec<usize>> {
    let objective = coverage_of(tables)?;
    let n_tours = tables.first().map_or(0, |t| t.n_tours());
    Ok(lazy_greedy(&objective, &Cardinality::new(n_tours, n_g)?)?.items)
}
