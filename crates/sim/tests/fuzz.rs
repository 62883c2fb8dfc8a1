//! A property-based fuzz suite for what a user hands the simulator: world configs with every field
//! in and out of its range, and road-network CSV files with arbitrary rows. No case may panic or
//! hang (each runs under a watchdog), and every rejection names its config field or its file.
//!
//! CI runs the default number of cases; run it longer with, e.g.,
//! `PROPTEST_CASES=5000 cargo test --release -p dol-sim --test fuzz`.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

use dol_sim::{Context, RoadNetwork, WorldConfig, simulate};
use proptest::prelude::*;
use rand::SeedableRng;

/// `PROPTEST_CASES` if set (a longer local run), else `default` (CI).
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Runs `f` on another thread and fails the case if it takes longer than `secs` (a hang).
fn bounded<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)));
    });
    match rx.recv_timeout(Duration::from_secs(secs)) {
        Ok(Ok(v)) => v,
        Ok(Err(_)) => panic!("the case panicked"),
        Err(_) => panic!("the case did not finish within {secs} s"),
    }
}

/// A float field: mostly a sane value in `range`, sometimes a value no range admits (as a delta
/// from another field, one that breaks their order or its range).
fn real(range: std::ops::RangeInclusive<f64>) -> impl Strategy<Value = (f64, bool)> {
    prop_oneof![
        12 => range.prop_map(|v| (v, false)),
        1 => prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1e300),
            Just(-1e300),
            Just(-1.0),
        ]
        .prop_map(|v| (v, true)),
    ]
}

/// A count field: mostly small and in range, sometimes zero or huge.
fn count(
    range: std::ops::RangeInclusive<usize>,
    zero_bad: bool,
) -> impl Strategy<Value = (usize, bool)> {
    prop_oneof![
        12 => range.prop_map(|v| (v, false)),
        1 => prop_oneof![Just(10_000_000usize), Just(usize::MAX), Just(1usize << 32)]
            .prop_map(|v| (v, true)),
        1 => Just((0usize, zero_bad)),
    ]
}

/// A world config, and whether some field was set out of its range.
fn world_config() -> impl Strategy<Value = (WorldConfig, bool)> {
    (
        (
            count(2..=10, true),
            real(50.0..=3000.0),
            0usize..=20,
            count(1..=10, true),
        ),
        (
            count(1..=10, true),
            1usize..=4,
            0usize..=4,
            real(0.5..=20.0),
        ),
        (
            count(1..=6, true),
            count(2..=10, true),
            real(50.0..=800.0),
            real(0.0..=1500.0),
        ),
        (
            real(1.0..=40.0),
            0.05f64..=0.95,
            proptest::option::of(real(100.0..=5000.0)),
        ),
        (
            real(0.6..=5.0),
            real(0.0..=4.0),
            real(0.1..=10.0),
            real(0.0..=10.0),
        ),
        (
            real(0.0..=5.0),
            any::<bool>(),
            count(1..=20, true),
            1usize..=3,
        ),
        any::<u64>(),
    )
        .prop_map(|(road, tours, uav, uav2, wind, rest, seed)| {
            let mut c = WorldConfig::default();
            let bad = std::cell::Cell::new(false);
            let set_u = |slot: &mut usize, (v, b): (usize, bool)| {
                *slot = v;
                bad.set(bad.get() | b);
            };
            set_u(&mut c.road.grid_size, road.0);
            c.road.removed_nodes = road.2;
            set_u(&mut c.partition.n_parts, road.3);
            set_u(&mut c.tours.n_candidates, tours.0);
            c.tours.min_stops = tours.1;
            c.tours.max_stops = tours.1 + tours.2;
            set_u(&mut c.uav.n_uavs, uav.0);
            set_u(&mut c.uav.task_points, uav.1);
            set_u(&mut c.recharge.n_rollouts, rest.2);
            c.recharge.n_ugvs = rest.3;
            c.uav.soc_trigger = uav2.1;
            c.uav.random_angles = rest.1;
            c.road.seed = seed;
            c.tours.seed = seed.rotate_left(7);
            let set_f = |slot: &mut f64, (v, b): (f64, bool)| {
                *slot = v;
                bad.set(bad.get() | b);
            };
            set_f(&mut c.road.spacing_m, road.1);
            set_f(&mut c.tours.ugv_speed_mps, tours.3);
            set_f(&mut c.uav.radius_min_m, uav.2);
            c.uav.radius_max_m = c.uav.radius_min_m + uav.3.0;
            bad.set(bad.get() | uav.3.1);
            set_f(&mut c.uav.speed_mps, uav2.0);
            if let Some(r) = uav2.2 {
                c.uav.mission_radius_m = Some(r.0);
                bad.set(bad.get() | r.1);
            }
            set_f(&mut c.wind.shape_min, wind.0);
            c.wind.shape_max = c.wind.shape_min + wind.1.0;
            bad.set(bad.get() | wind.1.1);
            set_f(&mut c.wind.scale_min_mps, wind.2);
            c.wind.scale_max_mps = c.wind.scale_min_mps + wind.3.0;
            bad.set(bad.get() | wind.3.1);
            set_f(&mut c.energy.payload_kg, rest.0);
            (c, bad.get())
        })
}

/// The `config field `…`` a message names, if any.
fn names_a_field(message: &str) -> bool {
    message.contains("config field `")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(200)))]

    #[test]
    fn world_configs_are_built_or_refused_naming_a_field((config, bad) in world_config(), seed in any::<u64>()) {
        let outcome = bounded(20, move || {
            if let Err(e) = config.validate() {
                return Err(e.to_string());
            }
            let world = dol_sim::World::new(&config).map_err(|e| e.to_string())?;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let context = Context::sample(&world, &mut rng);
            let rollouts = simulate(&world, &context, 5, seed, 0).map_err(|e| e.to_string())?;
            for l in &rollouts.landings {
                assert!(l.time_s.is_finite() && l.time_s >= 0.0, "landing time {}", l.time_s);
                assert!((0.0..=1.0).contains(&l.soc), "state of charge {}", l.soc);
            }
            Ok(())
        });
        match outcome {
            Ok(()) => prop_assert!(!bad, "an out-of-range value was accepted"),
            Err(message) => prop_assert!(names_a_field(&message), "{message}"),
        }
    }
}

/// One line of a generated CSV: a mix of good numbers, extreme numbers and junk.
fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => (-5i64..40).prop_map(|v| v.to_string()),
        4 => (-1e4f64..1e4).prop_map(|v| format!("{v:.3}")),
        1 => prop_oneof![
            Just("NaN".to_string()),
            Just("inf".to_string()),
            Just("1e300".to_string()),
            Just("-1e309".to_string()),
            Just(String::new()),
            Just("abc".to_string()),
            Just("0x10".to_string()),
            Just("\"1,2\"".to_string()),
            Just("9223372036854775808".to_string()),
        ],
    ]
}

fn csv(header: &'static str, columns: usize) -> impl Strategy<Value = String> {
    let header = prop_oneof![
        8 => Just(header.to_string()),
        1 => Just(String::new()),
        1 => Just(header.replace(',', ";")),
        1 => Just(format!("{header},extra")),
    ];
    let row = proptest::collection::vec(cell(), columns.saturating_sub(1)..=columns + 1)
        .prop_map(|cells| cells.join(","));
    (header, proptest::collection::vec(row, 0..40))
        .prop_map(|(h, rows)| format!("{h}\n{}\n", rows.join("\n")))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(300)))]

    #[test]
    fn road_files_are_loaded_or_refused_naming_the_file(
        nodes in csv("id,x_m,y_m", 3),
        edges in csv("from,to,length_m", 3),
        depot in -2i64..10,
    ) {
        let dir = tempfile::tempdir().unwrap();
        let (np, ep) = (dir.path().join("nodes-under-test.csv"), dir.path().join("edges-under-test.csv"));
        std::fs::write(&np, &nodes).unwrap();
        std::fs::write(&ep, &edges).unwrap();
        let (a, b) = (np.clone(), ep.clone());
        let outcome = bounded(20, move || RoadNetwork::from_csv(&a, &b, depot).map(|r| r.n_vertices()).map_err(|e| e.to_string()));
        match outcome {
            Ok(n) => prop_assert!(n >= 2),
            Err(message) => prop_assert!(
                names(&message, &np) || names(&message, &ep)
                    || message.contains("road.depot_id")
                    || message.contains("road network"),
                "{message}"
            ),
        }
    }
}

fn names(message: &str, path: &Path) -> bool {
    message.contains(path.file_name().unwrap().to_str().unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(200)))]

    /// A fixed-length array in a config file takes exactly its length: `uav.area_m` of any other
    /// length is an error naming it, never a longer one cut short (the fifth number used to be
    /// dropped without a word).
    #[test]
    fn fixed_length_arrays_take_exactly_their_length(
        values in proptest::collection::vec(-1e5f64..1e5, 0..9),
    ) {
        let text = format!(
            "[uav]\narea_m = [{}]\n",
            values.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(", ")
        );
        match toml::from_str::<WorldConfig>(&text) {
            Ok(c) => {
                prop_assert_eq!(values.len(), 4, "{}", text);
                prop_assert_eq!(c.uav.area_m.map(|a| a.to_vec()), Some(values));
            }
            Err(e) => {
                prop_assert!(values.len() != 4, "{text}: {e}");
                prop_assert!(e.to_string().contains("area_m"), "{}", e);
            }
        }
    }
}
