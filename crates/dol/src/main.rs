//! `dol`: decision-oriented learning with differentiable submodular maximisation, from the command
//! line. See `dol --help`.

mod bench;

use clap::{Parser, Subcommand};

/// Decision-oriented learning with differentiable submodular maximisation (Shi & Tokekar).
#[derive(Debug, Parser)]
#[command(name = "dol", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Time the project's kernels and print the figures (the performance targets are checked here).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Bench(cmd) => bench::run(cmd),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            // The whole chain of causes, without a backtrace: the message names what is wrong.
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
