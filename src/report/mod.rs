//! A report of an experiment (experiments.md, "What a report shows"), made from the run folders
//! alone: nothing is re-run. `analyse` reads the folders; `write_report` writes `report.md` and
//! its figures (each as SVG and PNG).
//!
//! Only runs that ended (their `summary.json` exists) count; runs still going or stopped are
//! listed in the report and left out of every figure and test.

mod figures;
mod markdown;
mod read;

pub use figures::{BeatenFigure, ObjectivesFigure, ParetoFigure, SpeedsFigure, non_dominated};
pub use markdown::{markdown, pair_table};
pub use read::*;

use crate::figures::write_both;
use crate::load::{UserError, write_atomic};
use std::path::{Path, PathBuf};

/// The files a report wrote.
#[derive(Clone, Debug)]
pub struct ReportFiles {
    pub dir: PathBuf,
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Writes `report.md` and the figures into `out`.
pub fn write_report(an: &Analysis, out: &Path) -> Result<ReportFiles, UserError> {
    std::fs::create_dir_all(out)
        .map_err(|e| UserError::in_file(out, format!("cannot create the folder: {e}")))?;
    write_both(&BeatenFigure(an), out, "beaten")?;
    write_both(&SpeedsFigure(an), out, "speeds")?;
    write_both(&ObjectivesFigure(an), out, "objectives")?;
    write_both(&ParetoFigure(an), out, "pareto")?;
    // The behaviour census plays fresh episodes of the saved final parents (the evolution
    // itself is not re-run): its table, one picture per behaviour seen, and its JSON.
    let mut examples = Vec::new();
    let census = crate::behaviours::census_experiment(
        &an.dir,
        crate::behaviours::Request {
            level: None,
            episodes: crate::behaviours::DEFAULT_EPISODES,
            seed: 0,
        },
        false,
        &mut examples,
        || {},
    )?;
    let pictures = crate::behaviours::write_pictures(&examples, out, "behaviour-")?;
    let json = out.join("behaviours.json");
    let text = serde_json::to_string_pretty(&census).expect("a census serialises") + "\n";
    write_atomic(&json, text.as_bytes())
        .map_err(|e| UserError::in_file(&json, format!("cannot write: {e}")))?;
    let md = out.join("report.md");
    let mut body = markdown(an);
    body.push_str(&markdown::behaviours_section(&census, &examples));
    write_atomic(&md, body.as_bytes())
        .map_err(|e| UserError::in_file(&md, format!("cannot write: {e}")))?;
    let mut figures: Vec<PathBuf> = ["beaten", "speeds", "objectives", "pareto"]
        .iter()
        .flat_map(|n| [out.join(format!("{n}.svg")), out.join(format!("{n}.png"))])
        .collect();
    figures.extend(pictures);
    figures.push(json);
    Ok(ReportFiles {
        dir: out.to_path_buf(),
        markdown: md,
        figures,
    })
}
