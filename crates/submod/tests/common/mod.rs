//! Random instances shared by the integration tests.
#![allow(
    dead_code,
    clippy::unwrap_used,
    reason = "shared by several test crates, each using a part; tests fail loudly on errors"
)]

use dol_submod::{Concave, DecayFamily, FeatureBased, WeightedCoverage};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Counts in 0..=max_count for `n` items over `p` parts.
pub fn counts(rng: &mut ChaCha8Rng, n: usize, p: usize, max_count: u32) -> Vec<Vec<u32>> {
    (0..n)
        .map(|_| (0..p).map(|_| rng.random_range(0..=max_count)).collect())
        .collect()
}

pub fn paper_gammas() -> Vec<f64> {
    vec![0.001, 0.5, 1.0]
}

/// A decay family with the paper's Γ and random weights in `[lo, hi)`.
pub fn decay_instance(
    rng: &mut ChaCha8Rng,
    n: usize,
    p: usize,
    lo: f64,
    hi: f64,
) -> (DecayFamily, Vec<f64>) {
    let family = DecayFamily::new(&counts(rng, n, p, 5), &paper_gammas()).unwrap();
    let w = (0..family.n_params())
        .map(|_| rng.random_range(lo..hi))
        .collect();
    (family, w)
}

pub fn feature_instance(rng: &mut ChaCha8Rng, n: usize, d: usize) -> FeatureBased {
    let x = (0..n * d)
        .map(|_| f64::from(rng.random_range(0..=5u32)))
        .collect();
    let hs = (0..d)
        .map(|i| match i % 5 {
            0 => Concave::Sqrt,
            1 => Concave::Log1p,
            2 => Concave::Linear,
            3 => Concave::Geometric(rng.random_range(0.05..1.0)),
            _ => Concave::Saturate(rng.random_range(1.0..8.0)),
        })
        .collect();
    let w = (0..d).map(|_| rng.random_range(0.0..2.0)).collect();
    FeatureBased::per_dim(x, d, hs)
        .unwrap()
        .with_weights(w)
        .unwrap()
}

pub fn coverage_instance(rng: &mut ChaCha8Rng, n: usize, elements: usize) -> WeightedCoverage {
    let covers = (0..n)
        .map(|_| {
            (0..elements as u32)
                .filter(|_| rng.random_bool(0.35))
                .collect()
        })
        .collect();
    let w = (0..elements).map(|_| rng.random_range(0.0..3.0)).collect();
    WeightedCoverage::new(covers, w).unwrap()
}

/// A random partition of `0..n` into `blocks` blocks (each nonempty when n ≥ blocks) with
/// capacities in 1..=2.
pub fn random_blocks(
    rng: &mut ChaCha8Rng,
    n: usize,
    blocks: usize,
) -> (Vec<Vec<usize>>, Vec<usize>) {
    let mut out = vec![Vec::new(); blocks];
    for item in 0..n {
        let b = if item < blocks {
            item
        } else {
            rng.random_range(0..blocks)
        };
        out[b].push(item);
    }
    let caps = (0..blocks).map(|_| rng.random_range(1..=2)).collect();
    (out, caps)
}
