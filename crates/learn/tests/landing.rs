//! The landing model: a set function of the UAVs, its gradients against finite differences, and
//! its cross-entropy training against the distribution it is trained on.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use dol_context::ContextVector;
use dol_learn::{
    Example, LandingExample, LandingModel, Landings, Predictor, TrainConfig, train_landing_model,
};
use dol_submod::CoverageFamily;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A raw context vector of `n` UAVs: circles in a 20 km square, wind shape, scale, direction.
fn context(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut z: Vec<f64> = (0..n)
        .flat_map(|_| {
            [
                rng.random_range(0.0..20_000.0),
                rng.random_range(0.0..20_000.0),
                rng.random_range(500.0..3000.0),
            ]
        })
        .collect();
    z.extend([
        rng.random_range(1.5..3.0),
        rng.random_range(2.0..8.0),
        rng.random_range(0.0..std::f64::consts::TAU),
    ]);
    z
}

fn model(seed: u64, n_vertices: usize) -> (LandingModel, Vec<Vec<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let contexts: Vec<Vec<f64>> = (0..6).map(|_| context(&mut rng, 4)).collect();
    let refs: Vec<&[f64]> = contexts.iter().map(Vec::as_slice).collect();
    (
        LandingModel::new(&refs, n_vertices, 8, seed).unwrap(),
        contexts,
    )
}

/// Swaps UAVs `a` and `b` of a context vector.
fn swap_uavs(z: &[f64], a: usize, b: usize) -> Vec<f64> {
    let mut out = z.to_vec();
    for j in 0..3 {
        out.swap(3 * a + j, 3 * b + j);
    }
    out
}

#[test]
fn the_prediction_is_the_same_whatever_the_order_of_the_uavs() {
    let (m, contexts) = model(1, 9);
    let z = &contexts[0];
    let base = m.predict(z);
    // Every transposition (and so every permutation) of the four UAVs.
    for (a, b) in [(0, 1), (0, 3), (1, 2), (2, 3)] {
        let p = m.predict(&swap_uavs(z, a, b));
        for (x, y) in base.iter().zip(&p) {
            assert!((x - y).abs() <= 1e-12, "{x} vs {y}");
        }
    }
    // Weights are expected landings: their sum is the expected number of UAVs that land.
    let total: f64 = base.iter().sum();
    assert!(total > 0.0 && total < 4.0 + 1e-12, "{total}");
    // Any number of UAVs.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    assert_eq!(m.predict(&context(&mut rng, 11)).len(), 9);
}

/// Central differences of `loss(θ)` against `grad`, at a few parameters of every block.
fn check_gradient(m: &LandingModel, loss: &dyn Fn(&LandingModel) -> f64, grad: &[f64]) {
    let n = m.params().len();
    let picks: Vec<usize> = (0..n).step_by((n / 40).max(1)).chain([n - 1]).collect();
    for i in picks {
        let h = 1e-6;
        let (mut plus, mut minus) = (m.clone(), m.clone());
        plus.params_mut()[i] += h;
        minus.params_mut()[i] -= h;
        let fd = (loss(&plus) - loss(&minus)) / (2.0 * h);
        assert!(
            (fd - grad[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
            "θ[{i}]: finite difference {fd}, gradient {}",
            grad[i]
        );
    }
}

#[test]
fn the_decision_gradient_matches_finite_differences() {
    let (m, contexts) = model(3, 6);
    let z = &contexts[1];
    let upstream = [0.3, -1.2, 0.7, 0.0, 2.1, -0.4];
    let mut grad = vec![0.0; m.params().len()];
    m.accumulate_gradient(z, &upstream, &mut grad);
    let loss =
        |m: &LandingModel| -> f64 { m.predict(z).iter().zip(&upstream).map(|(w, u)| w * u).sum() };
    check_gradient(&m, &loss, &grad);
}

#[test]
fn the_cross_entropy_gradient_matches_finite_differences() {
    let (m, contexts) = model(4, 5);
    let z = &contexts[2];
    let landings = Landings::from_rollouts(
        &[
            Some(0),
            Some(3),
            None,
            Some(4),
            Some(0),
            Some(1),
            Some(3),
            None,
        ],
        4,
        5,
    )
    .unwrap();
    let mut grad = vec![0.0; m.params().len()];
    m.cross_entropy(z, &landings, 0.7, Some(&mut grad)).unwrap();
    let loss = |m: &LandingModel| 0.7 * m.cross_entropy(z, &landings, 1.0, None).unwrap();
    check_gradient(&m, &loss, &grad);
}

#[test]
fn landings_count_shares_per_uav_and_refuse_what_is_not_a_vertex() {
    let l = Landings::from_rollouts(&[Some(2), None, Some(2), Some(0)], 2, 3).unwrap();
    assert_eq!(l.per_uav[0], vec![(2, 1.0)]);
    assert_eq!(l.per_uav[1], vec![(0, 0.5), (3, 0.5)]);
    assert_eq!(l.expected_per_vertex(3), vec![0.5, 0.0, 1.0]);
    assert!(Landings::from_rollouts(&[Some(3)], 1, 3).is_err());
    assert!(Landings::from_rollouts(&[Some(0), Some(1), Some(2)], 2, 3).is_err());
}

#[test]
fn cross_entropy_training_recovers_the_distribution_it_is_trained_on() {
    // Two kinds of context (the wind from the east or the west) whose UAVs land at fixed
    // frequencies that depend on the kind; the trained model must predict those frequencies.
    let n_vertices = 4;
    let family = CoverageFamily::new(vec![vec![0, 1], vec![2], vec![3]], n_vertices).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let truth = |east: bool| -> Vec<f64> {
        if east {
            vec![0.6, 0.3, 0.0, 0.0, 0.1]
        } else {
            vec![0.0, 0.1, 0.5, 0.4, 0.0]
        }
    };
    let make = |rng: &mut ChaCha8Rng, east: bool| -> (Vec<f64>, Landings) {
        let mut z = context(rng, 3);
        z[11] = if east { 0.0 } else { std::f64::consts::PI };
        let q = truth(east);
        let landings = Landings {
            per_uav: (0..3)
                .map(|_| {
                    q.iter()
                        .copied()
                        .enumerate()
                        .filter(|&(_, s)| s > 0.0)
                        .collect()
                })
                .collect(),
        };
        (z, landings)
    };
    let train_raw: Vec<(Vec<f64>, Landings)> =
        (0..200).map(|i| make(&mut rng, i % 2 == 0)).collect();
    let val_raw: Vec<(Vec<f64>, Landings)> = (0..10).map(|i| make(&mut rng, i % 2 == 0)).collect();
    let oracle = |_: &[usize]| 0.0;
    let ex = |(z, l): &(Vec<f64>, Landings)| Example {
        z: z.clone(),
        w_true: l.expected_per_vertex(n_vertices),
        oracle: &oracle,
    };
    let train: Vec<LandingExample<'_>> = train_raw
        .iter()
        .map(|t| LandingExample {
            example: ex(t),
            landings: t.1.clone(),
        })
        .collect();
    let val: Vec<Example<'_>> = val_raw.iter().map(ex).collect();
    let refs: Vec<&[f64]> = train_raw.iter().map(|t| t.0.as_slice()).collect();
    let init = LandingModel::new(&refs, n_vertices, 16, 1).unwrap();
    let config = TrainConfig {
        epochs: 100,
        batch: 50,
        lr: 0.02,
        // The oracle is flat: early stopping would keep the start; run every epoch.
        patience: 1000,
        ..TrainConfig::default()
    };
    let mut epochs = 0;
    let trained = train_landing_model(
        (&family, 1, dol_submod::Maximizer::Greedy),
        init,
        &train,
        &val,
        (&config, 0),
        &mut |_| epochs += 1,
    )
    .unwrap();
    assert_eq!(epochs, 100);
    assert_eq!(trained.log.len(), 100);
    // The oracle is flat, so early stopping keeps the start; the cross-entropy descent itself,
    // run as the trainer runs it (full batches here), must reach the distributions.
    assert_eq!(trained.best_epoch, 0);
    let mut last = LandingModel::new(&refs, n_vertices, 16, 1).unwrap();
    let mut adam = dol_learn::Adam::new(last.params().len(), 0.02);
    for _ in 0..2000 {
        let mut grad = vec![0.0; last.params().len()];
        for t in &train {
            last.cross_entropy(
                &t.example.z,
                &t.landings,
                1.0 / train.len() as f64,
                Some(&mut grad),
            )
            .unwrap();
        }
        adam.step(last.params_mut(), &grad);
    }
    for (z, _) in &val_raw {
        let east = z[11] == 0.0;
        let p = last.distributions(z);
        for a in 0..3 {
            for (o, q) in truth(east).iter().enumerate() {
                assert!(
                    (p[[a, o]] - q).abs() < 0.02,
                    "east {east}, UAV {a}, outcome {o}: {} vs {q}",
                    p[[a, o]]
                );
            }
        }
    }
}

#[test]
fn the_set_encoder_is_the_same_whatever_the_order_and_its_gradient_matches() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let contexts: Vec<Vec<f64>> = (0..6).map(|_| context(&mut rng, 5)).collect();
    let refs: Vec<&[f64]> = contexts.iter().map(Vec::as_slice).collect();
    let enc = dol_learn::SetEncoder::new(&refs, 8, 27, 3).unwrap();
    let z = &contexts[2];
    let base = enc.predict(z);
    assert_eq!(base.len(), 27);
    assert!(
        base.iter().all(|w| *w > 0.0),
        "softplus outputs are positive"
    );
    for (a, b) in [(0, 4), (1, 3), (2, 4)] {
        let p = enc.predict(&swap_uavs(z, a, b));
        for (x, y) in base.iter().zip(&p) {
            assert!((x - y).abs() <= 1e-12, "{x} vs {y}");
        }
    }
    assert_eq!(enc.predict(&context(&mut rng, 12)).len(), 27);
    let upstream: Vec<f64> = (0..27).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut grad = vec![0.0; enc.params().len()];
    enc.accumulate_gradient(z, &upstream, &mut grad);
    let n = enc.params().len();
    for i in (0..n).step_by((n / 40).max(1)).chain([n - 1]) {
        let h = 1e-6;
        let (mut plus, mut minus) = (enc.clone(), enc.clone());
        plus.params_mut()[i] += h;
        minus.params_mut()[i] -= h;
        let f = |e: &dol_learn::SetEncoder| -> f64 {
            e.predict(z).iter().zip(&upstream).map(|(w, u)| w * u).sum()
        };
        let fd = (f(&plus) - f(&minus)) / (2.0 * h);
        assert!(
            (fd - grad[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
            "θ[{i}]: finite difference {fd}, gradient {}",
            grad[i]
        );
    }
}

/// Road vertices on a `side × side` grid of 1 km spacing, every fifth one missing.
fn grid(side: usize) -> Vec<[f64; 2]> {
    (0..side * side)
        .filter(|i| i % 5 != 3)
        .map(|i| [(i % side) as f64 * 1000.0, (i / side) as f64 * 1000.0])
        .collect()
}

fn reach_model(seed: u64, xy: Vec<[f64; 2]>) -> (LandingModel, Vec<Vec<f64>>) {
    let n_vertices = xy.len();
    let (m, contexts) = model(seed, n_vertices);
    let discs = contexts.iter().flat_map(|z| {
        let v = ContextVector::new(z).unwrap();
        v.circles()
            .map(|c| (c.centre_m, c.radius_m))
            .collect::<Vec<_>>()
    });
    let reach = dol_learn::Reach::new(xy, discs).unwrap();
    (m.with_reach(reach).unwrap(), contexts)
}

#[test]
fn a_reach_over_every_vertex_is_the_dense_model() {
    // Six vertices a few metres apart: every UAV can reach all of them.
    let xy: Vec<[f64; 2]> = (0..6).map(|i| [10_000.0 + i as f64, 10_000.0]).collect();
    let (sparse, contexts) = reach_model(5, xy);
    let (dense, _) = model(5, 6);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + a.abs());
    let landings =
        Landings::from_rollouts(&[Some(0), Some(5), None, Some(2), Some(2), Some(1)], 3, 6)
            .unwrap();
    for z in &contexts {
        for (a, b) in sparse.predict(z).iter().zip(dense.predict(z)) {
            assert!(close(*a, b), "{a} vs {b}");
        }
        let upstream = [0.3, -1.2, 0.7, 0.0, 2.1, -0.4];
        let (mut gs, mut gd) = (
            vec![0.0; dense.params().len()],
            vec![0.0; dense.params().len()],
        );
        sparse.accumulate_gradient(z, &upstream, &mut gs);
        dense.accumulate_gradient(z, &upstream, &mut gd);
        assert!(gs.iter().zip(&gd).all(|(a, b)| close(*a, *b)));
        // The first three UAVs of the context.
        let v = ContextVector::new(z).unwrap();
        let z3 = dol_context::encode(&v.circles().take(3).collect::<Vec<_>>(), v.wind());
        let (mut gs, mut gd) = (
            vec![0.0; dense.params().len()],
            vec![0.0; dense.params().len()],
        );
        let ls = sparse
            .cross_entropy(&z3, &landings, 0.5, Some(&mut gs))
            .unwrap();
        let ld = dense
            .cross_entropy(&z3, &landings, 0.5, Some(&mut gd))
            .unwrap();
        assert!(close(ls, ld), "{ls} vs {ld}");
        assert!(gs.iter().zip(&gd).all(|(a, b)| close(*a, *b)));
    }
}

#[test]
fn with_a_reach_each_uav_lands_only_near_its_circle_and_the_gradients_match() {
    let xy = grid(21);
    let n_vertices = xy.len();
    let (m, contexts) = reach_model(6, xy.clone());
    let z = &contexts[3];
    let p = m.distributions(z);
    for a in 0..4 {
        let (c, r) = ([z[3 * a], z[3 * a + 1]], z[3 * a + 2]);
        let row = p.row(a);
        assert!((row.sum() - 1.0).abs() < 1e-12);
        let listed = row.iter().filter(|&&q| q > 0.0).count();
        assert!(listed > 1 && listed < n_vertices / 2, "{listed} outcomes");
        // A vertex with a probability is within r + 1 km·√2/2 + a raster cell (≤ 1 km here) of the
        // centre: no farther point of the plane is more than that from the disc's vertices.
        for (v, &q) in row.iter().take(n_vertices).enumerate() {
            let d = ((xy[v][0] - c[0]).powi(2) + (xy[v][1] - c[1]).powi(2)).sqrt();
            assert!(
                q == 0.0 || d <= r + 2500.0,
                "vertex {v} at {d} m, radius {r}"
            );
        }
        assert!(row[n_vertices] > 0.0, "stranded is always an outcome");
    }
    let upstream: Vec<f64> = (0..n_vertices).map(|i| (i as f64 * 0.61).cos()).collect();
    let mut grad = vec![0.0; m.params().len()];
    m.accumulate_gradient(z, &upstream, &mut grad);
    let loss =
        |m: &LandingModel| -> f64 { m.predict(z).iter().zip(&upstream).map(|(w, u)| w * u).sum() };
    check_gradient(&m, &loss, &grad);
    // Landings at outcomes each UAV can reach: two listed vertices, or stranded.
    let per_uav = (0..4)
        .map(|a| {
            let listed: Vec<usize> = (0..n_vertices).filter(|&v| p[[a, v]] > 0.0).collect();
            vec![
                (listed[0], 0.25),
                (listed[listed.len() / 2], 0.5),
                (n_vertices, 0.25),
            ]
        })
        .collect();
    let landings = Landings { per_uav };
    let mut grad = vec![0.0; m.params().len()];
    m.cross_entropy(z, &landings, 0.7, Some(&mut grad)).unwrap();
    let loss = |m: &LandingModel| 0.7 * m.cross_entropy(z, &landings, 1.0, None).unwrap();
    check_gradient(&m, &loss, &grad);
    // A landing no point of the disc is nearest to is refused, not taken as ln 0.
    let far = (0..n_vertices).find(|&v| p[[0, v]] == 0.0).unwrap();
    let mut wrong = landings.clone();
    wrong.per_uav[0] = vec![(far, 1.0)];
    let e = m
        .cross_entropy(z, &wrong, 1.0, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("UAV 0 landed at vertex {far}")), "{e}");
}

#[test]
fn a_model_with_a_reach_reads_back_from_json_and_predicts_the_same_bits() {
    let (m, contexts) = reach_model(8, grid(15));
    let text = serde_json::to_string(&m).unwrap();
    let back: LandingModel = serde_json::from_str(&text).unwrap();
    assert!(back.check().is_ok());
    assert!(back.has_reach());
    assert_eq!(back, m);
    for z in &contexts {
        let (a, b) = (m.predict(z), back.predict(z));
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    // A file whose reach lists another number of vertices, or a negative margin, is refused.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["reach"]["xy"].as_array_mut().unwrap().pop();
    let short: LandingModel = serde_json::from_value(v).unwrap();
    assert!(
        short
            .check()
            .unwrap_err()
            .to_string()
            .contains("reach lists")
    );
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["reach"]["margin_m"] = serde_json::json!(-5.0);
    let negative: LandingModel = serde_json::from_value(v).unwrap();
    assert!(negative.check().unwrap_err().to_string().contains("margin"));
    // And a reach over another number of vertices is refused when it is given.
    let reach = dol_learn::Reach::new(grid(4), [([0.0, 0.0], 10.0)]).unwrap();
    assert!(model(8, 5).0.with_reach(reach).is_err());
}

#[test]
fn the_per_uav_models_read_only_whole_finite_context_vectors() {
    let (m, contexts) = model(3, 6);
    let z = &contexts[0];
    assert!(m.check_input(z).is_ok());
    let e = m.check_input(&z[1..]).unwrap_err().to_string();
    assert!(e.contains("not 3 per UAV and 3 for the wind"), "{e}");
    let mut bad = z.clone();
    bad[4] = f64::INFINITY;
    let e = m.check_input(&bad).unwrap_err().to_string();
    assert!(e.contains("entry 4"), "{e}");
}
