//! The tables of `dol reproduce`: per setting every row's mean over seeds with its interval, the
//! paired differences, the fit's quality; the summary of both scenarios and the targets.

use std::fmt::Write as _;

use dol_learn::Method;
use dol_submod::metrics::normalized_regret_total;
use serde::Serialize;

use crate::config::{Scenario, Setting};
use crate::pipeline::{CellResult, Row, serialize_label};
use crate::stats::{Interval, R2Summary, mean_sd};

/// A mean ± standard deviation as the paper prints it (serialised as `[mean, sd]`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MeanSd(f64, f64);

/// The paper's Table I (avg # UAVs recharged), for comparison only.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PaperRow {
    dol: MeanSd,
    two_stage: MeanSd,
    random: MeanSd,
}

impl PaperRow {
    /// The paper's mean and standard deviation of a row, where it reports one.
    #[must_use]
    pub fn of_row(&self, row: Row) -> Option<(f64, f64)> {
        let MeanSd(m, sd) = match row {
            Row::Trained(Method::Dol) => self.dol,
            Row::Trained(Method::TwoStage) => self.two_stage,
            Row::Random => self.random,
            _ => return None,
        };
        Some((m, sd))
    }

    /// The paper's numbers for `setting`, if it reports it.
    fn of(setting: Setting) -> Option<Self> {
        let row = |d: (f64, f64), t: (f64, f64), r: (f64, f64)| PaperRow {
            dol: MeanSd(d.0, d.1),
            two_stage: MeanSd(t.0, t.1),
            random: MeanSd(r.0, r.1),
        };
        match (setting.n_a, setting.n_g) {
            (6, 3) => Some(row((5.3, 0.5), (4.6, 0.4), (2.1, 1.4))),
            (10, 3) => Some(row((9.2, 0.7), (8.5, 0.6), (4.5, 1.3))),
            (15, 4) => Some(row((14.1, 0.8), (13.2, 0.7), (7.5, 1.6))),
            _ => None,
        }
    }

    /// The paper's figure for `row`, where it has one.
    fn cell(&self, row: Row) -> Option<MeanSd> {
        match row {
            Row::Trained(Method::Dol) => Some(self.dol),
            Row::Trained(Method::TwoStage) => Some(self.two_stage),
            Row::Random => Some(self.random),
            _ => None,
        }
    }
}

/// One row of a setting's table.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// The row.
    #[serde(skip)]
    pub kind: Row,
    /// The row's name.
    pub row: &'static str,
    /// Mean over seeds of the per-seed mean over test contexts.
    pub mean: f64,
    /// Mean over seeds of the per-seed standard deviation over test contexts.
    pub sd_over_contexts: f64,
    /// 95 % confidence half-width over seeds (`null` from one seed).
    pub ci95_over_seeds: f64,
    /// Σ (oracle − row) / Σ oracle against the simulator oracle that decides as the row does
    /// (greedy for the paper's rows, full strength for the others), mean over seeds.
    pub normalized_regret: f64,
    /// Trained rows: mean over seeds of the kept network's validation value (what every choice
    /// is made on).
    pub validation: Option<f64>,
}

/// A paired difference of two rows over seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// The row subtracted from.
    #[serde(serialize_with = "serialize_label")]
    pub a: Row,
    /// The row subtracted.
    #[serde(serialize_with = "serialize_label")]
    pub b: Row,
    /// Mean over seeds of the per-seed difference of the test means.
    pub mean: f64,
    /// Its 95 % half-width (`null` from one seed).
    pub ci95: f64,
}

impl Difference {
    fn lower(&self) -> f64 {
        self.mean - self.ci95
    }
}

/// One setting's table.
#[derive(Debug, Clone, Serialize)]
pub struct SettingTable {
    /// UAVs.
    pub n_a: usize,
    /// UGVs.
    pub n_g: usize,
    /// Seeds.
    pub seeds: usize,
    /// Test contexts per seed.
    pub test_contexts: usize,
    /// Every row.
    pub cells: Vec<Cell>,
    /// The learned row of the paper's set-up with the best validation value (mean over seeds).
    #[serde(serialize_with = "serialize_label")]
    pub best_learned: Row,
    /// The learned row at full strength (the paper's networks decided at full strength, and the
    /// structured rows) with the best full-strength validation value, if there are such rows.
    #[serde(serialize_with = "as_label_or_null")]
    pub best_full: Option<Row>,
    /// How the full-strength rows decide (`exact`, `local search`, `greedy`), if there are any.
    pub full_strength: Option<&'static str>,
    /// Paired differences: each learned row − two-stage, and DOL and the best learned row −
    /// context-free.
    pub differences: Vec<Difference>,
    /// The fits' R² over every context of every seed.
    pub fit_r2: R2Summary,
    /// The paper's numbers, where it reports the setting.
    pub paper: Option<PaperRow>,
}

/// A row's per-seed mean over test contexts.
fn per_seed_means(cells: &[CellResult], row: Row) -> Vec<f64> {
    cells
        .iter()
        .map(|c| mean_sd(c.evaluation.values(row)).0)
        .collect()
}

fn paired(cells: &[CellResult], a: Row, b: Row) -> Difference {
    let d: Vec<f64> = per_seed_means(cells, a)
        .iter()
        .zip(per_seed_means(cells, b))
        .map(|(x, y)| x - y)
        .collect();
    let i = Interval::of(&d);
    Difference {
        a,
        b,
        mean: i.mean,
        ci95: i.ci95,
    }
}

/// The mean over seeds of a learned row's kept validation value: the paper's rows' by greedy,
/// the full-strength rows' by the full-strength maximiser.
fn validation(cells: &[CellResult], row: Row) -> Option<f64> {
    let v: Vec<f64> = cells
        .iter()
        .filter_map(|c| {
            let find = |m: Method, landing: bool| {
                c.training
                    .iter()
                    .find(|t| t.method == m && t.landing == landing)
            };
            match row {
                Row::Trained(m) => find(m, false).map(|t| t.val_value),
                Row::Full(m) => find(m, false).and_then(|t| t.val_value_full),
                Row::Landing(m) => find(m, true).map(|t| t.val_value),
                _ => None,
            }
        })
        .collect();
    (!v.is_empty()).then(|| mean_sd(&v).0)
}

/// The row of `rows` with the best validation value (ties: the last).
fn best_by_validation(cells: &[CellResult], rows: impl Iterator<Item = Row>) -> Option<Row> {
    let mut best: Option<(Row, f64)> = None;
    for r in rows {
        let v = validation(cells, r).unwrap_or(f64::NEG_INFINITY);
        // Ties go to the later row, as they always have.
        if best.is_none_or(|(_, b)| v >= b) {
            best = Some((r, v));
        }
    }
    best.map(|b| b.0)
}

/// Summarises one setting's cells (one per seed); `with_paper` puts the paper's own numbers
/// beside ours (for its scenario only: they mean nothing beside another one); `full_strength`
/// names how the full-strength rows decide.
#[must_use]
pub fn summarise(
    cells: &[CellResult],
    test_contexts: usize,
    with_paper: bool,
    full_strength: Option<&'static str>,
) -> SettingTable {
    let seeds = cells.len();
    let rows: Vec<Row> = cells
        .first()
        .map(|c| c.evaluation.rows().collect())
        .unwrap_or_default();
    let cell_of = |row: Row| {
        let per_seed: Vec<(f64, f64)> = cells
            .iter()
            .map(|c| mean_sd(c.evaluation.values(row)))
            .collect();
        let means: Vec<f64> = per_seed.iter().map(|p| p.0).collect();
        let nreg: Vec<f64> = cells
            .iter()
            .map(|c| {
                // No regret where the oracle recharges no one (nothing to normalise by).
                normalized_regret_total(c.evaluation.values(row.oracle()), c.evaluation.values(row))
                    .unwrap_or(0.0)
            })
            .collect();
        let i = Interval::of(&means);
        Cell {
            kind: row,
            row: row.label(),
            mean: i.mean,
            sd_over_contexts: per_seed.iter().map(|p| p.1).sum::<f64>() / seeds.max(1) as f64,
            ci95_over_seeds: i.ci95,
            normalized_regret: mean_sd(&nreg).0,
            validation: validation(cells, row),
        }
    };
    let learned: Vec<Method> = rows
        .iter()
        .filter_map(|r| match r {
            Row::Trained(m) => Some(*m),
            _ => None,
        })
        .collect();
    let best = match best_by_validation(cells, learned.iter().map(|&m| Row::Trained(m))) {
        Some(Row::Trained(m)) => m,
        _ => Method::Dol,
    };
    let best_full = best_by_validation(
        cells,
        rows.iter()
            .copied()
            .filter(|r| r.is_full_strength() && r.is_learned()),
    );
    let two_stage = Row::Trained(Method::TwoStage);
    let mut differences: Vec<Difference> = learned
        .iter()
        .filter(|&&m| m != Method::TwoStage)
        .map(|&m| paired(cells, Row::Trained(m), two_stage))
        .collect();
    differences.push(paired(cells, Row::Trained(Method::Dol), Row::ContextFree));
    differences.push(paired(cells, Row::Trained(best), Row::ContextFree));
    if let Some(b) = best_full {
        differences.push(paired(cells, b, Row::ContextFreeFull));
    }
    let (landing, landing_dol) = (Row::Landing(Method::TwoStage), Row::Landing(Method::Dol));
    if rows.contains(&landing) && rows.contains(&landing_dol) {
        differences.push(paired(cells, landing_dol, landing));
        if best_full != Some(landing_dol) {
            differences.push(paired(cells, landing_dol, Row::ContextFreeFull));
        }
    }
    let setting = cells
        .first()
        .map_or(Setting { n_a: 0, n_g: 0 }, |c| c.setting);
    let r2: Vec<f64> = cells.iter().flat_map(|c| c.r2.iter().copied()).collect();
    SettingTable {
        n_a: setting.n_a,
        n_g: setting.n_g,
        seeds,
        test_contexts,
        cells: rows.into_iter().map(cell_of).collect(),
        best_learned: Row::Trained(best),
        best_full,
        full_strength: best_full.and(full_strength),
        differences,
        fit_r2: R2Summary::of(&r2),
        paper: if with_paper {
            PaperRow::of(setting)
        } else {
            None
        },
    }
}

impl SettingTable {
    fn cell(&self, row: Row) -> Option<&Cell> {
        self.cells.iter().find(|c| c.kind == row)
    }

    fn difference(&self, a: Row, b: Row) -> Option<&Difference> {
        self.differences.iter().find(|d| d.a == a && d.b == b)
    }
}

/// [`serialize_label`], or `null`.
fn as_label_or_null<S: serde::Serializer>(row: &Option<Row>, s: S) -> Result<S::Ok, S::Error> {
    match row {
        Some(r) => s.serialize_str(r.label()),
        None => s.serialize_none(),
    }
}

/// `x [lo, hi]`, or a note where one seed gives no interval.
fn interval(mean: f64, half: f64) -> String {
    if half.is_finite() {
        format!("[{:.2}, {:.2}]", mean - half, mean + half)
    } else {
        "— (one seed: no interval)".into()
    }
}

fn signed(d: &Difference) -> String {
    if d.ci95.is_finite() {
        format!("{:+.3} [± {:.3}]", d.mean, d.ci95)
    } else {
        format!("{:+.3} [one seed: no interval]", d.mean)
    }
}

/// The Markdown tables of one scenario.
#[must_use]
pub fn markdown(scenario: &str, tables: &[SettingTable], quick: bool) -> String {
    let mut out = String::new();
    let smoke = if quick {
        " — QUICK MODE: a smoke test, its numbers mean nothing"
    } else {
        ""
    };
    let _ = writeln!(
        out,
        "## Scenario `{scenario}`{smoke}\n\nAverage number of UAVs recharged on held-out contexts (fresh rollouts): mean ± sd over test contexts, [95 % CI of the mean over seeds]; normalised regret against the simulator oracle; the validation value (mean simulated recharges of the kept network's validation decisions) on which every choice is made.\n"
    );
    for t in tables {
        let r2 = &t.fit_r2;
        let _ = writeln!(
            out,
            "### n_a = {}, n_g = {} ({} seeds × {} test contexts; fit R² mean {:.3}, median {:.3}, {:.0} % below 0.5, {} constant contexts of {})\n",
            t.n_a,
            t.n_g,
            t.seeds,
            t.test_contexts,
            r2.mean,
            r2.median,
            100.0 * r2.share_below_half,
            r2.constant_contexts,
            r2.contexts
        );
        let paper_col = if t.paper.is_some() { " paper |" } else { "" };
        let _ = writeln!(
            out,
            "| method | recharged | 95 % CI (seeds) | normalised regret | validation |{paper_col}\n|---|---|---|---|---|{}",
            if t.paper.is_some() { "---|" } else { "" }
        );
        for c in &t.cells {
            let paper = match t.paper {
                Some(p) => p
                    .cell(c.kind)
                    .map_or_else(|| " — |".into(), |p| format!(" {:.1} ± {:.1} |", p.0, p.1)),
                None => String::new(),
            };
            let _ = writeln!(
                out,
                "| {} | {:.2} ± {:.2} | {} | {:.3} | {} |{paper}",
                c.row,
                c.mean,
                c.sd_over_contexts,
                interval(c.mean, c.ci95_over_seeds),
                c.normalized_regret,
                c.validation
                    .map_or_else(|| "—".into(), |v| format!("{v:.2}")),
            );
        }
        let diffs: Vec<String> = t
            .differences
            .iter()
            .map(|d| format!("{} − {} {}", d.a, d.b, signed(d)))
            .collect();
        let full = match (t.full_strength, t.best_full) {
            (Some(maximizer), Some(best)) => format!(
                " The rows marked full strength, and the landing rows, decide by {maximizer} (the others by the paper's greedy); their normalised regret is against the full-strength simulator oracle. Best at full strength by validation: {best}."
            ),
            _ => String::new(),
        };
        let _ = writeln!(
            out,
            "\nPaired differences over seeds (95 % CI): {}. Best learned row of the paper's set-up by validation: {}.{full}{}\n",
            diffs.join("; "),
            t.best_learned,
            if t.paper.is_some() {
                " The paper's column is the paper's own numbers (their simulator), not ours."
            } else {
                ""
            }
        );
    }
    out
}

/// What a scenario is, for the targets it is judged on: a bundled one, the large world of
/// `configs/large.toml`, or a config of the user's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioKind {
    /// `paper` or `clustered`.
    Bundled(Scenario),
    /// `reproduce --config configs/large.toml` (a config file named `large`).
    Large,
    /// Any other config.
    Other,
}

impl ScenarioKind {
    /// The kind of a `--config` run, by the config file's name.
    #[must_use]
    pub fn of_config_named(name: &str) -> Self {
        if name == "large" {
            Self::Large
        } else {
            Self::Other
        }
    }
}

/// One scenario's results, for the summary.
pub struct ScenarioTables<'a> {
    /// Its name (`paper`, `clustered`, or a config's).
    pub name: &'a str,
    /// What it is.
    pub kind: ScenarioKind,
    /// Its tables.
    pub tables: &'a [SettingTable],
}

/// One target of the summary and whether it was met.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    /// What it asks.
    pub what: String,
    /// Whether the run met it.
    pub met: bool,
    /// The figures it was judged on.
    pub evidence: String,
}

/// The targets of the decision-oriented trainer, judged on the tables (they are benchmarks,
/// printed, not tests).
#[must_use]
pub fn targets(scenarios: &[ScenarioTables<'_>], seconds: f64, budget_s: f64) -> Vec<Target> {
    let of = |kind| {
        scenarios
            .iter()
            .filter(move |s| s.kind == ScenarioKind::Bundled(kind))
    };
    let mut out = dol_against_two_stage(scenarios);
    out.extend(of(Scenario::Clustered).flat_map(clustered_targets));
    out.extend(of(Scenario::Paper).map(paper_target));
    out.extend(full_strength_targets(scenarios));
    out.push(Target {
        what: format!("the whole run within {:.0} minutes", budget_s / 60.0),
        met: seconds <= budget_s,
        evidence: format!("{seconds:.0} s"),
    });
    out
}

/// The evidence line of every setting of `s`: `(n_a, n_g)` and what `each` says of its table.
fn per_setting(s: &ScenarioTables<'_>, each: impl Fn(&SettingTable) -> String) -> String {
    s.tables
        .iter()
        .map(|t| format!("({}, {}) {}", t.n_a, t.n_g, each(t)))
        .collect::<Vec<_>>()
        .join("; ")
}

/// DOL − two-stage, in every setting of every scenario: never worse, and above 0 in two thirds.
fn dol_against_two_stage(scenarios: &[ScenarioTables<'_>]) -> Vec<Target> {
    let (dol, two) = (Row::Trained(Method::Dol), Row::Trained(Method::TwoStage));
    let diffs: Vec<(String, Option<&Difference>)> = scenarios
        .iter()
        .flat_map(|s| s.tables.iter().map(move |t| (s.name, t)))
        .map(|(s, t)| {
            (
                format!("{s} ({}, {})", t.n_a, t.n_g),
                t.difference(dol, two),
            )
        })
        .collect();
    let not_worse = diffs
        .iter()
        .all(|(_, d)| d.is_some_and(|d| d.mean >= 0.0 && d.lower() > -0.05));
    let above = diffs
        .iter()
        .filter(|(_, d)| d.is_some_and(|d| d.lower() > 0.0))
        .count();
    let evidence = diffs
        .iter()
        .map(|(n, d)| format!("{n}: {}", d.map_or_else(|| "—".into(), signed)))
        .collect::<Vec<_>>()
        .join("; ");
    let needed = (2 * diffs.len()).div_ceil(3);
    vec![
        Target {
            what: "DOL − two-stage ≥ 0 with the paired interval's lower end above −0.05 in every setting"
                .into(),
            met: not_worse,
            evidence,
        },
        Target {
            what: format!(
                "DOL − two-stage's interval above 0 in at least {needed} of the {} settings",
                diffs.len()
            ),
            met: above >= needed,
            evidence: format!("{above} of {}", diffs.len()),
        },
    ]
}

/// The clustered scenario's: the best learned row beats context-free, and DOL comes within 5 %
/// of the oracle.
fn clustered_targets(s: &ScenarioTables<'_>) -> [Target; 2] {
    let (dol, cf) = (Row::Trained(Method::Dol), Row::ContextFree);
    [
        Target {
            what: "clustered: the best learned row (by validation) beats context-free, interval excluding 0, in every setting".into(),
            met: s.tables.iter().all(|t| {
                t.difference(t.best_learned, cf)
                    .is_some_and(|d| d.lower() > 0.0)
            }),
            evidence: per_setting(s, |t| {
                format!(
                    "{} − context-free {}",
                    t.best_learned,
                    t.difference(t.best_learned, cf)
                        .map_or_else(|| "—".into(), signed)
                )
            }),
        },
        Target {
            what: "clustered: DOL's normalised regret ≤ 0.05 in every setting".into(),
            met: s
                .tables
                .iter()
                .all(|t| t.cell(dol).is_some_and(|c| c.normalized_regret <= 0.05)),
            evidence: per_setting(s, |t| {
                format!(
                    "{:.3}",
                    t.cell(dol).map_or(f64::NAN, |c| c.normalized_regret)
                )
            }),
        },
    ]
}

/// The paper scenario's: DOL at least as good as the fixed decision.
fn paper_target(s: &ScenarioTables<'_>) -> Target {
    let (dol, cf) = (Row::Trained(Method::Dol), Row::ContextFree);
    Target {
        what: "paper: DOL ≥ context-free in every setting".into(),
        met: s
            .tables
            .iter()
            .all(|t| t.difference(dol, cf).is_some_and(|d| d.mean >= 0.0)),
        evidence: per_setting(s, |t| {
            format!(
                "DOL − context-free {}",
                t.difference(dol, cf).map_or_else(|| "—".into(), signed)
            )
        }),
    }
}

/// The structured rows' targets, on the full-strength rows (where a scenario has them): the best
/// learned row against context-free, the landing model + DOL's normalised regret, and DOL's
/// fine-tuning against its own start.
fn full_strength_targets(scenarios: &[ScenarioTables<'_>]) -> Vec<Target> {
    let cf = Row::ContextFreeFull;
    let (lm, ld) = (Row::Landing(Method::TwoStage), Row::Landing(Method::Dol));
    let mut out = Vec::new();
    let with_full: Vec<&ScenarioTables<'_>> = scenarios
        .iter()
        .filter(|s| s.tables.iter().all(|t| t.best_full.is_some()))
        .collect();
    for s in &with_full {
        let (gain, regret) = match s.kind {
            ScenarioKind::Bundled(Scenario::Paper) => (Some(0.20), 0.02),
            ScenarioKind::Bundled(Scenario::Clustered) => (None, 0.02),
            ScenarioKind::Large => (Some(2.0), 0.04),
            ScenarioKind::Other => continue,
        };
        if let Some(gain) = gain {
            let evidence: Vec<String> = s
                .tables
                .iter()
                .map(|t| {
                    format!(
                        "({}, {}) {} − context-free {}",
                        t.n_a,
                        t.n_g,
                        t.best_full.map_or("—", Row::label),
                        t.best_full
                            .and_then(|b| t.difference(b, cf))
                            .map_or_else(|| "—".into(), signed)
                    )
                })
                .collect();
            out.push(Target {
                what: format!(
                    "{}: at full strength, the best learned row (by validation) − context-free ≥ +{gain:.2} with the interval excluding 0, in every setting",
                    s.name
                ),
                met: s.tables.iter().all(|t| {
                    t.best_full
                        .and_then(|b| t.difference(b, cf))
                        .is_some_and(|d| d.mean >= gain && d.lower() > 0.0)
                }),
                evidence: evidence.join("; "),
            });
        }
        out.push(Target {
            what: format!(
                "{}: {ld}'s normalised regret against the full-strength oracle ≤ {regret:.2} in every setting",
                s.name
            ),
            met: s
                .tables
                .iter()
                .all(|t| t.cell(ld).is_some_and(|c| c.normalized_regret <= regret)),
            evidence: s
                .tables
                .iter()
                .map(|t| {
                    format!(
                        "({}, {}) {:.3}",
                        t.n_a,
                        t.n_g,
                        t.cell(ld).map_or(f64::NAN, |c| c.normalized_regret)
                    )
                })
                .collect::<Vec<_>>()
                .join("; "),
        });
    }
    let all: Vec<(&str, &SettingTable)> = with_full
        .iter()
        .flat_map(|s| s.tables.iter().map(move |t| (s.name, t)))
        .filter(|(_, t)| t.cell(ld).is_some())
        .collect();
    if !all.is_empty() {
        out.push(Target {
            what: format!(
                "{ld} − {lm} (its start) ≥ 0 with the interval's lower end above −0.05, in every setting"
            ),
            met: all.iter().all(|(_, t)| {
                t.difference(ld, lm)
                    .is_some_and(|d| d.mean >= 0.0 && d.lower() > -0.05)
            }),
            evidence: all
                .iter()
                .map(|(s, t)| {
                    format!(
                        "{s} ({}, {}): {}",
                        t.n_a,
                        t.n_g,
                        t.difference(ld, lm).map_or_else(|| "—".into(), signed)
                    )
                })
                .collect::<Vec<_>>()
                .join("; "),
        });
    }
    out
}

/// `summary.md`: each scenario's headline rows per setting, then the targets.
#[must_use]
pub fn summary_markdown(
    scenarios: &[ScenarioTables<'_>],
    targets: &[Target],
    quick: bool,
) -> String {
    let mut out = String::from("# dol reproduce — summary\n\n");
    if quick {
        out.push_str("QUICK MODE: a smoke test; its numbers mean nothing.\n\n");
    }
    out.push_str("Average number of UAVs recharged on held-out contexts, mean over seeds [95 % CI]; the best learned row is chosen by validation value. Full tables in each scenario's folder.\n\n");
    out.push_str("| scenario | setting | DOL | two-stage | best learned (by validation) | context-free | simulator oracle | DOL − two-stage | best − context-free | DOL normalised regret |\n|---|---|---|---|---|---|---|---|---|---|\n");
    let fmt = |c: Option<&Cell>| {
        c.map_or_else(
            || "—".into(),
            |c| {
                if c.ci95_over_seeds.is_finite() {
                    format!("{:.2} [± {:.2}]", c.mean, c.ci95_over_seeds)
                } else {
                    format!("{:.2}", c.mean)
                }
            },
        )
    };
    for s in scenarios {
        for t in s.tables {
            let dol = Row::Trained(Method::Dol);
            let two = Row::Trained(Method::TwoStage);
            let cf = Row::ContextFree;
            let _ = writeln!(
                out,
                "| {} | ({}, {}) | {} | {} | {}: {} | {} | {} | {} | {} | {:.3} |",
                s.name,
                t.n_a,
                t.n_g,
                fmt(t.cell(dol)),
                fmt(t.cell(two)),
                t.best_learned,
                fmt(t.cell(t.best_learned)),
                fmt(t.cell(cf)),
                fmt(t.cell(Row::OracleSimulator)),
                t.difference(dol, two).map_or_else(|| "—".into(), signed),
                t.difference(t.best_learned, cf)
                    .map_or_else(|| "—".into(), signed),
                t.cell(dol).map_or(f64::NAN, |c| c.normalized_regret)
            );
        }
    }
    let full: Vec<(&str, &SettingTable)> = scenarios
        .iter()
        .flat_map(|s| s.tables.iter().map(move |t| (s.name, t)))
        .filter(|(_, t)| t.best_full.is_some())
        .collect();
    if !full.is_empty() {
        let cf = Row::ContextFreeFull;
        let (lm, ld) = (Row::Landing(Method::TwoStage), Row::Landing(Method::Dol));
        out.push_str("\n### At full strength\n\nEvery row here decides by the same maximiser (exact where the selections can be enumerated, greedy then swap local search beyond): the paper's networks, the structured rows, context-free (the best fixed selection on the training contexts) and the simulator oracle (the best selection on the test context's own fit rollouts).\n\n");
        out.push_str("| scenario | setting | maximiser | best learned (by validation) | landing model | landing model + DOL | context-free | simulator oracle | best − context-free | + DOL − landing model | + DOL normalised regret |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
        for (name, t) in full {
            let best = t.best_full;
            let _ = writeln!(
                out,
                "| {name} | ({}, {}) | {} | {}: {} | {} | {} | {} | {} | {} | {} | {:.3} |",
                t.n_a,
                t.n_g,
                t.full_strength.unwrap_or("—"),
                best.map_or("—", Row::label),
                fmt(best.and_then(|b| t.cell(b))),
                fmt(t.cell(lm)),
                fmt(t.cell(ld)),
                fmt(t.cell(cf)),
                fmt(t.cell(Row::OracleSimulatorFull)),
                best.and_then(|b| t.difference(b, cf))
                    .map_or_else(|| "—".into(), signed),
                t.difference(ld, lm).map_or_else(|| "—".into(), signed),
                t.cell(ld).map_or(f64::NAN, |c| c.normalized_regret)
            );
        }
    }
    out.push_str("\n## Targets (benchmarks of this run, not tests)\n\n");
    for t in targets {
        let _ = writeln!(
            out,
            "- [{}] {} — {}",
            if t.met { "x" } else { " " },
            t.what,
            t.evidence
        );
    }
    out
}
