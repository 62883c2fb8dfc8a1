//! The decay family's factored softmax step (one pass, no `exp` per item) against the default
//! step (the gains, one `exp` per kept item, the weighted gain features), and the smoothed greedy
//! on top of each.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

mod common;

use common::*;
use dol_submod::{
    Cardinality, DecayFamily, DecayObjective, DecayState, GradSample, Layout, LinearObjective,
    Objective, Regularizer, Scratch, SmoothedGreedy, SoftmaxStep,
};

/// A decay objective that hides its own `softmax_step`, so that the trait's default runs.
struct Plain<'a>(DecayObjective<'a>);

impl Objective for Plain<'_> {
    type State = DecayState;
    fn n_items(&self) -> usize {
        self.0.n_items()
    }
    fn empty_state(&self) -> DecayState {
        self.0.empty_state()
    }
    fn gain(&self, state: &DecayState, item: usize) -> f64 {
        self.0.gain(state, item)
    }
    fn gains(&self, state: &DecayState, items: &[usize], out: &mut [f64]) {
        self.0.gains(state, items, out);
    }
    fn insert(&self, state: &mut DecayState, item: usize) {
        self.0.insert(state, item);
    }
}

impl LinearObjective for Plain<'_> {
    fn weights(&self) -> &[f64] {
        self.0.weights()
    }
    fn add_gain_features(&self, state: &DecayState, item: usize, scale: f64, out: &mut [f64]) {
        self.0.add_gain_features(state, item, scale, out);
    }
    fn add_gain_features_sum(
        &self,
        state: &DecayState,
        items: &[usize],
        scales: &[f64],
        out: &mut [f64],
    ) {
        self.0.add_gain_features_sum(state, items, scales, out);
    }
}

/// A lookup-layout family of `n` items over `parts` parts (counts 0–5) and weights in [0, 1).
fn lookup_instance(
    r: &mut rand_chacha::ChaCha8Rng,
    n: usize,
    parts: usize,
) -> (DecayFamily, Vec<f64>) {
    let family =
        DecayFamily::with_layout(&counts(r, n, parts, 5), &paper_gammas(), Layout::Lookup).unwrap();
    let w = (0..family.n_params())
        .map(|_| rand::RngExt::random_range(r, 0.0..1.0))
        .collect();
    (family, w)
}

/// One step's outputs, normalised: probabilities, running sums over the total, expectation.
struct Step {
    probs: Vec<f64>,
    cumulative: Vec<f64>,
    expected: Vec<f64>,
    largest_weight: f64,
}

fn step<O: LinearObjective<State = DecayState>>(
    obj: &O,
    state: &DecayState,
    items: &[usize],
    epsilon: f64,
) -> Step {
    let n = items.len();
    let (mut weights, mut cumulative) = (vec![0.0; n], vec![0.0; n]);
    let mut expected = vec![0.0; obj.weights().len()];
    let total = obj.softmax_step(
        state,
        items,
        SoftmaxStep {
            inv_eps: 1.0 / epsilon,
            flush_log: dol_submod::FLUSH_LOG,
            weights: &mut weights,
            cumulative: &mut cumulative,
            expected: &mut expected,
            work: &mut Vec::new(),
            work_items: &mut Vec::new(),
        },
    );
    assert_eq!(cumulative.last().copied(), Some(total));
    Step {
        probs: weights.iter().map(|w| w / total).collect(),
        cumulative: cumulative.iter().map(|c| c / total).collect(),
        expected: expected.iter().map(|e| e / total).collect(),
        largest_weight: weights.iter().copied().fold(0.0, f64::max),
    }
}

/// Instances whose counts pack into three groups (9 parts) and into ten (20 parts), at several
/// selections, and smoothing strengths from one that flushes most items to one that flushes none.
#[test]
fn factored_step_agrees_with_the_default_within_1e_12() {
    let mut r = rng(41);
    let mut fast_steps = 0;
    for (n, parts) in [(1000, 9), (700, 9), (400, 20)] {
        let (family, w) = lookup_instance(&mut r, n, parts);
        let fast = family.with_weights(&w).unwrap();
        let plain = Plain(fast);
        for epsilon in [0.002, 0.05, 0.2, 1.0, 20.0] {
            let mut state = fast.empty_state();
            let mut items: Vec<usize> = (0..n).collect();
            for round in 0..4 {
                let a = step(&fast, &state, &items, epsilon);
                let b = step(&plain, &state, &items, epsilon);
                let case = format!("n={n} parts={parts} ε={epsilon} round {round}");
                for (t, (pa, pb)) in a.probs.iter().zip(&b.probs).enumerate() {
                    assert_eq!(*pa == 0.0, *pb == 0.0, "{case}: flush of item {t} differs");
                    assert!((pa - pb).abs() <= 1e-12 * pb, "{case}: p[{t}] {pa} vs {pb}");
                }
                for (ca, cb) in a.cumulative.iter().zip(&b.cumulative) {
                    assert!(
                        (ca - cb).abs() <= 1e-12,
                        "{case}: running sums {ca} vs {cb}"
                    );
                }
                for (ea, eb) in a.expected.iter().zip(&b.expected) {
                    assert!(
                        (ea - eb).abs() <= 1e-12 * eb.abs().max(1e-3),
                        "{case}: {ea} vs {eb}"
                    );
                }
                // The default's largest weight is exactly 1; the factored one carries a scale.
                assert_eq!(b.largest_weight, 1.0);
                fast_steps += usize::from(a.largest_weight != 1.0);
                // Move on: insert the most probable item.
                let (pos, _) = b.probs.iter().enumerate().fold((0, -1.0), |best, (i, &p)| {
                    if p > best.1 { (i, p) } else { best }
                });
                fast.insert(&mut state, items.remove(pos));
            }
        }
    }
    // Most steps took the factored path (the smallest ε falls back to the default on purpose).
    assert!(fast_steps >= 3 * 4 * 3, "{fast_steps} factored steps");
}

/// The smoothed greedy's training samples on the factored path: the same draws from the same
/// stream, `ln p` and `∇ ln p` within 1e-12 of the default path, the same features.
#[test]
fn sample_many_draws_the_same_items_on_both_paths() {
    let (family, w) = lookup_instance(&mut rng(42), 1000, 9);
    let fast = family.with_weights(&w).unwrap();
    let plain = Plain(fast);
    let card = Cardinality::new(1000, 10).unwrap();
    for epsilon in [0.1, 0.2, 0.5] {
        let sg = SmoothedGreedy::new(Regularizer::Entropy, epsilon).unwrap();
        let mut a = vec![GradSample::default(); 40];
        let mut b = a.clone();
        sg.sample_many_with_gradient(&fast, &card, &mut rng(7), &mut Scratch::new(), &mut a)
            .unwrap();
        sg.sample_many_with_gradient(&plain, &card, &mut rng(7), &mut Scratch::new(), &mut b)
            .unwrap();
        let mut distinct = std::collections::HashSet::new();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.items, y.items, "ε={epsilon}");
            assert_eq!(x.features, y.features);
            assert!((x.ln_prob - y.ln_prob).abs() <= 1e-12 * y.ln_prob.abs());
            let diff: f64 = x
                .grad_ln_prob
                .iter()
                .zip(&y.grad_ln_prob)
                .map(|(p, q)| (p - q).powi(2))
                .sum();
            let scale: f64 = y.grad_ln_prob.iter().map(|q| q * q).sum();
            assert!(diff.sqrt() <= 1e-12 * scale.sqrt(), "ε={epsilon}");
            // The closed-form replay agrees too.
            let replay = sg.grad_ln_prob(&fast, &card, &x.items).unwrap();
            let diff: f64 = replay
                .iter()
                .zip(&y.grad_ln_prob)
                .map(|(p, q)| (p - q).powi(2))
                .sum();
            assert!(diff.sqrt() <= 1e-12 * scale.sqrt());
            assert!((sg.ln_prob(&fast, &card, &x.items).unwrap() - x.ln_prob).abs() <= 1e-10);
            distinct.insert(x.items.clone());
        }
        // The draws are spread: the comparison covers many prefixes, not one.
        assert!(
            distinct.len() > 10,
            "ε={epsilon}: {} distinct",
            distinct.len()
        );
    }
}

/// A cardinality bound that hides `uniform_insert`, so that the sampler asks item by item.
struct ItemWise(Cardinality);

impl dol_submod::Constraint for ItemWise {
    type State = usize;
    fn n_items(&self) -> usize {
        self.0.n_items()
    }
    fn max_size(&self) -> usize {
        self.0.max_size()
    }
    fn empty_state(&self) -> usize {
        self.0.empty_state()
    }
    fn can_insert(&self, state: &usize, item: usize) -> bool {
        self.0.can_insert(state, item)
    }
    fn insert(&self, state: &mut usize, item: usize) {
        self.0.insert(state, item);
    }
}

#[test]
fn candidates_copied_by_ranges_are_those_asked_item_by_item() {
    // 130 items: blocks of 64 with and without chosen items, and a partial last block.
    for (n, k) in [(130, 12), (64, 64), (1000, 10), (7, 7)] {
        let (family, w) = lookup_instance(&mut rng(n as u64), n, 9);
        let obj = family.with_weights(&w).unwrap();
        let card = Cardinality::new(n, k).unwrap();
        let item_wise = ItemWise(Cardinality::new(n, k).unwrap());
        let sg = SmoothedGreedy::new(Regularizer::Entropy, 0.2).unwrap();
        let mut a = vec![GradSample::default(); 20];
        let mut b = a.clone();
        sg.sample_many_with_gradient(&obj, &card, &mut rng(3), &mut Scratch::new(), &mut a)
            .unwrap();
        sg.sample_many_with_gradient(&obj, &item_wise, &mut rng(3), &mut Scratch::new(), &mut b)
            .unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.items.len(), k.min(n), "n {n} k {k}");
            assert_eq!(x.items, y.items, "n {n} k {k}");
            assert_eq!(x.ln_prob.to_bits(), y.ln_prob.to_bits());
            assert_eq!(x.grad_ln_prob, y.grad_ln_prob);
        }
    }
}
