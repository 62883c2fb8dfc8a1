//! Submodularity, monotonicity and approximation guarantees on random instances, against brute force.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

mod common;

use common::*;
use dol_submod::{
    Cardinality, Concave, Constraint, DecayFamily, FeatureBased, LinearObjective, Objective,
    OracleMatroid, PartitionMatroid, exhaustive, greedy, lazy_greedy, stochastic_greedy,
};
use proptest::prelude::*;
use rand::RngExt;
use rand::seq::SliceRandom;

const ONE_MINUS_INV_E: f64 = 1.0 - 1.0 / std::f64::consts::E;

/// Checks `gain(A, u) ≥ gain(B, u) ≥ 0` for random nested `A ⊆ B` and `u ∉ B`, and that `value`
/// equals the sum of gains.
fn check_submodular<O: Objective>(f: &O, seed: u64) {
    let n = f.n_items();
    let mut rng = rng(seed);
    for _ in 0..40 {
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(&mut rng);
        let b_len = rng.random_range(0..n);
        let a_len = rng.random_range(0..=b_len);
        let u = order[b_len];
        let (mut sa, mut sb) = (f.empty_state(), f.empty_state());
        for &i in &order[..a_len] {
            f.insert(&mut sa, i);
        }
        for &i in &order[..b_len] {
            f.insert(&mut sb, i);
        }
        let (ga, gb) = (f.gain(&sa, u), f.gain(&sb, u));
        assert!(gb >= -1e-12, "gain {gb} < 0: not monotone");
        assert!(
            ga >= gb - 1e-9 * (1.0 + ga.abs()),
            "gain grew from {ga} to {gb}: not submodular"
        );
        let v_b = f.value(&order[..b_len]).unwrap();
        let v_b_u = f.value(&order[..=b_len]).unwrap();
        assert!((v_b_u - v_b - gb).abs() <= 1e-9 * (1.0 + v_b_u.abs()));
    }
}

/// Checks `gain == w · Δ` and `value == w · φ`.
fn check_linear<O: LinearObjective>(f: &O, seed: u64) {
    let n = f.n_items();
    let mut rng = rng(seed);
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let len = rng.random_range(0..n);
    let mut state = f.empty_state();
    for &i in &order[..len] {
        f.insert(&mut state, i);
    }
    let w = f.weights();
    for u in order[len..].iter().copied() {
        let mut delta = vec![0.0; w.len()];
        f.add_gain_features(&state, u, 1.0, &mut delta);
        let lin: f64 = delta.iter().zip(w).map(|(d, w)| d * w).sum();
        let g = f.gain(&state, u);
        assert!(
            (lin - g).abs() <= 1e-9 * (1.0 + g.abs()),
            "w·Δ = {lin} but gain = {g}"
        );
    }
    let phi = f.features(&order[..len]).unwrap();
    let lin: f64 = phi.iter().zip(w).map(|(p, w)| p * w).sum();
    let v = f.value(&order[..len]).unwrap();
    assert!((lin - v).abs() <= 1e-9 * (1.0 + v.abs()));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn decay_family_is_monotone_submodular_and_linear(seed in any::<u64>(), n in 2usize..14, p in 1usize..10) {
        let mut r = rng(seed);
        let (family, w) = decay_instance(&mut r, n, p, 0.0, 3.0);
        let f = family.with_weights(&w).unwrap();
        check_submodular(&f, seed ^ 1);
        check_linear(&f, seed ^ 2);
    }

    #[test]
    fn feature_based_is_monotone_submodular_and_linear(seed in any::<u64>(), n in 2usize..14, d in 1usize..12) {
        let f = feature_instance(&mut rng(seed), n, d);
        check_submodular(&f, seed ^ 1);
        check_linear(&f, seed ^ 2);
    }

    #[test]
    fn coverage_is_monotone_submodular_and_linear(seed in any::<u64>(), n in 2usize..14, e in 1usize..20) {
        let f = coverage_instance(&mut rng(seed), n, e);
        check_submodular(&f, seed ^ 1);
        check_linear(&f, seed ^ 2);
    }

    /// The decay family is the feature-based form with one dimension per (part, γ), and its
    /// incremental features agree with `g_γ(ψ)` computed directly from the totals.
    #[test]
    fn decay_family_equals_its_feature_based_form(seed in any::<u64>(), n in 1usize..10, p in 1usize..6) {
        let mut r = rng(seed);
        let (family, w) = decay_instance(&mut r, n, p, 0.0, 3.0);
        let gammas = family.gammas().to_vec();
        let mut x = Vec::new();
        for u in 0..n {
            let mut row = vec![0.0; family.n_params()];
            for (part, c) in family.counts(u) {
                for j in 0..gammas.len() {
                    row[part * gammas.len() + j] = f64::from(c);
                }
            }
            x.extend(row);
        }
        let hs = (0..family.n_params()).map(|k| Concave::Geometric(gammas[k % gammas.len()])).collect();
        let fb = FeatureBased::per_dim(x, family.n_params(), hs).unwrap().with_weights(w.clone()).unwrap();
        let f = family.with_weights(&w).unwrap();
        let all: Vec<usize> = (0..n).collect();
        let (a, b) = (f.value(&all).unwrap(), fb.value(&all).unwrap());
        prop_assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()));
        let mut state = f.empty_state();
        for &u in &all { f.insert(&mut state, u); }
        let direct = family.features_from_totals(&state.psi);
        let incremental = f.features(&all).unwrap();
        for (d, i) in direct.iter().zip(&incremental) {
            prop_assert!((d - i).abs() <= 1e-9 * (1.0 + d.abs()));
        }
    }

    #[test]
    fn lazy_greedy_equals_greedy(seed in any::<u64>(), n in 1usize..40, k in 1usize..8) {
        let mut r = rng(seed);
        let (family, w) = decay_instance(&mut r, n, 5, 0.0, 2.0);
        let f = family.with_weights(&w).unwrap();
        let card = Cardinality::new(n, k).unwrap();
        let (g, l) = (greedy(&f, &card).unwrap(), lazy_greedy(&f, &card).unwrap());
        prop_assert_eq!(&g.items, &l.items);
        prop_assert!(l.gain_evaluations <= g.gain_evaluations);
        let fb = feature_instance(&mut r, n, 6);
        let (blocks, caps) = random_blocks(&mut r, n, 3.min(n));
        let m = PartitionMatroid::new(&blocks, &caps).unwrap();
        prop_assert_eq!(greedy(&fb, &m).unwrap().items, lazy_greedy(&fb, &m).unwrap().items);
        let cov = coverage_instance(&mut r, n, 12);
        prop_assert_eq!(greedy(&cov, &card).unwrap().items, lazy_greedy(&cov, &card).unwrap().items);
    }

    #[test]
    fn greedy_meets_one_minus_inv_e_under_cardinality(seed in any::<u64>(), n in 1usize..12, k in 1usize..5) {
        let mut r = rng(seed);
        let card = Cardinality::new(n, k).unwrap();
        let (family, w) = decay_instance(&mut r, n, 4, 0.0, 2.0);
        let f = family.with_weights(&w).unwrap();
        let cov = coverage_instance(&mut r, n, 10);
        for (g, opt) in [
            (greedy(&f, &card).unwrap().value, exhaustive(&f, &card).unwrap().value),
            (greedy(&cov, &card).unwrap().value, exhaustive(&cov, &card).unwrap().value),
        ] {
            prop_assert!(g >= ONE_MINUS_INV_E * opt - 1e-9, "greedy {} < (1-1/e) opt {}", g, opt);
            prop_assert!(g <= opt + 1e-9);
        }
    }

    #[test]
    fn greedy_meets_one_half_under_matroids(seed in any::<u64>(), n in 2usize..12, blocks in 1usize..4) {
        let mut r = rng(seed);
        let (bl, caps) = random_blocks(&mut r, n, blocks.min(n));
        let m = PartitionMatroid::new(&bl, &caps).unwrap();
        let cov = coverage_instance(&mut r, n, 10);
        let (g, opt) = (greedy(&cov, &m).unwrap(), exhaustive(&cov, &m).unwrap());
        prop_assert!(g.value >= 0.5 * opt.value - 1e-9);
        // A graphic matroid (forests of a random multigraph on 5 vertices) through the oracle.
        let edges: Vec<(usize, usize)> = (0..n).map(|_| (r.random_range(0..5), r.random_range(0..5))).collect();
        let forest = move |set: &[usize]| {
            let mut parent: Vec<usize> = (0..5).collect();
            fn find(p: &mut [usize], x: usize) -> usize { if p[x] == x { x } else { let r = find(p, p[x]); p[x] = r; r } }
            set.iter().all(|&e| {
                let (a, b) = (find(&mut parent, edges[e].0), find(&mut parent, edges[e].1));
                if a == b { false } else { parent[a] = b; true }
            })
        };
        if let Ok(om) = OracleMatroid::new(n, forest) {
            let fb = feature_instance(&mut r, n, 4);
            let (g, opt) = (greedy(&fb, &om).unwrap(), exhaustive(&fb, &om).unwrap());
            prop_assert!(g.value >= 0.5 * opt.value - 1e-9);
            prop_assert!(g.items.len() == om.max_size());
            prop_assert_eq!(g.items, lazy_greedy(&fb, &om).unwrap().items);
        }
    }

    #[test]
    fn stochastic_greedy_is_feasible_and_near_greedy_on_average(seed in any::<u64>(), n in 5usize..40) {
        let mut r = rng(seed);
        let (family, w) = decay_instance(&mut r, n, 5, 0.1, 2.0);
        let f = family.with_weights(&w).unwrap();
        let card = Cardinality::new(n, 3).unwrap();
        let opt_g = greedy(&f, &card).unwrap().value;
        let mean: f64 = (0..50).map(|_| {
            let s = stochastic_greedy(&f, &card, 0.1, &mut r).unwrap();
            assert_eq!(s.items.len(), 3);
            s.value
        }).sum::<f64>() / 50.0;
        // Mirzasoleiman et al.: E ≥ (1 − 1/e − δ) OPT ≥ (1 − 1/e − δ) greedy.
        prop_assert!(mean >= (ONE_MINUS_INV_E - 0.1) * opt_g - 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Lazy greedy's buckets on large instances full of exact ties (features 0..=2, unit weights,
    /// so many items share each gain), with bucket edges crossed at every step, under a
    /// cardinality constraint and a partition matroid.
    #[test]
    fn lazy_greedy_equals_greedy_on_plateaus(seed in any::<u64>(), n in 200usize..3000, d in 1usize..7, k in 1usize..40) {
        let mut r = rng(seed);
        let x: Vec<f64> = (0..n * d).map(|_| f64::from(r.random_range(0..=2u32))).collect();
        let f = FeatureBased::new(x, d, Concave::Sqrt).unwrap();
        let card = Cardinality::new(n, k).unwrap();
        let (g, l) = (greedy(&f, &card).unwrap(), lazy_greedy(&f, &card).unwrap());
        prop_assert_eq!(&g.items, &l.items);
        prop_assert_eq!(g.value, l.value);
        prop_assert!(l.gain_evaluations <= g.gain_evaluations);
        let (blocks, caps) = random_blocks(&mut r, n, 5);
        let m = PartitionMatroid::new(&blocks, &caps).unwrap();
        prop_assert_eq!(greedy(&f, &m).unwrap().items, lazy_greedy(&f, &m).unwrap().items);
    }

    /// The same on the decay family with its packed batches (three parts per byte, n ≥ 648):
    /// counts 0..=2 and weights from {0.5, 1} give many exact ties.
    #[test]
    fn lazy_greedy_equals_greedy_on_packed_decay_plateaus(seed in any::<u64>(), n in 700usize..2000, k in 1usize..25) {
        let mut r = rng(seed);
        let family = DecayFamily::new(&counts(&mut r, n, 9, 2), &paper_gammas()).unwrap();
        let w: Vec<f64> = (0..27).map(|_| if r.random_bool(0.5) { 0.5 } else { 1.0 }).collect();
        let f = family.with_weights(&w).unwrap();
        let card = Cardinality::new(n, k).unwrap();
        let (g, l) = (greedy(&f, &card).unwrap(), lazy_greedy(&f, &card).unwrap());
        prop_assert_eq!(&g.items, &l.items);
        prop_assert_eq!(g.value, l.value);
    }

    /// Gains spread over far more than the 32 octaves that get buckets of their own (weights
    /// from 1e-30 to 1e3), so most items share the lowest bucket.
    #[test]
    fn lazy_greedy_equals_greedy_across_scales(seed in any::<u64>(), n in 2usize..400, k in 1usize..20) {
        let mut r = rng(seed);
        let d = 4;
        let x: Vec<f64> = (0..n * d).map(|_| f64::from(r.random_range(0..=3u32))).collect();
        let w: Vec<f64> = (0..d).map(|_| 10f64.powf(r.random_range(-30.0..3.0))).collect();
        let f = FeatureBased::new(x, d, Concave::Log1p).unwrap().with_weights(w).unwrap();
        let card = Cardinality::new(n, k.min(n)).unwrap();
        prop_assert_eq!(greedy(&f, &card).unwrap().items, lazy_greedy(&f, &card).unwrap().items);
    }
}

#[test]
fn greedy_breaks_ties_by_lowest_index() {
    let f = DecayFamily::new(&[vec![1, 0], vec![0, 1], vec![1, 0], vec![0, 1]], &[1.0]).unwrap();
    let w = [1.0, 1.0];
    let f = f.with_weights(&w).unwrap();
    let card = Cardinality::new(4, 3).unwrap();
    assert_eq!(greedy(&f, &card).unwrap().items, vec![0, 1, 2]);
    assert_eq!(lazy_greedy(&f, &card).unwrap().items, vec![0, 1, 2]);
}

#[test]
fn lazy_greedy_saves_evaluations_on_a_large_instance() {
    let mut r = rng(5);
    let f = feature_instance(&mut r, 2000, 10);
    let card = Cardinality::new(2000, 20).unwrap();
    let (g, l) = (greedy(&f, &card).unwrap(), lazy_greedy(&f, &card).unwrap());
    assert_eq!(g.items, l.items);
    assert!(
        l.gain_evaluations * 5 < g.gain_evaluations,
        "lazy {} vs greedy {}",
        l.gain_evaluations,
        g.gain_evaluations
    );
}

#[test]
fn exhaustive_refuses_oversized_instances() {
    let mut r = rng(1);
    let f = feature_instance(&mut r, 200, 2);
    let card = Cardinality::new(200, 10).unwrap();
    assert!(matches!(
        exhaustive(&f, &card),
        Err(dol_submod::Error::TooLarge { .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The sparse, dense and lookup layouts of the decay family agree on gains, values, features
    /// and the smoothed greedy's gradients, and greedy picks the same items with each.
    #[test]
    fn decay_layouts_agree(seed in any::<u64>(), n in 1usize..40, p in 1usize..10, max_count in 1u32..12) {
        use dol_submod::{GradSample, Layout, Regularizer, Scratch, SmoothedGreedy};
        let mut r = rng(seed);
        let c = counts(&mut r, n, p, max_count);
        let w: Vec<f64> = (0..p * 3).map(|_| r.random_range(0.0..2.0)).collect();
        let fams: Vec<DecayFamily> = [Layout::Sparse, Layout::Dense, Layout::Lookup]
            .iter()
            .map(|&l| DecayFamily::with_layout(&c, &paper_gammas(), l).unwrap())
            .collect();
        prop_assert_eq!(fams[2].layout(), Layout::Lookup);
        let objs: Vec<_> = fams.iter().map(|f| f.with_weights(&w).unwrap()).collect();
        let card = Cardinality::new(n, 3).unwrap();
        let reference = greedy(&objs[0], &card).unwrap();
        for f in &objs[1..] {
            let g = greedy(f, &card).unwrap();
            prop_assert!((g.value - reference.value).abs() <= 1e-9 * (1.0 + reference.value));
            let mut state = f.empty_state();
            let mut state0 = objs[0].empty_state();
            for &item in &reference.items {
                for u in 0..n {
                    let (a, b) = (f.gain(&state, u), objs[0].gain(&state0, u));
                    prop_assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "gain {} vs {}", a, b);
                }
                f.insert(&mut state, item);
                objs[0].insert(&mut state0, item);
            }
        }
        let sg = SmoothedGreedy::new(Regularizer::Entropy, 1.0).unwrap();
        let draws: Vec<Vec<GradSample>> = objs.iter().map(|f| {
            let mut out = vec![GradSample::default(); 4];
            sg.sample_many_with_gradient(f, &card, &mut rng(seed ^ 9), &mut Scratch::new(), &mut out).unwrap();
            out
        }).collect();
        for d in &draws[1..] {
            for (a, b) in d.iter().zip(&draws[0]) {
                // Draws may differ only if rounding flips a draw, which has probability ~1e-15.
                prop_assert_eq!(&a.items, &b.items);
                for (x, y) in a.grad_ln_prob.iter().zip(&b.grad_ln_prob) {
                    prop_assert!((x - y).abs() <= 1e-9 * (1.0 + y.abs()));
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// `FeatureBased` (table look-ups for small integer features, direct evaluation otherwise)
    /// against the formula `Σ_d w_d h_d(Σ_{i∈S} x_id)` evaluated from scratch.
    /// Sizes up to 2000 items reach the packings of two and three dimensions per look-up.
    #[test]
    fn feature_based_matches_its_formula(seed in any::<u64>(), n in 1usize..2000, d in 1usize..8, max in prop::sample::select(vec![1u32, 5, 7, 15]), fractional in any::<bool>()) {
        let mut r = rng(seed);
        let shift = if fractional { 0.25 } else { 0.0 };
        let x: Vec<f64> = (0..n * d).map(|_| f64::from(r.random_range(0..=max)) + shift).collect();
        let hs: Vec<Concave> = (0..d).map(|k| [Concave::Sqrt, Concave::Log1p, Concave::Geometric(0.6), Concave::Saturate(5.0)][k % 4]).collect();
        let w: Vec<f64> = (0..d).map(|_| r.random_range(0.0..2.0)).collect();
        let f = FeatureBased::per_dim(x.clone(), d, hs.clone()).unwrap().with_weights(w.clone()).unwrap();
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(&mut r);
        let sel = &order[..r.random_range(0..=n)];
        let direct: f64 = (0..d).map(|k| w[k] * hs[k].eval(sel.iter().map(|&i| x[i * d + k]).sum())).sum();
        let v = f.value(sel).unwrap();
        prop_assert!((v - direct).abs() <= 1e-9 * (1.0 + direct.abs()), "{} vs {}", v, direct);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// On instances large enough for the lookup layout to pack two or three parts per byte, the
    /// batched gains and the expectation histogram agree with one-by-one evaluation at every
    /// state along a random sequence, and the smoothed greedy draws the same selections with the
    /// same gradients as with the sparse layout.
    #[test]
    fn packed_lookup_batches_agree(seed in any::<u64>(), n in 200usize..1500, p in 1usize..12, max_count in prop::sample::select(vec![1u32, 3, 5, 7, 15])) {
        use dol_submod::{GradSample, Layout, Regularizer, Scratch, SmoothedGreedy};
        let mut r = rng(seed);
        let c = counts(&mut r, n, p, max_count);
        let w: Vec<f64> = (0..p * 3).map(|_| r.random_range(0.0..2.0)).collect();
        let lookup = DecayFamily::with_layout(&c, &paper_gammas(), Layout::Lookup).unwrap();
        let sparse = DecayFamily::with_layout(&c, &paper_gammas(), Layout::Sparse).unwrap();
        let f = lookup.with_weights(&w).unwrap();
        let items: Vec<usize> = (0..n).collect();
        let scales: Vec<f64> = (0..n).map(|_| if r.random_bool(0.5) { 0.0 } else { r.random_range(0.0..1.0) }).collect();
        let mut state = f.empty_state();
        let mut order = items.clone();
        order.shuffle(&mut r);
        for &next in &order[..5.min(n)] {
            let mut batch = vec![0.0; n];
            f.gains(&state, &items, &mut batch);
            for (u, &b) in batch.iter().enumerate() {
                let single = f.gain(&state, u);
                prop_assert!((b - single).abs() <= 1e-12 * (1.0 + single.abs()), "item {}: {} vs {}", u, b, single);
            }
            let mut summed = vec![0.0; w.len()];
            f.add_gain_features_sum(&state, &items, &scales, &mut summed);
            let mut one_by_one = vec![0.0; w.len()];
            for (&u, &s) in items.iter().zip(&scales) {
                f.add_gain_features(&state, u, s, &mut one_by_one);
            }
            for (a, b) in summed.iter().zip(&one_by_one) {
                prop_assert!((a - b).abs() <= 1e-10 * (1.0 + b.abs()), "{} vs {}", a, b);
            }
            f.insert(&mut state, next);
        }
        let card = Cardinality::new(n, 4).unwrap();
        let sg = SmoothedGreedy::new(Regularizer::Entropy, 1.0).unwrap();
        let draws: Vec<Vec<GradSample>> = [&lookup, &sparse].iter().map(|fam| {
            let obj = fam.with_weights(&w).unwrap();
            let mut out = vec![GradSample::default(); 4];
            sg.sample_many_with_gradient(&obj, &card, &mut rng(seed ^ 3), &mut Scratch::new(), &mut out).unwrap();
            out
        }).collect();
        for (a, b) in draws[0].iter().zip(&draws[1]) {
            prop_assert_eq!(&a.items, &b.items);
            for (x, y) in a.grad_ln_prob.iter().zip(&b.grad_ln_prob) {
                prop_assert!((x - y).abs() <= 1e-9 * (1.0 + y.abs()));
            }
        }
    }
}
