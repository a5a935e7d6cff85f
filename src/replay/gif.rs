//! The animated GIF: frames drawn like the trajectory image and quantised to one fixed
//! palette, so every frame of every replay uses the same colours.

use super::style::*;
use super::trajectory::*;
use crate::figures::{FONT, Figure, pe, register_fonts};
use mmevo_systems::{BattleConfig, Trace};
use plotters::coord::Shift;
use plotters::prelude::*;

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
pub(crate) fn gif_palette() -> Vec<[u8; 3]> {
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
pub(crate) struct Quantiser {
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
pub(crate) struct GifFrame<'a> {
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
