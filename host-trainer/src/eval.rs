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
use predictor_core::fixed::QModel;
use predictor_core::host::HostModel;
use predictor_core::{
    AnticipatorOf, Backend, ContextMode, Dims, Error as CoreError, IntentionTrackerOf, Model, ModelKind,
};
use serde::Serialize;
use std::fmt;

/// Window capacity of the host's predictor (the core's [`predictor_core::capacity::MAX_WINDOW`]).
pub const HOST_WINDOW: usize = predictor_core::capacity::MAX_WINDOW;
/// Beam capacity of the host's predictor.
pub const HOST_BEAMS: usize = 32;
/// Horizon capacity of the host's predictor.
pub const HOST_HORIZON: usize = 16;

/// The anticipator the host runs: the core's on its fastest float backend (the same bits as the controllers'),
/// with capacities for any request the CLI accepts.
pub type HostAnticipator<'m> = AnticipatorOf<HostModel<'m>, HOST_WINDOW, HOST_BEAMS, HOST_HORIZON>;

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

/// What the host's evaluation needs of a core backend: its frames from the data's floats (the fixed-point path
/// quantizes each to its input format, as a controller's sensor front end would) and its scores as real numbers
/// (both conversions exact).
pub trait HostBackend: Backend {
    /// `frame` in the backend's format, through `buf` where it needs converting.
    fn frame<'b>(&self, frame: &'b [f32], buf: &'b mut Vec<Self::Frame>) -> &'b [Self::Frame];
    /// A probability as a real number.
    fn real_prob(p: Self::Score) -> f64;
    /// A log-probability as a real number.
    fn real_log_prob(lp: Self::Score) -> f64;
}

impl HostBackend for HostModel<'_> {
    fn frame<'b>(&self, frame: &'b [f32], _: &'b mut Vec<f32>) -> &'b [f32] {
        frame
    }
    fn real_prob(p: f32) -> f64 {
        f64::from(p)
    }
    fn real_log_prob(lp: f32) -> f64 {
        f64::from(lp)
    }
}

impl HostBackend for QModel<'_> {
    fn frame<'b>(&self, frame: &'b [f32], buf: &'b mut Vec<i16>) -> &'b [i16] {
        crate::quant::quantize_frame(frame, self.frac_in(), buf);
        buf
    }
    fn real_prob(p: i32) -> f64 {
        f64::from(p) / f64::from(1u32 << predictor_core::fixed::P_FRAC)
    }
    fn real_log_prob(lp: i32) -> f64 {
        f64::from(lp) / f64::from(1u32 << predictor_core::fixed::LP_FRAC)
    }
}

/// The host's anticipator on one backend, fed float frames.
pub struct Runner<M: HostBackend> {
    anticipator: Box<AnticipatorOf<M, HOST_WINDOW, HOST_BEAMS, HOST_HORIZON>>,
    buf: Vec<M::Frame>,
}

impl<M: HostBackend> Runner<M> {
    /// An anticipator in its reset state.
    pub fn new(model: M) -> Result<Self, CoreError> {
        Ok(Runner { anticipator: Box::new(AnticipatorOf::new(model)?), buf: Vec::new() })
    }

    /// Forgets every frame.
    pub fn reset(&mut self) {
        self.anticipator.reset();
    }

    /// Takes one frame.
    pub fn step(&mut self, frame: &[f32]) -> Result<(), CoreError> {
        let frame = self.anticipator.model().frame(frame, &mut self.buf);
        self.anticipator.step(frame)
    }

    /// The `width` most probable futures of `horizon` steps.
    pub fn predict(&mut self, horizon: usize, width: usize, last: Option<u8>) -> Result<HostPrediction, CoreError> {
        let p = self.anticipator.predict(horizon, width, last)?;
        Ok(HostPrediction {
            beams: p.beams.iter().map(|b| b.actions.to_vec()).collect(),
            probs: p.beams.iter().map(|b| M::real_prob(b.prob)).collect(),
            log_probs: p.beams.iter().map(|b| M::real_log_prob(b.log_prob)).collect(),
            mass: M::real_prob(p.mass),
        })
    }
}

/// An anticipator of either path, fed float frames: one [`Runner`] per number system, chosen by the model.
pub enum HostRunner<'m> {
    /// The float anticipator (on the host's fastest float backend).
    F32(Runner<HostModel<'m>>),
    /// The fixed-point anticipator.
    Fixed(Runner<QModel<'m>>),
}

impl<'m> HostRunner<'m> {
    /// An anticipator in its reset state.
    pub fn new(model: CoreModel<'m>) -> Result<Self, CoreError> {
        Ok(match model {
            CoreModel::F32(m) => HostRunner::F32(Runner::new(predictor_core::host::host_model(m))?),
            CoreModel::Fixed(m) => HostRunner::Fixed(Runner::new(m)?),
        })
    }

    /// Forgets every frame.
    pub fn reset(&mut self) {
        match self {
            HostRunner::F32(r) => r.reset(),
            HostRunner::Fixed(r) => r.reset(),
        }
    }

    /// Takes one frame.
    pub fn step(&mut self, frame: &[f32]) -> Result<(), CoreError> {
        match self {
            HostRunner::F32(r) => r.step(frame),
            HostRunner::Fixed(r) => r.step(frame),
        }
    }

    /// The `width` most probable futures of `horizon` steps.
    pub fn predict(&mut self, horizon: usize, width: usize, last: Option<u8>) -> Result<HostPrediction, CoreError> {
        match self {
            HostRunner::F32(r) => r.predict(horizon, width, last),
            HostRunner::Fixed(r) => r.predict(horizon, width, last),
        }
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
            EvalError::Core(e) => write!(f, "the predictor refuses the request: {e}"),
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
    /// Per action: precision, recall and F1 of greedy decoding and of the best beam, pooled over the steps, and
    /// their confusion matrices.
    pub classes: ClassReport,
    /// The counts of the paper's protocol on the same windows ([`PaperCounts`]).
    pub paper: PaperCounts,
    /// The next-step distribution's top-label calibration over the windows (END a class: the next step of a window
    /// at its sequence's end is END).
    pub next_step_calibration: Calibration,
    /// Each of the K beams' probability against whether its whole future came true (every step equal to the
    /// target, END where the sequence has ended), over the windows.
    pub beam_calibration: Calibration,
}

/// Equal-width confidence bins of [`Calibration`].
pub const CALIBRATION_BINS: usize = 15;

/// Top-label calibration counts: per bin of confidence (`CALIBRATION_BINS` equal-width bins of [0, 1], the last
/// closed), the predictions that fell in it, the sum of their confidences and how many were right. Counts add up
/// across folds ([`Calibration::pooled`]), so a cross-validation's error is computed over every test window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Calibration {
    /// Predictions per bin.
    pub count: Vec<u64>,
    /// The sum of their confidences per bin.
    pub confidence: Vec<f64>,
    /// The right ones per bin.
    pub hits: Vec<u64>,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            count: vec![0; CALIBRATION_BINS],
            confidence: vec![0.0; CALIBRATION_BINS],
            hits: vec![0; CALIBRATION_BINS],
        }
    }
}

impl Calibration {
    /// Counts one prediction of probability `confidence` (clamped to [0, 1]; NaN counts as 0) that was `right` or not.
    pub fn add(&mut self, confidence: f64, right: bool) {
        let c = if confidence.is_nan() { 0.0 } else { confidence.clamp(0.0, 1.0) };
        let bin = ((c * CALIBRATION_BINS as f64) as usize).min(CALIBRATION_BINS - 1);
        self.count[bin] += 1;
        self.confidence[bin] += c;
        self.hits[bin] += u64::from(right);
    }

    /// The bins of several evaluations added up.
    pub fn pooled<'a>(parts: impl IntoIterator<Item = &'a Calibration>) -> Calibration {
        let mut out = Calibration::default();
        for p in parts {
            for b in 0..CALIBRATION_BINS.min(p.count.len()) {
                out.count[b] += p.count[b];
                out.confidence[b] += p.confidence[b];
                out.hits[b] += p.hits[b];
            }
        }
        out
    }

    /// Predictions counted.
    pub fn total(&self) -> u64 {
        self.count.iter().sum()
    }

    /// The bins holding predictions, as (mean confidence, accuracy) points in bin order.
    pub fn reliability(&self) -> Vec<(f64, f64)> {
        (0..self.count.len())
            .filter(|&b| self.count[b] > 0)
            .map(|b| (self.confidence[b] / self.count[b] as f64, self.hits[b] as f64 / self.count[b] as f64))
            .collect()
    }

    /// The reliability diagrams of an evaluation's next-step distribution and beams, each with a second
    /// calibration beside it when given (the same model without its temperature).
    pub fn charts(
        of: &str,
        (next, beams): (&Calibration, &Calibration),
        without: Option<(&Calibration, &Calibration)>,
    ) -> [crate::plot::Chart; 2] {
        fn parts<'c>(c: &'c Calibration, without: Option<&'c Calibration>) -> Vec<(&'static str, &'c Calibration)> {
            match without {
                Some(w) => vec![("with its temperature", c), ("without it", w)],
                None => vec![("the model", c)],
            }
        }
        [
            Calibration::chart(
                "reliability-next-step",
                &format!("Next-step calibration of {of}"),
                "top next action",
                &parts(next, without.map(|w| w.0)),
            ),
            Calibration::chart(
                "reliability-beams",
                &format!("Beam calibration of {of}"),
                "beams (whole futures)",
                &parts(beams, without.map(|w| w.1)),
            ),
        ]
    }

    /// A reliability diagram named `name`: accuracy against mean confidence per bin for each labelled calibration,
    /// beside the diagonal of perfect calibration.
    pub fn chart(name: &str, title: &str, what: &str, parts: &[(&str, &Calibration)]) -> crate::plot::Chart {
        use crate::plot::{Chart, LegendAt, Series};
        let mut series = vec![Series::new("perfect calibration", vec![(0.0, 0.0), (1.0, 1.0)])];
        for (label, c) in parts {
            series.push(Series::new(format!("{label} (ECE {:.3})", c.ece()), c.reliability()));
        }
        let mut chart = Chart::line(
            name,
            title,
            format!("mean probability of the {what} in each of {CALIBRATION_BINS} bins"),
            "fraction that came true",
            series,
        )
        .with_y_range(0.0, 1.0)
        .with_legend(LegendAt::UpperLeft);
        chart.x_range = Some((0.0, 1.0));
        chart
    }

    /// The expected calibration error: the mean over predictions of |accuracy - mean confidence| of their bin, i.e.
    /// the sum over bins of `count / total * |hits / count - confidence / count|` (0 with no prediction).
    pub fn ece(&self) -> f64 {
        let total = self.total();
        if total == 0 {
            return 0.0;
        }
        (0..self.count.len())
            .filter(|&b| self.count[b] > 0)
            .map(|b| (self.hits[b] as f64 - self.confidence[b]).abs() / total as f64)
            .sum()
    }
}

/// The scoring of the paper's authors' code, kept beside the strict metric: only windows whose future holds at least
/// two real actions are kept, and at each step the ended future (END padding) is a class like any other, so a step
/// past the sequence's end is right when the decoder predicts END there. Its per-step F1 is scikit-learn's micro F1
/// over the kept windows, which for one label per window is the fraction right; cross-validation pools the counts
/// over the test folds before dividing, as the authors' single scikit-learn call over all folds does.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PaperCounts {
    /// Windows kept (at least two real actions in the future).
    pub windows: u64,
    /// Per step: kept windows whose greedy decode is right at that step (END included).
    pub greedy_hits: Vec<u64>,
    /// The same for the most probable beam.
    pub beam_hits: Vec<u64>,
}

impl PaperCounts {
    /// Counts over `horizon` steps.
    pub fn new(horizon: usize) -> Self {
        PaperCounts { windows: 0, greedy_hits: vec![0; horizon], beam_hits: vec![0; horizon] }
    }

    /// Adds one window's targets (END = `end`) and two decodes; a window with fewer than two real targets is not
    /// kept.
    pub fn add(&mut self, targets: &[u16], end: u16, greedy: &[u8], beam: &[u8]) {
        if targets.iter().filter(|&&t| t < end).count() < 2 {
            return;
        }
        self.windows += 1;
        // A padded target is END: predicting END there is right, as the padding class is in the authors' scoring.
        for (s, &t) in targets.iter().enumerate() {
            let t = t.min(end);
            self.greedy_hits[s] += u64::from(greedy.get(s).map(|&a| u16::from(a).min(end)) == Some(t));
            self.beam_hits[s] += u64::from(beam.get(s).map(|&a| u16::from(a).min(end)) == Some(t));
        }
    }

    /// The sum of several folds' counts (all of the same horizon).
    pub fn pooled<'a>(parts: impl IntoIterator<Item = &'a PaperCounts>) -> PaperCounts {
        let mut out = PaperCounts::default();
        for p in parts {
            if out.greedy_hits.is_empty() {
                out = PaperCounts::new(p.greedy_hits.len());
            }
            out.windows += p.windows;
            for (a, b) in out.greedy_hits.iter_mut().zip(&p.greedy_hits) {
                *a += b;
            }
            for (a, b) in out.beam_hits.iter_mut().zip(&p.beam_hits) {
                *a += b;
            }
        }
        out
    }

    /// Per step, the greedy and the best-beam F1 under this protocol.
    pub fn f1(&self) -> (Vec<f64>, Vec<f64>) {
        let f = |h: &[u64]| h.iter().map(|&x| fraction(x, self.windows)).collect();
        (f(&self.greedy_hits), f(&self.beam_hits))
    }
}

/// One action's scores for one decoder, pooled over the steps of every window (END-padded steps excluded).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassMetrics {
    /// The action's name.
    pub label: String,
    /// Scored steps whose true action it is.
    pub support: u64,
    /// Scored steps where the decoder predicted it.
    pub predicted: u64,
    /// Right predictions over predictions (0 when it is never predicted).
    pub precision: f64,
    /// Right predictions over its support (0 when it never occurs).
    pub recall: f64,
    /// Harmonic mean of precision and recall, `2TP / (2TP + FP + FN)` (0 when it neither occurs nor is predicted).
    pub f1: f64,
}

/// The per-action view of an evaluation: for greedy decoding and for the most probable beam, each real action's
/// precision, recall and F1 and the confusion matrix, all pooled over the horizon's steps.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassReport {
    /// The model's actions in id order (END last when it has one): the columns of the confusion matrices; the
    /// real actions (all but END) are their rows.
    pub labels: Vec<String>,
    /// Greedy decoding, one entry per real action.
    pub greedy: Vec<ClassMetrics>,
    /// The most probable beam, one entry per real action.
    pub beam: Vec<ClassMetrics>,
    /// `greedy_confusion[truth][predicted]`: scored steps of greedy decoding.
    pub greedy_confusion: Vec<Vec<u64>>,
    /// The same for the most probable beam.
    pub beam_confusion: Vec<Vec<u64>>,
}

impl ClassReport {
    /// The report of two confusion matrices (`real` rows of `labels.len()` columns each).
    pub fn from_confusions(labels: Vec<String>, greedy: Vec<Vec<u64>>, beam: Vec<Vec<u64>>) -> ClassReport {
        let metrics = |m: &[Vec<u64>]| -> Vec<ClassMetrics> {
            (0..m.len())
                .map(|c| {
                    let tp = m[c].get(c).copied().unwrap_or(0);
                    let support: u64 = m[c].iter().sum();
                    let predicted: u64 = m.iter().map(|row| row.get(c).copied().unwrap_or(0)).sum();
                    let (fp, fn_) = (predicted - tp, support - tp);
                    ClassMetrics {
                        label: labels.get(c).cloned().unwrap_or_default(),
                        support,
                        predicted,
                        precision: fraction(tp, predicted),
                        recall: fraction(tp, support),
                        f1: fraction(2 * tp, 2 * tp + fp + fn_),
                    }
                })
                .collect()
        };
        ClassReport {
            greedy: metrics(&greedy),
            beam: metrics(&beam),
            labels,
            greedy_confusion: greedy,
            beam_confusion: beam,
        }
    }

    /// The sum of reports over the same actions (cross-validation pools its folds' counts, then scores them).
    pub fn pooled<'a>(reports: impl IntoIterator<Item = &'a ClassReport>) -> Option<ClassReport> {
        let mut it = reports.into_iter();
        let first = it.next()?;
        let (mut g, mut b) = (first.greedy_confusion.clone(), first.beam_confusion.clone());
        for r in it {
            if r.labels != first.labels {
                return None;
            }
            for (acc, add) in [(&mut g, &r.greedy_confusion), (&mut b, &r.beam_confusion)] {
                for (row, more) in acc.iter_mut().zip(add) {
                    for (x, y) in row.iter_mut().zip(more) {
                        *x += y;
                    }
                }
            }
        }
        Some(ClassReport::from_confusions(first.labels.clone(), g, b))
    }

    /// The per-action F1 of both decoders as a bar chart (`per-action-f1.svg` and `.png` when saved).
    pub fn chart(&self, title: &str) -> crate::plot::Chart {
        use crate::plot::{Chart, Series};
        let bars = |m: &[ClassMetrics]| m.iter().enumerate().map(|(i, c)| (i as f64, c.f1)).collect();
        Chart::bars(
            "per-action-f1",
            title,
            "true action",
            "F1, pooled over the steps",
            self.greedy.iter().map(|c| c.label.clone()).collect(),
            vec![Series::new("greedy", bars(&self.greedy)), Series::new("best beam", bars(&self.beam))],
        )
        .with_y_range(0.0, 1.0)
    }

    /// The per-action table and the greedy confusion matrix, as text.
    pub fn table(&self) -> String {
        let width = self.labels.iter().map(|l| l.chars().count()).max().unwrap_or(5).clamp(5, 24);
        let name = |l: &str| -> String {
            if l.chars().count() > width { l.chars().take(width - 1).chain(['~']).collect() } else { l.to_string() }
        };
        let lead = width + 2 + 7 + 2;
        let mut s = format!(
            "per action, pooled over the steps\n{:lead$}{:<24}  {}\n{:<width$}  {:>7}  {:>9}  {:>6}  {:>5}  {:>9}  {:>6}  {:>5}\n",
            "", "greedy", "best beam", "action", "support", "precision", "recall", "F1", "precision", "recall", "F1"
        );
        for (g, b) in self.greedy.iter().zip(&self.beam) {
            s += &format!(
                "{:<width$}  {:>7}  {:>9.3}  {:>6.3}  {:>5.3}  {:>9.3}  {:>6.3}  {:>5.3}
",
                name(&g.label),
                g.support,
                g.precision,
                g.recall,
                g.f1,
                b.precision,
                b.recall,
                b.f1
            );
        }
        s += &format!(
            "
confusion of greedy decoding (rows: true action, columns: predicted, numbered as the rows{})
",
            if self.labels.len() > self.greedy.len() { "; the last column is END" } else { "" }
        );
        let cell = self.greedy_confusion.iter().flatten().max().map_or(1, |m| m.to_string().len()).max(2);
        s += &format!("{:>3} {:<width$}", "", "");
        for c in 0..self.labels.len() {
            let head = if c < self.greedy.len() { c.to_string() } else { "END".to_string() };
            s += &format!(" {head:>cell$}");
        }
        s += "
";
        for (r, row) in self.greedy_confusion.iter().enumerate() {
            s += &format!("{r:>3} {:<width$}", name(&self.labels[r]));
            for x in row {
                s += &format!(" {x:>cell$}");
            }
            s += "
";
        }
        s
    }
}

/// `x` to `decimals` places, without the sign of a value that rounds to zero (`-0.000` reads as a loss that is not
/// there); `signed` writes `+` before a positive value.
pub fn fixed(x: f64, decimals: usize, signed: bool) -> String {
    let mut s = if signed { format!("{x:+.decimals$}") } else { format!("{x:.decimals$}") };
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s = if signed { format!("+{}", &s[1..]) } else { s[1..].to_string() };
    }
    s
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
    let real_actions = v - usize::from(end.is_some());
    let mut confusion = [vec![vec![0u64; v]; real_actions], vec![vec![0u64; v]; real_actions]];
    let mut mass = 0.0f64;
    let mut agree = 0usize;
    let mut paper = PaperCounts::new(horizon);
    let mut calibration = Calibration::default();
    let mut beam_calibration = Calibration::default();
    let end_id = end.map_or(u16::MAX, |e| e as u16);
    let mut ant = HostRunner::new(model)?;
    let streaming = model.dims().context == ContextMode::Streaming;
    for (k, w) in wins.items.iter().enumerate() {
        let seq = &ds.sequences[w.seq];
        ant.reset();
        let first = if streaming { 0 } else { w.last + 1 - window };
        for t in first..=w.last {
            ant.step(seq.frame(t, f))?;
        }
        let last_action = u8::try_from(seq.observed_labels()[w.last]).ok();
        let g = ant.predict(horizon, 1, last_action)?;
        let p = ant.predict(horizon, beams, last_action)?;
        mass += p.mass;
        if g.beams[0] == p.beams[0] {
            agree += 1;
        }
        let targets = &wins.targets[k * horizon..(k + 1) * horizon];
        // The next step's top label and its probability: one step of greedy decoding.
        let next = ant.predict(1, 1, last_action)?;
        let truth = if targets[0] == wins.end_action { end_id } else { targets[0] };
        calibration.add(next.probs[0], u16::from(next.beams[0][0]) == truth);
        let future: Vec<u16> = targets.iter().map(|&t| if t == wins.end_action { end_id } else { t }).collect();
        for (b, &prob) in p.beams.iter().zip(&p.probs) {
            beam_calibration.add(prob, b.iter().map(|&a| u16::from(a)).eq(future.iter().copied()));
        }
        paper.add(targets, end_id.min(wins.end_action), &g.beams[0], &p.beams[0]);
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
            for (m, b) in confusion.iter_mut().zip([&g.beams[0], &p.beams[0]]) {
                if let Some(row) = m.get_mut(truth) {
                    row[usize::from(b[s]).min(v - 1)] += 1;
                }
            }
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
    let mut labels: Vec<String> = ds.label_names.iter().take(real_actions).cloned().collect();
    if end.is_some() {
        labels.push(crate::meta::END_NAME.to_string());
    }
    let [greedy_confusion, beam_confusion] = confusion;
    Ok(Evaluation {
        classes: ClassReport::from_confusions(labels, greedy_confusion, beam_confusion),
        paper,
        next_step_calibration: calibration,
        beam_calibration,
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
    /// Per intention: precision, recall and F1 of the per-frame argmax over every frame.
    pub classes: Vec<ClassMetrics>,
    /// `confusion[truth][predicted]` over every frame (a frame with no argmax, all scores equal, is not counted).
    pub confusion: Vec<Vec<u64>>,
}

/// Streams every sequence of `seqs` through the intention model from a reset state and scores each frame.
pub fn evaluate_intention(model: &Model<'_>, ds: &Dataset, seqs: &[usize]) -> Result<IntentionEvaluation, EvalError> {
    evaluate_intention_core(CoreModel::F32(*model), ds, seqs)
}

/// The host's intention tracker on one backend, fed float frames.
struct TrackerOn<M: HostBackend> {
    tracker: Box<IntentionTrackerOf<M, HOST_WINDOW>>,
    buf: Vec<M::Frame>,
}

impl<M: HostBackend> TrackerOn<M> {
    fn new(model: M) -> Result<Self, CoreError> {
        Ok(TrackerOn { tracker: Box::new(IntentionTrackerOf::new(model)?), buf: Vec::new() })
    }

    /// Takes a frame and returns the most probable intention (lowest id on ties).
    fn step(&mut self, frame: &[f32]) -> Result<Option<usize>, CoreError> {
        let frame = self.tracker.encoder().model().frame(frame, &mut self.buf);
        self.tracker.step(frame)?;
        Ok(self.tracker.argmax())
    }
}

/// An intention tracker of either path, fed float frames.
enum Tracker<'m> {
    F32(TrackerOn<HostModel<'m>>),
    Fixed(TrackerOn<QModel<'m>>),
}

impl Tracker<'_> {
    fn reset(&mut self) {
        match self {
            Tracker::F32(t) => t.tracker.reset(),
            Tracker::Fixed(t) => t.tracker.reset(),
        }
    }

    fn step(&mut self, frame: &[f32]) -> Result<Option<usize>, CoreError> {
        match self {
            Tracker::F32(t) => t.step(frame),
            Tracker::Fixed(t) => t.step(frame),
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
    let mut tracker = match model {
        CoreModel::F32(m) => Tracker::F32(TrackerOn::new(predictor_core::host::host_model(m))?),
        CoreModel::Fixed(m) => Tracker::Fixed(TrackerOn::new(m)?),
    };
    let (mut right, mut frames, mut final_right) = (0usize, 0usize, 0usize);
    let v = usize::from(model.dims().vocab);
    let mut confusion = vec![vec![0u64; v]; v];
    let mut by_frame: Vec<(u64, u64)> = Vec::new();
    for &s in seqs {
        let seq = &ds.sequences[s];
        tracker.reset();
        let mut last_ok = false;
        for t in 0..seq.len() {
            let guess = tracker.step(seq.frame(t, f))?;
            let truth = usize::from(seq.labels[t]);
            if let (Some(g), Some(row)) = (guess, confusion.get_mut(truth)) {
                row[g.min(v - 1)] += 1;
            }
            let ok = guess == Some(truth);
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
        classes: ClassReport::from_confusions(ds.label_names.clone(), confusion.clone(), confusion.clone()).greedy,
        confusion,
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
mod calibration_tests {
    use super::*;

    #[test]
    fn the_calibration_error_is_the_count_weighted_gap_of_each_bin() {
        let mut c = Calibration::default();
        // Bin 14 ([14/15, 1]): confidences 0.95 and 1.0, one right: accuracy .5, mean confidence .975.
        c.add(0.95, true);
        c.add(1.0, false);
        // Bin 7 ([7/15, 8/15)): 0.5 twice, both right: accuracy 1, confidence .5.
        c.add(0.5, true);
        c.add(0.5, true);
        assert_eq!((c.count[14], c.count[7], c.total()), (2, 2, 4));
        // (2 |.5 - .975| + 2 |1 - .5|) / 4 = (.95 + 1) / 4.
        assert!((c.ece() - 0.4875).abs() < 1e-12, "{}", c.ece());
        // A perfectly calibrated bin adds nothing; pooling adds the counts.
        let mut d = Calibration::default();
        d.add(0.2, false);
        assert_eq!(d.ece(), 0.2);
        let p = Calibration::pooled([&c, &d]);
        assert_eq!(p.total(), 5);
        assert!((p.ece() - (0.95 + 1.0 + 0.2) / 5.0).abs() < 1e-12);
        // Out-of-range and NaN confidences land in the end bins, never out of bounds.
        d.add(f64::NAN, false);
        d.add(7.0, true);
        assert_eq!((d.count[0], d.count[14]), (1, 1));
        assert_eq!(Calibration::default().ece(), 0.0);
        // The reliability diagram's points: each non-empty bin's mean confidence and accuracy, in bin order.
        assert_eq!(c.reliability(), vec![(0.5, 1.0), (0.975, 0.5)]);
        let chart = Calibration::chart("r", "t", "x", &[("c", &c)]);
        assert_eq!(chart.series.len(), 2);
        assert_eq!(chart.series[0].points, vec![(0.0, 0.0), (1.0, 1.0)]);
        assert_eq!(chart.series[1].name, "c (ECE 0.487)");
        let [next, beams] = Calibration::charts("m", (&c, &d), Some((&d, &c)));
        assert_eq!((next.name.as_str(), beams.name.as_str()), ("reliability-next-step", "reliability-beams"));
        assert_eq!(next.series[2].points, d.reliability());
        assert_eq!(beams.series[2].points, c.reliability());
    }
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

    #[test]
    fn per_action_scores_from_a_hand_counted_confusion() {
        // Actions x, y and END; rows are the true real actions, columns the predictions.
        // x: 3 right, 1 called y, 1 called END; y: 2 right, 2 called x.
        let g = vec![vec![3, 1, 1], vec![2, 2, 0]];
        let b = vec![vec![5, 0, 0], vec![0, 4, 0]];
        let r = ClassReport::from_confusions(vec!["x".into(), "y".into(), "END".into()], g.clone(), b);
        let x = &r.greedy[0];
        assert_eq!((x.support, x.predicted), (5, 5));
        assert_eq!((x.precision, x.recall), (0.6, 0.6));
        assert!((x.f1 - 0.6).abs() < 1e-12);
        let y = &r.greedy[1];
        // TP 2, FP 1 (x called y), FN 2: P = 2/3, R = 1/2, F1 = 4/7.
        assert_eq!((y.support, y.predicted), (4, 3));
        assert!((y.precision - 2.0 / 3.0).abs() < 1e-12 && y.recall == 0.5);
        assert!((y.f1 - 4.0 / 7.0).abs() < 1e-12);
        assert!(r.beam.iter().all(|c| c.f1 == 1.0));
        // Pooling two folds adds the counts before scoring.
        let pooled = ClassReport::pooled([&r, &r]).unwrap();
        assert_eq!(pooled.greedy_confusion, vec![vec![6, 2, 2], vec![4, 4, 0]]);
        assert_eq!(pooled.greedy[1].f1, y.f1);
        let t = r.table();
        assert!(t.contains("confusion of greedy decoding") && t.contains("END"), "{t}");
        // An action never predicted has precision 0, not NaN.
        let never = ClassReport::from_confusions(vec!["x".into(), "y".into()], vec![vec![1, 0], vec![1, 0]], g);
        assert_eq!((never.greedy[1].precision, never.greedy[1].f1), (0.0, 0.0));
    }

    #[test]
    fn the_paper_protocol_keeps_two_real_actions_and_scores_end_as_a_class() {
        // Actions 0..3, END = 3; N = 3.
        let mut c = PaperCounts::new(3);
        // One real action ahead: not kept.
        c.add(&[1, 3, 3], 3, &[1, 3, 3], &[1, 3, 3]);
        assert_eq!(c.windows, 0);
        // Two real ahead, then END: greedy right at all three (END predicted at the end), beam wrong at step 2.
        c.add(&[1, 2, 3], 3, &[1, 2, 3], &[1, 0, 3]);
        // Three real: greedy wrong at step 3 (an early END), beam right throughout.
        c.add(&[0, 0, 2], 3, &[0, 0, 3], &[0, 0, 2]);
        assert_eq!(c.windows, 2);
        assert_eq!(c.greedy_hits, vec![2, 2, 1]);
        assert_eq!(c.beam_hits, vec![2, 1, 2]);
        let pooled = PaperCounts::pooled([&c, &c]);
        assert_eq!((pooled.windows, pooled.greedy_hits.clone()), (4, vec![4, 4, 2]));
        assert_eq!(pooled.f1().0, vec![1.0, 1.0, 0.5]);
    }

    #[test]
    fn no_negative_zero_in_print() {
        assert_eq!(fixed(-0.0004, 3, false), "0.000");
        assert_eq!(fixed(-0.0004, 3, true), "+0.000");
        assert_eq!(fixed(-0.0006, 3, true), "-0.001");
        assert_eq!(fixed(0.25, 2, true), "+0.25");
        assert_eq!(fixed(-0.0, 1, false), "0.0");
    }

    /// One sequence of 5 frames over two labels, and a W = 2 model for it with END (ids 0, 1, END = 2).
    fn tiny_set() -> (Dataset, Dims) {
        let ds = Dataset {
            name: "t".into(),
            step: crate::data::Step::frames(5.0),
            feature_names: vec!["a".into(), "b".into()],
            label_names: vec!["x".into(), "y".into()],
            sequences: vec![Sequence {
                id: "s".into(),
                group: None,
                features: vec![0.5; 10],
                labels: vec![0, 1, 1, 0, 1],
                observed: None,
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
        // The next step is 1 with probability p1 in every window, right at t = 1 and 3 of the three: one bin, whose
        // accuracy is 2/3 and mean confidence p1.
        let c = &e.next_step_calibration;
        assert_eq!((c.total(), c.hits.iter().sum::<u64>()), (3, 2));
        assert!((c.ece() - (p1 - 2.0 / 3.0)).abs() < 1e-5, "{} vs {}", c.ece(), p1 - 2.0 / 3.0);
        // The beams (1,1), (END,END), (1,0) in every window against the futures [1, 0], [0, 1], [1, END]: only
        // (1,0) of t = 1 comes true, 1 of the 9 beams.
        let b = &e.beam_calibration;
        assert_eq!((b.total(), b.hits.iter().sum::<u64>()), (9, 1));
        // (END,END) at p0 and (1,0) at p1 p0 both fall below 1/15, (1,1) at p1^2 in bin 12.
        let p10 = p1 * p0;
        assert_eq!((b.count[0], b.count[(p1 * p1 * 15.0) as usize]), (6, 3));
        let want = (3.0 * p1 * p1 + (1.0 - 3.0 * p0 - 3.0 * p10).abs()) / 9.0;
        assert!((b.ece() - want).abs() < 1e-5, "{} vs {want}", b.ece());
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
            step: crate::data::Step::frames(5.0),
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
