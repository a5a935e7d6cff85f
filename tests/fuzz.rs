//! Fuzzing the loaders: random bytes and random edits of valid files never make the
//! configuration, genome or network loaders panic; every failure is a `UserError`.
//! The default run tries a few thousand inputs per loader; `MMEVO_FUZZ_CASES=N cargo test
//! --release --test fuzz -- --ignored` runs the long campaign.

use mmevo::config::RunConfig;
use mmevo::genome::Genome;
use mmevo::load::parse_ron;
use mmevo::world::{BattleConfig, N_INPUTS, NetworkDesc};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::Path;

const VALID_CONFIG: &str = "(name: \"f\", seed: 1, generations: 10, population: 52, teams: heterogeneous, evaluations: 3, selection: z_scores(weights: [2.0, 1.0, 0.5]), tasks: [fight], levels: [0.0, 0.4, 1.0], alpha: 0.15, mutation: (weight: 0.9, add_link: 0.6, splice: 0.3), battle: (steps: 600, radius: 10.0, goals: (damage_dealt: 50.0)))";

fn valid_genome() -> String {
    let mut nodes: Vec<String> = (0..N_INPUTS)
        .map(|i| format!("(id: {i}, kind: input)"))
        .collect();
    nodes.push("(id: 40, kind: hidden)".into());
    nodes.push("(id: 100, kind: output)".into());
    nodes.push("(id: 101, kind: output)".into());
    format!(
        "(nodes: [{}], links: [(innovation: 0, source: 3, target: 40, weight: 0.5, enabled: true), (innovation: 1, source: 40, target: 100, weight: -1.5, enabled: true), (innovation: 2, source: 101, target: 40, weight: 0.25, enabled: false)], modes: [(turn: 100, thrust: 101)])",
        nodes.join(", ")
    )
}

/// Parses and checks `text` as every kind of file; any panic fails the test.
fn load_all(text: &str) {
    let p = Path::new("fuzz.ron");
    if let Ok(c) = parse_ron::<RunConfig>(p, text) {
        let _ = c.validate();
        let _ = c.objectives();
    }
    if let Ok(g) = parse_ron::<Genome>(p, text)
        && g.validate(N_INPUTS).is_ok()
    {
        g.to_desc()
            .compile(N_INPUTS)
            .expect("a validated genome compiles");
    }
    if let Ok(n) = parse_ron::<NetworkDesc>(p, text) {
        let _ = n.compile(N_INPUTS);
    }
    if let Ok(b) = parse_ron::<BattleConfig>(p, text) {
        let _ = b.validate();
    }
}

/// A valid text with random edits: deletions, insertions of RON-ish tokens, replacements.
fn edited(base: String) -> impl Strategy<Value = String> {
    let tokens = prop::sample::select(vec![
        "(",
        ")",
        "[",
        "]",
        ",",
        ":",
        "\"",
        "-",
        "1e39",
        "NaN",
        "inf",
        "-0.0",
        "99999999999",
        "kind",
        "id",
        "weight",
        "enabled",
        "true",
        "nsga2",
        "homogeneous",
        "x",
        " ",
        "0",
        "(id: 7, kind: output)",
    ]);
    let n = base.len();
    prop::collection::vec((0..n, 0..3u8, tokens), 1..8).prop_map(move |edits| {
        let mut s = base.clone().into_bytes();
        for (at, op, tok) in edits {
            let at = at.min(s.len());
            match op {
                0 => {
                    let end = (at + 3).min(s.len());
                    s.drain(at..end);
                }
                1 => {
                    s.splice(at..at, tok.bytes());
                }
                _ => {
                    let end = (at + tok.len()).min(s.len());
                    s.splice(at..end, tok.bytes());
                }
            }
        }
        String::from_utf8_lossy(&s).into_owned()
    })
}

fn campaign(cases: u32) {
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&prop::collection::vec(any::<u8>(), 0..300), |bytes| {
            load_all(&String::from_utf8_lossy(&bytes));
            Ok(())
        })
        .unwrap();
    runner
        .run(&edited(VALID_CONFIG.to_string()), |t| {
            load_all(&t);
            Ok(())
        })
        .unwrap();
    runner
        .run(&edited(valid_genome()), |t| {
            load_all(&t);
            Ok(())
        })
        .unwrap();
}

#[test]
fn the_valid_seeds_of_the_fuzzer_load() {
    let c: RunConfig = parse_ron(Path::new("c.ron"), VALID_CONFIG).unwrap();
    c.validate().unwrap();
    let g: Genome = parse_ron(Path::new("g.ron"), &valid_genome()).unwrap();
    g.validate(N_INPUTS).unwrap();
}

#[test]
fn loaders_never_panic_on_random_or_edited_input() {
    campaign(3000);
}

#[test]
#[ignore = "long fuzzing campaign; set MMEVO_FUZZ_CASES"]
fn loaders_never_panic_long_campaign() {
    let cases = std::env::var("MMEVO_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    let t = std::time::Instant::now();
    campaign(cases);
    eprintln!(
        "{} inputs ({cases} per generator) in {:.1} s without a panic",
        3 * cases as u64,
        t.elapsed().as_secs_f64()
    );
}
