//! The intention-recognition experiments: accuracy against observed time, and feature importance by the wrapper
//! method with the anticipation lead of one feature subset over another.

use super::{Cell, Experiment, Setup, Table, describe, mean_std, par_try, param};
use crate::data::Dataset;
use crate::data::synth::{ActicipateLikeConfig, TrialTruth, acticipate_like_with_truth};
use crate::error::AppError;
use crate::eval::HOST_WINDOW;
use crate::plot::{Chart, LegendAt, Series};
use crate::train::{TrainConfig, train_intention};
use predictor_core::{IntentionTracker, Model};

/// What the intention model did on one test trial.
#[derive(Clone, Debug)]
struct TrialRun {
    /// Index of the sequence in the data set.
    seq: usize,
    /// Frames x actions: the distribution after each observed frame.
    probs: Vec<f32>,
    /// Whether the argmax after each frame is the trial's label.
    correct: Vec<bool>,
}

/// Trains the intention model on every sequence outside `test` (seed `cfg.seed`) and runs it, through
/// predictor-core, over each test sequence from a reset state.
/// Its epochs are reported to `setup`'s progress as the training `name`.
fn run_fold(
    ds: &Dataset,
    test: &[usize],
    cfg: &TrainConfig,
    setup: &Setup,
    name: &str,
) -> Result<Vec<TrialRun>, AppError> {
    let train: Vec<usize> = (0..ds.sequences.len()).filter(|i| !test.contains(i)).collect();
    let trained = train_intention(ds, &train, cfg, &mut |s| setup.epoch(name, cfg, s))?;
    let model = Model::new(trained.dims, &trained.params)
        .map_err(|e| AppError::Capacity(format!("the intention model does not fit the controller: {e}")))?;
    let mut tracker = Box::new(IntentionTracker::<'_, HOST_WINDOW>::new(model).map_err(crate::eval::EvalError::Core)?);
    let f = ds.num_features();
    let mut runs = Vec::with_capacity(test.len());
    for &s in test {
        let seq = &ds.sequences[s];
        tracker.reset();
        let mut probs = Vec::with_capacity(seq.len() * ds.label_names.len());
        let mut correct = Vec::with_capacity(seq.len());
        for t in 0..seq.len() {
            let p = tracker.step(seq.frame(t, f)).map_err(crate::eval::EvalError::Core)?;
            correct.push(predictor_core::host::argmax(p) == Some(usize::from(seq.labels[t])));
            probs.extend_from_slice(p);
        }
        runs.push(TrialRun { seq: s, probs, correct });
    }
    Ok(runs)
}

/// Accuracy after `t + 1` observed frames for `t < frames`, over the given runs (each at least `frames` long).
fn accuracy_curve(runs: &[TrialRun], frames: usize) -> Vec<f64> {
    (0..frames)
        .map(|t| {
            let ok = runs.iter().filter(|r| r.correct.get(t).copied().unwrap_or(false)).count();
            ok as f64 / runs.len().max(1) as f64
        })
        .collect()
}

/// The decision frame of a trial: the first frame from which the argmax is correct at every later frame (0-based),
/// or `None` when it is wrong after the last frame. This is the definition of "reaches the correct decision" the
/// anticipation lead is measured with.
pub fn decision_frame(correct: &[bool]) -> Option<usize> {
    if !correct.last().copied().unwrap_or(false) {
        return None;
    }
    let wrong = correct.iter().rposition(|&c| !c);
    Some(wrong.map_or(0, |w| w + 1))
}

/// Milliseconds after `n` observed frames at `rate_hz`.
fn ms(n: f64, rate_hz: f32) -> f64 {
    n * 1000.0 / f64::from(rate_hz)
}

/// The frame rate of data the intention experiments read: they report time in ms, which segments do not have.
fn frame_rate(ds: &Dataset) -> Result<f32, AppError> {
    ds.step.rate_hz().ok_or_else(|| {
        AppError::Input(format!(
            "{}: the intention experiments measure time in ms and need frame data with a rate, not segments",
            ds.name
        ))
    })
}

/// The `q`-quantile (0..=1) of ascending `sorted` values, linearly interpolated between order statistics (the
/// usual "type 7" definition: the median of an even count is the mean of the middle two); None when empty.
fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = last as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(last);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// Length of the shortest sequence: the accuracy curves stop there so every point averages the same trials.
fn common_frames(ds: &Dataset) -> usize {
    ds.sequences.iter().map(|s| s.len()).min().unwrap_or(0)
}

/// Parameters of [`intention_over_time`].
#[derive(Clone, Debug, Default)]
pub struct IntentionOverTimeParams {
    /// The sequence whose per-frame distribution is shown (default: the first test sequence of fold 0).
    pub trial: Option<String>,
    /// The intention model's training budget, replacing the setup's batch, learning rate, epochs and patience.
    pub budget: IntentionBudget,
}

/// Default early-stopping patience of the intention experiments: off (the run goes to the maximum epochs and keeps
/// the best-validation parameters). The intention model's validation loss first rises for a few tens of epochs
/// while the model learns the subjects' rest poses, before the reach direction is learnt; with a patience of 20 a
/// fold can stop there at chance accuracy.
pub const INTENTION_PATIENCE: usize = 0;

/// Default mini-batch of the intention experiments, in sequences: a data set of about a hundred long trials gives
/// few optimiser steps per epoch with the anticipation model's 32; 4 gives eight times as many.
pub const INTENTION_BATCH: usize = 4;

/// Default Adam learning rate of the intention experiments.
pub const INTENTION_LR: f32 = 3e-3;

/// Default number of epochs of the intention experiments. With [`INTENTION_BATCH`] and [`INTENTION_LR`] the
/// models on the built-in ACTICIPATE-like data reach the validation loss that batch 8 at the learning rate 1e-3
/// reaches after 1600 epochs, and the decision times stop moving. A shorter budget is not neutral for the wrapper
/// method: the model given several feature groups, and the body-only model, converge more slowly than the
/// gaze-only model, so an under-trained comparison measures how fast each subset is learnt rather than when its
/// information arrives (the README's "The anticipation lead" gives the measurements).
pub const INTENTION_EPOCHS: usize = 400;

/// How the intention experiments train: these replace the [`Setup`]'s batch, learning rate, maximum epochs and
/// early-stopping patience; every other knob is the setup's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntentionBudget {
    /// Mini-batch size in sequences ([`INTENTION_BATCH`]).
    pub batch: usize,
    /// Adam learning rate ([`INTENTION_LR`]).
    pub lr: f32,
    /// Maximum (and, with patience 0, exact) number of epochs ([`INTENTION_EPOCHS`]).
    pub epochs: usize,
    /// Early-stopping patience in epochs, 0 for off ([`INTENTION_PATIENCE`]).
    pub patience: usize,
}

impl Default for IntentionBudget {
    fn default() -> Self {
        IntentionBudget {
            batch: INTENTION_BATCH,
            lr: INTENTION_LR,
            epochs: INTENTION_EPOCHS,
            patience: INTENTION_PATIENCE,
        }
    }
}

impl IntentionBudget {
    /// The training configuration of fold `fold`: the setup's, with this budget and the seed `seed + fold`.
    fn config(&self, setup: &Setup, fold: usize) -> TrainConfig {
        TrainConfig {
            seed: setup.train.seed + fold as u64,
            batch: self.batch,
            lr: self.lr,
            max_epochs: self.epochs,
            patience: self.patience,
            ..setup.train.clone()
        }
    }

    /// The setup's parameter records without those of the anticipation model and those this budget replaces,
    /// followed by the budget's.
    fn params(&self, setup: &Setup) -> Vec<super::Param> {
        let mut parameters = setup.params();
        parameters.retain(|p| {
            !matches!(
                p.name.as_str(),
                "window W" | "horizon N" | "batch" | "learning rate" | "max epochs" | "early-stopping patience"
            )
        });
        parameters.push(param("batch (sequences)", self.batch));
        parameters.push(param("learning rate", self.lr));
        parameters.push(param("max epochs", self.epochs));
        parameters.push(param("early-stopping patience", self.patience));
        parameters
    }
}

/// Experiment 1: the intention model's per-frame distribution over the actions for one trial, and its mean accuracy
/// against the number of observed frames (and ms) over the test folds.
pub fn intention_over_time(
    ds: &Dataset,
    setup: &Setup,
    params: &IntentionOverTimeParams,
) -> Result<Experiment, AppError> {
    ds.validate()?;
    let rate = frame_rate(ds)?;
    let folds = ds.folds(setup.folds, setup.train.seed)?;
    let jobs: Vec<(usize, &Vec<usize>)> = folds.iter().enumerate().collect();
    let runs = par_try(&jobs, setup.threads, &|&(k, test)| {
        run_fold(ds, test, &params.budget.config(setup, k), setup, &format!("fold {k}"))
    })?;
    let frames = common_frames(ds);
    let curves: Vec<Vec<f64>> = runs.iter().map(|r| accuracy_curve(r, frames)).collect();
    let v = ds.label_names.len();
    let chance = 1.0 / v as f64;
    let mut acc = Table::new(
        "accuracy-over-time",
        "Mean accuracy of the intention model against observed time (test folds)",
        &["observed frames", "time (ms)", "accuracy mean", "accuracy std over folds"],
    );
    let (mut means, mut stds) = (Vec::new(), Vec::new());
    for t in 0..frames {
        let at: Vec<f64> = curves.iter().map(|c| c[t]).collect();
        let (m, s) = mean_std(&at);
        means.push(m);
        stds.push(s);
        acc.push(vec![Cell::from(t + 1), Cell::from(ms((t + 1) as f64, rate)), Cell::from(m), Cell::from(s)]);
    }
    // The trial shown: by id, else the first test trial of fold 0.
    let all: Vec<&TrialRun> = runs.iter().flatten().collect();
    let shown = match &params.trial {
        Some(id) => all
            .iter()
            .find(|r| ds.sequences[r.seq].id == *id)
            .ok_or_else(|| AppError::Usage(format!("no sequence `{id}` in {}", ds.name)))?,
        None => all.first().ok_or_else(|| AppError::Usage("no test trial".into()))?,
    };
    let seq = &ds.sequences[shown.seq];
    let truth = &ds.label_names[usize::from(seq.labels[0])];
    let mut cols: Vec<String> = vec!["observed frames".into(), "time (ms)".into(), "label".into()];
    cols.extend(ds.label_names.iter().map(|n| format!("p({n})")));
    let col_refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut dist = Table::new(
        "trial-distribution",
        &format!("Per-frame distribution over the actions during {} (true action: {truth})", seq.id),
        &col_refs,
    );
    for t in 0..seq.len() {
        let mut row = vec![
            Cell::from(t + 1),
            Cell::from(ms((t + 1) as f64, rate)),
            Cell::from(ds.label_names[usize::from(seq.labels[t])].as_str()),
        ];
        row.extend(shown.probs[t * v..(t + 1) * v].iter().map(|&p| Cell::from(f64::from(p))));
        dist.push(row);
    }
    let time: Vec<f64> = (0..frames).map(|t| ms((t + 1) as f64, rate)).collect();
    let acc_chart = Chart::line(
        "accuracy-over-time",
        "Intention recognition: accuracy against observed time",
        "time since the trial start (ms)",
        "accuracy (fraction of test trials)",
        vec![Series::with_band(
            format!("mean over {} folds (± std)", folds.len()),
            time.iter().copied().zip(means.iter().copied()).collect(),
            stds.clone(),
        )],
    )
    .with_y_range(0.0, 1.02)
    .with_reference(format!("chance (1/{v})"), chance);
    let dist_chart = Chart::line(
        "trial-distribution",
        format!("Action probabilities during {} (true action: {truth})", seq.id),
        "time since the trial start (ms)",
        "probability",
        (0..v)
            .map(|a| {
                Series::new(
                    ds.label_names[a].clone(),
                    (0..seq.len()).map(|t| (ms((t + 1) as f64, rate), f64::from(shown.probs[t * v + a]))).collect(),
                )
            })
            .collect(),
    )
    .with_y_range(0.0, 1.02)
    .with_legend(LegendAt::MiddleRight);
    let at_frac = |f: f64| {
        let t = ((frames as f64 * f) as usize).clamp(1, frames.max(1)) - 1;
        format!("{:.3} after {:.0} ms", means.get(t).copied().unwrap_or(0.0), ms((t + 1) as f64, rate))
    };
    let mut findings = vec![format!(
        "mean accuracy {}, {}, {}, {} (chance {chance:.3})",
        at_frac(0.0),
        at_frac(0.25),
        at_frac(0.5),
        at_frac(1.0)
    )];
    if let Some(t) = means.iter().position(|&m| m >= 0.9) {
        findings.push(format!("the mean accuracy first reaches 0.9 after {:.0} ms ({} frames)", time[t], t + 1));
    }
    let mut parameters = params.budget.params(setup);
    parameters.push(param("curve length (shortest sequence, frames)", frames));
    parameters.push(param("trial shown", &seq.id));
    Ok(Experiment {
        id: "intention-over-time".into(),
        title: "Intention over time".into(),
        paper: "action probability temporal evolution".into(),
        method: format!(
            "{} folds by subject: for each, the intention model (embedding, LSTM over the whole trial, softmax after \
             every frame) is trained on the other folds and run through predictor-core over each test trial from a \
             reset state. Accuracy after n observed frames is the share of test trials whose argmax is the true \
             action; the curve is the mean over folds (band: standard deviation over folds), cut at the shortest \
             trial so every point averages the same trials.",
            folds.len()
        ),
        data: describe(ds),
        parameters,
        findings,
        tables: vec![acc, dist],
        charts: vec![acc_chart, dist_chart],
    })
}

/// Parameters of [`feature_importance`].
#[derive(Clone, Debug)]
pub struct FeatureImportanceParams {
    /// Data seeds of the built-in ACTICIPATE-like generator (ignored for a loaded data set).
    pub data_seeds: Vec<u64>,
    /// The generator's configuration besides the seed.
    pub generator: ActicipateLikeConfig,
    /// The intention model's training budget, replacing the setup's batch, learning rate, epochs and patience.
    pub budget: IntentionBudget,
}

impl Default for FeatureImportanceParams {
    fn default() -> Self {
        FeatureImportanceParams {
            data_seeds: vec![0, 1, 2],
            generator: ActicipateLikeConfig::default(),
            budget: IntentionBudget::default(),
        }
    }
}

/// Decision-time statistics of one subset on one fold.
#[derive(Clone, Debug, PartialEq)]
pub struct DecisionStats {
    /// Decision frame of each test trial (None: wrong at the end).
    pub frames: Vec<Option<usize>>,
}

/// The feature-group subsets of the wrapper method: every non-empty subset when there are at most 4 groups, else
/// each group alone, every group but one, and all of them. Ordered by size, then by group order.
fn subsets(groups: &[String]) -> Vec<Vec<String>> {
    let g = groups.len();
    let mut out: Vec<Vec<String>> = if g <= 4 {
        (1u32..(1 << g)).map(|m| (0..g).filter(|i| m & (1 << i) != 0).map(|i| groups[i].clone()).collect()).collect()
    } else {
        let mut v: Vec<Vec<String>> = groups.iter().map(|x| vec![x.clone()]).collect();
        for skip in 0..g {
            v.push(groups.iter().enumerate().filter(|&(i, _)| i != skip).map(|(_, x)| x.clone()).collect());
        }
        v.push(groups.to_vec());
        v
    };
    out.sort_by_key(|s| s.len());
    out
}

/// The (A, B) subset pairs whose lead is measured: every pair when there are at most 7 subsets (3 groups), A the
/// later in [`subsets`] order (so A has the gaze when one of them has); else the full set over each set without one
/// group.
fn lead_pairs(subs: &[Vec<String>]) -> Vec<(usize, usize)> {
    let n = subs.len();
    if n <= 7 {
        (0..n).flat_map(|b| (b + 1..n).map(move |a| (a, b))).collect()
    } else {
        let full = n - 1;
        (0..full).filter(|&k| subs[k].len() + 1 == subs[full].len()).map(|k| (full, k)).collect()
    }
}

/// A subset's display name: its groups without the trailing `_`, joined by `+` (`joint_`, `gaze_` -> `joint+gaze`).
fn subset_name(s: &[String]) -> String {
    s.iter().map(|g| g.trim_end_matches('_')).collect::<Vec<_>>().join("+")
}

/// The frame of a trial that a decision time is measured from (the trial start or a planted onset).
type Onset = fn(&TrialTruth) -> usize;

/// One data set the experiment runs on, with the planted truth when it is generated.
struct Source {
    seed: Option<u64>,
    ds: Dataset,
    truth: Option<Vec<TrialTruth>>,
}

/// Experiment 2: feature importance by the wrapper method. The intention model is trained on each feature-group
/// subset (same folds and seeds), its accuracy against time is compared, and the anticipation lead of the full set
/// over the full set without each group is measured: per test trial, the decision frame (see [`decision_frame`]) of
/// the smaller subset minus that of the full set, averaged over the trials both decide, per fold. With the built-in
/// ACTICIPATE-like data (`ds = None`) it runs on every data seed and reports the planted gaze lead beside it.
pub fn feature_importance(
    ds: Option<&Dataset>,
    setup: &Setup,
    params: &FeatureImportanceParams,
) -> Result<Experiment, AppError> {
    let sources: Vec<Source> = match ds {
        Some(d) => vec![Source { seed: None, ds: d.clone(), truth: None }],
        None => params
            .data_seeds
            .iter()
            .map(|&seed| {
                let (d, t) = acticipate_like_with_truth(&ActicipateLikeConfig { seed, ..params.generator.clone() });
                Source { seed: Some(seed), ds: d, truth: Some(t) }
            })
            .collect(),
    };
    let first = sources.first().ok_or_else(|| AppError::Usage("no data seed given".into()))?;
    first.ds.validate()?;
    let groups = first.ds.feature_groups();
    if groups.len() < 2 {
        return Err(AppError::Usage(format!(
            "the wrapper method needs at least two feature groups; {} has only [{}]",
            first.ds.name,
            groups.join(", ")
        )));
    }
    let subs = subsets(&groups);
    let names: Vec<String> = subs.iter().map(|s| subset_name(s)).collect();
    // Every (source, subset) data set and its folds (folds by subject are the same for every subset).
    let mut views: Vec<Vec<Dataset>> = Vec::new();
    let mut folds: Vec<Vec<Vec<usize>>> = Vec::new();
    for src in &sources {
        src.ds.validate()?;
        frame_rate(&src.ds)?;
        views.push(subs.iter().map(|s| src.ds.select_features(s)).collect::<Result<_, _>>()?);
        folds.push(src.ds.folds(setup.folds, setup.train.seed)?);
    }
    let mut jobs = Vec::new();
    for (si, f) in folds.iter().enumerate() {
        for k in 0..subs.len() {
            for fold in 0..f.len() {
                jobs.push((si, k, fold));
            }
        }
    }
    let runs = par_try(&jobs, setup.threads, &|&(si, k, fold)| {
        let name = if sources.len() > 1 {
            format!("data {si} subset {k} fold {fold}")
        } else {
            format!("subset {k} fold {fold}")
        };
        run_fold(&views[si][k], &folds[si][fold], &params.budget.config(setup, fold), setup, &name)
    })?;
    let run_of = |si: usize, k: usize, fold: usize| {
        let i = jobs.iter().position(|&j| j == (si, k, fold)).unwrap_or(0);
        &runs[i]
    };
    let rate = frame_rate(&first.ds)?;
    let frames = sources.iter().map(|s| common_frames(&s.ds)).min().unwrap_or(0);

    // Accuracy against time per subset: mean and std over every (seed, fold) curve.
    let mut cols = vec!["observed frames".to_string(), "time (ms)".to_string()];
    for n in &names {
        cols.push(format!("{n} accuracy"));
        cols.push(format!("{n} std"));
    }
    let col_refs: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut acc = Table::new("accuracy-by-subset", "Accuracy against observed time per feature subset", &col_refs);
    let mut curves: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for k in 0..subs.len() {
        let per: Vec<Vec<f64>> = (0..sources.len())
            .flat_map(|si| (0..folds[si].len()).map(move |f| (si, f)))
            .map(|(si, f)| accuracy_curve(run_of(si, k, f), frames))
            .collect();
        let (m, s): (Vec<f64>, Vec<f64>) =
            (0..frames).map(|t| mean_std(&per.iter().map(|c| c[t]).collect::<Vec<_>>())).unzip();
        curves.push((m, s));
    }
    for t in 0..frames {
        let mut row = vec![Cell::from(t + 1), Cell::from(ms((t + 1) as f64, rate))];
        for (m, s) in &curves {
            row.push(Cell::from(m[t]));
            row.push(Cell::from(s[t]));
        }
        acc.push(row);
    }

    // Decision times per subset.
    let mut decisions = Table::new(
        "decision-times",
        "Decision time per feature subset (first frame after which the argmax stays correct)",
        &[
            "subset",
            "trials",
            "decided",
            "mean decision (ms from trial start)",
            "mean decision (ms after hand onset)",
            "final accuracy",
        ],
    );
    for (k, name) in names.iter().enumerate() {
        let (mut n, mut dec, mut sum, mut sum_rel, mut rel_n, mut fin) = (0usize, 0usize, 0.0, 0.0, 0usize, 0usize);
        for (si, src) in sources.iter().enumerate() {
            for f in 0..folds[si].len() {
                for r in run_of(si, k, f) {
                    n += 1;
                    fin += usize::from(r.correct.last().copied().unwrap_or(false));
                    if let Some(d) = decision_frame(&r.correct) {
                        dec += 1;
                        sum += d as f64;
                        if let Some(tr) = src.truth.as_ref().and_then(|t| t.get(r.seq)) {
                            sum_rel += d as f64 - tr.hand_onset as f64;
                            rel_n += 1;
                        }
                    }
                }
            }
        }
        decisions.push(vec![
            Cell::from(name.clone()),
            Cell::from(n),
            Cell::from(dec),
            Cell::from(if dec > 0 { Some(ms(sum / dec as f64, rate)) } else { None }),
            Cell::from(if rel_n > 0 { Some(ms(sum_rel / rel_n as f64, rate)) } else { None }),
            Cell::from(fin as f64 / n.max(1) as f64),
        ]);
    }

    // How the decision times are distributed per subset: from the trial start, and on generated data from each
    // planted onset (the decision of a subset with the gaze after the gaze onset, and of one without it after the
    // hand onset, is how long its model takes to read the cue it has first).
    let mut distribution = Table::new(
        "decision-distribution",
        "Distribution of the decision times per feature subset, over every test trial it decides (seeds and folds \
         pooled)",
        &[
            "subset",
            "measured from",
            "decided",
            "mean (ms)",
            "std (ms)",
            "p10 (ms)",
            "p25 (ms)",
            "median (ms)",
            "p75 (ms)",
            "p90 (ms)",
        ],
    );
    let references: [(&str, Onset); 3] =
        [("trial start", |_| 0), ("gaze onset", |t| t.gaze_onset), ("hand onset", |t| t.hand_onset)];
    for (k, name) in names.iter().enumerate() {
        for (reference, onset) in references {
            let mut times: Vec<f64> = Vec::new();
            for (si, src) in sources.iter().enumerate() {
                for f in 0..folds[si].len() {
                    for r in run_of(si, k, f) {
                        let Some(d) = decision_frame(&r.correct) else { continue };
                        let zero = match &src.truth {
                            Some(t) => t.get(r.seq).map(onset),
                            None if reference == "trial start" => Some(0),
                            None => None,
                        };
                        if let Some(z) = zero {
                            times.push(ms(d as f64 - z as f64, rate));
                        }
                    }
                }
            }
            if times.is_empty() {
                continue;
            }
            times.sort_by(f64::total_cmp);
            let (m, sd) = mean_std(&times);
            let mut row = vec![
                Cell::from(name.clone()),
                Cell::from(reference),
                Cell::from(times.len()),
                Cell::from(m),
                Cell::from(sd),
            ];
            row.extend([0.1, 0.25, 0.5, 0.75, 0.9].iter().map(|&q| Cell::from(quantile(&times, q))));
            distribution.push(row);
        }
    }

    // Leads of subset A over subset B, per (seed, fold).
    let mut lead_rows = Table::new(
        "lead-per-fold",
        "Anticipation lead of subset A over subset B, per data seed and fold",
        &["subset A", "subset B", "data seed", "fold", "trials decided by both", "lead (frames)", "lead (ms)"],
    );
    let mut summary = Table::new(
        "lead",
        "Anticipation lead of subset A over subset B: planted against measured",
        &[
            "subset A",
            "subset B",
            "measured lead (ms)",
            "std over folds (ms)",
            "std over data seeds (ms)",
            "planted lead (ms)",
            "measured - planted (ms)",
            "trials decided by both",
            "median per-trial lead (ms)",
        ],
    );
    // The generator plants a lead of the gaze over the body: a subset with the gaze group leads one without it.
    let planted_gaze = first
        .truth
        .as_ref()
        .map(|t| ms(t.iter().map(|x| (x.hand_onset - x.gaze_onset) as f64).sum::<f64>() / t.len().max(1) as f64, rate));
    let has_gaze = |k: usize| subs[k].iter().any(|g| g == "gaze_");
    let mut findings = Vec::new();
    for (ka, kb) in lead_pairs(&subs) {
        let (mut fold_leads, mut seed_means, mut trial_leads) = (Vec::new(), Vec::new(), Vec::new());
        for (si, src) in sources.iter().enumerate() {
            let mut this_seed = Vec::new();
            for f in 0..folds[si].len() {
                let (a, b) = (run_of(si, ka, f), run_of(si, kb, f));
                let diffs: Vec<f64> = a
                    .iter()
                    .zip(b)
                    .filter_map(|(ra, rb)| {
                        Some(decision_frame(&rb.correct)? as f64 - decision_frame(&ra.correct)? as f64)
                    })
                    .collect();
                let lead = if diffs.is_empty() { None } else { Some(diffs.iter().sum::<f64>() / diffs.len() as f64) };
                trial_leads.extend(diffs.iter().map(|&d| ms(d, rate)));
                lead_rows.push(vec![
                    Cell::from(names[ka].clone()),
                    Cell::from(names[kb].clone()),
                    src.seed.map_or(Cell::Empty, |s| Cell::from(s as f64)),
                    Cell::from(f),
                    Cell::from(diffs.len()),
                    Cell::from(lead),
                    Cell::from(lead.map(|l| ms(l, rate))),
                ]);
                if let Some(l) = lead {
                    this_seed.push(ms(l, rate));
                }
            }
            fold_leads.extend_from_slice(&this_seed);
            if !this_seed.is_empty() {
                seed_means.push(mean_std(&this_seed).0);
            }
        }
        let (m, s_fold) = mean_std(&fold_leads);
        let s_seed = if seed_means.len() > 1 { Some(mean_std(&seed_means).1) } else { None };
        let planted = planted_gaze.map(|p| match (has_gaze(ka), has_gaze(kb)) {
            (true, false) => p,
            (false, true) => -p,
            _ => 0.0,
        });
        summary.push(vec![
            Cell::from(names[ka].clone()),
            Cell::from(names[kb].clone()),
            Cell::from(m),
            Cell::from(s_fold),
            Cell::from(s_seed),
            Cell::from(planted),
            Cell::from(planted.map(|p| m - p)),
            Cell::from(trial_leads.len()),
            Cell::from({
                trial_leads.sort_by(f64::total_cmp);
                quantile(&trial_leads, 0.5)
            }),
        ]);
        let num = |x: f64| crate::eval::fixed(x, 1, false);
        let planted_txt = planted.map(|p| format!("; planted {} ms", num(p))).unwrap_or_default();
        findings.push(format!(
            "{} reaches the correct decision {} ms earlier than {} (std {} ms over {} folds{}{planted_txt})",
            names[ka],
            num(m),
            names[kb],
            num(s_fold),
            fold_leads.len(),
            s_seed.map(|s| format!(", {} ms over {} data seeds", num(s), seed_means.len())).unwrap_or_default()
        ));
    }

    let time: Vec<f64> = (0..frames).map(|t| ms((t + 1) as f64, rate)).collect();
    let v = first.ds.label_names.len();
    let chart = Chart::line(
        "accuracy-by-subset",
        "Wrapper method: intention accuracy per feature subset",
        "time since the trial start (ms)",
        "accuracy (fraction of test trials)",
        curves
            .iter()
            .zip(&names)
            .map(|((m, s), n)| {
                Series::with_band(n.clone(), time.iter().copied().zip(m.iter().copied()).collect(), s.clone())
            })
            .collect(),
    )
    .with_y_range(0.0, 1.02)
    .with_reference(format!("chance (1/{v})"), 1.0 / v as f64);
    let lead_chart = {
        let cats: Vec<String> =
            summary.rows.iter().map(|r| format!("{} over {}", r[0].display(), r[1].display())).collect();
        let measured = summary.column("measured lead (ms)").unwrap_or_default();
        let spread = summary.column("std over folds (ms)").unwrap_or_default();
        let mut series = vec![Series::with_band(
            "measured (± std over folds)",
            measured.iter().enumerate().map(|(i, &m)| (i as f64, m)).collect(),
            spread,
        )];
        let planted: Vec<(f64, f64)> =
            summary.rows.iter().enumerate().filter_map(|(i, r)| Some((i as f64, r[5].num()?))).collect();
        if !planted.is_empty() {
            series.push(Series::new("planted", planted));
        }
        Chart::bars(
            "lead",
            "Anticipation lead of subset A over subset B",
            "subset A over subset B",
            "lead (ms)",
            cats,
            series,
        )
        .with_legend(LegendAt::UpperRight)
    };
    let data = match ds {
        Some(d) => describe(d),
        None => format!(
            "built-in ACTICIPATE-like data, seeds {:?}: {}",
            params.data_seeds,
            describe(&first.ds).split_once(": ").map_or(String::new(), |x| x.1.to_string())
        ),
    };
    let mut parameters = params.budget.params(setup);
    parameters.push(param("subsets", names.join(", ")));
    if ds.is_none() {
        parameters.push(param("data seeds", format!("{:?}", params.data_seeds)));
        parameters.push(param("planted gaze lead (frames)", params.generator.gaze_lead_frames));
        parameters.push(param("gaze noise (rad)", params.generator.gaze_noise));
        parameters.push(param("joint noise (m, rad)", params.generator.joint_noise));
    }
    Ok(Experiment {
        id: "feature-importance".into(),
        title: "Feature importance (wrapper method) and anticipation lead".into(),
        paper: "gaze and pose accuracy; the 92 ms gaze lead".into(),
        method: format!(
            "The intention model is trained on each feature-group subset ({}) with the same {} folds by subject and \
             the same training seeds, and run through predictor-core over every test trial. A trial's decision frame \
             is the first frame after which the argmax stays correct to the end (trials wrong at the end are not \
             decided). The lead of subset A over subset B on a fold is the mean, over the test trials both decide, \
             of B's decision frame minus A's, in ms, averaged over folds{}; the median of the per-trial differences \
             (folds and seeds pooled) is given beside it. The planted lead is the generator's gaze onset before the \
             hand onset, for a subset with the gaze group over one without it (0 when both or neither have it). The \
             decision-time distribution gives each subset's decisions from the trial start and, on generated data, \
             from each planted onset.",
            names.join(", "),
            setup.folds,
            if ds.is_none() { " and data seeds" } else { "" }
        ),
        data,
        parameters,
        findings,
        tables: vec![summary, lead_rows, decisions, distribution, acc],
        charts: vec![chart, lead_chart],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decision_frame_is_the_start_of_the_final_correct_run() {
        assert_eq!(decision_frame(&[false, true, false, true, true]), Some(3));
        assert_eq!(decision_frame(&[true, true]), Some(0));
        assert_eq!(decision_frame(&[true, false]), None);
        assert_eq!(decision_frame(&[]), None);
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 4.0, 8.0];
        assert_eq!(quantile(&v, 0.0), Some(1.0));
        assert_eq!(quantile(&v, 1.0), Some(8.0));
        // Median of an even count: the mean of the middle two.
        assert_eq!(quantile(&v, 0.5), Some(3.0));
        // h = 3 * 0.25 = 0.75: three quarters of the way from 1 to 2.
        assert_eq!(quantile(&v, 0.25), Some(1.75));
        assert_eq!(quantile(&[5.0], 0.9), Some(5.0));
        assert_eq!(quantile(&[], 0.5), None);
    }

    #[test]
    fn subsets_cover_every_combination_smallest_first() {
        let g: Vec<String> = ["joint_", "gaze_"].iter().map(|s| s.to_string()).collect();
        let s = subsets(&g);
        assert_eq!(s.iter().map(|x| subset_name(x)).collect::<Vec<_>>(), ["joint", "gaze", "joint+gaze"]);
        let five: Vec<String> = (0..5).map(|i| format!("g{i}_")).collect();
        // 5 singles + 5 leave-one-out + all.
        assert_eq!(subsets(&five).len(), 11);
        assert_eq!(subsets(&five).last().map(Vec::len), Some(5));
    }
}
