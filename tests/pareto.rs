//! `mmevo pareto` on hand-made points: ranks, crowding distances, survival, minimisation, errors.

use std::process::Command;

fn pareto(text: &str, args: &[&str]) -> (i32, String, String) {
    // One file per call: tests run in parallel, and two calls with the same arguments must not
    // share (or half-read) one file.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let p = std::env::temp_dir().join(format!("mmevo-pareto-{}-{n}.csv", std::process::id()));
    std::fs::write(&p, text).unwrap();
    let mut all = vec!["pareto", p.to_str().unwrap()];
    all.extend_from_slice(args);
    let out = Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(&all)
        .output()
        .unwrap();
    (
        out.status.code().unwrap(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

const POINTS: &str = "a,b\n1,5\n2,4\n3,3\n1,1\n2,2\n0,0\n";

#[test]
fn pareto_ranks_fronts_and_crowding_of_maximised_points() {
    let (code, out, err) = pareto(POINTS, &[]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<Vec<String>> = out
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows[0], ["a", "b", "rank", "crowding"]);
    // Front 1: (1,5), (2,4), (3,3); front 2: (2,2); front 3: (1,1); front 4: (0,0).
    let ranks: Vec<&str> = rows[1..].iter().map(|r| r[2].as_str()).collect();
    assert_eq!(ranks, ["1", "1", "1", "3", "2", "4"]);
    // Crowding of the middle point of front 1: (3-1)/(3-1) + (5-3)/(5-3) = 2; ends are infinite.
    assert_eq!(rows[1][3], "inf");
    assert_eq!(rows[2][3], "2");
    assert_eq!(rows[3][3], "inf");
}

#[test]
fn pareto_minimize_reverses_the_fronts_and_select_marks_survivors() {
    let (code, out, _) = pareto(POINTS, &["--minimize", "--select", "2"]);
    assert_eq!(code, 0);
    let rows: Vec<Vec<&str>> = out.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0], ["a", "b", "rank", "crowding", "selected"]);
    // Minimising, (0,0) dominates everything; then (1,1).
    assert_eq!(rows[6][2], "1");
    assert_eq!(rows[4][2], "2");
    let selected: Vec<&str> = rows[1..].iter().map(|r| r[4]).collect();
    assert_eq!(selected, ["0", "0", "0", "1", "0", "1"]);
}

#[test]
fn pareto_rejects_bad_csv_naming_the_line_and_column() {
    let (code, _, err) = pareto("a,b\n1,2\n3,x\n", &[]);
    assert_eq!(code, 2);
    assert!(err.contains(":3:") && err.contains("`b`"), "{err}");
    let (code, _, err) = pareto("a,b\n1,2,3\n", &[]);
    assert_eq!(code, 2);
    assert!(err.contains(":2:"), "{err}");
    let (code, _, err) = pareto("a,b\n1,2\n", &["--select", "5"]);
    assert_eq!(code, 2);
    assert!(err.contains("--select"), "{err}");
    let (code, _, err) = pareto("", &[]);
    assert_eq!(code, 2);
    assert!(err.contains("empty"), "{err}");
}

#[test]
fn pareto_rejects_a_header_of_numbers_or_a_name_given_twice() {
    let (code, _, err) = pareto("1,2\n2,1\n", &[]);
    assert_eq!(code, 2);
    assert!(err.contains(":1:") && err.contains("header"), "{err}");
    let (code, _, err) = pareto("\n\n1.5,-2\n2,1\n", &[]);
    assert_eq!(code, 2);
    assert!(err.contains(":3:") && err.contains("header"), "{err}");
    let (code, _, err) = pareto("a,b,a\n1,2,3\n", &[]);
    assert_eq!(code, 2);
    assert!(err.contains("`a`") && err.contains("twice"), "{err}");
    // A header with a numeric-looking name beside real ones is still a header.
    let (code, out, err) = pareto("a,2\n1,2\n", &[]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("a,2,rank"), "{out}");
}

/// The crowding column as numbers (`inf` included), and the `selected` column if there is one.
fn crowding_and_selected(out: &str) -> (Vec<f64>, Vec<String>) {
    let rows: Vec<Vec<&str>> = out
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let crowd = rows.iter().map(|r| r[3].parse::<f64>().unwrap()).collect();
    let sel = rows
        .iter()
        .filter_map(|r| r.get(4).map(|s| s.to_string()))
        .collect();
    (crowd, sel)
}

#[test]
fn pareto_crowding_of_points_more_than_f64_max_apart_does_not_overflow() {
    // Objective a spans 3.4e308, whose range overflows: rows 3 and 4 are
    // (1e308 + 1.7e308) / 3.4e308 + (1 - 0.2) / 1 = 1.594... and 1.7e308 / 3.4e308 + 0.5 / 1 = 1.
    let points = "a,b\n1.7e308,0\n-1.7e308,1\n0,0.5\n1e308,0.2\n";
    let (code, out, err) = pareto(points, &["--select", "3"]);
    assert_eq!(code, 0, "{err}");
    let (crowd, sel) = crowding_and_selected(&out);
    assert_eq!(crowd[..2], [f64::INFINITY, f64::INFINITY], "{out}");
    assert!((crowd[2] - (27.0 / 34.0 + 0.8)).abs() < 1e-12, "{out}");
    assert!((crowd[3] - 1.0).abs() < 1e-12, "{out}");
    // --select drops the most crowded point, the one with the smallest distance.
    assert_eq!(sel, ["1", "1", "1", "0"], "{out}");
    // Minimising negates the values; the distances stay the same.
    let (code, out, err) = pareto(
        "a,b\n-1.7e308,0\n1.7e308,-1\n0,-0.5\n-1e308,-0.2\n",
        &["--minimize"],
    );
    assert_eq!(code, 0, "{err}");
    let (crowd, _) = crowding_and_selected(&out);
    assert!((crowd[2] - (27.0 / 34.0 + 0.8)).abs() < 1e-12, "{out}");
    assert!((crowd[3] - 1.0).abs() < 1e-12, "{out}");
    // Where the overflowing objective decides which point --select keeps: b alone would rank
    // row 4 (0.95) above row 3 (0.9); with a counted, row 3 (1.69...) is above row 4 (1.45).
    let points = "a,b\n1.7e308,0\n-1.7e308,1\n0,0.95\n1e308,0.1\n";
    let (code, out, err) = pareto(points, &["--select", "3"]);
    assert_eq!(code, 0, "{err}");
    let (crowd, sel) = crowding_and_selected(&out);
    assert!((crowd[2] - (27.0 / 34.0 + 0.9)).abs() < 1e-12, "{out}");
    assert!((crowd[3] - 1.45).abs() < 1e-12, "{out}");
    assert_eq!(sel, ["1", "1", "1", "0"], "{out}");
}

#[test]
fn pareto_warns_before_a_long_sort_of_many_points_in_many_objectives() {
    let points = |m: usize| {
        let mut t = (0..m)
            .map(|j| format!("o{j}"))
            .collect::<Vec<_>>()
            .join(",");
        t.push('\n');
        for i in 0..20_001u64 {
            let row: Vec<String> = (0..m as u64)
                .map(|j| ((i * 7919 + j * 104_729) % 10_007).to_string())
                .collect();
            t.push_str(&row.join(","));
            t.push('\n');
        }
        t
    };
    let (code, _, err) = pareto(&points(4), &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning:") && err.contains("4 objectives"),
        "{err}"
    );
    let (code, _, err) = pareto(&points(3), &[]);
    assert_eq!(code, 0, "{err}");
    assert!(err.is_empty(), "3 objectives sort in O(N log^2 N): {err}");
}

#[test]
fn pareto_drops_a_byte_order_mark_and_refuses_control_characters_in_names() {
    let (code, out, err) = pareto(&format!("\u{feff}{POINTS}"), &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().next(), Some("a,b,rank,crowding"));
    let (code, _, err) = pareto("a\u{1b}[31m,b\n1,2\n", &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("control character") && err.contains("\\u{1b}") && !err.contains('\u{1b}'),
        "{err}"
    );
}
