//! The loss curves of one run (the paper's Fig. 4): training and validation regret per epoch.

use anyhow::{Result, anyhow};
use dol_experiment::pipeline::TrainingRecord;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::frame::{
    Figure, Geometry, PALETTE, Rect, Ticks, count_label, frame, padded, real_label,
};
use super::legend::{Legend, Swatch, draw_legend, marker_of, swatch_of};

/// The loss curves of one run (the paper's Fig. 4): validation and training regret per epoch of
/// each trainer.
pub struct Curves<'a>(pub &'a dol_experiment::pipeline::CellResult);

impl Figure for Curves<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Geometry>
    where
        DB::ErrorType: 'static,
    {
        curves_on(root, self.0)
    }
}

fn curves_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &dol_experiment::pipeline::CellResult,
) -> Result<Geometry>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the curves: {e}");
    let title = format!(
        "decision loss per epoch ({}, seed {})",
        run.setting, run.seed
    );
    let (mut geometry, area, panel) = frame(root, &title, 270)?;
    // The paper's Fig. 4: the networks of its set-up (the structured rows' regret is of another
    // family, on another scale; their logs are in curves.csv).
    let training: Vec<&TrainingRecord> = run.training.iter().filter(|t| !t.landing).collect();
    // A warm-started run begins where two-stage's kept network is: its epoch e is drawn at
    // `starts_at + e`, joined to two-stage's validation point at `starts_at`.
    let epochs = training
        .iter()
        .map(|t| t.starts_at + t.log.len())
        .max()
        .unwrap_or(1)
        .max(2) as i32;
    let two_stage = training
        .iter()
        .find(|t| t.method == dol_learn::Method::TwoStage);
    let start_of = |t: &dol_learn::Method, at: usize| -> Option<(f64, f64)> {
        let ts = two_stage.filter(|_| *t != dol_learn::Method::TwoStage && at > 0)?;
        ts.log
            .iter()
            .find(|l| l.epoch == at)
            .map(|l| (at as f64, l.val_regret))
    };
    let ys = regret_range(&training);
    let y_step = (ys.end - ys.start) / 8.0;
    let (ys_lo, ys_hi) = (ys.start, ys.end);
    let (x_ticks, y_ticks) = (Ticks::new(), Ticks::new());
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..f64::from(epochs) + 0.5, ys)
        .map_err(err)?;
    // Whole epochs only: about ten labels, at a whole step.
    let every = (epochs as usize).div_ceil(10).max(1);
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("regret f(S*(w), w) − f(Ŝ, w)")
        .label_style(("sans-serif", 14))
        // No minor grid and no vertical lines from the axis (a tick per epoch would grey the
        // background): the labelled epochs get theirs below.
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.12))
        .disable_x_mesh()
        .x_labels(epochs as usize + 1)
        .x_label_formatter(&|v| {
            let l = count_label(*v);
            let keep = l
                .parse::<usize>()
                .is_ok_and(|e| e >= 1 && (e - 1) % every == 0);
            x_ticks.note(if keep { l } else { String::new() })
        })
        // A label about every tenth of the range (clustered's regret spans 0.1 to 2.5).
        .y_labels(20)
        .y_label_formatter(&|v| y_ticks.note(real_label(*v, y_step)))
        .draw()
        .map_err(err)?;
    chart
        .draw_series((1..=epochs).step_by(every).map(|e| {
            let x = f64::from(e);
            PathElement::new(
                vec![(x, ys_lo), (x, ys_hi)],
                BLACK.mix(0.12).stroke_width(1),
            )
        }))
        .map_err(err)?;
    let mut legend = Legend::default();
    let m = training.len() as f64;
    for (k, t) in training.iter().enumerate() {
        let start = start_of(&t.method, t.starts_at);
        let label = draw_method(&mut chart, (k, m), t, start).map_err(err)?;
        for (label, swatch) in label {
            legend.add_series(&mut geometry, label, swatch);
        }
    }
    geometry.add_plot(Rect::of(chart.plotting_area()), &x_ticks, &y_ticks);
    geometry.x_counts = true;
    draw_legend(&panel, &legend, &mut geometry)?;
    Ok(geometry)
}

/// The range of the regret axis: every finite training and validation regret, padded.
fn regret_range(training: &[&TrainingRecord]) -> std::ops::Range<f64> {
    let values: Vec<f64> = training
        .iter()
        .flat_map(|t| &t.log)
        .flat_map(|l| [l.train_regret, l.val_regret])
        .filter(|v| v.is_finite())
        .collect();
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() {
        padded(lo, hi, 1e-3)
    } else {
        0.0..1.0
    }
}

/// Draws method `k` of `m`: its validation regret (solid, marked, from `start` where it is
/// warm-started) and its training regret (dashed); returns its two legend entries.
fn draw_method<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    (k, m): (usize, f64),
    t: &TrainingRecord,
    start: Option<(f64, f64)>,
) -> Result<[(String, Swatch); 2], DrawingAreaErrorKind<DB::ErrorType>> {
    let (colour, log, name) = (PALETTE[k % PALETTE.len()], &t.log, t.method.label());
    // Methods that coincide (a warm start begins where two-stage is) stay apart: each is
    // offset a little along the epoch axis and has its own marker.
    let dx = (k as f64 - (m - 1.0) / 2.0) * 0.06;
    let at = t.starts_at as f64;
    let val: Vec<(f64, f64)> = log
        .iter()
        .map(|l| (at + l.epoch as f64 + dx, l.val_regret))
        .collect();
    chart.draw_series(LineSeries::new(
        start.into_iter().chain(val.iter().copied()),
        colour.stroke_width(2),
    ))?;
    chart.draw_series(val.iter().map(|&p| marker_of::<DB>(k, p, colour)))?;
    let dashed = colour.mix(0.85);
    chart.draw_series(DashedLineSeries::new(
        log.iter()
            .map(|l| (at + l.epoch as f64 + dx, l.train_regret)),
        8,
        4,
        dashed.stroke_width(2),
    ))?;
    Ok([
        (format!("{name} (validation)"), swatch_of(k, colour)),
        (format!("{name} (training)"), Swatch::Dashed(dashed, 2)),
    ])
}
