//! Weight fitting against known weights and an independent solver; the network's gradient against
//! finite differences; DOL on a synthetic problem whose answer is known.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use dol_learn::{
    Example, LinearFamily, Method, Mlp, Predictor, TrainConfig, Trainer, fit_weights,
    fit_weights_augmented, fit_weights_dual, fit_weights_normal, fit_weights_projected_gradient,
};
use dol_submod::{DecayFamily, LinearObjective, Objective};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn family(rng: &mut ChaCha8Rng, n: usize, p: usize) -> DecayFamily {
    let counts: Vec<Vec<u32>> = (0..n)
        .map(|_| (0..p).map(|_| rng.random_range(0..=4)).collect())
        .collect();
    DecayFamily::new(&counts, &[0.001, 0.5, 1.0]).unwrap()
}

/// Feature rows of single items and of random triples.
fn design(fam: &DecayFamily, rng: &mut ChaCha8Rng, w_any: &[f64], extra: usize) -> Vec<Vec<f64>> {
    let f = fam.with_weights(w_any).unwrap();
    let mut rows: Vec<Vec<f64>> = (0..fam.n_items())
        .map(|u| f.features(&[u]).unwrap())
        .collect();
    for _ in 0..extra {
        let s = rand::seq::index::sample(rng, fam.n_items(), 3).into_vec();
        rows.push(f.features(&s).unwrap());
    }
    rows
}

#[test]
fn the_fit_recovers_known_weights_from_noiseless_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let fam = family(&mut rng, 40, 4);
    let w_true: Vec<f64> = (0..12)
        .map(|k| {
            if k % 4 == 0 {
                0.0
            } else {
                rng.random_range(0.1..2.0)
            }
        })
        .collect();
    let rows = design(&fam, &mut rng, &w_true, 200);
    let values: Vec<f64> = rows
        .iter()
        .map(|r| r.iter().zip(&w_true).map(|(a, b)| a * b).sum())
        .collect();
    let fit = fit_weights(&rows, &values, 0.0).unwrap();
    for (a, b) in fit.w.iter().zip(&w_true) {
        assert!((a - b).abs() < 1e-6, "{:?} vs {:?}", fit.w, w_true);
    }
    assert!(fit.r2 > 1.0 - 1e-9);
}

#[test]
fn the_fit_agrees_with_projected_gradient_on_noisy_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let fam = family(&mut rng, 25, 3);
    let w_true: Vec<f64> = (0..9).map(|_| rng.random_range(0.0..1.5)).collect();
    let rows = design(&fam, &mut rng, &w_true, 80);
    let values: Vec<f64> = rows
        .iter()
        .map(|r| {
            r.iter().zip(&w_true).map(|(a, b)| a * b).sum::<f64>() + rng.random_range(-0.5..0.5)
        })
        .collect();
    let xi = 0.5;
    let a = fit_weights(&rows, &values, xi).unwrap();
    let b = fit_weights_projected_gradient(&rows, &values, xi, 200_000).unwrap();
    let objective = |w: &[f64]| {
        rows.iter()
            .zip(&values)
            .map(|(r, f)| (r.iter().zip(w).map(|(x, y)| x * y).sum::<f64>() - f).powi(2))
            .sum::<f64>()
            + xi * w.iter().map(|x| x * x).sum::<f64>()
    };
    let (oa, ob) = (objective(&a.w), objective(&b.w));
    assert!(
        (oa - ob).abs() <= 1e-6 * ob,
        "NNLS {oa} vs projected gradient {ob}"
    );
    for (x, y) in a.w.iter().zip(&b.w) {
        assert!((x - y).abs() < 1e-3, "{:?} vs {:?}", a.w, b.w);
    }
    assert!(a.r2 > 0.5 && a.r2 <= 1.0);
    assert!(fit_weights(&[], &[], 0.0).is_err());
    assert!(fit_weights(&rows, &values[1..], 0.0).is_err());
    assert!(fit_weights(&rows, &values, -1.0).is_err());
}

#[test]
fn r2_is_undefined_for_constant_values_and_finite_otherwise() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let fam = family(&mut rng, 20, 3);
    let rows = design(&fam, &mut rng, &[1.0; 9], 30);
    // No tour reaches a landing: every value is 0.
    let zeros = vec![0.0; rows.len()];
    let fit = fit_weights(&rows, &zeros, 0.01).unwrap();
    assert!(fit.r2.is_nan(), "{}", fit.r2);
    assert!(fit.w.iter().all(|&w| w == 0.0));
    // Constant up to rounding (the case that gave R² = −3.5e22): still undefined, not huge.
    let nearly: Vec<f64> = (0..rows.len()).map(|i| 0.1 + 1e-17 * i as f64).collect();
    assert!(fit_weights(&rows, &nearly, 0.01).unwrap().r2.is_nan());
    // Values that vary give a finite R².
    let varying: Vec<f64> = (0..rows.len()).map(|i| (i % 5) as f64).collect();
    assert!(fit_weights(&rows, &varying, 0.01).unwrap().r2.is_finite());
}

#[test]
fn the_network_gradient_matches_finite_differences() {
    let mlp = Mlp::new(5, 8, 4, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let z: Vec<f64> = (0..5).map(|_| rng.random_range(-1.0..1.0)).collect();
    let u: Vec<f64> = (0..4).map(|_| rng.random_range(-1.0..1.0)).collect();
    let loss = |m: &Mlp| {
        m.predict(&z)
            .iter()
            .zip(&u)
            .map(|(a, b)| a * b)
            .sum::<f64>()
    };
    let mut grad = vec![0.0; mlp.params().len()];
    mlp.accumulate_gradient(&z, &u, &mut grad);
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for (k, &g) in grad.iter().enumerate() {
        let (mut p, mut m) = (mlp.clone(), mlp.clone());
        p.params_mut()[k] += h;
        m.params_mut()[k] -= h;
        let fd = (loss(&p) - loss(&m)) / (2.0 * h);
        worst = worst.max((fd - g).abs() / (1e-8 + fd.abs().max(g.abs())));
    }
    assert!(worst < 1e-5, "worst relative error {worst}");
    assert!(mlp.predict(&z).iter().all(|&w| w >= 0.0));
}

type Oracle = Box<dyn Fn(&[usize]) -> f64 + Sync>;

/// Twelve tours, each in one of four parts; the context z ∈ [0, 1] says which part matters (the
/// true weight of part p peaks at z = p/3), so the right tour depends on z and a context-blind
/// guess is wrong most of the time. The oracle is the true objective.
#[test]
fn dol_decision_loss_falls_on_a_synthetic_problem() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let counts: Vec<Vec<u32>> = (0..12)
        .map(|u| {
            (0..4)
                .map(|p| if p == u % 4 { 2 + (u / 4) as u32 } else { 0 })
                .collect()
        })
        .collect();
    let fam = DecayFamily::new(&counts, &[0.001, 0.5, 1.0]).unwrap();
    let d = fam.n_params();
    let truth_of = |z: f64| -> Vec<f64> {
        (0..d)
            .map(|k| {
                let part = (k / 3) as f64;
                (1.0 - 3.0 * (z - part / 3.0).abs()).max(0.0) + 0.01
            })
            .collect()
    };
    let zs: Vec<f64> = (0..200).map(|_| rng.random_range(0.0..1.0)).collect();
    let truths: Vec<Vec<f64>> = zs.iter().map(|&z| truth_of(z)).collect();
    let oracles: Vec<Oracle> = truths
        .iter()
        .map(|w| {
            let (w, fam) = (w.clone(), fam.clone());
            Box::new(move |s: &[usize]| fam.with_weights(&w).unwrap().value(s).unwrap()) as Oracle
        })
        .collect();
    let examples: Vec<Example<'_>> = zs
        .iter()
        .zip(&truths)
        .zip(&oracles)
        .map(|((&z, w), o)| Example {
            z: vec![z],
            w_true: w.clone(),
            oracle: o,
        })
        .collect();
    let (tr, va) = examples.split_at(150);
    let config = TrainConfig {
        epochs: 60,
        batch: 20,
        lr: 0.01,
        samples: 10,
        epsilon: 0.2,
        patience: 60,
        hidden: 16,
        ..TrainConfig::default()
    };
    let run = |seed| {
        Trainer::new(&fam, 1, &config, seed)
            .run(Method::Dol, Mlp::new(1, 16, d, 7), tr, va)
            .unwrap()
    };
    let (run, again) = (run(1), run(1));
    let first = run.log[0].val_regret;
    let last = run.log.last().unwrap().val_regret;
    eprintln!("DOL validation regret: epoch 1 {first:.4}, last {last:.4}");
    assert!(
        first > 0.2,
        "the problem is too easy: initial regret {first}"
    );
    assert!(
        last < 0.5 * first,
        "decision loss did not fall: {first} → {last}"
    );
    // Same seed, same result (determinism of the trainer).
    let regrets =
        |t: &dol_learn::Trained<Mlp>| t.log.iter().map(|l| l.val_regret).collect::<Vec<_>>();
    assert_eq!(regrets(&run), regrets(&again));
    let _ = LinearFamily::n_params(&fam);
}

#[test]
fn a_context_the_network_cannot_read_is_refused_before_training_naming_it() {
    let counts = vec![vec![1, 0], vec![0, 1], vec![1, 1]];
    let fam = DecayFamily::new(&counts, &[0.5, 1.0]).unwrap();
    let d = fam.n_params();
    let w = vec![1.0; d];
    let oracle: Oracle = {
        let fam = fam.clone();
        let w = w.clone();
        Box::new(move |s: &[usize]| fam.with_weights(&w).unwrap().value(s).unwrap())
    };
    let example = |z: Vec<f64>| Example {
        z,
        w_true: w.clone(),
        oracle: &oracle,
    };
    let config = TrainConfig {
        epochs: 1,
        ..TrainConfig::default()
    };
    let run = |train: &[Example<'_>], val: &[Example<'_>]| {
        Trainer::new(&fam, 1, &config, 0)
            .run(Method::TwoStage, Mlp::new(2, 4, d, 0), train, val)
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let good = [example(vec![0.1, 0.2]), example(vec![0.3, 0.4])];
    let short = [example(vec![0.1, 0.2]), example(vec![0.3])];
    let e = run(&good, &short);
    assert!(
        e.contains("validation context 1")
            && e.contains("an input of 1 numbers for a network of 2"),
        "{e}"
    );
    let nan = [example(vec![f64::NAN, 0.2])];
    let e = run(&nan, &good);
    assert!(
        e.contains("training context 0") && e.contains("entry 0"),
        "{e}"
    );
    // What passes the check trains.
    assert!(
        Trainer::new(&fam, 1, &config, 0)
            .run(Method::TwoStage, Mlp::new(2, 4, d, 0), &good, &good)
            .is_ok()
    );
}

#[test]
fn the_normal_equations_fit_agrees_with_the_nnls_crate_to_1e_8_in_objective() {
    // Random nonnegative designs of every shape and density, and the decay family's real rows.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut cases: Vec<Case> = Vec::new();
    for _ in 0..40 {
        let (m, d) = (rng.random_range(5..250), rng.random_range(1..120));
        let density = rng.random_range(0.05..1.0);
        cases.push(random_case(&mut rng, m, d, density));
    }
    for (n, p, extra) in [(40, 3, 120), (40, 9, 120), (120, 30, 200), (300, 100, 60)] {
        let fam = family(&mut rng, n, p);
        cases.push(family_case(&mut rng, &fam, extra));
    }
    agrees_with_the_nnls_crate(&cases, "normal equations", fit_weights_normal);
}

/// A fit problem: rows, values and the ridge ξ.
type Case = (Vec<Vec<f64>>, Vec<f64>, f64);

/// `m` random rows of `d` entries, each nonzero (uniform on [0, 3)) with probability `density`;
/// values uniform on [−1, 5); ξ one of 10⁻⁴, 0.01, 1.
fn random_case(rng: &mut ChaCha8Rng, m: usize, d: usize, density: f64) -> Case {
    let rows: Vec<Vec<f64>> = (0..m)
        .map(|_| {
            (0..d)
                .map(|_| {
                    if rng.random_range(0.0..1.0) < density {
                        rng.random_range(0.0..3.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let values: Vec<f64> = (0..m).map(|_| rng.random_range(-1.0..5.0)).collect();
    (rows, values, [1e-4, 0.01, 1.0][rng.random_range(0..3)])
}

/// The family's rows ([`design`]) with values from random true weights plus noise, ξ = 0.01.
fn family_case(rng: &mut ChaCha8Rng, fam: &DecayFamily, extra: usize) -> Case {
    let w_true: Vec<f64> = (0..fam.n_params())
        .map(|_| rng.random_range(0.0..0.5))
        .collect();
    let rows = design(fam, rng, &w_true, extra);
    let values: Vec<f64> = rows
        .iter()
        .map(|r| {
            r.iter().zip(&w_true).map(|(a, b)| a * b).sum::<f64>() + rng.random_range(-0.5..0.5)
        })
        .collect();
    (rows, values, 0.01)
}

/// Each case's fit by `fit` is nonnegative and within 1e-8 (relative) of the `nnls` crate's
/// objective.
fn agrees_with_the_nnls_crate(
    cases: &[Case],
    name: &str,
    fit: impl Fn(&[Vec<f64>], &[f64], f64) -> dol_learn::Result<dol_learn::Fit>,
) {
    for (k, (rows, values, xi)) in cases.iter().enumerate() {
        let objective = |w: &[f64]| {
            rows.iter()
                .zip(values)
                .map(|(r, f)| (r.iter().zip(w).map(|(x, y)| x * y).sum::<f64>() - f).powi(2))
                .sum::<f64>()
                + xi * w.iter().map(|x| x * x).sum::<f64>()
        };
        let new = fit(rows, values, *xi).unwrap();
        let old = fit_weights_augmented(rows, values, *xi).unwrap();
        assert!(new.w.iter().all(|&v| v >= 0.0), "case {k}: negative weight");
        let (a, b) = (objective(&new.w), objective(&old.w));
        assert!(
            (a - b).abs() <= 1e-8 * b.max(1.0),
            "case {k}: {name} {a} vs nnls {b}"
        );
    }
}

#[test]
fn the_dual_fit_agrees_with_the_nnls_crate_to_1e_8_in_objective() {
    // More weights than rows: random sparse designs, and per-vertex decay families (one part per
    // vertex, so that a tour's count vector has a handful of ones among many zeros).
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut cases: Vec<Case> = Vec::new();
    for _ in 0..30 {
        let m = rng.random_range(5..120);
        let d = m + rng.random_range(1..300);
        let density = rng.random_range(0.02..0.5);
        cases.push(random_case(&mut rng, m, d, density));
    }
    for (tours, vertices, extra) in [(40, 150, 20), (60, 300, 40)] {
        let counts: Vec<Vec<u32>> = (0..tours)
            .map(|_| {
                (0..vertices)
                    .map(|_| u32::from(rng.random_range(0..20) == 0))
                    .collect()
            })
            .collect();
        let fam = DecayFamily::new(&counts, &[0.001, 0.5, 1.0]).unwrap();
        let case = family_case(&mut rng, &fam, extra);
        assert!(case.0[0].len() > case.0.len());
        cases.push(case);
    }
    // `fit_weights_dual` itself: no fallback on the primal.
    agrees_with_the_nnls_crate(&cases, "dual", fit_weights_dual);
}

/// The largest violation of the fit's optimality conditions (`g = Φᵀ(Φw − f) + ξw` zero where
/// `w > 0`, nonnegative where `w = 0`), relative to `‖Φᵀf‖∞`.
fn kkt_residual(rows: &[Vec<f64>], values: &[f64], xi: f64, w: &[f64]) -> f64 {
    let mut g: Vec<f64> = w.iter().map(|x| xi * x).collect();
    let mut scale = vec![0.0; w.len()];
    for (r, f) in rows.iter().zip(values) {
        let e = r.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() - f;
        for ((gj, sj), &a) in g.iter_mut().zip(&mut scale).zip(r) {
            *gj += a * e;
            *sj += a * f;
        }
    }
    let norm = scale
        .iter()
        .fold(0.0_f64, |m, s| m.max(s.abs()))
        .max(1e-300);
    g.iter()
        .zip(w)
        .map(|(&gj, &wj)| if wj > 0.0 { gj.abs() } else { (-gj).max(0.0) })
        .fold(0.0, f64::max)
        / norm
}

#[test]
fn an_ill_conditioned_dual_fit_refines_its_last_step_to_tolerance() {
    // `dol bench fit`'s per-vertex instance at 300 tours × 1000 vertices (a tour touches a
    // vertex with probability 0.2; 20 selections of 10 tours besides the singles; ξ = 0.01): the
    // Newton system is ill-conditioned enough that the step which settles the active set leaves
    // a relative residual of about 3e-8, above the dual's 1e-9; it used to end there (and
    // `fit_weights` fell back on the primal, some 300 times slower).
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let counts: Vec<Vec<u32>> = (0..300)
        .map(|_| {
            (0..1000)
                .map(|_| u32::from(rng.random_range(0.0..1.0) < 0.2))
                .collect()
        })
        .collect();
    let fam = DecayFamily::new(&counts, &[0.001, 0.5, 1.0]).unwrap();
    let ones = vec![1.0; fam.n_params()];
    let f = fam.with_weights(&ones).unwrap();
    let mut rows: Vec<Vec<f64>> = (0..300).map(|u| f.features(&[u]).unwrap()).collect();
    for _ in 0..20 {
        let s = rand::seq::index::sample(&mut rng, 300, 10).into_vec();
        rows.push(f.features(&s).unwrap());
    }
    let w_true: Vec<f64> = (0..fam.n_params())
        .map(|_| rng.random_range(0.0..0.2))
        .collect();
    let values: Vec<f64> = rows
        .iter()
        .map(|r| {
            r.iter().zip(&w_true).map(|(a, b)| a * b).sum::<f64>() + rng.random_range(-0.3..0.3)
        })
        .collect();
    let fit = fit_weights_dual(&rows, &values, 0.01).unwrap();
    let kkt = kkt_residual(&rows, &values, 0.01, &fit.w);
    assert!(kkt <= 1e-9, "relative KKT residual {kkt:e}");
}
