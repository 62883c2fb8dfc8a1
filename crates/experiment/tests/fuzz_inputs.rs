//! Mutation fuzzing of every file format a user hands dol: `.npy` arrays, a data folder's
//! `manifest.json`, world, experiment and data-folder configs (TOML), road-network CSV files
//! and OpenStreetMap extracts (XML and PBF). Each target starts from valid files (the corpus:
//! `tests/corpus/`, the bundled `configs/` and the OSM test town) and applies 1–8 structure-aware mutations: byte edits, cuts and insertions, and
//! tokens of the format (numbers at the edges of `f64` and `u64`, quotes, brackets, keys,
//! separators, duplicated lines). The reader must return a value or an error naming the file;
//! a panic fails the run, printing the case and writing its input to `target/fuzz-failures/`.
//!
//! By default each target runs 300 cases (a few seconds in all). `DOL_FUZZ_SECONDS=N` runs each
//! target for N seconds instead and prints how many executions that was (`.ci/run` runs 20 s
//! each); `DOL_FUZZ_SEED` moves the sequence.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dol_experiment::config::ReproConfig;
use dol_experiment::store::data::DataConfig;
use dol_experiment::store::folder::Manifest;
use dol_experiment::store::npy;
use dol_sim::{RoadNetwork, WorldConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn corpus(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/corpus")
            .join(name),
    )
    .unwrap()
}

fn repo(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(name),
    )
    .unwrap()
}

/// Tokens that break or stretch the formats: numbers at the edges, syntax, keys.
const TOKENS: &[&str] = &[
    "1e308",
    "-1e308",
    "1e-320",
    "-0",
    "0",
    "-1",
    "nan",
    "inf",
    "NaN",
    "18446744073709551616",
    "9223372036854775808",
    "-9223372036854775809",
    "4294967296",
    "1.5",
    "99999999999999999999999",
    "\"",
    "'",
    "[",
    "]",
    "{",
    "}",
    "(",
    ")",
    ",",
    ":",
    "=",
    "\n",
    "\r\n",
    "\0",
    "\\",
    "\u{feff}",
    "\n[world]\n",
    "\n[experiment]\n",
    "\n[[road]]\n",
    "true",
    "False",
    "'shape': (3, 4), ",
    "'descr': '<f8', ",
    "\"step\": \"bogus\"",
    "\"../x\"",
    "\"/etc/hostname\"",
    "\"sha256\": \"\"",
    "id,x_m,y_m\n",
    "from,to,length_m,shape\n",
    "0,0,0\n",
    ";1 2;",
    "ü",
    "✓",
];

/// `input` with 1–8 mutations drawn from `rng`.
fn mutate(rng: &mut ChaCha8Rng, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..rng.random_range(1..=8) {
        let at = if b.is_empty() {
            0
        } else {
            rng.random_range(0..b.len())
        };
        match rng.random_range(0..7) {
            0 if !b.is_empty() => b[at] = rng.random(),
            1 if !b.is_empty() => b[at] ^= 1 << rng.random_range(0..8),
            2 => b.truncate(at),
            3 => b.insert(at, rng.random()),
            4 => {
                let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                b.splice(at..at, t.iter().copied());
            }
            5 => {
                // Replace a run of digits (a number) with a token.
                let start = (0..=at)
                    .rev()
                    .take_while(|&i| i < b.len() && b[i].is_ascii_digit())
                    .last();
                if let Some(s) = start {
                    let end = (s..b.len())
                        .take_while(|&i| b[i].is_ascii_digit() || b[i] == b'.')
                        .last()
                        .map_or(s, |e| e + 1);
                    let t = TOKENS[rng.random_range(0..12)].as_bytes();
                    b.splice(s..end, t.iter().copied());
                }
            }
            _ => {
                // Duplicate a line (a key twice, a row twice).
                let line_start = b[..at]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |i| i + 1);
                let line_end = b[at..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(b.len(), |i| at + i + 1);
                let line = b[line_start..line_end].to_vec();
                b.splice(line_end..line_end, line);
            }
        }
    }
    b
}

/// Runs `target` on mutations of `seeds` for the configured budget; a panic fails the test with
/// the case, its input saved. Returns the number of executions.
/// A fuzz target: reads the input (written under the folder given) and says how it went.
type Target<'a> = &'a dyn Fn(&Path, &[u8]) -> Result<(), String>;

fn fuzz(name: &str, seeds: &[Vec<u8>], target: Target<'_>) -> u64 {
    let budget = std::env::var("DOL_FUZZ_SECONDS")
        .ok()
        .and_then(|v| v.parse::<f64>().ok());
    let base_seed = std::env::var("DOL_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(0);
    let start = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let mut runs = 0u64;
    // The unmutated corpus must read: a format change that breaks it shows here, not as noise.
    for s in seeds {
        target(dir.path(), s)
            .unwrap_or_else(|e| panic!("{name}: the corpus itself is refused: {e}"));
    }
    loop {
        let done = match budget {
            Some(secs) => start.elapsed() >= Duration::from_secs_f64(secs),
            None => runs >= 300,
        };
        if done {
            break;
        }
        let case = base_seed.wrapping_mul(1_000_003).wrapping_add(runs);
        let mut rng = ChaCha8Rng::seed_from_u64(case);
        let seed = &seeds[rng.random_range(0..seeds.len())];
        let input = mutate(&mut rng, seed);
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| target(dir.path(), &input)));
        match outcome {
            Ok(Ok(())) => {}
            Ok(Err(msg)) => {
                // A refusal must say what it refused: the target checks that it names the file.
                assert!(!msg.is_empty(), "{name}, case {case}: an empty error");
            }
            Err(_) => {
                let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures");
                std::fs::create_dir_all(&out).unwrap();
                let file = out.join(format!("{name}-{case}"));
                std::fs::write(&file, &input).unwrap();
                panic!(
                    "{name}: case {case} panicked; its input is in {}",
                    file.display()
                );
            }
        }
        runs += 1;
    }
    if budget.is_some() {
        eprintln!(
            "fuzz {name}: {runs} executions in {:.1} s ({:.0}/s), no panic",
            start.elapsed().as_secs_f64(),
            runs as f64 / start.elapsed().as_secs_f64()
        );
    }
    runs
}

/// An error's message must name `path`, or the config field at fault.
fn naming(path: &Path, msg: String) -> Result<(), String> {
    if msg.contains(&*path.to_string_lossy())
        || msg.contains(&*path.file_name().unwrap().to_string_lossy())
        || msg.contains("config field `")
    {
        Err(msg)
    } else {
        panic!("the error does not name {}: {msg}", path.display())
    }
}

#[test]
fn npy_files() {
    let runs = fuzz(
        "npy",
        &[corpus("z.npy"), corpus("selections.npy")],
        &|dir, bytes| {
            let path = dir.join("a.npy");
            std::fs::write(&path, bytes).unwrap();
            let what = path.display().to_string();
            let a = npy::read::<f64, ndarray::IxDyn>(&path, &what);
            let b = npy::read::<i64, ndarray::IxDyn>(&path, &what);
            for r in [
                a.as_ref().map(|a| a.len()).map_err(ToString::to_string),
                b.as_ref().map(|b| b.len()).map_err(ToString::to_string),
            ] {
                match r {
                    Ok(n) => assert!(
                        8 * n as u64 <= bytes.len() as u64,
                        "{n} elements from {} bytes",
                        bytes.len()
                    ),
                    Err(e) => {
                        naming(&path, e).ok();
                    }
                }
            }
            a.map(|_| ()).or(b.map(|_| ())).map_err(|e| e.to_string())
        },
    );
    assert!(runs > 0);
}

#[test]
fn manifests() {
    fuzz("manifest", &[corpus("manifest.json")], &|dir, bytes| {
        std::fs::write(dir.join("manifest.json"), bytes).unwrap();
        match Manifest::read(dir) {
            Ok(Some(m)) => {
                // Whatever reads must stay inside the folder.
                for rel in m.files.keys() {
                    assert!(
                        !rel.is_empty()
                            && !rel.starts_with('/')
                            && rel
                                .split('/')
                                .all(|c| !c.is_empty() && c != "." && c != ".."),
                        "{rel:?} accepted"
                    );
                }
                Ok(())
            }
            Ok(None) => unreachable!("the file is there"),
            Err(e) => naming(&dir.join("manifest.json"), e.to_string()),
        }
    });
}

#[test]
fn configs() {
    let seeds = [
        repo("configs/default.toml"),
        repo("configs/reproduce.toml"),
        repo("configs/clustered.toml"),
        repo("configs/timed.toml"),
        corpus("data_config.toml"),
    ];
    fuzz("config", &seeds, &|dir, bytes| {
        let path = dir.join("c.toml");
        std::fs::write(&path, bytes).unwrap();
        let text = String::from_utf8_lossy(bytes);
        // Every reader of a config: the world's, the experiment's, a data folder's. Parsing and
        // validation only (building a world is the simulator's fuzz suite's business).
        let world = WorldConfig::from_toml(&text, &path)
            .map(|_| ())
            .map_err(|e| e.to_string());
        let experiment = dol_experiment::config::load(Some(&path), false)
            .and_then(|c: ReproConfig| c.validate())
            .map_err(|e| format!("{e}"));
        let data = DataConfig::from_toml(&text)
            .map(|_| ())
            .map_err(|e| e.to_string());
        if let Err(e) = &world {
            naming(&path, e.clone()).ok();
        }
        if let Err(e) = &experiment
            && !e.contains("config field")
            && !e.contains("experiment.")
        {
            naming(&path, e.clone()).ok();
        }
        world.or(experiment).or(data)
    });
}

#[test]
fn road_csv_files() {
    let nodes = repo("configs/example_network/nodes.csv");
    let edges = repo("configs/example_network/edges.csv");
    // Tag each seed with the file it stands for.
    let seeds = [
        [b"N".as_slice(), &nodes].concat(),
        [b"E".as_slice(), &edges].concat(),
    ];
    fuzz("road-csv", &seeds, &|dir, tagged| {
        let (tag, bytes) = tagged.split_first().unwrap_or((&b'N', &[]));
        let (n, e) = (dir.join("nodes.csv"), dir.join("edges.csv"));
        let (nb, eb) = if *tag == b'E' {
            (nodes.clone(), bytes.to_vec())
        } else {
            (bytes.to_vec(), edges.clone())
        };
        std::fs::write(&n, &nb).unwrap();
        std::fs::write(&e, &eb).unwrap();
        match RoadNetwork::from_csv(&n, &e, 100) {
            Ok(_) => Ok(()),
            Err(err) => {
                let msg = err.to_string();
                // Errors of the network as a whole (disconnected, no depot) name no file.
                if msg.contains("nodes.csv") || msg.contains("edges.csv") {
                    Err(msg)
                } else {
                    Err(format!("(whole network) {msg}"))
                }
            }
        }
    });
}

#[test]
fn openstreetmap_files() {
    let seeds = [
        repo("crates/sim/tests/data/town.osm"),
        repo("crates/sim/tests/data/town.osm.pbf"),
    ];
    fuzz("osm", &seeds, &|dir, bytes| {
        let path = dir.join("town.osm");
        std::fs::write(&path, bytes).unwrap();
        match RoadNetwork::from_osm(&path, &dol_sim::road::osm::OsmOptions::default(), None) {
            Ok(_) => Ok(()),
            Err(e) => naming(&path, e.to_string()),
        }
    });
}
