//! Step 4: every row of the table on the test contexts, through their fresh rollouts.

use anyhow::{Context as _, Result};
use dol_learn::{Method, decide};
use dol_sim::RechargeTable;
use dol_submod::{Cardinality, DecayFamily, WeightedCoverage, lazy_greedy};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Model, Prepared};

/// A row of the results table: a trained method or a baseline. Each has one name, here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Row {
    /// A network trained by this method; greedy on its `ŵ`.
    Trained(Method),
    /// `n_g` tours uniformly at random (mean over `random_selections` draws per context).
    Random,
    /// The one selection best on average over the training contexts (ignores the context).
    ContextFree,
    /// Greedy on the fitted true `w` of the test context (the learned methods' oracle).
    OracleFittedW,
    /// Greedy on the simulator's expected value of the test context's fit rollouts.
    OracleSimulator,
}

impl Row {
    /// The name tables print.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Trained(m) => m.label(),
            Self::Random => "random",
            Self::ContextFree => "context-free",
            Self::OracleFittedW => "oracle: greedy on fitted w",
            Self::OracleSimulator => "oracle: greedy on simulator",
        }
    }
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
/// rollouts of the `test` contexts. The random baseline draws from the ChaCha8 generator of
/// `seed ^ 0xAB`, context after context; the context-free selection is greedy on the average of the
/// `train_tables`.
///
/// # Errors
/// A test context without evaluation rollouts, or weights the family rejects.
pub fn evaluate(
    family: &DecayFamily,
    n_g: usize,
    test: &[Prepared],
    train_tables: &[&RechargeTable],
    models: &[Model],
    random_selections: usize,
    seed: u64,
) -> Result<Evaluation> {
    let eval: Vec<&RechargeTable> = test
        .iter()
        .map(|c| {
            c.eval_table
                .as_ref()
                .context("a test context has no evaluation rollouts")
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
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xAB);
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
    Ok(Evaluation { rows })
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
            let t = c
                .eval_table
                .as_ref()
                .context("a test context has no evaluation rollouts")?;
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
