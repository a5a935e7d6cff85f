use glam::Vec2;
use mmevo_systems::*;
use std::sync::Arc;

fn net(turn: &[(u32, f32)], thrust: &[(u32, f32)]) -> CompiledNetwork {
    let mut nodes: Vec<NodeDesc> = (0..38)
        .map(|i| NodeDesc {
            id: i,
            kind: NodeKind::Input,
        })
        .collect();
    nodes.push(NodeDesc {
        id: 38,
        kind: NodeKind::Output,
    });
    nodes.push(NodeDesc {
        id: 39,
        kind: NodeKind::Output,
    });
    let mut links = vec![];
    for &(s, w) in turn {
        links.push(LinkDesc {
            source: s,
            target: 38,
            weight: w,
        });
    }
    for &(s, w) in thrust {
        links.push(LinkDesc {
            source: s,
            target: 39,
            weight: w,
        });
    }
    NetworkDesc {
        nodes,
        links,
        modes: vec![ModeDesc {
            turn: 38,
            thrust: 39,
            preference: None,
        }],
        arbitration: Arbitration::Preference,
    }
    .compile(38)
    .unwrap()
}

fn play(
    cfg: &BattleConfig,
    nets: Vec<CompiledNetwork>,
    task: Task,
    level: f32,
    networks: [u32; 4],
    seed: u64,
) -> EpisodeOutcome {
    let (mut o, _) = run_batch(
        cfg,
        Arc::new(nets),
        &[EpisodeSpec {
            task,
            level_speed: level,
            networks,
            seed,
            trace: true,
        }],
        false,
    )
    .unwrap();
    o.remove(0)
}

#[test]
fn explore() {
    let cfg = BattleConfig {
        bat_length: 0.0,
        steps: 100,
        ..Default::default()
    };
    let o = play(
        &cfg,
        vec![net(&[], &[(0, 20.0)])],
        Task::Fight,
        0.0,
        [0; 4],
        1,
    );
    let tr = o.trace.as_ref().unwrap();
    for f in &tr.frames {
        if !f.events.is_empty() || f.t % 10 == 0 || (20..34).contains(&f.t) || f.t > 58 && f.t < 63
        {
            println!(
                "t={} opp=({:.3},{:.3},{:.3}) hp={} kb={} ph={} m0=({},{}) m2=({},{}) ev={:?}",
                f.t,
                f.opponent.x,
                f.opponent.y,
                f.opponent.heading,
                f.opponent.hp,
                f.opponent.knockback,
                f.opponent.swing_phase,
                f.monsters[0].x,
                f.monsters[0].y,
                f.monsters[2].x,
                f.monsters[2].y,
                f.events
            );
        }
    }
    println!(
        "{:?} {} {:?} {:?}",
        o.end, o.steps_run, o.objectives, o.time_alive
    );
    let cfg = BattleConfig {
        steps: 100,
        ..Default::default()
    };
    let o = play(
        &cfg,
        vec![net(&[], &[(0, 20.0)])],
        Task::Flight,
        0.0,
        [0; 4],
        1,
    );
    let tr = o.trace.as_ref().unwrap();
    for f in &tr.frames {
        if f.t >= 19 {
            println!(
                "t={} opp=({},{},{:.3}) hp={} kb={} m2=({},{}) ev={:?}",
                f.t,
                f.opponent.x,
                f.opponent.y,
                f.opponent.heading,
                f.opponent.hp,
                f.opponent.knockback,
                f.monsters[2].x,
                f.monsters[2].y,
                f.events
            );
        }
    }
    println!("{:?} {} {:?}", o.end, o.steps_run, o.objectives);
    // deaths
    for seed in 0..5 {
        let cfg = BattleConfig {
            damage: 50,
            ..Default::default()
        };
        let o = play(&cfg, vec![net(&[], &[])], Task::Fight, 1.0, [0; 4], seed);
        println!(
            "deaths seed {seed}: {:?} {} {:?} {:?}",
            o.end, o.steps_run, o.objectives, o.time_alive
        );
    }
    for lvl in [0.0f32, 0.4, 1.0] {
        for seed in 0..10 {
            let cfg = BattleConfig::default();
            let o = play(
                &cfg,
                vec![net(&[(2, 6.0)], &[(0, 20.0)])],
                Task::Fight,
                lvl,
                [0; 4],
                seed,
            );
            let tr = o.trace.as_ref().unwrap();
            let deaths: Vec<u32> = tr
                .frames
                .iter()
                .filter(|f| f.events.iter().any(|e| e.kind == "monster_death"))
                .map(|f| f.t)
                .collect();
            let resp: Vec<u32> = tr
                .frames
                .iter()
                .filter(|f| f.events.iter().any(|e| e.kind == "respawn"))
                .map(|f| f.t)
                .collect();
            let bats = tr
                .frames
                .iter()
                .map(|f| f.events.iter().filter(|e| e.kind == "bat_hit").count())
                .sum::<usize>();
            println!(
                "homing lvl {lvl} seed {seed}: {:?} {} {:?} deaths {:?} resp {:?} bats {bats}",
                o.end, o.steps_run, o.objectives, deaths, resp
            );
        }
    }
    let _ = Vec2::ZERO;
}
