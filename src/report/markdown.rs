//! The report's Markdown: tables of successes, speeds, fresh checks and tests, every cell
//! escaped so no name can break a row.

use super::read::*;
use crate::out::md;
use crate::stats::{self};
use std::fmt::Write as _;

pub(crate) fn fmt_num(x: f64) -> String {
    if x.is_infinite() {
        "never".into()
    } else if x.fract() == 0.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.1}")
    }
}

pub(crate) fn fmt_p(p: f64) -> String {
    if p < 0.0001 {
        format!("{p:.1e}")
    } else {
        format!("{p:.4}")
    }
}

/// Text inside a Markdown heading: line breaks (which would end the heading and start a
/// paragraph) as spaces, and every `#` escaped, so no name can end in what Markdown takes for
/// the heading's closing `#`s.
pub(crate) fn heading(text: &str) -> String {
    text.replace(['\r', '\n'], " ").replace('#', "\\#")
}

pub(crate) fn cells(t: &stats::Table2x2, row: usize) -> String {
    format!("{} / {}", t.cells[row][0], t.cells[row][1])
}

/// The median-test table of a pair of conditions, as Markdown.
pub fn pair_table(an: &Analysis, t: &PairTests) -> String {
    let (a, b) = (md(&an.conditions[t.a].name), md(&an.conditions[t.b].name));
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| level | median | {a}: above / not | {b}: above / not | chi^2(1, n) | p | phi | effect size |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- |");
    for (l, m) in t.levels.iter().enumerate() {
        let label = an.level_label(l);
        match &m.test {
            Ok(c) => {
                let _ = writeln!(
                    s,
                    "| {label} | {} | {} | {} | chi^2(1, {}) = {:.3} | {} | {:.3} | {} |",
                    fmt_num(m.median),
                    cells(&m.table, 0),
                    cells(&m.table, 1),
                    c.n,
                    c.chi2,
                    fmt_p(c.p),
                    c.phi,
                    c.effect
                );
            }
            Err(why) => {
                let (ca, cb) = if m.median.is_finite() {
                    (cells(&m.table, 0), cells(&m.table, 1))
                } else {
                    ("-".to_string(), "-".to_string())
                };
                let _ = writeln!(
                    s,
                    "| {label} | {} | {ca} | {cb} | {why} | | | |",
                    fmt_num(m.median),
                );
            }
        }
    }
    let e = &t.end;
    let (ea, eb) = (
        format!(
            "finished {} / not {}",
            e.table.cells[0][0], e.table.cells[0][1]
        ),
        format!(
            "finished {} / not {}",
            e.table.cells[1][0], e.table.cells[1][1]
        ),
    );
    match &e.test {
        Ok(c) => {
            let _ = writeln!(
                s,
                "| End | | {ea} | {eb} | chi^2(1, {}) = {:.3} | {} | {:.3} | {} |",
                c.n,
                c.chi2,
                fmt_p(c.p),
                c.phi,
                c.effect
            );
        }
        Err(why) => {
            let _ = writeln!(s, "| End | | {ea} | {eb} | {why} | | | |");
        }
    }
    s
}

/// `report.md`'s text.
/// The fresh checks: per condition and objective, the recorded and the fresh means of the
/// final parents averaged over the runs, and in how many runs each meets its goal; then every
/// run whose fresh mean misses a goal that its recorded mean claims.
pub(crate) fn fresh_section(s: &mut String, an: &Analysis) {
    let _ = writeln!(s, "\n## Fresh checks\n");
    let _ = writeln!(
        s,
        "Each run's final parents played again on fresh episodes (seeds no training trial \
         used) at the last level it played (`summary.json`, `fresh_check`). Per objective: the \
         mean over the runs of the parents' recorded mean and of their fresh mean, and in how \
         many runs each meets the goal (at the run's last level).\n"
    );
    let _ = writeln!(
        s,
        "| condition | objective | runs checked | recorded mean | fresh mean | recorded meets goal | fresh meets goal |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- |");
    let mut flagged = Vec::new();
    for c in &an.conditions {
        let checks: Vec<(&RunRecord, &crate::fresh::FreshCheck)> = c
            .ended()
            .into_iter()
            .filter_map(|r| Some((r, r.summary.as_ref()?.fresh.as_ref()?)))
            .collect();
        if checks.is_empty() {
            let _ = writeln!(s, "| {} | - | 0 | - | - | - | - |", md(&c.name));
            continue;
        }
        for (j, o) in checks[0].1.objectives.iter().enumerate() {
            let of: Vec<&crate::fresh::ObjectiveCheck> = checks
                .iter()
                .filter_map(|(_, f)| f.objectives.get(j))
                .collect();
            let n = of.len() as f64;
            let recorded: Vec<f64> = of.iter().filter_map(|o| o.recorded_mean).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} |",
                md(&c.name),
                md(&o.name),
                of.len(),
                if recorded.is_empty() {
                    "-".to_string()
                } else {
                    fmt_num(recorded.iter().sum::<f64>() / recorded.len() as f64)
                },
                fmt_num(of.iter().map(|o| o.fresh_mean).sum::<f64>() / n),
                of.iter()
                    .filter(|o| o.recorded_meets_goal == Some(true))
                    .count(),
                of.iter().filter(|o| o.fresh_meets_goal).count()
            );
        }
        for (r, f) in checks {
            let unheld = f.unheld_claims();
            if !unheld.is_empty() {
                let what: Vec<String> = f
                    .objectives
                    .iter()
                    .filter(|o| unheld.contains(&o.name.as_str()))
                    .map(|o| {
                        format!(
                            "{} recorded {} but fresh {} [{}, {}] against the goal {}",
                            o.name,
                            fmt_num(o.recorded_mean.unwrap_or(f64::NAN)),
                            fmt_num(o.fresh_mean),
                            fmt_num(o.fresh_ci95[0]),
                            fmt_num(o.fresh_ci95[1]),
                            fmt_num(o.goal)
                        )
                    })
                    .collect();
                flagged.push(format!(
                    "- **{}** {}{}: {}",
                    md(&c.name),
                    md(&r.folder),
                    if r.summary.as_ref().is_some_and(|s| s.success) {
                        " (a success)"
                    } else {
                        ""
                    },
                    md(&what.join("; "))
                ));
            }
        }
    }
    if flagged.is_empty() {
        let _ = writeln!(
            s,
            "\nNo run's fresh mean misses a goal that its recorded mean meets."
        );
    } else {
        let _ = writeln!(
            s,
            "\n**Flagged: {} runs whose fresh mean misses a goal their recorded mean claims**:\n",
            flagged.len()
        );
        for f in flagged {
            let _ = writeln!(s, "{f}");
        }
    }
}

pub fn markdown(an: &Analysis) -> String {
    let mut s = String::new();
    let total: usize = an.conditions.iter().map(|c| c.runs.len()).sum();
    let _ = writeln!(s, "# Report: {}\n", heading(&an.dir.display().to_string()));
    let _ = writeln!(
        s,
        "Made by `mmevo report` from the run folders alone (nothing was re-run): {total} runs in {} conditions. \
         Only runs that ended (`summary.json` written) count in the figures and tests.\n",
        an.conditions.len()
    );
    let with_runs: Vec<&ConditionData> = an
        .conditions
        .iter()
        .filter(|c| !c.runs.is_empty())
        .collect();
    if with_runs.windows(2).any(|w| w[0].levels != w[1].levels) {
        let _ = writeln!(
            s,
            "**The conditions' levels differ**, so levels are compared by their place in each \
             condition's list (level 1, level 2, ...), not by speed:\n"
        );
        for c in &with_runs {
            let speeds: Vec<String> = c.levels.iter().map(|v| v.to_string()).collect();
            let _ = writeln!(s, "- {}: {}", md(&c.name), speeds.join(", "));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Success counts\n");
    let _ = writeln!(
        s,
        "| condition | folder | runs ended | successes | successes that hold on fresh episodes | not finished by the cap | median generations (ended runs) | still running or stopped |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- |");
    for c in &an.conditions {
        let ended = c.ended();
        let gens: Vec<f64> = ended
            .iter()
            .filter_map(|r| r.summary.as_ref().map(|s| s.generations_run as f64))
            .collect();
        let holds = ended
            .iter()
            .filter(|r| r.summary.as_ref().is_some_and(|s| s.success_holds()))
            .count();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            md(&c.name),
            md(&c.folder),
            ended.len(),
            c.successes(),
            holds,
            ended.len() - c.successes(),
            stats::median(&gens).map_or("-".into(), fmt_num),
            c.unfinished().len() + c.missing.len()
        );
    }
    let n_levels = an.n_levels();
    let _ = writeln!(s, "\n### Runs that beat each level\n");
    let mut head = String::from("| condition |");
    let mut rule = String::from("| --- |");
    for l in 0..n_levels {
        let _ = write!(head, " {} |", an.level_label(l));
        rule.push_str(" --- |");
    }
    let _ = writeln!(s, "{head}\n{rule}");
    for c in &an.conditions {
        let _ = write!(s, "| {} |", md(&c.name));
        for l in 0..n_levels {
            if l < c.levels.len() && !c.ended().is_empty() {
                let beaten = c.times(l).iter().filter(|t| t.is_finite()).count();
                let _ = write!(s, " {beaten} of {} |", c.ended().len());
            } else {
                s.push_str(" - |");
            }
        }
        s.push('\n');
    }
    let unfinished: Vec<String> = an
        .conditions
        .iter()
        .flat_map(|c| {
            c.unfinished()
                .into_iter()
                .map(|r| r.folder.clone())
                .chain(c.missing.iter().map(|m| format!("{m} (not started)")))
        })
        .collect();
    if !unfinished.is_empty() {
        let _ = writeln!(
            s,
            "\nNot counted (no `summary.json` yet; continue them with `mmevo experiment` or `mmevo run --resume`): {}",
            unfinished.join(", ")
        );
    }
    fresh_section(&mut s, an);
    let _ = writeln!(s, "\n## Runs that beat each speed, by generation\n");
    let _ = writeln!(
        s,
        "![Runs that beat each speed, by generation](beaten.png)\n"
    );
    let _ = writeln!(s, "(SVG: [beaten.svg](beaten.svg))\n");
    let _ = writeln!(s, "## Generations spent at each speed\n");
    let _ = writeln!(s, "![Generations spent at each speed](speeds.png)\n");
    let _ = writeln!(s, "(SVG: [speeds.svg](speeds.svg))\n");
    let _ = writeln!(s, "## Median tests\n");
    let _ = writeln!(
        s,
        "Per level, for a pair of conditions: the time to beat the level (the generation at which it was beaten), \
         runs that never beat it counted above any median. Both conditions are pooled and their grand median found; \
         the 2x2 table counts each condition's runs above it and not above it (equal counts as not above). \
         chi^2(1, n) is Pearson's statistic without continuity correction, p its upper tail in the chi-squared \
         distribution with one degree of freedom, phi = sqrt(chi^2 / n), and the effect size small below 0.3, \
         medium below 0.5, large from 0.5. \"Could not calculate\" when more than half of the pooled runs never \
         beat the level; when exactly half never did, the median shows as \"never\" and every run that beat \
         the level counts as not above it. \"End\" is a plain chi-squared test of finished (every level beaten) vs not finished.\n"
    );
    for a in 0..an.conditions.len() {
        for b in a + 1..an.conditions.len() {
            let t = pair_tests(an, a, b);
            let _ = writeln!(
                s,
                "### {} vs {}\n",
                heading(&an.conditions[a].name),
                heading(&an.conditions[b].name)
            );
            s.push_str(&pair_table(an, &t));
            s.push('\n');
        }
    }
    let _ = writeln!(s, "## Objective means over generations\n");
    let _ = writeln!(
        s,
        "Per generation, the mean over the runs that recorded it of the parents' mean score (`generations.csv`). \
         Runs that succeeded stop early, so late generations average fewer runs.\n"
    );
    let _ = writeln!(s, "![Objective means](objectives.png)\n");
    let _ = writeln!(s, "(SVG: [objectives.svg](objectives.svg))\n");
    let _ = writeln!(s, "## Final Pareto fronts\n");
    let _ = writeln!(
        s,
        "Pairwise scatter of every ended run's final parents' scores (`parents/scores.csv`); large points are each \
         condition's non-dominated set over all objectives, pooled over its runs. Runs that did not finish were \
         scored against a slower opponent than those that did.\n"
    );
    let _ = writeln!(s, "![Final Pareto fronts](pareto.png)\n");
    let _ = writeln!(s, "(SVG: [pareto.svg](pareto.svg))");
    s
}

/// The behaviour census's section: the per-condition table and one picture per behaviour seen.
pub fn behaviours_section(
    census: &crate::behaviours::ExperimentCensus,
    examples: &[crate::behaviours::Example],
) -> String {
    use crate::behaviours::{Behaviour, RUN_MIN_EPISODES};
    let mut s = String::new();
    let _ = writeln!(s, "\n\n## Behaviours\n");
    let _ = writeln!(
        s,
        "The behaviour census (`mmevo behaviours --experiment`, definitions in `docs/behaviours.md`): \
         each ended run's final parents play {} fresh Fight episodes at its last level played, teamed as \
         in training, and each of its best genomes a quarter as many in all four slots; a run shows a \
         behaviour seen in at least {RUN_MIN_EPISODES} of its episodes. A cell is the runs that show it \
         of the runs in the row. Every episode's findings are in `behaviours.json`.\n",
        census.episodes_per_run
    );
    s.push_str(&crate::behaviours::markdown_table(census));
    s.push('\n');
    for b in Behaviour::ALL {
        let Some(e) = examples.iter().find(|x| x.behaviour == b) else {
            let _ = writeln!(s, "- {}: not seen in any episode.", b.title());
            continue;
        };
        let _ = writeln!(
            s,
            "\n### {}\n\n{} (monsters {}; the numbered rings are the moments that define it)\n\n![{}](behaviour-{}.png)",
            b.title(),
            md(&e.label),
            e.sighting
                .slots
                .iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            b.title(),
            b.name()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn table_cells_escape_bars_and_cannot_break_a_row() {
        assert_eq!(super::md("a|b\nc\r\nd"), "a\\|b c  d");
        assert_eq!(super::md("plain"), "plain");
    }

    #[test]
    fn heading_text_has_no_line_breaks_and_no_closing_hashes() {
        assert_eq!(super::heading("a\nb\r\n# c ##"), "a b  \\# c \\#\\#");
        assert_eq!(super::heading("plain"), "plain");
    }
}
