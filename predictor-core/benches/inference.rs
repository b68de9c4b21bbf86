//! Encoder step and full predict at the paper's sizes: F = 32, E = 50, H = 20, V = 11 (10 actions + END), and
//! one plan over the 11 beams with the example assembly scenario's shape (2 states, 3 robot actions, H = 3).
//! `cargo bench -p predictor-core`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use predictor_core::host::HostModel;
use predictor_core::{AnticipatorOf, Candidates, ContextMode, CoopDims, CoopModel, Dims, Model, plan};

/// The anticipator on the host's fastest float backend (the column-major decoder on AVX2 builds).
type HostAnticipator<'m, const W: usize> = AnticipatorOf<HostModel<'m>, W, 11, 8>;

fn dims(context: ContextMode) -> Dims {
    Dims { context, ..Dims::paper_anticipation(32, 11) }
}

fn params(n: usize) -> Vec<f32> {
    let mut s = 1u32;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 0.6
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let frames: Vec<Vec<f32>> =
        (0..3).map(|k| (0..32).map(|i| ((i * 7 + k * 3) % 11) as f32 * 0.1 - 0.5).collect()).collect();

    let d = dims(ContextMode::Streaming);
    let p = params(d.param_count());
    let model = Model::new(d, &p).unwrap();
    let mut ant: HostAnticipator<'_, 0> = AnticipatorOf::new(predictor_core::host::host_model(model)).unwrap();
    c.bench_function("encoder step (F=32, E=50, H=20)", |b| b.iter(|| ant.step(black_box(&frames[0])).unwrap()));

    let d = dims(ContextMode::Window(3));
    let p = params(d.param_count());
    let model = Model::new(d, &p).unwrap();
    let mut ant: HostAnticipator<'_, 3> = AnticipatorOf::new(predictor_core::host::host_model(model)).unwrap();
    c.bench_function("full predict (3 frames, K=11, N=8)", |b| {
        b.iter(|| {
            ant.reset();
            for f in &frames {
                ant.step(black_box(f)).unwrap();
            }
            black_box(ant.predict(8, 11, None).unwrap())
        })
    });
    // Without END every beam is decoded at every step (1 + 7 x 11 = 78 decoder steps): the worst case. With END, a beam
    // that has ended is not decoded further, so the figure above depends on how soon this random model's beams end.
    let d_live = Dims { has_end: false, ..d };
    let p_live = params(d_live.param_count());
    let live = Model::new(d_live, &p_live).unwrap();
    let mut ant_live: HostAnticipator<'_, 3> = AnticipatorOf::new(predictor_core::host::host_model(live)).unwrap();
    c.bench_function("full predict, no END (every beam live)", |b| {
        b.iter(|| {
            ant_live.reset();
            for f in &frames {
                ant_live.step(black_box(f)).unwrap();
            }
            black_box(ant_live.predict(8, 11, None).unwrap())
        })
    });
    c.bench_function("greedy predict (3 frames, K=1, N=8)", |b| {
        b.iter(|| {
            ant.reset();
            for f in &frames {
                ant.step(black_box(f)).unwrap();
            }
            black_box(ant.predict(8, 1, None).unwrap())
        })
    });
    ant.reset();
    for f in &frames {
        ant.step(f).unwrap();
    }
    let pred = ant.predict(8, 11, None).unwrap();
    let cd = CoopDims { states: 2, human: 11, robot: 3, initial: 0 };
    let next: Vec<u8> = (0..cd.table_len()).map(|i| (i % 2) as u8).collect();
    let reward: Vec<f32> = params(cd.table_len());
    let coop = CoopModel::new(cd, &next, &reward).unwrap();
    c.bench_function("plan (K=11, H=3, 27 candidates)", |b| {
        b.iter(|| black_box(plan(&coop, 0, black_box(&pred.beams), Candidates::All { horizon: 3 }).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
