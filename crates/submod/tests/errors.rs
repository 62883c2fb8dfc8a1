//! Every constructor rejects bad input with a typed error naming what is wrong.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use dol_submod::{
    Baseline, Cardinality, Concave, DecayFamily, Error, FeatureBased, Objective, OracleMatroid,
    PartitionMatroid, Regularizer, SmoothedGreedy, WeightedCoverage, greedy,
    normalized_regret_mean, normalized_regret_total, score_function, stochastic_greedy,
};
use rand::SeedableRng;

fn family() -> DecayFamily {
    DecayFamily::new(&[vec![1, 2], vec![0, 3]], &[0.5, 1.0]).unwrap()
}

#[test]
fn decay_family_rejects_bad_counts_and_gammas() {
    assert_eq!(
        DecayFamily::new(&[], &[1.0]).unwrap_err(),
        Error::Empty { what: "counts" }
    );
    assert!(matches!(
        DecayFamily::new(&[vec![]], &[1.0]),
        Err(Error::Empty { .. })
    ));
    assert_eq!(
        DecayFamily::new(&[vec![1, 2], vec![1]], &[1.0]).unwrap_err(),
        Error::Length {
            what: "count vector",
            got: 1,
            expected: 2
        }
    );
    assert_eq!(
        DecayFamily::new(&[vec![1]], &[]).unwrap_err(),
        Error::Empty { what: "gammas" }
    );
    for bad in [0.0, -0.5, 1.5, f64::NAN] {
        assert!(matches!(
            DecayFamily::new(&[vec![1]], &[0.5, bad]),
            Err(Error::Gamma { index: 1, .. })
        ));
    }
}

#[test]
fn weights_are_validated() {
    let f = family();
    assert!(matches!(
        f.with_weights(&[1.0; 3]),
        Err(Error::Length {
            what: "weights",
            got: 3,
            expected: 4
        })
    ));
    assert!(matches!(
        f.with_weights(&[1.0, -1.0, 0.0, 0.0]),
        Err(Error::Negative {
            what: "weights",
            index: 1,
            ..
        })
    ));
    assert!(matches!(
        f.with_weights(&[1.0, 0.0, f64::NAN, 0.0]),
        Err(Error::NotFinite {
            what: "weights",
            index: 2,
            ..
        })
    ));
    assert!(matches!(
        f.with_weights(&[1.0, 0.0, 0.0, f64::INFINITY]),
        Err(Error::NotFinite { index: 3, .. })
    ));
    let fb = FeatureBased::new(vec![1.0, 2.0], 2, Concave::Sqrt).unwrap();
    assert!(matches!(
        fb.with_weights(vec![1.0, -2.0]),
        Err(Error::Negative { .. })
    ));
}

#[test]
fn feature_based_rejects_bad_features() {
    assert!(matches!(
        FeatureBased::new(vec![1.0; 5], 2, Concave::Sqrt),
        Err(Error::Length {
            what: "features",
            ..
        })
    ));
    assert!(matches!(
        FeatureBased::new(vec![1.0, -1.0], 2, Concave::Sqrt),
        Err(Error::Negative { .. })
    ));
    assert!(matches!(
        FeatureBased::new(vec![], 2, Concave::Sqrt),
        Err(Error::Empty { .. })
    ));
    assert!(matches!(
        FeatureBased::new(vec![1.0], 0, Concave::Sqrt),
        Err(Error::Empty { .. })
    ));
    assert!(matches!(
        FeatureBased::new(vec![1.0], 1, Concave::Geometric(0.0)),
        Err(Error::Gamma { .. })
    ));
    assert!(matches!(
        FeatureBased::new(vec![1.0], 1, Concave::Saturate(-1.0)),
        Err(Error::Parameter { .. })
    ));
    assert!(matches!(
        FeatureBased::per_dim(vec![1.0, 1.0], 2, vec![Concave::Sqrt]),
        Err(Error::Length { what: "h", .. })
    ));
}

#[test]
fn coverage_rejects_bad_elements() {
    assert!(matches!(
        WeightedCoverage::new(vec![vec![0, 3]], vec![1.0; 3]),
        Err(Error::Element {
            item: 0,
            element: 3,
            ..
        })
    ));
    assert!(matches!(
        WeightedCoverage::new(vec![vec![0], vec![1, 1]], vec![1.0; 3]),
        Err(Error::Element {
            item: 1,
            element: 1,
            reason: "listed twice"
        })
    ));
    assert!(matches!(
        WeightedCoverage::new(vec![], vec![1.0]),
        Err(Error::Empty { .. })
    ));
    assert!(matches!(
        WeightedCoverage::new(vec![vec![0]], vec![-1.0]),
        Err(Error::Negative { .. })
    ));
}

#[test]
fn constraints_reject_degenerate_input() {
    assert!(matches!(
        Cardinality::new(3, 0),
        Err(Error::Parameter { what: "k", .. })
    ));
    assert!(matches!(Cardinality::new(0, 1), Err(Error::Empty { .. })));
    // Item 1 is in no block (item 2 cannot exist with 2 items listed).
    assert!(matches!(
        PartitionMatroid::new(&[vec![0], vec![2]], &[1, 1]),
        Err(Error::Blocks { item: 2, .. })
    ));
    assert!(matches!(
        PartitionMatroid::new(&[vec![0, 1], vec![1, 2]], &[1, 1]),
        Err(Error::Blocks { .. })
    ));
    assert!(matches!(
        PartitionMatroid::new(&[vec![0]], &[1, 1]),
        Err(Error::Length {
            what: "capacities",
            ..
        })
    ));
    assert!(matches!(
        PartitionMatroid::new(&[vec![0, 1]], &[0]),
        Err(Error::Constraint { .. })
    ));
    assert!(matches!(
        PartitionMatroid::new(&[], &[]),
        Err(Error::Empty { .. })
    ));
    assert!(matches!(
        OracleMatroid::new(3, |_: &[usize]| false),
        Err(Error::Constraint { .. })
    ));
    assert!(matches!(
        OracleMatroid::new(3, |s: &[usize]| s.is_empty()),
        Err(Error::Constraint { .. })
    ));
    assert!(matches!(
        OracleMatroid::new(0, |_: &[usize]| true),
        Err(Error::Empty { .. })
    ));
}

#[test]
fn mismatched_sizes_and_bad_selections_are_errors() {
    let w = [1.0; 4];
    let f = family();
    let f = f.with_weights(&w).unwrap();
    let card = Cardinality::new(3, 1).unwrap();
    assert_eq!(
        greedy(&f, &card).unwrap_err(),
        Error::SizeMismatch {
            objective: 2,
            constraint: 3
        }
    );
    assert!(matches!(f.value(&[0, 5]), Err(Error::Item { item: 5, .. })));
    assert!(matches!(
        f.value(&[1, 1]),
        Err(Error::Item {
            item: 1,
            reason: "selected twice",
            ..
        })
    ));
    let sg = SmoothedGreedy::new(Regularizer::Entropy, 1.0).unwrap();
    let part = PartitionMatroid::new(&[vec![0, 1]], &[1]).unwrap();
    assert!(matches!(
        sg.ln_prob(&f, &part, &[0, 1]),
        Err(Error::Item { item: 1, .. })
    ));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    for delta in [0.0, 1.0, f64::NAN] {
        assert!(matches!(
            stochastic_greedy(&f, &part, delta, &mut rng),
            Err(Error::Parameter { what: "delta", .. })
        ));
    }
}

#[test]
fn estimators_and_metrics_reject_bad_input() {
    let mut out = [0.0; 2];
    assert!(matches!(
        score_function::<&[f64]>(&[], &[], Baseline::None, &mut out),
        Err(Error::Empty { .. })
    ));
    assert!(matches!(
        score_function(&[1.0], &[[1.0, 2.0]], Baseline::LeaveOneOut, &mut out),
        Err(Error::TooFewSamples { .. })
    ));
    assert!(matches!(
        score_function(&[1.0], &[[1.0]], Baseline::None, &mut out),
        Err(Error::Length { .. })
    ));
    assert!(matches!(
        normalized_regret_total(&[1.0], &[]),
        Err(Error::Length { .. })
    ));
    assert!(matches!(
        normalized_regret_total(&[0.0], &[0.0]),
        Err(Error::Parameter { .. })
    ));
    assert!(matches!(
        normalized_regret_mean(&[1.0, 0.0], &[1.0, 0.0]),
        Err(Error::Parameter { .. })
    ));
    assert!(matches!(
        normalized_regret_mean(&[f64::NAN], &[1.0]),
        Err(Error::NotFinite { .. })
    ));
    assert!((normalized_regret_total(&[4.0, 6.0], &[3.0, 6.0]).unwrap() - 0.1).abs() < 1e-15);
    assert!((normalized_regret_mean(&[4.0, 6.0], &[3.0, 6.0]).unwrap() - 0.125).abs() < 1e-15);
}

#[test]
fn error_messages_name_the_field() {
    let e = family().with_weights(&[1.0, -2.0, 0.0, 0.0]).unwrap_err();
    assert_eq!(e.to_string(), "weights[1] = -2 is negative (must be >= 0)");
    let e = SmoothedGreedy::new(Regularizer::Quadratic, 0.0).unwrap_err();
    assert_eq!(
        e.to_string(),
        "epsilon = 0 is invalid: out of range [1e-6, 1e6] (smaller overflows the softmax and its gradient, larger is uniform)"
    );
    // The edges of the one range are accepted, the numbers beyond them are not.
    for (eps, ok) in [
        (1e-6, true),
        (1e6, true),
        (1e-320, false),
        (1e308, false),
        (f64::NAN, false),
    ] {
        assert_eq!(
            SmoothedGreedy::new(Regularizer::Entropy, eps).is_ok(),
            ok,
            "{eps}"
        );
    }
}
