//! Throughput of the world: one step of a large batch (one world, stages on the task pool), one
//! whole episode, and a whole batch as `mmevo bench` plays it (small worlds, one per thread).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mmevo::bench::evolved_size_network;
use mmevo::world::{Batch, BattleConfig, EpisodeSpec, N_INPUTS, Task, init_threads, run_batch};
use std::sync::Arc;

fn specs(n: usize, task: Task) -> Vec<EpisodeSpec> {
    (0..n)
        .map(|i| EpisodeSpec {
            task,
            level_speed: 1.0,
            networks: [i as u32; 4],
            seed: i as u64,
            trace: false,
        })
        .collect()
}

fn nets(n: usize) -> Arc<Vec<mmevo::world::CompiledNetwork>> {
    Arc::new(
        (0..n)
            .map(|i| {
                evolved_size_network(i as u64, 8, 60, 10)
                    .compile(N_INPUTS)
                    .unwrap()
            })
            .collect(),
    )
}

fn step_of_a_large_batch(c: &mut Criterion) {
    let threads = init_threads(0);
    let cfg = BattleConfig::default();
    let n = 10_000;
    let nets = nets(n);
    let specs = specs(n, Task::Fight);
    let mut group = c.benchmark_group(format!("world_step_{threads}_threads"));
    group.sample_size(20);
    group.throughput(Throughput::Elements(4 * n as u64));
    // A fresh batch advanced 50 steps, so the measured steps are mid-episode.
    let mut batch = Batch::new(&cfg, nets.clone(), &specs, threads > 1).unwrap();
    for _ in 0..50 {
        batch.step();
    }
    group.bench_function("fight_10000_episodes", |b| {
        b.iter(|| {
            if batch.running() == 0 {
                batch = Batch::new(&cfg, nets.clone(), &specs, threads > 1).unwrap();
            }
            batch.step()
        })
    });
    group.finish();
}

fn whole_episode(c: &mut Criterion) {
    init_threads(0);
    let cfg = BattleConfig::default();
    let nets = nets(1);
    let mut group = c.benchmark_group("world_episode");
    group.sample_size(20);
    for task in [Task::Fight, Task::Flight] {
        let specs = specs(1, task);
        group.bench_function(format!("{}_600_steps", task.name()), |b| {
            b.iter(|| run_batch(&cfg, nets.clone(), &specs, false).unwrap())
        });
    }
    group.finish();
}

/// The path `mmevo bench` and evaluation take: a whole batch of 10,000 episodes cut into small
/// worlds shared out to the threads, each world stepping on one thread.
fn whole_batch(c: &mut Criterion) {
    let threads = init_threads(0);
    let cfg = BattleConfig::default();
    let n = 10_000;
    let nets = nets(104);
    let specs: Vec<EpisodeSpec> = (0..n)
        .map(|i| EpisodeSpec {
            networks: [(i % 104) as u32; 4],
            ..specs(1, Task::Fight)[0].clone()
        })
        .enumerate()
        .map(|(i, mut s)| {
            s.seed = i as u64;
            s
        })
        .collect();
    let mut group = c.benchmark_group(format!("world_batch_{threads}_threads"));
    group.sample_size(10);
    group.bench_function("fight_10000_episodes_600_steps", |b| {
        b.iter(|| run_batch(&cfg, nets.clone(), &specs, threads > 1).unwrap())
    });
    group.finish();
}

criterion_group!(benches, step_of_a_large_batch, whole_episode, whole_batch);
criterion_main!(benches);
