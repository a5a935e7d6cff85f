//! The trajectory image: every agent's path over the whole episode, with hits, deaths and
//! the bat marked, drawn on the world rectangle every picture shares.

use super::style::*;
use crate::figures::{FONT, Figure, pe};
use mmevo_systems::{BattleConfig, Trace};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::HashSet;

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
pub(crate) fn bat_angle(battle: &BattleConfig, k: u8) -> f64 {
    battle.bat_angle(k) as f64
}

/// Frames after which agents jump back to their start (a respawn happened in that step).
pub(crate) fn respawn_breaks(trace: &Trace) -> HashSet<usize> {
    trace
        .frames
        .iter()
        .enumerate()
        .filter(|(_, f)| f.events.iter().any(|e| e.kind == "respawn"))
        .map(|(i, _)| i)
        .collect()
}

/// Splits a path into pieces at the respawn jumps.
pub(crate) fn split_path(
    points: &[(usize, (f64, f64))],
    breaks: &HashSet<usize>,
) -> Vec<Vec<(f64, f64)>> {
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

/// Every agent's trajectory in one image.
pub struct TrajectoryFigure<'a> {
    pub trace: &'a Trace,
    pub battle: &'a BattleConfig,
    pub label: String,
    /// Moments to mark, (step, slot): a numbered ring around the monster where it was then
    /// (the behaviour census marks the moments that define a behaviour).
    pub marks: Vec<(u32, u8)>,
}

impl<'a> TrajectoryFigure<'a> {
    pub fn new(trace: &'a Trace, battle: &'a BattleConfig, label: &str) -> Self {
        TrajectoryFigure {
            trace,
            battle,
            label: label.to_string(),
            marks: Vec::new(),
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
        // Marked moments: numbered rings.
        for (i, &(step, slot)) in self.marks.iter().enumerate() {
            let Some(m) = t
                .frames
                .get(step as usize)
                .and_then(|f| f.monsters.get(slot as usize))
            else {
                continue;
            };
            let at = (m.x as f64, m.y as f64);
            chart
                .draw_series(std::iter::once(Circle::new(
                    at,
                    r_px + 6,
                    MARK.stroke_width(3),
                )))
                .map_err(pe)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{}", i + 1),
                    at,
                    (FONT, 15).into_font().style(FontStyle::Bold).color(&MARK),
                )))
                .map_err(pe)?;
        }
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
