//! `mmevo pareto`: NSGA-II ranks, crowding distances and survival for users' own points.

use crate::load::UserError;
use crate::nsga2::{Points, rank_and_crowding, survival};
use std::fmt::Write as _;

/// Reads CSV text (a header of objective names, one row of numbers per point), and returns it
/// with `rank` (1 = first front), `crowding` (`inf` at a front's ends) and, with `select`,
/// `selected` (1 for the points NSGA-II survival keeps).
pub fn annotate(
    name: &str,
    text: &str,
    minimize: bool,
    select: Option<usize>,
) -> Result<String, UserError> {
    // A byte-order mark (as some spreadsheets write) is not part of the first name.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (h, header) = lines.next().ok_or_else(|| {
        UserError(format!(
            "{name}: empty file: expected a header of objective names"
        ))
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names.iter().any(|n| n.is_empty()) {
        return Err(UserError(format!(
            "{name}:{}: an objective name in the header is empty",
            h + 1
        )));
    }
    if let Some((j, n)) = names
        .iter()
        .enumerate()
        .find(|(_, n)| n.chars().any(char::is_control))
    {
        return Err(UserError(format!(
            "{name}:{}: column {}: the objective name `{}` holds a control character; names \
             are printable text",
            h + 1,
            j + 1,
            n.escape_default()
        )));
    }
    if names.iter().all(|n| n.parse::<f64>().is_ok()) {
        return Err(UserError(format!(
            "{name}:{}: the header holds numbers, not objective names: the first line names the objectives (for example `damage,time`)",
            h + 1
        )));
    }
    if let Some((j, n)) = names
        .iter()
        .enumerate()
        .find(|(j, n)| names[..*j].contains(n))
    {
        return Err(UserError(format!(
            "{name}:{}: column {}: objective `{n}` is named twice in the header",
            h + 1,
            j + 1
        )));
    }
    let m = names.len();
    let mut values = Vec::new();
    let mut rows = Vec::new();
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != m {
            return Err(UserError(format!(
                "{name}:{}: {} value{}, but the header names {m} objective{}",
                i + 1,
                cells.len(),
                if cells.len() == 1 { "" } else { "s" },
                if m == 1 { "" } else { "s" }
            )));
        }
        for (c, cell) in cells.iter().enumerate() {
            let v: f64 = cell
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| {
                    UserError(format!(
                        "{name}:{}: column `{}`: `{cell}` is not a finite number",
                        i + 1,
                        names[c]
                    ))
                })?;
            values.push(if minimize { -v } else { v });
        }
        rows.push(line.trim_end());
    }
    let n = rows.len();
    if let Some(k) = select
        && k > n
    {
        return Err(UserError(format!(
            "--select {k}: the file has only {n} points"
        )));
    }
    let points = Points { values: &values, m };
    let active = vec![true; m];
    let (rank, crowd) = rank_and_crowding(Points { values: &values, m }, &active);
    let kept = select.map(|k| {
        let mut sel = vec![false; n];
        for i in survival(points, &active, k) {
            sel[i] = true;
        }
        sel
    });
    let mut out = String::new();
    let _ = write!(out, "{}", header.trim_end());
    out.push_str(",rank,crowding");
    if kept.is_some() {
        out.push_str(",selected");
    }
    out.push('\n');
    for i in 0..n {
        let c = if crowd[i].is_infinite() {
            "inf".to_string()
        } else {
            format!("{}", crowd[i])
        };
        let _ = write!(out, "{},{},{}", rows[i], rank[i] + 1, c);
        if let Some(k) = &kept {
            let _ = write!(out, ",{}", k[i] as u8);
        }
        out.push('\n');
    }
    Ok(out)
}
