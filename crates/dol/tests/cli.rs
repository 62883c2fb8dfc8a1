//! The `dol` command line: the bench's JSON fields, determinism across thread counts, bad input.
#![allow(clippy::unwrap_used)]

use std::process::Command;

fn dol(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(args)
        .output()
        .unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = dol(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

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
