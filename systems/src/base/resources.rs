//! The world resources every stage reads, the parallel iteration they share, and the compute
//! task pool.

use crate::base::config::BattleConfig;
use bevy_ecs::prelude::Resource;

/// The task configuration, as a world resource.
#[derive(Resource, Clone)]
pub struct Config(pub BattleConfig);

/// Whether systems iterate in parallel (on the compute task pool) or on one thread.
#[derive(Resource, Clone, Copy)]
pub struct Parallel(pub bool);

/// Iterates a query mutably, in parallel when the batch is parallel. The closure must be `Fn`:
/// each item is computed from its own components and shared read-only data only, so the result
/// does not depend on the thread count.
macro_rules! each_mut {
    ($q:ident, $par:ident, $f:expr) => {{
        if $par.0 {
            $q.par_iter_mut()
                .batching_strategy(bevy_ecs::batching::BatchingStrategy::fixed(1024))
                .for_each($f)
        } else {
            $q.iter_mut().for_each($f)
        }
    }};
}
pub(crate) use each_mut;

/// Sets up the compute task pool with `threads` threads (0: one per core) and returns the
/// number it has. The pool is global to the process: once made, later calls return the size it
/// was made with. With one thread, batches iterate sequentially and never touch the pool.
pub fn init_threads(threads: usize) -> usize {
    let n = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let pool = bevy_tasks::ComputeTaskPool::get_or_init(|| {
        bevy_tasks::TaskPoolBuilder::new().num_threads(n).build()
    });
    pool.thread_num()
}
