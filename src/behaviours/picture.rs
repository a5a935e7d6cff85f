//! One example picture per behaviour: the trajectory image of the first episode the census saw
//! it in, cut to the steps around the moments that define it, with those moments marked and
//! numbered in time order.

use super::{Example, detect::Sighting};
use crate::figures::Figure;
use crate::replay::TrajectoryFigure;
use plotters::coord::Shift;
use plotters::prelude::*;

/// A behaviour's example: the trajectory of its episode with its moments marked.
pub struct BehaviourFigure<'a> {
    pub example: &'a Example,
}

/// At most this many moments are marked (the first ones), so the rings stay readable.
const MAX_MARKS: usize = 12;
/// Steps shown before the first marked moment and after the last.
const BEFORE: u32 = 40;
const AFTER: u32 = 20;

fn marks(s: &Sighting) -> Vec<(u32, u8)> {
    let mut m = s.moments.clone();
    m.sort_unstable();
    m.dedup();
    m.truncate(MAX_MARKS);
    m
}

impl Figure for BehaviourFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = self.example;
        let marks = marks(&e.sighting);
        // A behaviour of the whole episode (no moments) is shown whole.
        let last = e.trace.frames.len().saturating_sub(1) as u32;
        let (lo, hi) = match (marks.first(), marks.last()) {
            (Some(a), Some(b)) => (a.0.saturating_sub(BEFORE), (b.0 + AFTER).min(last)),
            _ => (0, last),
        };
        let mut trace = e.trace.clone();
        trace.frames = e.trace.frames[lo as usize..=hi as usize].to_vec();
        let slots: Vec<String> = e.sighting.slots.iter().map(|s| s.to_string()).collect();
        let mut fig = TrajectoryFigure::new(
            &trace,
            &e.battle,
            &format!(
                "{} (monster {}), steps {lo} to {hi}, {}",
                e.behaviour.title(),
                slots.join(", "),
                e.label
            ),
        );
        fig.marks = marks.iter().map(|&(t, s)| (t - lo, s)).collect();
        fig.draw(root)
    }
}
