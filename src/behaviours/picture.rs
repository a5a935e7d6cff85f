//! One example picture per behaviour: the trajectory image of the first episode the census saw
//! it in, with the moments that define it marked and numbered in time order.

use super::{Example, detect::Sighting};
use crate::figures::Figure;
use crate::replay::TrajectoryFigure;
use mmevo_systems::BattleConfig;
use plotters::coord::Shift;
use plotters::prelude::*;

/// A behaviour's example: the trajectory of its episode with its moments marked.
pub struct BehaviourFigure<'a> {
    pub example: &'a Example,
    pub battle: &'a BattleConfig,
}

/// At most this many moments are marked (the first ones), so the rings stay readable.
const MAX_MARKS: usize = 12;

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
        let slots: Vec<String> = e.sighting.slots.iter().map(|s| s.to_string()).collect();
        let mut fig = TrajectoryFigure::new(
            &e.trace,
            self.battle,
            &format!(
                "{} (monster {}), {}",
                e.behaviour.title(),
                slots.join(", "),
                e.label
            ),
        );
        fig.marks = marks(&e.sighting);
        fig.draw(root)
    }
}
