//! Synthetic models and streams from a seed: random dimensions within the firmware's capacities, random weights and
//! frames, and the edge cases the cross-target comparison must survive.

use crate::stream::{LoopSettings, Stream};
use predictor_core::host::{SectionRef, blob_len, coop_blob_len, encode, encode_coop};
use predictor_core::{Activation, ContextMode, CoopDims, CoopModel, DecoderStart, Dims, Model, ModelKind, SectionKind};

/// SplitMix64: a tiny seeded generator, identical on every machine.
#[derive(Clone, Debug)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix(seed ^ 0x5DEE_CE66_D1CE_4E5B)
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 24 bits.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u32 << 24) as f32
    }

    /// Uniform in [-a, a).
    pub fn sym(&mut self, a: f32) -> f32 {
        (2.0 * self.unit() - 1.0) * a
    }

    /// Uniform integer in [lo, hi].
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next_u64() % (hi - lo + 1)
    }

    /// A fair coin.
    pub fn coin(&mut self) -> bool {
        self.next_u64() & 1 == 1
    }
}

/// The paper's anticipation model shape at the cost point: F = 32, E = 50, H = 20, V = 11 (END included), ReLU,
/// window of 3.
pub fn paper_dims() -> Dims {
    Dims::paper_anticipation(32, 11)
}

/// The paper's intention model shape: F = 32, E = 50, H = 20, V intentions, streaming context.
pub fn paper_intention_dims(vocab: u16) -> Dims {
    Dims {
        kind: ModelKind::Intention,
        has_end: false,
        decoder_start: DecoderStart::StartToken,
        context: ContextMode::Streaming,
        ..Dims::paper_anticipation(32, vocab)
    }
}

/// Random weights for `dims`: every block uniform in `[-1/sqrt(fan_in), 1/sqrt(fan_in))` times `gain` (PyTorch's
/// default initialisation at gain 1).
pub fn random_params(dims: &Dims, rng: &mut SplitMix, gain: f32) -> Vec<f32> {
    let l = dims.layout();
    let (f, h) = (f32::from(dims.features), f32::from(dims.hidden));
    let mut p = vec![0.0f32; l.total];
    let blocks = [
        (l.embed_w, f),
        (l.embed_b, f),
        (l.enc_w_ih, h),
        (l.enc_w_hh, h),
        (l.enc_b, h),
        (l.dec_w_ih, h),
        (l.dec_w_hh, h),
        (l.dec_b, h),
        (l.proj_w, h),
        (l.proj_b, h),
    ];
    for ((a, b), fan_in) in blocks {
        let s = gain / fan_in.sqrt();
        for w in &mut p[a..b] {
            *w = rng.sym(s);
        }
    }
    p
}

/// The blob of a model (panics on dimensions the core rejects: synthetic inputs are built valid), with the
/// sections a trained model carries, so the targets' loaders check them too: label names (`a0`, `a1`, ..., END's
/// last), the feature columns' count and hash (no names), and a user section, which the loader skips.
pub fn blob(dims: Dims, params: &[f32]) -> Vec<u8> {
    blob_with_temperature(dims, params, None)
}

/// [`blob`] with a temperature section when `temperature` is given (the loaders apply it).
pub fn blob_with_temperature(dims: Dims, params: &[f32], temperature: Option<f32>) -> Vec<u8> {
    use predictor_core::host::{features_body_len, labels_body_len, write_features_body, write_labels_body};
    let model = Model::new(dims, params).unwrap_or_else(|e| panic!("synthetic model {dims:?}: {e}"));
    let mut names: Vec<String> = (0..dims.vocab).map(|i| format!("a{i}")).collect();
    if dims.has_end
        && let Some(last) = names.last_mut()
    {
        *last = "END".into();
    }
    let columns: Vec<String> = (0..dims.features).map(|i| format!("f{i}")).collect();
    let mut labels = vec![0u8; labels_body_len(&names)];
    write_labels_body(&names, &mut labels).unwrap_or_else(|e| panic!("labels: {e}"));
    let mut features = vec![0u8; features_body_len(&columns, false)];
    write_features_body(&columns, false, &mut features).unwrap_or_else(|e| panic!("features: {e}"));
    let t = temperature.map(f32::to_le_bytes);
    let mut sections = vec![
        SectionRef::new(SectionKind::Labels, &labels),
        SectionRef::new(SectionKind::Features, &features),
        SectionRef { kind: 0x8000, body: b"firmware-sim" },
    ];
    if let Some(t) = &t {
        sections.push(SectionRef::new(SectionKind::Temperature, t));
    }
    let mut out = vec![0u8; blob_len(&dims, &sections)];
    let n = encode(&model, &sections, &mut out).unwrap_or_else(|e| panic!("encode: {e}"));
    out.truncate(n);
    out
}

/// The blob of a cooperation model (panics on tables the core rejects: synthetic inputs are built valid).
pub fn coop_blob(dims: CoopDims, next: &[u8], reward: &[f32]) -> Vec<u8> {
    let model = CoopModel::new(dims, next, reward).unwrap_or_else(|e| panic!("synthetic cooperation model: {e}"));
    let mut out = vec![0u8; coop_blob_len(&dims)];
    let n = encode_coop(&model, &mut out).unwrap_or_else(|e| panic!("encode: {e}"));
    out.truncate(n);
    out
}

/// A random cooperation model over `human` human actions: `states` states, `robot` robot actions, random
/// transitions, rewards uniform in `[-scale, scale)`; returns its blob.
pub fn random_coop(rng: &mut SplitMix, states: u8, human: u8, robot: u8, scale: f32) -> Vec<u8> {
    let dims = CoopDims { states, human, robot, initial: rng.range(0, u64::from(states) - 1) as u8 };
    let n = dims.table_len();
    let next: Vec<u8> = (0..n).map(|_| rng.range(0, u64::from(states) - 1) as u8).collect();
    let reward: Vec<f32> = (0..n).map(|_| rng.sym(scale)).collect();
    coop_blob(dims, &next, &reward)
}

/// `n` random frames of `f` features uniform in `[-scale, scale)`.
pub fn random_frames(f: usize, n: usize, rng: &mut SplitMix, scale: f32) -> Vec<Vec<f32>> {
    (0..n).map(|_| (0..f).map(|_| rng.sym(scale)).collect()).collect()
}

/// Random dimensions within the firmware's capacities (F <= 40, E <= 64, H <= 32, V <= 16, W <= 3 or streaming),
/// every option drawn.
pub fn random_dims(rng: &mut SplitMix, kind: ModelKind) -> Dims {
    let activation = match rng.range(0, 2) {
        0 => Activation::Identity,
        1 => Activation::Relu,
        _ => Activation::Tanh,
    };
    let context = if rng.coin() {
        ContextMode::Streaming
    } else {
        ContextMode::Window(rng.range(1, fw_common::WINDOW_CAP as u64) as u16)
    };
    let anticipation = kind == ModelKind::Anticipation;
    Dims {
        kind,
        features: rng.range(1, 40) as u16,
        embed: rng.range(1, 64) as u16,
        hidden: rng.range(1, 32) as u16,
        vocab: rng.range(2, 16) as u16,
        activation,
        has_end: anticipation && rng.coin(),
        decoder_start: if anticipation && rng.coin() { DecoderStart::LastObserved } else { DecoderStart::StartToken },
        context,
    }
}

/// A random stream for `seed`: random dimensions and weights, 6 to 14 frames, random K, N, M (and last action when
/// the model decodes from one). Every fourth seed gives an intention model; every third one a temperature (0.5,
/// 1.7 or 2.3), which the loaders apply to every distribution.
pub fn random_stream(seed: u64) -> Stream {
    let mut rng = SplitMix::new(seed);
    let kind = if seed % 4 == 3 { ModelKind::Intention } else { ModelKind::Anticipation };
    let dims = random_dims(&mut rng, kind);
    let gain = [0.5, 1.0, 2.0, 4.0][rng.range(0, 3) as usize];
    let params = random_params(&dims, &mut rng, gain);
    let n = rng.range(6, 14) as usize;
    let scale = [0.1, 1.0, 10.0][rng.range(0, 2) as usize];
    let frames = random_frames(usize::from(dims.features), n, &mut rng, scale);
    let settings = LoopSettings {
        tick_hz: if rng.coin() { 5 } else { 120 },
        predict_every: rng.range(1, 4) as u16,
        width: rng.range(1, fw_common::BEAMS_CAP as u64) as u8,
        horizon: rng.range(1, fw_common::HORIZON_CAP as u64) as u8,
        last_action: (dims.decoder_start == DecoderStart::LastObserved)
            .then(|| rng.range(0, u64::from(dims.vocab) - 1) as u8),
        plan_horizon: 0,
    };
    let temperature = (seed % 3 == 1).then(|| [0.5, 1.7, 2.3][rng.range(0, 2) as usize]);
    let mut name = format!("random seed {seed} ({})", describe(&dims));
    if let Some(t) = temperature {
        name.push_str(&format!(", T={t}"));
    }
    let mut stream =
        Stream { name, blob: blob_with_temperature(dims, &params, temperature), coop: Vec::new(), frames, settings };
    // A planner on every anticipation stream: 1 to 6 states, 1 to 4 robot actions, a plan horizon up to 4 and N.
    if kind == ModelKind::Anticipation {
        let (states, robot) = (rng.range(1, 6) as u8, rng.range(1, 4) as u8);
        let h = rng.range(1, u64::from(settings.horizon).min(4)) as u8;
        stream.coop = random_coop(&mut rng, states, dims.vocab as u8, robot, 4.0);
        stream.settings.plan_horizon = h;
        stream.name.push_str(&format!(", planner S={states} R={robot} H={h}"));
    }
    stream
}

/// A short description of dimensions for reports.
pub fn describe(d: &Dims) -> String {
    let ctx = match d.context {
        ContextMode::Streaming => "stream".to_string(),
        ContextMode::Window(w) => format!("W={w}"),
    };
    let kind = if d.kind == ModelKind::Anticipation { "anticipation" } else { "intention" };
    format!("{kind} F={} E={} H={} V={} {:?} {ctx}", d.features, d.embed, d.hidden, d.vocab, d.activation)
}

/// The paper-size anticipation stream at the cost point (K = 11, N = 8, window 3) with `ticks` frames.
pub fn paper_stream(seed: u64, settings: LoopSettings, ticks: usize, context: ContextMode) -> Stream {
    let mut rng = SplitMix::new(seed);
    let dims = Dims { context, ..paper_dims() };
    let params = random_params(&dims, &mut rng, 1.0);
    let frames = random_frames(usize::from(dims.features), ticks, &mut rng, 1.0);
    Stream {
        name: format!("paper {} {:?}", describe(&dims), settings),
        blob: blob(dims, &params),
        coop: Vec::new(),
        frames,
        settings,
    }
}

/// The paper-size intention stream (streaming context), `ticks` frames.
pub fn paper_intention_stream(seed: u64, ticks: usize) -> Stream {
    let mut rng = SplitMix::new(seed);
    let dims = paper_intention_dims(10);
    let params = random_params(&dims, &mut rng, 1.0);
    let frames = random_frames(usize::from(dims.features), ticks, &mut rng, 1.0);
    let settings = LoopSettings { predict_every: 1, width: 0, horizon: 0, ..LoopSettings::CAD120 };
    Stream { name: format!("paper {}", describe(&dims)), blob: blob(dims, &params), coop: Vec::new(), frames, settings }
}

/// The planner's edge cases on the edge model `base` (V = 5 with END): tied beams and tied plans (all-zero
/// projection and rewards: candidate 0 every time), two tied best plans, rewards that overflow (an error value),
/// more candidates than the capacity, a plan horizon beyond the prediction's, a cooperation model over another
/// vocabulary, and a corrupted cooperation blob.
fn planner_edge_streams(base: Dims, p: &[f32], frames: &[Vec<f32>], s: LoopSettings) -> Vec<Stream> {
    let v = base.vocab as u8;
    let mut out = Vec::new();
    let mut add = |name: &str, params: Vec<f32>, coop: Vec<u8>, settings: LoopSettings| {
        out.push(Stream {
            name: format!("edge: planner, {name}"),
            blob: blob(base, &params),
            coop,
            frames: frames.to_vec(),
            settings,
        });
    };
    let mut tie = p.to_vec();
    let l = base.layout();
    tie[l.proj_w.0..l.proj_b.1].fill(0.0);
    let zero = |states: u8, robot: u8| {
        let d = CoopDims { states, human: v, robot, initial: 0 };
        coop_blob(d, &vec![0; d.table_len()], &vec![0.0; d.table_len()])
    };
    add("ties: tied beams, zero rewards", tie.clone(), zero(1, 3), s);
    // Helping (robot action 1) once earns 1 whatever the person does, twice costs 5: [0,1] and [1,0] tie at the top
    // (1 each) over two steps, and the tie-break picks [0,1].
    let d = CoopDims { states: 2, human: v, robot: 2, initial: 0 };
    let next: Vec<u8> = (0..d.table_len()).map(|i| if i % 2 == 1 || i >= d.table_len() / 2 { 1 } else { 0 }).collect();
    let reward: Vec<f32> = (0..d.table_len())
        .map(|i| match (i >= d.table_len() / 2, i % 2 == 1) {
            (false, true) => 1.0,
            (true, true) => -5.0,
            _ => 0.0,
        })
        .collect();
    add("two tied best plans", p.to_vec(), coop_blob(d, &next, &reward), LoopSettings { plan_horizon: 2, ..s });
    let d = CoopDims { states: 1, human: v, robot: 2, initial: 0 };
    let huge: Vec<f32> = (0..d.table_len()).map(|i| if i % 2 == 1 { f32::MAX } else { 0.0 }).collect();
    add("rewards overflow", p.to_vec(), coop_blob(d, &vec![0; d.table_len()], &huge), s);
    add("too many candidates (8^3)", p.to_vec(), zero(2, 8), s);
    add(
        "plan horizon beyond the prediction",
        p.to_vec(),
        zero(2, 2),
        LoopSettings { horizon: 2, plan_horizon: 4, ..s },
    );
    let other = CoopDims { states: 2, human: v - 1, robot: 2, initial: 1 };
    add(
        "another vocabulary",
        p.to_vec(),
        coop_blob(other, &vec![1; other.table_len()], &vec![1.0; other.table_len()]),
        s,
    );
    let mut corrupt = zero(3, 3);
    let mid = corrupt.len() / 2;
    corrupt[mid] ^= 0x08;
    add("corrupted cooperation blob", p.to_vec(), corrupt, s);
    let mut rng = SplitMix::new(0x9A4);
    add("random model, M = 2", p.to_vec(), random_coop(&mut rng, 5, v, 3, 2.0), LoopSettings { predict_every: 2, ..s });
    out
}

/// The edge cases, each a small model and stream:
/// zero frames, huge magnitudes (±1e30), denormal frames, saturated gates (large weights), exact ties (all-zero
/// projection: every action equally likely), overflow to infinity (an error value on every target), the last
/// observed action out of range, an over-wide request, a corrupted blob, an empty stream, and a paper-size intention
/// model on edge frames.
pub fn edge_streams() -> Vec<Stream> {
    let mut out = Vec::new();
    let base = Dims {
        kind: ModelKind::Anticipation,
        features: 8,
        embed: 12,
        hidden: 6,
        vocab: 5,
        activation: Activation::Relu,
        has_end: true,
        decoder_start: DecoderStart::StartToken,
        context: ContextMode::Window(3),
    };
    let s = LoopSettings { tick_hz: 5, predict_every: 1, width: 11, horizon: 8, last_action: None, plan_horizon: 3 };
    let mut add = |name: &str, dims: Dims, params: Vec<f32>, frames: Vec<Vec<f32>>, settings: LoopSettings| {
        out.push(Stream {
            name: format!("edge: {name} ({})", describe(&dims)),
            blob: blob(dims, &params),
            coop: Vec::new(),
            frames,
            settings,
        });
    };
    let mut rng = SplitMix::new(0xED6E);
    let f = usize::from(base.features);
    let p = random_params(&base, &mut rng, 1.0);

    add("zero frames", base, p.clone(), vec![vec![0.0; f]; 4], s);
    add("zero frames, zero weights", base, vec![0.0; base.param_count()], vec![vec![0.0; f]; 3], s);
    let huge: Vec<Vec<f32>> =
        (0..4).map(|t| (0..f).map(|i| if (i + t) % 2 == 0 { 1e30 } else { -1e30 }).collect()).collect();
    add("frames of ±1e30", base, p.clone(), huge.clone(), s);
    add(
        "frames of ±1e30, tanh, streaming",
        Dims { activation: Activation::Tanh, context: ContextMode::Streaming, ..base },
        p.clone(),
        huge,
        s,
    );
    let denormal: Vec<Vec<f32>> = (0..4)
        .map(|t| {
            (0..f)
                .map(|i| f32::from_bits(1 + (i as u32 * 7919 + t) % 0x007F_FFFF) * if i % 2 == 0 { 1.0 } else { -1.0 })
                .collect()
        })
        .collect();
    add("denormal frames, identity", Dims { activation: Activation::Identity, ..base }, p.clone(), denormal.clone(), s);
    let tiny_w: Vec<f32> = p.iter().map(|w| w * 1e-30).collect();
    add("denormal products (weights * 1e-30)", Dims { activation: Activation::Identity, ..base }, tiny_w, denormal, s);
    let big: Vec<f32> = p.iter().map(|w| w * 60.0).collect();
    let frames = random_frames(f, 5, &mut rng, 1.0);
    add("saturated gates (weights * 60)", base, big.clone(), frames.clone(), s);
    add("saturated gates, streaming", Dims { context: ContextMode::Streaming, ..base }, big, frames.clone(), s);

    // Ties: the projection is all zero, so every action has log-probability -ln V at every step.
    let mut tie = p.clone();
    let l = base.layout();
    tie[l.proj_w.0..l.proj_b.1].fill(0.0);
    add("ties: all-zero projection", base, tie.clone(), frames.clone(), s);
    add("ties, no END: all 11 beams equal", Dims { has_end: false, ..base }, tie.clone(), frames.clone(), s);
    add(
        "ties, no END, greedy",
        Dims { has_end: false, ..base },
        tie.clone(),
        frames.clone(),
        LoopSettings { width: 1, ..s },
    );
    add("ties, width 3, horizon 2", base, tie, frames.clone(), LoopSettings { width: 3, horizon: 2, ..s });
    // Ties between two actions only: proj rows 1 and 3 equal.
    let mut pair = p.clone();
    let h = usize::from(base.hidden);
    for j in 0..h {
        pair[l.proj_w.0 + 3 * h + j] = pair[l.proj_w.0 + h + j];
    }
    pair[l.proj_b.0 + 3] = pair[l.proj_b.0 + 1];
    add("ties: two equal actions", base, pair, frames.clone(), s);

    // Overflow: weights near f32::MAX / 8 and frames of 1e30 make the embedding infinite: NonFiniteState everywhere.
    let over: Vec<f32> = p.iter().map(|w| w.signum() * 3e37).collect();
    // With ReLU, inf - inf = NaN in the embedding's dot product maps to 0 and the overflow goes unnoticed (see the
    // report); with the identity activation it reaches the check and every call fails with NonFiniteState.
    add("overflow to infinity, ReLU", base, over.clone(), vec![vec![1e30; f]; 3], s);
    add(
        "overflow to infinity, identity",
        Dims { activation: Activation::Identity, ..base },
        over.clone(),
        vec![vec![1e30; f]; 3],
        s,
    );
    let overflow_stream = Dims { activation: Activation::Identity, context: ContextMode::Streaming, ..base };
    add("overflow to infinity, identity, streaming", overflow_stream, over, vec![vec![1e30; f]; 3], s);
    add(
        "last action decoding",
        Dims { decoder_start: DecoderStart::LastObserved, ..base },
        p.clone(),
        frames.clone(),
        LoopSettings { last_action: Some(2), ..s },
    );
    add(
        "last action out of range",
        Dims { decoder_start: DecoderStart::LastObserved, ..base },
        p.clone(),
        frames.clone(),
        LoopSettings { last_action: Some(9), ..s },
    );
    add(
        "last action missing",
        Dims { decoder_start: DecoderStart::LastObserved, ..base },
        p.clone(),
        frames.clone(),
        s,
    );
    add("width beyond capacity", base, p.clone(), frames.clone(), LoopSettings { width: 12, ..s });
    add("horizon beyond capacity", base, p.clone(), frames.clone(), LoopSettings { horizon: 9, ..s });
    add("empty stream", base, p.clone(), Vec::new(), s);

    let mut corrupt = blob(base, &p);
    let mid = corrupt.len() / 2;
    corrupt[mid] ^= 0x40;
    out.push(Stream {
        name: "edge: corrupted blob (checksum)".into(),
        blob: corrupt,
        coop: Vec::new(),
        frames: frames.clone(),
        settings: s,
    });

    let mut rng = SplitMix::new(0x1D7E);
    let idims = paper_intention_dims(10);
    let ip = random_params(&idims, &mut rng, 1.0);
    let mut iframes = random_frames(usize::from(idims.features), 4, &mut rng, 1.0);
    iframes.push(vec![0.0; 32]);
    iframes.push((0..32).map(|i| if i % 3 == 0 { 1e30 } else { -1e-40 }).collect());
    iframes.push(vec![f32::from_bits(1); 32]);
    let is = LoopSettings { width: 0, horizon: 0, ..s };
    out.push(Stream {
        name: format!("edge: intention on edge frames ({})", describe(&idims)),
        blob: blob(idims, &ip),
        coop: Vec::new(),
        frames: iframes.clone(),
        settings: is,
    });
    let mut itie = ip.clone();
    let il = idims.layout();
    itie[il.proj_w.0..il.proj_b.1].fill(0.0);
    out.push(Stream {
        name: "edge: intention ties (zero projection)".into(),
        blob: blob(idims, &itie),
        coop: Vec::new(),
        frames: iframes,
        settings: is,
    });
    out.extend(planner_edge_streams(base, &p, &frames, s));
    out
}

/// A fixed-point copy of a float stream: its model quantized to `kind` (the core's quantizer) and calibrated on the
/// stream's own frames, with the float blob's sections (the temperature among them); the frames are the same (the
/// suite carries them in the model's input format).
pub fn fixed_stream(s: &Stream, kind: predictor_core::fixed::WeightKind) -> Stream {
    let header = predictor_core::read_header(&s.blob).unwrap_or_else(|e| panic!("{}: {e}", s.name));
    let mut params = vec![0.0f32; header.dims.param_count()];
    let model = predictor_core::load(&s.blob, &mut params).unwrap_or_else(|e| panic!("{}: {e}", s.name));
    let blob = predictor_core::Blob::parse(&s.blob).unwrap_or_else(|e| panic!("{}: {e}", s.name));
    let sections: Vec<predictor_core::host::SectionRef<'_>> =
        blob.sections().map(|x| predictor_core::host::SectionRef { kind: x.kind, body: x.body }).collect();
    let mut q = vec![0u8; predictor_core::host::quantized_len(&model, kind, &sections)];
    let n = predictor_core::host::quantize(&model, s.frames.iter().map(Vec::as_slice), kind, &sections, &mut q)
        .unwrap_or_else(|e| panic!("{}: {e}", s.name));
    q.truncate(n);
    predictor_core::fixed::load(&q).unwrap_or_else(|e| panic!("{}: the quantized model does not load: {e}", s.name));
    Stream {
        name: format!("{} {}", s.name, kind.name()),
        blob: q,
        coop: Vec::new(),
        frames: s.frames.clone(),
        settings: s.settings,
    }
}
