//! `mmevo replay`: pictures of behaviour. One episode of a genome (the same network in all four
//! slots) is played with a trace, then drawn:
//!
//! - `.html`: one self-contained page (the trace JSON embedded, plain JavaScript and a canvas, no
//!   network access) that plays the episode: the arena, every agent with its heading, the bat,
//!   health bars, hits and deaths marked, each monster coloured by the mode driving it,
//!   play/pause/step and a time slider. `?t=N` opens it at step N, `?play=1` plays at once and
//!   `&speed=max` as fast as the browser can; `window.mmevoDone` becomes true at the end.
//! - `.png` / `.svg`: every agent's trajectory in one image.
//! - `.gif`: an animation.

use crate::config::RunConfig;
use crate::figures::{FONT, Figure, encode_png, pe, register_fonts};
use crate::genome::Genome;
use crate::load::{UserError, write_atomic};
use mmevo_systems::{BattleConfig, EpisodeSpec, N_INPUTS, Task, Trace, run_batch};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Colours of the four monster slots (outlines and trajectories).
pub const SLOT_COLOURS: [RGBColor; 4] = [
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
];

/// Colours of output modes 0, 1, ... (monster fill).
pub const MODE_COLOURS: [RGBColor; 6] = [
    RGBColor(86, 180, 233),
    RGBColor(240, 100, 40),
    RGBColor(120, 200, 80),
    RGBColor(150, 90, 200),
    RGBColor(240, 210, 50),
    RGBColor(120, 120, 120),
];

const OPPONENT: RGBColor = RGBColor(60, 60, 60);
const BAT: RGBColor = RGBColor(150, 90, 30);
const HIT: RGBColor = RGBColor(220, 30, 30);
const CONTACT: RGBColor = RGBColor(255, 140, 0);

fn slot_colour(s: usize) -> RGBColor {
    SLOT_COLOURS[s % 4]
}

fn mode_colour(m: usize) -> RGBColor {
    MODE_COLOURS[m % MODE_COLOURS.len()]
}

/// The genome to replay and the task configuration to play it in.
#[derive(Clone, Debug)]
pub struct ReplaySource {
    pub genome: Genome,
    pub battle: BattleConfig,
    /// Where the genome came from, for titles.
    pub label: String,
    /// The task the genome is played in when none is asked for: with `--run`, the task of the
    /// chosen objective (the run's first task for objectives of no task, like diversity);
    /// otherwise Fight.
    pub task: Task,
}

/// Finds the genome: a genome file, or a run folder's `best_<objective>.ron` (default: the
/// run's first objective), played with that run's task configuration.
pub fn resolve(
    genome: Option<&Path>,
    run: Option<&Path>,
    objective: Option<&str>,
) -> Result<ReplaySource, UserError> {
    match (genome, run) {
        (Some(path), None) => {
            if objective.is_some() {
                return Err(UserError(
                    "--objective picks a run's best genome: use it with --run DIR".into(),
                ));
            }
            Ok(ReplaySource {
                genome: crate::genome_loader::load_genome(path)?,
                battle: BattleConfig::default(),
                label: path.display().to_string(),
                task: Task::Fight,
            })
        }
        (None, Some(dir)) => {
            let cfg_path = dir.join(crate::run::CONFIG_FILE);
            if !cfg_path.exists() {
                return Err(UserError::in_file(
                    dir,
                    "is not a run folder (it has no config.ron)",
                ));
            }
            let cfg = RunConfig::load(&cfg_path)?;
            let names = cfg.objective_names();
            let name = match objective {
                Some(o) if names.iter().any(|n| n == o) => o.to_string(),
                Some(o) => {
                    return Err(UserError(format!(
                        "--objective {o}: the run's objectives are {}",
                        names.join(", ")
                    )));
                }
                None => names[0].clone(),
            };
            let task = cfg
                .tasks
                .iter()
                .copied()
                .find(|t| t.objectives(&cfg.battle).iter().any(|o| o.name == name))
                .unwrap_or(cfg.tasks[0]);
            let path = dir.join(format!("best_{name}.ron"));
            if !path.exists() {
                return Err(UserError::in_file(
                    &path,
                    "not found: the run has not finished (best genomes are written at its end)",
                ));
            }
            Ok(ReplaySource {
                task,
                genome: crate::genome_loader::load_genome(&path)?,
                battle: cfg.battle.clone(),
                label: format!(
                    "{}{} best {name}",
                    if cfg.name.is_empty() {
                        String::new()
                    } else {
                        format!("{}: ", cfg.name)
                    },
                    dir.display()
                ),
            })
        }
        _ => Err(UserError(
            "give either --genome FILE or --run DIR".to_string(),
        )),
    }
}

/// Plays one traced episode of the genome in all four slots.
pub fn play(src: &ReplaySource, task: Task, level: f32, seed: u64) -> Result<Trace, UserError> {
    mmevo_systems::check_level_speed(level)
        .map_err(|e| UserError(format!("--level: {}", e.message)))?;
    let net = src
        .genome
        .to_desc()
        .compile(N_INPUTS)
        .map_err(|e| UserError(format!("{}: {e}", src.label)))?;
    let spec = EpisodeSpec {
        task,
        level_speed: level,
        networks: [0; 4],
        seed,
        trace: true,
    };
    let (mut outs, _) = run_batch(&src.battle, Arc::new(vec![net]), &[spec], false)
        .map_err(|e| UserError(e.to_string()))?;
    outs.pop()
        .and_then(|o| o.trace)
        .ok_or_else(|| UserError("the episode produced no trace".into()))
}

/// The output formats, by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Html,
    Png,
    Svg,
    Gif,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format, UserError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "html" | "htm" => Ok(Format::Html),
            "png" => Ok(Format::Png),
            "svg" => Ok(Format::Svg),
            "gif" => Ok(Format::Gif),
            _ => Err(UserError(format!(
                "--out {}: the file name must end in .html, .png, .svg or .gif",
                path.display()
            ))),
        }
    }
}

/// A trace's objectives as `name value, name value, ...`.
pub fn objectives_text(trace: &Trace) -> String {
    let objs: Vec<String> = trace
        .objectives
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    objs.join(", ")
}

/// A title line for a trace.
pub fn caption(trace: &Trace, label: &str) -> String {
    format!(
        "{label} | {} speed {} seed {} | {} steps, end {} | {}",
        trace.task,
        trace.level_speed,
        trace.seed,
        trace.steps_run,
        trace.end,
        objectives_text(trace)
    )
}

/// Writes the trace as `out`'s format.
pub fn write(
    trace: &Trace,
    battle: &BattleConfig,
    label: &str,
    out: &Path,
) -> Result<Format, UserError> {
    let format = Format::of(out)?;
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| UserError::in_file(dir, format!("cannot create the folder: {e}")))?;
    }
    let bytes = match format {
        Format::Html => html(trace, battle, label).into_bytes(),
        Format::Svg => crate::figures::draw_svg(&TrajectoryFigure::new(trace, battle, label))
            .map_err(|e| UserError::in_file(out, format!("cannot draw: {e}")))?
            .into_bytes(),
        Format::Png => {
            let fig = TrajectoryFigure::new(trace, battle, label);
            let (w, h) = fig.size();
            let rgb = crate::figures::draw_rgb(&fig)
                .map_err(|e| UserError::in_file(out, format!("cannot draw: {e}")))?;
            encode_png(w, h, &rgb).map_err(|e| UserError::in_file(out, e))?
        }
        Format::Gif => gif(trace, battle, label, &GifOptions::default())
            .map_err(|e| UserError::in_file(out, format!("cannot draw: {e}")))?,
    };
    write_atomic(out, &bytes).map_err(|e| UserError::in_file(out, format!("cannot write: {e}")))?;
    Ok(format)
}

// ---------------------------------------------------------------------------------------------
// Geometry shared by the pictures

/// The world rectangle every picture shows: all positions of the episode, padded by the bat.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

impl Bounds {
    pub fn of(trace: &Trace, battle: &BattleConfig) -> Bounds {
        let (mut x0, mut x1, mut y0, mut y1) = (0f64, 0f64, 0f64, 0f64);
        for f in &trace.frames {
            let pts = std::iter::once((f.opponent.x, f.opponent.y))
                .chain(f.monsters.iter().map(|m| (m.x, m.y)));
            for (x, y) in pts {
                if x.is_finite() && y.is_finite() {
                    x0 = x0.min(x as f64);
                    x1 = x1.max(x as f64);
                    y0 = y0.min(y as f64);
                    y1 = y1.max(y as f64);
                }
            }
        }
        let pad = (battle.radius + battle.bat_length) as f64 + 5.0;
        Bounds {
            x0: x0 - pad,
            x1: x1 + pad,
            y0: y0 - pad,
            y1: y1 + pad,
        }
    }

    /// Grows the shorter side so that width / height = `aspect`.
    pub fn with_aspect(self, aspect: f64) -> Bounds {
        let (w, h) = (self.x1 - self.x0, self.y1 - self.y0);
        let (cx, cy) = ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0);
        let (w, h) = if w / h > aspect {
            (w, w / aspect)
        } else {
            (h * aspect, h)
        };
        Bounds {
            x0: cx - w / 2.0,
            x1: cx + w / 2.0,
            y0: cy - h / 2.0,
            y1: cy + h / 2.0,
        }
    }
}

/// Bat angle of swing phase `k` relative to the heading (battle.md, "The bat").
fn bat_angle(battle: &BattleConfig, k: u8) -> f64 {
    battle.bat_angle(k) as f64
}

/// Frames after which agents jump back to their start (a respawn happened in that step).
fn respawn_breaks(trace: &Trace) -> HashSet<usize> {
    trace
        .frames
        .iter()
        .enumerate()
        .filter(|(_, f)| f.events.iter().any(|e| e.kind == "respawn"))
        .map(|(i, _)| i)
        .collect()
}

/// Splits a path into pieces at the respawn jumps.
fn split_path(points: &[(usize, (f64, f64))], breaks: &HashSet<usize>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    let mut last: Option<usize> = None;
    for &(i, p) in points {
        if let Some(l) = last
            && (l + 1 != i || breaks.contains(&l))
        {
            out.push(Vec::new());
        }
        out.last_mut().expect("non-empty").push(p);
        last = Some(i);
    }
    out.retain(|p| !p.is_empty());
    out
}

// ---------------------------------------------------------------------------------------------
// Trajectory image

/// Every agent's trajectory in one image.
pub struct TrajectoryFigure<'a> {
    pub trace: &'a Trace,
    pub battle: &'a BattleConfig,
    pub label: String,
}

impl<'a> TrajectoryFigure<'a> {
    pub fn new(trace: &'a Trace, battle: &'a BattleConfig, label: &str) -> Self {
        TrajectoryFigure {
            trace,
            battle,
            label: label.to_string(),
        }
    }
}

impl Figure for TrajectoryFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let t = self.trace;
        root.fill(&WHITE).map_err(pe)?;
        let (top, rest) = root.split_vertically(56);
        top.draw(&Text::new(
            format!(
                "{}: {} at speed {}, seed {}",
                self.label, t.task, t.level_speed, t.seed
            ),
            (12, 6),
            (FONT, 17).into_font().style(FontStyle::Bold),
        ))
        .map_err(pe)?;
        let objs: Vec<String> = t
            .objectives
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        top.draw(&Text::new(
            format!(
                "{} steps (end: {}); {}",
                t.steps_run,
                t.end,
                objs.join(", ")
            ),
            (12, 30),
            (FONT, 14),
        ))
        .map_err(pe)?;
        let (w, h) = rest.dim_in_pixel();
        let (yl, xl, margin) = (50u32, 36u32, 12u32);
        let plot_w = w.saturating_sub(yl + 2 * margin + 170).max(10) as f64;
        let plot_h = h.saturating_sub(xl + 2 * margin).max(10) as f64;
        let b = Bounds::of(t, self.battle).with_aspect(plot_w / plot_h);
        let (chart_area, legend_area) = rest.split_horizontally(w.saturating_sub(170));
        let mut chart = ChartBuilder::on(&chart_area)
            .margin(margin)
            .x_label_area_size(xl)
            .y_label_area_size(yl)
            .build_cartesian_2d(b.x0..b.x1, b.y0..b.y1)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(215, 215, 215))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_desc("x")
            .y_desc("y")
            .label_style((FONT, 12))
            .draw()
            .map_err(pe)?;
        let breaks = respawn_breaks(t);
        let r_px = {
            let (px0, _) = chart.backend_coord(&(0.0, 0.0));
            let (px1, _) = chart.backend_coord(&(self.battle.radius as f64, 0.0));
            (px1 - px0).abs().max(2)
        };
        // The opponent.
        let opp: Vec<(usize, (f64, f64))> = t
            .frames
            .iter()
            .enumerate()
            .map(|(i, f)| (i, (f.opponent.x as f64, f.opponent.y as f64)))
            .collect();
        for piece in split_path(&opp, &breaks) {
            chart
                .draw_series(LineSeries::new(piece, OPPONENT.stroke_width(2)))
                .map_err(pe)?;
        }
        // Monsters: paths in slot colours, dots every 5 steps in the colour of the mode.
        let n_slots = t.frames.first().map_or(0, |f| f.monsters.len());
        let modes_used: HashSet<u8> = t
            .frames
            .iter()
            .flat_map(|f| f.monsters.iter().filter_map(|m| m.mode))
            .collect();
        for s in 0..n_slots {
            let pts: Vec<(usize, (f64, f64))> = t
                .frames
                .iter()
                .enumerate()
                .filter(|(_, f)| f.monsters.get(s).is_some_and(|m| m.alive))
                .map(|(i, f)| (i, (f.monsters[s].x as f64, f.monsters[s].y as f64)))
                .collect();
            for piece in split_path(&pts, &breaks) {
                chart
                    .draw_series(LineSeries::new(piece, slot_colour(s).stroke_width(2)))
                    .map_err(pe)?;
            }
            if modes_used.len() > 1 {
                chart
                    .draw_series(t.frames.iter().step_by(5).filter_map(|f| {
                        let m = f.monsters.get(s)?;
                        let mode = m.mode.filter(|_| m.alive)?;
                        Some(Circle::new(
                            (m.x as f64, m.y as f64),
                            3,
                            mode_colour(mode as usize).filled(),
                        ))
                    }))
                    .map_err(pe)?;
            }
        }
        // Starts (hollow discs at true size) and ends.
        if let (Some(first), Some(last)) = (t.frames.first(), t.frames.last()) {
            for (s, m) in first.monsters.iter().enumerate() {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (m.x as f64, m.y as f64),
                        r_px,
                        slot_colour(s).stroke_width(2),
                    )))
                    .map_err(pe)?;
            }
            chart
                .draw_series(std::iter::once(Circle::new(
                    (first.opponent.x as f64, first.opponent.y as f64),
                    r_px,
                    OPPONENT.stroke_width(2),
                )))
                .map_err(pe)?;
            for (s, m) in last.monsters.iter().enumerate() {
                if m.alive {
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            (m.x as f64, m.y as f64),
                            r_px,
                            slot_colour(s).filled(),
                        )))
                        .map_err(pe)?;
                }
            }
            chart
                .draw_series(std::iter::once(Circle::new(
                    (last.opponent.x as f64, last.opponent.y as f64),
                    r_px,
                    OPPONENT.filled(),
                )))
                .map_err(pe)?;
        }
        // Events.
        let mut bat_hits = Vec::new();
        let mut contacts = Vec::new();
        let mut deaths = Vec::new();
        for f in &t.frames {
            for e in &f.events {
                let m = e.slot.and_then(|s| f.monsters.get(s as usize));
                match (e.kind.as_str(), m) {
                    ("bat_hit", Some(m)) => bat_hits.push((m.x as f64, m.y as f64)),
                    ("contact_hit", _) => contacts.push((f.opponent.x as f64, f.opponent.y as f64)),
                    ("monster_death", Some(m)) => deaths.push((m.x as f64, m.y as f64)),
                    _ => {}
                }
            }
        }
        chart
            .draw_series(
                bat_hits
                    .iter()
                    .map(|&p| Cross::new(p, 6, HIT.stroke_width(2))),
            )
            .map_err(pe)?;
        chart
            .draw_series(
                contacts
                    .iter()
                    .map(|&p| TriangleMarker::new(p, 7, CONTACT.filled())),
            )
            .map_err(pe)?;
        chart
            .draw_series(
                deaths
                    .iter()
                    .map(|&p| Cross::new(p, 11, BLACK.stroke_width(4))),
            )
            .map_err(pe)?;
        // Legend, drawn by hand in the right-hand strip.
        let mut y = 30;
        let item = |y: i32, text: String| Text::new(text, (40, y - 7), (FONT, 13));
        for s in 0..n_slots {
            legend_area
                .draw(&PathElement::new(
                    vec![(10, y), (32, y)],
                    slot_colour(s).stroke_width(3),
                ))
                .map_err(pe)?;
            legend_area
                .draw(&item(y, format!("monster {s}")))
                .map_err(pe)?;
            y += 22;
        }
        legend_area
            .draw(&PathElement::new(
                vec![(10, y), (32, y)],
                OPPONENT.stroke_width(3),
            ))
            .map_err(pe)?;
        legend_area
            .draw(&item(
                y,
                format!(
                    "opponent ({})",
                    if t.task == "fight" { "fighter" } else { "prey" }
                ),
            ))
            .map_err(pe)?;
        y += 30;
        legend_area
            .draw(&Circle::new((21, y), 7, BLACK.stroke_width(2)))
            .map_err(pe)?;
        legend_area.draw(&item(y, "start".into())).map_err(pe)?;
        y += 22;
        legend_area
            .draw(&Circle::new((21, y), 7, BLACK.filled()))
            .map_err(pe)?;
        legend_area
            .draw(&item(y, "end (alive)".into()))
            .map_err(pe)?;
        y += 22;
        legend_area
            .draw(&Cross::new((21, y), 6, HIT.stroke_width(2)))
            .map_err(pe)?;
        legend_area
            .draw(&item(y, format!("bat hit ({})", bat_hits.len())))
            .map_err(pe)?;
        y += 22;
        legend_area
            .draw(&TriangleMarker::new((21, y), 7, CONTACT.filled()))
            .map_err(pe)?;
        legend_area
            .draw(&item(y, format!("contact hit ({})", contacts.len())))
            .map_err(pe)?;
        y += 22;
        legend_area
            .draw(&Cross::new((21, y), 9, BLACK.stroke_width(4)))
            .map_err(pe)?;
        legend_area
            .draw(&item(y, format!("death ({})", deaths.len())))
            .map_err(pe)?;
        if modes_used.len() > 1 {
            y += 30;
            let mut modes: Vec<u8> = modes_used.into_iter().collect();
            modes.sort_unstable();
            for m in modes {
                legend_area
                    .draw(&Circle::new((21, y), 4, mode_colour(m as usize).filled()))
                    .map_err(pe)?;
                legend_area
                    .draw(&item(y, format!("mode {m}")))
                    .map_err(pe)?;
                y += 20;
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Animated GIF

/// How the animation is made.
#[derive(Clone, Debug)]
pub struct GifOptions {
    /// Frame width and height in pixels.
    pub size: (u32, u32),
    /// At most this many frames: every k-th step is drawn.
    pub max_frames: usize,
    /// Delay between frames in hundredths of a second.
    pub delay: u16,
    /// Steps of trail drawn behind each agent.
    pub trail: usize,
}

impl Default for GifOptions {
    fn default() -> Self {
        GifOptions {
            size: (560, 600),
            max_frames: 300,
            delay: 4,
            trail: 30,
        }
    }
}

/// The GIF's global palette: white, a grey ramp, and every colour drawn with a few tints.
fn gif_palette() -> Vec<[u8; 3]> {
    let mut p: Vec<[u8; 3]> = Vec::new();
    for k in 0..=24u32 {
        let v = (255 - k * 255 / 24) as u8;
        p.push([v, v, v]);
    }
    let base: Vec<RGBColor> = SLOT_COLOURS
        .iter()
        .chain(MODE_COLOURS.iter())
        .chain([OPPONENT, BAT, HIT, CONTACT, RGBColor(40, 170, 40)].iter())
        .copied()
        .collect();
    for c in base {
        for t in [0.0, 0.25, 0.5, 0.75] {
            let mix = |v: u8| (v as f64 + (255.0 - v as f64) * t).round() as u8;
            p.push([mix(c.0), mix(c.1), mix(c.2)]);
        }
    }
    p.truncate(256);
    p
}

/// Maps RGB pixels to palette indices (nearest colour, cached per 5-bit bucket).
struct Quantiser {
    palette: Vec<[u8; 3]>,
    cache: Vec<u16>,
}

impl Quantiser {
    fn new(palette: Vec<[u8; 3]>) -> Self {
        Quantiser {
            palette,
            cache: vec![u16::MAX; 1 << 15],
        }
    }

    fn index(&mut self, r: u8, g: u8, b: u8) -> u8 {
        let key = ((r as usize >> 3) << 10) | ((g as usize >> 3) << 5) | (b as usize >> 3);
        if self.cache[key] == u16::MAX {
            let best = self
                .palette
                .iter()
                .enumerate()
                .min_by_key(|(_, p)| {
                    let d = |a: u8, b: u8| (a as i32 - b as i32).pow(2);
                    d(p[0], r) + d(p[1], g) + d(p[2], b)
                })
                .map_or(0, |(i, _)| i);
            self.cache[key] = best as u16;
        }
        self.cache[key] as u8
    }
}

/// One frame of the animation.
struct GifFrame<'a> {
    trace: &'a Trace,
    battle: &'a BattleConfig,
    bounds: Bounds,
    index: usize,
    trail: usize,
    size: (u32, u32),
}

impl Figure for GifFrame<'_> {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(pe)?;
        let t = self.trace;
        let f = &t.frames[self.index];
        let (top, view) = root.split_vertically(40);
        let (w, _) = view.dim_in_pixel();
        let b = self.bounds;
        let sx = w as f64 / (b.x1 - b.x0);
        let to_px = |x: f64, y: f64| -> (i32, i32) {
            (
                ((x - b.x0) * sx).round() as i32,
                ((b.y1 - y) * sx).round() as i32,
            )
        };
        let r = self.battle.radius as f64;
        let r_px = ((r * sx).round() as i32).max(2);
        // Grid every 50 units.
        let grid = RGBColor(235, 235, 235);
        let mut gx = (b.x0 / 50.0).ceil() * 50.0;
        while gx < b.x1 {
            view.draw(&PathElement::new(
                vec![to_px(gx, b.y0), to_px(gx, b.y1)],
                grid,
            ))
            .map_err(pe)?;
            gx += 50.0;
        }
        let mut gy = (b.y0 / 50.0).ceil() * 50.0;
        while gy < b.y1 {
            view.draw(&PathElement::new(
                vec![to_px(b.x0, gy), to_px(b.x1, gy)],
                grid,
            ))
            .map_err(pe)?;
            gy += 50.0;
        }
        // Trails.
        let breaks = respawn_breaks(t);
        let from = self.index.saturating_sub(self.trail);
        let opp: Vec<(usize, (f64, f64))> = (from..=self.index)
            .map(|i| {
                (
                    i,
                    (t.frames[i].opponent.x as f64, t.frames[i].opponent.y as f64),
                )
            })
            .collect();
        for piece in split_path(&opp, &breaks) {
            let px: Vec<(i32, i32)> = piece.iter().map(|p| to_px(p.0, p.1)).collect();
            view.draw(&PathElement::new(
                px,
                RGBColor(170, 170, 170).stroke_width(2),
            ))
            .map_err(pe)?;
        }
        for s in 0..f.monsters.len() {
            let pts: Vec<(usize, (f64, f64))> = (from..=self.index)
                .filter(|&i| t.frames[i].monsters.get(s).is_some_and(|m| m.alive))
                .map(|i| {
                    let m = &t.frames[i].monsters[s];
                    (i, (m.x as f64, m.y as f64))
                })
                .collect();
            for piece in split_path(&pts, &breaks) {
                let px: Vec<(i32, i32)> = piece.iter().map(|p| to_px(p.0, p.1)).collect();
                view.draw(&PathElement::new(
                    px,
                    slot_colour(s).mix(0.5).stroke_width(2),
                ))
                .map_err(pe)?;
            }
        }
        // Deaths so far: black crosses where monsters died.
        for g in &t.frames[..=self.index] {
            for e in g.events.iter().filter(|e| e.kind == "monster_death") {
                if let Some(m) = e.slot.and_then(|s| g.monsters.get(s as usize)) {
                    view.draw(&Cross::new(
                        to_px(m.x as f64, m.y as f64),
                        r_px,
                        BLACK.stroke_width(3),
                    ))
                    .map_err(pe)?;
                }
            }
        }
        // The opponent, its bat and heading.
        let o = &f.opponent;
        let op = to_px(o.x as f64, o.y as f64);
        if t.task == "fight" {
            let a = o.heading as f64 + bat_angle(self.battle, o.swing_phase);
            let l = self.battle.bat_length as f64;
            let tip = to_px(o.x as f64 + l * a.cos(), o.y as f64 + l * a.sin());
            view.draw(&PathElement::new(vec![op, tip], BAT.stroke_width(4)))
                .map_err(pe)?;
        }
        view.draw(&Circle::new(op, r_px, OPPONENT.filled()))
            .map_err(pe)?;
        if o.knockback > 0 {
            view.draw(&Circle::new(op, r_px + 3, CONTACT.stroke_width(2)))
                .map_err(pe)?;
        }
        let hd = |x: f64, y: f64, h: f64| to_px(x + 1.6 * r * h.cos(), y + 1.6 * r * h.sin());
        view.draw(&PathElement::new(
            vec![op, hd(o.x as f64, o.y as f64, o.heading as f64)],
            BLACK.stroke_width(2),
        ))
        .map_err(pe)?;
        let health = self.battle.health.max(1) as f64;
        let bar = |c: (i32, i32), hp: i32| {
            let w = 2 * r_px;
            let x0 = c.0 - r_px;
            let y = c.1 - r_px - 8;
            let filled = ((hp.max(0) as f64 / health) * w as f64).round() as i32;
            [
                Rectangle::new([(x0, y), (x0 + w, y + 4)], RGBColor(220, 220, 220).filled()),
                Rectangle::new(
                    [(x0, y), (x0 + filled, y + 4)],
                    RGBColor(40, 170, 40).filled(),
                ),
            ]
        };
        for rect in bar(op, o.hp) {
            view.draw(&rect).map_err(pe)?;
        }
        // Monsters: filled in their mode's colour, outlined in their slot's.
        let recent_hit = |s: usize| {
            (self.index.saturating_sub(3)..=self.index).any(|i| {
                t.frames[i]
                    .events
                    .iter()
                    .any(|e| e.kind == "bat_hit" && e.slot == Some(s as u8))
            })
        };
        for (s, m) in f.monsters.iter().enumerate() {
            if !m.alive {
                continue;
            }
            let c = to_px(m.x as f64, m.y as f64);
            let fill = m
                .mode
                .map_or(RGBColor(200, 200, 200), |k| mode_colour(k as usize));
            view.draw(&Circle::new(c, r_px, fill.filled()))
                .map_err(pe)?;
            view.draw(&Circle::new(c, r_px, slot_colour(s).stroke_width(3)))
                .map_err(pe)?;
            view.draw(&PathElement::new(
                vec![c, hd(m.x as f64, m.y as f64, m.heading as f64)],
                BLACK.stroke_width(2),
            ))
            .map_err(pe)?;
            if recent_hit(s) {
                view.draw(&Circle::new(c, r_px + 5, HIT.stroke_width(3)))
                    .map_err(pe)?;
            }
            for rect in bar(c, m.hp) {
                view.draw(&rect).map_err(pe)?;
            }
        }
        if f.events.iter().any(|e| e.kind == "contact_hit") {
            view.draw(&Circle::new(op, r_px + 7, CONTACT.stroke_width(3)))
                .map_err(pe)?;
        }
        let alive = f.monsters.iter().filter(|m| m.alive).count();
        top.draw(&Text::new(
            format!(
                "t = {} / {}   {} speed {}   monsters alive {alive}   opponent hp {}",
                f.t, t.steps_run, t.task, t.level_speed, o.hp
            ),
            (8, 12),
            (FONT, 14),
        ))
        .map_err(pe)?;
        Ok(())
    }
}

/// The episode as an animated GIF.
pub fn gif(
    trace: &Trace,
    battle: &BattleConfig,
    _label: &str,
    opts: &GifOptions,
) -> Result<Vec<u8>, String> {
    register_fonts();
    let (w, h) = opts.size;
    let n = trace.frames.len();
    if n == 0 {
        return Err("the trace has no frames".into());
    }
    let step = n.div_ceil(opts.max_frames.max(1)).max(1);
    let bounds = Bounds::of(trace, battle).with_aspect(w as f64 / (h as f64 - 40.0));
    let palette = gif_palette();
    let flat: Vec<u8> = palette.iter().flatten().copied().collect();
    let mut q = Quantiser::new(palette);
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w as u16, h as u16, &flat).map_err(pe)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(pe)?;
        let mut indices: Vec<usize> = (0..n).step_by(step).collect();
        if indices.last() != Some(&(n - 1)) {
            indices.push(n - 1);
        }
        for (k, &i) in indices.iter().enumerate() {
            let fig = GifFrame {
                trace,
                battle,
                bounds,
                index: i,
                trail: opts.trail,
                size: opts.size,
            };
            let rgb = crate::figures::draw_rgb(&fig)?;
            let px: Vec<u8> = rgb
                .chunks_exact(3)
                .map(|c| q.index(c[0], c[1], c[2]))
                .collect();
            let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, px, None);
            frame.delay = if k + 1 == indices.len() {
                200
            } else {
                opts.delay
            };
            enc.write_frame(&frame).map_err(pe)?;
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// HTML viewer

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// JSON safe inside a `<script>` element: `<` only occurs in strings, where `\u003c` means it.
fn script_json(v: &impl serde::Serialize) -> String {
    serde_json::to_string(v)
        .expect("a trace serialises")
        .replace('<', "\\u003c")
}

const VIEWER: &str = include_str!("replay_viewer.html");

/// Longest episode the HTML player is made for: it holds every frame (about 1.5 KB each).
pub const MAX_HTML_STEPS: u32 = 20_000;

/// The self-contained HTML viewer of a trace.
pub fn html(trace: &Trace, battle: &BattleConfig, label: &str) -> String {
    let world = serde_json::json!({
        "label": label,
        "caption": caption(trace, label),
        "radius": battle.radius,
        "bat_length": battle.bat_length,
        "swing_phases": battle.swing_phases,
        "bat_angles": (0..battle.swing_phases.min(256)).map(|k| battle.bat_angle(k as u8)).collect::<Vec<f32>>(),
        "ray_length": battle.ray_length,
        "health": battle.health,
        "sensors": crate::inspect::SENSOR_NAMES.to_vec(),
        "slot_colours": SLOT_COLOURS.iter().map(|c| format!("rgb({},{},{})", c.0, c.1, c.2)).collect::<Vec<_>>(),
        "mode_colours": MODE_COLOURS.iter().map(|c| format!("rgb({},{},{})", c.0, c.1, c.2)).collect::<Vec<_>>(),
    });
    VIEWER
        .replace("{{TITLE}}", &html_escape(&format!("mmevo replay: {label}")))
        .replace("{{WORLD_JSON}}", &script_json(&world))
        .replace("{{TRACE_JSON}}", &script_json(trace))
}

/// Resolves the arguments of `mmevo replay` and writes the picture; returns what was written.
pub fn replay(
    genome: Option<&Path>,
    run: Option<&Path>,
    objective: Option<&str>,
    task: Option<Task>,
    level: f32,
    seed: u64,
    out: &Path,
) -> Result<(PathBuf, Format, Trace), UserError> {
    let format = Format::of(out)?;
    let src = resolve(genome, run, objective)?;
    if format == Format::Html && src.battle.steps > MAX_HTML_STEPS {
        return Err(UserError(format!(
            "--out {}: an episode of battle.steps = {} steps is too long for the HTML player \
             (at most {MAX_HTML_STEPS} steps, a page of about 30 MB: every frame is in the \
             page); draw it as .png or .svg (trajectories) or .gif (an animation of 300 frames)",
            out.display(),
            src.battle.steps
        )));
    }
    let trace = play(&src, task.unwrap_or(src.task), level, seed)?;
    let format = write(&trace, &src.battle, &src.label, out)?;
    Ok((out.to_path_buf(), format, trace))
}

/// Reads a trace written by `mmevo episode --trace`.
pub fn load_trace(path: &Path) -> Result<Trace, UserError> {
    let text = crate::load::read_text(path)?;
    serde_json::from_str(&text).map_err(|e| UserError::in_file(path, format!("not a trace: {e}")))
}
