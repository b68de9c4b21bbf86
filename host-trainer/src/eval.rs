//! Evaluation through predictor-core's own inference code, so the figures reported are exactly what the
//! controller computes: there is no second inference implementation on the host.
//!
//! Per prediction step s (1..=N), over the windows whose true action at step s is a real action (END padding is
//! excluded, so a padded future cannot inflate late steps):
//! - micro F1 = 2TP / (2TP + FN + FP); for single-label multiclass this equals accuracy;
//! - macro F1 = mean over the real actions that occur (in truth or prediction) of per-action F1;
//! - for the greedy decode (K = 1), the best beam, and oracle@K (the true action is at step s of any of the K beams);
//! - best beam in hindsight: per window, the one of the K beams with the most right steps over the horizon (the
//!   more probable on ties), scored step by step like the best beam. It is the sequence-level oracle (one beam for
//!   the whole future), at most oracle@K at every step.
//!
//! The beam probability mass is the mean over windows of the total probability of the K beams.

use crate::data::Dataset;
use crate::train::Windows;
use predictor_core::fixed::{QAnticipator, QIntentionTracker, QModel};
use predictor_core::{Anticipator, ContextMode, Dims, Error as CoreError, IntentionTracker, Model, ModelKind};
use serde::Serialize;
use std::fmt;

/// Window capacity of the host's predictor (the core's [`predictor_core::capacity::MAX_WINDOW`]).
pub const HOST_WINDOW: usize = predictor_core::capacity::MAX_WINDOW;
/// Beam capacity of the host's predictor.
pub const HOST_BEAMS: usize = 32;
/// Horizon capacity of the host's predictor.
pub const HOST_HORIZON: usize = 16;

/// The anticipator the host runs: the core's, with capacities for any request the CLI accepts.
pub type HostAnticipator<'m> = Anticipator<'m, HOST_WINDOW, HOST_BEAMS, HOST_HORIZON>;
/// The fixed-point anticipator the host runs, with the same capacities.
pub type HostQAnticipator<'m> = QAnticipator<'m, HOST_WINDOW, HOST_BEAMS, HOST_HORIZON>;

/// A model as the core runs it: the float path or the fixed-point path.
// A borrowed view made once per evaluation: its size does not matter, boxing it would only add an allocation.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum CoreModel<'a> {
    /// f32 weights.
    F32(Model<'a>),
    /// int8 or int16 weights, integer arithmetic.
    Fixed(QModel<'a>),
}

impl CoreModel<'_> {
    /// The model's dimensions.
    pub fn dims(&self) -> &Dims {
        match self {
            CoreModel::F32(m) => m.dims(),
            CoreModel::Fixed(m) => m.dims(),
        }
    }
}

/// A prediction as the evaluation reads it: the beams' actions, most probable first, and their probabilities.
#[derive(Clone, Debug, PartialEq)]
pub struct HostPrediction {
    /// The beams' action sequences.
    pub beams: Vec<Vec<u8>>,
    /// Each beam's probability (Q30 converted to a real number on the fixed-point path; both conversions exact).
    pub probs: Vec<f64>,
    /// Each beam's log-probability (Q16 converted on the fixed-point path; exact).
    pub log_probs: Vec<f64>,
    /// Total probability of the beams.
    pub mass: f64,
}

/// An anticipator of either path, fed float frames (the fixed-point path quantizes each frame to its input format,
/// as the controller's sensor front end would).
pub enum HostRunner<'m> {
    /// The float anticipator.
    F32(Box<HostAnticipator<'m>>),
    /// The fixed-point anticipator and a frame buffer.
    Fixed(Box<HostQAnticipator<'m>>, Vec<i16>),
}

impl<'m> HostRunner<'m> {
    /// An anticipator in its reset state.
    pub fn new(model: CoreModel<'m>) -> Result<Self, CoreError> {
        Ok(match model {
            CoreModel::F32(m) => HostRunner::F32(Box::new(HostAnticipator::new(m)?)),
            CoreModel::Fixed(m) => HostRunner::Fixed(Box::new(HostQAnticipator::new(m)?), Vec::new()),
        })
    }

    /// Forgets every frame.
    pub fn reset(&mut self) {
        match self {
            HostRunner::F32(a) => a.reset(),
            HostRunner::Fixed(a, _) => a.reset(),
        }
    }

    /// Takes one frame.
    pub fn step(&mut self, frame: &[f32]) -> Result<(), CoreError> {
        match self {
            HostRunner::F32(a) => a.step(frame),
            HostRunner::Fixed(a, buf) => {
                crate::quant::quantize_frame(frame, a.encoder().model().frac_in(), buf);
                a.step(buf)
            }
        }
    }

    /// The `width` most probable futures of `horizon` steps.
    pub fn predict(&mut self, horizon: usize, width: usize, last: Option<u8>) -> Result<HostPrediction, CoreError> {
        Ok(match self {
            HostRunner::F32(a) => {
                let p = a.predict(horizon, width, last)?;
                HostPrediction {
                    beams: p.beams.iter().map(|b| b.actions.to_vec()).collect(),
                    probs: p.beams.iter().map(|b| f64::from(b.prob)).collect(),
                    log_probs: p.beams.iter().map(|b| f64::from(b.log_prob)).collect(),
                    mass: f64::from(p.mass),
                }
            }
            HostRunner::Fixed(a, _) => {
                let q30 = f64::from(1u32 << predictor_core::fixed::arith::P_FRAC);
                let p = a.predict(horizon, width, last)?;
                HostPrediction {
                    beams: p.beams.iter().map(|b| b.actions.to_vec()).collect(),
                    probs: p.beams.iter().map(|b| f64::from(b.prob) / q30).collect(),
                    log_probs: p.beams.iter().map(|b| f64::from(b.log_prob) / 65536.0).collect(),
                    mass: f64::from(p.mass) / q30,
                }
            }
        })
    }
}

/// Why an evaluation could not run.
#[derive(Debug)]
pub enum EvalError {
    /// The model and the data disagree (features, vocabulary, kind).
    Mismatch(String),
    /// The core refused a call (a capacity, a frame).
    Core(CoreError),
    /// Nothing to evaluate.
    Empty,
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EvalError::Mismatch(m) => write!(f, "model and data do not match: {m}"),
            EvalError::Core(e) => write!(f, "predictor-core: {e}"),
            EvalError::Empty => write!(f, "no windows to evaluate (sequences shorter than the window?)"),
        }
    }
}

impl std::error::Error for EvalError {}

impl From<CoreError> for EvalError {
    fn from(e: CoreError) -> Self {
        EvalError::Core(e)
    }
}

/// Counts for one prediction step and one decoder.
#[derive(Clone, Debug, Default, PartialEq)]
struct Confusion {
    /// Per real action: true positives, false positives, false negatives.
    tp: Vec<u64>,
    fp: Vec<u64>,
    fn_: Vec<u64>,
}

impl Confusion {
    fn new(actions: usize) -> Self {
        Confusion { tp: vec![0; actions + 1], fp: vec![0; actions + 1], fn_: vec![0; actions + 1] }
    }
    fn add(&mut self, truth: usize, predicted: usize) {
        if truth == predicted {
            self.tp[truth] += 1;
        } else {
            self.fn_[truth] += 1;
            self.fp[predicted] += 1;
        }
    }
    fn micro_f1(&self) -> f64 {
        let tp: u64 = self.tp.iter().sum();
        let fp: u64 = self.fp.iter().sum();
        let fn_: u64 = self.fn_.iter().sum();
        if tp + fp + fn_ == 0 { 0.0 } else { 2.0 * tp as f64 / (2 * tp + fp + fn_) as f64 }
    }
    /// Mean F1 over the real actions (every id but the last, END) that occur in truth or prediction.
    fn macro_f1(&self) -> f64 {
        let real = self.tp.len() - 1;
        let mut sum = 0.0;
        let mut n = 0;
        for c in 0..real {
            let d = 2 * self.tp[c] + self.fp[c] + self.fn_[c];
            if d > 0 {
                sum += 2.0 * self.tp[c] as f64 / d as f64;
                n += 1;
            }
        }
        if n == 0 { 0.0 } else { sum / n as f64 }
    }
}

/// The metrics of one prediction step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepMetrics {
    /// Step number, 1-based.
    pub step: usize,
    /// Windows whose true action at this step is real (the support).
    pub support: u64,
    /// Micro F1 of greedy decoding.
    pub greedy_f1: f64,
    /// Micro F1 of the most probable beam.
    pub beam_f1: f64,
    /// Fraction of windows whose true action is at this step of one of the K beams.
    pub oracle_f1: f64,
    /// Micro F1 of the beam with the most right steps of each window (see the module docs).
    pub hindsight_f1: f64,
    /// Macro F1 of greedy decoding.
    pub greedy_macro_f1: f64,
    /// Macro F1 of the most probable beam.
    pub beam_macro_f1: f64,
    /// Fraction of the supported windows whose greedy decode is END at this step (an early end: the true action
    /// is real). Always 0 for a vocabulary without END.
    pub greedy_end_rate: f64,
    /// The same for the most probable beam.
    pub beam_end_rate: f64,
}

/// The evaluation of an anticipation model on a set of sequences.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Evaluation {
    /// Beam width K.
    pub beams: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Number of windows evaluated.
    pub windows: usize,
    /// Per-step metrics, step 1 first.
    pub steps: Vec<StepMetrics>,
    /// Mean total probability of the K beams.
    pub beam_mass: f64,
    /// Fraction of windows where greedy and the best beam give the same sequence.
    pub greedy_beam_agreement: f64,
}

/// `n / of`, 0 when `of` is 0.
fn fraction(n: u64, of: u64) -> f64 {
    if of == 0 { 0.0 } else { n as f64 / of as f64 }
}

/// Checks that an anticipation model reads this data set.
fn check_model(d: &Dims, ds: &Dataset, kind: ModelKind) -> Result<(), EvalError> {
    if d.kind != kind {
        return Err(EvalError::Mismatch(format!("expected an {kind:?} model, found {:?}", d.kind)));
    }
    if usize::from(d.features) != ds.feature_names.len() {
        return Err(EvalError::Mismatch(format!(
            "the model reads {} features per frame, the data set has {}",
            d.features,
            ds.feature_names.len()
        )));
    }
    let vocab = ds.label_names.len() + usize::from(d.has_end);
    if usize::from(d.vocab) != vocab {
        return Err(EvalError::Mismatch(format!(
            "the model predicts {} actions, the data set has {} labels{}",
            d.vocab,
            ds.label_names.len(),
            if d.has_end { " + END" } else { "" }
        )));
    }
    Ok(())
}

/// Runs the model on every window of `seqs` (the windows the trainer builds, W from the model) and scores greedy
/// decoding, the best of `beams` beams and oracle@`beams` over `horizon` steps.
pub fn evaluate_anticipation(
    model: &Model<'_>,
    ds: &Dataset,
    seqs: &[usize],
    beams: usize,
    horizon: usize,
) -> Result<Evaluation, EvalError> {
    evaluate_anticipation_core(CoreModel::F32(*model), ds, seqs, beams, horizon)
}

/// [`evaluate_anticipation`] for a model of either path.
pub fn evaluate_anticipation_core(
    model: CoreModel<'_>,
    ds: &Dataset,
    seqs: &[usize],
    beams: usize,
    horizon: usize,
) -> Result<Evaluation, EvalError> {
    check_model(model.dims(), ds, ModelKind::Anticipation)?;
    let window = match model.dims().context {
        ContextMode::Window(w) => usize::from(w),
        // A streaming model is evaluated on the same windows, with its state encoded from the sequence start.
        ContextMode::Streaming => 1,
    };
    let wins = Windows::build(ds, seqs, window, horizon);
    if wins.is_empty() {
        return Err(EvalError::Empty);
    }
    let f = ds.feature_names.len();
    let v = usize::from(model.dims().vocab);
    let end = model.dims().end_action().map(usize::from);
    let mut greedy = vec![Confusion::new(v); horizon];
    let mut best = vec![Confusion::new(v); horizon];
    let mut oracle_hits = vec![0u64; horizon];
    let mut hindsight_hits = vec![0u64; horizon];
    let mut support = vec![0u64; horizon];
    let mut early_end = vec![[0u64; 2]; horizon];
    let mut mass = 0.0f64;
    let mut agree = 0usize;
    let mut ant = HostRunner::new(model)?;
    let streaming = model.dims().context == ContextMode::Streaming;
    for (k, w) in wins.items.iter().enumerate() {
        let seq = &ds.sequences[w.seq];
        ant.reset();
        let first = if streaming { 0 } else { w.last + 1 - window };
        for t in first..=w.last {
            ant.step(seq.frame(t, f))?;
        }
        let last_action = u8::try_from(seq.labels[w.last]).ok();
        let g = ant.predict(horizon, 1, last_action)?;
        let p = ant.predict(horizon, beams, last_action)?;
        mass += p.mass;
        if g.beams[0] == p.beams[0] {
            agree += 1;
        }
        let targets = &wins.targets[k * horizon..(k + 1) * horizon];
        let real = |truth: u16| Some(usize::from(truth)) != end && usize::from(truth) < v;
        let right = |b: &[u8]| targets.iter().zip(b).filter(|&(&t, &a)| real(t) && u16::from(a) == t).count();
        // The first beam with the most right steps: `max_by_key` would keep the last of equals.
        let mut hindsight = &p.beams[0];
        for b in p.beams.iter().skip(1) {
            if right(b) > right(hindsight) {
                hindsight = b;
            }
        }
        for (s, &truth) in targets.iter().enumerate() {
            let truth = usize::from(truth);
            if Some(truth) == end || truth >= v {
                continue;
            }
            support[s] += 1;
            greedy[s].add(truth, usize::from(g.beams[0][s]));
            best[s].add(truth, usize::from(p.beams[0][s]));
            if p.beams.iter().any(|b| usize::from(b[s]) == truth) {
                oracle_hits[s] += 1;
            }
            hindsight_hits[s] += u64::from(usize::from(hindsight[s]) == truth);
            for (n, b) in early_end[s].iter_mut().zip([&g.beams[0], &p.beams[0]]) {
                *n += u64::from(end == Some(usize::from(b[s])));
            }
        }
    }
    let steps = (0..horizon)
        .map(|s| StepMetrics {
            step: s + 1,
            support: support[s],
            greedy_f1: greedy[s].micro_f1(),
            beam_f1: best[s].micro_f1(),
            oracle_f1: fraction(oracle_hits[s], support[s]),
            hindsight_f1: fraction(hindsight_hits[s], support[s]),
            greedy_macro_f1: greedy[s].macro_f1(),
            beam_macro_f1: best[s].macro_f1(),
            greedy_end_rate: fraction(early_end[s][0], support[s]),
            beam_end_rate: fraction(early_end[s][1], support[s]),
        })
        .collect();
    Ok(Evaluation {
        beams,
        horizon,
        windows: wins.len(),
        steps,
        beam_mass: mass / wins.len() as f64,
        greedy_beam_agreement: agree as f64 / wins.len() as f64,
    })
}

/// The evaluation of an intention model: accuracy of the per-frame argmax.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IntentionEvaluation {
    /// Frames evaluated.
    pub frames: usize,
    /// Fraction of frames whose argmax is the frame's label.
    pub accuracy: f64,
    /// Fraction of sequences whose argmax after the last frame is right.
    pub final_accuracy: f64,
    /// Accuracy after t + 1 observed frames, t = 0.. up to the longest sequence (mean over the sequences that long).
    pub accuracy_by_frame: Vec<f64>,
}

/// Streams every sequence of `seqs` through the intention model from a reset state and scores each frame.
pub fn evaluate_intention(model: &Model<'_>, ds: &Dataset, seqs: &[usize]) -> Result<IntentionEvaluation, EvalError> {
    evaluate_intention_core(CoreModel::F32(*model), ds, seqs)
}

/// An intention tracker of either path, fed float frames.
enum Tracker<'m> {
    F32(Box<IntentionTracker<'m, HOST_WINDOW>>),
    Fixed(Box<QIntentionTracker<'m, HOST_WINDOW>>, Vec<i16>),
}

impl Tracker<'_> {
    fn reset(&mut self) {
        match self {
            Tracker::F32(t) => t.reset(),
            Tracker::Fixed(t, _) => t.reset(),
        }
    }

    /// Takes a frame and returns the most probable intention (lowest id on ties).
    fn step(&mut self, frame: &[f32], frac_in: u32) -> Result<Option<usize>, CoreError> {
        match self {
            Tracker::F32(t) => Ok(predictor_core::argmax(t.step(frame)?)),
            Tracker::Fixed(t, buf) => {
                crate::quant::quantize_frame(frame, frac_in, buf);
                t.step(buf)?;
                Ok(t.argmax())
            }
        }
    }
}

/// [`evaluate_intention`] for a model of either path.
pub fn evaluate_intention_core(
    model: CoreModel<'_>,
    ds: &Dataset,
    seqs: &[usize],
) -> Result<IntentionEvaluation, EvalError> {
    check_model(model.dims(), ds, ModelKind::Intention)?;
    let f = ds.feature_names.len();
    let (mut tracker, frac_in) = match model {
        CoreModel::F32(m) => (Tracker::F32(Box::new(IntentionTracker::new(m)?)), 0),
        CoreModel::Fixed(m) => (Tracker::Fixed(Box::new(QIntentionTracker::new(m)?), Vec::new()), m.frac_in()),
    };
    let (mut right, mut frames, mut final_right) = (0usize, 0usize, 0usize);
    let mut by_frame: Vec<(u64, u64)> = Vec::new();
    for &s in seqs {
        let seq = &ds.sequences[s];
        tracker.reset();
        let mut last_ok = false;
        for t in 0..seq.len() {
            let ok = tracker.step(seq.frame(t, f), frac_in)? == Some(usize::from(seq.labels[t]));
            if by_frame.len() <= t {
                by_frame.push((0, 0));
            }
            by_frame[t].0 += u64::from(ok);
            by_frame[t].1 += 1;
            right += usize::from(ok);
            frames += 1;
            last_ok = ok;
        }
        final_right += usize::from(last_ok);
    }
    if frames == 0 {
        return Err(EvalError::Empty);
    }
    Ok(IntentionEvaluation {
        frames,
        accuracy: right as f64 / frames as f64,
        final_accuracy: final_right as f64 / seqs.len().max(1) as f64,
        accuracy_by_frame: by_frame.iter().map(|&(r, n)| r as f64 / n as f64).collect(),
    })
}

/// Mean and sample standard deviation.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let var = if xs.len() > 1 { xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (m, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Dataset, Sequence};
    use predictor_core::{Activation, DecoderStart, Dims};

    #[test]
    fn micro_f1_is_accuracy_and_macro_by_hand() {
        let mut c = Confusion::new(3); // actions 0, 1, 2 + END (3)
        // truth, predicted: (0,0) (0,1) (1,1) (2,3=END)
        for (t, p) in [(0, 0), (0, 1), (1, 1), (2, 3)] {
            c.add(t, p);
        }
        // TP = 2, FP = 2, FN = 2 -> 4 / 8 = 0.5 = accuracy 2/4.
        assert_eq!(c.micro_f1(), 0.5);
        // per class: 0: tp1 fp0 fn1 -> 2/3; 1: tp1 fp1 fn0 -> 2/3; 2: tp0 fn1 -> 0. Mean = 4/9.
        assert!((c.macro_f1() - 4.0 / 9.0).abs() < 1e-12);
    }

    /// One sequence of 5 frames over two labels, and a W = 2 model for it with END (ids 0, 1, END = 2).
    fn tiny_set() -> (Dataset, Dims) {
        let ds = Dataset {
            name: "t".into(),
            rate_hz: 5.0,
            feature_names: vec!["a".into(), "b".into()],
            label_names: vec!["x".into(), "y".into()],
            sequences: vec![Sequence {
                id: "s".into(),
                group: None,
                features: vec![0.5; 10],
                labels: vec![0, 1, 1, 0, 1],
            }],
        };
        let dims = Dims {
            kind: ModelKind::Anticipation,
            features: 2,
            embed: 3,
            hidden: 2,
            vocab: 3,
            activation: Activation::Relu,
            has_end: true,
            decoder_start: DecoderStart::StartToken,
            context: ContextMode::Window(2),
        };
        (ds, dims)
    }

    /// A model whose projection always prefers action 1: greedy and beam predict 1 at every step, so F1 at a step
    /// is the share of real targets equal to 1, END targets are not counted, and oracle@V is 1.
    #[test]
    fn scores_a_constant_model_exactly() {
        let (ds, dims) = tiny_set();
        let mut params = vec![0.0f32; dims.param_count()];
        let l = dims.layout();
        params[l.proj_b.0 + 1] = 3.0;
        let model = Model::new(dims, &params).unwrap();
        let e = evaluate_anticipation(&model, &ds, &[0], 3, 2).unwrap();
        // Windows end at t = 1, 2, 3. Targets: t=1 -> [1, 0]; t=2 -> [0, 1]; t=3 -> [1, END].
        assert_eq!(e.windows, 3);
        assert_eq!(e.steps[0].support, 3);
        assert_eq!(e.steps[1].support, 2);
        assert!((e.steps[0].greedy_f1 - 2.0 / 3.0).abs() < 1e-12);
        assert!((e.steps[1].greedy_f1 - 0.5).abs() < 1e-12);
        assert_eq!(e.steps[0].beam_f1, e.steps[0].greedy_f1);
        // The final beams are (1,1), (END,END), (1,0) (see below): step 1 holds {1, END}, missing the 0 of t = 2;
        // step 2 holds {1, END, 0}, covering both real targets.
        assert!((e.steps[0].oracle_f1 - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(e.steps[1].oracle_f1, 1.0);
        // In hindsight: t = 1 [1, 0] takes (1,0) (two right); t = 2 [0, 1] takes (1,1) (one right); t = 3 [1, END]
        // ties (1,1) and (1,0) at one right and takes the more probable (1,1). Step 1: right at t = 1 and 3;
        // step 2: right at t = 1 and 2.
        assert!((e.steps[0].hindsight_f1 - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(e.steps[1].hindsight_f1, 1.0);
        // K = V = 3 beams over 2 steps cover 3 of the 9 sequences; the mass is the same for every window.
        let p1 = 3.0f64.exp() / (3.0f64.exp() + 2.0);
        let p0 = 1.0 / (3.0f64.exp() + 2.0);
        // Step 1 keeps 1, 0, END. Step 2: (1,1) = p1^2; (END,END) = p0 (END is absorbing); then (1,0), (1,END)
        // and (0,1) tie bit for bit at p1 * p0, and the tie-break keeps the child of the best parent with the lower
        // action id: (1,0).
        let want = p1 * p1 + p0 + p1 * p0;
        assert!((e.beam_mass - want).abs() < 1e-5, "{} vs {want}", e.beam_mass);
        assert_eq!(e.greedy_beam_agreement, 1.0);
        assert_eq!((e.steps[0].greedy_end_rate, e.steps[1].beam_end_rate), (0.0, 0.0));
    }

    /// A model that prefers END: every decode ends at once, so at every step every real target meets an early END
    /// (end rate 1) and F1 is 0; the beams after the first still reach the real targets.
    #[test]
    fn counts_early_ends() {
        let (ds, dims) = tiny_set();
        let mut params = vec![0.0f32; dims.param_count()];
        params[dims.layout().proj_b.0 + 2] = 3.0;
        let model = Model::new(dims, &params).unwrap();
        let e = evaluate_anticipation(&model, &ds, &[0], 3, 2).unwrap();
        for s in &e.steps {
            assert_eq!((s.greedy_end_rate, s.beam_end_rate), (1.0, 1.0));
            assert_eq!((s.greedy_f1, s.beam_f1), (0.0, 0.0));
        }
        assert_eq!(e.steps[0].oracle_f1, 1.0);
    }

    #[test]
    fn mismatched_models_are_refused() {
        let ds = Dataset {
            name: "t".into(),
            rate_hz: 5.0,
            feature_names: vec!["a".into()],
            label_names: vec!["x".into()],
            sequences: vec![],
        };
        let dims = Dims {
            kind: ModelKind::Anticipation,
            features: 2,
            embed: 3,
            hidden: 2,
            vocab: 3,
            activation: Activation::Relu,
            has_end: true,
            decoder_start: DecoderStart::StartToken,
            context: ContextMode::Window(2),
        };
        let params = vec![0.0f32; dims.param_count()];
        let model = Model::new(dims, &params).unwrap();
        assert!(matches!(evaluate_anticipation(&model, &ds, &[], 3, 2), Err(EvalError::Mismatch(_))));
        assert_eq!(mean_std(&[1.0, 3.0]), (2.0, 2f64.sqrt()));
    }
}
