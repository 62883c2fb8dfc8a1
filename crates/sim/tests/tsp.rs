//! Held–Karp against brute force, the heuristic against Held–Karp.

use dol_sim::tsp::{held_karp, heuristic, tour_length};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};

fn points_matrix(seed: u64, m: usize) -> Vec<f64> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let p: Vec<[f64; 2]> = (0..m)
        .map(|_| [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)])
        .collect();
    let mut d = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            d[i * m + j] = (p[i][0] - p[j][0]).hypot(p[i][1] - p[j][1]);
        }
    }
    d
}

fn brute_force(d: &[f64], m: usize) -> f64 {
    fn rec(d: &[f64], m: usize, order: &mut Vec<usize>, used: &mut Vec<bool>, best: &mut f64) {
        if order.len() == m {
            *best = best.min(tour_length(d, m, order));
            return;
        }
        for v in 1..m {
            if !used[v] {
                used[v] = true;
                order.push(v);
                rec(d, m, order, used, best);
                order.pop();
                used[v] = false;
            }
        }
    }
    let mut best = f64::INFINITY;
    let mut used = vec![false; m];
    used[0] = true;
    rec(d, m, &mut vec![0], &mut used, &mut best);
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]
    #[test]
    fn held_karp_equals_brute_force(seed in any::<u64>(), m in 1usize..=9) {
        let d = points_matrix(seed, m);
        let hk = held_karp(&d, m);
        prop_assert_eq!(hk.order[0], 0);
        let mut sorted = hk.order.clone();
        sorted.sort_unstable();
        prop_assert_eq!(sorted, (0..m).collect::<Vec<_>>());
        prop_assert!((hk.length - tour_length(&d, m, &hk.order)).abs() < 1e-9);
        prop_assert!((hk.length - brute_force(&d, m)).abs() < 1e-9);
    }
}

#[test]
fn heuristic_is_within_a_few_percent_of_held_karp() {
    let mut worst: f64 = 0.0;
    let mut total_gap = 0.0;
    let mut count = 0.0;
    for m in 10..=13 {
        for seed in 0..10 {
            let d = points_matrix(seed * 31 + m as u64, m);
            let (hk, h) = (held_karp(&d, m), heuristic(&d, m));
            assert!(h.length >= hk.length - 1e-9);
            let gap = h.length / hk.length - 1.0;
            worst = worst.max(gap);
            total_gap += gap;
            count += 1.0;
        }
    }
    let mean = total_gap / count;
    eprintln!(
        "heuristic vs Held–Karp at 9–12 stops: mean gap {:.3} %, worst {:.3} %",
        100.0 * mean,
        100.0 * worst
    );
    assert!(mean < 0.02, "mean gap {mean}");
    assert!(worst < 0.08, "worst gap {worst}");
}
