//! Each method's per-example gradient against an independent computation: finite differences of
//! the loss it descends (with the same random draws), closed forms, and the exact gradient.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use dol_learn::{Example, GradientKind, Loss, Method, TrainConfig};
use dol_submod::{Cardinality, DecayFamily, LinearObjective, Objective, lazy_greedy};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn instance(seed: u64) -> (DecayFamily, Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let counts: Vec<Vec<u32>> = (0..8)
        .map(|_| (0..3).map(|_| rng.random_range(0..=3)).collect())
        .collect();
    let family = DecayFamily::new(&counts, &[0.5, 1.0]).unwrap();
    let w_hat = (0..6).map(|_| rng.random_range(0.5..2.0)).collect();
    let w_true = (0..6).map(|_| rng.random_range(0.5..2.0)).collect();
    (family, w_hat, w_true)
}

fn no_oracle(_: &[usize]) -> f64 {
    0.0
}

fn example(w_true: &[f64]) -> Example<'static> {
    Example {
        z: Vec::new(),
        w_true: w_true.to_vec(),
        oracle: &no_oracle,
    }
}

/// `w · φ(greedy(w'))` as a function of `w` at fixed `w'`-independent draws: greedy's value.
fn greedy_value(family: &DecayFamily, k: usize, w: &[f64]) -> f64 {
    let f = family.with_weights(w).unwrap();
    let s = lazy_greedy(&f, &Cardinality::new(family.n_items(), k).unwrap()).unwrap();
    f.value(&s.items).unwrap()
}

fn central_difference(f: impl Fn(&[f64]) -> f64, at: &[f64], h: f64) -> Vec<f64> {
    (0..at.len())
        .map(|k| {
            let (mut p, mut m) = (at.to_vec(), at.to_vec());
            p[k] += h;
            m[k] -= h;
            (f(&p) - f(&m)) / (2.0 * h)
        })
        .collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn spo_plus_is_the_derivative_of_its_loss() {
    let (family, w_hat, w_true) = instance(1);
    let k = 3;
    let config = TrainConfig::default();
    let loss = Loss::new(&family, k, Method::SpoPlus, &config, 0, 0.2, 1.0).unwrap();
    let g = loss.gradient(&w_hat, &example(&w_true), 0).unwrap();
    // SPO+ for maximisation: max_S (2ŵ − w)·φ(S) − 2ŵ·φ(S*(w)) + w·φ(S*(w)), maxima by greedy.
    let best = {
        let f = family.with_weights(&w_true).unwrap();
        let s = lazy_greedy(&f, &Cardinality::new(8, k).unwrap()).unwrap();
        f.features(&s.items).unwrap()
    };
    let spo = |w: &[f64]| {
        let shifted: Vec<f64> = w
            .iter()
            .zip(&w_true)
            .map(|(a, b)| (2.0 * a - b).max(0.0))
            .collect();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        greedy_value(&family, k, &shifted) - 2.0 * dot(w, &best) + dot(&w_true, &best)
    };
    let clamped = w_hat
        .iter()
        .zip(&w_true)
        .filter(|(a, b)| 2.0 * **a < **b)
        .count();
    assert!(clamped > 0, "the instance should exercise the clamp");
    let fd = central_difference(spo, &w_hat, 1e-7);
    assert!(max_abs_diff(&g, &fd) < 1e-5, "{g:?} vs {fd:?}");
    assert!(
        g.iter().any(|v| v.abs() > 1e-3),
        "a zero subgradient proves nothing"
    );
    // At ŵ = w the decision is right and the subgradient vanishes.
    let at_truth = loss.gradient(&w_true, &example(&w_true), 0).unwrap();
    assert!(at_truth.iter().all(|v| v.abs() < 1e-12));
}

#[test]
fn pfyl_is_the_derivative_of_the_perturbed_maximum_with_the_same_draws() {
    let (family, w_hat, w_true) = instance(2);
    let k = 2;
    let config = TrainConfig {
        samples: 16,
        ..TrainConfig::default()
    };
    let seed = 9;
    // σ large enough that decisions change and some perturbed weights are clamped.
    let sigma = 0.8;
    let loss = Loss::new(&family, k, Method::Pfyl, &config, seed, 0.2, sigma).unwrap();
    let stream = 77;
    let g = loss.gradient(&w_hat, &example(&w_true), stream).unwrap();
    let draws: Vec<Vec<f64>> = {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        (0..config.samples)
            .map(|_| {
                (0..w_hat.len())
                    .map(|_| StandardNormal.sample(&mut rng))
                    .collect()
            })
            .collect()
    };
    // F(θ) = mean_m max_S (θ + σ z_m)·φ(S); FY gradient = ∇F(ŵ) − φ(S*(w)).
    let perturbed_max = |theta: &[f64]| {
        draws
            .iter()
            .map(|z| {
                let w: Vec<f64> = theta
                    .iter()
                    .zip(z)
                    .map(|(t, z)| (t + sigma * z).max(0.0))
                    .collect();
                greedy_value(&family, k, &w)
            })
            .sum::<f64>()
            / draws.len() as f64
    };
    let best = {
        let f = family.with_weights(&w_true).unwrap();
        let s = lazy_greedy(&f, &Cardinality::new(8, k).unwrap()).unwrap();
        f.features(&s.items).unwrap()
    };
    let fd: Vec<f64> = central_difference(perturbed_max, &w_hat, 1e-7)
        .iter()
        .zip(&best)
        .map(|(a, b)| a - b)
        .collect();
    assert!(max_abs_diff(&g, &fd) < 1e-5, "{g:?} vs {fd:?}");
    assert!(g.iter().any(|v| v.abs() > 1e-3));
}

#[test]
fn the_exact_dol_gradient_is_the_derivative_of_the_expectation_and_the_mean_of_the_estimates() {
    let (family, w_hat, w_true) = instance(3);
    let k = 2;
    let epsilon = 0.5;
    let exact_config = TrainConfig {
        gradient: GradientKind::Exact,
        exact_max_outcomes: 100_000,
        ..TrainConfig::default()
    };
    let exact = Loss::new(&family, k, Method::Dol, &exact_config, 0, epsilon, 1.0)
        .unwrap()
        .gradient(&w_hat, &example(&w_true), 0)
        .unwrap();
    // −∂/∂ŵ E[w·φ(S)] by finite differences of the enumerated expectation.
    let sg = dol_submod::SmoothedGreedy::new(dol_submod::Regularizer::Entropy, epsilon).unwrap();
    let card = Cardinality::new(8, k).unwrap();
    let expectation = |w: &[f64]| {
        let f = family.with_weights(w).unwrap();
        let dot = |phi: &[f64]| phi.iter().zip(&w_true).map(|(p, q)| p * q).sum::<f64>();
        -sg.exact_expectation(&f, &card, |_, phi| dot(phi), usize::MAX)
            .unwrap()
            .unwrap()
            .value
    };
    let fd = central_difference(expectation, &w_hat, 1e-6);
    assert!(max_abs_diff(&exact, &fd) < 1e-6, "{exact:?} vs {fd:?}");
    assert!(exact.iter().any(|v| v.abs() > 1e-3));
    // The score-function estimates average to it: mean of 4000 streams within 4 standard errors.
    let config = TrainConfig {
        samples: 10,
        ..TrainConfig::default()
    };
    let sf = Loss::new(&family, k, Method::Dol, &config, 0, epsilon, 1.0).unwrap();
    let runs: Vec<Vec<f64>> = (0..4000)
        .map(|s| sf.gradient(&w_hat, &example(&w_true), s).unwrap())
        .collect();
    for j in 0..w_hat.len() {
        let v: Vec<f64> = runs.iter().map(|r| r[j]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
        let se = (var / v.len() as f64).sqrt();
        assert!(
            (mean - exact[j]).abs() < 4.0 * se + 1e-12,
            "component {j}: estimate {mean} ± {se}, exact {}",
            exact[j]
        );
    }
    // With a budget below the support, "exact" falls back to the score function.
    let capped = TrainConfig {
        gradient: GradientKind::Exact,
        exact_max_outcomes: 3,
        ..TrainConfig::default()
    };
    let fallback = Loss::new(&family, k, Method::Dol, &capped, 0, epsilon, 1.0)
        .unwrap()
        .gradient(&w_hat, &example(&w_true), 5)
        .unwrap();
    assert_eq!(fallback, sf.gradient(&w_hat, &example(&w_true), 5).unwrap());
}

#[test]
fn the_combined_loss_adds_the_scaled_mse_gradient() {
    let (family, w_hat, w_true) = instance(4);
    let plain = Loss::new(
        &family,
        2,
        Method::SpoPlus,
        &TrainConfig::default(),
        0,
        0.2,
        1.0,
    )
    .unwrap()
    .gradient(&w_hat, &example(&w_true), 0)
    .unwrap();
    let config = TrainConfig {
        mse_weight: 3.0,
        ..TrainConfig::default()
    };
    let combined = Loss::new(&family, 2, Method::SpoPlus, &config, 0, 0.2, 1.0)
        .unwrap()
        .gradient(&w_hat, &example(&w_true), 0)
        .unwrap();
    for j in 0..w_hat.len() {
        let mse = 3.0 * 2.0 * (w_hat[j] - w_true[j]) / w_hat.len() as f64;
        assert!((combined[j] - plain[j] - mse).abs() < 1e-12);
    }
}
