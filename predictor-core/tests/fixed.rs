#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::cast_possible_truncation,
    clippy::needless_range_loop
)]
//! The fixed-point path against a plain model of its arithmetic written here from the documented formats
//! (i128 integers, tables computed from their f64 formulas, its own blob writer): the core must agree exactly, on
//! random models, on models driven into saturation, and for both weight widths, both scale granularities and both
//! context modes.

use predictor_core::fixed::{self, QAnticipator, QIntentionTracker, WeightKind};
use predictor_core::format::{Blob, HEADER_LEN, SectionKind};
use predictor_core::host::encode_raw;
use predictor_core::host::{
    SectionRef, features_body_len, labels_body_len, section_len, write_features_body, write_labels_body,
};
use predictor_core::{Activation, ContextMode, DecoderStart, Dims, ModelKind};

/// A small deterministic generator (xorshift64*).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % (hi - lo + 1) as u64) as i64
    }
}

// ---- the reference arithmetic ----

/// Round to nearest, ties toward +infinity, by floor division.
fn rs(v: i128, s: u32) -> i128 {
    if s == 0 { v } else { (v + (1i128 << (s - 1))).div_euclid(1i128 << s) }
}
thread_local! {
    /// How many results the reference has clamped (saturated) so far on this thread.
    static CLAMPED: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}
fn clamp(v: i128, lo: i128, hi: i128) -> i128 {
    let c = v.max(lo).min(hi);
    if c != v {
        CLAMPED.with(|n| n.set(n.get() + 1));
    }
    c
}
fn s16(v: i128) -> i128 {
    clamp(v, -32768, 32767)
}
fn s32(v: i128) -> i128 {
    clamp(v, i128::from(i32::MIN), i128::from(i32::MAX))
}

struct Tables {
    tanh: Vec<i128>,
    exp2: Vec<i128>,
    log2: Vec<i128>,
}
impl Tables {
    fn new() -> Self {
        Tables {
            tanh: (0..=512).map(|k| ((k as f64 / 64.0).tanh() * 32768.0).round().min(32767.0) as i128).collect(),
            exp2: (0..=64).map(|j| ((-(j as f64) / 64.0).exp2() * 1073741824.0).round() as i128).collect(),
            log2: (0..=64).map(|j| ((1.0 + j as f64 / 64.0).log2() * 16777216.0).round() as i128).collect(),
        }
    }
    fn interp(t: &[i128], x: i128, bits: u32) -> i128 {
        let i = (x >> bits) as usize;
        let rem = x & ((1 << bits) - 1);
        t[i] + rs((t[i + 1] - t[i]) * rem, bits)
    }
    /// tanh of Q24, Q15 result.
    fn tanh(&self, z: i128) -> i128 {
        let a = z.abs();
        let y = if a >= 512 << 18 { 32767 } else { Self::interp(&self.tanh, a, 18) };
        if z < 0 { -y } else { y }
    }
    fn sigmoid(&self, z: i128) -> i128 {
        (32768 + self.tanh(z.div_euclid(2))).div_euclid(2)
    }
    /// exp of a non-positive Q24 value, Q30.
    fn exp(&self, d: i128) -> i128 {
        if d >= 0 {
            return 1 << 30;
        }
        if d < -(24 << 24) {
            return 0;
        }
        let t = rs(-d * 1_549_082_005, 30);
        let k = (t >> 24) as u32;
        let f = t & ((1 << 24) - 1);
        s32(rs(Self::interp(&self.exp2, f, 18), k))
    }
    /// ln of a Q30 sum >= 1, Q24.
    fn ln(&self, s: i128) -> i128 {
        let msb = 127 - s.leading_zeros() as i128;
        let frac24 = (s >> (msb - 24)) & ((1 << 24) - 1);
        let log2 = ((msb - 30) << 24) + Self::interp(&self.log2, frac24, 18);
        rs(log2 * 744_261_118, 30)
    }
    /// Q24 logits to Q16 log-probabilities.
    fn log_softmax(&self, z: &[i128]) -> Vec<i128> {
        let max = *z.iter().max().unwrap();
        let sum: i128 = z.iter().map(|&x| self.exp(x - max)).sum();
        let ln = self.ln(sum);
        z.iter().map(|&x| s32(rs(x - max - ln, 8))).collect()
    }
}

fn even(n: usize) -> usize {
    n + n % 2
}

/// A layer as plain integers: its weights over the stored columns (padding columns random: they must be ignored),
/// requantization (`m` per row, `S`, `L`) and bias (`b`, `bs`), as documented in `fixed::model`.
#[derive(Clone)]
struct Layer {
    rows: usize,
    stride: usize,
    w: Vec<i128>,
    /// The stored weight words: int8 pairs as i16 `h`, int16 rows.
    stored: Vec<i16>,
    m: Vec<i128>,
    s: u32,
    l: u32,
    bs: u32,
    b: Vec<i128>,
}

impl Layer {
    /// A random layer: every stored i16 of int8 pairs is uniform (so both weights of a pair cover their whole
    /// range, -128..=128 for the second), `S - L` in `e`, bias shifts up to `bs_max`.
    #[allow(clippy::too_many_arguments)]
    fn random(
        rng: &mut Rng,
        rows: usize,
        stride: usize,
        kind: WeightKind,
        per_matrix: bool,
        e: (i64, i64),
        bs_max: i64,
    ) -> Self {
        // Rows are stored up to a multiple of 4: the padding rows get random values too (they must be ignored).
        let rows4 = rows.next_multiple_of(4);
        let mut w = vec![0i128; rows4 * stride];
        let stored: Vec<i16> = match kind {
            WeightKind::I8 => {
                let words: Vec<i16> = (0..rows4 / 2 * stride).map(|_| rng.next() as i16).collect();
                for p in 0..rows4 / 2 {
                    for c in 0..stride {
                        let h = i128::from(words[p * stride + c]);
                        // The documented decoding: the low byte as i8, then (h - low) / 256.
                        let lo = i128::from((h & 0xFF) as u8 as i8);
                        w[2 * p * stride + c] = lo;
                        w[(2 * p + 1) * stride + c] = (h - lo) / 256;
                    }
                }
                words
            }
            WeightKind::I16 => {
                let words: Vec<i16> = (0..rows4 * stride).map(|_| rng.next() as i16).collect();
                for (d, &v) in w.iter_mut().zip(&words) {
                    *d = i128::from(v);
                }
                words
            }
        };
        let ex = rng.range(e.0, e.1);
        let (s, l) = if ex >= 17 { (ex.min(32) as u32, 0) } else { (17, (17 - ex) as u32) };
        let mut one = || if rng.range(0, 15) == 0 { 0 } else { i128::from(rng.range(1 << 15, 65535)) };
        let m = if per_matrix {
            let v = one();
            vec![v; rows4]
        } else {
            (0..rows4).map(|_| one()).collect()
        };
        let bs = rng.range(0, bs_max.clamp(0, 15)) as u32;
        let b = (0..rows4).map(|_| i128::from(rng.range(-32768, 32767))).collect();
        Layer { rows, stride, w, stored, m, s, l, bs, b }
    }

    /// `z_r 2^L = (b_r 2^bs + rs(A_r m_r, S)) 2^L` for an input over the stored columns (zero beyond `x`).
    fn pre(&self, r: usize, x: &[i128]) -> i128 {
        let acc: i128 = (0..self.stride).map(|c| self.w[r * self.stride + c] * x.get(c).copied().unwrap_or(0)).sum();
        ((self.b[r] << self.bs) + rs(acc * self.m[r], self.s)) << self.l
    }

    fn write(&self, p: &mut Vec<u8>, per_matrix: bool) {
        p.extend_from_slice(&[self.l as u8, self.bs as u8, self.s as u8, 0]);
        for &b in &self.b {
            p.extend_from_slice(&(b as i16).to_le_bytes());
        }
        let records = if per_matrix { 1 } else { self.b.len() };
        for &m in self.m.iter().take(records) {
            p.extend_from_slice(&(m as u16).to_le_bytes());
        }
        while !p.len().is_multiple_of(4) {
            p.push(0);
        }
        for &v in &self.stored {
            p.extend_from_slice(&v.to_le_bytes());
        }
    }
}

struct RefModel {
    dims: Dims,
    kind: WeightKind,
    per_matrix: bool,
    frac_in: u8,
    frac_emb: u8,
    embed: Layer,
    enc: Layer,
    dec: Option<Layer>,
    proj: Layer,
    /// The probabilities' temperature, written as a section and applied to the logits.
    temperature: Option<f32>,
}

impl RefModel {
    /// A random model; `hot` picks requantization exponents small enough to drive gates and states into saturation.
    fn random(seed: u64, dims: Dims, kind: WeightKind, per_matrix: bool, hot: bool) -> Self {
        let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        let (f, e, h, v) =
            (usize::from(dims.features), usize::from(dims.embed), usize::from(dims.hidden), usize::from(dims.vocab));
        // Exponents S - L that keep a typical row sum in range: int8 sums are 2^8 smaller than int16 ones.
        let base: i64 = if kind == WeightKind::I8 { 15 } else { 23 };
        let ex = |lo: i64, hi: i64| if hot { (1, 8) } else { (lo + base, hi + base) };
        let bs = |max: i64| if hot { 15 } else { max };
        let frac_in = rng.range(8, 14) as u8;
        let frac_emb = rng.range(10, 14) as u8;
        let embed = Layer::random(&mut rng, e, even(f), kind, per_matrix, ex(4, 8), bs(0));
        let enc = Layer::random(&mut rng, 4 * h, even(e) + even(h), kind, per_matrix, ex(-4, 0), bs(6));
        let dec = (dims.kind == ModelKind::Anticipation)
            .then(|| Layer::random(&mut rng, 4 * h, even(v + 1) + even(h), kind, per_matrix, ex(-3, 1), bs(6)));
        let proj = Layer::random(&mut rng, v, even(h), kind, per_matrix, ex(-3, 1), bs(4));
        RefModel { dims, kind, per_matrix, frac_in, frac_emb, embed, enc, dec, proj, temperature: None }
    }

    /// The blob, written from the documented layout.
    fn blob(&self) -> Vec<u8> {
        let t = self.temperature.map(f32::to_le_bytes);
        let sections: Vec<SectionRef<'_>> = t.iter().map(|t| SectionRef::new(SectionKind::Temperature, t)).collect();
        self.blob_with(&sections)
    }

    /// The blob with `sections` after the weights.
    fn blob_with(&self, sections: &[SectionRef<'_>]) -> Vec<u8> {
        let mut p = vec![self.frac_in, self.frac_emb, u8::from(self.per_matrix), 1];
        self.embed.write(&mut p, self.per_matrix);
        self.enc.write(&mut p, self.per_matrix);
        if let Some(d) = &self.dec {
            d.write(&mut p, self.per_matrix);
        }
        self.proj.write(&mut p, self.per_matrix);
        let area: usize = sections.iter().map(|s| section_len(s.body.len())).sum();
        let mut out = vec![0u8; HEADER_LEN + p.len() + area];
        let scalar = self.kind.scalar();
        let n = encode_raw(&self.dims, scalar, &p, sections, &mut out).unwrap();
        assert_eq!(n, out.len());
        out
    }

    fn embed(&self, t: &Tables, x: &[i128]) -> Vec<i128> {
        let w = &self.embed;
        let fe = u32::from(self.frac_emb);
        (0..w.rows)
            .map(|r| {
                let pre = w.pre(r, x);
                match self.dims.activation {
                    Activation::Identity => s16(pre),
                    Activation::Relu => s16(pre.max(0)),
                    Activation::Tanh => s16(rs(t.tanh(s32(pre << (24 - fe))), 15 - fe)),
                }
            })
            .collect()
    }

    /// One LSTM step of a cell over `[input ; h_x]`: `input` is the dense input, or `None` with the one-hot index
    /// `k` (1.0 = 2^15 over `inputs` columns); `h_shift` gives `h_x = rs(h, h_shift)`.
    #[allow(clippy::too_many_arguments)]
    fn lstm(
        t: &Tables,
        w: &Layer,
        inputs: usize,
        h_shift: u32,
        x: Option<&[i128]>,
        k: usize,
        h: &mut [i128],
        c: &mut [i128],
    ) {
        let n = h.len();
        let mut xin = vec![0i128; w.stride];
        match x {
            Some(x) => xin[..inputs].copy_from_slice(&x[..inputs]),
            None if k < inputs => xin[k] = 1 << 15,
            None => {}
        }
        for j in 0..n {
            xin[even(inputs) + j] = rs(h[j], h_shift);
        }
        // The rows are in unit order: row 4j + k is gate k (i, f, g, o) of unit j.
        let z: Vec<i128> = (0..4 * n).map(|r| s32(w.pre(r, &xin))).collect();
        for j in 0..n {
            let zj = &z[4 * j..4 * j + 4];
            let (i, f, g, o) = (t.sigmoid(zj[0]), t.sigmoid(zj[1]), t.tanh(zj[2]), t.sigmoid(zj[3]));
            let cn = s32(rs(f * c[j], 15) + rs(i * g, 6));
            c[j] = cn;
            h[j] = s16(rs(o * t.tanh(cn), 15));
        }
    }

    fn encoder_step(&self, t: &Tables, e: &[i128], h: &mut [i128], c: &mut [i128]) {
        let shift = 15 - u32::from(self.frac_emb);
        Self::lstm(t, &self.enc, usize::from(self.dims.embed), shift, Some(e), 0, h, c);
    }

    fn decoder_step(&self, t: &Tables, input: usize, h: &mut [i128], c: &mut [i128]) {
        let dec = self.dec.as_ref().unwrap();
        Self::lstm(t, dec, usize::from(self.dims.vocab) + 1, 0, None, input, h, c);
    }

    /// The Q24 logits, divided by the temperature when there is one: times `round(2^24 / T)` (in f64, where
    /// `2^24 / T` is within half an ulp of exact for an f32 T), rounded back to Q24 and saturated.
    fn logits(&self, h: &[i128]) -> Vec<i128> {
        let z = (0..self.proj.rows).map(|r| s32(self.proj.pre(r, h)));
        match self.temperature {
            None => z.collect(),
            Some(t) => {
                let s = (16_777_216.0f64 / f64::from(t) + 0.5).floor() as i128;
                z.map(|z| s32(rs(z * s, 24))).collect()
            }
        }
    }

    /// The context (h, c) after the frames, for the model's context mode.
    fn context(&self, t: &Tables, frames: &[Vec<i128>]) -> (Vec<i128>, Vec<i128>) {
        let n = usize::from(self.dims.hidden);
        let (mut h, mut c) = (vec![0; n], vec![0; n]);
        let start = match self.dims.context {
            ContextMode::Streaming => 0,
            ContextMode::Window(w) => frames.len().saturating_sub(usize::from(w)),
        };
        for x in &frames[start..] {
            let e = self.embed(t, x);
            self.encoder_step(t, &e, &mut h, &mut c);
        }
        (h, c)
    }

    /// Every decoded sequence of `horizon` steps with its Q16 score (END absorbing), depth first.
    fn enumerate(&self, t: &Tables, h: &[i128], c: &[i128], input: usize, horizon: usize) -> Vec<(Vec<u8>, i128)> {
        let v = usize::from(self.dims.vocab);
        let end = self.dims.end_action().map(usize::from);
        let mut out = Vec::new();
        let mut stack = vec![(h.to_vec(), c.to_vec(), input, Vec::<u8>::new(), 0i128)];
        while let Some((h, c, input, prefix, score)) = stack.pop() {
            if prefix.len() == horizon {
                out.push((prefix, score));
                continue;
            }
            if let (Some(e), Some(&last)) = (end, prefix.last())
                && usize::from(last) == e
            {
                let mut p = prefix.clone();
                p.push(e as u8);
                stack.push((h, c, e, p, score));
                continue;
            }
            let (mut h2, mut c2) = (h.clone(), c.clone());
            self.decoder_step(t, input, &mut h2, &mut c2);
            let lp = t.log_softmax(&self.logits(&h2));
            for a in 0..v {
                let mut p = prefix.clone();
                p.push(a as u8);
                stack.push((h2.clone(), c2.clone(), a, p, s32(score + lp[a])));
            }
        }
        out
    }
}

fn dims(kind: ModelKind, context: ContextMode, activation: Activation) -> Dims {
    let anticipation = kind == ModelKind::Anticipation;
    Dims {
        kind,
        features: 5,
        embed: 6,
        hidden: 4,
        vocab: if anticipation { 4 } else { 3 },
        activation,
        has_end: anticipation,
        decoder_start: DecoderStart::StartToken,
        context,
    }
}

fn frames(seed: u64, n: usize, f: usize, wide: bool) -> Vec<Vec<i128>> {
    let mut rng = Rng(seed ^ 0xDEAD_BEEF);
    let lim = if wide { 32767 } else { 4000 };
    (0..n)
        .map(|k| {
            (0..f)
                .map(|_| match (wide, k % 5) {
                    (true, 0) => 32767,
                    (true, 1) => -32768,
                    _ => i128::from(rng.range(-lim, lim)),
                })
                .collect()
        })
        .collect()
}

fn as_i16(x: &[i128]) -> Vec<i16> {
    x.iter().map(|&v| v as i16).collect()
}

/// Runs one configuration: beam search with K >= V^N against the reference's enumeration (same sequences, same
/// scores, best first), greedy against the reference's step-wise argmax, probabilities against the reference's exp.
fn check_anticipation(seed: u64, kind: WeightKind, per_matrix: bool, context: ContextMode, act: Activation, hot: bool) {
    let t = Tables::new();
    let d = dims(ModelKind::Anticipation, context, act);
    let mut r = RefModel::random(seed, d, kind, per_matrix, hot);
    // Every third seed's model has a temperature that softens its distributions, every third one that sharpens.
    r.temperature = [None, Some(1.7), Some(0.6)][(seed % 3) as usize];
    let blob = r.blob();
    let model = fixed::load(&blob).unwrap();
    assert_eq!(model.temperature(), r.temperature.unwrap_or(1.0));
    let mut ant: QAnticipator<'_, 4, 64, 3> = QAnticipator::new(model).unwrap();
    let fs = frames(seed, 6, 5, hot);
    for (k, x) in fs.iter().enumerate() {
        ant.step(&as_i16(x)).unwrap();
        let (h, c) = r.context(&t, &fs[..=k]);
        let ctx = ant.encoder().context().unwrap();
        assert_eq!(ctx.h[..4].iter().map(|&v| i128::from(v)).collect::<Vec<_>>(), h, "seed {seed} frame {k}: h");
        assert_eq!(ctx.c[..4].iter().map(|&v| i128::from(v)).collect::<Vec<_>>(), c, "seed {seed} frame {k}: c");
        let mut all = r.enumerate(&t, &h, &c, 4, 3);
        let p = ant.predict(3, 64, None).unwrap();
        assert_eq!(p.beams.len(), all.len(), "seed {seed}: every sequence is a beam when K >= V^N");
        for w in p.beams.windows(2) {
            assert!(w[0].log_prob >= w[1].log_prob, "seed {seed}: beams best first");
        }
        let mut got: Vec<(Vec<u8>, i128)> =
            p.beams.iter().map(|b| (b.actions.to_vec(), i128::from(b.log_prob))).collect();
        for b in &p.beams {
            assert_eq!(i128::from(b.prob), t.exp(i128::from(b.log_prob) << 8), "seed {seed}: Q30 probability");
        }
        got.sort();
        all.sort();
        assert_eq!(got, all, "seed {seed} frame {k}: sequences and scores");
        // Greedy: the argmax (lowest id on ties) at each step, fed back.
        let g = ant.predict(3, 1, None).unwrap();
        let (mut hh, mut cc) = (h.clone(), c.clone());
        let mut input = 4usize;
        let mut seq = Vec::new();
        for _ in 0..3 {
            if seq.last() == Some(&3u8) {
                seq.push(3);
                continue;
            }
            r.decoder_step(&t, input, &mut hh, &mut cc);
            let lp = t.log_softmax(&r.logits(&hh));
            let best = (0..4).fold(0, |b, a| if lp[a] > lp[b] { a } else { b });
            seq.push(best as u8);
            input = best;
        }
        assert_eq!(g.beams[0].actions.to_vec(), seq, "seed {seed} frame {k}: greedy");
    }
}

#[test]
fn anticipation_matches_the_reference_exactly() {
    let mut runs = 0;
    for seed in 0..12u64 {
        let kind = if seed % 2 == 0 { WeightKind::I8 } else { WeightKind::I16 };
        let per_matrix = seed % 4 >= 2;
        let context = if seed % 3 == 0 { ContextMode::Streaming } else { ContextMode::Window(3) };
        let act = [Activation::Relu, Activation::Identity, Activation::Tanh][(seed % 3) as usize];
        check_anticipation(seed, kind, per_matrix, context, act, false);
        runs += 1;
    }
    assert_eq!(runs, 12);
}

/// Requantization exponents `S - L` of 1..8 (pre-activation shifts `L` of 9..16), bias shifts of 15 and inputs at the
/// i16 limits drive embeddings, gates and logits past their ranges; the core must saturate exactly where the reference
/// does.
#[test]
fn saturated_models_match_the_reference_exactly() {
    let before = CLAMPED.with(|n| n.get());
    for seed in 100..108u64 {
        let kind = if seed % 2 == 0 { WeightKind::I8 } else { WeightKind::I16 };
        let context = if seed % 3 == 0 { ContextMode::Streaming } else { ContextMode::Window(3) };
        check_anticipation(seed, kind, seed % 4 >= 2, context, Activation::Identity, true);
    }
    let clamped = CLAMPED.with(|n| n.get()) - before;
    assert!(clamped > 1000, "the hot models saturated only {clamped} times");
}

#[test]
fn intention_matches_the_reference_exactly() {
    let t = Tables::new();
    for seed in 0..8u64 {
        let kind = if seed % 2 == 0 { WeightKind::I8 } else { WeightKind::I16 };
        let context = if seed % 2 == 0 { ContextMode::Streaming } else { ContextMode::Window(2) };
        let d = dims(ModelKind::Intention, context, Activation::Relu);
        let mut r = RefModel::random(seed + 50, d, kind, seed % 4 >= 2, seed >= 6);
        r.temperature = [None, Some(2.3), Some(0.45)][(seed % 3) as usize];
        let blob = r.blob();
        let mut tr: QIntentionTracker<'_, 4> = QIntentionTracker::new(fixed::load(&blob).unwrap()).unwrap();
        let fs = frames(seed, 7, 5, seed >= 6);
        for k in 0..fs.len() {
            let got: Vec<i128> = tr.step(&as_i16(&fs[k])).unwrap().iter().map(|&p| i128::from(p)).collect();
            let (h, _) = r.context(&t, &fs[..=k]);
            let want: Vec<i128> = t.log_softmax(&r.logits(&h)).iter().map(|&lp| t.exp(lp << 8)).collect();
            assert_eq!(got, want, "seed {seed} frame {k}");
            let best = (0..3).fold(0, |b, a| if want[a] > want[b] { a } else { b });
            assert_eq!(tr.argmax(), Some(best));
        }
    }
}

/// Every section kind for a model of `d` (labels with END's name last, features with names, recipe, training,
/// temperature, a user section whose body needs padding), as bodies.
fn section_bodies(d: &Dims) -> Vec<(u16, Vec<u8>)> {
    let mut labels: Vec<String> = (0..d.vocab).map(|i| format!("aktion-{i}")).collect();
    if d.has_end {
        *labels.last_mut().unwrap() = "END".into();
    }
    let columns: Vec<String> = (0..d.features).map(|i| format!("gelenk_{i}_x")).collect();
    let mut lb = vec![0u8; labels_body_len(&labels)];
    write_labels_body(&labels, &mut lb).unwrap();
    let mut fb = vec![0u8; features_body_len(&columns, true)];
    write_features_body(&columns, true, &mut fb).unwrap();
    vec![
        (SectionKind::Labels.code(), lb),
        (SectionKind::Features.code(), fb),
        (SectionKind::Recipe.code(), br#"{"source":"csv","rate_hz":30.0}"#.to_vec()),
        (SectionKind::Training.code(), "{\"seed\":3,\"note\":\"q\u{e9}\"}".as_bytes().to_vec()),
        (SectionKind::Temperature.code(), 0.5f32.to_le_bytes().to_vec()),
        (0x8123, b"vendor".to_vec()),
    ]
}

/// A blob corrupted from byte `first` on: the reader of the sections ([`Blob::parse`]) and the loader, which checks
/// every section record's frame and checksum to read the temperature, refuse it wherever the damage is (in the
/// sections after `sections_at`, as a section fault).
fn refused(b: &[u8], first: usize, sections_at: usize, what: &str) {
    assert!(Blob::parse(b).is_err(), "{what}: parsed");
    match fixed::load(b) {
        Ok(_) => panic!("{what}: loaded"),
        Err(e) if first >= sections_at => {
            assert!(matches!(e, predictor_core::LoadError::Section { .. }), "{what}: {e:?}")
        }
        Err(_) => {}
    }
}

#[test]
fn every_truncation_and_bit_flip_of_a_fixed_blob_is_rejected() {
    for kind in [WeightKind::I8, WeightKind::I16] {
        let d = dims(ModelKind::Anticipation, ContextMode::Window(3), Activation::Relu);
        let r = RefModel::random(3, d, kind, false, false);
        let bodies = section_bodies(&d);
        let sections: Vec<SectionRef<'_>> = bodies.iter().map(|(k, b)| SectionRef { kind: *k, body: b }).collect();
        let plain = r.blob();
        let with_sections = r.blob_with(&sections);
        // The sections follow the same weights and leave them as they are; the blob's reader sees them all.
        assert_eq!(with_sections[HEADER_LEN..plain.len()], plain[HEADER_LEN..]);
        let parsed = Blob::parse(&with_sections).unwrap();
        assert_eq!(parsed.sections().count(), sections.len());
        assert_eq!(parsed.labels().unwrap().last(), Some("END"));
        assert_eq!(parsed.temperature(), Some(0.5));
        for blob in [plain, with_sections] {
            assert!(fixed::load(&blob).is_ok());
            let sections_at = HEADER_LEN + Blob::parse(&blob).unwrap().header().weights_len;
            for n in 0..blob.len() {
                assert!(fixed::load(&blob[..n]).is_err(), "truncation to {n} of {} bytes accepted", blob.len());
                assert!(Blob::parse(&blob[..n]).is_err(), "truncation to {n} of {} bytes parsed", blob.len());
            }
            for i in 0..blob.len() {
                for bit in 0..8 {
                    let mut b = blob.clone();
                    b[i] ^= 1 << bit;
                    refused(&b, i, sections_at, &format!("flip of byte {i} bit {bit} of {} bytes", blob.len()));
                }
            }
            // Every burst of up to 32 bits at every position (CRC-32 detects them all), a few patterns each.
            for i in 0..blob.len() - 3 {
                for mask in [0xFFFF_FFFFu32, 0x8000_0001, 0x0102_0408, 0x00FF_FF00] {
                    let mut b = blob.clone();
                    for (k, m) in mask.to_le_bytes().into_iter().enumerate() {
                        b[i + k] ^= m;
                    }
                    let first = i + mask.trailing_zeros() as usize / 8;
                    refused(&b, first, sections_at, &format!("burst {mask:#x} at byte {i} of {} bytes", blob.len()));
                }
            }
            // The float loader refuses a fixed-point blob by name, and the fixed loader a float one.
            let mut buf = vec![0f32; d.param_count()];
            assert_eq!(
                predictor_core::load(&blob, &mut buf).unwrap_err(),
                predictor_core::LoadError::ScalarKindMismatch { found: kind.scalar() }
            );
        }
    }
}

#[test]
fn malformed_fixed_payloads_name_their_fault() {
    use predictor_core::LoadError;
    let d = dims(ModelKind::Anticipation, ContextMode::Window(3), Activation::Relu);
    let r = RefModel::random(9, d, WeightKind::I8, false, false);
    let good = r.blob();
    // Rewrite the payload and re-seal the header so only the payload check can fail.
    let reseal = |payload: &[u8]| {
        let mut out = vec![0u8; HEADER_LEN + payload.len()];
        encode_raw(&d, WeightKind::I8.scalar(), payload, &[], &mut out).unwrap();
        out
    };
    let payload = &good[HEADER_LEN..];
    let mut bad = payload.to_vec();
    bad[0] = 16; // frac_in beyond 15
    assert_eq!(fixed::load(&reseal(&bad)).unwrap_err(), LoadError::Payload);
    let mut bad = payload.to_vec();
    bad[2] = 2; // unknown scale granularity
    assert_eq!(fixed::load(&reseal(&bad)).unwrap_err(), LoadError::Payload);
    let mut bad = payload.to_vec();
    bad[3] = 0; // the layout before row pairs and one scale per gate row
    assert_eq!(fixed::load(&reseal(&bad)).unwrap_err(), LoadError::Payload);
    // The embedding layer's header: L, bs, S, a zero byte.
    for (at, value, err) in [
        (4, 19, LoadError::BadRequant { block: 0, row: 0 }),
        (5, 16, LoadError::BadBiasShift { block: 0 }),
        (6, 16, LoadError::BadRequant { block: 0, row: 0 }),
        (6, 33, LoadError::BadRequant { block: 0, row: 0 }),
        (7, 1, LoadError::BadRequant { block: 0, row: 0 }),
    ] {
        let mut bad = payload.to_vec();
        bad[at] = value;
        assert_eq!(fixed::load(&reseal(&bad)).unwrap_err(), err, "byte {at} = {value}");
    }
    // The encoder layer's header follows the embedding's 8 stored rows: bias (8 i16), mantissas (8 u16) and 4 row
    // pairs of 6 columns.
    let embed_len = 4 + 16 + 16 + 4 * 6 * 2;
    let mut bad = payload.to_vec();
    bad[4 + embed_len + 1] = 16;
    assert_eq!(fixed::load(&reseal(&bad)).unwrap_err(), LoadError::BadBiasShift { block: 1 });
    let short = &payload[..payload.len() - 1];
    assert_eq!(
        fixed::load(&reseal(short)).unwrap_err(),
        LoadError::PayloadLength { expected: payload.len(), got: payload.len() - 1 }
    );
    // A weight area whose length is not a multiple of 4 is refused by the header's reader too, so sections after
    // the weights always start on a 4-byte boundary.
    assert_eq!(
        Blob::parse(&reseal(short)).unwrap_err(),
        LoadError::PayloadLength { expected: payload.len(), got: payload.len() - 1 }
    );
    assert_eq!(fixed::payload_len(&d, WeightKind::I8, false), payload.len());
}
