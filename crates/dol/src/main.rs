//! `dol`: decision-oriented learning with differentiable submodular maximisation, from the command
//! line. See `dol --help`.

//!
//! The binary is the command line only: the experiment itself (config, pipeline, tables) is the
//! `dol-experiment` library, which the Python package uses as well.
//!
//! - [`commands`]: one file per command;
//! - [`args`]: the argument types several commands share;
//! - [`dol_experiment::store`]: what dol writes and reads (result and data folders, cells, `.npy`,
//!   atomic files), shared with the Python package;
//! - [`plot`]: the figures;
//! - [`runtime`]: threads, progress bars and stage lines.

#[macro_use]
mod runtime;
mod args;
mod commands;
mod plot;

use clap::{Parser, Subcommand};
use commands::{
    ablation, bench, energy, evaluate, example, fit, generate, import_osm, reproduce, simulate,
    sweep, train,
};

/// Decision-oriented learning with differentiable submodular maximisation (Shi & Tokekar).
#[derive(Debug, Parser)]
#[command(name = "dol", version, about, long_about = None)]
struct Cli {
    /// Errors and results only: no progress, no stage lines.
    #[arg(
        long,
        global = true,
        conflicts_with = "verbose",
        help_heading = "Output"
    )]
    quiet: bool,
    /// More detail: per-cell results, per-epoch losses.
    #[arg(long, global = true, help_heading = "Output")]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Time the project's kernels and print the figures (median and minimum over repetitions).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Step 1: contexts and raw simulator values, as `.npy` files in a data folder.
    Generate(generate::GenerateArgs),
    /// Step 2: the fitted true weights of every context.
    Fit(args::DataArgs),
    /// Step 3: train one predictor (DOL, model-free DOL, two-stage, PFYL, SPO+, or the landing
    /// model with or without DOL).
    Train(train::TrainArgs),
    /// Step 4: evaluate the trained predictors and the baselines on the test contexts.
    Evaluate(evaluate::EvaluateArgs),
    /// DOL against two-stage as the training set grows (one setting; table and plot).
    Sweep(sweep::SweepArgs),
    /// The paper's illustrative examples.
    #[command(subcommand)]
    Example(ExampleCommand),
    /// The paper's Table I in the paper's and a clustered scenario: every method on held-out
    /// contexts, with confidence intervals, and a summary with the targets.
    Reproduce(reproduce::ReproduceArgs),
    /// Each lever of the decision-focused trainers on and off: validation and test values.
    Ablation(ablation::AblationArgs),
    /// Simulate one scenario: a map (SVG, PNG) and a summary (JSON) of landings and recharges.
    Simulate(simulate::SimulateArgs),
    /// The energy model at one operating point.
    Energy(energy::EnergyArgs),
    /// An OpenStreetMap extract (`.osm.pbf` or `.osm`) as a road network: its drivable ways,
    /// largest component and merged chains, written as nodes and edges CSV files with a report.
    ImportOsm(import_osm::ImportOsmArgs),
    /// Print the default config, every field documented, ready to edit.
    Config {
        /// The experiment config of `dol reproduce` (world, experiment and training) instead of
        /// the world config of `dol simulate`.
        #[arg(long)]
        experiment: bool,
    },
}

/// The bundled default config, with a comment on every field.
const DEFAULT_CONFIG: &str = include_str!("../../../configs/default.toml");

/// The bundled default experiment config of `dol reproduce`, with a comment on every field.
const EXPERIMENT_CONFIG: &str = include_str!("../../../configs/reproduce.toml");

#[derive(Debug, Subcommand)]
enum ExampleCommand {
    /// Fig. 3: a predictor fitted by MSE against one trained through the smoothed greedy.
    Misalignment(example::MisalignmentArgs),
}

/// A better word than clap's for the mistakes a newcomer makes: `--out` given to a step command
/// (whose folder is `--data`).
fn parse() -> Cli {
    match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::{ContextKind, ContextValue, ErrorKind};
            let args: Vec<String> = std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect();
            let step = args
                .iter()
                .find(|a| ["generate", "fit", "train", "evaluate"].contains(&a.as_str()));
            let out = matches!(
                e.get(ContextKind::InvalidArg),
                Some(ContextValue::String(a)) if a.starts_with("--out")
            );
            if e.kind() == ErrorKind::UnknownArgument
                && out
                && let Some(step) = step
            {
                eprintln!(
                    "error: unexpected argument '--out': the step commands read and write a data folder, named by --data (`dol {step} --data FOLDER`)"
                );
                std::process::exit(2);
            }
            e.exit()
        }
    }
}

fn main() -> std::process::ExitCode {
    let cli = parse();
    runtime::set_verbosity(cli.quiet, cli.verbose);
    let result = match cli.command {
        Command::Bench(cmd) => bench::run(cmd),
        Command::Simulate(args) => simulate::run(&args),
        Command::Energy(args) => energy::run(&args),
        Command::ImportOsm(args) => import_osm::run(&args),
        Command::Config { experiment } => runtime::write_stdout(format_args!(
            "{}",
            if experiment {
                EXPERIMENT_CONFIG
            } else {
                DEFAULT_CONFIG
            }
        )),
        Command::Reproduce(args) => reproduce::run(&args),
        Command::Ablation(args) => ablation::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Generate(args) => generate::run(&args),
        Command::Fit(args) => fit::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Example(ExampleCommand::Misalignment(args)) => example::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            // The whole chain of causes, without a backtrace: the message names what is wrong.
            eprintln!("error: {}", dol_text::shorten_numbers(&format!("{err:#}")));
            std::process::ExitCode::FAILURE
        }
    }
}
