//! Plots. Every figure is laid out the same way: a title fitted to the canvas (wrapped, then
//! shrunk), the data on the left, and the legend in a panel of its own on the right, so a legend
//! never covers data; count axes get integer ticks; ranges are fitted to the data. Each figure
//! reports where it put things ([`Geometry`](frame::Geometry)), which the tests check. Fonts are embedded (DejaVu
//! Sans), so plots render on a machine with no fonts installed.
//!
//! `frame.rs` holds the layout every figure shares and `legend.rs` its legend; `map.rs`,
//! `curves.rs`, `results.rs`, `sweep.rs` and `misalignment.rs` are one figure each; `glyphs.rs`
//! draws the PNGs' text (plotters drops each glyph's side bearing).

pub mod curves;
pub mod frame;
pub mod glyphs;
pub mod legend;
pub mod map;
pub mod misalignment;
pub mod results;
pub mod sweep;

pub use curves::Curves;
pub use frame::save_figure;
pub use map::MapData;
pub use results::{ResultPanel, ResultRow, Results};

#[cfg(test)]
pub(crate) mod tests {
    //! Every figure rendered on the paper's scenario and on a large one (2400 vertices, 500 tours,
    //! 100 UAVs): the legend never overlaps the data, the title fits the canvas, the tick labels
    //! are there and integer where the axis counts, every series has a legend entry.
    #![expect(
        clippy::unwrap_used,
        reason = "a test fails loudly on an unexpected error"
    )]

    use dol_sim::World;

    use super::*;
    use crate::plot::frame::{Figure, Geometry, Rect, render};

    /// Whether the two rectangles share any pixel.
    fn overlaps(a: &Rect, b: &Rect) -> bool {
        a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1
    }

    /// Whether `a` lies inside `b`.
    fn within(a: &Rect, b: &Rect) -> bool {
        a.x0 >= b.x0 && a.y0 >= b.y0 && a.x1 <= b.x1 && a.y1 <= b.y1
    }

    pub(crate) fn check(name: &str, g: &Geometry) {
        assert!(
            within(&g.title, &g.canvas),
            "{name}: title {:?} outside {:?}",
            g.title,
            g.canvas
        );
        assert!(!g.plots.is_empty(), "{name}: no plot");
        for p in &g.plots {
            assert!(
                !overlaps(&g.legend, p),
                "{name}: legend {:?} over the data {p:?}",
                g.legend
            );
            assert!(!overlaps(&g.title, p), "{name}: title over the data");
            assert!(within(p, &g.canvas), "{name}: plot outside the canvas");
        }
        for (k, ticks) in g.x_ticks.iter().enumerate() {
            assert!(
                ticks.iter().filter(|t| !t.is_empty()).count() >= 2,
                "{name}: x ticks {ticks:?} of plot {k}"
            );
            if g.x_counts {
                for t in ticks.iter().filter(|t| !t.is_empty()) {
                    assert!(
                        t.parse::<i64>().is_ok(),
                        "{name}: x tick `{t}` is not a whole number"
                    );
                }
            }
        }
        assert!(
            g.y_ticks
                .iter()
                .any(|t| t.iter().filter(|t| !t.is_empty()).count() >= 2),
            "{name}: y ticks"
        );
        for s in &g.series {
            assert!(
                g.legend_entries.contains(s),
                "{name}: series `{s}` missing from the legend"
            );
        }
    }

    pub(crate) fn render_png<F: Figure>(figure: &F) -> Geometry {
        let dir = tempfile::tempdir().unwrap();
        render(&dir.path().join("f.png"), figure).unwrap()
    }

    fn large_world() -> World {
        let mut c = dol_sim::WorldConfig::default();
        c.road.grid_size = 60;
        c.road.spacing_m = 500.0;
        c.road.removed_nodes = 1200;
        c.tours.n_candidates = 500;
        c.tours.min_stops = 3;
        c.tours.max_stops = 12;
        c.partition.n_parts = 100;
        c.uav.n_uavs = 100;
        c.recharge.n_ugvs = 10;
        World::new(&c).unwrap()
    }

    #[test]
    fn maps_are_legible_at_the_papers_scale_and_at_2400_vertices() {
        for (name, world) in [
            (
                "paper",
                World::new(&dol_sim::WorldConfig::default()).unwrap(),
            ),
            ("large", large_world()),
        ] {
            let ctx = dol_sim::Context::sample(
                &world,
                &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0),
            );
            let rollouts = dol_sim::simulate(&world, &ctx, 10, 0, 0).unwrap();
            let chosen: Vec<usize> = (0..world.config().recharge.n_ugvs).collect();
            let g = render_png(&MapData {
                world: &world,
                context: &ctx,
                rollouts: &rollouts,
                chosen: &chosen,
                title: format!(
                    "scenario 0 of a world of {} vertices and {} candidate tours: the chosen tours, the UAVs' circles and where they landed",
                    world.road().n_vertices(),
                    world.tours().len()
                ),
            });
            check(name, &g);
            assert_eq!(
                g.legend_entries
                    .iter()
                    .filter(|e| e.starts_with("chosen tour"))
                    .count(),
                chosen.len()
            );
        }
    }

    #[test]
    fn the_result_chart_marks_the_papers_numbers_beside_ours() {
        let panels = (0..3)
            .map(|s| ResultPanel {
                title: format!("setting {s}"),
                rows: (0..9)
                    .map(|i| ResultRow {
                        label: format!("row {i}"),
                        mean: 5.0 + i as f64 * 0.3 + s as f64,
                        ci95: if i == 4 { f64::NAN } else { 0.1 },
                        paper: (i < 2).then_some((5.5 + s as f64, 0.5)),
                        learned: i < 5,
                        full_strength: i >= 7,
                    })
                    .collect(),
            })
            .collect();
        let g = render_png(&Results {
            title: "the main result".into(),
            panels,
        });
        check("results", &g);
        assert_eq!(g.plots.len(), 3);
        assert_eq!(
            g.y_ticks[0].iter().filter(|t| !t.is_empty()).count(),
            9,
            "{:?}",
            g.y_ticks[0]
        );
        assert!(g.legend_entries.iter().any(|e| e.contains("paper")));
    }

    #[test]
    fn the_curves_have_whole_epochs_a_fitted_range_and_every_method() {
        use dol_experiment::pipeline::{CellResult, Evaluation, TrainingRecord};
        for epochs in [1usize, 5, 60] {
            let training = dol_learn::Method::ALL
                .iter()
                .map(|&method| TrainingRecord {
                    method,
                    log: (1..=epochs)
                        .map(|e| dol_learn::EpochLog {
                            epoch: e,
                            train_regret: 0.6 + 0.001 * e as f64,
                            val_regret: 0.9 - 0.002 * e as f64,
                            train_mse: 0.1,
                            val_mse: 0.1,
                            val_value: 8.0,
                            seconds: 0.1,
                        })
                        .collect(),
                    best_epoch: 1,
                    landing: false,
                    val_value_full: None,
                    val_value: 8.0,
                    // Warm starts begin at two-stage's kept epoch (its last here).
                    starts_at: if method.is_decision_focused() {
                        epochs
                    } else {
                        0
                    },
                })
                .collect();
            let cell = CellResult {
                setting: dol_experiment::config::Setting { n_a: 10, n_g: 3 },
                seed: 0,
                evaluation: Evaluation::default(),
                r2: Vec::new(),
                training,
                first_test_decision: Vec::new(),
            };
            let g = render_png(&Curves(&cell));
            check(&format!("curves, {epochs} epochs"), &g);
            assert_eq!(g.legend_entries.len(), 2 * dol_learn::Method::ALL.len());
            // The x axis reaches the warm-started runs' last epoch, drawn after two-stage's.
            let last = g.x_ticks[0]
                .iter()
                .filter_map(|t| t.parse::<usize>().ok())
                .max()
                .unwrap();
            assert!(
                last + (2 * epochs).div_ceil(10) > 2 * epochs,
                "{epochs}: last tick {last}"
            );
            // The y range is the data's, not from 0: no label below 0.5.
            assert!(
                g.y_ticks[0]
                    .iter()
                    .filter_map(|t| t.parse::<f64>().ok())
                    .all(|v| v > 0.5)
            );
        }
    }

    #[test]
    fn titles_too_long_for_one_line_are_wrapped_or_shrunk_to_fit() {
        let long = "a title far too long for any canvas because it goes on and on about the scenario, the seed, the setting and the method, and then once more about the scenario, the seed, the setting and the method".to_string();
        let world = World::new(&dol_sim::WorldConfig::default()).unwrap();
        let ctx = dol_sim::Context::sample(
            &world,
            &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1),
        );
        let rollouts = dol_sim::simulate(&world, &ctx, 5, 0, 0).unwrap();
        let g = render_png(&MapData {
            world: &world,
            context: &ctx,
            rollouts: &rollouts,
            chosen: &[0],
            title: long,
        });
        check("long title", &g);
        assert!(
            g.title.y1 - g.title.y0 > 30,
            "two lines expected: {:?}",
            g.title
        );
    }
}
