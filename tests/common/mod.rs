//! Helpers shared by the integration tests.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// Every file of a run folder (relative name, bytes), sorted, except the wall-clock timings.
pub fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let name = p.strip_prefix(dir).unwrap().display().to_string();
                if name != "timing.csv" {
                    out.push((name, std::fs::read(&p).unwrap()));
                }
            }
        }
    }
    out.sort();
    out
}

/// A fresh, empty scratch folder path unique to this test process.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mmevo-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs the `mmevo` binary: (exit code, stdout, stderr).
pub fn mmevo(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(args)
        .output()
        .expect("run mmevo");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Plays the run configuration `cfg` into `out` (`mmevo run CFG --out OUT --quiet`, then
/// `extra`), which must succeed; returns its standard error (warnings).
pub fn play_run(cfg: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = mmevo(&args);
    assert_eq!(code, 0, "{err}");
    err
}

/// Decodes a PNG into (width, height, RGB pixels).
pub fn png_pixels(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let bpp = info.color_type.samples();
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(bpp)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

/// Decodes a PNG into (width, height, number of distinct RGB colours).
pub fn png_colours(path: &Path) -> (u32, u32, usize) {
    let (w, h, pixels) = png_pixels(path);
    (
        w,
        h,
        pixels
            .iter()
            .collect::<std::collections::HashSet<_>>()
            .len(),
    )
}
