//! The HTML replay viewer in a real headless Chromium: it loads from file://, plays to the end
//! with no console errors, and a screenshot mid-episode is not blank.
//!
//! Chromium is the Debian package `chromium` (.ci/run installs it when missing). Without it the
//! test is skipped with a printed reason, unless `CI` is set, where it fails.

mod common;
use common::{mmevo, png_pixels};

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mmevo-viewer-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn find_chromium() -> Option<String> {
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        let ok = Command::new("sh")
            .args(["-c", &format!("command -v {name}")])
            .stdout(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            return Some(name.to_string());
        }
    }
    None
}

/// Runs Chromium headless with a fresh profile; returns (stdout, stderr). Output goes to files
/// (a full pipe would stall the browser). Killed after 120 s.
fn chromium(bin: &str, profile: &Path, args: &[String]) -> (String, String) {
    let out_path = profile.with_extension("stdout");
    let err_path = profile.with_extension("stderr");
    let mut child = Command::new(bin)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-extensions",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .expect("start chromium");
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish in 120 s: {args:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    (
        std::fs::read_to_string(&out_path).unwrap_or_default(),
        std::fs::read_to_string(&err_path).unwrap_or_default(),
    )
}

/// The page's console messages (Chromium logs them as `...:CONSOLE...` lines on stderr).
fn console_lines(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).collect()
}

#[test]
fn html_viewer_plays_to_the_end_in_headless_chromium() {
    let Some(bin) = find_chromium() else {
        if std::env::var_os("CI").is_some() {
            panic!(
                "chromium is not installed, and CI is set: .ci/run must install it (apt-get install -y chromium)"
            );
        }
        eprintln!(
            "SKIPPED html_viewer_plays_to_the_end_in_headless_chromium: no chromium on PATH \
             (install the Debian package `chromium`); CI is not set, so this is not a failure"
        );
        return;
    };
    let dir = scratch("chromium");
    let cfg = dir.join("tiny.ron");
    std::fs::write(
        &cfg,
        "(name: \"viewer\", seed: 4, generations: 2, population: 8, teams: homogeneous, selection: nsga2, levels: [0.0])",
    )
    .unwrap();
    let run = dir.join("run");
    let (code, _, err) = mmevo(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--quiet",
        "--threads",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let page = dir.join("episode.html");
    let (code, out, err) = mmevo(&[
        "replay",
        "--run",
        run.to_str().unwrap(),
        "--task",
        "fight",
        "--level",
        "1.0",
        "--seed",
        "3",
        "--out",
        page.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("Html"), "{out}");
    let html = std::fs::read_to_string(&page).unwrap();
    // Self-contained: no network access of any kind.
    for needle in ["http://", "https://", "src=\"", "<link"] {
        assert!(!html.contains(needle), "the page refers to {needle}");
    }
    let url = format!("file://{}", page.display());

    // Play at full speed until the end; the page marks #status data-done="true".
    let (dom, stderr) = chromium(
        &bin,
        &dir.join("profile-play"),
        &[
            "--virtual-time-budget=60000".to_string(),
            "--dump-dom".to_string(),
            format!("{url}?play=1&speed=max"),
        ],
    );
    assert!(
        dom.contains("data-done=\"true\""),
        "the viewer did not reach the end: {}",
        dom.lines()
            .find(|l| l.contains("id=\"status\""))
            .unwrap_or("no #status")
    );
    assert!(dom.contains("data-errors=\"0\""), "page errors: {dom}");
    let console = console_lines(&stderr);
    assert!(console.is_empty(), "console messages: {console:#?}");

    // A screenshot mid-episode is a real picture.
    let shot = dir.join("shot.png");
    let (_, stderr) = chromium(
        &bin,
        &dir.join("profile-shot"),
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=800,600".to_string(),
            format!("{url}?t=30"),
        ],
    );
    assert!(console_lines(&stderr).is_empty(), "{stderr}");
    assert!(shot.exists(), "chromium wrote no screenshot");
    let (width, height, pixels) = png_pixels(&shot);
    assert_eq!((width, height), (800, 600));
    let colours: std::collections::HashSet<[u8; 3]> = pixels.iter().copied().collect();
    assert!(colours.len() > 50, "only {} colours", colours.len());
    // Agents are drawn in their slot and mode colours: saturated pixels exist.
    let saturated = pixels
        .iter()
        .filter(|p| {
            let (mx, mn) = (*p.iter().max().unwrap(), *p.iter().min().unwrap());
            mx - mn > 80
        })
        .count();
    assert!(saturated > 200, "{saturated} coloured pixels");
    let _ = std::fs::remove_dir_all(&dir);
}
