//! `mav-evolve episode --plot FILE.png|svg`: one episode drawn as a top view (X-Y) and a side view
//! (X-Z) of the arena, each to scale (as many pixels per GU along both axes): buildings, the target's path and success radius, each MAV's track
//! in its own colour from its start (a dot) to where its test ended, the end marked by its cause.

use std::path::Path;

use anyhow::{bail, Context, Result};
use glam::DVec3;
use mavteam_core::episode::StepObserver;
use mavteam_core::{Cause, Command, World};
use plotters::coord::Shift;
use plotters::prelude::*;

/// What an episode leaves to draw: every MAV's positions while it flew (its end included), the
/// target's true centre per step.
#[derive(Debug, Default)]
pub struct Tracks {
    pub paths: Vec<Vec<DVec3>>,
    pub ends: Vec<Option<(Cause, u32)>>,
    pub target: Vec<DVec3>,
}

impl StepObserver for Tracks {
    fn observe(&mut self, world: &World, _commands: Option<&[Command]>) {
        let n = world.mavs.len();
        self.paths.resize(n, Vec::new());
        self.ends.resize(n, None);
        for (i, m) in world.mavs.iter().enumerate() {
            if self.ends[i].is_some() {
                continue;
            }
            self.paths[i].push(m.position);
            if let Some(cause) = m.cause {
                self.ends[i] = Some((cause, m.steps));
            }
        }
        if self.target.last() != Some(&world.target()) {
            self.target.push(world.target());
        }
    }
}

/// Track colours, one per MAV (repeating past ten).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
    RGBColor(140, 86, 75),
    RGBColor(0, 0, 128),
];
const TARGET: RGBColor = RGBColor(214, 39, 40);

/// Which of the two views: the coordinates of a point on its page.
#[derive(Clone, Copy)]
enum View {
    Top,
    Side,
}

impl View {
    fn of(self, p: DVec3) -> (f64, f64) {
        match self {
            View::Top => (p.x, p.y),
            View::Side => (p.x, p.z),
        }
    }
}

/// A circle of `radius` GU around `c` in view coordinates (drawn in data units, so to scale).
fn ring(c: (f64, f64), radius: f64) -> Vec<(f64, f64)> {
    (0..=48).map(|k| k as f64 / 48.0 * std::f64::consts::TAU).map(|a| (c.0 + radius * a.cos(), c.1 + radius * a.sin())).collect()
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("{e:?}")
}

fn draw_view<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, world: &World, tracks: &Tracks, view: View) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let s = &world.settings;
    let (width, height, title, y_desc) = match view {
        View::Top => (s.arena_x_gu, s.arena_y_gu, "top view", "y (GU)"),
        View::Side => (s.arena_x_gu, s.arena_z_gu, "side view (from -y)", "z (GU)"),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..width, 0.0..height)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (GU)")
        .y_desc(y_desc)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    // Buildings: footprints from above; from the side, each one's X extent and height (lighter, as
    // they overlap along Y).
    let (fill, edge) = (RGBColor(200, 200, 200), RGBColor(110, 110, 110));
    for b in world.settings.world.map().buildings() {
        let (lo, hi) = (b.min(), [b.centre[0] + b.size[0] / 2.0, b.centre[1] + b.size[1] / 2.0, b.size[2]]);
        let corners = match view {
            View::Top => [(lo[0], lo[1]), (hi[0], hi[1])],
            View::Side => [(lo[0], 0.0), (hi[0], hi[2])],
        };
        let alpha = if matches!(view, View::Side) { 0.35 } else { 1.0 };
        chart.draw_series(std::iter::once(Rectangle::new(corners, fill.mix(alpha).filled()))).map_err(err)?;
        chart.draw_series(std::iter::once(Rectangle::new(corners, edge.stroke_width(1)))).map_err(err)?;
    }
    // The target: its path (it moves with escaping and cooperative targets), its success radius
    // where it ended.
    let target: Vec<(f64, f64)> = tracks.target.iter().map(|&p| view.of(p)).collect();
    if target.len() > 1 {
        chart.draw_series(LineSeries::new(target.iter().copied(), TARGET.stroke_width(2))).map_err(err)?;
        chart.draw_series(std::iter::once(Circle::new(target[0], 3, TARGET.filled()))).map_err(err)?;
    }
    if let Some(&last) = target.last() {
        chart.draw_series(std::iter::once(Polygon::new(ring(last, s.success_radius_gu), TARGET.mix(0.25).filled()))).map_err(err)?;
        chart.draw_series(std::iter::once(Cross::new(last, 5, TARGET.stroke_width(2)))).map_err(err)?;
    }
    for (i, path) in tracks.paths.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let points: Vec<(f64, f64)> = path.iter().map(|&p| view.of(p)).collect();
        let Some((&start, &end)) = points.first().zip(points.last()) else { continue };
        chart.draw_series(LineSeries::new(points, colour.stroke_width(2))).map_err(err)?;
        chart.draw_series(std::iter::once(Circle::new(start, 4, colour.filled()))).map_err(err)?;
        let black = BLACK.stroke_width(2);
        match tracks.ends[i].map(|e| e.0) {
            Some(Cause::Detonated) => {
                chart.draw_series(std::iter::once(PathElement::new(ring(end, s.success_radius_gu), colour.stroke_width(2)))).map_err(err)?;
            }
            Some(Cause::Exited) => {
                chart.draw_series(std::iter::once(Cross::new(end, 6, black))).map_err(err)?;
            }
            Some(Cause::Crashed) => {
                chart.draw_series(std::iter::once(TriangleMarker::new(end, 7, BLACK.filled()))).map_err(err)?;
            }
            Some(Cause::Collided) => {
                chart.draw_series(std::iter::once(EmptyElement::at(end) + Rectangle::new([(-5, -5), (5, 5)], BLACK.filled()))).map_err(err)?;
            }
            Some(Cause::OutOfEnergy) | Some(Cause::Survived) | None => {
                chart.draw_series(std::iter::once(Circle::new(end, 5, black))).map_err(err)?;
            }
        }
    }
    Ok(())
}

/// Pixels around a view's plot area: margins, caption and axis labels (see [`draw_view`]).
const VIEW_EXTRA_W: f64 = 2.0 * 10.0 + 52.0;
const VIEW_EXTRA_H: f64 = 2.0 * 10.0 + 28.0 + 36.0;
/// Pixels of the page's title and of the key under the views.
const TITLE_H: f64 = 32.0;
const KEY_H: u32 = 48;
const PAGE_W: f64 = 1500.0;

/// The page's size and where it splits, so that each view has as many pixels per GU along both of
/// its axes (the arena to scale).
fn layout(world: &World) -> ((u32, u32), u32) {
    let s = &world.settings;
    let (top_ratio, side_ratio) = (s.arena_x_gu / s.arena_y_gu, s.arena_x_gu / s.arena_z_gu);
    let plot_h = (PAGE_W - 2.0 * VIEW_EXTRA_W) / (top_ratio + side_ratio);
    let split = plot_h * top_ratio + VIEW_EXTRA_W;
    ((PAGE_W as u32, (plot_h + VIEW_EXTRA_H + TITLE_H) as u32 + KEY_H), split as u32)
}

/// Under the views: each MAV's colour and how its test ended, then what the marks mean.
fn draw_key<DB: DrawingBackend>(key: &DrawingArea<DB, Shift>, tracks: &Tracks) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let style = ("sans-serif", 13).into_font();
    let mut x = 12;
    for (i, end) in tracks.ends.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let label = match end {
            Some((cause, step)) => format!("mav_{i}: {} at step {step}", cause.as_str().replace('_', " ")),
            None => format!("mav_{i}"),
        };
        key.draw(&PathElement::new(vec![(x, 10), (x + 20, 10)], colour.stroke_width(3))).map_err(err)?;
        key.draw_text(&label, &style.color(&BLACK), (x + 26, 3)).map_err(err)?;
        x += 40 + 7 * label.len() as i32;
    }
    key.draw_text(
        "dot: start   ring: detonation (success radius)   x: exit   triangle: crash into a building   square: collision   circle: out of energy or survived   red: the target (its path and success radius)",
        &style.color(&BLACK),
        (12, 26),
    )
    .map_err(err)
}

fn draw<DB: DrawingBackend>(area: DrawingArea<DB, Shift>, world: &World, tracks: &Tracks, title: &str, split: u32) -> Result<()>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE).map_err(err)?;
    let area = area.titled(title, ("sans-serif", 20)).map_err(err)?;
    let (body, key) = area.split_vertically(area.dim_in_pixel().1 - KEY_H);
    let (left, right) = body.split_horizontally(split);
    draw_view(&left, world, tracks, View::Top)?;
    draw_view(&right, world, tracks, View::Side)?;
    draw_key(&key, tracks)?;
    area.present().map_err(err)
}

/// Is `path` a picture we can write (.png or .svg)? Checked before the episode is flown.
pub fn check_path(path: &Path) -> Result<bool> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("png") => Ok(true),
        Some("svg") => Ok(false),
        _ => bail!("--plot {}: expected a file ending in .png or .svg", path.display()),
    }
}

/// Draw `world` (ended) with its `tracks` to `path`, PNG or SVG by the file's extension.
pub fn plot_episode(world: &World, tracks: &Tracks, genome: &str, path: &Path) -> Result<()> {
    crate::plot::register_font();
    let o = world.outcome();
    let verdict = if o.success { format!("hit ({} of {} needed)", o.hits, world.settings.target.hits_required()) } else { "missed".to_string() };
    let title = format!("{genome}, seed {}: {verdict}, {} steps, world {}", o.seed, o.steps, world.settings.world.map().origin());
    let (size, split) = layout(world);
    if check_path(path)? {
        draw(BitMapBackend::new(path, size).into_drawing_area(), world, tracks, &title, split)
    } else {
        draw(SVGBackend::new(path, size).into_drawing_area(), world, tracks, &title, split)
    }
    .with_context(|| format!("drawing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavteam_core::{run_episode, GenomeFile, ScenarioSettings};

    /// The tracks are the episode's: each MAV's path runs from its start to where its test ended,
    /// with the cause and step the outcome reports; the target's path starts at its first centre.
    #[test]
    fn tracks_follow_the_episode() {
        let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let settings = mavteam_core::load_settings(&repo.join("params/evolution-escaping.yaml")).unwrap();
        let network = GenomeFile::load(&repo.join("params/genomes/escaping.genome.json")).unwrap().network();
        let mut tracks = Tracks::default();
        let start = mavteam_core::World::from_seed(&settings, 1_000_002);
        let world = run_episode(&settings, &network, 1_000_002, Some(&mut tracks));
        let outcome = world.outcome();
        for (i, m) in outcome.mavs.iter().enumerate() {
            assert_eq!(tracks.paths[i][0], start.mavs[i].position);
            assert_eq!(tracks.paths[i].last().unwrap().to_array(), m.position);
            let (cause, step) = tracks.ends[i].unwrap();
            assert_eq!((Some(cause), step), (m.cause, m.steps), "mav {i}");
            assert_eq!(tracks.paths[i].len() as u32, m.steps + 1, "a position per step, the start included");
        }
        assert_eq!(tracks.target[0], start.target());
        assert_eq!(tracks.target.last().unwrap().to_array(), outcome.target);
        assert!(tracks.target.len() > 1, "the escaping target moved");
    }

    /// Each view gets as many pixels per GU along both axes, for any arena shape.
    #[test]
    fn both_views_are_to_scale() {
        for (x, y, z) in [(1000.0, 750.0, 600.0), (500.0, 500.0, 500.0), (2000.0, 400.0, 300.0)] {
            let settings = ScenarioSettings { arena_x_gu: x, arena_y_gu: y, arena_z_gu: z, ..Default::default() };
            let world = World::from_seed(&settings, 1);
            let ((w, h), split) = layout(&world);
            let plot_h = h as f64 - KEY_H as f64 - TITLE_H - VIEW_EXTRA_H;
            let top = (split as f64 - VIEW_EXTRA_W) / x;
            let side = (w as f64 - split as f64 - VIEW_EXTRA_W) / x;
            for (view, along_x, along_up) in [("top", top, plot_h / y), ("side", side, plot_h / z)] {
                assert!((along_x / along_up - 1.0).abs() < 0.01, "{x}x{y}x{z}, {view}: {along_x} vs {along_up} px/GU");
            }
        }
    }
}
