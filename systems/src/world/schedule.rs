//! The step's schedule: the stages in battle.md's order, timed one by one or fused into one
//! schedule, or run as fused systems without a schedule.

use crate::stages::{self, act, trace_inputs};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{
    IntoScheduleConfigs, ScheduleConfigs, ScheduleLabel, SingleThreadedExecutor,
};
use bevy_ecs::system::ScheduleSystem;

#[derive(Clone, Debug, PartialEq, Eq, Hash, ScheduleLabel)]
struct StageLabel(&'static str);

/// One stage of the step: a named schedule of systems, timed as a unit.
pub(super) struct Stage {
    pub(super) name: &'static str,
    pub(super) schedule: Schedule,
    pub(super) seconds: f64,
}

/// What a world plays beyond the built-in step: registered tasks, and sensors beyond the
/// Battle 38. Both are decided per world, when it is built.
#[derive(Clone, Debug, Default)]
pub(super) struct StepPlan {
    /// Some network of the world has more inputs than the Battle sensors write: its teams are
    /// sensed and think by [`stages::sense_think_extra`].
    pub(super) extra: bool,
    /// The registered tasks ([`crate::base::task`]) the world's episodes play.
    pub(super) tasks: Vec<u8>,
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
pub(super) fn step_stages(plan: &StepPlan) -> Vec<Stage> {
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
pub(super) fn fused_step(fuse_act: bool, traced: bool, plan: &StepPlan) -> Schedule {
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
pub(super) enum FusedStep {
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
    pub(super) fn systems(world: &mut World, traced: bool) -> FusedStep {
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
