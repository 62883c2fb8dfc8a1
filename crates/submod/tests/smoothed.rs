//! The smoothed greedy and its gradient estimators against exact enumeration and finite differences.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

mod common;

use std::collections::HashMap;

use common::*;
use dol_submod::{
    Baseline, Cardinality, Constraint, DecayFamily, GradSample, LinearObjective, Objective,
    PartitionMatroid, Regularizer, Scratch, SmoothedGreedy, exact_gradient, exhaustive, greedy,
    score_function,
};
use proptest::prelude::*;

const REGULARIZERS: [Regularizer; 2] = [Regularizer::Entropy, Regularizer::Quadratic];

/// Smoothing strong enough that several candidates have positive probability on the test
/// instances (gains of order 1–10): sparsemax needs a larger ε than softmax for that.
fn epsilon_for(reg: Regularizer) -> f64 {
    match reg {
        Regularizer::Entropy => 2.0,
        Regularizer::Quadratic => 5.0,
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let diff: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    if norm(&diff) == 0.0 {
        0.0
    } else {
        norm(&diff) / norm(b)
    }
}

/// `∇_w ln p(S)` in closed form against central finite differences of `ln p(S; w)`.
fn check_gradient<C: Constraint>(
    family: &DecayFamily,
    w: &[f64],
    cons: &C,
    reg: Regularizer,
    seed: u64,
) {
    let sg = SmoothedGreedy::new(reg, epsilon_for(reg)).unwrap();
    let f = family.with_weights(w).unwrap();
    let mut r = rng(seed);
    for _ in 0..5 {
        let s = sg.sample_with_gradient(&f, cons, &mut r).unwrap();
        let replayed = sg.grad_ln_prob(&f, cons, &s.items).unwrap();
        assert!(
            rel_err(&replayed, &s.grad_ln_prob) < 1e-12,
            "{reg:?} {:?} {:?} {:?}",
            s.items,
            replayed,
            s.grad_ln_prob
        );
        assert!((sg.ln_prob(&f, cons, &s.items).unwrap() - s.ln_prob).abs() < 1e-12);
        let h = 1e-6;
        let fd: Vec<f64> = (0..w.len())
            .map(|k| {
                let (mut wp, mut wm) = (w.to_vec(), w.to_vec());
                wp[k] += h;
                wm[k] -= h;
                let lp = sg
                    .ln_prob(&family.with_weights(&wp).unwrap(), cons, &s.items)
                    .unwrap();
                let lm = sg
                    .ln_prob(&family.with_weights(&wm).unwrap(), cons, &s.items)
                    .unwrap();
                (lp - lm) / (2.0 * h)
            })
            .collect();
        assert!(
            norm(&fd) > 1e-3,
            "{reg:?}: a degenerate instance, the gradient is 0"
        );
        let err = rel_err(&s.grad_ln_prob, &fd);
        assert!(
            err < 1e-6,
            "{reg:?}: relative error {err:e} between closed form and finite differences"
        );
    }
}

#[test]
fn grad_ln_prob_matches_finite_differences() {
    for (seed, reg) in [
        (1, Regularizer::Entropy),
        (2, Regularizer::Quadratic),
        (3, Regularizer::Entropy),
        (4, Regularizer::Quadratic),
    ] {
        let mut r = rng(seed);
        let (family, w) = decay_instance(&mut r, 8, 4, 0.5, 2.0);
        check_gradient(&family, &w, &Cardinality::new(8, 3).unwrap(), reg, seed);
        let (blocks, caps) = random_blocks(&mut r, 8, 3);
        check_gradient(
            &family,
            &w,
            &PartitionMatroid::new(&blocks, &caps).unwrap(),
            reg,
            seed,
        );
    }
}

/// Total variation between the sampler's empirical distribution over 10⁵ draws and the exact one.
fn check_sampler<C: Constraint>(
    family: &DecayFamily,
    w: &[f64],
    cons: &C,
    reg: Regularizer,
    eps: f64,
) {
    let sg = SmoothedGreedy::new(reg, eps).unwrap();
    let f = family.with_weights(w).unwrap();
    let exact = sg.distribution(&f, cons).unwrap();
    let total: f64 = exact.iter().map(|o| o.prob).sum();
    assert!((total - 1.0).abs() < 1e-12, "probabilities sum to {total}");
    let mut r = rng(99);
    let draws = 100_000;
    let mut counts: HashMap<Vec<usize>, usize> = HashMap::new();
    for _ in 0..draws {
        let s = sg.sample(&f, cons, &mut r).unwrap();
        *counts.entry(s.items).or_default() += 1;
    }
    let mut tv = 0.0;
    for o in &exact {
        tv += (o.prob - counts.remove(&o.items).unwrap_or(0) as f64 / draws as f64).abs();
        assert!((sg.ln_prob(&f, cons, &o.items).unwrap() - o.prob.ln()).abs() < 1e-9);
    }
    assert!(
        counts.is_empty(),
        "drew sequences outside the support: {counts:?}"
    );
    tv *= 0.5;
    assert!(tv < 0.01, "{reg:?}: total variation {tv}");
    // A distribution spread over several outcomes, so the test can fail.
    assert!(exact.len() >= 4, "{} outcomes", exact.len());
}

#[test]
fn sampler_matches_exact_distribution() {
    let mut r = rng(7);
    let (family, w) = decay_instance(&mut r, 6, 3, 0.2, 1.0);
    let card = Cardinality::new(6, 2).unwrap();
    let part = PartitionMatroid::new(&[vec![0, 1, 2], vec![3, 4, 5]], &[1, 1]).unwrap();
    for reg in REGULARIZERS {
        check_sampler(&family, &w, &card, reg, epsilon_for(reg));
        check_sampler(&family, &w, &part, reg, epsilon_for(reg));
    }
}

/// `(mean, MSE against the exact gradient)` of the score-function estimator over `reps`
/// repetitions with `n` samples each.
fn estimator_runs(
    (sg, f, cons): (
        &SmoothedGreedy,
        &dol_submod::DecayObjective<'_>,
        &Cardinality,
    ),
    (w_true, exact): (&[f64], &[f64]),
    baseline: Baseline,
    (n, reps): (usize, usize),
    seed: u64,
) -> (Vec<f64>, f64) {
    let mut r = rng(seed);
    let mut scratch = Scratch::new();
    let mut samples = vec![GradSample::default(); n];
    let mut mean = vec![0.0; exact.len()];
    let mut mse = 0.0;
    for _ in 0..reps {
        sg.sample_many_with_gradient(f, cons, &mut r, &mut scratch, &mut samples)
            .unwrap();
        let q: Vec<f64> = samples
            .iter()
            .map(|s| s.features.iter().zip(w_true).map(|(p, w)| p * w).sum())
            .collect();
        let scores: Vec<&[f64]> = samples.iter().map(|s| s.grad_ln_prob.as_slice()).collect();
        let mut g = vec![0.0; exact.len()];
        score_function(&q, &scores, baseline, &mut g).unwrap();
        mse += g
            .iter()
            .zip(exact)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>();
        for (m, v) in mean.iter_mut().zip(&g) {
            *m += v / reps as f64;
        }
    }
    (mean, mse / reps as f64)
}

#[test]
fn score_function_estimator_is_unbiased_and_loo_reduces_variance() {
    // Five tours, each mostly in a part of its own; the true objective values only part 0, so Q
    // varies strongly between selections and the gradient has a clear signal against the noise of
    // the no-baseline estimator (whose variance grows with E[Q²]).
    let counts = vec![
        vec![4, 1, 0, 0],
        vec![0, 3, 1, 0],
        vec![1, 0, 3, 0],
        vec![0, 0, 1, 3],
        vec![2, 0, 0, 2],
    ];
    let family = DecayFamily::new(&counts, &paper_gammas()).unwrap();
    let w_hat = vec![0.3, 0.2, 0.2, 0.5, 0.3, 0.4, 0.2, 0.2, 0.3, 0.4, 0.1, 0.3];
    let mut w_true = vec![0.0; 12];
    w_true[1] = 1.0;
    w_true[2] = 0.5;
    let card = Cardinality::new(5, 2).unwrap();
    let truth = family.with_weights(&w_true).unwrap();
    for reg in REGULARIZERS {
        let sg = SmoothedGreedy::new(reg, epsilon_for(reg)).unwrap();
        let f = family.with_weights(&w_hat).unwrap();
        let (_, exact) = exact_gradient(&sg, &f, &card, |s| truth.value(s).unwrap()).unwrap();
        // 10⁵ samples: 10⁴ repetitions of 10.
        let (mean_none, mse_none) = estimator_runs(
            (&sg, &f, &card),
            (&w_true, &exact),
            Baseline::None,
            (10, 10_000),
            1,
        );
        let (mean_loo, mse_loo) = estimator_runs(
            (&sg, &f, &card),
            (&w_true, &exact),
            Baseline::LeaveOneOut,
            (10, 10_000),
            2,
        );
        let (e_none, e_loo) = (rel_err(&mean_none, &exact), rel_err(&mean_loo, &exact));
        eprintln!(
            "{reg:?}: relative error {e_none:.4} (none), {e_loo:.4} (LOO); MSE {mse_none:.4e} vs {mse_loo:.4e}"
        );
        assert!(
            e_none < 0.02,
            "{reg:?}, no baseline: relative error {e_none}"
        );
        assert!(
            e_loo < 0.02,
            "{reg:?}, leave-one-out: relative error {e_loo}"
        );
        assert!(
            mse_loo < 0.5 * mse_none,
            "{reg:?}: MSE {mse_loo} (LOO) vs {mse_none} (none)"
        );
    }
}

#[test]
fn exact_gradient_matches_finite_differences_of_the_expectation() {
    let mut r = rng(12);
    let (family, w_hat) = decay_instance(&mut r, 6, 3, 0.3, 1.5);
    let (_, w_true) = decay_instance(&mut r, 6, 3, 0.0, 2.0);
    let card = Cardinality::new(6, 2).unwrap();
    let truth = family.with_weights(&w_true).unwrap();
    let q = |s: &[usize]| truth.value(s).unwrap();
    for reg in REGULARIZERS {
        let sg = SmoothedGreedy::new(reg, epsilon_for(reg)).unwrap();
        let f = family.with_weights(&w_hat).unwrap();
        let (_, exact) = exact_gradient(&sg, &f, &card, q).unwrap();
        let h = 1e-6;
        let fd: Vec<f64> = (0..w_hat.len())
            .map(|k| {
                let (mut wp, mut wm) = (w_hat.clone(), w_hat.clone());
                wp[k] += h;
                wm[k] -= h;
                let ep = exact_gradient(&sg, &family.with_weights(&wp).unwrap(), &card, q)
                    .unwrap()
                    .0;
                let em = exact_gradient(&sg, &family.with_weights(&wm).unwrap(), &card, q)
                    .unwrap()
                    .0;
                (ep - em) / (2.0 * h)
            })
            .collect();
        assert!(
            rel_err(&exact, &fd) < 1e-6,
            "{reg:?}: {}",
            rel_err(&exact, &fd)
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Sakaue's Theorem 1: `E[f(SG)] ≥ (1 − 1/e) f(OPT) − δ k`, with δ = ε ln n (entropy) or ε/2
    /// (quadratic), by exact enumeration.
    #[test]
    fn smoothed_greedy_meets_sakaue_bound(seed in any::<u64>(), n in 2usize..7, k in 1usize..4, eps in 0.01f64..3.0) {
        let mut r = rng(seed);
        let (family, w) = decay_instance(&mut r, n, 3, 0.0, 1.0);
        let f = family.with_weights(&w).unwrap();
        let card = Cardinality::new(n, k).unwrap();
        let opt = exhaustive(&f, &card).unwrap().value;
        let kk = card.max_size() as f64;
        for (reg, delta) in [(Regularizer::Entropy, eps * (n as f64).ln()), (Regularizer::Quadratic, eps / 2.0)] {
            let sg = SmoothedGreedy::new(reg, eps).unwrap();
            let expected: f64 = sg.distribution(&f, &card).unwrap().iter()
                .map(|o| o.prob * f.value(&o.items).unwrap()).sum();
            prop_assert!(expected >= (1.0 - 1.0 / std::f64::consts::E) * opt - delta * kk - 1e-9,
                "{:?}: E[f] = {} < bound, opt {}", reg, expected, opt);
        }
    }
}

#[test]
fn small_epsilon_recovers_greedy() {
    for seed in 0..20 {
        let mut r = rng(seed);
        let (family, w) = decay_instance(&mut r, 15, 6, 0.1, 2.0);
        let f = family.with_weights(&w).unwrap();
        let card = Cardinality::new(15, 4).unwrap();
        let g = greedy(&f, &card).unwrap().items;
        for reg in REGULARIZERS {
            let sg = SmoothedGreedy::new(reg, 1e-6).unwrap();
            for _ in 0..20 {
                let s = sg.sample(&f, &card, &mut r).unwrap();
                assert_eq!(s.items, g, "{reg:?} seed {seed}");
                assert!(s.ln_prob > -1e-6);
            }
        }
    }
}

#[test]
fn extreme_epsilon_and_weights_stay_finite() {
    let mut r = rng(3);
    let family = DecayFamily::new(&counts(&mut r, 30, 9, 5), &paper_gammas()).unwrap();
    let card = Cardinality::new(30, 5).unwrap();
    for scale in [1e-6, 1.0, 1e3, 1e6] {
        let w: Vec<f64> = (0..27).map(|i| scale * (1.0 + (i % 4) as f64)).collect();
        let f = family.with_weights(&w).unwrap();
        for eps in [1e-4, 1e-2, 1.0, 1e1, 1e3] {
            for reg in REGULARIZERS {
                let sg = SmoothedGreedy::new(reg, eps).unwrap();
                for _ in 0..20 {
                    let s = sg.sample_with_gradient(&f, &card, &mut r).unwrap();
                    assert_eq!(s.items.len(), 5);
                    assert!(
                        s.ln_prob.is_finite() && s.ln_prob <= 1e-12,
                        "{reg:?} ε={eps} w×{scale}: ln p {}",
                        s.ln_prob
                    );
                    assert!(
                        s.grad_ln_prob
                            .iter()
                            .chain(&s.features)
                            .all(|g| g.is_finite()),
                        "{reg:?} ε={eps} w×{scale}"
                    );
                    assert!(f.value(&s.items).unwrap().is_finite());
                }
            }
        }
    }
}

#[test]
fn epsilon_is_validated() {
    for eps in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            SmoothedGreedy::new(Regularizer::Entropy, eps),
            Err(dol_submod::Error::Parameter {
                what: "epsilon",
                ..
            })
        ));
    }
}

/// Value stability: the draws from a fixed seed are pinned, so an accidental change of the random
/// stream or of the algorithm shows here.
#[test]
fn value_stability_of_seeded_draws() {
    let mut r = rng(2024);
    let (family, w) = decay_instance(&mut r, 10, 4, 0.1, 1.0);
    let f = family.with_weights(&w).unwrap();
    let card = Cardinality::new(10, 3).unwrap();
    let mut r = rng(42);
    let drawn: Vec<Vec<Vec<usize>>> = REGULARIZERS
        .iter()
        .map(|&reg| {
            let sg = SmoothedGreedy::new(reg, epsilon_for(reg)).unwrap();
            (0..4)
                .map(|_| sg.sample(&f, &card, &mut r).unwrap().items)
                .collect()
        })
        .collect();
    let pinned = vec![
        vec![vec![5, 8, 1], vec![4, 1, 0], vec![1, 7, 5], vec![1, 4, 8]],
        vec![vec![7, 1, 3], vec![0, 4, 1], vec![1, 0, 3], vec![0, 7, 1]],
    ];
    assert_eq!(drawn, pinned);
}

#[test]
fn sample_many_consumes_the_stream_like_repeated_single_samples() {
    let mut r = rng(5);
    let (family, w) = decay_instance(&mut r, 12, 5, 0.1, 1.0);
    let f = family.with_weights(&w).unwrap();
    let card = Cardinality::new(12, 3).unwrap();
    for reg in REGULARIZERS {
        let sg = SmoothedGreedy::new(reg, epsilon_for(reg)).unwrap();
        let mut batch = vec![GradSample::default(); 6];
        sg.sample_many_with_gradient(&f, &card, &mut rng(8), &mut Scratch::new(), &mut batch)
            .unwrap();
        let mut r1 = rng(8);
        for b in &batch {
            let s = sg.sample_with_gradient(&f, &card, &mut r1).unwrap();
            assert_eq!(&s.items, &b.items);
            assert!(rel_err(&s.grad_ln_prob, &b.grad_ln_prob) < 1e-12);
            let plain = sg.sample(&f, &card, &mut rng(0)).unwrap();
            assert!(plain.ln_prob <= 0.0);
        }
        assert_eq!(f.features(&batch[0].items).unwrap(), batch[0].features);
    }
}

/// The walk of `exact_expectation` gives the distribution-based exact gradient (and so, by the test
/// above, the finite differences of the expectation), and stops once its outcome budget is spent.
#[test]
fn exact_expectation_matches_the_enumerated_gradient_and_respects_its_budget() {
    let mut r = rng(31);
    let (family, w_hat) = decay_instance(&mut r, 7, 3, 0.3, 1.5);
    let (_, w_true) = decay_instance(&mut r, 7, 3, 0.0, 2.0);
    let card = Cardinality::new(7, 3).unwrap();
    let truth = family.with_weights(&w_true).unwrap();
    for reg in REGULARIZERS {
        let sg = SmoothedGreedy::new(reg, epsilon_for(reg)).unwrap();
        let f = family.with_weights(&w_hat).unwrap();
        let (mean, grad) = exact_gradient(&sg, &f, &card, |s| truth.value(s).unwrap()).unwrap();
        let walked = sg
            .exact_expectation(
                &f,
                &card,
                |s, phi| {
                    // Q through the features equals Q through the selection.
                    let by_phi: f64 = phi.iter().zip(&w_true).map(|(p, w)| p * w).sum();
                    assert!((by_phi - truth.value(s).unwrap()).abs() < 1e-9);
                    by_phi
                },
                usize::MAX,
            )
            .unwrap()
            .unwrap();
        assert!((walked.value - mean).abs() < 1e-12 * mean.abs().max(1.0));
        assert!(rel_err(&walked.gradient, &grad) < 1e-10, "{reg:?}");
        let support = sg.distribution(&f, &card).unwrap().len();
        assert_eq!(walked.outcomes, support);
        // Not vacuous: many sequences, and a gradient that is not zero.
        assert!(support > 20, "{support}");
        assert!(grad.iter().any(|g| g.abs() > 1e-6));
        // One outcome short of the support: no answer.
        let capped = sg
            .exact_expectation(&f, &card, |_, _| 1.0, support - 1)
            .unwrap();
        assert!(capped.is_none());
    }
}
