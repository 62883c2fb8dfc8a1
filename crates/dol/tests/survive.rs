//! Runs that survive: every input that once hung, crashed or gave a plausible wrong answer is now
//! refused with a message naming its field or file; output folders are checked before the work,
//! staged, locked and verified; experiments resume after a kill and split into shards.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;

/// Runs `dol` and fails the test if it has not finished within `secs` (a hang is a bug).
fn dol_within(args: &[&str], secs: u64) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(secs) {
            child.kill().unwrap();
            panic!("dol {args:?} still running after {secs} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Asserts that `dol args` fails within 30 s, without a panic, with every one of `needles` in
/// its message; returns the message.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let out = dol_within(args, 30);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    err
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn write(path: &Path, text: &str) -> String {
    std::fs::write(path, text).unwrap();
    path.to_str().unwrap().into()
}

/// A fresh folder `name` holding the tiny config; returns both.
fn tiny_dir(name: &str) -> (TempDir, String) {
    let dir = temp_dir(name);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = write(&dir.join("tiny.toml"), TINY);
    (dir, cfg)
}

/// `dol reproduce --config cfg --threads threads --out out`, started in the background with its
/// output discarded (stderr piped if `keep_stderr`).
fn spawn_reproduce(cfg: &str, threads: &str, out: &Path, keep_stderr: bool) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(["reproduce", "--config", cfg, "--threads", threads, "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(if keep_stderr {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .spawn()
        .unwrap()
}

/// A reproduce config small enough to run in well under a second: 2 settings × 6 seeds.
const TINY: &str = "[experiment]\nsettings = [[6, 3], [10, 3]]\nseeds = 6\ntrain_contexts = 30\n\
val_contexts = 8\ntest_contexts = 8\nfit_rollouts = 12\neval_rollouts = 12\nfit_selections = 10\n\
random_selections = 5\n[train]\nepochs = 3\n";

#[test]
fn world_values_that_hung_or_overflowed_are_refused_naming_the_field() {
    let dir = temp_dir("world-limits");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    for (text, field) in [
        (
            "[uav]\nradius_min_m = 1e-9\nradius_max_m = 1e-9\n",
            "uav.radius_min_m",
        ),
        ("[road]\nspacing_m = 1e20\n", "road.spacing_m"),
        ("[road]\ngrid_size = 4294967297\n", "road.grid_size"),
        ("[road]\ngrid_size = 4294967296\n", "road.grid_size"),
        ("[tours]\nn_candidates = 1000000\n", "tours.n_candidates"),
        ("[uav]\nspeed_mps = 1e300\n", "uav.speed_mps"),
        ("[energy]\npayload_kg = 1e300\n", "energy.payload_kg"),
        ("[wind]\nscale_max_mps = 1e300\n", "wind.scale_max_mps"),
        ("[wind]\nshape_min = 1e-9\n", "wind.shape_min"),
        (
            "[recharge]\nn_rollouts = 1000000000\n",
            "recharge.n_rollouts",
        ),
        ("[uav]\nn_uavs = 10000000\n", "uav.n_uavs"),
        ("[uav]\ntask_points = 10000000\n", "uav.task_points"),
        ("[uav]\narea_m = [0.0, 0.0, 1e300, 1e300]\n", "uav.area_m"),
        ("[tours]\nmax_stops = 100000\n", "tours.max_stops"),
    ] {
        let cfg = write(&dir.join("world.toml"), text);
        refused(
            &["simulate", "--config", &cfg, "--out", out.to_str().unwrap()],
            &[field],
        );
        assert!(!out.exists(), "{text}: output folder created");
    }
    refused(
        &[
            "simulate",
            "--rollouts",
            "1000000000",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--rollouts"],
    );
    refused(
        &["simulate", "--depot", "5", "--out", out.to_str().unwrap()],
        &["--depot"],
    );
    assert!(!out.exists());
    for flag in ["--payload-kg", "--speed-mps", "--wind-mps"] {
        refused(&["energy", flag, "1e300"], &[flag]);
    }
    refused(
        &["energy", "--model", "polynomial", "--mass-kg", "1e300"],
        &["--mass-kg"],
    );
    // A flag that has no effect in a mode is an error, not ignored.
    refused(&["energy", "--mass-kg", "3"], &["--mass-kg", "polynomial"]);
    refused(
        &["energy", "--model", "polynomial", "--payload-kg", "1"],
        &["--payload-kg"],
    );
    for cmd in ["sweep", "ablation"] {
        refused(
            &[
                cmd,
                "--scenario",
                "clustered",
                "--config",
                "x.toml",
                "--out",
                out.to_str().unwrap(),
            ],
            &["--scenario", "--config"],
        );
    }
}

#[test]
fn experiment_values_that_wrapped_were_cut_or_exhausted_memory_are_refused() {
    let dir = temp_dir("experiment-limits");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    for (text, needles) in [
        ("[train]\nhidden = 100000000\n", &["train.hidden"][..]),
        ("[train]\nlr = 1e300\n", &["train.lr"]),
        (
            "[experiment]\nfirst_seed = 18446744073709551615\nseeds = 2\n",
            &["experiment.first_seed"],
        ),
        (
            "[experiment]\nsettings = [[6, 3, 1]]\n",
            &["settings", "[6, 3, 1]"],
        ),
        (
            "[experiment]\ntrain_contexts = 100000\nfit_rollouts = 100000\n",
            &["landings"],
        ),
        (
            "[world.uav]\nradius_min_m = 1.0\n",
            &["world.uav.radius_min_m"],
        ),
        (
            "[world.road]\nspacing_m = 1e20\n",
            &["world.road.spacing_m"],
        ),
    ] {
        let cfg = write(&dir.join("bad.toml"), text);
        refused(
            &[
                "reproduce",
                "--config",
                &cfg,
                "--out",
                out.to_str().unwrap(),
            ],
            needles,
        );
        assert!(!out.exists(), "{text}: output folder created");
    }
    let cfg = write(
        &dir.join("bad.toml"),
        "[experiment]\nsettings = [[6, 3, 1]]\n",
    );
    refused(
        &[
            "generate",
            "--config",
            &cfg,
            "--data",
            out.to_str().unwrap(),
        ],
        &["settings"],
    );
}

#[test]
fn road_files_with_extreme_or_no_rows_name_the_file() {
    let dir = temp_dir("road-files");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    let nodes_huge = write(
        &dir.join("nodes_huge.csv"),
        "id,x_m,y_m\n0,0,0\n1,1e300,0\n2,0,1\n",
    );
    let nodes_empty = write(&dir.join("nodes_empty.csv"), "id,x_m,y_m\n");
    let edges_empty = write(&dir.join("edges_empty.csv"), "from,to\n");
    let edges_ok = fixture("edges_ok.csv");
    let nodes_ok = fixture("nodes_ok.csv");
    let run = |nodes: &str, edges: &str| {
        vec![
            "simulate".to_string(),
            "--nodes".into(),
            nodes.into(),
            "--edges".into(),
            edges.into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let a = run(&nodes_huge, &edges_ok);
    refused(&refs(&a), &["nodes_huge.csv", "line 3", "x_m"]);
    let b = run(&nodes_empty, &edges_ok);
    refused(&refs(&b), &["nodes_empty.csv", "no rows"]);
    let c = run(&nodes_ok, &edges_empty);
    refused(&refs(&c), &["edges_empty.csv", "no rows"]);
    let d = run(dir.join("absent.csv").to_str().unwrap(), &edges_ok);
    let err = refused(&refs(&d), &["absent.csv"]);
    assert_eq!(
        err.matches("os error 2").count(),
        1,
        "cause repeated: {err}"
    );
    assert!(!out.exists());
}

#[test]
fn sweep_keeps_the_users_seeds_and_sizes_with_quick_and_finishes_with_one_seed() {
    let dir = temp_dir("sweep-flags");
    let out = dir.join("s");
    let o = dol_within(
        &[
            "sweep",
            "--quick",
            "--seeds",
            "1",
            "--sizes",
            "20,30",
            "--out",
            out.to_str().unwrap(),
        ],
        120,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = read_json(out.join("sweep.json"));
    assert_eq!(report["seeds"], 1);
    let sizes: Vec<u64> = report["dol_minus_two_stage"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["train_contexts"].as_u64().unwrap())
        .collect();
    assert_eq!(sizes, [20, 30]);
    assert!(out.join("sweep.png").is_file());
}

/// A way to spoil a file of a data folder.
type Damage = Box<dyn Fn(&Path)>;

/// Overwrites the last `f64` of a `.npy` file with `v` (little-endian, as `dol` writes them).
fn poke_last(path: &Path, v: f64) {
    let mut bytes = std::fs::read(path).unwrap();
    let n = bytes.len();
    bytes[n - 8..].copy_from_slice(&v.to_le_bytes());
    std::fs::write(path, bytes).unwrap();
}

fn tiny_data(dir: &Path, name: &str, setting: &str) -> PathBuf {
    let cfg = write(&dir.join("tiny.toml"), TINY);
    let data = dir.join(name);
    dol_ok(&[
        "generate",
        "--config",
        &cfg,
        "--setting",
        setting,
        "--data",
        data.to_str().unwrap(),
    ]);
    dol_ok(&["fit", "--data", data.to_str().unwrap()]);
    data
}

#[test]
fn data_steps_check_where_their_files_came_from() {
    let dir = temp_dir("provenance");
    std::fs::create_dir_all(&dir).unwrap();
    let data = tiny_data(&dir, "d", "10,3");
    let d = data.to_str().unwrap();
    dol_ok(&["train", "--data", d, "--method", "two-stage"]);
    let cfg = dir.join("tiny.toml");
    let cfg = cfg.to_str().unwrap();
    let model = std::fs::read(data.join("model_two-stage.json")).unwrap();

    // Another setting into the same folder: refused, nothing touched.
    refused(
        &["generate", "--config", cfg, "--setting", "6,3", "--data", d],
        &["another config", "--overwrite"],
    );
    assert_eq!(
        std::fs::read(data.join("model_two-stage.json")).unwrap(),
        model
    );
    // With --overwrite: the stale fitted weights and the model go with the old data.
    dol_ok(&[
        "generate",
        "--config",
        cfg,
        "--setting",
        "6,3",
        "--data",
        d,
        "--overwrite",
    ]);
    for stale in ["train_w.npy", "model_two-stage.json", "log_two-stage.csv"] {
        assert!(!data.join(stale).exists(), "{stale} survived --overwrite");
    }
    refused(
        &["train", "--data", d, "--method", "two-stage"],
        &["dol fit"],
    );
    dol_ok(&["fit", "--data", d]);

    // Edited, deleted, zeroed and poisoned files are refused, naming the file.
    let manifest = std::fs::read(data.join("manifest.json")).unwrap();
    let cases: [(&str, Damage); 5] = [
        (
            "config.toml",
            Box::new(|p: &Path| {
                let t = std::fs::read_to_string(p).unwrap();
                std::fs::write(p, t.replace("n_parts = 9", "n_parts = 5")).unwrap();
            }),
        ),
        (
            "counts.npy",
            Box::new(|p: &Path| std::fs::remove_file(p).unwrap()),
        ),
        ("counts.npy", Box::new(|p: &Path| poke_last(p, 0.0))),
        ("train_w.npy", Box::new(|p: &Path| poke_last(p, f64::NAN))),
        (
            "train_z.npy",
            Box::new(|p: &Path| poke_last(p, f64::INFINITY)),
        ),
    ];
    for (file, damage) in &cases {
        let path = data.join(file);
        let keep = std::fs::read(&path).unwrap();
        damage(&path);
        // Every step that reads the file refuses it, naming the step that wrote it; `fit`
        // rewrites its own files, so a damaged one of those does not stop it.
        let writer = if file.ends_with("_w.npy") {
            "dol fit"
        } else {
            "generate"
        };
        for step in [
            &["fit", "--data", d][..],
            &["train", "--data", d, "--method", "dol"],
            &["evaluate", "--data", d],
        ] {
            if writer == "dol fit" && step[0] == "fit" {
                continue;
            }
            refused(step, &[file, writer]);
        }
        std::fs::write(&path, keep).unwrap();
    }
    assert_eq!(std::fs::read(data.join("manifest.json")).unwrap(), manifest);
    // A damaged file of `fit` is repaired by rerunning `fit`.
    poke_last(&data.join("train_w.npy"), f64::NAN);
    dol_ok(&["fit", "--data", d]);
    dol_ok(&["train", "--data", d, "--method", "two-stage"]);
    // A missing evaluation does not block `evaluate`, which writes it anew.
    dol_ok(&["evaluate", "--data", d]);
    std::fs::remove_file(data.join("evaluation.md")).unwrap();
    dol_ok(&["train", "--data", d, "--method", "two-stage"]);
    dol_ok(&["evaluate", "--data", d]);

    // A folder dol did not write, and another command's folder, are refused.
    let foreign = dir.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    refused(
        &[
            "generate",
            "--config",
            cfg,
            "--data",
            foreign.to_str().unwrap(),
        ],
        &["notes.txt"],
    );
    refused(
        &["fit", "--data", foreign.to_str().unwrap()],
        &["manifest.json"],
    );
    assert_eq!(std::fs::read(foreign.join("notes.txt")).unwrap(), b"mine");
}

#[test]
fn output_folders_are_checked_before_the_work_and_never_mixed() {
    let (dir, cfg) = tiny_dir("folders");
    let repro = dir.join("r");
    let r = repro.to_str().unwrap();
    dol_ok(&["reproduce", "--config", &cfg, "--out", r]);
    let table = std::fs::read(repro.join("table.json")).unwrap();
    // Another command into a reproduce folder: refused, nothing changed.
    refused(
        &["simulate", "--rollouts", "5", "--out", r],
        &["dol reproduce", "simulate"],
    );
    refused(&["sweep", "--quick", "--out", r], &["dol reproduce"]);
    assert_eq!(std::fs::read(repro.join("table.json")).unwrap(), table);
    // An --out that is a file fails at once.
    let file = write(&dir.join("a-file"), "x");
    let start = Instant::now();
    refused(
        &["reproduce", "--config", &cfg, "--out", &file],
        &["a-file", "is a file"],
    );
    assert!(start.elapsed() < Duration::from_secs(5));
    // A folder of files dol did not write is refused.
    let foreign = dir.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.tex"), "mine").unwrap();
    refused(
        &[
            "simulate",
            "--rollouts",
            "5",
            "--out",
            foreign.to_str().unwrap(),
        ],
        &["thesis.tex"],
    );
    // The same command into its own folder replaces it whole, with a manifest that matches.
    let sim = dir.join("sim");
    let s = sim.to_str().unwrap();
    dol_ok(&["simulate", "--rollouts", "5", "--out", s]);
    dol_ok(&["simulate", "--rollouts", "5", "--seed", "3", "--out", s]);
    assert_manifest_matches(&sim);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("staging"))
        .collect();
    assert!(leftovers.is_empty(), "staging folders left: {leftovers:?}");
}

/// Every file in `dir` (but the lock) is in its manifest with the right size, and vice versa.
fn assert_manifest_matches(dir: &Path) {
    let manifest = read_json(dir.join("manifest.json"));
    let files = manifest["files"].as_object().unwrap();
    let mut on_disk = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        for e in std::fs::read_dir(dir.join(&rel)).unwrap() {
            let e = e.unwrap();
            let r = rel.join(e.file_name());
            if e.file_type().unwrap().is_dir() {
                stack.push(r);
            } else {
                on_disk.push(r.to_string_lossy().into_owned());
            }
        }
    }
    on_disk.retain(|f| f != "manifest.json" && f != ".dol.lock");
    on_disk.sort();
    let mut listed: Vec<String> = files.keys().cloned().collect();
    listed.sort();
    assert_eq!(
        on_disk,
        listed,
        "{}: files and manifest disagree",
        dir.display()
    );
    for (name, entry) in files {
        let len = std::fs::metadata(dir.join(name)).unwrap().len();
        assert_eq!(entry["bytes"].as_u64().unwrap(), len, "{name}");
    }
}

/// The finished cells under `dir/cells`, name and bytes. A cell being written is a hidden
/// temporary file (`.seed-S.json.tmpXXXX.json`) until it is renamed into place: not a cell yet.
fn cells(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let root = dir.join("cells");
    let mut stack = vec![root.clone()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "json")
                && !p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'))
            {
                let rel = p
                    .strip_prefix(&root)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_killed_reproduce_resumes_with_only_the_unfinished_cells() {
    let (dir, cfg) = tiny_dir("resume");
    let whole = dir.join("whole");
    dol_ok(&[
        "reproduce",
        "--config",
        &cfg,
        "--threads",
        "1",
        "--out",
        whole.to_str().unwrap(),
    ]);
    let killed = dir.join("killed");
    let mut child = spawn_reproduce(&cfg, "1", &killed, false);
    let start = Instant::now();
    while cells(&killed).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no cell finished"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = cells(&killed);
    assert!(
        !killed.join("table.json").exists(),
        "tables of a killed run"
    );
    assert!(
        before.len() < 12,
        "the run finished before the kill: no test"
    );
    dol_ok(&[
        "reproduce",
        "--config",
        &cfg,
        "--threads",
        "2",
        "--out",
        killed.to_str().unwrap(),
    ]);
    assert_same_file(
        &whole,
        &killed,
        "table.json",
        "a resumed run differs from a whole one",
    );
    let run = read_json(killed.join("run.json"));
    let reused: Vec<String> = run["cells"]["reused"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    let computed = run["cells"]["computed"].as_array().unwrap().len();
    assert_eq!(reused.len(), before.len(), "reused {reused:?}");
    assert_eq!(reused.len() + computed, 12);
    // The finished cells were read, not recomputed: their files are untouched.
    let after = cells(&killed);
    for (name, bytes) in &before {
        let now = after.iter().find(|(n, _)| n == name).unwrap();
        assert_eq!(&now.1, bytes, "{name} rewritten");
    }
    assert_manifest_matches(&killed);
}

#[test]
fn three_shards_assemble_the_table_of_one_run() {
    let (dir, cfg) = tiny_dir("shards");
    let whole = dir.join("whole");
    dol_ok(&[
        "reproduce",
        "--config",
        &cfg,
        "--out",
        whole.to_str().unwrap(),
    ]);
    let shared = dir.join("shared");
    let s = shared.to_str().unwrap();
    let children: Vec<_> = (1..=3)
        .map(|i| {
            Command::new(env!("CARGO_BIN_EXE_dol"))
                .args(["reproduce", "--config", &cfg, "--threads", "1", "--shard"])
                .arg(format!("{i}/3"))
                .args(["--out", s])
                .output()
        })
        .collect();
    for c in children {
        let c = c.unwrap();
        assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    }
    assert_eq!(cells(&shared).len(), 12);
    assert!(!shared.join("table.json").exists(), "a shard wrote tables");
    dol_ok(&["reproduce", "--config", &cfg, "--out", s]);
    assert_same_file(&whole, &shared, "table.json", "shards differ from one run");
    let run = read_json(shared.join("run.json"));
    assert_eq!(run["cells"]["computed"].as_array().unwrap().len(), 0);
    refused(
        &["reproduce", "--config", &cfg, "--shard", "4/3", "--out", s],
        &["--shard"],
    );
}

#[test]
fn concurrent_runs_into_one_folder_never_mix() {
    let dir = temp_dir("race");
    std::fs::create_dir_all(&dir).unwrap();
    let a = write(&dir.join("a.toml"), TINY);
    let b = write(&dir.join("b.toml"), &TINY.replace("seeds = 6", "seeds = 5"));
    let out = dir.join("out");
    for round in 0..4 {
        let (first, second) = if round % 2 == 0 { (&a, &b) } else { (&a, &a) };
        let spawn = |cfg: &str| spawn_reproduce(cfg, "1", &out, true);
        let (x, y) = (spawn(first), spawn(second));
        let (x, y) = (x.wait_with_output().unwrap(), y.wait_with_output().unwrap());
        for o in [&x, &y] {
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(
                o.status.success()
                    || err.contains("another dol process")
                    || err.contains("another config"),
                "round {round}: {err}"
            );
        }
        assert!(
            x.status.success() || y.status.success() || round > 0,
            "round {round}: neither ran"
        );
        // Whatever happened, the folder is one run's, whole: its files match its manifest, and
        // its config is the one its tables report.
        assert_manifest_matches(&out);
        let seeds = read_json(out.join("table.json"))["tables"][0]["seeds"]
            .as_u64()
            .unwrap();
        let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
        assert!(
            config.contains(&format!("seeds = {seeds}\n")),
            "round {round}: mixed"
        );
    }
}

#[test]
fn a_kill_at_any_moment_leaves_the_old_folder_or_the_whole_new_one() {
    let (dir, cfg) = tiny_dir("kill-any");
    let out = dir.join("out");
    // A run without cells to reuse takes about half a second here; kill it at ever later points,
    // each time from scratch, so that some kills land in the writing of the results.
    for delay_ms in (0..12).map(|k| 40 * k) {
        let _ = std::fs::remove_dir_all(&out);
        let mut child = spawn_reproduce(&cfg, "2", &out, false);
        std::thread::sleep(Duration::from_millis(delay_ms));
        let _ = child.kill();
        child.wait().unwrap();
        if out.join("manifest.json").exists() {
            assert_manifest_matches(&out);
        } else {
            for f in ["table.json", "table.md", "config.toml", "map.png"] {
                assert!(
                    !out.join(f).exists(),
                    "{f} of an unfinished run ({delay_ms} ms)"
                );
            }
        }
        let staging = std::fs::read_dir(&dir)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .contains("staging")
            })
            .count();
        assert!(staging <= 1, "{staging} staging folders");
    }
    dol_ok(&[
        "reproduce",
        "--config",
        &cfg,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_manifest_matches(&out);
}

#[test]
fn sweep_shards_and_resumes_like_reproduce() {
    let dir = temp_dir("sweep-shards");
    let (whole, shared) = (dir.join("whole"), dir.join("shared"));
    let base = ["sweep", "--quick", "--sizes", "20,30", "--seeds", "2"];
    dol_ok(&[&base[..], &["--out", whole.to_str().unwrap()]].concat());
    for shard in ["1/2", "2/2"] {
        dol_ok(
            &[
                &base[..],
                &["--shard", shard, "--out", shared.to_str().unwrap()],
            ]
            .concat(),
        );
    }
    assert!(
        !shared.join("sweep.json").exists(),
        "a shard wrote the table"
    );
    assert_eq!(cells(&shared).len(), 4);
    dol_ok(&[&base[..], &["--out", shared.to_str().unwrap()]].concat());
    assert_same_file(&whole, &shared, "sweep.json", "shards differ from one run");
    // Another sweep into the folder is another config: refused.
    refused(
        &[
            "sweep",
            "--quick",
            "--sizes",
            "20",
            "--out",
            shared.to_str().unwrap(),
        ],
        &["another config"],
    );
}
