//! The batched ECS world against the plain reference episode: bit for bit, alone and mixed into
//! large batches, on one thread and on two.

mod common;

use common::*;
use mmevo_systems::*;
use rand::{Rng, SeedableRng};
use std::sync::Arc;

fn setup(n_nets: usize, seed: u64) -> (Vec<NetworkDesc>, Arc<Vec<CompiledNetwork>>) {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let descs: Vec<NetworkDesc> = (0..n_nets).map(|_| random_desc(&mut rng)).collect();
    let nets = descs.iter().map(|d| d.compile(N_INPUTS).unwrap()).collect();
    (descs, Arc::new(nets))
}

/// `n` random episodes, every `traced_every`-th traced, every `mixed_every`-th free to mix
/// networks in its team ([`random_spec`]), the others one network for all four slots.
fn shared_network_specs(
    rng: &mut impl Rng,
    n_nets: usize,
    n: usize,
    traced_every: usize,
    mixed_every: usize,
) -> Vec<EpisodeSpec> {
    (0..n)
        .map(|i| {
            let mut s = random_spec(rng, n_nets, i % traced_every == 0);
            if i % mixed_every != 0 {
                s.networks = [rng.random_range(0..n_nets as u32); 4];
            }
            s
        })
        .collect()
}

fn check(cfg: &BattleConfig, descs: &[NetworkDesc], spec: &EpisodeSpec, out: &EpisodeOutcome) {
    let d = spec.networks.map(|n| &descs[n as usize]);
    let r = play(
        cfg,
        &[d[0], d[1], d[2], d[3]],
        spec.task,
        spec.level_speed,
        spec.seed,
    );
    assert_eq!(out.steps_run, r.steps_run, "{spec:?}");
    assert_eq!(out.end, r.end, "{spec:?}");
    assert_eq!(out.damage_taken, r.damage_taken, "{spec:?}");
    assert_eq!(out.time_alive, r.time_alive, "{spec:?}");
    assert_eq!(out.mode_usage, r.mode_usage, "{spec:?}");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&out.objectives), bits(&r.objectives), "{spec:?}");
    if let Some(tr) = &out.trace {
        assert_eq!(tr.frames.len(), r.trace.frames.len());
        for (a, b) in tr.frames.iter().zip(&r.trace.frames) {
            assert_eq!(a, b, "first differing frame, {spec:?}");
        }
        assert_eq!(tr, &r.trace);
    }
}

#[test]
fn traces_match_the_reference_bit_for_bit() {
    init_threads(2);
    let cfg = BattleConfig::default();
    let (descs, nets) = setup(60, 11);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(12);
    let specs: Vec<EpisodeSpec> = (0..120)
        .map(|_| random_spec(&mut rng, descs.len(), true))
        .collect();
    for parallel in [false, true] {
        let (outs, _) = run_batch(&cfg, nets.clone(), &specs, parallel).unwrap();
        let mut kinds = std::collections::BTreeMap::new();
        // Steps where softmax arbitration drew a mode other than the most preferred one.
        let mut softmax_not_argmax = 0;
        for (spec, out) in specs.iter().zip(&outs) {
            check(&cfg, &descs, spec, out);
            for f in &out.trace.as_ref().unwrap().frames {
                for e in &f.events {
                    *kinds.entry(e.kind.clone()).or_insert(0) += 1;
                }
                for m in &f.monsters {
                    let d = &descs[spec.networks[m.slot as usize] as usize];
                    let (Some(outputs), Some(mode)) = (&m.outputs, m.mode) else {
                        continue;
                    };
                    if matches!(d.arbitration, Arbitration::Softmax { .. }) && d.modes.len() > 1 {
                        let prefs: Vec<f32> = outputs.chunks(3).map(|c| c[2]).collect();
                        let best = (0..prefs.len())
                            .fold(0, |b, i| if prefs[i] > prefs[b] { i } else { b });
                        softmax_not_argmax += (mode as usize != best) as usize;
                    }
                }
            }
        }
        assert!(softmax_not_argmax > 0, "softmax draws were never exercised");
        // The comparison means something only if the episodes exercise every rule.
        for k in [
            "bat_hit",
            "contact_hit",
            "monster_death",
            "respawn",
            "escape",
        ] {
            assert!(
                kinds.get(k).copied().unwrap_or(0) > 0,
                "no {k} event in {kinds:?}"
            );
        }
    }
}

#[test]
fn thousand_episodes_match_the_reference_alone_and_in_a_batch_of_ten_thousand() {
    init_threads(2);
    let cfg = BattleConfig::default();
    let (descs, nets) = setup(300, 21);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(22);
    let specs: Vec<EpisodeSpec> = (0..1000)
        .map(|_| random_spec(&mut rng, descs.len(), false))
        .collect();
    // Alone, on one thread and on two.
    let (one, untimed) = run_batch(&cfg, nets.clone(), &specs, false).unwrap();
    let (two, _) = run_batch(&cfg, nets.clone(), &specs, true).unwrap();
    assert_eq!(one, two);
    // Stage by stage with timers, as `mmevo bench` times it, instead of the fused step.
    let (timed, stats) = run_batch_on(
        &cfg,
        nets.clone(),
        &specs,
        false,
        MAX_WORLD_EPISODES,
        true,
        wide::path(),
    )
    .unwrap();
    assert_eq!(
        one, timed,
        "the timed stages give other outcomes than the fused step"
    );
    assert!(untimed.stage_seconds.is_empty());
    assert_eq!(stats.stage_seconds.len(), 7);
    assert!(
        stats
            .stage_seconds
            .iter()
            .any(|&(name, s)| name == "sense" && s > 0.0)
    );
    for (spec, out) in specs.iter().zip(&one) {
        check(&cfg, &descs, spec, out);
    }
    // Mixed, at random places, into a batch of 10,000 other episodes.
    let mut mixed: Vec<(Option<usize>, EpisodeSpec)> = (0..9000)
        .map(|_| (None, random_spec(&mut rng, descs.len(), false)))
        .collect();
    for (i, s) in specs.iter().enumerate() {
        let at = rng.random_range(0..=mixed.len());
        mixed.insert(at, (Some(i), s.clone()));
    }
    let big: Vec<EpisodeSpec> = mixed.iter().map(|(_, s)| s.clone()).collect();
    for parallel in [false, true] {
        let (outs, stats) = run_batch(&cfg, nets.clone(), &big, parallel).unwrap();
        assert_eq!(outs.len(), 10_000);
        assert!(stats.monster_steps > 0);
        for ((orig, _), out) in mixed.iter().zip(&outs) {
            if let Some(i) = orig {
                assert_eq!(out, &one[*i], "episode {i} differs inside the big batch");
            }
        }
    }
}

#[test]
fn outcomes_do_not_depend_on_how_a_batch_is_cut_into_worlds() {
    init_threads(2);
    let cfg = BattleConfig {
        steps: 200,
        ..BattleConfig::default()
    };
    let (descs, nets) = setup(40, 31);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(32);
    let specs: Vec<EpisodeSpec> = (0..300)
        .map(|_| random_spec(&mut rng, descs.len(), false))
        .collect();
    let (whole, _) = run_batch_in_worlds(&cfg, nets.clone(), &specs, true, 300).unwrap();
    for size in [1, 7, 64] {
        let (cut, stats) =
            run_batch_in_worlds(&cfg, nets.clone(), &specs, size % 2 == 0, size).unwrap();
        assert_eq!(cut, whole, "worlds of {size} episodes");
        assert_eq!(stats.episodes, 300);
    }
    // A bad episode is reported with its index in the whole batch, before anything is played.
    let mut bad = specs.clone();
    bad[250].level_speed = 2.0;
    let err = run_batch_in_worlds(&cfg, nets, &bad, true, 64).unwrap_err();
    assert_eq!(err.field, "episodes[250].level_speed");
}

#[test]
fn one_world_stepping_its_stages_on_the_pool_matches_one_thread_and_the_reference() {
    // `run_batch` shares worlds out to threads, each world on one thread; a single `Batch` can
    // also hand each stage to the compute task pool. Both must give the same bits.
    init_threads(2);
    let cfg = BattleConfig {
        steps: 300,
        ..BattleConfig::default()
    };
    let (descs, nets) = setup(60, 41);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(42);
    let n = 2 * mmevo_systems::MIN_PARALLEL_EPISODES;
    let specs: Vec<EpisodeSpec> = (0..n)
        .map(|_| random_spec(&mut rng, descs.len(), false))
        .collect();
    let (pooled, _) = mmevo_systems::Batch::new(&cfg, nets.clone(), &specs, true)
        .unwrap()
        .run();
    let (alone, _) = run_batch(&cfg, nets.clone(), &specs, false).unwrap();
    assert_eq!(pooled, alone);
    let (pooled_timed, _) = mmevo_systems::Batch::new(&cfg, nets.clone(), &specs, true)
        .unwrap()
        .timed(true)
        .run();
    assert_eq!(pooled_timed, alone);
    for (spec, out) in specs.iter().zip(&pooled).step_by(7) {
        check(&cfg, &descs, spec, out);
    }
}

#[test]
fn batches_are_cut_into_equal_worlds_a_multiple_of_the_threads_the_last_ones_halved() {
    use mmevo_systems::world_sizes;
    assert_eq!(world_sizes(10_000, 4096, 1), vec![3334, 3333, 3333]);
    // Two worlds a thread or more: the last `threads` worlds in halves.
    assert_eq!(
        world_sizes(10_000, 4096, 2),
        vec![2500, 2500, 1250, 1250, 1250, 1250]
    );
    assert_eq!(
        world_sizes(1000, 256, 2),
        vec![250, 250, 125, 125, 125, 125]
    );
    assert_eq!(
        world_sizes(1001, 256, 2),
        vec![251, 250, 125, 125, 125, 125]
    );
    // Fewer than two worlds a thread: equal worlds.
    assert_eq!(world_sizes(156, 4096, 2), vec![78, 78]);
    assert_eq!(world_sizes(3, 4096, 4), vec![1, 1, 1]);
    assert_eq!(world_sizes(0, 4096, 2), Vec::<usize>::new());
    assert_eq!(world_sizes(5, 1, 1), vec![1; 5]);
    // A world of one episode is not halved.
    assert_eq!(world_sizes(5, 1, 2), vec![1; 5]);
    for (n, w, t) in [
        (1, 1, 1),
        (999, 64, 3),
        (4097, 4096, 2),
        (12, 5, 8),
        (100_000, 256, 2),
        (37, 3, 4),
    ] {
        let s = world_sizes(n, w, t);
        assert_eq!(s.iter().sum::<usize>(), n, "{n} {w} {t}");
        assert!(s.iter().all(|&x| x >= 1 && x <= w), "{n} {w} {t}");
        // Equal worlds (within one episode), a multiple of the threads, then the halves.
        let k = if t > 1 {
            (n.div_ceil(w).div_ceil(t) * t).min(n)
        } else {
            n.div_ceil(w)
        };
        let full = if t > 1 && k >= 2 * t { k - t } else { k };
        let (first, rest) = s.split_at(full);
        assert!(first.iter().max().unwrap() - first.iter().min().unwrap() <= 1);
        for (pair, whole) in rest.chunks(2).zip(&first[..rest.len() / 2]) {
            let half: usize = pair.iter().sum();
            assert!(half.abs_diff(*whole) <= 1, "{n} {w} {t}: {s:?}");
        }
    }
}

#[test]
fn cuts_between_worlds_move_to_the_nearest_network_change_within_reach() {
    use mmevo_systems::align_cuts;
    // Networks change every 96 episodes (as the bench's 10,000 episodes of 104 networks do).
    let change = |p: usize| p.is_multiple_of(96);
    let sizes = vec![250; 4];
    assert_eq!(align_cuts(&sizes, change, 64), vec![288, 192, 288, 232]);
    // Out of reach, a cut stays where it was.
    assert_eq!(align_cuts(&sizes, change, 30), vec![250, 230, 288, 232]);
    assert_eq!(align_cuts(&sizes, change, 0), sizes);
    // Ties go to the earlier place.
    assert_eq!(align_cuts(&[10, 10], |p| p == 8 || p == 12, 2), vec![8, 12]);
    // Random sizes and change points: the sizes sum to the batch, every world keeps an
    // episode, and a cut moves only onto a change, by at most the reach.
    let mut seed = 7u64;
    let mut next = |m: usize| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as usize % m
    };
    for _ in 0..2_000 {
        let k = 1 + next(8);
        let sizes: Vec<usize> = (0..k).map(|_| 1 + next(20)).collect();
        let n: usize = sizes.iter().sum();
        let changes: Vec<bool> = (0..=n).map(|_| next(4) == 0).collect();
        let tol = next(10);
        let out = align_cuts(&sizes, |p| changes[p], tol);
        assert_eq!(out.len(), k);
        assert_eq!(out.iter().sum::<usize>(), n, "{sizes:?} -> {out:?}");
        assert!(out.iter().all(|&s| s >= 1), "{sizes:?} -> {out:?}");
        // (A cut where the ones before it leave no room is pushed on to the first place left.)
        let (mut ideal, mut cut) = (0, 0);
        for i in 0..k - 1 {
            ideal += sizes[i];
            let stays = ideal.clamp(cut + 1, n - (k - 1 - i));
            cut += out[i];
            assert!(
                cut == stays || (changes[cut] && cut.abs_diff(ideal) <= tol),
                "{sizes:?} -> {out:?}, tol {tol}"
            );
        }
    }
}

#[test]
fn teams_of_one_network_activated_in_groups_match_the_reference() {
    // Few networks and many teams sharing each: the think stage activates up to 16 teams of a
    // network together, and every group size from 1 to 16 comes up as episodes end. Softmax,
    // preference and multitask networks all occur among the random ones.
    init_threads(2);
    let cfg = BattleConfig {
        steps: 300,
        ..BattleConfig::default()
    };
    let (descs, nets) = setup(5, 41);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(42);
    let specs = shared_network_specs(&mut rng, descs.len(), 400, 50, 8);
    let (outs, _) = run_batch(&cfg, nets.clone(), &specs, false).unwrap();
    for (spec, out) in specs.iter().zip(&outs) {
        check(&cfg, &descs, spec, out);
    }
    // The same outcomes when worlds are small (groups are cut by world) and on the pool.
    let (small, _) = run_batch_in_worlds(&cfg, nets.clone(), &specs, true, 5).unwrap();
    assert_eq!(small, outs);
}

#[test]
fn held_group_rows_are_written_back_when_a_batch_turns_to_its_stages() {
    // The fused step keeps the node values of unchanged groups in their rows (`HeldGroups`);
    // a batch that turns to stage-by-stage steps part way, and back, must give the outcomes
    // of a batch played one way throughout.
    init_threads(2);
    let cfg = BattleConfig {
        steps: 300,
        ..BattleConfig::default()
    };
    let (descs, nets) = setup(6, 43);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(44);
    let specs = shared_network_specs(&mut rng, descs.len(), 200, 1000, 9);
    let whole = |timed: bool| {
        let b = Batch::new(&cfg, nets.clone(), &specs, false).unwrap();
        b.timed(timed).run().0
    };
    let (fused, staged) = (whole(false), whole(true));
    assert_eq!(fused, staged);
    for (spec, out) in specs.iter().zip(&fused) {
        check(&cfg, &descs, spec, out);
    }
    for turn in [1, 7, 40] {
        let mut b = Batch::new(&cfg, nets.clone(), &specs, false).unwrap();
        let mut timed = false;
        let mut steps = 0;
        while b.running() > 0 {
            if steps % turn == 0 {
                timed = !timed;
                b = b.timed(timed);
            }
            b.step();
            steps += 1;
        }
        let (outs, _) = b.run();
        assert_eq!(outs, fused, "turning every {turn} steps");
    }
}

/// `specs` played on every vector path the processor runs give `want`: in worlds stepped on one
/// thread (stage by stage with timers when `timed`) and on the pool in small worlds.
fn same_on_every_path(
    cfg: &BattleConfig,
    nets: &Arc<Vec<CompiledNetwork>>,
    specs: &[EpisodeSpec],
    want: &[EpisodeOutcome],
    timed: bool,
) {
    for &path in wide::available_paths() {
        let one = MAX_WORLD_EPISODES;
        let (got, _) = run_batch_on(cfg, nets.clone(), specs, false, one, timed, path).unwrap();
        assert_eq!(
            got,
            want,
            "{path:?} gives other outcomes than {:?}",
            wide::path()
        );
        let (pooled, _) = run_batch_on(cfg, nets.clone(), specs, true, 40, false, path).unwrap();
        assert_eq!(pooled, want, "{path:?} on the pool");
    }
}

/// Networks that read one to four inputs, as a Feature Selective start does: the sense stages
/// compute only those, so every kind of input is here alone (the opponent's angles, a
/// teammate's, each kind of ray).
fn sparse_setup(n_nets: usize, seed: u64) -> (Vec<NetworkDesc>, Arc<Vec<CompiledNetwork>>) {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let descs: Vec<NetworkDesc> = (0..n_nets)
        .map(|k| {
            let mut d = random_desc(&mut rng);
            let outputs: Vec<u32> = d
                .nodes
                .iter()
                .filter(|n| n.kind != NodeKind::Input)
                .map(|n| n.id)
                .collect();
            d.links.retain(|l| l.source >= N_INPUTS as u32);
            for j in 0..1 + k % 4 {
                // Network k reads input k first, so every input is read alone by some network.
                let source = if j == 0 {
                    (k % N_INPUTS) as u32
                } else {
                    rng.random_range(0..N_INPUTS as u32)
                };
                d.links.push(LinkDesc {
                    source,
                    target: outputs[rng.random_range(0..outputs.len())],
                    weight: rng.random_range(-6.0..6.0),
                });
            }
            // Something to move them, so rays and contacts change.
            let thrust = d.modes[0].thrust;
            d.links.push(LinkDesc {
                source: (k % N_INPUTS) as u32,
                target: thrust,
                weight: 2.0,
            });
            d
        })
        .collect();
    let nets = descs.iter().map(|d| d.compile(N_INPUTS).unwrap()).collect();
    (descs, Arc::new(nets))
}

#[test]
fn networks_reading_few_inputs_match_the_reference_on_every_path() {
    // The blocks skip every input no link of the block's networks leaves; what they compute
    // must still be the reference's bits, shared and mixed teams, traced (all inputs) or not.
    init_threads(2);
    let cfg = BattleConfig {
        steps: 200,
        ..BattleConfig::default()
    };
    let (descs, nets) = sparse_setup(2 * N_INPUTS, 61);
    let reads: Vec<u32> = nets.iter().map(|n| n.input_reads().count_ones()).collect();
    assert!(reads.iter().all(|&r| (1..=4).contains(&r)), "{reads:?}");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(62);
    let mut specs = shared_network_specs(&mut rng, descs.len(), 400, 25, 5);
    // Every network leads a shared team at least once.
    for (i, s) in specs.iter_mut().enumerate().take(descs.len()) {
        s.networks = [i as u32; 4];
        s.trace = false;
    }
    let (want, _) = run_batch(&cfg, nets.clone(), &specs, false).unwrap();
    for (spec, out) in specs.iter().zip(&want) {
        check(&cfg, &descs, spec, out);
    }
    same_on_every_path(&cfg, &nets, &specs, &want, true);
}

#[test]
fn a_batch_gives_the_same_bits_on_every_vector_path() {
    // The kernels run compiled for SSE2, AVX2 or AVX-512 (`wide`); whichever a machine has, a
    // batch must come out the same, traces included. Shared-network teams (blocks, groups and
    // 16-lane moves) and mixed ones, both tasks, some traced.
    init_threads(2);
    let cfg = BattleConfig {
        steps: 300,
        ..BattleConfig::default()
    };
    let (descs, nets) = setup(8, 51);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(52);
    let specs = shared_network_specs(&mut rng, descs.len(), 300, 30, 4);
    let paths = wide::available_paths();
    let widest = wide::path();
    let (want, _) = run_batch(&cfg, nets.clone(), &specs, false).unwrap();
    assert!(want.iter().any(|o| o.trace.is_some()));
    same_on_every_path(&cfg, &nets, &specs, &want, false);
    for (spec, out) in specs.iter().zip(&want).step_by(7) {
        check(&cfg, &descs, spec, out);
    }
    assert_eq!(paths.first(), Some(&wide::Path::Baseline));
    assert_eq!(paths.last(), Some(&widest));
}

#[test]
fn vector_paths_are_named_and_checked() {
    for p in wide::Path::ALL {
        match wide::Path::parse(p.name()) {
            Ok(q) => assert_eq!(q, p),
            Err(e) => {
                assert!(!wide::runs(p), "{p:?} runs but does not parse: {e}");
                assert!(e.contains("does not run"), "{e}");
            }
        }
    }
    let e = wide::Path::parse("avx1024").unwrap_err();
    assert!(e.contains("allowed: baseline, avx2, avx512"), "{e}");
}
