//! `dol train --method …`, step 3: one predictor trained on a data folder's training contexts,
//! kept by its validation decisions.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use clap::{Args, ValueEnum};
use dol_experiment::pipeline::{self, Prepared, Split, family_of};
use dol_learn::Method;
use dol_sim::World;

use crate::runtime::{detail, report_swap, stage};
use dol_experiment::store::data::{
    DataConfig, Shapes, landing_key, read_data_config, read_landing, read_model, read_prepared,
};
use dol_experiment::store::folder::DataFolder;
use dol_experiment::store::output::{write_atomic, write_csv};

/// The trainers, for the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// Decision-oriented learning (the paper).
    Dol,
    /// DOL with the simulator's value as Q.
    ModelFree,
    /// MSE on the weights.
    TwoStage,
    /// The perturbed Fenchel–Young loss.
    Pfyl,
    /// The SPO+ loss.
    SpoPlus,
    /// The landing model: per-UAV cross-entropy on the raw landings (a structured row).
    Landing,
    /// DOL on the landing family, started from the landing model (run `--method landing`
    /// first).
    LandingDol,
}

impl MethodArg {
    /// The trainer, and whether it trains a structured row (the landing model).
    fn method(self) -> (Method, bool) {
        match self {
            Self::Dol => (Method::Dol, false),
            Self::ModelFree => (Method::ModelFree, false),
            Self::TwoStage => (Method::TwoStage, false),
            Self::Pfyl => (Method::Pfyl, false),
            Self::SpoPlus => (Method::SpoPlus, false),
            Self::Landing => (Method::TwoStage, true),
            Self::LandingDol => (Method::Dol, true),
        }
    }
}

/// Arguments of `dol train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Data folder (from `dol generate` and `dol fit`).
    #[arg(long, default_value = "out/data")]
    data: PathBuf,
    /// Trainer.
    #[arg(long, value_enum)]
    method: MethodArg,
}

/// Runs `dol train`: [`pipeline::train_model`] on the saved training and validation contexts.
pub fn run(args: &TrainArgs) -> Result<()> {
    let folder = DataFolder::open(&args.data, "train")?;
    let (cfg, world) = read_data_config(&args.data)?;
    let family = family_of(&world)?;
    let shapes = Shapes::of(&cfg, &world);
    let train = read_prepared(&args.data, &world, &shapes, Split::Train)?;
    let val = read_prepared(&args.data, &world, &shapes, Split::Val)?;
    let (method, landing) = args.method.method();
    if landing {
        return train_landing_cmd(args, folder, &cfg, &world, &train, &val, method);
    }
    let warm = if cfg.config.train.warm_start && method.is_decision_focused() {
        let model = read_model(&args.data, Method::TwoStage, &shapes, family.n_params()).context(
            "`train.warm_start` starts from two-stage's network: run `dol train --method two-stage` first",
        )?;
        Some(model)
    } else {
        None
    };
    let data = pipeline::Splits {
        train: &train,
        val: &val,
    };
    let epochs = cfg.config.train.epochs;
    stage(format!(
        "train {}: {} training and {} validation contexts, up to {epochs} epochs",
        method.key(),
        train.len(),
        val.len()
    ));
    let trainer = pipeline::ModelTrainer {
        family: &family,
        n_g: cfg.n_g,
        config: &cfg.config,
        seed: cfg.seed,
        warm: warm.as_ref(),
    };
    let (model, log) = trainer.run(
        method,
        data,
        &mut |l| {
            detail(format!(
                "epoch {}/{epochs}: train regret {:.4}, validation regret {:.4}, validation value {:.3} ({:.1} s)",
                l.epoch, l.train_regret, l.val_regret, l.val_value, l.seconds
            ));
        },
    )?;
    let name = method.key();
    write_atomic(
        &folder.out().join(format!("model_{name}.json")),
        serde_json::to_string(&model)?.as_bytes(),
    )?;
    write_csv(&folder.out().join(format!("log_{name}.csv")), &log)?;
    report_swap(
        &args.data,
        &folder.finish(&[format!("model_{name}.json"), format!("log_{name}.csv")])?,
    );
    outln!(
        "trained {name}: {} epochs, kept epoch {}",
        log.len(),
        model.best_epoch
    );
    Ok(())
}

/// `dol train --method landing | landing-dol`: a structured row on the saved contexts.
fn train_landing_cmd(
    args: &TrainArgs,
    folder: DataFolder,
    cfg: &DataConfig,
    world: &World,
    train: &[Prepared],
    val: &[Prepared],
    method: Method,
) -> Result<()> {
    let plan = pipeline::CellPlan::new(&cfg.config, world, cfg.n_g, train)?;
    let setup = plan.structured(world, &cfg.config, cfg.seed);
    let data = pipeline::Splits { train, val };
    let epochs = cfg.config.train.epochs;
    let key = landing_key(method);
    stage(format!(
        "train {key}: {} training and {} validation contexts, up to {epochs} epochs, validation decisions by {}",
        train.len(),
        val.len(),
        plan.maximizer().label()
    ));
    let mut observe = |l: &dol_learn::EpochLog| {
        detail(format!(
            "epoch {}/{epochs}: train regret {:.4}, validation regret {:.4}, validation value {:.3} ({:.1} s)",
            l.epoch, l.train_regret, l.val_regret, l.val_value, l.seconds
        ));
    };
    let (model, record) = if method == Method::Dol {
        let start = read_landing(
            &args.data,
            Method::TwoStage,
            world.road().n_vertices(),
            plan.events(),
        )
        .context(
            "`--method landing-dol` starts from the landing model: run `dol train --method landing` first",
        )?;
        pipeline::train_landing_dol(&setup, data, &start, &mut observe)?
    } else {
        pipeline::train_landing(&setup, data, &mut observe)?
    };
    write_atomic(
        &folder.out().join(format!("model_{key}.json")),
        serde_json::to_string(&model)?.as_bytes(),
    )?;
    write_csv(&folder.out().join(format!("log_{key}.csv")), &record.log)?;
    report_swap(
        &args.data,
        &folder.finish(&[format!("model_{key}.json"), format!("log_{key}.csv")])?,
    );
    outln!(
        "trained {key}: {} epochs, kept epoch {}",
        record.log.len(),
        model.best_epoch
    );
    Ok(())
}
