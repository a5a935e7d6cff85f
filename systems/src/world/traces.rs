//! The traces a batch records: one empty trace per traced episode when the world is built,
//! filled frame by frame by the stages ([`crate::stages::Traces`]).

use crate::base::episode::EpisodeSpec;
use crate::base::trace::Trace;
use crate::stages::Traces;

/// An empty trace for each episode that asks for one (`EpisodeSpec::trace`), `None` for the
/// others.
pub(super) fn blank_traces(episodes: &[EpisodeSpec]) -> Traces {
    let traces: Vec<Option<Trace>> = episodes
        .iter()
        .map(|spec| {
            spec.trace.then(|| Trace {
                task: spec.task.name().to_string(),
                level_speed: spec.level_speed,
                seed: spec.seed,
                steps_run: 0,
                end: String::new(),
                frames: Vec::new(),
                objectives: serde_json::Map::new(),
            })
        })
        .collect();
    let active = traces.iter().filter(|t| t.is_some()).count();
    Traces { traces, active }
}
