//! Exact enumeration (the full walk and branch and bound) and swap local search, each against an independent brute force over every
//! subset (bit masks, values from scratch), and the coverage family against its one-off form.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

mod common;

use common::*;
use dol_submod::{
    Cardinality, Constraint, CoverageFamily, Maximizer, Objective, PartitionMatroid,
    WeightedCoverage, binomial, branch_and_bound, exhaustive, lazy_greedy, local_search, maximize,
};
use proptest::prelude::*;
use rand_chacha::ChaCha8Rng;

/// The best value over every feasible subset, by bit masks: each subset's feasibility by
/// inserting its items in increasing order, its value by [`Objective::value`] from scratch.
fn brute_force<O: Objective, C: Constraint>(f: &O, c: &C) -> f64 {
    let n = f.n_items();
    let mut best = 0.0f64;
    for mask in 0u32..(1 << n) {
        let items: Vec<usize> = (0..n).filter(|&i| mask >> i & 1 == 1).collect();
        let mut state = c.empty_state();
        let feasible = items.iter().all(|&i| {
            let ok = c.can_insert(&state, i);
            if ok {
                c.insert(&mut state, i);
            }
            ok
        });
        if feasible {
            best = best.max(f.value(&items).unwrap());
        }
    }
    best
}

fn feasible<C: Constraint>(c: &C, items: &[usize]) -> bool {
    let mut state = c.empty_state();
    let mut seen = std::collections::HashSet::new();
    items.iter().all(|&i| {
        let ok = seen.insert(i) && c.can_insert(&state, i);
        if ok {
            c.insert(&mut state, i);
        }
        ok
    })
}

/// Checks exact and local search against the brute force on one instance.
fn check<O: Objective, C: Constraint>(f: &O, c: &C) -> Result<(), TestCaseError> {
    let opt = brute_force(f, c);
    let exact = exhaustive(f, c).unwrap();
    prop_assert!(
        (exact.value - opt).abs() <= 1e-9 * opt.max(1.0),
        "exact {} brute {}",
        exact.value,
        opt
    );
    prop_assert!(feasible(c, &exact.items));
    prop_assert!((f.value(&exact.items).unwrap() - exact.value).abs() <= 1e-9 * opt.max(1.0));
    // Branch and bound skips sets, never the answer: the same selection as the full walk.
    let bnb = branch_and_bound(f, c).unwrap();
    prop_assert_eq!(&bnb.items, &exact.items);
    prop_assert_eq!(bnb.value, exact.value);
    prop_assert!(bnb.gain_evaluations <= exact.gain_evaluations + exact.gain_evaluations / 2 + 64);
    let greedy = lazy_greedy(f, c).unwrap();
    let ls = local_search(f, c).unwrap();
    prop_assert!(feasible(c, &ls.items));
    prop_assert!((f.value(&ls.items).unwrap() - ls.value).abs() <= 1e-9 * opt.max(1.0));
    prop_assert!(
        ls.value >= greedy.value - 1e-12,
        "local search {} below greedy {}",
        ls.value,
        greedy.value
    );
    prop_assert!(ls.value <= opt + 1e-9 * opt.max(1.0));
    // Swap-optimal selections are within 1/2 of the optimum under a matroid.
    prop_assert!(
        ls.value >= 0.5 * opt - 1e-9,
        "local search {} below half of {}",
        ls.value,
        opt
    );
    // `maximize` dispatches to each.
    prop_assert_eq!(maximize(f, c, Maximizer::Exact).unwrap().items, bnb.items);
    prop_assert_eq!(
        maximize(f, c, Maximizer::Greedy).unwrap().items,
        greedy.items
    );
    prop_assert_eq!(
        maximize(f, c, Maximizer::LocalSearch).unwrap().items,
        ls.items
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn exact_and_local_search_against_brute_force_under_cardinality(seed in any::<u64>(), n in 1usize..12, k in 1usize..5) {
        let mut r = rng(seed);
        let card = Cardinality::new(n, k).unwrap();
        let (family, w) = decay_instance(&mut r, n, 4, 0.0, 2.0);
        check(&family.with_weights(&w).unwrap(), &card)?;
        check(&coverage_instance(&mut r, n, 12), &card)?;
        check(&feature_instance(&mut r, n, 5), &card)?;
    }

    #[test]
    fn exact_and_local_search_against_brute_force_under_partition_matroids(seed in any::<u64>(), n in 2usize..12, blocks in 1usize..4) {
        let mut r = rng(seed);
        let (b, caps) = random_blocks(&mut r, n, blocks);
        let m = PartitionMatroid::new(&b, &caps).unwrap();
        check(&coverage_instance(&mut r, n, 10), &m)?;
        let (family, w) = decay_instance(&mut r, n, 3, 0.0, 2.0);
        check(&family.with_weights(&w).unwrap(), &m)?;
    }

    /// For a modular objective (disjoint covers) under a cardinality bound, a swap-optimal
    /// selection is optimal.
    #[test]
    fn local_search_is_exact_on_modular_objectives(seed in any::<u64>(), n in 1usize..12, k in 1usize..6) {
        let mut r = rng(seed);
        let covers: Vec<Vec<u32>> = (0..n as u32).map(|i| vec![i]).collect();
        let w: Vec<f64> = (0..n).map(|_| rand::RngExt::random_range(&mut r, 0.0..5.0)).collect();
        let f = WeightedCoverage::new(covers, w).unwrap();
        let card = Cardinality::new(n, k).unwrap();
        let (ls, opt) = (local_search(&f, &card).unwrap(), brute_force(&f, &card));
        prop_assert!((ls.value - opt).abs() <= 1e-9);
    }

    /// The family's objective of `w` is the weighted coverage of the same covers and `w`.
    #[test]
    fn a_coverage_familys_objective_is_its_weighted_coverage(seed in any::<u64>(), n in 1usize..15, e in 1usize..25) {
        let mut r = rng(seed);
        let f = coverage_instance(&mut r, n, e);
        let covers: Vec<Vec<u32>> = (0..n).map(|u| f.cover(u).to_vec()).collect();
        let family = CoverageFamily::new(covers.clone(), e).unwrap();
        let w: Vec<f64> = (0..e).map(|_| rand::RngExt::random_range(&mut r, 0.0..3.0)).collect();
        let (a, b) = (family.with_weights(&w).unwrap(), WeightedCoverage::new(covers, w.clone()).unwrap());
        for mask in 0u32..(1 << n.min(8)) {
            let s: Vec<usize> = (0..n.min(8)).filter(|&i| mask >> i & 1 == 1).collect();
            prop_assert_eq!(a.value(&s).unwrap(), b.value(&s).unwrap());
        }
    }
}

proptest! {
    /// A coverage family objective's gains, kept by updates on every insert, equal the gains summed from
    /// scratch (to 1e-12, and exactly 0 for an item with nothing left to cover), along any
    /// insertion order; so do its gain features and their weighted sums, element by element or
    /// item by item.
    #[test]
    fn coverage_state_gains_equal_sums_from_scratch(seed in any::<u64>(), n in 1usize..20, e in 1usize..40) {
        let mut r = rng(seed);
        let c = coverage_instance(&mut r, n, e);
        let w = dol_submod::LinearObjective::weights(&c).to_vec();
        let family = CoverageFamily::new((0..n).map(|u| c.cover(u).to_vec()).collect(), e).unwrap();
        let f = family.with_weights(&w).unwrap();
        let mut order: Vec<usize> = (0..n).collect();
        rand::seq::SliceRandom::shuffle(order.as_mut_slice(), &mut r);
        let mut state = f.empty_state();
        let mut covered = vec![false; e];
        for &next in &order {
            for j in 0..n {
                let open: Vec<usize> = c.cover(j).iter().map(|&x| x as usize).filter(|&x| !covered[x]).collect();
                let scratch: f64 = open.iter().map(|&x| w[x]).sum();
                let g = f.gain(&state, j);
                prop_assert!((g - scratch).abs() <= 1e-12 * (1.0 + scratch), "item {}: {} against {}", j, g, scratch);
                prop_assert!(g >= 0.0);
                if open.is_empty() {
                    prop_assert_eq!(g.to_bits(), 0.0f64.to_bits());
                }
            }
            // The weighted sum of gain features over every item (element by element) and over
            // one item (item by item), against the indicators.
            let scales: Vec<f64> = (0..n).map(|_| rand::RngExt::random_range(&mut r, 0.0..1.0)).collect();
            let all: Vec<usize> = (0..n).collect();
            for items in [&all[..], &all[..1]] {
                let mut out = vec![0.0; e];
                dol_submod::LinearObjective::add_gain_features_sum(&f, &state, items, &scales[..items.len()], &mut out);
                for (x, &o) in out.iter().enumerate() {
                    let expect: f64 = items.iter().zip(&scales)
                        .filter(|&(&j, _)| !covered[x] && c.cover(j).contains(&(x as u32)))
                        .map(|(_, &c)| c).sum();
                    prop_assert!((o - expect).abs() <= 1e-12, "element {}: {} against {}", x, o, expect);
                }
            }
            f.insert(&mut state, next);
            for &x in c.cover(next) {
                covered[x as usize] = true;
            }
        }
    }
}

/// Checks `f`'s removals of a random selection against values from scratch, and that local
/// search through them ends swap-optimal.
fn check_removals<O: Objective>(f: &O, r: &mut ChaCha8Rng, k: usize) -> Result<(), TestCaseError> {
    let n = f.n_items();
    let mut items: Vec<usize> = (0..n).collect();
    rand::seq::SliceRandom::shuffle(items.as_mut_slice(), r);
    items.truncate(k.min(n));
    let removals = f.removals(&items).unwrap();
    let value = f.value(&items).unwrap();
    prop_assert!((removals.value - value).abs() <= 1e-12 * (1.0 + value));
    for pos in 0..items.len() {
        let mut rest: Vec<usize> = items.clone();
        rest.remove(pos);
        let rest_value = f.value(&rest).unwrap();
        prop_assert!((removals.rest[pos] - rest_value).abs() <= 1e-12 * (1.0 + value));
        for j in (0..n).filter(|j| !items.contains(j)) {
            let mut with = rest.clone();
            with.push(j);
            let gain = f.value(&with).unwrap() - rest_value;
            let got = removals.gains[pos * n + j];
            prop_assert!(
                (got - gain).abs() <= 1e-12 * (1.0 + value),
                "pos {} item {}: {} against {}",
                pos,
                j,
                got,
                gain
            );
        }
    }
    // Local search through the removals: its value is that of its items, no lower than
    // greedy's, and no swap (valued from scratch) improves on it.
    let card = Cardinality::new(n, k.min(n)).unwrap();
    let ls = local_search(f, &card).unwrap();
    let value = f.value(&ls.items).unwrap();
    prop_assert!((ls.value - value).abs() <= 1e-12 * (1.0 + value));
    prop_assert!(value >= lazy_greedy(f, &card).unwrap().value - 1e-12);
    for pos in 0..ls.items.len() {
        for j in (0..n).filter(|j| !ls.items.contains(j)) {
            let mut swapped = ls.items.clone();
            swapped[pos] = j;
            prop_assert!(f.value(&swapped).unwrap() <= value + 1e-9 * (1.0 + value));
        }
    }
    Ok(())
}

proptest! {
    /// The weighted coverages' removals (by cover counts) equal `f(S − i)` and the gains against
    /// it from scratch, and local search through them ends swap-optimal.
    #[test]
    fn coverage_removals_equal_values_from_scratch(seed in any::<u64>(), n in 1usize..16, e in 1usize..30, k in 1usize..6) {
        let mut r = rng(seed);
        let c = coverage_instance(&mut r, n, e);
        check_removals(&c, &mut r, k)?;
        let w = dol_submod::LinearObjective::weights(&c).to_vec();
        let family = CoverageFamily::new((0..n).map(|u| c.cover(u).to_vec()).collect(), e).unwrap();
        check_removals(&family.with_weights(&w).unwrap(), &mut r, k)?;
    }
}

#[test]
fn local_search_repairs_greedys_classic_mistake() {
    // Greedy takes the 2.5 item first and then one of the two halves (3.5); the two halves
    // together cover 4. One swap finds them.
    let f = WeightedCoverage::new(
        vec![vec![0, 1], vec![2, 3], vec![0, 2, 4]],
        vec![1.0, 1.0, 1.0, 1.0, 0.5],
    )
    .unwrap();
    let card = Cardinality::new(3, 2).unwrap();
    assert_eq!(lazy_greedy(&f, &card).unwrap().value, 3.5);
    let ls = local_search(&f, &card).unwrap();
    assert_eq!(ls.value, 4.0);
    let mut items = ls.items.clone();
    items.sort_unstable();
    assert_eq!(items, [0, 1]);
    assert_eq!(exhaustive(&f, &card).unwrap().value, 4.0);
}

#[test]
fn coverage_families_refuse_bad_covers_and_weights() {
    assert!(CoverageFamily::new(vec![], 3).is_err());
    assert!(CoverageFamily::new(vec![vec![3]], 3).is_err());
    assert!(CoverageFamily::new(vec![vec![1, 1]], 3).is_err());
    let family = CoverageFamily::new(vec![vec![0, 2], vec![1]], 3).unwrap();
    assert!(family.with_weights(&[1.0, 2.0]).is_err());
    assert!(family.with_weights(&[1.0, -2.0, 0.0]).is_err());
    assert!(family.with_weights(&[1.0, f64::NAN, 0.0]).is_err());
    assert_eq!(
        family
            .with_weights(&[1.0, 2.0, 4.0])
            .unwrap()
            .value(&[0])
            .unwrap(),
        5.0
    );
}

#[test]
fn binomials_count_selections() {
    assert_eq!(binomial(30, 3), 4060);
    assert_eq!(binomial(30, 4), 27_405);
    assert_eq!(binomial(5, 0), 1);
    assert_eq!(binomial(3, 5), 0);
    assert_eq!(binomial(500, 10), 245_810_588_801_891_098_700);
    assert_eq!(binomial(10_000, 5_000), u128::MAX);
}

/// On instances with many ties (integer weights, overlapping covers) branch and bound still
/// returns the full walk's selection, the lexicographically first of the best.
#[test]
fn branch_and_bound_keeps_the_first_of_tied_optima() {
    for seed in 0..200u64 {
        let mut r = rng(seed);
        let n = 10;
        let covers: Vec<Vec<u32>> = (0..n)
            .map(|_| {
                (0..6u32)
                    .filter(|_| rand::RngExt::random_bool(&mut r, 0.4))
                    .collect()
            })
            .collect();
        let f = WeightedCoverage::new(covers, vec![1.0; 6]).unwrap();
        for k in 1..=4 {
            let card = Cardinality::new(n, k).unwrap();
            let (a, b) = (
                exhaustive(&f, &card).unwrap(),
                branch_and_bound(&f, &card).unwrap(),
            );
            assert_eq!(a.items, b.items, "seed {seed}, k {k}");
            assert_eq!(a.value, b.value);
        }
    }
}
