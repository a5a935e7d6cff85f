//! The vector kernels on every path this processor runs (AVX-512, AVX2, the SSE2 baseline):
//! the Battle sensors for a block of four teams, one activation of sixteen teams' networks, and
//! sixteen directions. Every path gives the same bits (tested); this shows what each is worth.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mmevo::bench::evolved_size_network;
use mmevo::world::sensors::{BLOCK, Block, battle_block_on, ray_rotations};
use mmevo::world::wide::{self, WIDE};
use mmevo::world::{
    BattleConfig, EpisodeRow, MonsterView, N_INPUTS, NetCode, OpponentView, Task, Vec2,
};
use rand::{Rng, SeedableRng};

/// Rows of Fight episodes in mid-battle: monsters around the opponent, most alive.
fn rows(n: usize) -> Vec<EpisodeRow> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    (0..n)
        .map(|_| {
            let near = |rng: &mut rand_pcg::Pcg64Mcg| {
                Vec2::new(rng.random_range(-60.0..60.0), rng.random_range(-60.0..60.0))
            };
            let monsters = std::array::from_fn(|_| MonsterView {
                pos: near(&mut rng),
                heading: rng.random_range(-3.1..3.1),
                alive: rng.random_bool(0.7),
                hp: 50,
                knockback: 0,
                invulnerable: false,
            });
            let opponent = OpponentView {
                pos: near(&mut rng),
                heading: rng.random_range(-3.1..3.1),
                hp: 50,
                knockback: 0,
                invulnerable: false,
                has_bat: true,
                swing_phase: rng.random_range(0..4),
                sweep: None,
            };
            EpisodeRow::new(Task::Fight, monsters, opponent)
        })
        .collect()
}

fn sense_block(c: &mut Criterion) {
    let cfg = BattleConfig::default();
    let rays = ray_rotations(&cfg);
    let rows = rows(1024);
    let refs: Vec<&EpisodeRow> = rows.iter().collect();
    let mut group = c.benchmark_group("sense_block_1024_teams");
    group.throughput(Throughput::Elements(rows.len() as u64));
    for &path in wide::available_paths() {
        group.bench_function(format!("{path:?}"), |b| {
            let mut out = [[0.0f32; BLOCK]; N_INPUTS];
            b.iter(|| {
                for block in refs.chunks(BLOCK / 4) {
                    battle_block_on(path, &Block::new(&cfg, &rays, block), &mut out);
                }
                out[30][0]
            })
        });
    }
    group.finish();
}

/// The sensors of 1,024 teams in blocks of one, two and four teams (4, 8 and 16 lanes: the
/// widths the sense stage uses), on the widest path: what a short block costs a team.
fn sense_by_width(c: &mut Criterion) {
    fn one<const W: usize>(
        group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        cfg: &BattleConfig,
        rays: &[Vec2; 5],
        refs: &[&EpisodeRow],
    ) {
        group.bench_function(format!("{W}"), |b| {
            let mut out = [[0.0f32; W]; N_INPUTS];
            b.iter(|| {
                for block in refs.chunks(W / 4) {
                    battle_block_on(wide::path(), &Block::new(cfg, rays, block), &mut out);
                }
                out[30][0]
            })
        });
    }
    let cfg = BattleConfig::default();
    let rays = ray_rotations(&cfg);
    let rows = rows(1024);
    let refs: Vec<&EpisodeRow> = rows.iter().collect();
    let mut group = c.benchmark_group("sense_lanes_1024_teams");
    group.throughput(Throughput::Elements(rows.len() as u64));
    one::<4>(&mut group, &cfg, &rays, &refs);
    one::<8>(&mut group, &cfg, &rays, &refs);
    one::<16>(&mut group, &cfg, &rays, &refs);
    group.finish();
}

fn activate(c: &mut Criterion) {
    let net = evolved_size_network(3, 8, 60, 10)
        .compile(N_INPUTS)
        .unwrap();
    let code = NetCode(net.code_words());
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
    let mut values: Vec<[f32; WIDE]> = (0..net.n_nodes())
        .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
        .collect();
    let mut group = c.benchmark_group("activate_64_lanes");
    group.throughput(Throughput::Elements(WIDE as u64));
    for &path in wide::available_paths() {
        group.bench_function(format!("{path:?}"), |b| {
            b.iter(|| {
                wide::activate_on(path, code, &mut values);
                values[N_INPUTS][0]
            })
        });
    }
    group.finish();
}

/// One activation of the same network at each width of the think stage's rows, on the widest
/// path: how the cost of a group grows with its lanes.
fn activate_by_width(c: &mut Criterion) {
    fn one<const W: usize>(
        group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        code: NetCode<'_>,
        n: usize,
    ) {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        let mut values: Vec<[f32; W]> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        group.throughput(Throughput::Elements(W as u64));
        group.bench_function(format!("{W}"), |b| {
            b.iter(|| {
                wide::activate_on(wide::path(), code, &mut values);
                values[N_INPUTS][0]
            })
        });
    }
    let net = evolved_size_network(3, 8, 60, 10)
        .compile(N_INPUTS)
        .unwrap();
    let code = NetCode(net.code_words());
    let mut group = c.benchmark_group("activate_lanes");
    {
        // One agent, scalar: what a team of mixed networks does slot by slot.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        let inputs: Vec<f32> = (0..N_INPUTS).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut state = vec![0.0f32; net.n_nodes()];
        group.throughput(Throughput::Elements(1));
        group.bench_function("1 (scalar)", |b| {
            b.iter(|| {
                code.activate(&mut state, &inputs);
                state[N_INPUTS]
            })
        });
    }
    one::<4>(&mut group, code, net.n_nodes());
    one::<8>(&mut group, code, net.n_nodes());
    one::<16>(&mut group, code, net.n_nodes());
    one::<24>(&mut group, code, net.n_nodes());
    one::<32>(&mut group, code, net.n_nodes());
    one::<48>(&mut group, code, net.n_nodes());
    one::<64>(&mut group, code, net.n_nodes());
    group.finish();
}

fn sin_cos(c: &mut Criterion) {
    let x: [f32; wide::NARROW] = std::array::from_fn(|i| i as f32 * 0.37 - 3.0);
    let mut group = c.benchmark_group("sin_cos_16_lanes");
    group.throughput(Throughput::Elements(wide::NARROW as u64));
    for &path in wide::available_paths() {
        group.bench_function(format!("{path:?}"), |b| {
            b.iter(|| wide::sin_cos_on(path, std::hint::black_box(x)))
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    sense_block,
    sense_by_width,
    activate,
    activate_by_width,
    sin_cos
);
criterion_main!(benches);
