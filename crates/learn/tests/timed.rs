//! Where and when: the timed landing predictor's weights and gradients (against finite
//! differences and against its definition), the events' lookup, and the landing-time model's
//! likelihood gradient and training.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use dol_learn::{
    LandingModel, LandingTimeModel, LandingTimes, Predictor, TimeEvents, TimedLanding, TrainConfig,
    uav_rows,
};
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

/// Landing times that depend on the context: the wind's scale slows them, the radius lengthens
/// them, with noise.
fn times(rng: &mut ChaCha8Rng, z: &[f64], rollouts: usize) -> LandingTimes {
    let rows = uav_rows(z).unwrap();
    let mut all = Vec::new();
    for _ in 0..rollouts {
        for r in &rows {
            let mean = 1500.0 - 60.0 * z[z.len() - 2] + 0.1 * r[2];
            all.push(
                (rng.random_range(0.0..1.0) > 0.1).then(|| mean + rng.random_range(-100.0..100.0)),
            );
        }
    }
    LandingTimes::from_rollouts(&all, rows.len()).unwrap()
}

fn events(n_vertices: usize) -> TimeEvents {
    TimeEvents::new(
        (0..n_vertices)
            .map(|v| {
                let mut c = vec![
                    0.0,
                    600.0 + 50.0 * v as f64,
                    1200.0,
                    1300.0 + 10.0 * v as f64,
                    3000.0,
                ];
                c.truncate(2 + v % 4);
                c.push(4000.0);
                c
            })
            .collect(),
    )
    .unwrap()
}

fn timed(seed: u64, n_vertices: usize) -> (TimedLanding, Vec<Vec<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let contexts: Vec<Vec<f64>> = (0..6).map(|_| context(&mut rng, 4)).collect();
    let refs: Vec<&[f64]> = contexts.iter().map(Vec::as_slice).collect();
    let t: Vec<LandingTimes> = contexts.iter().map(|z| times(&mut rng, z, 20)).collect();
    let place = LandingModel::new(&refs, n_vertices, 8, seed).unwrap();
    let time = LandingTimeModel::new(&refs, &t, 6, seed).unwrap();
    (
        TimedLanding::new(place, time, events(n_vertices)).unwrap(),
        contexts,
    )
}

#[test]
fn events_are_found_by_vertex_and_time() {
    let e = TimeEvents::new(vec![vec![0.0, 10.0, 20.0], vec![0.0, 5.0]]).unwrap();
    assert_eq!(e.n_events(), 3);
    assert_eq!(e.of_vertex(1), 2..3);
    for (v, t, want) in [
        (0, -3.0, 0),
        (0, 0.0, 0),
        (0, 9.99, 0),
        (0, 10.0, 1),
        (0, 25.0, 1),
        (1, 1e9, 2),
    ] {
        assert_eq!(e.event(v, t), want, "v {v}, t {t}");
    }
    for bad in [
        vec![vec![0.0]],
        vec![vec![0.0, 0.0]],
        vec![vec![0.0, f64::NAN]],
        vec![],
    ] {
        assert!(TimeEvents::new(bad).is_err());
    }
}

#[test]
fn the_timed_weights_split_each_uavs_place_probability_over_its_vertexs_events() {
    let (m, contexts) = timed(3, 5);
    for z in &contexts {
        let w = m.predict(z);
        let place = m.place.distributions(z);
        assert_eq!(w.len(), m.events.n_events());
        for v in 0..5 {
            // Σ over v's events = Σ_a p_a(v): each UAV's time mass sums to 1 over them.
            let events: f64 = m.events.of_vertex(v).map(|e| w[e]).sum();
            let want: f64 = place.column(v).sum();
            assert!(
                (events - want).abs() <= 1e-12,
                "vertex {v}: {events} against {want}"
            );
        }
        // And each event's weight is Σ_a p_a(v) ∫ N(t; μ_a, σ_a) over its interval.
        let rows = uav_rows(z).unwrap();
        let v = 3;
        let cuts = m.events.cuts(v);
        for (k, e) in m.events.of_vertex(v).enumerate() {
            let mut want = 0.0;
            for (a, r) in rows.iter().enumerate() {
                let (mu, sigma) = m.time.gaussian(r);
                // A midpoint rule with 20,000 steps, the tails as exact masses.
                let (lo, hi) = (
                    if k == 0 { mu - 12.0 * sigma } else { cuts[k] },
                    if k + 2 == cuts.len() {
                        mu + 12.0 * sigma
                    } else {
                        cuts[k + 1]
                    },
                );
                let n = 20_000;
                let h = (hi - lo) / f64::from(n);
                let mass: f64 = (0..n)
                    .map(|i| {
                        let t = lo + h * (f64::from(i) + 0.5);
                        (-0.5 * ((t - mu) / sigma).powi(2)).exp()
                            / (sigma * (std::f64::consts::TAU).sqrt())
                    })
                    .sum::<f64>()
                    * h;
                want += place[[a, v]] * mass.max(0.0);
            }
            assert!(
                (w[e] - want).abs() <= 1e-7,
                "event {k}: {} against {want}",
                w[e]
            );
        }
    }
}

#[test]
fn the_timed_gradient_matches_finite_differences() {
    let (m, contexts) = timed(5, 4);
    let z = &contexts[1];
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let u: Vec<f64> = (0..m.events.n_events())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let loss = |m: &TimedLanding| m.predict(z).iter().zip(&u).map(|(w, u)| w * u).sum::<f64>();
    let mut grad = vec![0.0; m.params().len()];
    m.accumulate_gradient(z, &u, &mut grad);
    let mut chained = vec![0.0; m.params().len()];
    m.chain::<()>(
        z,
        |w| {
            assert_eq!(w, m.predict(z).as_slice());
            Ok(u.clone())
        },
        &mut chained,
    )
    .unwrap();
    assert_eq!(grad, chained);
    let n = grad.len();
    let mut worst = 0.0f64;
    for i in (0..n).step_by((n / 50).max(1)).chain([n - 1]) {
        let h = 1e-6;
        let (mut plus, mut minus) = (m.clone(), m.clone());
        plus.params_mut()[i] += h;
        minus.params_mut()[i] -= h;
        let fd = (loss(&plus) - loss(&minus)) / (2.0 * h);
        assert!(
            (fd - grad[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
            "θ[{i}]: {fd} against {}",
            grad[i]
        );
        worst = worst.max(grad[i].abs());
    }
    assert!(
        worst > 1e-3,
        "the gradient is all but zero: the test would be vacuous"
    );
}

#[test]
fn the_landing_time_likelihood_gradient_matches_finite_differences_and_training_lowers_it() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let contexts: Vec<Vec<f64>> = (0..60).map(|_| context(&mut rng, 3)).collect();
    let t: Vec<LandingTimes> = contexts.iter().map(|z| times(&mut rng, z, 30)).collect();
    let refs: Vec<&[f64]> = contexts.iter().map(Vec::as_slice).collect();
    let m = LandingTimeModel::new(&refs[..40], &t[..40], 8, 2).unwrap();
    // The gradient through the network's parameters, by central differences.
    let z = &contexts[0];
    let mut grad = vec![0.0; 8 * 7 + 8 + 2 * 8 + 2];
    m.nll(z, &t[0], 1.0, Some(&mut grad)).unwrap();
    let nll_of = |theta: &[f64]| {
        let mut s: serde_json::Value = serde_json::to_value(&m).unwrap();
        s["net"]["theta"] = serde_json::to_value(theta).unwrap();
        let m2: LandingTimeModel = serde_json::from_value(s).unwrap();
        m2.nll(z, &t[0], 1.0, None).unwrap()
    };
    let theta: Vec<f64> =
        serde_json::from_value(serde_json::to_value(&m).unwrap()["net"]["theta"].clone()).unwrap();
    for i in (0..theta.len()).step_by(5) {
        let h = 1e-6;
        let (mut p, mut q) = (theta.clone(), theta.clone());
        p[i] += h;
        q[i] -= h;
        let fd = (nll_of(&p) - nll_of(&q)) / (2.0 * h);
        assert!(
            (fd - grad[i]).abs() <= 1e-5 * (1.0 + fd.abs()),
            "θ[{i}]: {fd} against {}",
            grad[i]
        );
    }
    // Training lowers the held-out likelihood loss below the untrained model's.
    let pairs = |r: std::ops::Range<usize>| -> Vec<(&[f64], &LandingTimes)> {
        r.map(|i| (contexts[i].as_slice(), &t[i])).collect()
    };
    let config = TrainConfig {
        epochs: 60,
        batch: 10,
        landing_lr: 0.01,
        patience: 60,
        ..TrainConfig::default()
    };
    let held_out = |m: &LandingTimeModel| -> f64 {
        (40..60)
            .map(|i| m.nll(&contexts[i], &t[i], 1.0, None).unwrap())
            .sum::<f64>()
            / 20.0
    };
    let before = held_out(&m);
    let (trained, val) = m
        .clone()
        .fit(&pairs(0..40), &pairs(40..50), &config, 0)
        .unwrap();
    let after = held_out(&trained);
    assert!(
        after < before - 0.2,
        "held-out NLL {before:.3} → {after:.3} (validation {val:.3})"
    );
}
