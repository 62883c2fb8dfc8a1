//! `dol fit`, step 2: the fitted true weights of every context of a data folder.

use std::fmt::Write as _;

use anyhow::Result;
use dol_experiment::pipeline::{Split, family_of, fit_all};
use dol_experiment::stats::mean_sd;
use ndarray::{Array1, Array2};

use crate::args::DataArgs;
use crate::runtime::{report_swap, stage};
use dol_experiment::store::data::{Shapes, read_data_config, read_evaluated, save};
use dol_experiment::store::folder::DataFolder;

/// Runs `dol fit`: [`fit_all`] on every split's saved selections and values.
pub fn run(args: &DataArgs) -> Result<()> {
    let folder = DataFolder::open(&args.data, "fit")?;
    let (cfg, world) = read_data_config(&args.data)?;
    let shapes = Shapes::of(&cfg, &world);
    let mut written = Vec::new();
    let family = family_of(&world)?;
    let mut summary = String::new();
    for split in Split::ALL {
        let name = split.name();
        let evaluated = read_evaluated(&args.data, split, &shapes)?;
        stage(format!("fit {name}: {} contexts", evaluated.len()));
        let fits = fit_all(
            &family,
            &evaluated.iter().collect::<Vec<_>>(),
            cfg.config.experiment.ridge,
        )?;
        let (n, d) = (fits.len(), family.n_params());
        let w = Array2::from_shape_fn((n, d), |(i, j)| fits[i].w[j]);
        let r2 = Array1::from_iter(fits.iter().map(|x| x.r2));
        save(folder.out(), &format!("{name}_w.npy"), &w, &mut written)?;
        save(folder.out(), &format!("{name}_r2.npy"), &r2, &mut written)?;
        let (m, sd) = mean_sd(&r2.to_vec());
        let _ = writeln!(summary, "{name}: {n} fits, R² {m:.3} ± {sd:.3}");
    }
    report_swap(&args.data, &folder.finish(&written)?);
    out!("{summary}");
    Ok(())
}
