//! The report's figures: levels beaten, speed reached, objectives over generations and the
//! final fronts, each drawn from the analysis alone.

use super::read::*;
use crate::figures::{FONT, Figure, colour, panels, pe};
use plotters::coord::Shift;
use plotters::prelude::*;

pub(crate) fn axis_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    if hi - lo < 1e-9 {
        return lo - 1.0..hi + 1.0;
    }
    // Halves first, so the padding cannot overflow, whatever the values.
    let pad = 0.1 * (0.5 * hi - 0.5 * lo);
    (lo - pad).max(-f64::MAX)..(hi + pad).min(f64::MAX)
}

pub(crate) fn title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
) -> Result<DrawingArea<DB, Shift>, String> {
    root.fill(&WHITE).map_err(pe)?;
    let (top, rest) = root.split_vertically(36);
    top.draw(&Text::new(
        text.to_string(),
        (12, 8),
        (FONT, 20).into_font().style(FontStyle::Bold),
    ))
    .map_err(pe)?;
    Ok(rest)
}

/// A title, then a legend of the conditions' colours in one row; returns the area below.
pub(crate) fn title_and_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
    an: &Analysis,
    dots: bool,
) -> Result<DrawingArea<DB, Shift>, String> {
    let rest = title(root, text)?;
    let (strip, rest) = rest.split_vertically(26);
    let mut x = 60i32;
    for (i, c) in an.conditions.iter().enumerate() {
        let col = colour(i);
        if dots {
            strip
                .draw(&Circle::new((x + 9, 12), 5, col.filled()))
                .map_err(pe)?;
        } else {
            strip
                .draw(&PathElement::new(
                    vec![(x, 12), (x + 20, 12)],
                    col.stroke_width(3),
                ))
                .map_err(pe)?;
        }
        let label = format!("{} ({} runs)", c.name, c.ended().len());
        strip
            .draw(&Text::new(label.clone(), (x + 26, 4), (FONT, 14)))
            .map_err(pe)?;
        let (w, _) = strip
            .estimate_text_size(&label, &(FONT, 14).into_text_style(&strip))
            .map_err(pe)?;
        x += 26 + w as i32 + 30;
    }
    Ok(rest)
}

/// Figure: runs that beat each speed by generation (the source's Figures 3 and 4).
pub struct BeatenFigure<'a>(pub &'a Analysis);

impl Figure for BeatenFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.0.n_levels().div_ceil(3).max(1) as u32;
        (1200, 62 + 300 * rows)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title_and_legend(root, "Runs that beat each speed, by generation", an, false)?;
        let cap = an.cap();
        let y_max = an
            .conditions
            .iter()
            .map(|c| c.ended().len())
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        for (l, panel) in panels(&area, an.n_levels(), 3).iter().enumerate() {
            let mut chart = ChartBuilder::on(panel)
                .caption(an.level_label(l), (FONT, 16))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(44)
                .build_cartesian_2d(0f64..cap as f64, 0f64..y_max * 1.05)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(6)
                .y_labels((y_max as usize + 1).min(11))
                .x_label_formatter(&tick)
                .y_label_formatter(&|v| format!("{v:.0}"))
                .x_desc("generation")
                .y_desc("runs")
                .label_style((FONT, 12))
                .draw()
                .map_err(pe)?;
            for (i, c) in an.conditions.iter().enumerate() {
                if l >= c.levels.len() || c.ended().is_empty() {
                    continue;
                }
                let curve = c.beaten_curve(l, cap);
                // A step line: one point at each change.
                let mut pts = vec![(0.0, curve[0] as f64)];
                for g in 1..curve.len() {
                    if curve[g] != curve[g - 1] {
                        pts.push((g as f64, curve[g - 1] as f64));
                        pts.push((g as f64, curve[g] as f64));
                    }
                }
                pts.push((cap as f64, *curve.last().unwrap_or(&0) as f64));
                let col = colour(i);
                chart
                    .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                    .map_err(pe)?;
            }
        }
        Ok(())
    }
}

/// The colour of level `l` of `n`: a discrete viridis ramp, light (slow) to dark (fast).
pub(crate) fn level_colour(l: usize, n: usize) -> RGBColor {
    const RAMP: [RGBColor; 6] = [
        RGBColor(253, 231, 37),
        RGBColor(122, 209, 81),
        RGBColor(34, 168, 132),
        RGBColor(42, 120, 142),
        RGBColor(65, 68, 135),
        RGBColor(68, 1, 84),
    ];
    if n <= RAMP.len() {
        // Spread the used colours over the whole ramp.
        let k = if n <= 1 {
            0
        } else {
            l * (RAMP.len() - 1) / (n - 1)
        };
        return RAMP[k.min(RAMP.len() - 1)];
    }
    let t = l as f64 / (n - 1) as f64 * (RAMP.len() - 1) as f64;
    let (i, f) = (t.floor() as usize, t.fract());
    let (a, b) = (RAMP[i.min(5)], RAMP[(i + 1).min(5)]);
    let lerp = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f).round() as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// Mesh lines: faint minor, light major.
pub(crate) const LIGHT: RGBColor = RGBColor(246, 246, 246);
pub(crate) const BOLD: RGBColor = RGBColor(222, 222, 222);

/// An axis label with no more decimals than the tick spacing needs.
pub(crate) fn tick(v: &f64) -> String {
    let a = v.abs();
    if a >= 100.0 || v.fract().abs() < 1e-9 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Figure: generations spent at each speed, one stacked bar per run (Figures 5 and 6).
pub struct SpeedsFigure<'a>(pub &'a Analysis);

impl Figure for SpeedsFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let n = self.0.conditions.len().max(1) as u32;
        (1200, 36 + 260 * n)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title(
            root,
            "Generations spent at each speed (one bar per run; unfinished runs reach the cap)",
        )?;
        let cap = an.cap() as f64;
        let n_levels = an.n_levels();
        let (w, _) = area.dim_in_pixel();
        let (area, legend) = area.split_horizontally(w.saturating_sub(130));
        for l in 0..n_levels {
            let y = 40 + 22 * l as i32;
            legend
                .draw(&Rectangle::new(
                    [(8, y - 7), (24, y + 7)],
                    level_colour(l, n_levels).filled(),
                ))
                .map_err(pe)?;
            legend
                .draw(&Text::new(an.level_label(l), (30, y - 7), (FONT, 13)))
                .map_err(pe)?;
        }
        for (i, panel) in panels(&area, an.conditions.len(), 1).iter().enumerate() {
            let c = &an.conditions[i];
            let runs = c.ended();
            let n = runs.len().max(1);
            let seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
            let fmt = move |x: &f64| {
                let k = x.floor();
                if k >= 0.0 && (k as usize) < seeds.len() && (x - k - 0.5).abs() < 0.26 {
                    seeds[k as usize].to_string()
                } else {
                    String::new()
                }
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{} ({} of {} runs succeeded)",
                        c.name,
                        c.successes(),
                        runs.len()
                    ),
                    (FONT, 16),
                )
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(50)
                .build_cartesian_2d(0f64..n as f64, 0f64..cap * 1.05)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(4 * n + 1)
                .y_labels(6)
                .x_label_formatter(&fmt)
                .y_label_formatter(&tick)
                .x_desc("run (seed)")
                .y_desc("generations")
                .label_style((FONT, 11))
                .draw()
                .map_err(pe)?;
            for l in 0..n_levels {
                let col = level_colour(l, n_levels);
                let bars: Vec<Rectangle<(f64, f64)>> = runs
                    .iter()
                    .enumerate()
                    .filter_map(|(k, r)| {
                        let spent = generations_at_levels(r.summary.as_ref()?);
                        let y0: u32 = spent.iter().take(l).sum();
                        let h = *spent.get(l)?;
                        (h > 0).then(|| {
                            Rectangle::new(
                                [
                                    (k as f64 + 0.12, y0 as f64),
                                    (k as f64 + 0.88, (y0 + h) as f64),
                                ],
                                col.filled(),
                            )
                        })
                    })
                    .collect();
                chart.draw_series(bars).map_err(pe)?;
            }
        }
        Ok(())
    }
}

/// Figure: each objective's parents' mean over generations, averaged over runs, per condition.
pub struct ObjectivesFigure<'a>(pub &'a Analysis);

impl Figure for ObjectivesFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.0.shared_objectives().len().div_ceil(3).max(1) as u32;
        (1200, 62 + 340 * rows)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title_and_legend(
            root,
            "Objective means over generations (mean over runs of the parents' mean)",
            an,
            false,
        )?;
        let objs = an.shared_objectives();
        let cap = an.cap() as f64;
        for (j, panel) in panels(&area, objs.len(), 3).iter().enumerate() {
            let series: Vec<Vec<(f64, f64)>> = an
                .conditions
                .iter()
                .map(|c| match c.objectives.iter().position(|o| *o == objs[j]) {
                    Some(k) => c
                        .objective_means(k)
                        .into_iter()
                        .map(|(g, m, _)| (g as f64, m))
                        .collect(),
                    None => Vec::new(),
                })
                .collect();
            let yr = axis_range(series.iter().flatten().map(|p| p.1));
            let mut chart = ChartBuilder::on(panel)
                .caption(objs[j].clone(), (FONT, 16))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(0f64..cap, yr)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(6)
                .y_labels(8)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .x_desc("generation")
                .y_desc("mean")
                .label_style((FONT, 12))
                .draw()
                .map_err(pe)?;
            for (i, pts) in series.into_iter().enumerate() {
                if pts.is_empty() {
                    continue;
                }
                let col = colour(i);
                chart
                    .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                    .map_err(pe)?;
            }
        }
        Ok(())
    }
}

/// Indices of the points no other point dominates (every objective maximised).
pub fn non_dominated(points: &[Vec<f64>]) -> Vec<usize> {
    let dominates = |a: &[f64], b: &[f64]| {
        a.iter().zip(b).all(|(x, y)| x >= y) && a.iter().zip(b).any(|(x, y)| x > y)
    };
    (0..points.len())
        .filter(|&i| !points.iter().any(|q| dominates(q, &points[i])))
        .collect()
}

/// Figure: the final parents' scores, pairwise, per condition; the pooled non-dominated points
/// of each condition drawn large.
pub struct ParetoFigure<'a>(pub &'a Analysis);

impl ParetoFigure<'_> {
    fn pairs(&self) -> Vec<(usize, usize)> {
        let n = self.0.shared_objectives().len();
        (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
            .collect()
    }
}

impl Figure for ParetoFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.pairs().len().div_ceil(3).max(1) as u32;
        (1200, 62 + 380 * rows)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title_and_legend(
            root,
            "Final parents' scores (small: every final parent; large: each condition's non-dominated set)",
            an,
            true,
        )?;
        let objs = an.shared_objectives();
        let pairs = self.pairs();
        // Per condition: its points in shared-objective order, and its non-dominated set.
        let data: Vec<(Vec<Vec<f64>>, Vec<usize>)> = an
            .conditions
            .iter()
            .map(|c| {
                let idx: Vec<usize> = objs
                    .iter()
                    .filter_map(|o| c.objectives.iter().position(|x| x == o))
                    .collect();
                let pts: Vec<Vec<f64>> = c
                    .final_points()
                    .into_iter()
                    .map(|p| idx.iter().map(|&k| p[k]).collect())
                    .collect();
                let front = non_dominated(&pts);
                (pts, front)
            })
            .collect();
        for (k, panel) in panels(&area, pairs.len(), 3).iter().enumerate() {
            let (a, b) = pairs[k];
            let xr = axis_range(data.iter().flat_map(|d| d.0.iter().map(|p| p[a])));
            let yr = axis_range(data.iter().flat_map(|d| d.0.iter().map(|p| p[b])));
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d(xr, yr)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(6)
                .y_labels(8)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .x_desc(objs[a].clone())
                .y_desc(objs[b].clone())
                .label_style((FONT, 12))
                .draw()
                .map_err(pe)?;
            for (i, (pts, front)) in data.iter().enumerate() {
                if pts.is_empty() {
                    continue;
                }
                let col = colour(i);
                chart
                    .draw_series(
                        pts.iter()
                            .map(|p| Circle::new((p[a], p[b]), 2, col.mix(0.35).filled())),
                    )
                    .map_err(pe)?;
                chart
                    .draw_series(
                        front
                            .iter()
                            .map(|&f| Circle::new((pts[f][a], pts[f][b]), 4, col.filled())),
                    )
                    .map_err(pe)?;
            }
        }
        Ok(())
    }
}
