//! The `dol` command line: the bench's JSON fields, determinism across thread counts, bad input.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

mod common;

use std::process::Command;

use common::*;

#[test]
fn smoothed_greedy_bench_reports_timings_and_is_thread_independent() {
    let base = ["bench", "smoothed-greedy", "--reps", "3", "--json"];
    let one = json(&[&base[..], &["--threads", "1"]].concat());
    let two = json(&[&base[..], &["--threads", "2"]].concat());
    for key in ["per_sample_us", "per_step_ms"] {
        assert!(one[key].as_f64().unwrap() > 0.0, "{key}");
    }
    assert_eq!(
        one["checksum"], two["checksum"],
        "results depend on the thread count"
    );
    assert!(one["checksum"].as_f64().unwrap().is_finite());
}

#[test]
fn greedy_bench_reports_seconds_and_selection() {
    let v = json(&[
        "bench", "greedy", "--items", "2000", "--k", "7", "--reps", "1", "--json",
    ]);
    assert!(v["seconds"].as_f64().unwrap() > 0.0);
    let selected = v["selected"].as_array().unwrap();
    assert_eq!(selected.len(), 7);
    // The same seed selects the same items with plain greedy.
    let g = json(&[
        "bench",
        "greedy",
        "--items",
        "2000",
        "--k",
        "7",
        "--reps",
        "1",
        "--algorithm",
        "greedy",
        "--json",
    ]);
    assert_eq!(g["selected"], v["selected"]);
}

#[test]
fn bad_arguments_fail_with_a_message() {
    for args in [
        vec!["bench", "smoothed-greedy", "--epsilon", "0"],
        vec!["bench", "smoothed-greedy", "--samples", "1"],
        vec!["bench", "smoothed-greedy", "--k", "0"],
        vec!["bench", "greedy", "--items", "0"],
        vec!["bench", "greedy", "--items", "ten"],
    ] {
        let out = dol(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !err.is_empty() && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn simulate_writes_map_summary_and_config_deterministically() {
    let (a, b) = (temp_dir("sim-a"), temp_dir("sim-b"));
    for dir in [&a, &b] {
        dol_ok(&[
            "simulate",
            "--rollouts",
            "20",
            "--seed",
            "3",
            "--out",
            dir.to_str().unwrap(),
        ]);
    }
    assert_files(&a, &["map.svg", "map.png", "summary.json", "config.toml"]);
    let leftovers: Vec<_> = std::fs::read_dir(&a)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let png = std::fs::read(a.join("map.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
    let svg = std::fs::read_to_string(a.join("map.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("depot"));
    let summary: serde_json::Value = read_json(a.join("summary.json"));
    let greedy = summary["recharged"]["greedy_expected"].as_f64().unwrap();
    let random = summary["recharged"]["random_expected_mean"]
        .as_f64()
        .unwrap();
    assert!(greedy >= random, "greedy {greedy} below random {random}");
    assert_eq!(
        summary["context_vector"].as_array().unwrap().len(),
        3 * 10 + 3
    );
    assert_same_file(&a, &b, "summary.json", "same seed, different summary");
}

#[test]
fn simulate_runs_on_a_users_road_network_and_rejects_bad_ones() {
    let dir = temp_dir("user-net");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("small.toml");
    std::fs::write(
        &cfg,
        "[partition]\nn_parts = 2\n[tours]\nn_candidates = 4\nmin_stops = 1\nmax_stops = 3\n\
         [uav]\nn_uavs = 2\nradius_min_m = 200.0\nradius_max_m = 400.0\n[recharge]\nn_ugvs = 2\n",
    )
    .unwrap();
    let out_dir = dir.join("out");
    let args = |edges: &str| {
        vec![
            "simulate".to_string(),
            "--config".into(),
            cfg.to_str().unwrap().into(),
            "--nodes".into(),
            fixture("nodes_ok.csv"),
            "--edges".into(),
            fixture(edges),
            "--rollouts".into(),
            "10".into(),
            "--out".into(),
            out_dir.to_str().unwrap().into(),
        ]
    };
    let ok = Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(args("edges_ok.csv"))
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    std::fs::remove_dir_all(&out_dir).unwrap();
    let bad = Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(args("edges_duplicate.csv"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("duplicate edge") && err.contains("edges_duplicate.csv"),
        "{err}"
    );
    assert!(!out_dir.exists(), "output written despite the error");
}

#[test]
fn bad_configs_name_the_field_and_write_nothing() {
    let dir = temp_dir("bad-config");
    std::fs::create_dir_all(&dir).unwrap();
    for (text, needle) in [
        ("[uav]\nradius_min_m = -1.0\n", "uav.radius_min_m"),
        ("[uav]\nn_uav = 4\n", "n_uav"),
        ("[recharge]\nn_ugvs = 40\n", "recharge.n_ugvs"),
        ("[wind]\nshape_min = 0.0\n", "wind.shape_min"),
        ("[uav]\nmission_radius_m = -3.0\n", "uav.mission_radius_m"),
    ] {
        let cfg = dir.join("bad.toml");
        std::fs::write(&cfg, text).unwrap();
        let out_dir = dir.join("out");
        let out = dol(&[
            "simulate",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(!out.status.success(), "{text} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{text}: {err}");
        assert!(!out_dir.exists());
    }
}

#[test]
fn energy_reports_the_reference_point_and_config_prints_the_defaults() {
    let v = json(&["energy", "--json"]);
    assert!((v["energy_per_m_j"].as_f64().unwrap() - 218.5).abs() < 1.1);
    assert!(v["power_w"].as_f64().unwrap() > 0.0);
    let head = json(&[
        "energy",
        "--wind-mps",
        "10",
        "--relative-wind-deg",
        "180",
        "--json",
    ]);
    assert!((head["energy_per_m_j"].as_f64().unwrap() - 567.7).abs() < 2.9);
    let poly = json(&["energy", "--model", "polynomial", "--json"]);
    assert!(poly["energy_per_m_j"].as_f64().unwrap() > 0.0);
    assert!(!dol(&["energy", "--speed-mps", "0"]).status.success());
    let out = dol(&["config"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("n_rollouts = 100") && text.contains("# "));
}

#[test]
fn simulate_bench_reports_rollouts_per_second() {
    let v = json(&[
        "bench",
        "simulate",
        "--rollouts",
        "50",
        "--reps",
        "1",
        "--json",
    ]);
    assert!(v["rollouts_per_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn reproduce_quick_writes_both_scenarios_with_every_row_and_is_thread_independent() {
    let (a, b) = (temp_dir("repro-1"), temp_dir("repro-2"));
    for (dir, threads) in [(&a, "1"), (&b, "2")] {
        dol_ok(&[
            "reproduce",
            "--quick",
            "--threads",
            threads,
            "--out",
            dir.to_str().unwrap(),
        ]);
    }
    assert_files(&a, &["summary.md", "summary.json"]);
    let summary = std::fs::read_to_string(a.join("summary.md")).unwrap();
    assert!(summary.contains("QUICK MODE") && summary.contains("Targets"));
    for scenario in ["paper", "clustered"] {
        let dir = a.join(scenario);
        assert_files(
            &dir,
            &[
                "table.md",
                "table.csv",
                "table.json",
                "run.json",
                "curves.csv",
                "curves.svg",
                "curves.png",
                "map.svg",
                "map.png",
                "config.toml",
            ],
        );
        let table: serde_json::Value = read_json(dir.join("table.json"));
        assert_eq!(table["scenario"], scenario);
        let tables = table["tables"].as_array().unwrap();
        assert_eq!(tables.len(), 3);
        for t in tables {
            let rows: Vec<&str> = t["cells"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c["row"].as_str().unwrap())
                .collect();
            assert_eq!(rows, ALL_ROWS);
            for c in t["cells"].as_array().unwrap() {
                for key in ["mean", "sd_over_contexts", "normalized_regret"] {
                    assert!(c[key].as_f64().is_some(), "{key} missing");
                }
            }
            let learned = t["cells"].as_array().unwrap()[..5].iter();
            assert!(
                learned
                    .into_iter()
                    .all(|c| c["validation"].as_f64().is_some())
            );
            assert!(t["fit_r2"]["mean"].as_f64().unwrap().is_finite());
            let diffs = t["differences"].as_array().unwrap();
            assert!(
                diffs
                    .iter()
                    .any(|d| d["a"] == "DOL" && d["b"] == "two-stage")
            );
        }
        assert_same_file(
            &dir,
            &b.join(scenario),
            "table.json",
            "table.json differs between 1 and 2 threads",
        );
    }
    let paper: serde_json::Value = read_json(a.join("paper/table.json"));
    assert!(paper["tables"][0]["paper"]["dol"].is_array());
    let md = std::fs::read_to_string(a.join("paper/table.md")).unwrap();
    assert!(md.contains("| model-free DOL |") && md.contains("paper") && md.contains("QUICK MODE"));
}

#[test]
fn reproduce_refuses_an_out_folder_of_another_config_and_bad_configs() {
    let dir = temp_dir("repro-other");
    dol_ok(&["reproduce", "--quick", "--out", dir.to_str().unwrap()]);
    let before = std::fs::read(dir.join("paper/table.json")).unwrap();
    let other = dol(&[
        "reproduce",
        "--quick",
        "--seeds",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!other.status.success());
    assert!(String::from_utf8_lossy(&other.stderr).contains("another config"));
    assert_eq!(
        std::fs::read(dir.join("paper/table.json")).unwrap(),
        before,
        "results overwritten"
    );
    let cfg = temp_dir("repro-cfg");
    std::fs::create_dir_all(&cfg).unwrap();
    for (text, needle) in [
        ("[experiment]\nseeds = 0\n", "experiment.seeds"),
        ("[train]\nlr = -1.0\n", "lr"),
        (
            "[experiment]\nsettings = [[10, 40]]\n",
            "experiment.settings",
        ),
        ("[experimnt]\nseeds = 2\n", "experimnt"),
        ("[train]\nmse_weight = -1.0\n", "mse_weight"),
        ("[train]\ngradient = \"exakt\"\n", "gradient"),
    ] {
        let path = cfg.join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let out = dol(&[
            "reproduce",
            "--quick",
            "--config",
            path.to_str().unwrap(),
            "--out",
            cfg.join("o").to_str().unwrap(),
        ]);
        assert!(!out.status.success(), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{text}: {err}");
        assert!(!cfg.join("o").exists());
    }
}

#[test]
fn reproduce_runs_one_bundled_scenario_with_scenario() {
    let dir = temp_dir("repro-one");
    dol_ok(&[
        "reproduce",
        "--quick",
        "--scenario",
        "clustered",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(dir.join("clustered/table.json").is_file());
    assert!(!dir.join("paper").exists(), "only the scenario asked for");
    let both = dol(&["reproduce", "--scenario", "paper", "--config", "x.toml"]);
    assert!(!both.status.success(), "--scenario and --config conflict");
}

#[test]
fn the_usual_mix_ups_get_a_hint() {
    let cfg = temp_dir("hints");
    std::fs::create_dir_all(&*cfg).unwrap();
    let step = dol(&["generate", "--out", cfg.join("x").to_str().unwrap()]);
    assert!(!step.status.success());
    assert!(String::from_utf8_lossy(&step.stderr).contains("--data FOLDER"));
    let world = cfg.join("world.toml");
    std::fs::write(&world, "[energy]\nbattery_j = 1.0e6\n").unwrap();
    let out = dol(&["reproduce", "--quick", "--config", world.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("[world.energy] instead of [energy]"));
    let experiment = cfg.join("experiment.toml");
    std::fs::write(&experiment, "[world.energy]\nbattery_j = 1.0e6\n").unwrap();
    let out = dol(&["simulate", "--config", experiment.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("looks like an experiment config"));
    // `train.seed` never changed a run (the cell's seed replaced it); now it is an error saying so.
    let seeded = cfg.join("seeded.toml");
    std::fs::write(&seeded, "[train]\nseed = 3\n").unwrap();
    let out = dol(&["reproduce", "--quick", "--config", seeded.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("train.seed is gone") && err.contains("first_seed"),
        "{err}"
    );
}

#[test]
fn misalignment_example_shows_dol_closer_to_the_optimal_boundary() {
    let dir = temp_dir("misalignment");
    dol_ok(&[
        "example",
        "misalignment",
        "--steps",
        "1500",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_files(
        &dir,
        &["misalignment.svg", "misalignment.png", "misalignment.json"],
    );
    let v: serde_json::Value = read_json(dir.join("misalignment.json"));
    let z_star = v["optimal_boundary_z"].as_f64().unwrap();
    let (mse, dol_) = (&v["mse"], &v["dol"]);
    let gap = |m: &serde_json::Value| (m["boundary_z"].as_f64().unwrap() - z_star).abs();
    // MSE fits β better; DOL decides better.
    assert!(mse["mse"].as_f64().unwrap() < dol_["mse"].as_f64().unwrap());
    assert!(
        gap(dol_) < gap(mse),
        "DOL boundary not closer: {} vs {}",
        gap(dol_),
        gap(mse)
    );
    assert!(
        dol_["suboptimal_fraction"].as_f64().unwrap()
            < mse["suboptimal_fraction"].as_f64().unwrap()
    );
}

#[test]
fn ablation_quick_lists_every_lever_with_validation_and_test() {
    let dir = temp_dir("ablation");
    dol_ok(&["ablation", "--quick", "--out", dir.to_str().unwrap()]);
    let rows: serde_json::Value = read_json(dir.join("ablation.json"));
    let rows = rows.as_array().unwrap();
    let variants: std::collections::BTreeSet<&str> = rows
        .iter()
        .map(|r| r["variant"].as_str().unwrap())
        .collect();
    for needed in [
        "reference",
        "cold start, no MSE term",
        "warm start from two-stage",
    ] {
        assert!(variants.contains(needed), "{needed} missing: {variants:?}");
    }
    for r in rows {
        assert!(r["validation"].as_f64().unwrap().is_finite());
        assert!(r["test"].as_f64().unwrap().is_finite());
    }
    let md = std::fs::read_to_string(dir.join("ablation.md")).unwrap();
    assert!(md.contains("QUICK MODE") && md.contains("support"));
}

#[test]
fn sweep_quick_writes_its_table_and_plot() {
    let dir = temp_dir("sweep");
    dol_ok(&["sweep", "--quick", "--out", dir.to_str().unwrap()]);
    assert_files(
        &dir,
        &[
            "sweep.md",
            "sweep.csv",
            "sweep.json",
            "sweep.svg",
            "sweep.png",
            "config.toml",
        ],
    );
    let v: serde_json::Value = read_json(dir.join("sweep.json"));
    assert_eq!(v["dol_minus_two_stage"].as_array().unwrap().len(), 2);
    assert!(
        !dol(&["sweep", "--sizes", "0", "--out", dir.to_str().unwrap()])
            .status
            .success()
    );
}

#[test]
fn the_printed_experiment_config_is_the_default() {
    let dir = temp_dir("exp-config");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dol(&["config", "--experiment"]);
    assert!(out.status.success());
    let path = dir.join("exp.toml");
    std::fs::write(&path, &out.stdout).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    dol_ok(&[
        "reproduce",
        "--quick",
        "--threads",
        "1",
        "--config",
        path.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]);
    let without = dol(&[
        "reproduce",
        "--quick",
        "--threads",
        "1",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(without.status.success());
    let tables =
        |path: std::path::PathBuf| -> serde_json::Value { read_json(path)["tables"].clone() };
    assert_eq!(
        tables(a.join("table.json")),
        tables(b.join("paper/table.json")),
        "the printed config differs from the default"
    );
}

#[test]
fn the_steps_run_end_to_end_and_fail_clearly() {
    let dir = temp_dir("steps");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("small.toml");
    std::fs::write(
        &cfg,
        "[experiment]\ntrain_contexts = 20\nval_contexts = 8\ntest_contexts = 8\nfit_rollouts = 15\n\
         eval_rollouts = 20\nfit_selections = 20\n[train]\nepochs = 3\n",
    )
    .unwrap();
    let data = dir.join("data");
    let d = data.to_str().unwrap();
    // Steps out of order name what to run first.
    let early = dol(&["fit", "--data", d]);
    assert!(!early.status.success());
    assert!(String::from_utf8_lossy(&early.stderr).contains("dol generate"));
    let ok = |args: &[&str]| {
        let out = dol(args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    ok(&["generate", "--config", cfg.to_str().unwrap(), "--data", d]);
    let before_fit = dol(&["train", "--data", d, "--method", "dol"]);
    assert!(!before_fit.status.success());
    assert!(String::from_utf8_lossy(&before_fit.stderr).contains("dol fit"));
    ok(&["fit", "--data", d]);
    // The structured DOL starts from the landing model: before it, refused, naming it.
    let early = dol(&["train", "--data", d, "--method", "landing-dol"]);
    assert!(!early.status.success());
    assert!(String::from_utf8_lossy(&early.stderr).contains("--method landing"));
    for m in [
        "two-stage",
        "dol",
        "model-free",
        "pfyl",
        "spo-plus",
        "landing",
        "landing-dol",
    ] {
        ok(&["train", "--data", d, "--method", m]);
    }
    ok(&["evaluate", "--data", d]);
    let rows: serde_json::Value = read_json(data.join("evaluation.json"));
    let names: Vec<&str> = rows
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["row"].as_str().unwrap())
        .collect();
    assert_eq!(names, ALL_ROWS);
    // A corrupt array is an error naming the file.
    std::fs::write(data.join("test_z.npy"), b"not an array").unwrap();
    let bad = dol(&["evaluate", "--data", d]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("test_z.npy"));
}

/// The step-by-step commands and a `dol reproduce` cell with the same config and seed give the
/// same numbers: they are one pipeline, with files in between.
#[test]
fn the_steps_and_a_reproduce_cell_agree() {
    steps_and_a_reproduce_cell_agree("steps-vs-reproduce", "");
}

#[test]
fn the_steps_and_a_reproduce_cell_agree_under_timed_recharging() {
    steps_and_a_reproduce_cell_agree(
        "steps-vs-reproduce-timed",
        "[world.recharge]\nmode = \"timed\"\nmax_wait_s = 1800.0\n",
    );
}

fn steps_and_a_reproduce_cell_agree(name: &str, extra: &str) {
    let dir = temp_dir(name);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("small.toml");
    std::fs::write(
        &cfg,
        format!(
            "[experiment]\nsettings = [[6, 2]]\nseeds = 1\nfirst_seed = 3\ntrain_contexts = 24\n\
             val_contexts = 8\ntest_contexts = 10\nfit_rollouts = 15\neval_rollouts = 25\n\
             fit_selections = 20\nrandom_selections = 7\n[train]\nepochs = 4\n{extra}"
        ),
    )
    .unwrap();
    let (c, data, out) = (
        cfg.to_str().unwrap(),
        dir.join("data"),
        dir.join("reproduce"),
    );
    let d = data.to_str().unwrap();
    dol_ok(&[
        "generate",
        "--config",
        c,
        "--setting",
        "6,2",
        "--seed",
        "3",
        "--data",
        d,
    ]);
    dol_ok(&["fit", "--data", d]);
    for m in [
        "two-stage",
        "dol",
        "model-free",
        "pfyl",
        "spo-plus",
        "landing",
        "landing-dol",
    ] {
        dol_ok(&["train", "--data", d, "--method", m]);
    }
    dol_ok(&["evaluate", "--data", d]);
    dol_ok(&["reproduce", "--config", c, "--out", out.to_str().unwrap()]);
    let steps: serde_json::Value = read_json(data.join("evaluation.json"));
    let table: serde_json::Value = read_json(out.join("table.json"));
    let cells = table["tables"][0]["cells"].as_array().unwrap();
    let steps = steps.as_array().unwrap();
    assert_eq!(steps.len(), cells.len());
    let mut differ = 0;
    for (s, c) in steps.iter().zip(cells) {
        assert_eq!(s["row"], c["row"]);
        let (a, b) = (s["mean"].as_f64().unwrap(), c["mean"].as_f64().unwrap());
        assert!(
            (a - b).abs() <= 1e-12 * b.abs().max(1.0),
            "{}: steps {a}, reproduce {b}",
            s["row"]
        );
        // Guard against a vacuous pass: the rows are not all one number.
        differ += usize::from((a - steps[0]["mean"].as_f64().unwrap()).abs() > 1e-9);
    }
    assert!(differ >= 2, "the rows are suspiciously equal");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn quiet_verbose_json_and_plain_progress_lines() {
    let dir = temp_dir("output-modes");
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    // Not a terminal (a pipe): a plain line per cell, so a log shows where the run is.
    let normal = dol_ok(&["reproduce", "--quick", "--out", &out("a")]);
    let err = String::from_utf8_lossy(&normal.stderr);
    assert!(
        err.contains("1/12 cells: paper: n_a = 6, n_g = 3, seed 0"),
        "{err}"
    );
    assert!(err.contains("12 cells done"), "{err}");
    // --quiet: nothing on stderr; the results still on stdout.
    let quiet = dol_ok(&["--quiet", "reproduce", "--quick", "--out", &out("b")]);
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
    assert!(String::from_utf8_lossy(&quiet.stdout).contains("dol reproduce — summary"));
    // --verbose: each cell's rows.
    let verbose = dol_ok(&["reproduce", "--quick", "--verbose", "--out", &out("c")]);
    assert!(String::from_utf8_lossy(&verbose.stderr).contains("seed 0: DOL "));
    // --json: stdout is one JSON document, for reproduce, sweep, evaluate and simulate.
    let v: serde_json::Value = serde_json::from_slice(
        &dol_ok(&["reproduce", "--quick", "--json", "--out", &out("d")]).stdout,
    )
    .unwrap();
    assert_eq!(v["scenarios"].as_array().unwrap().len(), 2);
    assert!(v["targets"].is_array());
    let v = json(&["simulate", "--rollouts", "5", "--json", "--out", &out("e")]);
    assert!(v["recharged"]["greedy_expected"].as_f64().unwrap() > 0.0);
    let v = json(&["sweep", "--quick", "--json", "--out", &out("f")]);
    assert_eq!(v["seeds"], 2);
    let data = out("g");
    dol_ok(&[
        "generate",
        "--config",
        &fixture_config(&dir),
        "--data",
        &data,
    ]);
    dol_ok(&["fit", "--data", &data]);
    let train = dol_ok(&["train", "--data", &data, "--method", "two-stage"]);
    assert!(
        !String::from_utf8_lossy(&train.stderr).contains("epoch 1/"),
        "per-epoch lines only with --verbose"
    );
    let train = dol_ok(&[
        "--verbose",
        "train",
        "--data",
        &data,
        "--method",
        "two-stage",
    ]);
    assert!(
        String::from_utf8_lossy(&train.stderr).contains("epoch 1/"),
        "per-epoch lines with --verbose"
    );
    let v = json(&["evaluate", "--data", &data, "--json"]);
    assert!(
        v.as_array()
            .unwrap()
            .iter()
            .any(|r| r["row"] == "two-stage")
    );
    assert!(!dol(&["--quiet", "--verbose", "simulate"]).status.success());
}

/// A small experiment config in `dir`.
fn fixture_config(dir: &std::path::Path) -> String {
    let path = dir.join("small.toml");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        &path,
        "[experiment]\ntrain_contexts = 20\nval_contexts = 5\ntest_contexts = 5\nfit_rollouts = 10\n\
         eval_rollouts = 10\nfit_selections = 10\nrandom_selections = 5\n[train]\nepochs = 2\n",
    )
    .unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn import_osm_writes_a_network_every_command_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let town = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/tests/data/town.osm");
    let out = dir.path().join("osm");
    let report = json(&[
        "import-osm",
        town.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(report["vertices"], 8);
    assert_eq!(report["edges"], 9);
    assert_eq!(report["components"], 2);
    assert_files(
        &out,
        &["nodes.csv", "edges.csv", "report.json", "road.toml"],
    );
    let depot = report["depot"].as_i64().unwrap().to_string();
    // A world small enough for eight vertices.
    let small =
        "[partition]\nn_parts = 3\n[tours]\nmin_stops = 2\nmax_stops = 4\n[recharge]\nn_ugvs = 2\n";
    let world = dir.path().join("small.toml");
    std::fs::write(&world, small).unwrap();
    let with_road = dir.path().join("with_road.toml");
    let road = std::fs::read_to_string(out.join("road.toml")).unwrap();
    std::fs::write(&with_road, format!("{road}{small}")).unwrap();
    let world = world.to_str().unwrap().to_string();
    // The same world from the CSV files, from the extract and from the written road table.
    let mut vertices = Vec::new();
    for (name, args) in [
        (
            "csv",
            vec![
                "--nodes".to_string(),
                out.join("nodes.csv").to_str().unwrap().to_string(),
                "--edges".to_string(),
                out.join("edges.csv").to_str().unwrap().to_string(),
                "--depot".to_string(),
                depot.clone(),
                "--config".to_string(),
                world.clone(),
            ],
        ),
        (
            "osm",
            vec![
                "--osm".into(),
                town.to_str().unwrap().to_string(),
                "--config".to_string(),
                world.clone(),
            ],
        ),
        (
            "config",
            vec!["--config".into(), with_road.to_str().unwrap().to_string()],
        ),
    ] {
        let sim = dir.path().join(format!("simulate-{name}"));
        let mut cmd: Vec<String> = ["simulate", "--quiet", "--rollouts", "5", "--json", "--out"]
            .iter()
            .map(|s| (*s).to_string())
            .collect();
        cmd.push(sim.to_str().unwrap().into());
        cmd.extend(args);
        let v = json(&cmd.iter().map(String::as_str).collect::<Vec<_>>());
        vertices.push((
            v["road"]["vertices"].clone(),
            v["recharged"]["greedy_expected"].clone(),
        ));
    }
    assert!(vertices.windows(2).all(|w| w[0] == w[1]), "{vertices:?}");
    // A file that is not OpenStreetMap data: refused, naming it, and nothing is written.
    let csv = out.join("nodes.csv");
    let bad = dol(&[
        "import-osm",
        csv.to_str().unwrap(),
        "--out",
        dir.path().join("bad").to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(
        msg.contains("nodes.csv") && msg.contains("not an OpenStreetMap file"),
        "{msg}"
    );
    assert!(!dir.path().join("bad").exists());
}
