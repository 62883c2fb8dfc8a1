//! Criterion benches of the kernels: gains per layout, greedy and lazy greedy, smoothed-greedy
//! sampling with gradients, and the score-function combination.
#![expect(
    clippy::unwrap_used,
    reason = "a benchmark whose setup fails should abort"
)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use dol_submod::{
    Baseline, Cardinality, Concave, DecayFamily, FeatureBased, GradSample, Layout, Objective,
    Regularizer, Scratch, SmoothedGreedy, greedy, lazy_greedy, score_function,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn counts(rng: &mut ChaCha8Rng, n: usize, p: usize) -> Vec<Vec<u32>> {
    (0..n)
        .map(|_| (0..p).map(|_| rng.random_range(0..=5)).collect())
        .collect()
}

fn gains(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let counts = counts(&mut rng, 1000, 9);
    let w: Vec<f64> = (0..27).map(|_| rng.random_range(0.0..1.0)).collect();
    let mut group = c.benchmark_group("decay_gains_1000_items");
    for layout in [Layout::Sparse, Layout::Dense, Layout::Lookup] {
        let family = DecayFamily::with_layout(&counts, &[0.001, 0.5, 1.0], layout).unwrap();
        let f = family.with_weights(&w).unwrap();
        let mut state = f.empty_state();
        f.insert(&mut state, 0);
        group.bench_function(BenchmarkId::from_parameter(format!("{layout:?}")), |b| {
            b.iter(|| (0..1000).map(|u| f.gain(black_box(&state), u)).sum::<f64>())
        });
        if layout == Layout::Lookup {
            // One batch: the packed codes (three parts per byte) with tables built per call.
            let items: Vec<usize> = (0..1000).collect();
            let mut out = vec![0.0; 1000];
            group.bench_function(BenchmarkId::from_parameter("Lookup batch"), |b| {
                b.iter(|| {
                    f.gains(black_box(&state), &items, &mut out);
                    out.iter().sum::<f64>()
                })
            });
        }
    }
    group.finish();
}

fn greedy_family(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = 20_000;
    let x: Vec<f64> = (0..n * 27)
        .map(|_| f64::from(rng.random_range(0..=5u32)))
        .collect();
    let f = FeatureBased::new(x, 27, Concave::Sqrt).unwrap();
    let card = Cardinality::new(n, 20).unwrap();
    let mut group = c.benchmark_group("sqrt_features_20000x27_k20");
    group.bench_function("lazy_greedy", |b| {
        b.iter(|| lazy_greedy(&f, &card).unwrap())
    });
    group.sample_size(10);
    group.bench_function("greedy", |b| b.iter(|| greedy(&f, &card).unwrap()));
    group.finish();
}

fn smoothed(c: &mut Criterion) {
    let mut group = c.benchmark_group("smoothed_greedy_10_samples_with_gradient");
    for (n, k) in [(30, 3), (1000, 10)] {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let family = DecayFamily::new(&counts(&mut rng, n, 9), &[0.001, 0.5, 1.0]).unwrap();
        let w: Vec<f64> = (0..27).map(|_| rng.random_range(0.0..1.0)).collect();
        let f = family.with_weights(&w).unwrap();
        let card = Cardinality::new(n, k).unwrap();
        for eps in [0.1, 10.0] {
            let sg = SmoothedGreedy::new(Regularizer::Entropy, eps).unwrap();
            let mut scratch = Scratch::new();
            let mut out = vec![GradSample::default(); 10];
            group.bench_function(format!("n{n}_k{k}_eps{eps}"), |b| {
                b.iter(|| {
                    sg.sample_many_with_gradient(&f, &card, &mut rng, &mut scratch, &mut out)
                        .unwrap();
                })
            });
        }
    }
    group.finish();
}

fn estimator(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let q: Vec<f64> = (0..10).map(|_| rng.random_range(0.0..10.0)).collect();
    let scores: Vec<Vec<f64>> = (0..10)
        .map(|_| (0..27).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let mut out = vec![0.0; 27];
    c.bench_function("score_function_loo_10x27", |b| {
        b.iter(|| score_function(&q, &scores, Baseline::LeaveOneOut, &mut out).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = gains, greedy_family, smoothed, estimator
}
criterion_main!(benches);
