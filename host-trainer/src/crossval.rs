//! k-fold cross-validation of the anticipation model: train on k - 1 folds (validation split drawn from those),
//! evaluate on the held-out fold through predictor-core, and summarise mean and standard deviation over folds.
//!
//! Folds are formed by group (the subject) when every sequence has one, else by a seeded shuffle. Folds run in
//! parallel on up to `threads` threads; each fold's training is single-threaded and seeded by `seed + fold`, so the
//! results do not depend on the thread count.

use crate::baseline::{BaselineEval, evaluate_bigram};
use crate::calibrate::{TemperatureFit, TemperatureMode, resolve_temperature};
use crate::data::Dataset;
use crate::error::AppError;
use crate::eval::{
    Calibration, ClassReport, CoreModel, Evaluation, PaperCounts, evaluate_anticipation, evaluate_anticipation_core,
    fixed as num, mean_std,
};
use crate::export::OwnedModel;
use crate::quant::quantize;
use crate::recognize::{CROSS_FIT_FOLDS, ObservedLabels, Recognition, cross_fit, recognize};
use crate::train::{EpochStats, TrainConfig, count_windows, train_anticipation};
use predictor_core::Model;
use predictor_core::fixed::WeightKind;
use serde::Serialize;
use std::time::Instant;

/// What to cross-validate.
#[derive(Clone, Debug)]
pub struct CvConfig {
    /// Number of folds (4).
    pub folds: usize,
    /// Beam width K of the evaluation (11).
    pub beams: usize,
    /// Training configuration (horizon N and window W come from it).
    pub train: TrainConfig,
    /// Folds trained at once (2 on this machine's two cores); results do not depend on it.
    pub threads: usize,
    /// Fixed-point weight widths to evaluate beside the float model on the same folds (int16 and int8), each
    /// quantized from the fold's float model and calibrated on the fold's training sequences.
    pub fixed: Vec<WeightKind>,
    /// Which labels the test windows observe: the truth, or the recognizer's ([`crate::recognize`]).
    pub observed: ObservedLabels,
    /// The temperature each fold's model gets ([`crate::calibrate`]): with one, the fold is also evaluated without
    /// it, for the report's comparison.
    pub temperature: TemperatureMode,
}

impl Default for CvConfig {
    fn default() -> Self {
        CvConfig {
            folds: 4,
            beams: 11,
            train: TrainConfig::default(),
            threads: 2,
            fixed: vec![WeightKind::I16, WeightKind::I8],
            observed: ObservedLabels::Truth,
            temperature: TemperatureMode::None,
        }
    }
}

/// A fixed-point model's evaluation on one fold.
#[derive(Clone, Debug, Serialize)]
pub struct FixedFold {
    /// Weight width, `int8` or `int16`.
    pub weights: String,
    /// Blob bytes.
    pub blob_bytes: usize,
    /// The evaluation on the held-out fold.
    pub eval: Evaluation,
}

/// A fixed-point width summarised over folds.
#[derive(Clone, Debug, Serialize)]
pub struct FixedSummary {
    /// Weight width, `int8` or `int16`.
    pub weights: String,
    /// Blob bytes (the same on every fold).
    pub blob_bytes: usize,
    /// How many times smaller than the float blob.
    pub size_ratio: f64,
    /// Per step: greedy F1, best-beam F1 and oracle@K, and the float model's greedy F1 minus this one's, per fold.
    pub steps: Vec<FixedStep>,
    /// Beam probability mass.
    pub beam_mass: MeanStd,
}

/// One step of a fixed-point summary.
#[derive(Clone, Debug, Serialize)]
pub struct FixedStep {
    /// Step, 1-based.
    pub step: usize,
    /// Greedy micro F1.
    pub greedy: MeanStd,
    /// Best-beam micro F1.
    pub beam: MeanStd,
    /// Oracle@K.
    pub oracle: MeanStd,
    /// Float greedy F1 minus fixed-point greedy F1, over folds (positive: the fixed path is worse).
    pub greedy_drop: MeanStd,
    /// Float best-beam F1 minus fixed-point best-beam F1, over folds.
    pub beam_drop: MeanStd,
}

/// One fold's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct FoldResult {
    /// Fold index, 0-based.
    pub fold: usize,
    /// Groups held out (empty when folds are not by group).
    pub test_groups: Vec<String>,
    /// Number of test sequences.
    pub test_sequences: usize,
    /// Number of training windows (before the validation split).
    pub train_windows: usize,
    /// Epochs run.
    pub epochs: usize,
    /// The epoch whose parameters were kept.
    pub best_epoch: usize,
    /// Mean seconds per epoch.
    pub seconds_per_epoch: f64,
    /// The evaluation on the held-out fold.
    pub eval: Evaluation,
    /// Float blob bytes.
    pub blob_bytes: usize,
    /// The fixed-point models' evaluations on the same fold, in the order of [`CvConfig::fixed`].
    pub fixed: Vec<FixedFold>,
    /// The label-only bigram baseline fit on the fold's training sequences, on the same test windows.
    pub baseline: BaselineEval,
    /// How well the test windows' observed labels were recognized, when they were ([`ObservedLabels::Recognized`]
    /// and [`ObservedLabels::RecognizedInTraining`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recognition: Option<Recognition>,
    /// The temperature the fold's model got (1 without one).
    pub temperature: f32,
    /// Its fit on the training run's validation split (`--temperature fit`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature_fit: Option<TemperatureFit>,
    /// The float model's evaluation without the temperature, when it has one (summarised in the report).
    #[serde(skip)]
    pub untempered: Option<Evaluation>,
}

/// Mean and standard deviation over folds.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct MeanStd {
    /// Mean over folds.
    pub mean: f64,
    /// Sample standard deviation over folds.
    pub std: f64,
}

impl MeanStd {
    fn of(xs: &[f64]) -> Self {
        let (mean, std) = mean_std(xs);
        MeanStd { mean, std }
    }
}

/// One step of the summary table.
#[derive(Clone, Debug, Serialize)]
pub struct StepSummary {
    /// Step, 1-based.
    pub step: usize,
    /// Greedy micro F1.
    pub greedy: MeanStd,
    /// Best-beam micro F1.
    pub beam: MeanStd,
    /// Oracle@K.
    pub oracle: MeanStd,
    /// Micro F1 of the best beam in hindsight (the beam with the most right steps of each window).
    pub hindsight: MeanStd,
    /// Greedy macro F1.
    pub greedy_macro: MeanStd,
    /// Best-beam macro F1.
    pub beam_macro: MeanStd,
    /// Fraction of the scored steps whose greedy decode is END although the true action is real (an early end).
    pub greedy_end_rate: MeanStd,
}

/// The cross-validation report.
#[derive(Clone, Debug, Serialize)]
pub struct CvReport {
    /// Data set name.
    pub dataset: String,
    /// Number of folds.
    pub folds: usize,
    /// Beam width.
    pub beams: usize,
    /// Horizon.
    pub horizon: usize,
    /// Window.
    pub window: usize,
    /// Seed.
    pub seed: u64,
    /// Per-step summary.
    pub steps: Vec<StepSummary>,
    /// Beam probability mass.
    pub beam_mass: MeanStd,
    /// The fixed-point models beside the float one.
    pub fixed: Vec<FixedSummary>,
    /// Per action, pooled over the folds' test windows (counts summed, then scored).
    pub classes: Option<ClassReport>,
    /// The paper's protocol on the same windows, pooled over the test folds ([`crate::eval::PaperCounts`]).
    pub paper: PaperSummary,
    /// The label-only bigram baseline ([`crate::baseline`]) under both metrics.
    pub baseline: BaselineSummary,
    /// The next-step distribution's top-label calibration, pooled over the test folds.
    pub next_step_calibration: Calibration,
    /// Its expected calibration error ([`Calibration::ece`]).
    pub next_step_ece: f64,
    /// The K beams' probabilities against whether their whole futures came true, pooled over the test folds.
    pub beam_calibration: Calibration,
    /// Its expected calibration error.
    pub beam_ece: f64,
    /// The temperature the folds' models got and what it changed, when they got one (the figures above are with
    /// it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<TemperatureSummary>,
    /// Sequences too short for the window (at most W frames): they give no window to train or test on.
    pub short_sequences: Vec<String>,
    /// Per-fold results.
    pub per_fold: Vec<FoldResult>,
    /// Wall-clock seconds of the whole cross-validation.
    pub seconds: f64,
}

/// The paper's protocol, pooled over the test folds.
#[derive(Clone, Debug, Serialize)]
pub struct PaperSummary {
    /// Windows kept over all folds (at least two real actions in their future).
    pub windows: u64,
    /// Per step: greedy F1 (END a class, pooled windows).
    pub greedy: Vec<f64>,
    /// Per step: best-beam F1.
    pub beam: Vec<f64>,
}

impl PaperSummary {
    fn of(counts: &PaperCounts) -> Self {
        let (greedy, beam) = counts.f1();
        PaperSummary { windows: counts.windows, greedy, beam }
    }
}

/// The folds' temperatures, and the float model's figures without them on the same windows.
#[derive(Clone, Debug, Serialize)]
pub struct TemperatureSummary {
    /// Where the temperatures come from: `given`, `validation split` or `cross-fit`.
    pub source: String,
    /// Each fold's temperature.
    pub per_fold: Vec<f32>,
    /// Their mean and standard deviation.
    pub temperature: MeanStd,
    /// Held-out negative log-likelihood per decoder step at T = 1 and at the fitted T, over folds (fitted only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation_nll: Option<[MeanStd; 2]>,
    /// Without the temperature: the next-step calibration, pooled over the test folds.
    pub untempered_next_step_calibration: Calibration,
    /// Its calibration error.
    pub untempered_next_step_ece: f64,
    /// Without the temperature: the beams' calibration.
    pub untempered_beam_calibration: Calibration,
    /// Without the temperature: the beams' calibration error.
    pub untempered_beam_ece: f64,
    /// Without the temperature: per step, the best beam's strict micro F1 over folds (greedy does not change, up to
    /// ties that the scaling's rounding makes).
    pub untempered_beam: Vec<MeanStd>,
    /// Without the temperature: the paper's protocol.
    pub untempered_paper: PaperSummary,
    /// Without the temperature: the beams' probability mass.
    pub untempered_beam_mass: MeanStd,
}

impl TemperatureSummary {
    /// The lines under the report's table: the temperatures, and each figure it changed with and without it.
    fn table(&self, r: &CvReport) -> String {
        let c = |m: MeanStd| format!("{} ± {}", num(m.mean, 3, false), num(m.std, 3, false));
        let mut s = format!("temperature: {} over the folds", c(self.temperature));
        if let Some([before, after]) = self.validation_nll {
            let on = if self.source == "cross-fit" {
                "out-of-subject predictions of models trained on the other parts of each training fold"
            } else {
                "the validation splits"
            };
            s += &format!(", fitted on {on} (NLL per decoder step {} at T = 1, {} fitted)", c(before), c(after));
        }
        s += &format!(
            "
  without -> with it: next-step calibration error {} -> {}, beam calibration error {} -> {}, beam \
             mass {} -> {}
  best beam F1 per step without it: {}
",
            num(self.untempered_next_step_ece, 3, false),
            num(r.next_step_ece, 3, false),
            num(self.untempered_beam_ece, 3, false),
            num(r.beam_ece, 3, false),
            c(self.untempered_beam_mass),
            c(r.beam_mass),
            self.untempered_beam.iter().map(|&m| num(m.mean, 3, false)).collect::<Vec<_>>().join(" ")
        );
        s
    }
}

/// The bigram baseline over the folds.
#[derive(Clone, Debug, Serialize)]
pub struct BaselineSummary {
    /// Per step: the strict micro F1 (END targets excluded), mean and std over folds.
    pub f1: Vec<MeanStd>,
    /// Per step: F1 under the paper's protocol, pooled over the test folds.
    pub paper: Vec<f64>,
}

/// Runs one fold: train on every sequence not in `test`, evaluate on `test`.
fn run_fold(
    ds: &Dataset,
    fold: usize,
    test: &[usize],
    cfg: &CvConfig,
    progress: &(dyn Fn(usize, &EpochStats) + Sync),
) -> Result<FoldResult, AppError> {
    let train: Vec<usize> = (0..ds.sequences.len()).filter(|i| !test.contains(i)).collect();
    let mut tcfg = cfg.train.clone();
    tcfg.seed = cfg.train.seed.wrapping_add(fold as u64);
    // The training windows observe the truth, or (in training too) a cross-fitted recognizer's labels.
    let fitted = match cfg.observed {
        ObservedLabels::RecognizedInTraining => Some(cross_fit(ds, &train, CROSS_FIT_FOLDS, &tcfg)?.0),
        ObservedLabels::Truth | ObservedLabels::Recognized => None,
    };
    let taught = fitted.as_ref().unwrap_or(ds);
    let trained = train_anticipation(taught, &train, &tcfg, &mut |s| progress(fold, s))?;
    let mut owned = OwnedModel { dims: trained.dims, params: trained.params, meta: Default::default() };
    // The untempered model borrows the weights while the temperature goes into the metadata beside them.
    let plain = Model::new(owned.dims, &owned.params)
        .map_err(|e| AppError::Capacity(format!("trained model beyond capacity: {e}")))?;
    let (temperature, temperature_fit) =
        resolve_temperature(cfg.temperature, &plain, taught, &train, &tcfg, &format!("fold {fold}"))?;
    owned.meta.temperature = temperature;
    let model = owned.model().map_err(|e| AppError::Capacity(format!("trained model beyond capacity: {e}")))?;
    // The test windows observe the truth or the labels of a recognizer trained on the whole training fold.
    let (recognized, recognition) = match cfg.observed {
        ObservedLabels::Truth => (None, None),
        ObservedLabels::Recognized | ObservedLabels::RecognizedInTraining => {
            let (d, r) = recognize(taught, &train, test, &tcfg)?;
            (Some(d), Some(r))
        }
    };
    let seen = recognized.as_ref().unwrap_or(ds);
    let eval = evaluate_anticipation(&model, seen, test, cfg.beams, cfg.train.horizon)?;
    let untempered = match owned.meta.temperature {
        Some(_) => Some(evaluate_anticipation(&plain, seen, test, cfg.beams, cfg.train.horizon)?),
        None => None,
    };
    let blob_bytes = owned.to_blob()?.len();
    let mut fixed = Vec::with_capacity(cfg.fixed.len());
    for &kind in &cfg.fixed {
        let q = quantize(&owned, taught, &train, kind)?;
        let qm = q.model().map_err(|e| AppError::Capacity(format!("quantized model does not load: {e}")))?;
        let eval = evaluate_anticipation_core(CoreModel::Fixed(qm), seen, test, cfg.beams, cfg.train.horizon)?;
        fixed.push(FixedFold { weights: kind.name().to_string(), blob_bytes: q.blob.len(), eval });
    }
    let mut groups: Vec<String> = test.iter().filter_map(|&i| ds.sequences[i].group.clone()).collect();
    groups.sort();
    groups.dedup();
    let secs: f64 = trained.history.iter().map(|h| h.seconds).sum();
    let baseline = evaluate_bigram(seen, &train, test, cfg.train.window, cfg.train.horizon);
    Ok(FoldResult {
        baseline,
        fold,
        test_groups: groups,
        test_sequences: test.len(),
        train_windows: count_windows(ds, &train, cfg.train.window),
        epochs: trained.history.len(),
        best_epoch: trained.best_epoch,
        seconds_per_epoch: secs / trained.history.len().max(1) as f64,
        eval,
        blob_bytes,
        fixed,
        recognition,
        temperature: model.temperature(),
        temperature_fit,
        untempered,
    })
}

/// Cross-validates the anticipation model on `ds`. `progress(fold, epoch)` is called after every epoch of every fold
/// (from worker threads).
pub fn cross_validate(
    ds: &Dataset,
    cfg: &CvConfig,
    progress: &(dyn Fn(usize, &EpochStats) + Sync),
) -> Result<CvReport, AppError> {
    ds.validate()?;
    let start = Instant::now();
    let folds = ds.folds(cfg.folds, cfg.train.seed)?;
    let threads = cfg.threads.clamp(1, folds.len().max(1));
    let mut results: Vec<Option<Result<FoldResult, AppError>>> = (0..folds.len()).map(|_| None).collect();
    // Folds are dealt to threads round-robin; each result lands in its fold's slot, so order never depends on timing.
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let folds = &folds;
                scope.spawn(move || {
                    (t..folds.len())
                        .step_by(threads)
                        .map(|f| (f, run_fold(ds, f, &folds[f], cfg, progress)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            match h.join() {
                Ok(done) => {
                    for (f, r) in done {
                        results[f] = Some(r);
                    }
                }
                Err(_) => {
                    // A panic in a worker is a bug; report it as an error rather than aborting the report.
                }
            }
        }
    });
    let mut per_fold = Vec::with_capacity(results.len());
    for (f, r) in results.into_iter().enumerate() {
        match r {
            Some(r) => per_fold.push(r?),
            None => return Err(AppError::Internal(format!("fold {f} did not finish (its worker thread failed)"))),
        }
    }
    let horizon = cfg.train.horizon;
    let col = |f: &dyn Fn(&FoldResult) -> f64| MeanStd::of(&per_fold.iter().map(f).collect::<Vec<_>>());
    let steps = (0..horizon)
        .map(|s| StepSummary {
            step: s + 1,
            greedy: col(&|r| r.eval.steps[s].greedy_f1),
            beam: col(&|r| r.eval.steps[s].beam_f1),
            oracle: col(&|r| r.eval.steps[s].oracle_f1),
            hindsight: col(&|r| r.eval.steps[s].hindsight_f1),
            greedy_macro: col(&|r| r.eval.steps[s].greedy_macro_f1),
            beam_macro: col(&|r| r.eval.steps[s].beam_macro_f1),
            greedy_end_rate: col(&|r| r.eval.steps[s].greedy_end_rate),
        })
        .collect();
    let fixed = cfg
        .fixed
        .iter()
        .enumerate()
        .map(|(i, &kind)| {
            fn fx(r: &FoldResult, i: usize) -> &Evaluation {
                &r.fixed[i].eval
            }
            let blob_bytes = per_fold.first().map_or(0, |r| r.fixed[i].blob_bytes);
            let float_bytes = per_fold.first().map_or(0, |r| r.blob_bytes);
            FixedSummary {
                weights: kind.name().to_string(),
                blob_bytes,
                size_ratio: float_bytes as f64 / blob_bytes.max(1) as f64,
                steps: (0..horizon)
                    .map(|s| FixedStep {
                        step: s + 1,
                        greedy: col(&|r| fx(r, i).steps[s].greedy_f1),
                        beam: col(&|r| fx(r, i).steps[s].beam_f1),
                        oracle: col(&|r| fx(r, i).steps[s].oracle_f1),
                        greedy_drop: col(&|r| r.eval.steps[s].greedy_f1 - fx(r, i).steps[s].greedy_f1),
                        beam_drop: col(&|r| r.eval.steps[s].beam_f1 - fx(r, i).steps[s].beam_f1),
                    })
                    .collect(),
                beam_mass: col(&|r| fx(r, i).beam_mass),
            }
        })
        .collect();
    let calibration = Calibration::pooled(per_fold.iter().map(|r| &r.eval.next_step_calibration));
    let beam_calibration = Calibration::pooled(per_fold.iter().map(|r| &r.eval.beam_calibration));
    let untempered: Vec<&Evaluation> = per_fold.iter().filter_map(|r| r.untempered.as_ref()).collect();
    let temperature = (!untempered.is_empty() && untempered.len() == per_fold.len()).then(|| {
        let over = |f: &dyn Fn(&Evaluation) -> f64| MeanStd::of(&untempered.iter().map(|e| f(e)).collect::<Vec<_>>());
        let fits: Vec<TemperatureFit> = per_fold.iter().filter_map(|r| r.temperature_fit).collect();
        let per_fold_t: Vec<f32> = per_fold.iter().map(|r| r.temperature).collect();
        let next = Calibration::pooled(untempered.iter().map(|e| &e.next_step_calibration));
        let beams = Calibration::pooled(untempered.iter().map(|e| &e.beam_calibration));
        TemperatureSummary {
            source: match cfg.temperature {
                TemperatureMode::Fit => "validation split",
                TemperatureMode::CrossFit => "cross-fit",
                TemperatureMode::None | TemperatureMode::Fixed(_) => "given",
            }
            .to_string(),
            temperature: MeanStd::of(&per_fold_t.iter().map(|&t| f64::from(t)).collect::<Vec<_>>()),
            per_fold: per_fold_t,
            validation_nll: (fits.len() == per_fold.len()).then(|| {
                let nll = |f: &dyn Fn(&TemperatureFit) -> f64| MeanStd::of(&fits.iter().map(f).collect::<Vec<_>>());
                [nll(&|f| f.nll_before), nll(&|f| f.nll_after)]
            }),
            untempered_next_step_ece: next.ece(),
            untempered_next_step_calibration: next,
            untempered_beam_ece: beams.ece(),
            untempered_beam_calibration: beams,
            untempered_beam: (0..horizon).map(|s| over(&|e| e.steps[s].beam_f1)).collect(),
            untempered_paper: PaperSummary::of(&PaperCounts::pooled(untempered.iter().map(|e| &e.paper))),
            untempered_beam_mass: over(&|e| e.beam_mass),
        }
    });
    Ok(CvReport {
        dataset: ds.name.clone(),
        folds: per_fold.len(),
        beams: cfg.beams,
        horizon,
        window: cfg.train.window,
        seed: cfg.train.seed,
        steps,
        beam_mass: col(&|r| r.eval.beam_mass),
        fixed,
        classes: ClassReport::pooled(per_fold.iter().map(|r| &r.eval.classes)),
        paper: PaperSummary::of(&PaperCounts::pooled(per_fold.iter().map(|r| &r.eval.paper))),
        baseline: BaselineSummary {
            f1: (0..horizon).map(|s| col(&|r| r.baseline.f1[s])).collect(),
            paper: PaperCounts::pooled(per_fold.iter().map(|r| &r.baseline.paper)).f1().0,
        },
        short_sequences: crate::train::windowless_sequences(ds, cfg.train.window),
        temperature,
        next_step_ece: calibration.ece(),
        beam_ece: beam_calibration.ece(),
        beam_calibration,
        next_step_calibration: calibration,
        per_fold,
        seconds: start.elapsed().as_secs_f64(),
    })
}

impl CvReport {
    /// The reliability diagrams of the next-step distribution and the beams, pooled over the test folds (beside
    /// the same models without their temperature, when they have one).
    pub fn reliability_charts(&self) -> [crate::plot::Chart; 2] {
        let of = format!(
            "{}-fold cross-validation on {} (N = {}, K = {})",
            self.folds, self.dataset, self.horizon, self.beams
        );
        let without =
            self.temperature.as_ref().map(|t| (&t.untempered_next_step_calibration, &t.untempered_beam_calibration));
        Calibration::charts(&of, (&self.next_step_calibration, &self.beam_calibration), without)
    }

    /// The human-readable table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{}-fold cross-validation on {} (W = {}, N = {}, K = {}, seed {})\n\n",
            self.folds, self.dataset, self.window, self.horizon, self.beams, self.seed
        );
        s += &format!(
            "{:>4}  {:>15}  {:>15}  {:>15}  {:>15}  {:>15}  {:>15}\n",
            "step",
            "greedy F1",
            "best beam F1",
            format!("oracle@{}", self.beams),
            "hindsight beam",
            "greedy macro F1",
            "END rate"
        );
        let c = |m: MeanStd| format!("{} ± {}", num(m.mean, 3, false), num(m.std, 3, false));
        for st in &self.steps {
            s += &format!(
                "{:>4}  {:>15}  {:>15}  {:>15}  {:>15}  {:>15}  {:>15}\n",
                st.step,
                c(st.greedy),
                c(st.beam),
                c(st.oracle),
                c(st.hindsight),
                c(st.greedy_macro),
                c(st.greedy_end_rate)
            );
        }
        s += &format!("\nprobability mass of the {} beams: {}\n", self.beams, c(self.beam_mass));
        s += &format!(
            "next-step calibration error (top label, {} bins, {} windows pooled over the folds): {}\n",
            crate::eval::CALIBRATION_BINS,
            self.next_step_calibration.total(),
            num(self.next_step_ece, 3, false)
        );
        s += &format!(
            "beam calibration error (each beam's probability against its whole future coming true, {} beams): {}\n",
            self.beam_calibration.total(),
            num(self.beam_ece, 3, false)
        );
        if let Some(t) = &self.temperature {
            s += &t.table(self);
        }
        let recognized: Vec<Recognition> = self.per_fold.iter().filter_map(|r| r.recognition.clone()).collect();
        if !recognized.is_empty() {
            s += &format!("{}\n", crate::recognize::summary(&recognized));
        }
        s += &legend(self.beams, self.folds);
        s += &format!(
            "\nthe paper's protocol (windows with at least two real actions ahead, END a class, {} windows pooled over \
             the test folds) and the label-only bigram baseline\n{:>4}  {:>12}  {:>12}  {:>15}  {:>14}\n",
            self.paper.windows, "step", "paper greedy", "paper beam", "bigram F1", "bigram paper"
        );
        for i in 0..self.horizon {
            // No kept window: no figure, rather than a 0 that reads as a score.
            let at = |v: &[f64]| match v.get(i) {
                Some(x) if self.paper.windows > 0 => num(*x, 3, false),
                _ => "-".to_string(),
            };
            s += &format!(
                "{:>4}  {:>12}  {:>12}  {:>15}  {:>14}\n",
                i + 1,
                at(&self.paper.greedy),
                at(&self.paper.beam),
                self.baseline.f1.get(i).map_or_else(|| "-".to_string(), |m| c(*m)),
                at(&self.baseline.paper)
            );
        }
        if let Some(classes) = &self.classes {
            s += "\n";
            s += &classes.table();
        }
        for fx in &self.fixed {
            s += &format!(
                "\nfixed point, {} weights ({} bytes, {:.2}x smaller than f32): F1 and drop against f32 on the same folds\n",
                fx.weights, fx.blob_bytes, fx.size_ratio
            );
            s += &format!(
                "{:>4}  {:>15}  {:>15}  {:>15}  {:>15}\n",
                "step", "greedy F1", "greedy drop", "best beam F1", "best beam drop"
            );
            for st in &fx.steps {
                let d = |m: MeanStd| format!("{} ± {}", num(m.mean, 3, true), num(m.std, 3, false));
                s += &format!(
                    "{:>4}  {:>15}  {:>15}  {:>15}  {:>15}\n",
                    st.step,
                    c(st.greedy),
                    d(st.greedy_drop),
                    c(st.beam),
                    d(st.beam_drop)
                );
            }
            s += &format!("probability mass of the beams: {}\n", c(fx.beam_mass));
        }
        s += "\n";
        for f in &self.per_fold {
            s += &format!(
                "fold {}: test {} ({} sequences, {} windows), {} training windows, {} epochs (best {}), {:.1} ms/epoch\n",
                f.fold,
                if f.test_groups.is_empty() { "-".to_string() } else { f.test_groups.join(",") },
                f.test_sequences,
                f.eval.windows,
                f.train_windows,
                f.epochs,
                f.best_epoch,
                f.seconds_per_epoch * 1e3
            );
        }
        if !self.short_sequences.is_empty() {
            s += &format!(
                "{} sequences have at most W = {} steps and give no window: {}\n",
                self.short_sequences.len(),
                self.window,
                crate::meta::ellipsis(&self.short_sequences, 8)
            );
        }
        s += &format!("total {:.1} s\n", self.seconds);
        s
    }
}

/// What the columns of the cross-validation table mean (printed under it).
pub fn legend(beams: usize, folds: usize) -> String {
    format!(
        "  mean ± sample std over the {folds} folds; a step is scored on the windows whose true action there is\n\
         \x20 a real one (not the END that pads a future past the sequence's end)\n\
         \x20 greedy F1: micro F1 (= accuracy) of the most probable action, decoded one step at a time\n\
         \x20 best beam F1: micro F1 of the most probable of the K = {beams} beams\n\
         \x20 oracle@{beams}: the fraction of windows whose true action at the step is in one of the {beams} beams\n\
         \x20 hindsight beam: micro F1 of the one beam per window with the most right steps (the best a choice\n\
         \x20 of one beam could do)\n\
         \x20 greedy macro F1: the mean of the per-action F1 over the actions that occur\n\
         \x20 END rate: the fraction of scored steps where greedy decoding ends the sequence too early\n\
         \x20 probability mass: the mean total probability of the {beams} beams (1 when they hold every future)\n"
    )
}
