//! Helpers of the tests: the reference episode lives in the library
//! (`mmevo_systems::rules::reference`); random networks and episodes to play it on are here.

#![allow(dead_code)]

pub use mmevo_systems::rules::reference::*;
use mmevo_systems::*;
use rand::Rng;

/// A random network of random size: 0-12 hidden nodes, up to 80 links (some recurrent),
/// 1-3 modes with preference neurons; half of them charge at the opponent, so episodes see
/// contacts, deaths and respawns. Arbitration: with several modes multitask (1 in 5), softmax
/// (2 in 5, at 0.25 or a random temperature) or preference; a single mode is sometimes softmax
/// too (no draw).
pub fn random_desc(rng: &mut impl Rng) -> NetworkDesc {
    let hidden = rng.random_range(0..13usize);
    let modes = rng.random_range(1..4usize);
    let mut nodes: Vec<NodeDesc> = (0..38)
        .map(|i| NodeDesc {
            id: i,
            kind: NodeKind::Input,
        })
        .collect();
    let mut next = 1000u32;
    for _ in 0..hidden {
        nodes.push(NodeDesc {
            id: next,
            kind: NodeKind::Hidden,
        });
        next += 1;
    }
    let mut mode_descs = Vec::new();
    for _ in 0..modes {
        let ids: Vec<u32> = (0..3).map(|k| next + k).collect();
        next += 3;
        for &id in &ids {
            nodes.push(NodeDesc {
                id,
                kind: NodeKind::Output,
            });
        }
        mode_descs.push(ModeDesc {
            turn: ids[0],
            thrust: ids[1],
            preference: if modes > 1 { Some(ids[2]) } else { None },
        });
    }
    let n = nodes.len();
    let mut links = Vec::new();
    for _ in 0..rng.random_range(0..80usize) {
        let t = rng.random_range(38..n);
        let s = rng.random_range(0..n);
        links.push(LinkDesc {
            source: nodes[s].id,
            target: nodes[t].id,
            weight: rng.random_range(-3.0..3.0),
        });
    }
    if rng.random_bool(0.5) {
        for m in &mode_descs {
            links.push(LinkDesc {
                source: 2,
                target: m.turn,
                weight: rng.random_range(2.0..8.0),
            });
            links.push(LinkDesc {
                source: 0,
                target: m.thrust,
                weight: rng.random_range(0.5..3.0),
            });
        }
    }
    NetworkDesc {
        nodes,
        links,
        modes: mode_descs,
        arbitration: match rng.random_range(0..5) {
            0 if modes > 1 => Arbitration::Multitask,
            1 => Arbitration::softmax(),
            2 => Arbitration::Softmax {
                temperature: rng.random_range(0.01..2.0),
            },
            _ => Arbitration::Preference,
        },
    }
}

/// A random episode of a random task and level over `n_nets` networks.
pub fn random_spec(rng: &mut impl Rng, n_nets: usize, trace: bool) -> EpisodeSpec {
    let levels = [0.0, 0.4, 0.8, 0.9, 0.95, 1.0];
    EpisodeSpec {
        task: if rng.random_bool(0.5) {
            Task::Fight
        } else {
            Task::Flight
        },
        level_speed: if rng.random_bool(0.5) {
            levels[rng.random_range(0..6)]
        } else {
            rng.random_range(0.0..=1.0)
        },
        // Half the teams share one network (the world activates them in lanes), half mix.
        networks: if rng.random_bool(0.5) {
            [rng.random_range(0..n_nets as u32); 4]
        } else {
            std::array::from_fn(|_| rng.random_range(0..n_nets as u32))
        },
        seed: rng.random(),
        trace,
    }
}
