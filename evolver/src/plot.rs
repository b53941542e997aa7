//! `mav-evolve plot DIR`: the paper's Figs. 4-8 (and 10 for one-MAV teams) from DIR/summary.csv,
//! as PNG and SVG under DIR/plots/; Fig. 7 also shows DIR/evaluation.json (`mav-evolve evaluate
//! --save`) as the held-out success with its 95% interval. The font is DejaVu Sans, embedded (no
//! system font lookup).

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ga::Figures;
use crate::table::{self, SummaryRow};
use crate::EvolutionConfig;

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER_FONT: Once = Once::new();

pub(crate) fn register_font() {
    REGISTER_FONT.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// A figure's series: its figure of a generation.
type Series = fn(&Figures) -> f64;

struct Figure<'a> {
    file: &'a str,
    title: &'a str,
    y_label: &'a str,
    series: Vec<(&'a str, Series, RGBColor)>,
    /// A level drawn across the whole figure with its interval: (label, value, low, high).
    band: Option<(String, f64, f64, f64)>,
}

/// The part of `mav-evolve evaluate --save` output a figure draws (the file has more fields).
#[derive(Debug, serde::Deserialize)]
struct HeldOutBand {
    episodes: u64,
    first_seed: u64,
    success_rate: f64,
    ci95: [f64; 2],
}

/// RUN/evaluation.json, if the run has one: Fig. 7's held-out band, in percent.
fn held_out_band(dir: &Path) -> Result<Option<(String, f64, f64, f64)>> {
    let path = dir.join("evaluation.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = mavteam_core::read_text(&path)?;
    let e: HeldOutBand = serde_json::from_str(&text).with_context(|| format!("{}: expected the JSON of mav-evolve evaluate", path.display()))?;
    let label = format!("held out ({} episodes from seed {}, 95% CI)", e.episodes, e.first_seed);
    Ok(Some((label, 100.0 * e.success_rate, 100.0 * e.ci95[0], 100.0 * e.ci95[1])))
}

/// Where the legend hides the fewest points: the corner (or side middle) whose box, about a third of
/// the width and a fifth of the height, holds the fewest of them (lower right on ties).
fn legend_corner(data: &[Vec<(f64, f64)>], x_max: f64, y_lo: f64, y_hi: f64) -> SeriesLabelPosition {
    let candidates = [
        (SeriesLabelPosition::LowerRight, (0.65, 1.0), (0.0, 0.2)),
        (SeriesLabelPosition::MiddleRight, (0.65, 1.0), (0.4, 0.6)),
        (SeriesLabelPosition::UpperRight, (0.65, 1.0), (0.8, 1.0)),
        (SeriesLabelPosition::LowerLeft, (0.0, 0.35), (0.0, 0.2)),
        (SeriesLabelPosition::MiddleLeft, (0.0, 0.35), (0.4, 0.6)),
        (SeriesLabelPosition::UpperLeft, (0.0, 0.35), (0.8, 1.0)),
    ];
    let hidden = |(x0, x1): (f64, f64), (y0, y1): (f64, f64)| {
        let inside = |&(x, y): &(f64, f64)| {
            let (u, v) = (x / x_max, (y - y_lo) / (y_hi - y_lo));
            (x0..=x1).contains(&u) && (y0..=y1).contains(&v)
        };
        data.iter().flatten().filter(|p| inside(p)).count()
    };
    let mut best = (usize::MAX, SeriesLabelPosition::LowerRight);
    for (position, xs, ys) in candidates {
        let n = hidden(xs, ys);
        if n < best.0 {
            best = (n, position);
        }
    }
    best.1
}

fn draw<DB: DrawingBackend>(area: DrawingArea<DB, Shift>, fig: &Figure, data: &[Vec<(f64, f64)>]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let x_max = data.iter().flatten().map(|p| p.0).fold(1.0, f64::max);
    let (mut y_min, mut y_max) = data.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    if let Some((_, _, lo, hi)) = &fig.band {
        (y_min, y_max) = (y_min.min(*lo), y_max.max(*hi));
    }
    // A flat (or NaN-free empty) series still needs a non-empty range.
    if y_max.partial_cmp(&y_min) != Some(std::cmp::Ordering::Greater) {
        y_min -= 1.0;
        y_max += 1.0;
    }
    let pad = (y_max - y_min) * 0.05;
    let mut chart = ChartBuilder::on(&area)
        .caption(fig.title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..x_max, (y_min - pad)..(y_max + pad))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    chart.configure_mesh().x_desc("generation").y_desc(fig.y_label).label_style(("sans-serif", 15)).draw().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    for ((label, _, colour), points) in fig.series.iter().zip(data) {
        let colour = *colour;
        chart
            .draw_series(LineSeries::new(points.iter().copied(), colour.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    // Over the series: the held-out level is what the figure is read for.
    if let Some((label, value, lo, hi)) = &fig.band {
        let green = RGBColor(44, 160, 44);
        chart.draw_series(std::iter::once(Rectangle::new([(0.0, *lo), (x_max, *hi)], green.mix(0.2).filled()))).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        chart
            .draw_series(DashedLineSeries::new([(0.0, *value), (x_max, *value)], 8, 5, green.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .label(format!("{label}: {value:.1}% [{lo:.1}, {hi:.1}]"))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], green.mix(0.4).filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(legend_corner(data, x_max, y_min - pad, y_max + pad))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    area.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok(())
}

/// Write every figure for the run in `dir`; returns the files written.
pub fn plot_run(dir: &Path) -> Result<Vec<PathBuf>> {
    register_font();
    let summary: Vec<SummaryRow> = table::read(&dir.join("summary.csv"))?;
    // The run's config, where it has one (a summary copied alone is plotted without Fig. 10).
    let team_size =
        fs::read_to_string(dir.join("config.json")).ok().and_then(|t| serde_json::from_str::<EvolutionConfig>(&t).ok()).map(|c| c.scenario.team_size);
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let green = RGBColor(44, 160, 44);
    let red = RGBColor(214, 39, 40);
    let purple = RGBColor(148, 103, 189);
    let grey = RGBColor(127, 127, 127);
    let mut figures = vec![
        Figure {
            file: "fig4_fitness",
            title: "Fig. 4: fitness",
            y_label: "fitness (-alpha + beta)",
            series: vec![("mean", |f| f.fitness_mean, blue), ("max", |f| f.fitness_max, orange)],
            band: None,
        },
        Figure {
            file: "fig5_distance",
            title: "Fig. 5: distance of the closest detonation",
            y_label: "alpha (GU)",
            series: vec![("population mean", |f| f.distance_mean, blue), ("best team", |f| f.distance_min, orange)],
            band: None,
        },
        Figure {
            file: "fig6_energy",
            title: "Fig. 6: energy retained by the closest detonating MAV",
            y_label: "beta (FU)",
            series: vec![("population mean", |f| f.energy_mean, blue)],
            band: None,
        },
        Figure {
            file: "fig7_success",
            title: "Fig. 7: tests concluded successfully",
            y_label: "success (%)",
            series: vec![("population mean", |f| f.success_pct_mean, blue), ("best team", |f| f.success_pct_best, orange)],
            band: held_out_band(dir)?,
        },
        Figure {
            file: "fig8_causes",
            title: "Fig. 8: end-test condition of the average team",
            y_label: "MAVs per test",
            series: vec![
                ("detonated", |f| f.detonated, blue),
                ("exited", |f| f.exited, orange),
                ("out of energy", |f| f.out_of_energy, green),
                ("collided", |f| f.collided, red),
                ("survived", |f| f.survived, purple),
            ],
            band: None,
        },
    ];
    // Crashes exist only in worlds with buildings: drawn where any happened.
    if summary.iter().any(|r| r.figures.crashed != 0.0) {
        if let Some(fig8) = figures.iter_mut().find(|f| f.file == "fig8_causes") {
            fig8.series.insert(4, ("crashed", |f| f.crashed, RGBColor(140, 86, 75)));
        }
    }
    if team_size == Some(1) {
        figures.push(Figure {
            file: "fig10_single_mav_success",
            title: "Fig. 10: success of one-MAV teams",
            y_label: "success (%)",
            series: vec![("population mean", |f| f.success_pct_mean, blue), ("best team", |f| f.success_pct_best, grey)],
            band: None,
        });
    }
    let out = dir.join("plots");
    fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    for fig in &figures {
        let data: Vec<Vec<(f64, f64)>> = fig.series.iter().map(|(_, of, _)| summary.iter().map(|r| (r.generation as f64, of(&r.figures))).collect()).collect();
        let png = out.join(format!("{}.png", fig.file));
        draw(BitMapBackend::new(&png, (960, 600)).into_drawing_area(), fig, &data).with_context(|| format!("drawing {}", png.display()))?;
        let svg = out.join(format!("{}.svg", fig.file));
        draw(SVGBackend::new(&svg, (960, 600)).into_drawing_area(), fig, &data).with_context(|| format!("drawing {}", svg.display()))?;
        written.push(png);
        written.push(svg);
    }
    Ok(written)
}
