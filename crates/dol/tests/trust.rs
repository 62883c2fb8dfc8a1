//! Runs a lab can trust: what a hostile or careless user once got through `dol` — a manifest that
//! deleted or "verified" files outside its folder, a staging folder of the user's removed, data
//! folders left half-written by a kill, files copied into a folder read unverified, a user's road
//! files or finished cells edited behind `dol`'s back, and consistent edits of a file and its
//! hash (a lying `.npy` header, an out-of-range index, shapes of another world) — is refused now,
//! with a message naming the file, and nothing outside the folder is touched.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use ndarray::{Array2, Array3};
use sha2::{Digest as _, Sha256};

/// A data folder's config small enough for a step to take a fraction of a second.
const SMALL: &str = "[experiment]\ntrain_contexts = 5\nval_contexts = 3\ntest_contexts = 3\n\
fit_rollouts = 5\neval_rollouts = 5\nfit_selections = 5\nrandom_selections = 5\nseeds = 1\n\
[train]\nepochs = 2\n";

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts that `dol args` fails within 30 s without a panic, each of `needles` in its message.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(30) {
            child.kill().unwrap();
            panic!("dol {args:?} still running after 30 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    err
}

/// A complete data folder `name` in `dir` (generate, fit, two-stage, evaluate), and the config.
fn complete_folder(dir: &Path, name: &str) -> (PathBuf, String) {
    std::fs::create_dir_all(dir).unwrap();
    let cfg = dir.join("small.toml");
    std::fs::write(&cfg, SMALL).unwrap();
    let data = dir.join(name);
    let (c, d) = (s(&cfg).to_string(), s(&data).to_string());
    dol_ok(&["generate", "--config", &c, "--setting", "6,3", "--data", &d]);
    dol_ok(&["fit", "--data", &d]);
    dol_ok(&["train", "--data", &d, "--method", "two-stage"]);
    dol_ok(&["evaluate", "--data", &d]);
    (data, c)
}

fn copy_folder(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

fn sha256(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Edits `dir/manifest.json` with `edit`.
fn edit_manifest(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("manifest.json");
    let mut m = read_json(&path);
    edit(&mut m);
    std::fs::write(&path, serde_json::to_vec(&m).unwrap()).unwrap();
}

/// Records `dir/name`'s present hash and size in the manifest: a "consistent" edit, as a
/// user's own tool writing into the folder would make.
fn rehash(dir: &Path, name: &str) {
    let bytes = std::fs::read(dir.join(name)).unwrap();
    edit_manifest(dir, |m| {
        let step = m["files"][name]["step"]
            .as_str()
            .unwrap_or("generate")
            .to_string();
        m["files"][name] = serde_json::json!({
            "sha256": sha256(&bytes), "bytes": bytes.len(), "step": step,
        });
    });
}

/// Removes the files of every step but `steps` from the data folder `dir`, and from its manifest.
fn keep_steps(dir: &Path, steps: &[&str]) {
    edit_manifest(dir, |m| {
        let files = m["files"].as_object_mut().unwrap();
        files.retain(|name, e| {
            let keep = steps.iter().any(|s| e["step"] == *s);
            if !keep {
                std::fs::remove_file(dir.join(name)).unwrap();
            }
            keep
        });
    });
}

/// Every name in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_manifest_cannot_make_dol_touch_a_file_outside_its_folder() {
    let dir = temp_dir("trust-outside");
    let (base, cfg) = complete_folder(&dir, "base");
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let victim_sha = sha256(b"precious");
    let trav = dir.join("trav");
    // An absolute path with a bogus hash (generate once removed every listed file), `..` with
    // the victim's true hash (fit removed later steps' files), an absolute path with the true
    // hash (evaluate "verified" it).
    let cases: [(String, &str, &str, &[&str]); 3] = [
        (
            s(&victim).into(),
            &"0".repeat(64),
            "generate",
            &["generate", "--config", &cfg, "--setting", "6,3", "--data"],
        ),
        (
            "../victim.txt".into(),
            &victim_sha,
            "evaluate",
            &["fit", "--data"],
        ),
        (
            s(&victim).into(),
            &victim_sha,
            "generate",
            &["evaluate", "--data"],
        ),
    ];
    for (entry, sha, step, command) in cases {
        copy_folder(&base, &trav);
        edit_manifest(&trav, |m| {
            m["files"][&entry] = serde_json::json!({"sha256": sha, "bytes": 8, "step": step});
        });
        let args = [command, &[s(&trav)]].concat();
        refused(&args, &["not a plain file name inside the folder", &entry]);
        assert_eq!(
            std::fs::read(&victim).unwrap(),
            b"precious",
            "{entry} via {command:?}"
        );
    }

    // A listed file that is a symbolic link (to a copy with the same bytes) is not a file dol wrote.
    copy_folder(&base, &trav);
    let outside = dir.join("outside_z.npy");
    std::fs::rename(trav.join("train_z.npy"), &outside).unwrap();
    std::os::unix::fs::symlink(&outside, trav.join("train_z.npy")).unwrap();
    refused(
        &["train", "--data", s(&trav), "--method", "dol"],
        &["train_z.npy", "symbolic link"],
    );

    // A folder beside --out named like a staging folder, but not dol's, is left alone.
    let mine = dir.join(".res.staging-mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("thesis.tex"), "mine").unwrap();
    let res = dir.join("res");
    dol_ok(&["simulate", "--rollouts", "5", "--out", s(&res)]);
    dol_ok(&[
        "simulate",
        "--rollouts",
        "5",
        "--seed",
        "2",
        "--out",
        s(&res),
    ]);
    assert_eq!(std::fs::read(mine.join("thesis.tex")).unwrap(), b"mine");

    // A refused folder is left exactly as it was: no lock file appears in it.
    let secret = dir.join("secret");
    std::fs::create_dir_all(&secret).unwrap();
    std::fs::write(secret.join(".secret"), "x").unwrap();
    refused(
        &["simulate", "--rollouts", "5", "--out", s(&secret)],
        &[".secret"],
    );
    refused(
        &["generate", "--config", &cfg, "--data", s(&secret)],
        &[".secret", "--data"],
    );
    refused(
        &[
            "reproduce",
            "--quick",
            "--shard",
            "1/2",
            "--out",
            s(&secret),
        ],
        &[".secret"],
    );
    assert_eq!(names(&secret), [".secret"]);
    // A file of the user's put into a results folder would be deleted with the old folder.
    std::fs::write(res.join("notes.md"), "mine").unwrap();
    refused(
        &["simulate", "--rollouts", "5", "--out", s(&res)],
        &["notes.md", "does not list"],
    );
    assert_eq!(std::fs::read(res.join("notes.md")).unwrap(), b"mine");
    refused(
        &["simulate", "--rollouts", "5", "--out", "/"],
        &["names no folder"],
    );

    // --out a symbolic link: the results go where it points, and the link stays a link.
    let target = dir.join("scratch");
    std::fs::create_dir_all(&target).unwrap();
    let link = dir.join("link");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    dol_ok(&["simulate", "--rollouts", "5", "--out", s(&link)]);
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(target.join("summary.json").is_file());
    // A symbolic link inside a results folder would be replaced by a real folder: refused.
    std::os::unix::fs::symlink(&target, res.join("cells")).unwrap();
    std::fs::remove_file(res.join("notes.md")).unwrap();
    refused(
        &["simulate", "--rollouts", "5", "--out", s(&res)],
        &["symbolic link"],
    );

    // --out . in an empty folder.
    let here = dir.join("here");
    std::fs::create_dir_all(&here).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(["simulate", "--rollouts", "5", "--out", "."])
        .current_dir(&here)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(here.join("summary.json").is_file());
}

/// Runs `dol args` and kills it after `delay`.
fn kill_after(args: &[&str], delay: Duration) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(delay);
    let _ = child.kill();
    child.wait().unwrap();
}

#[test]
fn data_folders_are_replaced_whole_and_read_only_when_every_file_is_vouched_for() {
    let dir = temp_dir("trust-staged");
    let (base, cfg) = complete_folder(&dir, "base");
    let data = dir.join("data");
    let d = s(&data).to_string();

    // Kills at ever later moments of a regenerate over a complete folder: the folder is the old
    // one, whole (its models still evaluate), or the new one, whole (seed 1, no models yet).
    let regenerate = [
        "generate",
        "--config",
        &cfg,
        "--setting",
        "6,3",
        "--seed",
        "1",
        "--overwrite",
        "--data",
        &d,
    ];
    let (mut old, mut new) = (0, 0);
    for ms in [
        0, 2, 5, 10, 15, 20, 25, 30, 40, 50, 70, 100, 150, 250, 400, 800,
    ] {
        copy_folder(&base, &data);
        kill_after(&regenerate, Duration::from_millis(ms));
        if data.join("model_two-stage.json").exists() {
            old += 1;
            dol_ok(&["evaluate", "--data", &d]);
        } else {
            new += 1;
            assert!(
                std::fs::read_to_string(data.join("config.toml"))
                    .unwrap()
                    .contains("seed = 1")
            );
            dol_ok(&["fit", "--data", &d]);
        }
        let staging: Vec<String> = names(&dir)
            .into_iter()
            .filter(|n| n.contains("staging"))
            .collect();
        assert!(staging.len() <= 1, "{staging:?}");
    }
    assert!(
        old > 0 && new > 0,
        "the kills fell only before ({old}) or only after ({new}) the swap"
    );
    // A kill of `fit` and of `train`: the folder is the one before the step, or the one after.
    for (step, made) in [
        (&["fit", "--data", &d][..], "train_w.npy"),
        (
            &["train", "--data", &d, "--method", "dol"][..],
            "model_dol.json",
        ),
    ] {
        for k in 0..8 {
            copy_folder(&base, &data);
            if step[0] == "fit" {
                keep_steps(&data, &["generate"]);
            }
            kill_after(step, Duration::from_millis(10 * k));
            let listed = read_json(data.join("manifest.json"))["files"][made].is_object();
            assert_eq!(
                listed,
                data.join(made).exists(),
                "{made} after a kill of {step:?}"
            );
            dol_ok(step);
        }
    }
    // The next run removes what the killed runs left beside the folder.
    dol_ok(&["evaluate", "--data", &d]);
    let staging: Vec<String> = names(&dir)
        .into_iter()
        .filter(|n| n.contains("staging"))
        .collect();
    assert!(staging.is_empty(), "{staging:?}");

    // A file copied in (another folder's model) is not read: the manifest does not vouch for it.
    copy_folder(&base, &data);
    std::fs::copy(
        base.join("model_two-stage.json"),
        data.join("model_pfyl.json"),
    )
    .unwrap();
    refused(
        &["evaluate", "--data", &d],
        &["model_pfyl.json", "does not list"],
    );
    std::fs::remove_file(data.join("model_pfyl.json")).unwrap();

    // The same config again gives the same data, so the later steps' files stay valid and stay.
    dol_ok(&[
        "generate",
        "--config",
        &cfg,
        "--setting",
        "6,3",
        "--data",
        &d,
    ]);
    assert!(data.join("model_two-stage.json").is_file());
    dol_ok(&["evaluate", "--data", &d]);

    // A data folder an older dol left half-written (no manifest, only its own files) can be
    // taken back with --overwrite; one holding anything else cannot.
    let half = dir.join("half");
    copy_folder(&base, &half);
    std::fs::remove_file(half.join("manifest.json")).unwrap();
    std::fs::write(half.join(".train_z.npy.tmpAbC123.npy"), "x").unwrap();
    let h = s(&half).to_string();
    refused(
        &[
            "generate",
            "--config",
            &cfg,
            "--setting",
            "6,3",
            "--data",
            &h,
        ],
        &["--overwrite", "no manifest.json"],
    );
    dol_ok(&[
        "generate",
        "--config",
        &cfg,
        "--setting",
        "6,3",
        "--data",
        &h,
        "--overwrite",
    ]);
    assert!(!half.join("model_two-stage.json").exists());
    std::fs::remove_file(half.join("manifest.json")).unwrap();
    std::fs::write(half.join("notes.txt"), "mine").unwrap();
    refused(
        &[
            "generate",
            "--config",
            &cfg,
            "--setting",
            "6,3",
            "--data",
            &h,
            "--overwrite",
        ],
        &["notes.txt", "--data"],
    );
    assert_eq!(std::fs::read(half.join("notes.txt")).unwrap(), b"mine");
}

/// A 6 × 6 grid as a user's road network: `nodes.csv` and `edges.csv` in `dir`.
fn grid_network(dir: &Path) -> (PathBuf, PathBuf) {
    let n = 6;
    let mut nodes = String::from("id,x_m,y_m\n");
    let mut edges = String::from("from,to\n");
    for i in 0..n {
        for j in 0..n {
            nodes.push_str(&format!("{},{},{}\n", i * n + j, j * 1000, i * 1000));
            if j + 1 < n {
                edges.push_str(&format!("{},{}\n", i * n + j, i * n + j + 1));
            }
            if i + 1 < n {
                edges.push_str(&format!("{},{}\n", i * n + j, (i + 1) * n + j));
            }
        }
    }
    let (np, ep) = (dir.join("nodes.csv"), dir.join("edges.csv"));
    std::fs::write(&np, nodes).unwrap();
    std::fs::write(&ep, edges).unwrap();
    (np, ep)
}

#[test]
fn edits_behind_dols_back_are_refused_not_silently_used() {
    let dir = temp_dir("trust-behind");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("small.toml");
    std::fs::write(&cfg, SMALL).unwrap();
    let (nodes, edges) = grid_network(&dir);
    let data = dir.join("ext");
    let d = s(&data).to_string();
    let road = ["--nodes", s(&nodes), "--edges", s(&edges), "--depot", "0"];
    dol_ok(
        &[
            &[
                "generate",
                "--config",
                s(&cfg),
                "--setting",
                "6,3",
                "--data",
                &d,
            ][..],
            &road,
        ]
        .concat(),
    );
    dol_ok(&["fit", "--data", &d]);
    let original = std::fs::read(&edges).unwrap();
    let mut changed = original.clone();
    changed.extend_from_slice(b"0,7\n");
    std::fs::write(&edges, &changed).unwrap();
    for step in [
        &["fit", "--data", &d][..],
        &["train", "--data", &d, "--method", "two-stage"],
    ] {
        refused(step, &["edges.csv", "changed after"]);
    }
    std::fs::write(&edges, &original).unwrap();
    dol_ok(&["train", "--data", &d, "--method", "two-stage"]);

    // reproduce: a road file edited between two runs into one folder is another config.
    let repro_cfg = dir.join("repro.toml");
    let experiment = SMALL.replace("seeds = 1\n", "seeds = 1\nsettings = [[6, 3]]\n");
    std::fs::write(
        &repro_cfg,
        format!(
            "{experiment}[world.road]\nnodes_csv = {:?}\nedges_csv = {:?}\ndepot_id = 0\n",
            s(&nodes),
            s(&edges)
        ),
    )
    .unwrap();
    let rq = dir.join("rq");
    dol_ok(&["reproduce", "--config", s(&repro_cfg), "--out", s(&rq)]);
    std::fs::write(&edges, &changed).unwrap();
    refused(
        &["reproduce", "--config", s(&repro_cfg), "--out", s(&rq)],
        &["another config"],
    );
    std::fs::write(&edges, &original).unwrap();

    // A finished cell edited after the run (the manifest lists its hash) is refused.
    let cell = rq.join("cells/repro/6x3/seed-0.json");
    let text = std::fs::read_to_string(&cell).unwrap();
    let mut edited: serde_json::Value = serde_json::from_str(&text).unwrap();
    for v in edited["cell"]["evaluation"]["rows"][0][1]
        .as_array_mut()
        .unwrap()
    {
        *v = serde_json::json!(v.as_f64().unwrap() + 3.0);
    }
    std::fs::write(&cell, serde_json::to_string_pretty(&edited).unwrap()).unwrap();
    refused(
        &["reproduce", "--config", s(&repro_cfg), "--out", s(&rq)],
        &["seed-0.json", "was changed"],
    );
    std::fs::write(&cell, text).unwrap();
    dol_ok(&["reproduce", "--config", s(&repro_cfg), "--out", s(&rq)]);
}

fn write_npy2(path: &Path, a: &Array2<f64>) {
    ndarray_npy::write_npy(path, a).unwrap();
}

#[test]
fn consistent_edits_of_a_file_and_its_hash_are_caught_by_their_content() {
    let dir = temp_dir("trust-content");
    let (base, _) = complete_folder(&dir, "base");
    let data = dir.join("data");
    let d = s(&data).to_string();
    let claim = |path: &Path| {
        let dict = b"{'descr': '<f8', 'fortran_order': False, 'shape': (100000000, 27), }";
        let mut text = dict.to_vec();
        text.resize(117, b' ');
        text.push(b'\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&118u16.to_le_bytes());
        bytes.extend_from_slice(&text);
        std::fs::write(path, bytes).unwrap();
    };
    type Edit = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, Edit, &[&str], &[&str])> = vec![
        // A 128-byte file whose header claims 21.6 GB once aborted the process.
        (
            "train_w.npy",
            Box::new(move |p: &Path| claim(p)),
            &["train", "--data", "D", "--method", "dol"],
            &["header declares", "[100000000, 27]"],
        ),
        // -5 was taken as padding.
        (
            "train_selections.npy",
            Box::new(|p: &Path| {
                let mut a: Array3<i64> = ndarray_npy::read_npy(p).unwrap();
                a[[0, 33, 1]] = -5;
                ndarray_npy::write_npy(p, &a).unwrap();
            }),
            &["fit", "--data", "D"],
            &["-5", "neither a tour index"],
        ),
        // n_g = 4 with data of n_g = 3.
        (
            "config.toml",
            Box::new(|p: &Path| {
                let t = std::fs::read_to_string(p).unwrap();
                std::fs::write(p, t.replacen("n_g = 3", "n_g = 4", 1)).unwrap();
            }),
            &["evaluate", "--data", "D"],
            &["_selections.npy has shape", "config.toml"],
        ),
        // Another world's tours.
        (
            "config.toml",
            Box::new(|p: &Path| {
                let t = std::fs::read_to_string(p).unwrap();
                let at = t.find("[config.world.tours]").unwrap();
                let seed = at + t[at..].find("seed = 0").unwrap();
                std::fs::write(p, format!("{}seed = 5{}", &t[..seed], &t[seed + 8..])).unwrap();
            }),
            &["evaluate", "--data", "D"],
            &["counts.npy", "another world"],
        ),
        // A standardiser with a vanishing deviation.
        (
            "model_two-stage.json",
            Box::new(|p: &Path| {
                let mut m: serde_json::Value =
                    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
                m["standardizer"]["sd"][0] = serde_json::json!(1e-320);
                std::fs::write(p, serde_json::to_vec(&m).unwrap()).unwrap();
            }),
            &["evaluate", "--data", "D"],
            &["standardizer.sd[0] = 1e-320"],
        ),
        // A standardiser shorter than its inputs.
        (
            "model_two-stage.json",
            Box::new(|p: &Path| {
                let mut m: serde_json::Value =
                    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
                m["standardizer"]["mean"].as_array_mut().unwrap().pop();
                std::fs::write(p, serde_json::to_vec(&m).unwrap()).unwrap();
            }),
            &["evaluate", "--data", "D"],
            &["standardizer has 20 means"],
        ),
        // z with an extra column.
        (
            "train_z.npy",
            Box::new(|p: &Path| {
                let a: Array2<f64> = ndarray_npy::read_npy(p).unwrap();
                let b = ndarray::concatenate(
                    ndarray::Axis(1),
                    &[a.view(), a.column(0).insert_axis(ndarray::Axis(1))],
                )
                .unwrap();
                write_npy2(p, &b);
            }),
            &["train", "--data", "D", "--method", "two-stage"],
            &["train_z.npy has shape [5, 22]", "(5, 21)"],
        ),
        // A negative landing time.
        (
            "test_eval_landing_time_s.npy",
            Box::new(|p: &Path| {
                let mut a: Array3<f64> = ndarray_npy::read_npy(p).unwrap();
                a[[0, 0, 0]] = -3.0;
                ndarray_npy::write_npy(p, &a).unwrap();
            }),
            &["evaluate", "--data", "D"],
            &["[0, 0, 0] = -3", "landing time"],
        ),
    ];
    for (file, edit, step, needles) in &cases {
        copy_folder(&base, &data);
        edit(&data.join(file));
        rehash(&data, file);
        let step: Vec<&str> = step
            .iter()
            .map(|a| if *a == "D" { d.as_str() } else { a })
            .collect();
        refused(&step, needles);
    }

    // --weights: a lying header, and a FIFO (which once blocked forever).
    copy_folder(&base, &data);
    let lying = dir.join("w.npy");
    claim(&lying);
    refused(
        &["evaluate", "--data", &d, "--weights", s(&lying)],
        &["--weights", "header declares"],
    );
    let fifo = dir.join("fifo.npy");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    refused(
        &["evaluate", "--data", &d, "--weights", s(&fifo)],
        &["fifo.npy", "not a regular file"],
    );
    // Weights of 1e307 are printed as such in errors, not as 308 digits.
    let mut w: Array2<f64> = ndarray_npy::read_npy(base.join("test_w.npy")).unwrap();
    w[[0, 0]] = -1e300;
    let neg = dir.join("neg.npy");
    write_npy2(&neg, &w);
    let err = refused(
        &["evaluate", "--data", &d, "--weights", s(&neg)],
        &["-1e300"],
    );
    assert!(!err.contains("0000000000"), "{err}");
}

/// The SHA-256 of `reproduce --quick`'s tables: pinned, so that a change of any number the
/// default job prints shows here, whether the tests run serially or in parallel, and whatever
/// the number of threads. A deliberate change of the method or the simulator updates these
/// (and says so in its commit).
const QUICK_TABLES: [(&str, &str); 2] = [
    (
        "paper",
        "683499b1281b38b31376e9ac54ccf0c9f35f81c5bf911b1a1eb2dc8438d77df1",
    ),
    (
        "clustered",
        "8fc192cf1eda3d08c63f124c800613aeef3118be00438e8cc373483bda006783",
    ),
];

#[test]
fn the_quick_tables_are_pinned_whatever_the_threads() {
    let dir = temp_dir("trust-pinned");
    for threads in ["1", "2"] {
        let out = dir.join(format!("threads-{threads}"));
        dol_ok(&[
            "reproduce",
            "--quick",
            "--quiet",
            "--threads",
            threads,
            "--out",
            s(&out),
        ]);
        for (scenario, pinned) in QUICK_TABLES {
            let bytes = std::fs::read(out.join(scenario).join("table.json")).unwrap();
            assert_eq!(
                sha256(&bytes),
                pinned,
                "{scenario}/table.json with {threads} thread(s)"
            );
        }
    }
}

#[test]
fn every_size_is_bounded_and_every_message_says_what_happened() {
    let dir = temp_dir("trust-bounds");
    let (base, cfg) = complete_folder(&dir, "base");
    let d = s(&base).to_string();
    let toml = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        s(&p).to_string()
    };
    // Fixed-length arrays, repeated settings, options that would be silently ignored.
    let area = toml("area.toml", "[uav]\narea_m = [0.0, 0.0, 1.0, 1.0, 2.0]\n");
    refused(
        &["simulate", "--config", &area, "--out", s(&dir.join("x"))],
        &["area_m", "four numbers"],
    );
    let twice = toml(
        "twice.toml",
        &SMALL.replace("seeds = 1\n", "seeds = 1\nsettings = [[6, 3], [6, 3]]\n"),
    );
    refused(
        &["reproduce", "--config", &twice, "--out", s(&dir.join("x"))],
        &["settings[1]", "settings[0] again"],
    );
    refused(
        &[
            "sweep",
            "--quick",
            "--sizes",
            "20,20",
            "--out",
            s(&dir.join("x")),
        ],
        &["20 twice"],
    );
    let payload = toml(
        "payload.toml",
        "[energy]\nmodel = \"polynomial\"\npayload_kg = 5.0\n",
    );
    refused(
        &["simulate", "--config", &payload, "--out", s(&dir.join("x"))],
        &["energy.payload_kg", "Sorbelli"],
    );
    let depot = toml("depot.toml", "[road]\ndepot_id = 123456\n");
    refused(
        &["simulate", "--config", &depot, "--out", s(&dir.join("x"))],
        &["road.depot_id", "synthetic grid"],
    );
    // Counts without bounds.
    refused(
        &[
            "reproduce",
            "--quick",
            "--threads",
            "100000",
            "--out",
            s(&dir.join("x")),
        ],
        &["--threads", "[1, 64]"],
    );
    for flag in ["--items", "--batch", "--samples", "--parts"] {
        refused(&["bench", "smoothed-greedy", flag, "1000000000"], &[flag]);
    }
    refused(
        &[
            "bench",
            "smoothed-greedy",
            "--items",
            "100000",
            "--parts",
            "100000",
        ],
        &["entries in memory"],
    );
    refused(&["bench", "greedy", "--items", "1000000000"], &["--items"]);
    refused(
        &["bench", "simulate", "--rollouts", "1000000000"],
        &["--rollouts"],
    );
    refused(
        &["bench", "fit", "--selections", "1000000000"],
        &["--selections"],
    );
    refused(
        &["example", "misalignment", "--steps", "1000000000000"],
        &["--steps"],
    );
    let grid = toml("grid.toml", "[road]\ngrid_size = 1000\n");
    refused(
        &["simulate", "--config", &grid, "--out", s(&dir.join("x"))],
        &["road.grid_size", "316"],
    );
    // --setting out of range names the setting, not a config field it was copied into.
    refused(
        &[
            "generate",
            "--config",
            &cfg,
            "--setting",
            "10001,3",
            "--data",
            s(&dir.join("g")),
        ],
        &["setting", "n_a = 10001"],
    );
    refused(
        &[
            "generate",
            "--config",
            &cfg,
            "--setting",
            "6,31",
            "--data",
            s(&dir.join("g")),
        ],
        &["n_g = 31", "candidate tours"],
    );
    // A negative depot id is a value, not an option.
    let (nodes, edges) = grid_network(&dir);
    refused(
        &[
            "simulate",
            "--nodes",
            s(&nodes),
            "--edges",
            s(&edges),
            "--depot",
            "-5",
            "--out",
            s(&dir.join("x")),
        ],
        &["-5"],
    );
    // Weights near f64's largest are refused, not decided like zeros; printed as 1e307.
    let mut w: Array2<f64> = ndarray_npy::read_npy(base.join("test_w.npy")).unwrap();
    w.mapv_inplace(|_| 1e307);
    let huge = dir.join("huge.npy");
    write_npy2(&huge, &w);
    refused(
        &["evaluate", "--data", &d, "--weights", s(&huge)],
        &["1e307", "exceeds 1e100"],
    );
    // ε where 1/ε overflows, and a lock message that names --data for a data folder.
    let eps = toml(
        "eps.toml",
        &SMALL.replace("epochs = 2\n", "epochs = 2\nepsilon = 1e-320\n"),
    );
    refused(
        &["generate", "--config", &eps, "--data", s(&dir.join("g"))],
        &["train.epsilon", "1e-6"],
    );
    let file = dir.join("a-file.npy");
    std::fs::write(&file, "x").unwrap();
    refused(&["evaluate", "--data", s(&file)], &["(it is a file)"]);
}

#[test]
fn shards_of_two_configs_cannot_share_a_folder() {
    let dir = temp_dir("trust-shards");
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::create_dir_all(dir.join("b")).unwrap();
    let base = SMALL.replace("seeds = 1\n", "seeds = 2\nsettings = [[6, 3]]\n");
    let (a, b, b_same_name) = (
        dir.join("a/x.toml"),
        dir.join("a/y.toml"),
        dir.join("b/x.toml"),
    );
    std::fs::write(&a, &base).unwrap();
    std::fs::write(&b, base.replace("seeds = 2", "seeds = 3")).unwrap();
    std::fs::write(&b_same_name, base.replace("seeds = 2", "seeds = 3")).unwrap();
    let out = dir.join("out");
    dol_ok(&[
        "reproduce",
        "--config",
        s(&a),
        "--shard",
        "1/2",
        "--out",
        s(&out),
    ]);
    refused(
        &[
            "reproduce",
            "--config",
            s(&b),
            "--shard",
            "2/2",
            "--out",
            s(&out),
        ],
        &["cells of scenario `x` of another config"],
    );
    refused(
        &[
            "reproduce",
            "--config",
            s(&b_same_name),
            "--shard",
            "2/2",
            "--out",
            s(&out),
        ],
        &["seed-", "another config"],
    );
    // The right shard finishes the experiment.
    dol_ok(&[
        "reproduce",
        "--config",
        s(&a),
        "--shard",
        "2/2",
        "--out",
        s(&out),
    ]);
    dol_ok(&["reproduce", "--config", s(&a), "--out", s(&out)]);
    assert!(out.join("table.json").is_file());
}
