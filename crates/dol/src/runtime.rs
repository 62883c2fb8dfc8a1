//! What every long command sets up the same way: its thread pool, its progress display and how
//! much it says (`--quiet`, `--verbose`).

use std::io::IsTerminal as _;
use std::path::Path;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use dol_experiment::store::folder::Swapped;
use indicatif::{ProgressBar, ProgressStyle};

/// How much the commands say: 0 quiet (errors and the results only), 1 normal, 2 verbose.
static VERBOSITY: AtomicU8 = AtomicU8::new(1);

/// Sets the verbosity from `--quiet` / `--verbose`.
pub fn set_verbosity(quiet: bool, verbose: bool) {
    VERBOSITY.store(
        if quiet {
            0
        } else if verbose {
            2
        } else {
            1
        },
        Ordering::Relaxed,
    );
}

/// Whether `--quiet` was given.
#[must_use]
pub fn quiet() -> bool {
    VERBOSITY.load(Ordering::Relaxed) == 0
}

/// Whether `--verbose` was given.
#[must_use]
pub fn verbose() -> bool {
    VERBOSITY.load(Ordering::Relaxed) >= 2
}

/// Writes to standard output without panicking: a closed pipe (`dol … | head`) ends the
/// process quietly, as Unix tools do, and any other failure (a full disk, `> /dev/full`) is an
/// error naming standard output. Every command prints its results through `out!` and
/// `outln!`, after its files are written.
///
/// # Errors
/// A write or flush that fails other than on a closed pipe.
pub fn write_stdout(args: std::fmt::Arguments<'_>) -> Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout.write_fmt(args).and_then(|()| stdout.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => Err(anyhow::Error::new(e).context("writing the results to standard output")),
    }
}

/// `print!` through [`write_stdout`], returning its error from the enclosing function.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::runtime::write_stdout(format_args!($($arg)*))?
    };
}

/// `println!` through [`write_stdout`], returning its error from the enclosing function.
macro_rules! outln {
    () => {
        $crate::runtime::write_stdout(format_args!("\n"))?
    };
    ($($arg:tt)*) => {
        $crate::runtime::write_stdout(format_args!("{}\n", format_args!($($arg)*)))?
    };
}

/// A line about where the run is, on stderr (not with `--quiet`).
pub fn stage(message: impl AsRef<str>) {
    if !quiet() {
        eprintln!("{}", message.as_ref());
    }
}

/// A detail line, on stderr, with `--verbose` only.
pub fn detail(message: impl AsRef<str>) {
    if verbose() {
        eprintln!("  {}", message.as_ref());
    }
}

/// The most threads `--threads` may ask for: results do not depend on the count, and past a few
/// dozen the pool's synchronisation outweighs its work (on 2 cores, `reproduce --quick` took
/// 3.3 s with 1 thread, 8.2 s with 256 and over a minute with 1024).
pub const MAX_THREADS: usize = 64;

/// A rayon pool of `threads` workers (default: every core), and its size.
///
/// # Errors
/// `--threads` outside [1, [`MAX_THREADS`]], or a pool the system refuses.
pub fn thread_pool(threads: Option<usize>) -> Result<(rayon::ThreadPool, usize)> {
    let n = match threads {
        Some(n) if !(1..=MAX_THREADS).contains(&n) => {
            bail!("--threads = {n} must be a whole number in [1, {MAX_THREADS}]")
        }
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .context("building the thread pool")?;
    Ok((pool, n))
}

/// Progress over `len` units: a bar on a terminal; when stderr is not a terminal (a log file,
/// a pipe), a plain line per unit started, so a log shows where the run is; nothing with
/// `--quiet`.
pub struct Progress {
    bar: ProgressBar,
    plain: bool,
    unit: String,
    len: u64,
    done: AtomicU64,
    start: Instant,
}

/// A progress display over `len` units of `unit`.
#[must_use]
pub fn progress(len: u64, unit: &str) -> Progress {
    let terminal = std::io::stderr().is_terminal();
    let bar = if quiet() || !terminal {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(len)
    };
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {unit}  {{msg}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    Progress {
        bar,
        plain: !terminal && !quiet(),
        unit: unit.into(),
        len,
        done: AtomicU64::new(0),
        start: Instant::now(),
    }
}

impl Progress {
    /// What is being done now.
    pub fn set_message(&self, message: String) {
        if self.plain {
            eprintln!(
                "[{:7.1} s] {}/{} {}: {message}",
                self.start.elapsed().as_secs_f64(),
                self.done.load(Ordering::Relaxed) + 1,
                self.len,
                self.unit
            );
        }
        self.bar.set_message(message);
    }

    /// `n` more units done (from any thread).
    pub fn inc(&self, n: u64) {
        self.done.fetch_add(n, Ordering::Relaxed);
        self.bar.inc(n);
    }

    /// Removes the bar.
    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
        if self.plain {
            eprintln!(
                "[{:7.1} s] {} {} done",
                self.start.elapsed().as_secs_f64(),
                self.done.load(Ordering::Relaxed),
                self.unit
            );
        }
    }
}

/// Says what a swap of `folder` did besides replacing it: the stale files it removed (not
/// with `--quiet`), and, always, the files that appeared or changed in the folder while the
/// run was working, which it kept and did not list.
pub fn report_swap(folder: &Path, swapped: &Swapped) {
    let dropped = &swapped.dropped;
    if !dropped.is_empty() {
        stage(format!(
            "  {}: removed {} of a later step, made before this one and now stale ({}); rerun the steps after this one to make {} again",
            folder.display(),
            if dropped.len() == 1 {
                "one file"
            } else {
                "the files"
            },
            dropped.join(", "),
            if dropped.len() == 1 { "it" } else { "them" }
        ));
    }
    for kept in &swapped.kept {
        eprintln!(
            "warning: {} appeared or changed in {} while dol was writing it; dol kept it, unlisted (the next step refuses the folder until it is moved out)",
            kept.display(),
            folder.display()
        );
    }
}
