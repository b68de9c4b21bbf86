//! Beam search against exhaustive enumeration and against a greedy decoder written here.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

mod common;

use common::{Gen, anticipation_dims};
use predictor_core::capacity::MAX_VOCAB;
use predictor_core::host::{argmax, decoder_step, exhaustive};
use predictor_core::{Anticipator, ContextMode, Error, Field, LstmState, Model};

/// All sequences by exhaustive enumeration, sorted best-first (log-probability, then lexicographic).
fn enumerate(model: &Model<'_>, ctx: &LstmState, first: usize, n: usize) -> Vec<(Vec<u8>, f32)> {
    let mut all = Vec::new();
    exhaustive(model, ctx, first, n, &mut |s, lp| all.push((s.to_vec(), lp))).unwrap();
    all.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    all
}

#[test]
fn beam_equals_exhaustive_when_width_covers_every_sequence() {
    let mut g = Gen(1);
    for seed in 0..20u64 {
        let has_end = seed % 2 == 0;
        let d = anticipation_dims(3, 4, 5, 3, has_end, ContextMode::Window(2));
        let params = g.vec(d.param_count(), 1.2);
        let model = Model::new(d, &params).unwrap();
        // V = 3, N = 3: 27 sequences <= K = 27.
        let mut ant: Anticipator<'_, 2, 27, 3> = Anticipator::new(model).unwrap();
        for _ in 0..2 {
            ant.step(&g.vec(3, 1.0)).unwrap();
        }
        let pred = ant.predict(3, 27, None).unwrap();
        let all = enumerate(&model, &ant.context().unwrap(), 3, 3);
        assert_eq!(pred.beams.len(), all.len().min(27), "seed {seed}");
        let mut ours: Vec<(Vec<u8>, f32)> = pred.beams.iter().map(|b| (b.actions.to_vec(), b.log_prob)).collect();
        // Same scores in the same order, bit for bit.
        let ours_scores: Vec<u32> = ours.iter().map(|x| x.1.to_bits()).collect();
        let all_scores: Vec<u32> = all.iter().map(|x| x.1.to_bits()).collect();
        assert_eq!(ours_scores, all_scores, "seed {seed}");
        ours.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        assert_eq!(ours, all, "seed {seed}");
        if has_end {
            // With END the futures are variable-length and beam search saw all of them: mass 1.
            assert!((pred.mass - 1.0).abs() < 1e-5, "mass {}", pred.mass);
        }
    }
}

#[test]
fn beam_top_k_are_the_exhaustive_top_k() {
    let mut g = Gen(2);
    for _ in 0..10 {
        let d = anticipation_dims(4, 6, 6, 5, true, ContextMode::Streaming);
        let params = g.vec(d.param_count(), 0.3);
        let model = Model::new(d, &params).unwrap();
        let mut ant: Anticipator<'_, 0, 5, 1> = Anticipator::new(model).unwrap();
        ant.step(&g.vec(4, 1.0)).unwrap();
        // One step: the beams are exactly the 5 actions sorted by probability.
        let pred = ant.predict(1, 5, None).unwrap();
        let all = enumerate(&model, &ant.context().unwrap(), 5, 1);
        let ours: Vec<(Vec<u8>, f32)> = pred.beams.iter().map(|b| (b.actions.to_vec(), b.log_prob)).collect();
        assert_eq!(ours, all);
    }
}

/// Greedy decoding written plainly: argmax at each step, feeding it back; END stays END.
fn greedy(model: &Model<'_>, ctx: &LstmState, first: usize, n: usize) -> (Vec<u8>, f32) {
    let v = model.dims().vocab as usize;
    let end = model.dims().end_action();
    let mut s = *ctx;
    let mut input = first;
    let (mut seq, mut lp) = (Vec::new(), 0.0f32);
    let mut lps = [0.0f32; MAX_VOCAB];
    for _ in 0..n {
        if seq.last().is_some() && seq.last().copied() == end {
            seq.push(end.unwrap());
            continue;
        }
        decoder_step(model, input, &mut s, &mut lps);
        let a = argmax(&lps[..v]).unwrap();
        lp += lps[a];
        seq.push(a as u8);
        input = a;
    }
    (seq, lp)
}

#[test]
fn width_one_is_greedy() {
    let mut g = Gen(3);
    for seed in 0..30 {
        let d = anticipation_dims(5, 8, 7, 6, seed % 3 != 0, ContextMode::Window(3));
        let params = g.vec(d.param_count(), 0.9);
        let model = Model::new(d, &params).unwrap();
        let mut ant: Anticipator<'_, 3, 1, 10> = Anticipator::new(model).unwrap();
        for _ in 0..4 {
            ant.step(&g.vec(5, 1.0)).unwrap();
        }
        let pred = ant.predict(10, 1, None).unwrap();
        let (seq, lp) = greedy(&model, &ant.context().unwrap(), 6, 10);
        assert_eq!(pred.beams[0].actions.to_vec(), seq);
        assert_eq!(pred.beams[0].log_prob.to_bits(), lp.to_bits());
    }
}

#[test]
fn beams_are_ordered_and_mass_at_most_one() {
    let mut g = Gen(4);
    for _ in 0..30 {
        let d = anticipation_dims(4, 6, 8, 11, true, ContextMode::Window(3));
        let params = g.vec(d.param_count(), 0.7);
        let model = Model::new(d, &params).unwrap();
        let mut ant: Anticipator<'_, 3, 11, 8> = Anticipator::new(model).unwrap();
        for _ in 0..3 {
            ant.step(&g.vec(4, 1.0)).unwrap();
        }
        let pred = ant.predict(8, 11, None).unwrap();
        assert_eq!(pred.beams.len(), 11);
        for w in pred.beams.windows(2) {
            assert!(w[0].log_prob >= w[1].log_prob);
            assert!(w[0].prob >= w[1].prob);
        }
        let mut sum = 0.0f32;
        for b in &pred.beams {
            assert_eq!(b.prob.to_bits(), libm::expf(b.log_prob).to_bits());
            sum += b.prob;
        }
        assert_eq!(sum.to_bits(), pred.mass.to_bits());
        assert!(pred.mass <= 1.0 + 1e-6);
        // Distinct sequences.
        for (i, a) in pred.beams.iter().enumerate() {
            for b in &pred.beams[i + 1..] {
                assert_ne!(a.actions, b.actions);
            }
        }
    }
}

#[test]
fn ties_break_by_lower_action_id() {
    // All-zero weights: every action equally likely at every step, so every score ties.
    let d = anticipation_dims(2, 3, 2, 4, false, ContextMode::Window(1));
    let params = vec![0.0f32; d.param_count()];
    let model = Model::new(d, &params).unwrap();
    let mut ant: Anticipator<'_, 1, 3, 2> = Anticipator::new(model).unwrap();
    ant.step(&[1.0, -1.0]).unwrap();
    let pred = ant.predict(2, 3, None).unwrap();
    let seqs: Vec<Vec<u8>> = pred.beams.iter().map(|b| b.actions.to_vec()).collect();
    // Step 1 keeps actions 0, 1, 2 (lowest ids); step 2: parent 0's children first.
    assert_eq!(seqs, vec![vec![0, 0], vec![0, 1], vec![0, 2]]);
    for b in &pred.beams {
        assert_eq!(b.log_prob, 2.0 * -libm::logf(4.0));
    }
}

#[test]
fn end_is_absorbing() {
    // Projection bias strongly favours END (id 2): every beam ends right away except the lower ones.
    let d = anticipation_dims(2, 2, 2, 3, true, ContextMode::Window(1));
    let mut params = vec![0.0f32; d.param_count()];
    let l = d.layout();
    params[l.proj_b.0 + 2] = 5.0;
    let model = Model::new(d, &params).unwrap();
    let mut ant: Anticipator<'_, 1, 4, 4> = Anticipator::new(model).unwrap();
    ant.step(&[0.0, 0.0]).unwrap();
    let pred = ant.predict(4, 4, None).unwrap();
    assert_eq!(pred.beams[0].actions.to_vec(), vec![2, 2, 2, 2]);
    assert_eq!(pred.beams[0].until_end(Some(2)), &[] as &[u8]);
    // p(END) = e^5 / (e^5 + 2)
    let p_end = (5.0f64.exp() / (5.0f64.exp() + 2.0)) as f32;
    assert!((pred.beams[0].prob - p_end).abs() < 1e-6);
    for b in &pred.beams {
        if let Some(k) = b.actions.iter().position(|&a| a == 2) {
            assert!(b.actions[k..].iter().all(|&a| a == 2), "{:?}", b.actions);
        }
    }
}

#[test]
fn requests_beyond_capacity_are_errors() {
    let d = anticipation_dims(2, 2, 2, 3, true, ContextMode::Window(2));
    let params = vec![0.1f32; d.param_count()];
    let model = Model::new(d, &params).unwrap();
    let mut ant: Anticipator<'_, 2, 4, 5> = Anticipator::new(model).unwrap();
    assert_eq!(ant.predict(6, 1, None), Err(Error::OutOfRange { field: Field::Horizon, value: 6, max: 5 }));
    assert_eq!(ant.predict(0, 1, None), Err(Error::OutOfRange { field: Field::Horizon, value: 0, max: 5 }));
    assert_eq!(ant.predict(3, 5, None), Err(Error::OutOfRange { field: Field::Beams, value: 5, max: 4 }));
    assert_eq!(ant.predict(3, 0, None), Err(Error::OutOfRange { field: Field::Beams, value: 0, max: 4 }));
    assert_eq!(ant.step(&[1.0]), Err(Error::FrameLength { expected: 2, got: 1 }));
    assert_eq!(ant.step(&[1.0, f32::NAN]), Err(Error::NonFiniteFrame { index: 1 }));
    // A window capacity smaller than the model's window.
    assert_eq!(
        Anticipator::<'_, 1, 4, 5>::new(model).err(),
        Some(Error::OutOfRange { field: Field::Window, value: 2, max: 1 })
    );
    assert!(predictor_core::IntentionTracker::<'_, 2>::new(model).is_err());
    // Before any frame the context is the zero state and predict still works.
    ant.reset();
    assert_eq!(ant.context(), Ok(LstmState::ZERO));
    assert!(ant.predict(5, 4, None).is_ok());
}

#[test]
fn window_keeps_only_the_last_w_frames() {
    let mut g = Gen(9);
    let d = anticipation_dims(3, 4, 4, 3, true, ContextMode::Window(3));
    let params = g.vec(d.param_count(), 0.8);
    let model = Model::new(d, &params).unwrap();
    let frames: Vec<Vec<f32>> = (0..7).map(|_| g.vec(3, 1.0)).collect();
    let mut long: Anticipator<'_, 3, 2, 2> = Anticipator::new(model).unwrap();
    for f in &frames {
        long.step(f).unwrap();
    }
    let mut short: Anticipator<'_, 8, 2, 2> = Anticipator::new(model).unwrap();
    for f in &frames[4..] {
        short.step(f).unwrap();
    }
    assert_eq!(long.context().unwrap(), short.context().unwrap());
    // And differs from encoding all 7 in a streaming model.
    let mut ds = d;
    ds.context = ContextMode::Streaming;
    let streaming = Model::new(ds, &params).unwrap();
    let mut all: Anticipator<'_, 0, 2, 2> = Anticipator::new(streaming).unwrap();
    for f in &frames {
        all.step(f).unwrap();
    }
    assert_ne!(all.context().unwrap(), long.context().unwrap());
}

/// Beam search written plainly: every hypothesis decoded from its own state copy, every candidate collected, sorted by
/// the documented order (score, then the parent's rank, then the step's log-probability, then the action id), the
/// best `width` kept. No sharing between children, no skipping of hypotheses.
fn plain_beam(model: &Model<'_>, ctx: &LstmState, first: usize, n: usize, width: usize) -> Vec<(Vec<u8>, u32)> {
    let v = model.dims().vocab as usize;
    let end = model.dims().end_action();
    // (actions, score, state, finished)
    let mut hyps: Vec<(Vec<u8>, f32, LstmState, bool)> = vec![(Vec::new(), 0.0, *ctx, false)];
    for _ in 0..n {
        let mut cands: Vec<(f32, usize, f32, u8, LstmState)> = Vec::new();
        for (p, (actions, score, state, finished)) in hyps.iter().enumerate() {
            if *finished {
                cands.push((*score, p, 0.0, end.unwrap(), *state));
                continue;
            }
            let mut s = *state;
            let mut lps = [0.0f32; MAX_VOCAB];
            let input = actions.last().map_or(first, |&a| usize::from(a));
            decoder_step(model, input, &mut s, &mut lps);
            for (a, &lp) in lps[..v].iter().enumerate() {
                cands.push((*score + lp, p, lp, a as u8, s));
            }
        }
        cands.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(y.2.total_cmp(&x.2)).then(x.3.cmp(&y.3)));
        cands.truncate(width);
        hyps = cands
            .into_iter()
            .map(|(score, p, _, a, s)| {
                let mut actions = hyps[p].0.clone();
                actions.push(a);
                let finished = hyps[p].3 || Some(a) == end;
                (actions, score, s, finished)
            })
            .collect();
    }
    hyps.into_iter().map(|(a, s, _, _)| (a, s.to_bits())).collect()
}

/// The search's sharing of a parent's recurrent product among its children and its skipping of hypotheses that
/// cannot place a child change nothing: the same beams, bit for bit, as the plain search above, on peaked models
/// (where children of one parent fill the list and most hypotheses fall below it) and flat ones.
#[test]
fn beam_search_equals_the_plain_search() {
    let mut g = Gen(11);
    for seed in 0..24u64 {
        let has_end = seed % 2 == 0;
        let gain = [0.3f32, 1.0, 3.0, 6.0][(seed % 4) as usize];
        let d = anticipation_dims(4, 6, 5, 6, has_end, ContextMode::Streaming);
        let params = g.vec(d.param_count(), gain);
        let model = Model::new(d, &params).unwrap();
        let mut ant: Anticipator<'_, 0, 8, 7> = Anticipator::new(model).unwrap();
        ant.step(&g.vec(4, 1.0)).unwrap();
        ant.step(&g.vec(4, 1.0)).unwrap();
        let ctx = ant.context().unwrap();
        for width in [2usize, 3, 5, 8] {
            let pred = ant.predict(7, width, None).unwrap();
            let ours: Vec<(Vec<u8>, u32)> =
                pred.beams.iter().map(|b| (b.actions.to_vec(), b.log_prob.to_bits())).collect();
            assert_eq!(ours, plain_beam(&model, &ctx, 6, 7, width), "seed {seed}, width {width}");
        }
    }
}

/// On an AVX2 build the host's column-major backend gives the plain anticipator's predictions, bit for bit: every
/// beam's actions, log-probability and probability, and the mass, for several widths and horizons after every frame.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[test]
fn the_column_backend_predicts_the_plain_backends_bits() {
    use predictor_core::AnticipatorOf;
    use predictor_core::host::ColumnModel;
    for seed in 0..24u64 {
        let mut g = Gen(seed);
        let context = if seed % 3 == 0 { ContextMode::Streaming } else { ContextMode::Window(3) };
        let (f, e, h, v) =
            (1 + g.below(6) as u16, 1 + g.below(9) as u16, 1 + g.below(20) as u16, 2 + g.below(10) as u16);
        let dims = anticipation_dims(f, e, h, v, seed % 2 == 0, context);
        let params = g.vec(dims.param_count(), 0.9);
        let model = Model::new(dims, &params).unwrap();
        let mut plain: Anticipator<'_, 3, 11, 8> = Anticipator::new(model).unwrap();
        let mut columns: AnticipatorOf<ColumnModel<'_>, 3, 11, 8> = AnticipatorOf::new(ColumnModel(model)).unwrap();
        for t in 0..5 {
            let frame = g.vec(usize::from(f), 1.5);
            plain.step(&frame).unwrap();
            columns.step(&frame).unwrap();
            for (n, k) in [(8, 11), (3, 4), (5, 1), (1, 2)] {
                let (a, b) = (plain.predict(n, k, None).unwrap(), columns.predict(n, k, None).unwrap());
                let what = format!("seed {seed} frame {t} N {n} K {k}");
                assert_eq!(a.beams.len(), b.beams.len(), "{what}");
                assert_eq!(a.mass.to_bits(), b.mass.to_bits(), "{what}: mass");
                for (x, y) in a.beams.iter().zip(&b.beams) {
                    assert_eq!(x.actions, y.actions, "{what}");
                    assert_eq!(x.log_prob.to_bits(), y.log_prob.to_bits(), "{what}: log-probability");
                    assert_eq!(x.prob.to_bits(), y.prob.to_bits(), "{what}: probability");
                }
            }
        }
    }
}
