//! Numerical robustness: extreme networks in long episodes keep every position finite, and the
//! records count non-finite outputs (which count as 0).

use mmevo::world::*;
use std::sync::Arc;

/// A network whose outputs are saturated by the largest weights allowed, fed by every input.
fn extreme(sign: f32) -> NetworkDesc {
    let mut nodes: Vec<NodeDesc> = (0..N_INPUTS as u32)
        .map(|i| NodeDesc {
            id: i,
            kind: NodeKind::Input,
        })
        .collect();
    nodes.push(NodeDesc {
        id: 100,
        kind: NodeKind::Hidden,
    });
    nodes.push(NodeDesc {
        id: 200,
        kind: NodeKind::Output,
    });
    nodes.push(NodeDesc {
        id: 201,
        kind: NodeKind::Output,
    });
    let mut links = Vec::new();
    for i in 0..N_INPUTS as u32 {
        links.push(LinkDesc {
            source: i,
            target: 100,
            weight: sign * MAX_WEIGHT,
        });
        links.push(LinkDesc {
            source: i,
            target: 200,
            weight: -sign * MAX_WEIGHT,
        });
    }
    links.push(LinkDesc {
        source: 100,
        target: 201,
        weight: MAX_WEIGHT,
    });
    links.push(LinkDesc {
        source: 201,
        target: 100,
        weight: -MAX_WEIGHT,
    }); // recurrent
    links.push(LinkDesc {
        source: 200,
        target: 200,
        weight: MAX_WEIGHT,
    }); // self-link
    NetworkDesc {
        nodes,
        links,
        modes: vec![ModeDesc {
            turn: 200,
            thrust: 201,
            preference: None,
        }],
        arbitration: Arbitration::Preference,
    }
}

#[test]
fn positions_stay_finite_in_long_episodes_with_extreme_networks() {
    let cfg = BattleConfig {
        steps: 20_000,
        ..BattleConfig::default()
    };
    // A straight runner: no turn, thrust saturated backward (away from the opponent).
    let mut runner = extreme(1.0);
    runner.links = vec![
        LinkDesc {
            source: 0,
            target: 201,
            weight: -MAX_WEIGHT,
        },
        LinkDesc {
            source: 201,
            target: 201,
            weight: MAX_WEIGHT,
        },
    ];
    let nets = Arc::new(vec![
        extreme(1.0).compile(N_INPUTS).unwrap(),
        extreme(-1.0).compile(N_INPUTS).unwrap(),
        runner.compile(N_INPUTS).unwrap(),
    ]);
    let specs: Vec<EpisodeSpec> = (0..6)
        .map(|i| EpisodeSpec {
            task: if i % 2 == 0 {
                Task::Fight
            } else {
                Task::Flight
            },
            // A standing fighter lets the monsters live through the whole long episode.
            level_speed: if i % 2 == 0 { 0.0 } else { 1.0 },
            networks: [(i / 2) as u32; 4],
            seed: i as u64,
            trace: true,
        })
        .collect();
    let (outs, _) = run_batch(&cfg, nets, &specs, false).unwrap();
    let steps: Vec<u32> = outs.iter().map(|o| o.steps_run).collect();
    assert!(
        steps.iter().filter(|&&s| s == 20_000).count() >= 2,
        "too few long episodes: {steps:?}"
    );
    let far = outs[4]
        .trace
        .as_ref()
        .unwrap()
        .frames
        .last()
        .unwrap()
        .monsters[0]
        .x
        .abs();
    assert!(far > 10_000.0, "the runner stayed near the start: {far}");
    for out in &outs {
        let tr = out.trace.as_ref().unwrap();
        for f in &tr.frames {
            assert!(
                f.opponent.x.is_finite()
                    && f.opponent.y.is_finite()
                    && f.opponent.heading.is_finite()
            );
            for m in &f.monsters {
                assert!(
                    m.x.is_finite() && m.y.is_finite() && m.heading.is_finite(),
                    "t {}",
                    f.t
                );
                for v in m.inputs.iter().flatten().chain(m.outputs.iter().flatten()) {
                    assert!(v.is_finite() && (-1.0..=1.0).contains(v), "t {}: {v}", f.t);
                }
            }
        }
        assert!(out.objectives.iter().all(|v| v.is_finite()));
        // Saturated tanh outputs are finite: nothing had to be counted as 0.
        assert_eq!(out.non_finite_outputs, 0);
    }
}

#[test]
fn non_finite_outputs_count_as_zero_and_are_counted() {
    // The move stage and the brain treat a non-finite output as 0.
    assert_eq!(sanitize(f32::NAN), (0.0, true));
    assert_eq!(sanitize(f32::INFINITY), (0.0, true));
    assert_eq!(sanitize(0.5), (0.5, false));
    assert_eq!(sanitize(3.0), (1.0, false));
    let cfg = BattleConfig::default();
    let mut body = Body {
        pos: Vec2::new(1.0, 2.0),
        heading: 0.3,
    };
    let mut kb = Knockback::default();
    move_body(
        &cfg,
        &mut body,
        &mut kb,
        &Action {
            turn: f32::NAN,
            thrust: f32::NEG_INFINITY,
            mode: 0,
        },
        2.0,
    );
    assert_eq!(
        body,
        Body {
            pos: Vec2::new(1.0, 2.0),
            heading: 0.3
        }
    );
}
