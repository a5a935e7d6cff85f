//! Cutting a batch into worlds and playing them, on one thread or shared out to the compute
//! pool's threads; the outcomes come back in the batch's order.

use super::build::validate;
use super::{Batch, BatchStats};
use crate::base::config::{BattleConfig, FieldError};
use crate::base::episode::{EpisodeOutcome, EpisodeSpec};
use crate::rules::network::CompiledNetwork;
use std::sync::Arc;
use std::time::Instant;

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
