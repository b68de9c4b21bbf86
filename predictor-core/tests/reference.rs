//! Both models against an independent f64 implementation written here from the equations (not from the core's
//! code): PyTorch's `nn.Linear` / `nn.LSTMCell` semantics, softmax, and the probability of a whole future.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

mod common;

use common::{Gen, anticipation_dims, intention_dims};
use predictor_core::host::{exhaustive, first_input};
use predictor_core::{Activation, Anticipator, ContextMode, DecoderStart, Dims, IntentionTracker, Model};

/// Reference weights, split by PyTorch tensor name, in f64.
struct Ref {
    d: Dims,
    p: Vec<f64>,
    /// The temperature: every distribution is the softmax of the logits divided by it.
    t: f64,
}

impl Ref {
    fn new(d: Dims, p: &[f32]) -> Self {
        Ref { d, p: p.iter().map(|&x| x as f64).collect(), t: 1.0 }
    }
    fn block(&self, r: (usize, usize)) -> &[f64] {
        &self.p[r.0..r.1]
    }
    fn act(&self, x: f64) -> f64 {
        match self.d.activation {
            Activation::Identity => x,
            Activation::Relu => x.max(0.0),
            Activation::Tanh => x.tanh(),
        }
    }
    fn linear(w: &[f64], b: &[f64], x: &[f64]) -> Vec<f64> {
        let cols = x.len();
        b.iter().enumerate().map(|(r, &bi)| bi + (0..cols).map(|c| w[r * cols + c] * x[c]).sum::<f64>()).collect()
    }
    fn lstm(w_ih: &[f64], w_hh: &[f64], b: &[f64], x: &[f64], h: &mut [f64], c: &mut [f64]) {
        let hs = h.len();
        let mut z = Self::linear(w_ih, b, x);
        let zh = Self::linear(w_hh, &vec![0.0; 4 * hs], h);
        for (a, b) in z.iter_mut().zip(zh) {
            *a += b;
        }
        let s = |v: f64| 1.0 / (1.0 + (-v).exp());
        for j in 0..hs {
            let (i, f, g, o) = (s(z[j]), s(z[hs + j]), z[2 * hs + j].tanh(), s(z[3 * hs + j]));
            c[j] = f * c[j] + i * g;
            h[j] = o * c[j].tanh();
        }
    }
    fn embed(&self, frame: &[f32]) -> Vec<f64> {
        let l = self.d.layout();
        let x: Vec<f64> = frame.iter().map(|&v| v as f64).collect();
        Self::linear(self.block(l.embed_w), self.block(l.embed_b), &x).into_iter().map(|v| self.act(v)).collect()
    }
    /// Encoder over `frames` from the zero state.
    fn encode(&self, frames: &[Vec<f32>]) -> (Vec<f64>, Vec<f64>) {
        let l = self.d.layout();
        let hs = self.d.hidden as usize;
        let (mut h, mut c) = (vec![0.0; hs], vec![0.0; hs]);
        for fr in frames {
            let e = self.embed(fr);
            Self::lstm(self.block(l.enc_w_ih), self.block(l.enc_w_hh), self.block(l.enc_b), &e, &mut h, &mut c);
        }
        (h, c)
    }
    fn softmax(&self, z: Vec<f64>) -> Vec<f64> {
        let z: Vec<f64> = z.into_iter().map(|v| v / self.t).collect();
        let m = z.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let e: Vec<f64> = z.iter().map(|v| (v - m).exp()).collect();
        let s: f64 = e.iter().sum();
        e.into_iter().map(|v| v / s).collect()
    }
    /// Probability of the action sequence `seq` after context (h, c), first input `first` (dense one-hot input).
    fn seq_prob(&self, ctx: &(Vec<f64>, Vec<f64>), first: usize, seq: &[u8]) -> f64 {
        let l = self.d.layout();
        let v = self.d.vocab as usize;
        let (mut h, mut c) = ctx.clone();
        let mut input = first;
        let mut p = 1.0;
        let end = if self.d.has_end { Some((v - 1) as u8) } else { None };
        let mut finished = false;
        for &a in seq {
            if finished {
                assert_eq!(Some(a), end, "after END only END");
                continue;
            }
            let mut x = vec![0.0; v + 1];
            x[input] = 1.0;
            Self::lstm(self.block(l.dec_w_ih), self.block(l.dec_w_hh), self.block(l.dec_b), &x, &mut h, &mut c);
            let probs = self.softmax(Self::linear(self.block(l.proj_w), self.block(l.proj_b), &h));
            p *= probs[a as usize];
            input = a as usize;
            finished = Some(a) == end;
        }
        p
    }
    fn intention(&self, frames: &[Vec<f32>]) -> Vec<f64> {
        let l = self.d.layout();
        let (h, _) = self.encode(frames);
        self.softmax(Self::linear(self.block(l.proj_w), self.block(l.proj_b), &h))
    }
}

fn random_model(g: &mut Gen, d: Dims, scale: f32) -> Vec<f32> {
    g.vec(d.param_count(), scale)
}

/// f32 against f64: a relative bound loose enough for f32 rounding through a few dozen layers, tight enough to
/// catch any wrong weight block, gate or order (those give errors of order 1e-1).
const REL_TOL: f64 = 2e-5;

#[test]
fn anticipation_beams_match_the_f64_reference() {
    let mut g = Gen(11);
    for (case, context) in [ContextMode::Window(3), ContextMode::Streaming].into_iter().enumerate() {
        for has_end in [false, true] {
            let d = anticipation_dims(5, 7, 6, 4, has_end, context);
            let params = random_model(&mut g, d, 0.6);
            let model = Model::new(d, &params).unwrap();
            let r = Ref::new(d, &params);
            let mut ant: Anticipator<'_, 3, 16, 6> = Anticipator::new(model).unwrap();
            let frames: Vec<Vec<f32>> = (0..5).map(|_| g.vec(5, 1.5)).collect();
            for fr in &frames {
                ant.step(fr).unwrap();
            }
            let used = if case == 0 { &frames[2..] } else { &frames[..] };
            let ctx = r.encode(used);
            let ours = ant.context().unwrap();
            for j in 0..6 {
                assert!((ours.h[j] as f64 - ctx.0[j]).abs() < REL_TOL, "h[{j}]");
                assert!((ours.c[j] as f64 - ctx.1[j]).abs() < REL_TOL * 4.0, "c[{j}]");
            }
            let pred = ant.predict(6, 16, None).unwrap();
            for b in &pred.beams {
                let p = r.seq_prob(&ctx, 4, &b.actions);
                assert!(((b.prob as f64) - p).abs() <= REL_TOL * p + 1e-9, "beam {:?}: {} vs {p}", b.actions, b.prob);
                assert!((b.log_prob as f64 - p.ln()).abs() < 1e-4);
            }
        }
    }
}

#[test]
fn last_observed_start_matches_reference() {
    let mut g = Gen(5);
    let mut d = anticipation_dims(3, 4, 5, 5, true, ContextMode::Window(2));
    d.decoder_start = DecoderStart::LastObserved;
    let params = random_model(&mut g, d, 0.8);
    let model = Model::new(d, &params).unwrap();
    let r = Ref::new(d, &params);
    let mut ant: Anticipator<'_, 2, 4, 4> = Anticipator::new(model).unwrap();
    let frames: Vec<Vec<f32>> = (0..2).map(|_| g.vec(3, 1.0)).collect();
    for fr in &frames {
        ant.step(fr).unwrap();
    }
    assert_eq!(ant.predict(4, 4, None), Err(predictor_core::Error::MissingFirstAction));
    assert_eq!(first_input(&model, Some(2)), Ok(2));
    let pred = ant.predict(4, 4, Some(2)).unwrap();
    let ctx = r.encode(&frames);
    for b in &pred.beams {
        let p = r.seq_prob(&ctx, 2, &b.actions);
        assert!(((b.prob as f64) - p).abs() <= REL_TOL * p, "{} vs {p}", b.prob);
    }
}

#[test]
fn intention_matches_reference_every_frame() {
    let mut g = Gen(3);
    for act in [Activation::Identity, Activation::Relu, Activation::Tanh] {
        let mut d = intention_dims(6, 8, 7, 6);
        d.activation = act;
        let params = random_model(&mut g, d, 0.5);
        let model = Model::new(d, &params).unwrap();
        let r = Ref::new(d, &params);
        let mut it: IntentionTracker<'_, 0> = IntentionTracker::new(model).unwrap();
        let frames: Vec<Vec<f32>> = (0..12).map(|_| g.vec(6, 2.0)).collect();
        for t in 0..frames.len() {
            let ours = it.step(&frames[t]).unwrap().to_vec();
            let want = r.intention(&frames[..=t]);
            let s: f32 = ours.iter().sum();
            assert!((s - 1.0).abs() < 1e-5);
            for (a, b) in ours.iter().zip(&want) {
                assert!((*a as f64 - b).abs() < REL_TOL, "frame {t}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn exhaustive_probabilities_match_reference_and_sum_to_one_with_end() {
    let mut g = Gen(21);
    let d = anticipation_dims(4, 5, 4, 3, true, ContextMode::Window(1));
    let params = random_model(&mut g, d, 1.0);
    let model = Model::new(d, &params).unwrap();
    let r = Ref::new(d, &params);
    let frame = g.vec(4, 1.0);
    let mut ant: Anticipator<'_, 1, 1, 1> = Anticipator::new(model).unwrap();
    ant.step(&frame).unwrap();
    let ctx = ant.context().unwrap();
    let rctx = r.encode(&[frame]);
    let mut total = 0.0f64;
    let mut count = 0;
    exhaustive(&model, &ctx, 3, 5, &mut |seq, lp| {
        let p = r.seq_prob(&rctx, 3, seq);
        assert!(((lp as f64).exp() - p).abs() < REL_TOL * p + 1e-9);
        total += p;
        count += 1;
    })
    .unwrap();
    // Sequences over {a, b, END} of length 5 with END absorbing: sum_{k=0..5} 2^k (END after k real actions)
    // ... = 1 + 2 + 4 + 8 + 16 (END at k < 5) + 32 (no END) = 63.
    assert_eq!(count, 63);
    assert!((total - 1.0).abs() < 1e-9, "total {total}");
}

/// A model with a temperature, from a blob's temperature section (both loaders) and from `with_temperature`:
/// every beam's probability is the reference's with the logits divided by T, an intention model's distribution
/// too, the enumerated futures still sum to 1, and T = 1 gives the untempered model's bits.
#[test]
fn tempered_models_match_the_f64_reference() {
    use predictor_core::format::{SectionKind, load_in_place};
    use predictor_core::host::{SectionRef, blob_len, encode};
    let mut g = Gen(17);
    let blob_of = |model: &Model<'_>, t: f32| {
        let body = t.to_le_bytes();
        let sections = [SectionRef::new(SectionKind::Temperature, &body)];
        let mut words = vec![0u32; blob_len(model.dims(), &sections).div_ceil(4)];
        let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut words);
        let n = encode(model, &sections, bytes).unwrap();
        (words, n)
    };
    for t in [0.6f32, 1.7, 1.0] {
        let d = anticipation_dims(5, 7, 6, 4, true, ContextMode::Window(3));
        let params = random_model(&mut g, d, 1.2);
        let plain = Model::new(d, &params).unwrap();
        let (words, n) = blob_of(&plain, t);
        let bytes = &bytemuck::cast_slice::<u32, u8>(&words)[..n];
        let mut buf = vec![0.0f32; d.param_count()];
        let copied = predictor_core::load(bytes, &mut buf).unwrap();
        let in_place = load_in_place(bytes).unwrap();
        let set = plain.with_temperature(t).unwrap();
        let mut r = Ref::new(d, &params);
        r.t = f64::from(t);
        let frames: Vec<Vec<f32>> = (0..3).map(|_| g.vec(5, 1.5)).collect();
        let mut predictions = Vec::new();
        for model in [copied, in_place, set] {
            assert_eq!(model.temperature(), t);
            let mut ant: Anticipator<'_, 3, 16, 5> = Anticipator::new(model).unwrap();
            for fr in &frames {
                ant.step(fr).unwrap();
            }
            let pred = ant.predict(5, 16, None).unwrap();
            let ctx = r.encode(&frames);
            for b in &pred.beams {
                let p = r.seq_prob(&ctx, 4, &b.actions);
                assert!(((b.prob as f64) - p).abs() <= REL_TOL * p + 1e-9, "T {t} {:?}: {} vs {p}", b.actions, b.prob);
            }
            let mut total = 0.0f64;
            exhaustive(&model, &ant.context().unwrap(), 4, 4, &mut |_, lp| total += f64::from(lp).exp()).unwrap();
            assert!((total - 1.0).abs() < 1e-5, "T {t}: total {total}");
            predictions.push(pred);
        }
        // The three ways to the same temperature give the same bits; T = 1 gives the untempered model's.
        assert_eq!(predictions[0], predictions[1]);
        assert_eq!(predictions[0], predictions[2]);
        if t == 1.0 {
            let mut ant: Anticipator<'_, 3, 16, 5> = Anticipator::new(plain).unwrap();
            for fr in &frames {
                ant.step(fr).unwrap();
            }
            assert_eq!(ant.predict(5, 16, None).unwrap(), predictions[0]);
        }
    }
    // An intention model's distribution after every frame.
    let d = intention_dims(6, 8, 7, 6);
    let params = random_model(&mut g, d, 0.8);
    let model = Model::new(d, &params).unwrap().with_temperature(2.5).unwrap();
    let mut r = Ref::new(d, &params);
    r.t = 2.5;
    let mut it: IntentionTracker<'_, 0> = IntentionTracker::new(model).unwrap();
    let frames: Vec<Vec<f32>> = (0..6).map(|_| g.vec(6, 2.0)).collect();
    for k in 0..frames.len() {
        let ours = it.step(&frames[k]).unwrap().to_vec();
        for (a, b) in ours.iter().zip(r.intention(&frames[..=k])) {
            assert!((f64::from(*a) - b).abs() < REL_TOL, "frame {k}: {a} vs {b}");
        }
    }
    // Out of range: refused, by `with_temperature` and in a blob.
    let plain = Model::new(d, &params).unwrap();
    for bad in [0.0f32, -1.0, f32::NAN, 65.0, 0.01] {
        assert_eq!(plain.with_temperature(bad).err(), Some(predictor_core::LoadError::Temperature));
        let (words, n) = blob_of(&plain, bad);
        let bytes = &bytemuck::cast_slice::<u32, u8>(&words)[..n];
        let fault = predictor_core::LoadError::Section {
            kind: SectionKind::Temperature.code(),
            offset: predictor_core::format::HEADER_LEN + 4 * d.param_count(),
            fault: predictor_core::format::SectionFault::Body,
        };
        assert_eq!(load_in_place(bytes).err(), Some(fault));
        assert_eq!(predictor_core::Blob::parse(bytes).err(), Some(fault));
    }
}
