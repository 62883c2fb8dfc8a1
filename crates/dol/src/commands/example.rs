//! `dol example misalignment`: the paper's Fig. 3 — a predictor fitted by MSE versus one trained
//! through the smoothed greedy, on a two-coverage-function problem with a partition matroid.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use dol_submod::{
    Constraint, LinearObjective, Objective, PartitionMatroid, Regularizer, SmoothedGreedy,
    WeightedCoverage, exact_gradient, exhaustive,
};
use serde::Serialize;

use crate::plot::misalignment::{Fit, Misalignment};
use crate::plot::save_figure;
use crate::runtime::report_swap;
use dol_experiment::store::folder::Staged;
use dol_experiment::store::output::write_json;

/// Arguments of `dol example misalignment`.
#[derive(Debug, Args)]
pub struct MisalignmentArgs {
    /// Output folder.
    #[arg(long, default_value = "out/misalignment")]
    out: PathBuf,
    /// Smoothing strength ε of the smoothed greedy used for training.
    #[arg(long, default_value_t = 0.05)]
    epsilon: f64,
    /// Gradient steps of the decision-oriented training.
    #[arg(long, default_value_t = 3000, value_parser = crate::args::count(1, 20_000))]
    steps: usize,
}

/// Items s1, s2, s3 over five elements: e0 (s1 only), e1 (s2 only), e2 (s3 only), e3 (s1, s2),
/// e4 (s1, s3). Only e1 and e2 separate the two feasible bases {s1, s2} and {s1, s3}.
fn covers() -> Vec<Vec<u32>> {
    vec![vec![0, 3, 4], vec![1, 3], vec![2, 4]]
}
/// Areas under f1 and f2: f1 favours s3 (by 0.642), f2 favours s2 (by 0.358), so {s1, s3} is
/// optimal for f_β = β f1 + (1 − β) f2 exactly when β ≥ 0.358, as in the paper.
const AREAS_1: [f64; 5] = [1.0, 0.3, 0.942, 0.2, 0.2];
const AREAS_2: [f64; 5] = [0.8, 0.858, 0.5, 0.3, 0.1];
/// The threshold β* and the ground truth's boundary z* (the paper's values).
const BETA_STAR: f64 = 0.358;
const Z_STAR: f64 = 0.8988;
const Z_MAX: f64 = 1.5;

/// The ground truth `z → β`: convex, crossing β* at z*.
fn beta_true(z: f64) -> f64 {
    (BETA_STAR * (z / Z_STAR).powi(3)).min(1.0)
}

/// `w₁ f₁ + w₂ f₂` as a linear objective in `w = (w₁, w₂)`.
struct WeightedPair {
    f: [WeightedCoverage; 2],
    w: [f64; 2],
}

impl Objective for WeightedPair {
    type State = dol_submod::objective::CoverageState;
    fn n_items(&self) -> usize {
        3
    }
    fn empty_state(&self) -> Self::State {
        self.f[0].empty_state()
    }
    fn gain(&self, state: &Self::State, item: usize) -> f64 {
        self.w[0] * self.f[0].gain(state, item) + self.w[1] * self.f[1].gain(state, item)
    }
    fn insert(&self, state: &mut Self::State, item: usize) {
        self.f[0].insert(state, item);
    }
}

impl LinearObjective for WeightedPair {
    fn weights(&self) -> &[f64] {
        &self.w
    }
    fn add_gain_features(&self, state: &Self::State, item: usize, scale: f64, out: &mut [f64]) {
        out[0] += scale * self.f[0].gain(state, item);
        out[1] += scale * self.f[1].gain(state, item);
    }
}

fn mix(w: [f64; 2]) -> Result<WeightedPair> {
    Ok(WeightedPair {
        f: [
            WeightedCoverage::new(covers(), AREAS_1.to_vec())?,
            WeightedCoverage::new(covers(), AREAS_2.to_vec())?,
        ],
        w: [w[0].max(0.0), w[1].max(0.0)],
    })
}

/// Two lines `w₁(z) = a₁ z + b₁`, `w₂(z) = a₂ z + b₂` (the paper's "two lines").
#[derive(Debug, Clone, Copy, Serialize)]
struct TwoLines {
    a1: f64,
    b1: f64,
    a2: f64,
    b2: f64,
}

impl TwoLines {
    fn at(&self, z: f64) -> [f64; 2] {
        [self.a1 * z + self.b1, self.a2 * z + self.b2]
    }

    /// Where `w₁ d₁ + w₂ d₂` changes sign (d = f({s1,s3}) − f({s1,s2}) per function): the
    /// decision boundary.
    fn boundary(&self) -> f64 {
        let (d1, d2) = (AREAS_1[2] - AREAS_1[1], AREAS_2[2] - AREAS_2[1]);
        let slope = self.a1 * d1 + self.a2 * d2;
        let intercept = self.b1 * d1 + self.b2 * d2;
        if slope == 0.0 {
            f64::NAN
        } else {
            -intercept / slope
        }
    }
}

fn least_squares(zs: &[f64], ys: &[f64]) -> (f64, f64) {
    let n = zs.len() as f64;
    let (mz, my) = (zs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = zs.iter().zip(ys).map(|(z, y)| (z - mz) * (y - my)).sum();
    let sxx: f64 = zs.iter().map(|z| (z - mz).powi(2)).sum();
    let a = sxy / sxx;
    (a, my - a * mz)
}

/// Fraction of `z ∈ [0, Z_MAX]` (a fine grid) where the model's greedy decision differs from the
/// optimal one.
fn suboptimal_fraction(lines: &TwoLines, matroid: &PartitionMatroid) -> Result<f64> {
    let grid = 3000;
    let mut wrong = 0;
    for i in 0..grid {
        let z = Z_MAX * (i as f64 + 0.5) / grid as f64;
        let b = beta_true(z);
        let truth = mix([b, 1.0 - b])?;
        let best = exhaustive(&truth, matroid)?.value;
        let chosen = dol_submod::greedy(&mix(lines.at(z))?, matroid)?;
        if truth.value(&chosen.items)? < best - 1e-12 {
            wrong += 1;
        }
    }
    Ok(f64::from(wrong) / f64::from(grid))
}

#[derive(Serialize)]
struct Report {
    beta_star: f64,
    optimal_boundary_z: f64,
    mse: ModelReport,
    dol: ModelReport,
    epsilon: f64,
    steps: usize,
    training_points: usize,
}

#[derive(Serialize)]
struct ModelReport {
    lines: TwoLines,
    boundary_z: f64,
    suboptimal_fraction: f64,
    mse: f64,
}

/// DOL: from `start`, ascend the exact expected true value of the smoothed greedy's output,
/// `∂/∂θ E_{S∼p(w(z))}[f_β(z)(S)]`, summed over the training points (plain gradient ascent with a
/// fixed step 0.05; the gradient with respect to `w` is exact, by enumeration).
fn train_dol(
    start: TwoLines,
    zs: &[f64],
    betas: &[f64],
    sg: &SmoothedGreedy,
    matroid: &PartitionMatroid,
    steps: usize,
) -> Result<TwoLines> {
    let mut dol = start;
    let lr = 0.05;
    for _ in 0..steps {
        let mut g = [0.0; 4];
        for (&z, &b) in zs.iter().zip(betas) {
            let truth = mix([b, 1.0 - b])?;
            let w = dol.at(z);
            let model = mix(w)?;
            let (_, grad) = exact_gradient(sg, &model, matroid, |s| truth.value(s).unwrap_or(0.0))?;
            // Through the clamp at 0: no gradient where a weight is clamped.
            let gw = [
                if w[0] > 0.0 { grad[0] } else { 0.0 },
                if w[1] > 0.0 { grad[1] } else { 0.0 },
            ];
            g[0] += gw[0] * z;
            g[1] += gw[0];
            g[2] += gw[1] * z;
            g[3] += gw[1];
        }
        let scale = lr / zs.len() as f64;
        dol.a1 += scale * g[0];
        dol.b1 += scale * g[1];
        dol.a2 += scale * g[2];
        dol.b2 += scale * g[3];
    }
    Ok(dol)
}

/// Runs `dol example misalignment`.
pub fn run(args: &MisalignmentArgs) -> Result<()> {
    let options = format!("epsilon = {}\nsteps = {}\n", args.epsilon, args.steps);
    let staged = Staged::begin(&args.out, "example misalignment", &options, false)?;
    let (zs, betas, report) = compute(args.epsilon, args.steps)?;
    finish(args, &staged, &zs, &betas, &report)?;
    report_swap(&args.out, &staged.commit()?);
    Ok(())
}

/// The training points, the true β and both fits' report.
fn compute(epsilon: f64, steps: usize) -> Result<(Vec<f64>, Vec<f64>, Report)> {
    let sg = SmoothedGreedy::new(Regularizer::Entropy, epsilon)?;
    let matroid = PartitionMatroid::new(&[vec![0], vec![1, 2]], &[1, 1])?;
    let _ = matroid.max_size();
    let n = 60;
    let zs: Vec<f64> = (0..n)
        .map(|i| Z_MAX * (i as f64 + 0.5) / n as f64)
        .collect();
    let betas: Vec<f64> = zs.iter().map(|&z| beta_true(z)).collect();
    let (a1, b1) = least_squares(&zs, &betas);
    let (a2, b2) = least_squares(&zs, &betas.iter().map(|b| 1.0 - b).collect::<Vec<_>>());
    let mse_lines = TwoLines { a1, b1, a2, b2 };

    let dol = train_dol(mse_lines, &zs, &betas, &sg, &matroid, steps)?;
    let mse_of = |l: &TwoLines| {
        zs.iter()
            .zip(&betas)
            .map(|(&z, &b)| {
                let w = l.at(z);
                ((w[0] - b).powi(2) + (w[1] - (1.0 - b)).powi(2)) / 2.0
            })
            .sum::<f64>()
            / n as f64
    };
    let report_of = |l: TwoLines| -> Result<ModelReport> {
        Ok(ModelReport {
            boundary_z: l.boundary(),
            suboptimal_fraction: suboptimal_fraction(&l, &matroid)?,
            mse: mse_of(&l),
            lines: l,
        })
    };
    let report = Report {
        beta_star: BETA_STAR,
        optimal_boundary_z: Z_STAR,
        mse: report_of(mse_lines)?,
        dol: report_of(dol)?,
        epsilon,
        steps,
        training_points: n,
    };
    Ok((zs, betas, report))
}

/// The figure, the JSON and the printed lines.
fn finish(
    args: &MisalignmentArgs,
    staged: &Staged,
    zs: &[f64],
    betas: &[f64],
    report: &Report,
) -> Result<()> {
    let fits = fits(report);
    save_figure(staged.dir(), "misalignment", &figure(zs, betas, &fits))?;
    write_json(&staged.dir().join("misalignment.json"), report)?;
    outln!("optimal decision boundary z* = {Z_STAR} (β = {BETA_STAR})");
    for (name, m) in [("MSE", &report.mse), ("DOL", &report.dol)] {
        outln!(
            "{name:>4}: boundary z = {:.4}, suboptimal decisions on {:.1} % of z ∈ [0, {Z_MAX}], MSE {:.5}",
            m.boundary_z,
            100.0 * m.suboptimal_fraction,
            m.mse
        );
    }
    outln!(
        "wrote {}/{{misalignment.svg, misalignment.png, misalignment.json}}",
        args.out.display()
    );
    Ok(())
}

/// The figure's data: the training points and both fits.
fn figure<'a>(zs: &'a [f64], betas: &'a [f64], fits: &'a [Fit]) -> Misalignment<'a> {
    Misalignment {
        zs,
        betas,
        fits,
        beta_star: BETA_STAR,
        z_star: Z_STAR,
        z_max: Z_MAX,
    }
}

/// The fits of `report` as the figure draws them.
fn fits(report: &Report) -> [Fit; 2] {
    [("MSE", &report.mse), ("DOL", &report.dol)].map(|(name, m)| Fit {
        name,
        w1: (m.lines.a1, m.lines.b1),
        w2: (m.lines.a2, m.lines.b2),
        boundary_z: m.boundary_z,
    })
}

#[cfg(test)]
mod tests {
    #![expect(
        clippy::unwrap_used,
        reason = "a test fails loudly on an unexpected error"
    )]

    use super::*;

    #[test]
    fn the_misalignment_figure_names_every_line_and_keeps_its_legend_off_the_data() {
        let (zs, betas, report) = compute(0.05, 200).unwrap();
        let fits = fits(&report);
        let g = crate::plot::tests::render_png(&figure(&zs, &betas, &fits));
        crate::plot::tests::check("misalignment", &g);
        for name in [
            "MSE: ŵ₂(z) (falling)",
            "DOL: ŵ₂(z) (falling)",
            "MSE: ŵ₁(z) (rising)",
        ] {
            assert!(
                g.legend_entries.iter().any(|e| e == name),
                "{name}: {:?}",
                g.legend_entries
            );
        }
    }
}
