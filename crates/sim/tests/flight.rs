//! Flights, landings and recharge counting, checked against an independent re-computation.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use std::f64::consts::TAU;

use dol_sim::config::RechargeMode;
use dol_sim::{
    Circle, Context, EnergyModel, Fate, RechargeTable, Sorbelli, Wind, World, WorldConfig,
    next_arrival, rollout_rng, simulate,
};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Weibull};

fn world() -> World {
    World::new(&WorldConfig::default()).unwrap()
}

fn context(world: &World, seed: u64) -> Context {
    Context::sample(world, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
}

/// Re-flies UAV `u` of rollout `r` from the same random stream, written independently: the energy
/// spent up to the trigger point and the trigger point itself.
fn reference_trigger(world: &World, ctx: &Context, seed: u64, r: u64, u: usize) -> ([f64; 2], f64) {
    let model = Sorbelli::default();
    let cfg = &world.config().uav;
    let mut rng = rollout_rng(seed, 0, r).unwrap();
    // Earlier UAVs of the rollout consume the stream first: replay them.
    let mut result = ([0.0; 2], 0.0);
    for (k, c) in ctx.circles.iter().enumerate() {
        let mut angles: Vec<f64> = (0..cfg.task_points)
            .map(|_| rng.random_range(0.0..TAU))
            .collect();
        angles.sort_by(f64::total_cmp);
        let pts: Vec<[f64; 2]> = angles
            .iter()
            .map(|a| {
                [
                    c.centre_m[0] + c.radius_m * a.cos(),
                    c.centre_m[1] + c.radius_m * a.sin(),
                ]
            })
            .collect();
        let weibull = Weibull::new(ctx.wind.scale_mps, ctx.wind.shape).unwrap();
        let budget = (1.0 - cfg.soc_trigger) * model.battery_j();
        let mut spent = 0.0;
        let mut leg = 0;
        loop {
            let (p, q) = (pts[leg % pts.len()], pts[(leg + 1) % pts.len()]);
            let w = weibull.sample(&mut rng);
            let heading = (q[1] - p[1]).atan2(q[0] - p[0]);
            let per_m = model.energy_per_m_j(cfg.speed_mps, w, heading - ctx.wind.direction_rad);
            let len = (q[0] - p[0]).hypot(q[1] - p[1]);
            if spent + per_m * len >= budget {
                let d = (budget - spent) / per_m;
                let at = [
                    p[0] + (q[0] - p[0]) * d / len,
                    p[1] + (q[1] - p[1]) * d / len,
                ];
                let total = spent + per_m * d;
                if k == u {
                    result = (at, total);
                }
                break;
            }
            spent += per_m * len;
            leg += 1;
        }
    }
    result
}

#[test]
fn the_trigger_is_at_exactly_30_percent_and_the_energy_adds_up() {
    let world = world();
    let ctx = context(&world, 3);
    let rollouts = simulate(&world, &ctx, 8, 11, 0).unwrap();
    let battery = Sorbelli::default().battery_j();
    for r in 0..8 {
        for u in 0..ctx.circles.len() {
            let l = rollouts.landings[r * ctx.circles.len() + u];
            let (at, spent) = reference_trigger(&world, &ctx, 11, r as u64, u);
            // SoC at the trigger, recomputed independently: 30 % to 1e-9.
            assert!(((battery - spent) / battery - 0.3).abs() < 1e-9);
            assert!((at[0] - l.trigger_m[0]).abs() < 1e-6 && (at[1] - l.trigger_m[1]).abs() < 1e-6);
            // Bookkeeping: the flight to the vertex is paid for out of the remaining 30 %.
            assert!((l.energy_used_j - battery * (1.0 - l.soc)).abs() < 1e-6);
            if l.fate == Fate::Landed {
                let v = l.vertex.unwrap();
                let (nearest, d) = world.road().nearest(l.trigger_m);
                assert_eq!(v, nearest);
                assert!(l.soc <= 0.3 + 1e-12 && l.soc >= 0.0);
                // The cost of the last flight lies between calm-air and strong-headwind costs.
                let cost = (0.3 - l.soc) * battery;
                let model = Sorbelli::default();
                assert!(cost <= model.energy_per_m_j(10.0, 40.0, std::f64::consts::PI) * d + 1e-6);
            }
        }
    }
}

#[test]
fn landings_do_not_depend_on_the_thread_count() {
    let world = world();
    let ctx = context(&world, 5);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| simulate(&world, &ctx, 64, 99, 4).unwrap())
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn stronger_wind_makes_landings_earlier() {
    let world = world();
    let base = context(&world, 8);
    let with_scale = |scale_mps| Context {
        wind: Wind {
            scale_mps,
            ..base.wind
        },
        ..base.clone()
    };
    let calm = simulate(&world, &with_scale(2.0), 300, 1, 0)
        .unwrap()
        .mean_landing_time_s();
    let windy = simulate(&world, &with_scale(8.0), 300, 1, 0)
        .unwrap()
        .mean_landing_time_s();
    assert!(
        windy < calm,
        "mean landing time {windy} s (b = 8) vs {calm} s (b = 2)"
    );
}

#[test]
fn without_randomness_rollouts_agree() {
    let mut config = WorldConfig::default();
    config.uav.random_angles = false;
    let world = World::new(&config).unwrap();
    let mut ctx = context(&world, 9);
    ctx.wind.shape = 1e12; // Weibull variance → 0: every leg blows at the scale.
    let rollouts = simulate(&world, &ctx, 20, 3, 0).unwrap();
    let n = ctx.circles.len();
    for r in 1..20 {
        for u in 0..n {
            let (a, b) = (rollouts.landings[u], rollouts.landings[r * n + u]);
            assert_eq!(a.vertex, b.vertex);
            assert!(
                (a.time_s - b.time_s).abs() < 1e-3,
                "{} vs {}",
                a.time_s,
                b.time_s
            );
        }
    }
}

#[test]
fn recharge_table_counts_like_brute_force_and_timed_is_stricter() {
    let world = world();
    let ctx = context(&world, 2);
    let rollouts = simulate(&world, &ctx, 50, 4, 0).unwrap();
    let cover = RechargeTable::new(&world, &rollouts, RechargeMode::Coverage, 0.0);
    let timed = RechargeTable::new(&world, &rollouts, RechargeMode::Timed, 600.0);
    let forever = RechargeTable::new(&world, &rollouts, RechargeMode::Timed, 1e12);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    for _ in 0..50 {
        let sel: Vec<usize> = rand::seq::index::sample(&mut rng, 30, 3).into_vec();
        let brute = rollouts
            .landings
            .iter()
            .filter(|l| {
                l.vertex
                    .is_some_and(|v| sel.iter().any(|&t| world.tours()[t].vertices.contains(&v)))
            })
            .count() as f64
            / 50.0;
        assert!((cover.expected(&sel) - brute).abs() < 1e-12);
        assert!(timed.expected(&sel) <= cover.expected(&sel) + 1e-12);
        assert!((forever.expected(&sel) - cover.expected(&sel)).abs() < 1e-12);
    }
    let all: Vec<usize> = (0..30).collect();
    assert!(cover.expected(&all) <= ctx.circles.len() as f64);
    // Each tour's landings, by brute force over its path: on it (coverage), or reached within
    // the wait by a UGV looping it from t = 0 (timed).
    for (t, tour) in world.tours().iter().enumerate() {
        let brute = |wait: Option<f64>| -> Vec<u32> {
            (0..rollouts.landings.len())
                .filter(|&l| {
                    let landing = &rollouts.landings[l];
                    let Some(v) = landing.vertex else {
                        return false;
                    };
                    tour.path.iter().zip(&tour.times_s).any(|(&u, &tau)| {
                        u == v
                            && wait.is_none_or(|w| {
                                next_arrival(tau, tour.duration_s, landing.time_s) - landing.time_s
                                    <= w
                            })
                    })
                })
                .map(|l| l as u32)
                .collect()
        };
        assert_eq!(cover.landings_of(t), brute(None), "tour {t}");
        assert_eq!(timed.landings_of(t), brute(Some(600.0)), "tour {t}");
    }
}

#[test]
fn unreachable_vertices_strand_the_uav_without_panicking() {
    let mut config = WorldConfig::default();
    config.uav.soc_trigger = 1e-6;
    let world = World::new(&config).unwrap();
    let ctx = Context {
        circles: vec![Circle {
            centre_m: [80_000.0, 80_000.0],
            radius_m: 1000.0,
        }],
        wind: Wind {
            shape: 2.0,
            scale_mps: 5.0,
            direction_rad: 0.0,
        },
        mission_centre_m: None,
    };
    let rollouts = simulate(&world, &ctx, 5, 0, 0).unwrap();
    assert!(
        rollouts
            .landings
            .iter()
            .all(|l| l.fate == Fate::Stranded && l.vertex.is_none())
    );
    let bad = Context {
        wind: Wind {
            shape: -1.0,
            ..ctx.wind
        },
        ..ctx.clone()
    };
    assert!(simulate(&world, &bad, 5, 0, 0).is_err());
}

#[test]
fn clustered_missions_keep_every_circle_near_its_mission_centre_and_inside_the_area() {
    let mut config = WorldConfig::default();
    config.uav.mission_radius_m = Some(3000.0);
    config.uav.n_uavs = 12;
    let world = World::new(&config).unwrap();
    let a = world.area_m();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut near_edge, mut spread) = (0, 0.0f64);
    for _ in 0..500 {
        let ctx = Context::sample(&world, &mut rng);
        let m = ctx.mission_centre_m.unwrap();
        assert!(m[0] >= a[0] && m[0] <= a[2] && m[1] >= a[1] && m[1] <= a[3]);
        for c in &ctx.circles {
            let p = c.centre_m;
            assert!(
                (p[0] - m[0]).hypot(p[1] - m[1]) <= 3000.0 + 1e-9,
                "{p:?} far from {m:?}"
            );
            assert!(p[0] >= a[0] && p[0] <= a[2] && p[1] >= a[1] && p[1] <= a[3]);
            spread = spread.max((p[0] - m[0]).hypot(p[1] - m[1]));
        }
        near_edge += usize::from(m[0] - a[0] < 3000.0 || a[2] - m[0] < 3000.0);
    }
    // Not vacuous: circles do spread over the disc, and missions do reach the area's edges.
    assert!(spread > 2800.0, "{spread}");
    assert!(near_edge > 50, "{near_edge}");
    // Without the option, no mission centre and the paper's stream of draws.
    let plain = World::new(&WorldConfig::default()).unwrap();
    let ctx = Context::sample(&plain, &mut rand_chacha::ChaCha8Rng::seed_from_u64(11));
    assert!(ctx.mission_centre_m.is_none());
}
