//! A third task, defined outside the engine: the rammer (the source author's later Breve2D
//! domain). The opponent has no bat; it chases the nearest monster as the fighter does, and a
//! ram point [`RAM_AHEAD`] units ahead of it hits any monster within [`RAM_REACH`] of it (the
//! damage and knockback of a bat hit), so the monsters must attack from behind or the side.
//! Monsters hit it by contact as in Fight. Its objectives are Fight's, with Fight's goals.
//!
//! Everything the task is lives in this file; the engine learns of it by one line,
//! `mmevo::world::tasks::register(&RAM)` (in [`ram`]). `cargo run --release --example ram_task`
//! evolves it for a few generations and prints the scores; `cargo test --example ram_task` runs
//! the tests below (`cargo test --workspace` runs them too).

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{IntoScheduleConfigs, ScheduleConfigs};
use bevy_ecs::system::ScheduleSystem;
use bevy_ecs::world::EntityWorldMut;
use mmevo::world::tasks::TaskDef;
use mmevo::world::{
    BattleConfig, Config, EndReason, EpisodeOutcome, EpisodeRow, Health, ObjectiveSpec, Task,
    TeamBrain, Vec2, fighter_action, land_hits_on_monsters, move_body, strike_one,
};

/// How far ahead of the rammer its ram point is.
pub const RAM_AHEAD: f32 = 10.0;
/// A monster whose centre is within this distance of the ram point is hit.
pub const RAM_REACH: f32 = 14.0;

/// The task's marker on its episodes' entities.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Rammer;

/// The task's definition.
pub struct Ram;

/// The one value of it that is registered.
pub static RAM: Ram = Ram;

/// Registers the task (once; again gives the same value) and returns it.
pub fn ram() -> Task {
    mmevo::world::tasks::register(&RAM)
}

impl TaskDef for Ram {
    fn name(&self) -> &'static str {
        "ram"
    }

    fn objectives(&self, cfg: &BattleConfig) -> Vec<ObjectiveSpec> {
        vec![
            ObjectiveSpec::new("ram_damage_dealt", 0.0, cfg.goals.damage_dealt),
            ObjectiveSpec::new(
                "ram_damage_received",
                -(cfg.health as f32),
                cfg.goals.damage_received,
            ),
            ObjectiveSpec::new("ram_time_alive", 0.0, cfg.goals.time_alive),
        ]
    }

    fn spawn(&self, entity: &mut EntityWorldMut) {
        entity.insert(Rammer);
    }

    fn systems(&self) -> ScheduleConfigs<ScheduleSystem> {
        ram_step.into_configs()
    }

    /// Fight's: every monster dead, or `T` steps played.
    fn end_check(&self, cfg: &BattleConfig, row: &mut EpisodeRow) -> Option<EndReason> {
        if row.monsters.iter().all(|m| !m.alive) {
            Some(EndReason::AllDead)
        } else if row.steps_run >= cfg.steps {
            Some(EndReason::Time)
        } else {
            None
        }
    }

    /// Fight's: damage dealt, minus the mean damage received, the mean time alive.
    fn scores(&self, out: &EpisodeOutcome) -> Vec<f32> {
        mmevo::world::objectives(Task::Fight, out)
    }
}

/// Decide, move and strike for every running ram episode, in battle.md's order.
fn ram_step(mut q: Query<(&mut EpisodeRow, &TeamBrain), With<Rammer>>, cfg: Res<Config>) {
    let cfg = &cfg.0;
    for (mut row, brain) in &mut q {
        let row = &mut *row;
        // 3. Decide, from the start-of-step state: the fighter's chase.
        row.opponent_action = fighter_action(cfg, &row.opponent.body(), &row.monsters);
        // 4. Move.
        for (m, action) in row.monsters.iter_mut().zip(&brain.actions) {
            if m.alive {
                let (mut body, mut kb) = (m.body(), m.knockback());
                move_body(cfg, &mut body, &mut kb, action, cfg.monster_speed);
                (m.pos, m.heading) = (body.pos, body.heading);
                (m.knockback, m.invulnerable) = (kb.counter, kb.invulnerable);
            }
        }
        let o = &mut row.opponent;
        let (mut body, mut kb) = (o.body(), o.knockback());
        move_body(
            cfg,
            &mut body,
            &mut kb,
            &row.opponent_action,
            row.opponent_speed,
        );
        (o.pos, o.heading) = (body.pos, body.heading);
        (o.knockback, o.invulnerable) = (kb.counter, kb.invulnerable);
        // 5-7. The ram, contact hits, respawn.
        strike(cfg, row);
    }
}

/// Which living monsters the ram point hits this step: none while the rammer is knocked back
/// (as the fighter's bat is suspended then), and never one that is itself knocked back.
pub fn rammed(row: &EpisodeRow) -> [bool; 4] {
    let o = &row.opponent;
    let mut hit = [false; 4];
    if o.invulnerable {
        return hit;
    }
    let (sin, cos) = o.heading.sin_cos();
    let point = o.pos + RAM_AHEAD * Vec2::new(cos, sin);
    for (h, m) in hit.iter_mut().zip(&row.monsters) {
        *h = m.alive && !m.invulnerable && m.pos.distance_squared(point) <= RAM_REACH * RAM_REACH;
    }
    hit
}

/// The strike of a ram episode: the ram's hits take the place of the bat's, the contact hit
/// and the respawn are Fight's rules ([`strike_one`] on a view where the rammed monsters are
/// knocked back, so none of them deals the contact hit, as a monster the bat hits does not),
/// and the hits land as a bat hit does ([`take_hit_one`]).
fn strike(cfg: &BattleConfig, row: &mut EpisodeRow) {
    let hit = rammed(row);
    let mut seen = row.clone();
    for (m, &h) in seen.monsters.iter_mut().zip(&hit) {
        m.invulnerable |= h;
    }
    let o = &row.opponent;
    let (mut body, mut hp, mut kb) = (o.body(), Health(o.hp), o.knockback());
    let mut rng = row.rng.clone();
    let mut events = strike_one(cfg, &seen, &mut body, &mut hp, &mut kb, None, &mut rng);
    events.bat_hit = hit;
    row.rng = rng;
    row.events = events;
    land_hits_on_monsters(cfg, row);
    let o = &mut row.opponent;
    (o.pos, o.heading, o.hp, o.knockback) = (body.pos, body.heading, hp.0, kb.counter);
}

/// A short run of the ram task: homogeneous teams, NSGA-II, 8 genomes, `generations`
/// generations of 100-step trials.
pub fn run_config(generations: u32) -> mmevo::config::RunConfig {
    ram();
    let text = format!(
        "(name: \"ram\", seed: 11, generations: {generations}, population: 8, teams: homogeneous, \
         selection: nsga2, tasks: [ram], levels: [0.5, 0.9], battle: (steps: 100))"
    );
    let cfg: mmevo::config::RunConfig = ron::from_str(&text).expect("a valid configuration");
    cfg.validate().expect("a valid configuration");
    cfg
}

/// Plays a run into `dir` (removed first) and returns its `generations.csv`.
pub fn evolve(cfg: &mmevo::config::RunConfig, dir: &std::path::Path, parallel: bool) -> String {
    let _ = std::fs::remove_dir_all(dir);
    let opts = mmevo::run::RunOptions {
        parallel,
        ..Default::default()
    };
    mmevo::run::start(cfg, dir, &opts).expect("the run plays");
    std::fs::read_to_string(dir.join(mmevo::run::GENERATIONS_FILE)).expect("generations.csv")
}

#[cfg_attr(test, allow(dead_code))]
fn main() {
    mmevo::world::init_threads(0);
    let dir = std::env::temp_dir().join(format!("mmevo-ram-{}", std::process::id()));
    print!("{}", evolve(&run_config(5), &dir, true));
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmevo::world::{EpisodeSpec, N_INPUTS, NetworkDesc, init_threads, random_network};
    use rand::SeedableRng;
    use std::sync::Arc;

    fn tmp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("mmevo-ram-test-{}-{name}", std::process::id()))
    }

    /// The `name_mean` columns of each generation's row.
    fn means(csv: &str) -> Vec<Vec<f64>> {
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
        let cols: Vec<usize> = ["ram_damage_dealt", "ram_damage_received", "ram_time_alive"]
            .iter()
            .map(|n| {
                let want = format!("{n}_mean");
                header.iter().position(|h| *h == want).expect("a column")
            })
            .collect();
        lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                cols.iter()
                    .map(|&c| f[c].parse().expect("a number"))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_ram_task_evolves_deterministically_with_finite_varying_scores() {
        init_threads(2);
        let cfg = run_config(4);
        let (a, b, c) = (tmp("a"), tmp("b"), tmp("c"));
        let one = evolve(&cfg, &a, false);
        let again = evolve(&cfg, &b, false);
        let threads = evolve(&cfg, &c, true);
        assert_eq!(one, again, "same seed, same run");
        assert_eq!(one, threads, "one thread or two, same run");
        let rows = means(&one);
        assert_eq!(rows.len(), 1 + 4, "generation 0 and 4 generations");
        assert!(rows.iter().flatten().all(|v| v.is_finite()), "{rows:?}");
        // Scores vary between generations and objectives (not one constant everywhere).
        let first = rows[0][0];
        assert!(
            rows.iter().flatten().any(|&v| v != first),
            "the scores do not vary: {rows:?}"
        );
        assert!(rows.iter().any(|r| r[2] > 0.0), "monsters live: {rows:?}");
        for d in [a, b, c] {
            let _ = std::fs::remove_dir_all(d);
        }
    }

    fn nets() -> Arc<Vec<mmevo::world::CompiledNetwork>> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let descs: Vec<NetworkDesc> = (0..6)
            .map(|_| random_network(&mut rng, N_INPUTS, 4, 30, 4))
            .collect();
        Arc::new(descs.iter().map(|d| d.compile(N_INPUTS).unwrap()).collect())
    }

    fn specs(task: Task, n: usize) -> Vec<EpisodeSpec> {
        (0..n)
            .map(|i| EpisodeSpec {
                task,
                level_speed: 0.5,
                networks: [(i % 6) as u32; 4],
                seed: 100 + i as u64,
                trace: false,
            })
            .collect()
    }

    #[test]
    fn ram_episodes_leave_fight_episodes_of_the_same_batch_as_they_were() {
        let cfg = BattleConfig::default();
        let fight = specs(Task::Fight, 40);
        let mut mixed = fight.clone();
        mixed.extend(specs(ram(), 40));
        let (alone, _) = mmevo::world::run_batch(&cfg, nets(), &fight, false).unwrap();
        let (both, _) = mmevo::world::run_batch(&cfg, nets(), &mixed, false).unwrap();
        assert_eq!(alone, both[..40]);
        let rams = &both[40..];
        assert!(
            rams.iter()
                .all(|o| o.task == ram() && o.objectives.len() == 3)
        );
        // The ram lands hits: some monster takes damage in some episode.
        assert!(rams.iter().any(|o| o.damage_taken.iter().any(|&d| d > 0)));
        // However the batch is cut, and timed or not, the same outcomes.
        let (small, _) = mmevo::world::run_batch_in_worlds(&cfg, nets(), &mixed, true, 7).unwrap();
        assert_eq!(small, both);
        let timed = mmevo::world::Batch::new(&cfg, nets(), &mixed, false)
            .unwrap()
            .timed(true)
            .run()
            .0;
        assert_eq!(timed, both);
    }

    #[test]
    fn a_monster_in_front_of_the_rammer_is_rammed_and_one_behind_it_is_not() {
        let mut row = EpisodeRow::new(Task::Fight, Default::default(), Default::default());
        row.opponent.heading = 0.0;
        for (m, x) in row.monsters.iter_mut().zip([20.0, -20.0, 10.0, 30.0]) {
            m.alive = true;
            m.pos = Vec2::new(x, 0.0);
        }
        row.monsters[2].invulnerable = true;
        assert_eq!(rammed(&row), [true, false, false, false]);
        row.opponent.invulnerable = true;
        assert_eq!(rammed(&row), [false; 4]);
    }

    #[test]
    fn the_ram_task_is_read_by_name() {
        let t = ram();
        assert_eq!("ram".parse::<Task>(), Ok(t));
        assert_eq!(t.name(), "ram");
        let err = "rams".parse::<Task>().unwrap_err();
        assert!(err.contains("`ram`"), "{err}");
        let cfg = run_config(1);
        assert_eq!(cfg.tasks, vec![t]);
        let back: mmevo::config::RunConfig = ron::from_str(&ron::to_string(&cfg).unwrap()).unwrap();
        assert_eq!(back.tasks, vec![t]);
    }
}
