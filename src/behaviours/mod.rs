//! `mmevo behaviours`: the behaviour census. Fresh Fight episodes of a run's final parents (teamed
//! as in training) and of its best genome per objective (in all four slots), or of one genome,
//! are played with traces, and each trace is searched for the source's named behaviours
//! ([`detect`], defined in `docs/behaviours.md`). For an experiment, every run is censused and
//! each condition counts the runs that show each behaviour, as the source counts them: among
//! its successes whose fresh check holds, its other successes, and the runs that did not
//! succeed.

pub mod detect;
mod picture;

pub use detect::{Behaviour, EpisodeCensus, ModeStats, RUN_MIN_EPISODES, Sighting, census};
pub use picture::BehaviourFigure;

use crate::config::{RunConfig, Teams};
use crate::genome::Genome;
use crate::load::UserError;
use crate::seeds::{BEHAVIOUR_STREAM, TrialSeeds, derive_seed};
use mmevo_systems::{BattleConfig, EpisodeSpec, Task, Trace, run_batch};
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;

/// Fresh episodes of a run's parents a census plays by default.
pub const DEFAULT_EPISODES: usize = 20;

/// What the census plays: episodes of parents' teams (`episodes`), and of each best genome
/// (`episodes / 4`, at least [`RUN_MIN_EPISODES`]).
#[derive(Clone, Copy, Debug)]
pub struct Request {
    /// The opponent's speed; `None`: a run's last level played, a genome's 1.
    pub level: Option<f32>,
    pub episodes: usize,
    /// A genome's episodes come from this seed's census stream (a run's from its own seed).
    pub seed: u64,
}

/// One censused episode.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeRecord {
    /// `parents`, `best_<objective>` or `genome`.
    pub played: String,
    /// The parents in slots 0..3 (for a best genome or a lone genome, 0 in every slot).
    pub team: [usize; 4],
    pub seed: u64,
    pub census: EpisodeCensus,
}

/// The census of one run (or genome).
#[derive(Clone, Debug, Serialize)]
pub struct RunCensus {
    pub source: String,
    pub level: f32,
    pub teams: String,
    /// `None` for a genome.
    pub success: Option<bool>,
    /// The success holds on the fresh check (`None` for a genome or a run without one).
    pub holds: Option<bool>,
    pub episodes: Vec<EpisodeRecord>,
    /// Per behaviour (in [`Behaviour::ALL`]'s order), the episodes it was seen in.
    pub seen_in: Vec<(Behaviour, usize)>,
    /// The behaviours seen in at least [`RUN_MIN_EPISODES`] episodes.
    pub shows: Vec<Behaviour>,
}

/// A behaviour's first sighting in a census, with its trace, for a picture.
#[derive(Clone, Debug)]
pub struct Example {
    pub behaviour: Behaviour,
    /// The task configuration its episode was played with (the picture's geometry).
    pub battle: BattleConfig,
    pub label: String,
    pub trace: Trace,
    pub sighting: Sighting,
}

/// The run's genomes to census: (what, genome) for the parents, then the best genomes.
struct Played {
    cfg: RunConfig,
    parents: Vec<Genome>,
    bests: Vec<(String, Genome)>,
    level: f32,
    seeds: TrialSeeds,
    success: Option<bool>,
    holds: Option<bool>,
}

fn load_run(dir: &Path, level: Option<f32>) -> Result<Played, UserError> {
    let (cfg, st) = crate::run::read_run_state(dir, "census")?;
    if !cfg.tasks.contains(&Task::Fight) {
        return Err(UserError(format!(
            "{}: the run plays no Fight task; the census looks for behaviours against the fighter",
            dir.display()
        )));
    }
    let parents: Vec<Genome> = st.parents.iter().map(|p| p.genome.clone()).collect();
    let mut bests = Vec::new();
    for name in cfg.objective_names() {
        let path = dir.join(format!("best_{name}.ron"));
        if path.exists() {
            bests.push((
                format!("best_{name}"),
                crate::genome_loader::load_genome(&path)?,
            ));
        }
    }
    let summary_path = dir.join(crate::run::SUMMARY_FILE);
    let summary = if summary_path.exists() {
        Some(crate::summary::parse_summary(&summary_path, &cfg)?)
    } else {
        None
    };
    Ok(Played {
        level: level.unwrap_or(st.level_speed(&cfg)),
        seeds: TrialSeeds {
            seed: derive_seed(cfg.seed, st.generation, BEHAVIOUR_STREAM),
            generation: 0,
        },
        success: summary.as_ref().map(|s| s.success),
        // A summary without a fresh check (written before runs had one) leaves it unknown.
        holds: summary
            .as_ref()
            .and_then(|s| s.fresh.as_ref().map(|_| s.success_holds())),
        cfg,
        parents,
        bests,
    })
}

/// Censuses a run folder's final parents and best genomes; `label` names the run in the census
/// and its pictures (an experiment's runs by their folders relative to it, so that the census
/// is the same wherever the experiment lies).
pub fn census_run(
    dir: &Path,
    label: &str,
    req: Request,
    parallel: bool,
    examples: &mut Vec<Example>,
) -> Result<RunCensus, UserError> {
    let p = load_run(dir, req.level)?;
    play(p, label, req, parallel, examples)
}

/// Censuses one genome in all four slots.
pub fn census_genome(
    path: &Path,
    req: Request,
    parallel: bool,
    examples: &mut Vec<Example>,
) -> Result<RunCensus, UserError> {
    let g = crate::genome_loader::load_genome(path)?;
    let cfg: RunConfig = crate::load::parse_ron(path, "(teams: homogeneous, selection: nsga2)")?;
    let p = Played {
        cfg,
        parents: Vec::new(),
        bests: vec![("genome".to_string(), g)],
        level: req.level.unwrap_or(1.0),
        seeds: TrialSeeds {
            seed: derive_seed(req.seed, 0, BEHAVIOUR_STREAM),
            generation: 0,
        },
        success: None,
        holds: None,
    };
    let req = Request {
        episodes: req.episodes.max(1) * 4,
        ..req
    };
    play(p, &path.display().to_string(), req, parallel, examples)
}

fn play(
    p: Played,
    source: &str,
    req: Request,
    parallel: bool,
    examples: &mut Vec<Example>,
) -> Result<RunCensus, UserError> {
    if req.episodes == 0 {
        return Err(UserError(
            "--episodes 0: the census needs at least 1 episode".into(),
        ));
    }
    mmevo_systems::check_level_speed(p.level)
        .map_err(|e| UserError(format!("--level: {}", e.message)))?;
    let n_inputs = mmevo_systems::n_inputs();
    let mut genomes: Vec<&Genome> = p.parents.iter().collect();
    genomes.extend(p.bests.iter().map(|(_, g)| g));
    let nets = genomes
        .iter()
        .map(|g| g.to_desc().compile(n_inputs))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| UserError(format!("{source}: {e}")))?;
    // The parents' teams, as in training; then each best genome in all four slots.
    let mut plays: Vec<(String, [usize; 4], [u32; 4])> = Vec::new();
    let n = p.parents.len();
    if n > 0 {
        let teams = if p.cfg.teams == Teams::Homogeneous {
            (0..req.episodes).map(|e| [e % n; 4]).collect::<Vec<_>>()
        } else {
            let mut c = p.cfg.clone();
            c.evaluations = (req.episodes * 4).div_ceil(n).max(1);
            crate::evaluate::make_teams_seeded(&c, n, p.seeds)
                .map_err(|e| UserError(format!("{source}: {e}")))?
                .into_iter()
                .take(req.episodes)
                .collect()
        };
        for t in teams {
            plays.push(("parents".into(), t, t.map(|i| i as u32)));
        }
    }
    let each_best = if n > 0 {
        (req.episodes / 4).max(RUN_MIN_EPISODES)
    } else {
        req.episodes
    };
    for (b, (name, _)) in p.bests.iter().enumerate() {
        for _ in 0..each_best {
            plays.push((name.clone(), [0; 4], [(n + b) as u32; 4]));
        }
    }
    let specs: Vec<EpisodeSpec> = plays
        .iter()
        .enumerate()
        .map(|(e, (_, _, nets))| EpisodeSpec {
            task: Task::Fight,
            level_speed: p.level,
            networks: *nets,
            seed: derive_seed(p.seeds.seed, 0, e as u64),
            trace: true,
        })
        .collect();
    let (outs, _) = run_batch(&p.cfg.battle, Arc::new(nets), &specs, parallel)
        .map_err(|e| UserError(format!("{source}: {e}")))?;
    let mut episodes = Vec::with_capacity(outs.len());
    for ((played, team, _), (spec, out)) in plays.into_iter().zip(specs.iter().zip(outs)) {
        let trace = out.trace.expect("census episodes are traced");
        let c = census(&trace, &p.cfg.battle);
        for (b, s) in &c.seen {
            if !examples.iter().any(|x| x.behaviour == *b) {
                examples.push(Example {
                    behaviour: *b,
                    battle: p.cfg.battle.clone(),
                    label: format!("{source}: {played}"),
                    trace: trace.clone(),
                    sighting: s.clone(),
                });
            }
        }
        episodes.push(EpisodeRecord {
            played,
            team,
            seed: spec.seed,
            census: c,
        });
    }
    let seen_in: Vec<(Behaviour, usize)> = Behaviour::ALL
        .iter()
        .map(|&b| (b, episodes.iter().filter(|e| e.census.has(b)).count()))
        .collect();
    let shows = seen_in
        .iter()
        .filter(|(_, k)| *k >= RUN_MIN_EPISODES)
        .map(|(b, _)| *b)
        .collect();
    Ok(RunCensus {
        source: source.to_string(),
        level: p.level,
        teams: format!("{:?}", p.cfg.teams).to_lowercase(),
        success: p.success,
        holds: p.holds,
        episodes,
        seen_in,
        shows,
    })
}

/// How many runs of a group show a behaviour: `shown` of `runs`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Count {
    pub shown: usize,
    pub runs: usize,
}

/// One condition's census: per behaviour, among its held successes, its other successes and
/// the runs that did not succeed.
#[derive(Clone, Debug, Serialize)]
pub struct ConditionCensus {
    pub name: String,
    pub folder: String,
    pub held: Vec<(Behaviour, Count)>,
    pub unheld: Vec<(Behaviour, Count)>,
    pub failed: Vec<(Behaviour, Count)>,
    /// Runs left out, with the reason: not ended, playing no Fight, or unreadable.
    pub skipped: Vec<(String, String)>,
    pub runs: Vec<RunCensus>,
}

/// The census of an experiment folder, condition by condition.
#[derive(Clone, Debug, Serialize)]
pub struct ExperimentCensus {
    pub episodes_per_run: usize,
    pub conditions: Vec<ConditionCensus>,
}

/// Censuses every ended run of the experiment in `dir` (each at its last level played unless
/// `req.level` says otherwise); a run that cannot be censused (it plays no Fight, or its
/// folder is incomplete) is listed with the reason and left out. `progress` is called once
/// per run.
pub fn census_experiment(
    dir: &Path,
    req: Request,
    parallel: bool,
    examples: &mut Vec<Example>,
    mut progress: impl FnMut(),
) -> Result<ExperimentCensus, UserError> {
    let exp = crate::experiment::Experiment::load(dir)?;
    let mut conditions = Vec::with_capacity(exp.conditions.len());
    for c in &exp.conditions {
        let mut runs = Vec::new();
        let mut skipped = Vec::new();
        for rel in &c.runs {
            let run_dir = dir.join(rel);
            progress();
            if !run_dir.join(crate::run::SUMMARY_FILE).exists() {
                skipped.push((rel.clone(), "has not ended".to_string()));
                continue;
            }
            match census_run(&run_dir, rel, req, parallel, examples) {
                Ok(r) => runs.push(r),
                // Named by `rel` too, so the census reads the same wherever the experiment is.
                Err(e) => skipped.push((
                    rel.clone(),
                    e.0.replace(&run_dir.display().to_string(), rel),
                )),
            }
        }
        let group = |pick: &dyn Fn(&RunCensus) -> bool| -> Vec<(Behaviour, Count)> {
            let of: Vec<&RunCensus> = runs.iter().filter(|r| pick(r)).collect();
            Behaviour::ALL
                .iter()
                .map(|&b| {
                    (
                        b,
                        Count {
                            shown: of.iter().filter(|r| r.shows.contains(&b)).count(),
                            runs: of.len(),
                        },
                    )
                })
                .collect()
        };
        conditions.push(ConditionCensus {
            name: c.name.clone(),
            folder: c.folder.clone(),
            held: group(&|r| r.success == Some(true) && r.holds == Some(true)),
            unheld: group(&|r| r.success == Some(true) && r.holds != Some(true)),
            failed: group(&|r| r.success != Some(true)),
            skipped,
            runs,
        });
    }
    Ok(ExperimentCensus {
        episodes_per_run: req.episodes,
        conditions,
    })
}

/// The runs an experiment's census plays (for a progress bar).
pub fn experiment_runs(dir: &Path) -> Result<usize, UserError> {
    Ok(crate::experiment::Experiment::load(dir)?
        .conditions
        .iter()
        .map(|c| c.runs.len())
        .sum())
}

/// A cell of the census table: `shown/runs`, or `-` for no run.
fn cell(c: &Count) -> String {
    if c.runs == 0 {
        "-".into()
    } else {
        format!("{}/{}", c.shown, c.runs)
    }
}

/// The per-condition table in Markdown: one row per condition and group, one column per
/// behaviour.
pub fn markdown_table(ec: &ExperimentCensus) -> String {
    let mut s = String::from("| condition | runs |");
    for b in Behaviour::ALL {
        s.push_str(&format!(" {} |", b.title()));
    }
    s.push_str("\n|---|---|");
    for _ in Behaviour::ALL {
        s.push_str("---|");
    }
    s.push('\n');
    for c in &ec.conditions {
        for (label, group) in [
            ("successes that hold", &c.held),
            (
                "successes that do not hold (or were not checked)",
                &c.unheld,
            ),
            ("not successful", &c.failed),
        ] {
            let runs = group.first().map_or(0, |(_, k)| k.runs);
            if runs == 0 {
                continue;
            }
            s.push_str(&format!(
                "| {} | {label}: {runs} |",
                crate::out::md(&c.name)
            ));
            for (_, k) in group {
                s.push_str(&format!(" {} |", cell(k)));
            }
            s.push('\n');
        }
    }
    let skipped: Vec<String> = ec
        .conditions
        .iter()
        .flat_map(|c| {
            c.skipped.iter().map(move |(r, why)| {
                format!(
                    "{} ({}): {}",
                    crate::out::md(r),
                    crate::out::md(&c.name),
                    crate::out::md(why)
                )
            })
        })
        .collect();
    if !skipped.is_empty() {
        s.push_str(&format!(
            "\nLeft out ({}):\n\n{}\n",
            skipped.len(),
            skipped
                .iter()
                .map(|x| format!("- {x}"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
    }
    s
}

/// A plain-text summary of one run's census.
pub fn run_text(r: &RunCensus) -> String {
    let mut s = format!(
        "{}: {} episodes at speed {} ({} teams)\n",
        r.source,
        r.episodes.len(),
        r.level,
        r.teams
    );
    for (b, k) in &r.seen_in {
        let mut slots: Vec<String> = Vec::new();
        for e in &r.episodes {
            if let Some(sg) = e.census.sighting(*b) {
                for &slot in &sg.slots {
                    let who = if e.played == "parents" {
                        format!("parent {}", e.team[slot as usize])
                    } else {
                        e.played.clone()
                    };
                    if !slots.contains(&who) {
                        slots.push(who);
                    }
                }
            }
        }
        s.push_str(&format!(
            "  {:<20} {:>3} of {} episodes{}{}\n",
            b.title(),
            k,
            r.episodes.len(),
            if r.shows.contains(b) { " (shown)" } else { "" },
            if slots.is_empty() {
                String::new()
            } else {
                format!(": {}", slots.join(", "))
            }
        ));
    }
    let stats: Vec<&ModeStats> = r
        .episodes
        .iter()
        .flat_map(|e| &e.census.modes)
        .filter(|m| m.modes > 1)
        .collect();
    if !stats.is_empty() {
        let k = stats.len() as f64;
        let per100 = stats.iter().map(|m| m.switches_per_100).sum::<f64>() / k;
        let after = stats.iter().map(|m| m.after_event).sum::<f64>() / k;
        let chance = stats.iter().map(|m| m.after_event_by_chance).sum::<f64>() / k;
        s.push_str(&format!(
            "  modes: {} monsters driven by more than one mode switch {per100:.1} times per 100 \
             steps; {:.0}% of switches follow one of their events within {} steps ({:.0}% by \
             chance)\n",
            stats.len(),
            100.0 * after,
            detect::SWITCH_EVENT_WINDOW,
            100.0 * chance
        ));
    }
    s
}

/// Writes each example's picture as `DIR/<prefix><behaviour>.png`; returns the files written.
pub fn write_pictures(
    examples: &[Example],
    dir: &Path,
    prefix: &str,
) -> Result<Vec<std::path::PathBuf>, UserError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| UserError::in_file(dir, format!("cannot create the folder: {e}")))?;
    let mut written = Vec::new();
    for b in Behaviour::ALL {
        let Some(example) = examples.iter().find(|x| x.behaviour == b) else {
            continue;
        };
        let path = dir.join(format!("{prefix}{}.png", b.name()));
        crate::figures::write_png(&BehaviourFigure { example }, &path)?;
        written.push(path);
    }
    Ok(written)
}
