//! `dol bench …`: timings of the kernels behind the performance targets.
//!
//! Each bench builds its random instance from a fixed seed outside the timed region, repeats the
//! timed work, and reports the median. Results do not depend on the thread count (each instance has
//! its own random stream), and a checksum of the outputs is printed so two runs can be compared.

mod coverage;
mod fit;
mod greedy;
mod simulate;
mod smoothed;

use anyhow::Result;
use clap::Subcommand;

pub use coverage::CoverageArgs;
pub use fit::FitArgs;
pub use greedy::GreedyArgs;
pub use simulate::BenchSimArgs;
pub use smoothed::SmoothedArgs;

/// The benches.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// One DOL training step: for each of B instances, S smoothed-greedy samples with ∇_w ln p,
    /// Q = f(S, w_true) and the leave-one-out score-function gradient.
    SmoothedGreedy(SmoothedArgs),
    /// Greedy maximisation of Σ_d √(Σ_{i∈S} x_id) over integer features 0..=5.
    Greedy(GreedyArgs),
    /// Monte Carlo rollouts of one scenario: rollouts per second.
    Simulate(BenchSimArgs),
    /// The weight fit of one context on the decay family's rows (single tours and random
    /// `k`-subsets): the fit `dol` uses (the normal-equations active set, or the dual Newton
    /// method for more weights than rows) against the `nnls` crate on the augmented system, in the
    /// same command, with the optimality (KKT) residual of the answer.
    Fit(FitArgs),
    /// The landing family's smoothed-greedy step and local search: the family's objective
    /// (every item's gain kept in its state) against a weighted coverage of the same covers
    /// and weights (gains summed afresh), in the same command.
    Coverage(CoverageArgs),
}

/// Runs one bench.
pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::SmoothedGreedy(args) => smoothed::run(&args),
        BenchCommand::Greedy(args) => greedy::run(&args),
        BenchCommand::Simulate(args) => simulate::run(&args),
        BenchCommand::Fit(args) => fit::run(&args),
        BenchCommand::Coverage(args) => coverage::run(&args),
    }
}
