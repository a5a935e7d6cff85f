//! NSGA-II selection: the non-dominated sort alone, and (mu + lambda) survival keeping half, on
//! random uniform points.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use mmevo::nsga2::{Points, non_dominated_sort, survival};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::hint::black_box;

const SIZES: [usize; 4] = [100, 1_000, 10_000, 100_000];
const OBJECTIVES: [usize; 3] = [2, 3, 4];

fn uniform(n: usize, m: usize) -> Vec<f64> {
    let mut rng = Pcg64Mcg::seed_from_u64((n * 10 + m) as u64);
    (0..n * m).map(|_| rng.random::<f64>()).collect()
}

fn bench(c: &mut Criterion, name: &str, run: impl Fn(Points, &[bool], usize)) {
    let mut group = c.benchmark_group(name);
    for m in OBJECTIVES {
        let active = vec![true; m];
        for n in SIZES {
            let values = uniform(n, m);
            let points = Points::new(&values, m);
            group.sample_size(if n >= 10_000 { 10 } else { 50 });
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::new(format!("m{m}"), n), &n, |b, &n| {
                b.iter(|| run(black_box(points), &active, n))
            });
        }
    }
    group.finish();
}

fn sort(c: &mut Criterion) {
    bench(c, "nsga2_sort", |points, active, _| {
        black_box(non_dominated_sort(points, active));
    });
}

fn survival_keep_half(c: &mut Criterion) {
    bench(c, "nsga2_survival_keep_half", |points, active, n| {
        black_box(survival(points, active, n / 2));
    });
}

criterion_group!(benches, sort, survival_keep_half);
criterion_main!(benches);
