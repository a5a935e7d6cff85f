//! Building a batch's world: the checks, then one entity per episode with its row, senses,
//! brains and task marker, and the world's resources.

use super::Batch;
use super::schedule::{FusedStep, StepPlan, fused_step};
use super::traces::blank_traces;
use crate::base::N_INPUTS;
use crate::base::components::*;
use crate::base::config::{BattleConfig, FieldError, Task, check_level_speed};
use crate::base::episode::EpisodeSpec;
use crate::base::resources::{Config, Parallel};
use crate::base::table::{EpisodeRow, MonsterView, OpponentView};
use crate::fast::arena::{InputReads, Networks};
use crate::fast::sense::{BATTLE_SENSORS, Rays, blocks_cover, extra_sensors, n_inputs};
use crate::rules::network::CompiledNetwork;
use crate::rules::sensors::ray_rotations;
use crate::rules::start::{draw_heading, start_heading, start_pos};
use crate::stages::{ExtraSensors, Finished};
use bevy_ecs::prelude::*;
use glam::Vec2;
use rand::SeedableRng;
use std::sync::Arc;
use std::time::Instant;

/// Fewest episodes for which a world steps in parallel.
pub const MIN_PARALLEL_EPISODES: usize = 512;

/// Checks a batch: the configuration, every episode's level speed and networks.
pub(super) fn validate(
    cfg: &BattleConfig,
    networks: &[CompiledNetwork],
    episodes: &[EpisodeSpec],
) -> Result<(), FieldError> {
    cfg.validate()?;
    let all = n_inputs();
    for (i, e) in episodes.iter().enumerate() {
        check_level_speed(e.level_speed)
            .map_err(|err| FieldError::new(format!("episodes[{i}].level_speed"), err.message))?;
        for (s, &n) in e.networks.iter().enumerate() {
            let Some(net) = networks.get(n as usize) else {
                return Err(FieldError::new(
                    format!("episodes[{i}].networks[{s}]"),
                    format!(
                        "network {n} does not exist: the batch has {}",
                        networks.len()
                    ),
                ));
            };
            if net.n_inputs() != N_INPUTS && net.n_inputs() != all {
                let provide = if all == N_INPUTS {
                    format!("{N_INPUTS}")
                } else {
                    format!("{N_INPUTS} (the Battle sensors) or {all} (with the registered ones)")
                };
                return Err(FieldError::new(
                    format!("episodes[{i}].networks[{s}]"),
                    format!(
                        "network {n} has {} inputs; the Battle tasks provide {provide}",
                        net.n_inputs()
                    ),
                ));
            }
        }
    }
    if episodes.len() > u32::MAX as usize {
        return Err(FieldError::new(
            "episodes",
            "too many episodes in one batch",
        ));
    }
    Ok(())
}

impl Batch {
    /// Builds the world: one entity per episode, carrying its row (its four monsters and its
    /// opponent), its team's senses and brains, and its task's marker.
    pub fn new(
        cfg: &BattleConfig,
        networks: Arc<Vec<CompiledNetwork>>,
        episodes: &[EpisodeSpec],
        parallel: bool,
    ) -> Result<Batch, FieldError> {
        let t0 = Instant::now();
        validate(cfg, &networks, episodes)?;
        Ok(Batch::build(cfg, networks, episodes, parallel, t0))
    }

    /// Builds the world of episodes already validated; `t0` is when building began.
    pub(super) fn build(
        cfg: &BattleConfig,
        networks: Arc<Vec<CompiledNetwork>>,
        episodes: &[EpisodeSpec],
        parallel: bool,
        t0: Instant,
    ) -> Batch {
        let mut world = World::new();
        // One episode's components; its task's marker is added by kind below, and its trace
        // goes into the `Traces` resource.
        let bundle = |i: usize, spec: &EpisodeSpec| {
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(spec.seed);
            let heading = draw_heading(&mut rng);
            let ep = EpisodeId(i as u32);
            let monsters = std::array::from_fn(|s| MonsterView {
                pos: start_pos(cfg, s),
                heading: start_heading(cfg, s),
                alive: true,
                hp: cfg.health,
                knockback: 0,
                invulnerable: false,
            });
            let nets = spec.networks;
            let net = |s: usize| &networks[nets[s] as usize];
            let state = if nets.iter().all(|&n| n == nets[0]) {
                TeamState::Lanes(vec![[0.0; 4]; net(0).n_nodes()])
            } else {
                TeamState::Slots(std::array::from_fn(|s| vec![0.0; net(s).n_nodes()]))
            };
            let row = EpisodeRow {
                task: spec.task,
                level_speed: spec.level_speed,
                seed: spec.seed,
                running: true,
                steps_run: 0,
                end: None,
                monsters,
                opponent: OpponentView {
                    pos: Vec2::ZERO,
                    heading,
                    hp: cfg.health,
                    knockback: 0,
                    invulnerable: false,
                    has_bat: spec.task == Task::Fight,
                    swing_phase: 0,
                    sweep: None,
                },
                events: StepEvents::default(),
                damage_dealt: 0,
                death_step: [None; 4],
                damage_taken: [0; 4],
                opponent_speed: spec.level_speed * cfg.monster_speed,
                opponent_action: Action::default(),
                rng,
            };
            (
                Team,
                ep,
                TeamSenses::default(),
                TeamBrain {
                    nets,
                    state,
                    rngs: std::array::from_fn(|s| MonsterRng::new(spec.seed, s)),
                    actions: [Action::default(); 4],
                    mode_usage: ModeUsage::new(std::array::from_fn(|s| net(s).modes().len())),
                    non_finite_outputs: [0; 4],
                },
                row,
            )
        };
        // The episodes of each kind (task, traced or not) spawned together, each with its
        // markers in its bundle, in the batch's order within a kind and the kinds in the order
        // they first appear: each kind's table holds the rows in the order spawning them one by
        // one gave, without moving each row to another table for its marker (a third of the
        // build's time). Every episode's outcome depends on its own row only. (Dropping the
        // iterator `spawn_batch` returns spawns what it has not yet spawned.)
        let mut plan = StepPlan {
            extra: episodes
                .iter()
                .flat_map(|e| e.networks)
                .any(|n| networks[n as usize].n_inputs() > N_INPUTS),
            tasks: Vec::new(),
        };
        let mut kinds: Vec<(Task, bool)> = Vec::with_capacity(4);
        for spec in episodes {
            if !kinds.contains(&(spec.task, spec.trace)) {
                kinds.push((spec.task, spec.trace));
            }
        }
        for &kind in &kinds {
            let of_kind = episodes
                .iter()
                .enumerate()
                .filter(|(_, spec)| (spec.task, spec.trace) == kind)
                .map(|(i, spec)| bundle(i, spec));
            match kind {
                (Task::Fight, false) => drop(world.spawn_batch(of_kind.map(|b| (b, Fighter)))),
                (Task::Flight, false) => drop(world.spawn_batch(of_kind.map(|b| (b, Prey)))),
                (Task::Fight, true) => {
                    drop(world.spawn_batch(of_kind.map(|b| (b, Fighter, Traced))))
                }
                (Task::Flight, true) => drop(world.spawn_batch(of_kind.map(|b| (b, Prey, Traced)))),
                (Task::Registered(t), traced) => {
                    let spawned: Vec<Entity> = if traced {
                        world
                            .spawn_batch(of_kind.map(|b| (b, Registered, Traced)))
                            .collect()
                    } else {
                        world
                            .spawn_batch(of_kind.map(|b| (b, Registered)))
                            .collect()
                    };
                    let def = crate::base::task::def(t);
                    for e in spawned {
                        def.spawn(&mut world.entity_mut(e));
                    }
                    plan.tasks.push(t);
                }
            }
        }
        let traces = blank_traces(episodes);
        let active = traces.active;
        world.insert_resource(traces);
        world.insert_resource(Finished {
            outcomes: vec![None; episodes.len()],
            running: episodes.len(),
            monster_steps: 0,
        });
        world.insert_resource(Config(cfg.clone()));
        world.insert_resource(Rays(ray_rotations(cfg)));
        let networks = Networks::new(networks);
        world.insert_resource(InputReads::new(
            episodes.iter().map(|e| (e.networks, e.trace)),
            &networks,
        ));
        world.insert_resource(networks);
        world.insert_resource(crate::fast::wide::Vectors(crate::fast::wide::path()));
        // Below a few hundred episodes the work per stage is smaller than the cost of handing
        // it to other threads (a generation of 52 homogeneous genomes ran 1.8 times slower on
        // 2 threads than on 1), so small worlds step on one thread. Results are the same.
        let on_pool = parallel && episodes.len() >= MIN_PARALLEL_EPISODES;
        world.insert_resource(Parallel(on_pool));
        world.insert_resource(crate::fast::think::HeldGroups::default());
        world.insert_resource(crate::fast::think::GroupOrder::new(
            episodes.iter().map(|e| (e.networks, e.trace)),
        ));
        plan.tasks.sort_unstable();
        plan.tasks.dedup();
        if plan.extra {
            world.insert_resource(ExtraSensors(extra_sensors()));
        }
        // Registered tasks and sensors are played by a schedule of the step's stages; a world
        // of the built-in tasks and sensors alone keeps its fused systems.
        let plain = !plan.extra && plan.tasks.is_empty();
        let fuse = plain && !on_pool && blocks_cover(&BATTLE_SENSORS);
        let fused = if fuse {
            FusedStep::systems(&mut world, active > 0)
        } else {
            FusedStep::Schedule(Box::new(fused_step(!on_pool, active > 0, &plan)))
        };
        Batch {
            world,
            stages: Vec::new(),
            fused,
            plan,
            build_seconds: t0.elapsed().as_secs_f64(),
            episodes: episodes.len(),
        }
    }
}
