//! A sensor beyond the Battle 38, defined outside the engine: where a monster's own start slot
//! is (its distance, scaled by the spawn distance and capped at 1, and its bearing over pi).
//! Registered, it takes inputs 38 and 39, and networks made for it have
//! `mmevo::world::n_inputs()` = 40 inputs.
//!
//! Everything the sensor is lives in this file; the engine learns of it by one line,
//! `mmevo::world::register_sensor(&START_SLOT)` (in [`start_slot`]). `cargo run --release
//! --example new_sensor` measures what the per-monster path that registered sensors take costs
//! against the Battle sensors' fused path; `cargo test --example new_sensor` runs the tests
//! below (`cargo test --workspace` runs them too).

use mmevo::world::geometry::bearing;
use mmevo::world::sensors::SenseContext;
use mmevo::world::{ExtraSensor, start_pos};
use std::f32::consts::PI;
use std::ops::Range;

/// The sensor's declaration.
pub static START_SLOT: ExtraSensor = ExtraSensor {
    name: "start_slot",
    width: 2,
    sense: start_slot_inputs,
};

/// The monster's own start slot: distance over the spawn distance (at most 1), bearing over pi.
fn start_slot_inputs(c: &SenseContext, out: &mut [f32]) {
    let slot = start_pos(c.cfg, c.slot);
    let scale = c.cfg.spawn_distance.max(1.0);
    out[0] = (c.me.pos.distance(slot) / scale).min(1.0);
    out[1] = bearing(c.me.pos, c.me.heading, slot) / PI;
}

/// Registers the sensor (once; again gives the same inputs) and returns its inputs.
pub fn start_slot() -> Range<usize> {
    mmevo::world::register_sensor(&START_SLOT)
}

/// `episodes` Fight episodes of level speed 0.9 over `nets` networks, a network a team.
pub fn specs(episodes: usize, nets: usize) -> Vec<mmevo::world::EpisodeSpec> {
    (0..episodes)
        .map(|i| mmevo::world::EpisodeSpec {
            task: mmevo::world::Task::Fight,
            level_speed: 0.9,
            networks: [(i % nets) as u32; 4],
            seed: 1000 + i as u64,
            trace: false,
        })
        .collect()
}

/// The bench's random networks of evolved size (8 hidden nodes, 60 links, 10 recurrent), over
/// `n_inputs` inputs.
pub fn networks(n_inputs: usize, count: usize) -> Vec<mmevo::world::CompiledNetwork> {
    use rand::SeedableRng;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    (0..count)
        .map(|_| {
            mmevo::world::random_network(&mut rng, n_inputs, 8, 60, 10)
                .compile(n_inputs)
                .expect("a valid network")
        })
        .collect()
}

/// Monster-steps per second of `specs` over `nets`, the median of `repeat` plays.
fn rate(nets: Vec<mmevo::world::CompiledNetwork>, specs: &[mmevo::world::EpisodeSpec]) -> f64 {
    let cfg = mmevo::world::BattleConfig::default();
    let nets = std::sync::Arc::new(nets);
    let mut rates: Vec<f64> = (0..5)
        .map(|_| {
            let (_, s) = mmevo::world::run_batch(&cfg, nets.clone(), specs, true).expect("plays");
            s.monster_steps as f64 / s.run_seconds
        })
        .collect();
    rates.sort_by(f64::total_cmp);
    rates[2]
}

#[cfg_attr(test, allow(dead_code))]
fn main() {
    let threads = mmevo::world::init_threads(0);
    let n = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    let specs = specs(n, 104);
    // A warm-up batch: the first batch a process plays is slower.
    rate(networks(mmevo::world::N_INPUTS, 104), &specs[..n.min(200)]);
    let battle = rate(networks(mmevo::world::N_INPUTS, 104), &specs);
    let inputs = start_slot();
    let extra = rate(networks(mmevo::world::n_inputs(), 104), &specs);
    println!(
        "{n} Fight episodes, 600 steps, 104 random networks, {threads} threads, median of 5:\n\
         Battle 38 inputs (fused path):           {:.2} M monster-steps/s\n\
         + start_slot (inputs {inputs:?}, per-monster path): {:.2} M monster-steps/s ({:.1}x slower)",
        battle / 1e6,
        extra / 1e6,
        battle / extra
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmevo::world::{
        Arbitration, BattleConfig, CompiledNetwork, LinkDesc, ModeDesc, N_INPUTS, NetworkDesc,
        NodeDesc, NodeKind, n_inputs, run_batch, run_batch_in_worlds,
    };
    use std::sync::Arc;

    /// A one-mode network over `inputs` inputs: `tanh` of the weighted inputs for the turn, and
    /// full thrust (input 0 is the bias).
    fn net(inputs: usize, turn: &[(u32, f32)]) -> CompiledNetwork {
        let (t, th) = (inputs as u32, inputs as u32 + 1);
        let mut nodes: Vec<NodeDesc> = (0..inputs as u32)
            .map(|id| NodeDesc {
                id,
                kind: NodeKind::Input,
            })
            .collect();
        for id in [t, th] {
            nodes.push(NodeDesc {
                id,
                kind: NodeKind::Output,
            });
        }
        let mut links: Vec<LinkDesc> = turn
            .iter()
            .map(|&(source, weight)| LinkDesc {
                source,
                target: t,
                weight,
            })
            .collect();
        links.push(LinkDesc {
            source: 0,
            target: th,
            weight: 20.0,
        });
        NetworkDesc {
            nodes,
            links,
            modes: vec![ModeDesc {
                turn: t,
                thrust: th,
                preference: None,
            }],
            arbitration: Arbitration::Preference,
        }
        .compile(inputs)
        .unwrap()
    }

    const TURN: [(u32, f32); 3] = [(1, 0.7), (12, -0.4), (24, 1.3)];

    #[test]
    fn the_registered_sensor_takes_the_inputs_after_the_battle_38() {
        assert_eq!(start_slot(), N_INPUTS..N_INPUTS + 2);
        assert_eq!(start_slot(), 38..40, "registering again changes nothing");
        assert_eq!(n_inputs(), 40);
        let cfg = BattleConfig::default();
        // A network of 39 inputs fits neither the Battle sensors nor all of them.
        let err = run_batch(&cfg, Arc::new(vec![net(39, &TURN)]), &specs(1, 1), false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("38 (the Battle sensors) or 40"), "{err}");
    }

    #[test]
    fn the_per_monster_path_gives_the_battle_inputs_the_bits_of_the_fused_path() {
        start_slot();
        let cfg = BattleConfig::default();
        let specs = specs(60, 3);
        let battle = (0..3).map(|k| net(N_INPUTS, &TURN[..k + 1])).collect();
        let wider = (0..3).map(|k| net(n_inputs(), &TURN[..k + 1])).collect();
        let (a, _) = run_batch(&cfg, Arc::new(battle), &specs, false).unwrap();
        let (b, _) = run_batch(&cfg, Arc::new(wider), &specs, false).unwrap();
        assert_eq!(a, b, "the same links, two inputs more that nothing reads");
    }

    #[test]
    fn networks_reading_the_sensor_play_otherwise_and_deterministically() {
        start_slot();
        let cfg = BattleConfig::default();
        let specs = specs(60, 3);
        let reading = |w: f32| -> Arc<Vec<CompiledNetwork>> {
            Arc::new(vec![
                net(n_inputs(), &[(38, w), (39, 3.0)]),
                net(n_inputs(), &[(39, -w)]),
                net(N_INPUTS, &TURN),
            ])
        };
        let (a, _) = run_batch(&cfg, reading(2.0), &specs, false).unwrap();
        let (b, _) = run_batch_in_worlds(&cfg, reading(2.0), &specs, true, 7).unwrap();
        assert_eq!(a, b, "however the batch is cut and shared");
        let (c, _) = run_batch(&cfg, reading(-2.0), &specs, false).unwrap();
        assert_ne!(a, c, "the networks read the sensor");
        // The sensor itself, for a monster on its slot and one away from it.
        let row = mmevo::world::EpisodeRow::new(
            mmevo::world::Task::Fight,
            Default::default(),
            Default::default(),
        );
        let mut out = [9.0; 2];
        let me = mmevo::world::Body {
            pos: start_pos(&cfg, 1),
            heading: 0.0,
        };
        let ctx = |me| SenseContext {
            cfg: &cfg,
            rays: &[mmevo::world::Vec2::X; 5],
            row: &row,
            slot: 1,
            me,
        };
        start_slot_inputs(&ctx(&me), &mut out);
        assert_eq!(out[0], 0.0);
        let far = mmevo::world::Body {
            pos: start_pos(&cfg, 1) + mmevo::world::Vec2::new(-1000.0, 0.0),
            heading: 0.0,
        };
        start_slot_inputs(&ctx(&far), &mut out);
        assert_eq!(out, [1.0, 0.0]);
    }
}
