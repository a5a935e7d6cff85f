//! The batch: many episodes in one `World`, stepped stage by stage until the last one ends.

use crate::base::N_INPUTS;
use crate::base::components::*;
use crate::base::config::{BattleConfig, FieldError, Task, check_level_speed};
use crate::base::episode::{EpisodeOutcome, EpisodeSpec};
use crate::base::resources::{Config, Parallel};
use crate::base::table::{EpisodeRow, MonsterView, OpponentView};
use crate::base::trace::Trace;
use crate::fast::arena::{InputReads, Networks};
use crate::fast::sense::{BATTLE_SENSORS, Rays, blocks_cover, extra_sensors, n_inputs};
use crate::rules::network::CompiledNetwork;
use crate::rules::sensors::ray_rotations;
use crate::rules::start::{draw_heading, start_heading, start_pos};
use crate::stages::{self, ExtraSensors, Finished, Traces, act, trace_inputs};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{
    IntoScheduleConfigs, ScheduleConfigs, ScheduleLabel, SingleThreadedExecutor,
};
use bevy_ecs::system::ScheduleSystem;
use glam::Vec2;
use rand::SeedableRng;
use std::sync::Arc;
use std::time::Instant;

/// Counters of a batch run, like rapier's per-stage timings.
#[derive(Clone, Debug, Default)]
pub struct BatchStats {
    pub episodes: usize,
    pub steps: u32,
    pub monster_steps: u64,
    pub build_seconds: f64,
    pub run_seconds: f64,
    /// Seconds spent in each stage, in step order; empty unless the batch was timed
    /// ([`Batch::timed`]).
    pub stage_seconds: Vec<(&'static str, f64)>,
    /// Bytes of component data per episode (networks aside), with the fused stage's held rows;
    /// for a batch of several worlds, the most any world took.
    pub bytes_per_episode: usize,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, ScheduleLabel)]
struct StageLabel(&'static str);

/// One stage of the step: a named schedule of systems, timed as a unit.
struct Stage {
    name: &'static str,
    schedule: Schedule,
    seconds: f64,
}

/// What a world plays beyond the built-in step: registered tasks, and sensors beyond the
/// Battle 38. Both are decided per world, when it is built.
#[derive(Clone, Debug, Default)]
struct StepPlan {
    /// Some network of the world has more inputs than the Battle sensors write: its teams are
    /// sensed and think by [`stages::sense_think_extra`].
    extra: bool,
    /// The registered tasks ([`crate::base::task`]) the world's episodes play.
    tasks: Vec<u8>,
}

/// The systems of one step, stage by stage, in the order of battle.md ("One step, in order"),
/// in one place. The fused schedule and the timed stages are both built from this list. A
/// world with registered tasks plays their systems after the built-in stages (which skip
/// their episodes), and then settles their episodes.
fn step_systems(plan: &StepPlan) -> Vec<(&'static str, ScheduleConfigs<ScheduleSystem>)> {
    let mut systems = vec![
        // 1. Sense, from the start-of-step state in the rows.
        ("sense", stages::sense.into_configs()),
        // 2. Think.
        ("think", stages::think.into_configs()),
        ("trace_inputs", trace_inputs.into_configs()),
        // 3. Decide the opponent's action from the same state.
        ("decide", stages::decide.into_configs()),
        // 4. Move every agent; the fighter's swing advances.
        ("move", stages::move_agents.into_configs()),
        // 5-7. Bat and contact hits, opponent respawn; the hits land on monsters, and respawn
        // resets them.
        ("strike", stages::strike.into_configs()),
        // 7-9. Deaths, end checks, flags for the next step.
        ("settle", stages::settle.into_configs()),
    ];
    if plan.extra {
        systems.splice(
            0..2,
            [("sense_think", stages::sense_think_extra.into_configs())],
        );
    }
    for &t in &plan.tasks {
        let def = crate::base::task::def(t);
        systems.push((def.name(), def.systems()));
    }
    if !plan.tasks.is_empty() {
        systems.push((
            "settle_registered",
            stages::settle_registered.into_configs(),
        ));
    }
    systems
}

/// A schedule that runs its systems on the calling thread.
fn one_thread_schedule(label: &'static str) -> Schedule {
    let mut schedule = Schedule::new(StageLabel(label));
    schedule.set_executor(SingleThreadedExecutor::new());
    schedule
}

/// Each stage of the step as its own schedule, so that each can be timed.
fn step_stages(plan: &StepPlan) -> Vec<Stage> {
    step_systems(plan)
        .into_iter()
        .map(|(name, systems)| {
            let mut schedule = one_thread_schedule(name);
            schedule.add_systems(systems);
            Stage {
                name,
                schedule,
                seconds: 0.0,
            }
        })
        .collect()
}

/// The position of a stage in the fused schedule.
#[derive(Clone, Debug, PartialEq, Eq, Hash, SystemSet)]
struct StageSet(usize);

/// The whole step as one schedule: the stages in order, with no timer between them. It saves a
/// schedule run and two clock readings per stage and world-step, and keeps timers out of the
/// measured throughput. A world stepped on one thread whose sensors the blocks compute does not
/// use it: it runs its fused systems directly ([`FusedStep::Systems`]). The outcomes are the same
/// as stage by stage (tested). A world that traces no episode leaves out the stage that records
/// the traces' inputs (one system run a step fewer).
fn fused_step(fuse_act: bool, traced: bool, plan: &StepPlan) -> Schedule {
    let mut schedule = one_thread_schedule("step");
    let mut systems = step_systems(plan);
    if !traced {
        systems.retain(|(name, _)| *name != "trace_inputs");
    }
    if fuse_act {
        let at = systems
            .iter()
            .position(|(name, _)| *name == "decide")
            .expect("the step decides");
        let names: Vec<_> = systems.drain(at..at + 4).map(|(name, _)| name).collect();
        debug_assert_eq!(names, ["decide", "move", "strike", "settle"]);
        systems.insert(at, ("act", act.into_configs()));
    }
    for (i, (_, systems)) in systems.into_iter().enumerate() {
        let systems = systems.in_set(StageSet(i));
        if i == 0 {
            schedule.add_systems(systems);
        } else {
            schedule.add_systems(systems.after(StageSet(i - 1)));
        }
    }
    schedule
}

/// The untimed step of a world.
enum FusedStep {
    /// The stages in one schedule ([`fused_step`]).
    Schedule(Box<Schedule>),
    /// A world stepped on one thread whose sensors the blocks compute: the fused sense and
    /// think ([`stages::sense_think`]), the trace inputs if the world traces episodes,
    /// and the fused act ([`act`]), run one after the other without a schedule (each applies
    /// its commands as it ends), in the stages' order; a schedule's executor is a cost of its own
    /// in every step, felt most in the worlds of a small batch.
    Systems(Vec<Box<dyn System<In = (), Out = ()>>>),
}

impl FusedStep {
    /// The fused systems for `world`, initialized.
    fn systems(world: &mut World, traced: bool) -> FusedStep {
        let mut systems: Vec<Box<dyn System<In = (), Out = ()>>> =
            vec![Box::new(IntoSystem::into_system(stages::sense_think))];
        if traced {
            systems.push(Box::new(IntoSystem::into_system(trace_inputs)));
        }
        systems.push(Box::new(IntoSystem::into_system(act)));
        for system in &mut systems {
            system.initialize(world);
        }
        FusedStep::Systems(systems)
    }
}

/// Checks a batch: the configuration, every episode's level speed and networks.
fn validate(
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

/// A batch of episodes in one world.
pub struct Batch {
    world: World,
    /// The step stage by stage, timed; empty unless the batch is timed ([`Batch::timed`]).
    stages: Vec<Stage>,
    /// The step, untimed.
    fused: FusedStep,
    /// The registered tasks and sensors the step plays.
    plan: StepPlan,
    build_seconds: f64,
    episodes: usize,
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
    fn build(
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
        let traces: Vec<Option<Trace>> = episodes
            .iter()
            .map(|spec| {
                spec.trace.then(|| Trace {
                    task: spec.task.name().to_string(),
                    level_speed: spec.level_speed,
                    seed: spec.seed,
                    steps_run: 0,
                    end: String::new(),
                    frames: Vec::new(),
                    objectives: serde_json::Map::new(),
                })
            })
            .collect();
        let active = traces.iter().filter(|t| t.is_some()).count();
        world.insert_resource(Traces { traces, active });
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

    /// Episodes still running.
    pub fn running(&self) -> usize {
        self.world.resource::<Finished>().running
    }

    /// Times each stage of the step ([`BatchStats::stage_seconds`]), at the cost of a schedule
    /// and two clock readings per stage and step. Off by default; the results are the same
    /// either way (tested).
    pub fn timed(mut self, on: bool) -> Batch {
        self.stages = if on {
            step_stages(&self.plan)
        } else {
            Vec::new()
        };
        self
    }

    /// Runs the world's vector kernels on `path` instead of the widest path this processor
    /// has (see [`crate::fast::wide`]). Every path gives the same bits (tested), so only the speed
    /// changes. Panics if the processor does not run `path` ([`crate::fast::wide::runs`]).
    pub fn on_path(mut self, path: crate::fast::wide::Path) -> Batch {
        assert!(
            crate::fast::wide::runs(path),
            "this processor does not run the {} path",
            path.name()
        );
        self.world.insert_resource(crate::fast::wide::Vectors(path));
        self
    }

    /// Plays one step of every running episode.
    pub fn step(&mut self) {
        if self.stages.is_empty() {
            match &mut self.fused {
                FusedStep::Schedule(schedule) => schedule.run(&mut self.world),
                FusedStep::Systems(systems) => {
                    for system in systems.iter_mut() {
                        system
                            .run((), &mut self.world)
                            .expect("the step's resources are in the world");
                    }
                    // What a schedule's run does: keep old change ticks from wrapping (a
                    // no-op until enough ticks have passed).
                    self.world.check_change_ticks();
                }
            }
            return;
        }
        // The stages read every team's node values from its brain.
        crate::fast::think::flush_held(&mut self.world);
        for st in &mut self.stages {
            let t = Instant::now();
            st.schedule.run(&mut self.world);
            st.seconds += t.elapsed().as_secs_f64();
        }
    }

    /// Plays until every episode has ended; returns one outcome per episode, in order.
    pub fn run(mut self) -> (Vec<EpisodeOutcome>, BatchStats) {
        let t0 = Instant::now();
        let mut steps = 0;
        while self.running() > 0 {
            self.step();
            steps += 1;
        }
        let run_seconds = t0.elapsed().as_secs_f64();
        let bytes_per_episode = self.bytes_per_episode();
        let mut finished = self.world.remove_resource::<Finished>().expect("finished");
        let outcomes = finished
            .outcomes
            .iter_mut()
            .map(|o| o.take().expect("every episode ended"))
            .collect();
        let stats = BatchStats {
            episodes: self.episodes,
            steps,
            monster_steps: finished.monster_steps,
            build_seconds: self.build_seconds,
            run_seconds,
            stage_seconds: self.stages.iter().map(|s| (s.name, s.seconds)).collect(),
            bytes_per_episode,
        };
        (outcomes, stats)
    }

    /// Component and table bytes per episode, networks' shared arrays aside (brain state included,
    /// and the most the fused stage's held rows took, `fast::think::HeldGroups`, spread over the
    /// episodes).
    fn bytes_per_episode(&self) -> usize {
        use std::mem::size_of;
        let episode = size_of::<EpisodeId>()
            + size_of::<TeamSenses>()
            + size_of::<TeamBrain>()
            + size_of::<EpisodeRow>()
            + size_of::<Entity>();
        let nets = &self.world.resource::<Networks>().nets;
        let mean_state = if nets.is_empty() {
            0
        } else {
            // A slot's node values, and its mode counts unless they fit in its brain.
            let counts = |modes: usize| {
                if 4 * modes > crate::base::components::ModeUsage::INLINE {
                    modes * 4
                } else {
                    0
                }
            };
            nets.iter()
                .map(|n| n.n_nodes() * 4 + counts(n.modes().len()))
                .sum::<usize>()
                / nets.len()
        };
        4 * mean_state
            + episode
            + size_of::<Option<EpisodeOutcome>>()
            // Its place in the sense-and-think groups' order (`fast::think::GroupOrder`).
            + size_of::<(u32, u32, bool)>()
            + size_of::<u32>()
            + self.world.resource::<crate::fast::think::HeldGroups>().peak_bytes / self.episodes.max(1)
    }
}

/// Fewest episodes for which a world steps in parallel.
pub const MIN_PARALLEL_EPISODES: usize = 512;

/// Most episodes one world holds in [`run_batch`]. A step streams every component and table
/// row of the world through the cache, stage after stage, so a world whose data stays in the
/// core's cache between stages steps fastest; but each world-step also pays a fixed cost (a
/// bevy schedule run, and with timers one per stage), and the sense and think stages work on
/// blocks and groups of teams, which fill better in larger worlds. `docs/performance.md` has
/// the measurements (`mmevo bench --episodes 10000 --world-episodes W`). Episodes are independent, so the results are the same either way (tested).
pub const MAX_WORLD_EPISODES: usize = 256;

/// Plays a batch to the end; outcomes in the order of `episodes`. The batch is played as worlds
/// of at most [`MAX_WORLD_EPISODES`] episodes ([`world_sizes`]), each cut between two then
/// moved by up to a quarter of that to where the networks change ([`align_cuts`]). With
/// `parallel`, the worlds are shared out to the threads of [`crate::base::resources::init_threads`], each world
/// stepping on one thread (see [`run_batch_in_worlds`]).
pub fn run_batch(
    cfg: &BattleConfig,
    networks: Arc<Vec<CompiledNetwork>>,
    episodes: &[EpisodeSpec],
    parallel: bool,
) -> Result<(Vec<EpisodeOutcome>, BatchStats), FieldError> {
    run_batch_in_worlds(cfg, networks, episodes, parallel, MAX_WORLD_EPISODES)
}

/// The threads a parallel batch uses: the compute task pool's size, or 1 before there is one.
pub fn batch_threads() -> usize {
    bevy_tasks::ComputeTaskPool::try_get().map_or(1, |p| p.thread_num().max(1))
}

/// The world sizes a batch of `n` episodes is cut into: at most `world_episodes` each; on
/// `threads > 1` threads, a multiple of `threads` worlds of equal size (within one episode), so
/// every thread gets the same share. When that makes at least two worlds a thread, the last
/// `threads` of them are each cut in two halves (of at least one episode): the threads take the
/// largest worlds first ([`run_batch_on`]), so each ends on a half-size world and they finish
/// nearer together. Worlds of equal size do not take equal time (their episodes end at other
/// steps), so without the halves one thread can be left alone at the end of a small batch.
pub fn world_sizes(n: usize, world_episodes: usize, threads: usize) -> Vec<usize> {
    let w = world_episodes.max(1);
    if n == 0 {
        return Vec::new();
    }
    let mut k = n.div_ceil(w);
    if threads > 1 {
        k = k.div_ceil(threads) * threads;
        k = k.min(n);
    }
    let (base, extra) = (n / k, n % k);
    let equal = (0..k).map(|i| base + usize::from(i < extra));
    if threads < 2 || k < 2 * threads {
        return equal.collect();
    }
    let mut sizes = Vec::with_capacity(k + threads);
    for (i, s) in equal.enumerate() {
        if i < k - threads || s < 2 {
            sizes.push(s);
        } else {
            sizes.extend([s - s / 2, s / 2]);
        }
    }
    sizes
}

/// World sizes like `sizes` (which sum to the batch), but each cut between two worlds moved to
/// the nearest place `p` (at most `tol` episodes away; the earlier one of two as near) where
/// `boundary(p)` holds, if there is one: [`run_batch_on`] cuts where the episodes before and
/// after run other networks, so no network's teams are split between two worlds (a split
/// leaves a partly filled group on each side). Every world keeps at least one episode, and the
/// cuts stay in order.
pub fn align_cuts(sizes: &[usize], boundary: impl Fn(usize) -> bool, tol: usize) -> Vec<usize> {
    let n: usize = sizes.iter().sum();
    let mut cuts = Vec::with_capacity(sizes.len());
    let mut ideal = 0;
    let mut last = 0;
    for (i, &s) in sizes.iter().enumerate() {
        ideal += s;
        if i + 1 == sizes.len() {
            break;
        }
        // The cut must leave a world before it and room for one episode in each world after.
        let (lo, hi) = (last + 1, n - (sizes.len() - 1 - i));
        let mut cut = ideal.clamp(lo, hi);
        for d in 0..=tol {
            if ideal >= d && (lo..=hi).contains(&(ideal - d)) && boundary(ideal - d) {
                cut = ideal - d;
                break;
            }
            if (lo..=hi).contains(&(ideal + d)) && boundary(ideal + d) {
                cut = ideal + d;
                break;
            }
        }
        cuts.push(cut);
        last = cut;
    }
    let mut out = Vec::with_capacity(sizes.len());
    let mut at = 0;
    for c in cuts {
        out.push(c - at);
        at = c;
    }
    out.push(n - at);
    out
}

/// [`run_batch`] with a chosen largest world size (at least 1), untimed, on the widest vector
/// path (see [`run_batch_on`]).
pub fn run_batch_in_worlds(
    cfg: &BattleConfig,
    networks: Arc<Vec<CompiledNetwork>>,
    episodes: &[EpisodeSpec],
    parallel: bool,
    world_episodes: usize,
) -> Result<(Vec<EpisodeOutcome>, BatchStats), FieldError> {
    let path = crate::fast::wide::path();
    run_batch_on(
        cfg,
        networks,
        episodes,
        parallel,
        world_episodes,
        false,
        path,
    )
}

/// [`run_batch_in_worlds`], with each stage timed if `timed` ([`Batch::timed`]; otherwise
/// `BatchStats::stage_seconds` is empty), and every world's kernels on `path`
/// ([`Batch::on_path`]; the widest path this processor has is [`crate::fast::wide::path`]). The
/// outcomes are the same bits either way, and on every path (tested). Panics if the processor
/// does not run `path`.
///
/// Sequentially, the worlds are played one after another. With `parallel` and more than one
/// thread, each of the compute pool's threads (kept from batch to batch) takes the next world
/// not yet played and steps it alone, with no hand-over inside a step; this is how two threads
/// approach twice the speed of one (handing each stage of a step to the pool cost more than the
/// lighter stages themselves). Episodes are independent, so the outcomes are the same bits
/// however the batch is cut and shared (tested).
/// On threads, `BatchStats::run_seconds` is the wall time of the whole batch (worlds built
/// included); build and stage seconds are summed over worlds, so they are thread-seconds.
pub fn run_batch_on(
    cfg: &BattleConfig,
    networks: Arc<Vec<CompiledNetwork>>,
    episodes: &[EpisodeSpec],
    parallel: bool,
    world_episodes: usize,
    timed: bool,
    path: crate::fast::wide::Path,
) -> Result<(Vec<EpisodeOutcome>, BatchStats), FieldError> {
    // Every episode is checked before any is played.
    validate(cfg, &networks, episodes)?;
    let threads = if parallel { batch_threads() } else { 1 };
    let sizes = world_sizes(episodes.len(), world_episodes, threads);
    // Episodes of the same networks go to the same worlds, side by side, so the think stage
    // finds teams to activate together (`stages::think`). The sort is stable, and the outcomes
    // are put back in the batch's order below.
    let mut order: Vec<usize> = (0..episodes.len()).collect();
    order.sort_by_key(|&i| episodes[i].networks);
    let sorted: Vec<EpisodeSpec> = order.iter().map(|&i| episodes[i].clone()).collect();
    // No network's episodes split between two worlds where a cut can move a little to avoid
    // it: a network's teams then share groups in one world.
    let sizes = align_cuts(
        &sizes,
        |p| sorted[p - 1].networks != sorted[p].networks,
        world_episodes / 4,
    );
    let mut chunks = Vec::with_capacity(sizes.len());
    let mut at = 0;
    for n in &sizes {
        chunks.push(&sorted[at..at + n]);
        at += n;
    }
    // Validated above, once for the whole batch.
    let play = |chunk: &[EpisodeSpec]| {
        Batch::build(cfg, networks.clone(), chunk, false, Instant::now())
            .timed(timed)
            .on_path(path)
            .run()
    };
    let t0 = Instant::now();
    let results: Vec<(Vec<EpisodeOutcome>, BatchStats)> = if threads > 1 && chunks.len() > 1 {
        let next = std::sync::atomic::AtomicUsize::new(0);
        // The largest worlds first, so the last ones played, while the other threads may have
        // nothing left, are the smallest.
        let mut queue: Vec<usize> = (0..chunks.len()).collect();
        queue.sort_by_key(|&i| std::cmp::Reverse(chunks[i].len()));
        let queue = &queue;
        let slots: Vec<std::sync::Mutex<Option<_>>> =
            chunks.iter().map(|_| std::sync::Mutex::new(None)).collect();
        // On the compute pool's threads, which live from batch to batch: a thread of its own
        // for each batch would pay its start-up every batch.
        let work = || {
            loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&i) = queue.get(k) else { break };
                let chunk = chunks[i];
                let r = play(chunk);
                *slots[i].lock().expect("no world panicked") = Some(r);
            }
        };
        let work = &work;
        bevy_tasks::ComputeTaskPool::get().scope(|scope| {
            for _ in 0..threads.min(chunks.len()) {
                scope.spawn(async move { work() });
            }
        });
        slots
            .into_iter()
            .map(|m| {
                m.into_inner()
                    .expect("no world panicked")
                    .expect("every world was played")
            })
            .collect()
    } else {
        chunks.iter().map(|c| play(c)).collect()
    };
    let wall = t0.elapsed().as_secs_f64();
    let mut played = Vec::with_capacity(episodes.len());
    let mut total = BatchStats {
        episodes: episodes.len(),
        ..BatchStats::default()
    };
    for r in results {
        let (mut outs, stats) = r;
        played.append(&mut outs);
        total.steps = total.steps.max(stats.steps);
        total.monster_steps += stats.monster_steps;
        total.build_seconds += stats.build_seconds;
        total.run_seconds += stats.run_seconds;
        // The most any world took per episode (worlds differ only in their held rows).
        total.bytes_per_episode = total.bytes_per_episode.max(stats.bytes_per_episode);
        // By name: a world with registered tasks or sensors has stages the others do not.
        for (name, s) in stats.stage_seconds {
            match total.stage_seconds.iter_mut().find(|(n, _)| *n == name) {
                Some(acc) => acc.1 += s,
                None => total.stage_seconds.push((name, s)),
            }
        }
    }
    if threads > 1 && chunks.len() > 1 {
        // Wall time of the whole batch; the worlds were built on the threads, in it.
        total.run_seconds = wall;
    }
    // Back to the batch's order, in place: `played[k]` belongs at `order[k]`, so the batch's
    // outcomes are never held twice.
    let mut dest = order;
    crate::base::order::move_to(&mut played, &mut dest);
    Ok((played, total))
}
