//! The anticipation-model experiments: F1 against the training prediction length, beam probability mass,
//! validation loss against context size, and greedy against beam against exhaustive decoding.

use super::{Cell, Experiment, Setup, Table, describe, mean_std, par_try, param};
use crate::crossval::{CvConfig, cross_validate};
use crate::data::Dataset;
use crate::error::AppError;
use crate::eval::{EvalError, HOST_BEAMS, HOST_HORIZON, HostAnticipator};
use crate::plot::{Chart, LegendAt, Series};
use crate::train::{TrainConfig, Trainer, Windows, train_anticipation, validation_loss};
use predictor_core::{ContextMode, Model, ModelKind};

/// Sequences outside `test`.
fn complement(ds: &Dataset, test: &[usize]) -> Vec<usize> {
    (0..ds.sequences.len()).filter(|i| !test.contains(i)).collect()
}

/// The model's window W (1 for a streaming model, whose state then starts at the window's last frame).
fn window_of(model: &Model<'_>) -> usize {
    match model.dims().context {
        ContextMode::Window(w) => usize::from(w),
        ContextMode::Streaming => 1,
    }
}

/// Feeds window `w`'s frames into a reset anticipator.
fn observe(
    ant: &mut HostAnticipator<'_>,
    ds: &Dataset,
    w: crate::train::WindowRef,
    window: usize,
) -> Result<(), EvalError> {
    ant.reset();
    let seq = &ds.sequences[w.seq];
    for t in (w.last + 1 - window)..=w.last {
        ant.step(seq.frame(t, ds.num_features()))?;
    }
    Ok(())
}

/// Parameters of [`prediction_length`].
#[derive(Clone, Debug)]
pub struct PredictionLengthParams {
    /// Training prediction lengths N ({1, 2, 4, 6, 8}).
    pub horizons: Vec<usize>,
    /// Beam width K of the evaluation (11).
    pub beams: usize,
}

impl Default for PredictionLengthParams {
    fn default() -> Self {
        PredictionLengthParams { horizons: vec![1, 2, 4, 6, 8], beams: 11 }
    }
}

/// Experiment 3: per-step F1 against the training prediction length N: for each N, the cross-validation of a model
/// trained to predict N steps (and evaluated over those N steps).
pub fn prediction_length(ds: &Dataset, setup: &Setup, params: &PredictionLengthParams) -> Result<Experiment, AppError> {
    if params.horizons.is_empty() || params.horizons.iter().any(|&n| n == 0 || n > HOST_HORIZON) {
        return Err(AppError::Usage(format!("horizons must be in 1..={HOST_HORIZON}, not {:?}", params.horizons)));
    }
    let mut table = Table::new(
        "f1-by-step",
        "Per-step micro F1 against the training prediction length N (mean and std over folds)",
        &["training N", "step", "greedy F1", "greedy F1 std", "best-beam F1", "best-beam F1 std", "oracle F1"],
    );
    let mut series = Vec::new();
    let mut findings = Vec::new();
    for &n in &params.horizons {
        let cv = CvConfig {
            folds: setup.folds,
            beams: params.beams,
            train: TrainConfig { horizon: n, ..setup.train.clone() },
            threads: setup.threads,
            // The float model only: this experiment is about the prediction length.
            fixed: Vec::new(),
            observed: Default::default(),
            temperature: crate::calibrate::TemperatureMode::None,
        };
        let report = cross_validate(ds, &cv, &|f, s| setup.epoch(&format!("N={n} fold {f}"), &cv.train, s))?;
        for s in &report.steps {
            table.push(vec![
                Cell::from(n),
                Cell::from(s.step),
                Cell::from(s.greedy.mean),
                Cell::from(s.greedy.std),
                Cell::from(s.beam.mean),
                Cell::from(s.beam.std),
                Cell::from(s.oracle.mean),
            ]);
        }
        let pts: Vec<(f64, f64)> = report.steps.iter().map(|s| (s.step as f64, s.greedy.mean)).collect();
        let band: Vec<f64> = report.steps.iter().map(|s| s.greedy.std).collect();
        if let Some(first) = report.steps.first() {
            findings.push(format!(
                "N = {n}: greedy F1 {:.3} at step 1{}",
                first.greedy.mean,
                report
                    .steps
                    .last()
                    .filter(|_| n > 1)
                    .map(|l| format!(", {:.3} at step {n}", l.greedy.mean))
                    .unwrap_or_default()
            ));
        }
        series.push(Series::with_band(format!("trained with N = {n}"), pts, band));
    }
    let chart = Chart::line(
        "f1-by-step",
        "Per-step F1 against the training prediction length",
        "prediction step (actions ahead)",
        "greedy micro F1",
        series,
    )
    .with_y_range(0.0, 1.02);
    let mut parameters = setup.params();
    parameters.retain(|p| p.name != "horizon N");
    parameters.push(param("training N", format!("{:?}", params.horizons)));
    parameters.push(param("beams K", params.beams));
    Ok(Experiment {
        id: "prediction-length".into(),
        title: "Accuracy as a function of the prediction length".into(),
        paper: "accuracy as a function of prediction length".into(),
        method: format!(
            "For each training prediction length N, {}-fold cross-validation (by subject) of the anticipation model \
             trained to predict N actions; each fold's model is evaluated through predictor-core on the held-out \
             windows over its N steps. Micro F1 at a step (the accuracy of single-label predictions) counts the \
             windows whose true action there is real, not END.",
            setup.folds
        ),
        data: describe(ds),
        parameters,
        findings,
        tables: vec![table],
        charts: vec![chart],
    })
}

/// Parameters of [`beam_mass`].
#[derive(Clone, Debug)]
pub struct BeamMassParams {
    /// Beam widths K (1, 2, 3, 4, 6, 8, 11, 16, 24, 32).
    pub beams: Vec<usize>,
    /// Horizons N (1, 2, 4, 6, 8); the models are trained with the largest.
    pub horizons: Vec<usize>,
}

impl Default for BeamMassParams {
    fn default() -> Self {
        BeamMassParams { beams: vec![1, 2, 3, 4, 6, 8, 11, 16, 24, 32], horizons: vec![1, 2, 4, 6, 8] }
    }
}

/// Experiment 4: the total probability of the K beams against K and the horizon N, averaged over the held-out
/// windows of each fold.
pub fn beam_mass(ds: &Dataset, setup: &Setup, params: &BeamMassParams) -> Result<Experiment, AppError> {
    if params.beams.is_empty() || params.beams.iter().any(|&k| k == 0 || k > HOST_BEAMS) {
        return Err(AppError::Usage(format!("beam widths must be in 1..={HOST_BEAMS}, not {:?}", params.beams)));
    }
    if params.horizons.is_empty() || params.horizons.iter().any(|&n| n == 0 || n > HOST_HORIZON) {
        return Err(AppError::Usage(format!("horizons must be in 1..={HOST_HORIZON}, not {:?}", params.horizons)));
    }
    ds.validate()?;
    let train_n = params.horizons.iter().copied().max().unwrap_or(1);
    let folds = ds.folds(setup.folds, setup.train.seed)?;
    let jobs: Vec<(usize, &Vec<usize>)> = folds.iter().enumerate().collect();
    // Per fold: mass[(n index, k index)] averaged over windows.
    let per_fold = par_try(&jobs, setup.threads, &|&(f, test)| {
        let cfg = TrainConfig { seed: setup.train.seed + f as u64, horizon: train_n, ..setup.train.clone() };
        let trained =
            train_anticipation(ds, &complement(ds, test), &cfg, &mut |s| setup.epoch(&format!("fold {f}"), &cfg, s))?;
        let model = Model::new(trained.dims, &trained.params)
            .map_err(|e| AppError::Capacity(format!("the anticipation model does not fit the controller: {e}")))?;
        let window = window_of(&model);
        let wins = Windows::build(ds, test, window, 1);
        if wins.is_empty() {
            return Err(EvalError::Empty.into());
        }
        let mut ant = Box::new(HostAnticipator::new(predictor_core::host::host_model(model)).map_err(EvalError::Core)?);
        let mut sums = vec![0.0f64; params.horizons.len() * params.beams.len()];
        for w in &wins.items {
            observe(&mut ant, ds, *w, window)?;
            let last = u8::try_from(ds.sequences[w.seq].observed_labels()[w.last]).ok();
            for (i, &n) in params.horizons.iter().enumerate() {
                for (j, &k) in params.beams.iter().enumerate() {
                    let p = ant.predict(n, k, last).map_err(EvalError::Core)?;
                    sums[i * params.beams.len() + j] += f64::from(p.mass);
                }
            }
        }
        Ok(sums.iter().map(|s| s / wins.len() as f64).collect::<Vec<f64>>())
    })?;
    let mut table = Table::new(
        "beam-mass",
        "Total probability of the K beams (mean over held-out windows; mean and std over folds)",
        &["horizon N", "beams K", "mass", "mass std"],
    );
    let mut series = Vec::new();
    let nk = params.beams.len();
    for (i, &n) in params.horizons.iter().enumerate() {
        let mut pts = Vec::new();
        let mut band = Vec::new();
        for (j, &k) in params.beams.iter().enumerate() {
            let (m, s) = mean_std(&per_fold.iter().map(|f| f[i * nk + j]).collect::<Vec<_>>());
            table.push(vec![Cell::from(n), Cell::from(k), Cell::from(m), Cell::from(s)]);
            pts.push((k as f64, m));
            band.push(s);
        }
        series.push(Series::with_band(format!("N = {n}"), pts, band));
    }
    let mass_at = |n: usize, k: usize| {
        table
            .rows
            .iter()
            .find(|r| r[0].num() == Some(n as f64) && r[1].num() == Some(k as f64))
            .and_then(|r| r[2].num())
    };
    let mut findings = Vec::new();
    for &n in &params.horizons {
        let kmin = params.beams.iter().copied().min().unwrap_or(1);
        let kmax = params.beams.iter().copied().max().unwrap_or(1);
        if let (Some(a), Some(b)) = (mass_at(n, kmin), mass_at(n, kmax)) {
            findings.push(format!("N = {n}: mass {a:.3} with K = {kmin}, {b:.3} with K = {kmax}"));
        }
    }
    let chart = Chart::line(
        "beam-mass",
        "Beam cumulative probability",
        "number of beams K",
        "total probability of the K beams",
        series,
    )
    .with_y_range(0.0, 1.02);
    let mut parameters = setup.params();
    parameters.retain(|p| p.name != "horizon N");
    parameters.push(param("training N", train_n));
    parameters.push(param("beams K", format!("{:?}", params.beams)));
    parameters.push(param("decoding horizons N", format!("{:?}", params.horizons)));
    Ok(Experiment {
        id: "beam-mass".into(),
        title: "Beam cumulative probability".into(),
        paper: "beam cumulative probability".into(),
        method: format!(
            "{}-fold cross-validation by subject; each fold's anticipation model is trained with N = {train_n} and \
             decoded through predictor-core at every horizon N and beam width K (the horizon is chosen at run time). \
             The mass of a prediction is the summed probability of its K beams; the table gives its mean over the \
             held-out windows, then mean and std over folds.",
            folds.len()
        ),
        data: describe(ds),
        parameters,
        findings,
        tables: vec![table],
        charts: vec![chart],
    })
}

/// Parameters of [`context_size`].
#[derive(Clone, Debug)]
pub struct ContextSizeParams {
    /// Context sizes H (5, 10, 20, 50, 100).
    pub hidden: Vec<usize>,
    /// Epochs per run (40), without early stopping.
    pub epochs: usize,
}

impl Default for ContextSizeParams {
    fn default() -> Self {
        ContextSizeParams { hidden: vec![5, 10, 20, 50, 100], epochs: 40 }
    }
}

/// Experiment 5: validation loss against training iteration for several context sizes H. Computed by the trainer
/// (which has no capacity limit), so H may exceed the controller's `MAX_HIDDEN`. Validation: the held-out sequences
/// of fold 0; training: the rest.
pub fn context_size(ds: &Dataset, setup: &Setup, params: &ContextSizeParams) -> Result<Experiment, AppError> {
    if params.hidden.is_empty() || params.hidden.contains(&0) || params.epochs == 0 {
        return Err(AppError::Usage("context sizes and epochs must be positive".into()));
    }
    ds.validate()?;
    let folds = ds.folds(setup.folds, setup.train.seed)?;
    let val = folds.first().cloned().unwrap_or_default();
    let train = complement(ds, &val);
    let curves = par_try(&params.hidden, setup.threads, &|&h| {
        let cfg =
            TrainConfig { hidden: h, max_epochs: params.epochs, patience: 0, val_fraction: 0.0, ..setup.train.clone() };
        let mut t = Trainer::new(ModelKind::Anticipation, ds, &train, &cfg)?;
        let dims = *t.dims();
        let mut points = vec![(0usize, 0u64, None, validation_loss(&dims, t.params(), ds, &val, &cfg)?)];
        while let Some(s) = t.run_epoch() {
            setup.epoch(&format!("H={h}"), &cfg, &s);
            points.push((
                s.epoch,
                s.iterations,
                Some(s.train_loss),
                validation_loss(&dims, t.params(), ds, &val, &cfg)?,
            ));
        }
        Ok(points)
    })?;
    let mut table = Table::new(
        "validation-loss",
        "Validation loss against training iteration per context size H",
        &["H", "epoch", "iteration", "training loss", "validation loss"],
    );
    let mut series = Vec::new();
    let mut findings = Vec::new();
    for (&h, pts) in params.hidden.iter().zip(&curves) {
        for &(e, it, tr, va) in pts {
            table.push(vec![Cell::from(h), Cell::from(e), Cell::from(it as usize), Cell::from(tr), Cell::from(va)]);
        }
        series.push(Series::new(format!("H = {h}"), pts.iter().map(|p| (p.1 as f64, p.3)).collect()));
        if let Some(best) = pts.iter().min_by(|a, b| a.3.total_cmp(&b.3)) {
            let last = pts.last().map_or(f64::NAN, |p| p.3);
            findings.push(format!(
                "H = {h}: lowest validation loss {:.3} at iteration {} (epoch {}), {last:.3} at the end",
                best.3, best.1, best.0
            ));
        }
    }
    let chart = Chart::line(
        "validation-loss",
        "Validation loss as a function of the context size",
        "training iteration (optimiser steps)",
        "validation loss (summed cross-entropy per window, nats)",
        series,
    )
    .with_legend(LegendAt::UpperRight);
    let mut parameters = setup.params();
    parameters.retain(|p| {
        !matches!(p.name.as_str(), "hidden H" | "max epochs" | "early-stopping patience" | "validation fraction")
    });
    for p in parameters.iter_mut().filter(|p| p.name == "training seed") {
        // One training per H, all from the same seed (no folds).
        p.value = setup.train.seed.to_string();
    }
    parameters.push(param("context sizes H", format!("{:?}", params.hidden)));
    parameters.push(param("epochs", params.epochs));
    parameters.push(param("validation set", format!("fold 0 ({} sequences)", val.len())));
    Ok(Experiment {
        id: "context-size".into(),
        title: "Validation loss as a function of the context size".into(),
        paper: "validation loss as a function of the context dimensionality".into(),
        method: format!(
            "The anticipation model is trained with each context size H for {} epochs (no early stopping) on every \
             sequence outside fold 0, from the same seed. After every epoch the trainer's validation_loss (teacher \
             forcing, no dropout: the summed cross-entropy of the N steps, averaged over windows) is computed on fold \
             0's sequences. The trainer has no capacity limit, so H may exceed the controller's MAX_HIDDEN of {}.",
            params.epochs,
            predictor_core::capacity::MAX_HIDDEN
        ),
        data: describe(ds),
        parameters,
        findings,
        tables: vec![table],
        charts: vec![chart],
    })
}

/// Largest horizon [`decoding`] accepts: exhaustive enumeration costs V^N decoder paths per window.
pub const MAX_DECODING_HORIZON: usize = 4;

/// Parameters of [`decoding`].
#[derive(Clone, Debug)]
pub struct DecodingParams {
    /// Horizon N (3): the models are trained and decoded with it.
    pub horizon: usize,
    /// Beam width K (11).
    pub beams: usize,
}

impl Default for DecodingParams {
    fn default() -> Self {
        DecodingParams { horizon: 3, beams: 11 }
    }
}

/// Per-fold counts of [`decoding`].
#[derive(Clone, Debug, Default)]
struct DecodingCounts {
    windows: usize,
    greedy_exact: usize,
    beam_exact: usize,
    greedy_beam: usize,
    /// Per step: support, and hits of greedy, beam, exhaustive.
    support: Vec<usize>,
    hits: [Vec<usize>; 3],
    /// Sum over windows of the found sequence's probability over the exhaustive optimum's.
    greedy_ratio: f64,
    beam_ratio: f64,
    /// Largest |1 - total probability of every sequence| over the windows.
    mass_error: f64,
    /// Sequences enumerated per window (sum).
    visited: usize,
}

/// Experiment 6: greedy, beam and exhaustive decoding side by side: how often they return the same sequence, and
/// their per-step F1. Exhaustive enumeration visits every future (V^N of them, fewer with END), so the horizon is at
/// most [`MAX_DECODING_HORIZON`].
pub fn decoding(ds: &Dataset, setup: &Setup, params: &DecodingParams) -> Result<Experiment, AppError> {
    let n = params.horizon;
    if n == 0 || n > MAX_DECODING_HORIZON {
        return Err(AppError::Usage(format!(
            "the decoding comparison enumerates V^N futures per window; the horizon must be in 1..={MAX_DECODING_HORIZON}, not {n}"
        )));
    }
    if params.beams == 0 || params.beams > HOST_BEAMS {
        return Err(AppError::Usage(format!("beam width must be in 1..={HOST_BEAMS}, not {}", params.beams)));
    }
    ds.validate()?;
    let folds = ds.folds(setup.folds, setup.train.seed)?;
    let jobs: Vec<(usize, &Vec<usize>)> = folds.iter().enumerate().collect();
    let counts = par_try(&jobs, setup.threads, &|&(f, test)| {
        let cfg = TrainConfig { seed: setup.train.seed + f as u64, horizon: n, ..setup.train.clone() };
        let trained =
            train_anticipation(ds, &complement(ds, test), &cfg, &mut |s| setup.epoch(&format!("fold {f}"), &cfg, s))?;
        let model = Model::new(trained.dims, &trained.params)
            .map_err(|e| AppError::Capacity(format!("the anticipation model does not fit the controller: {e}")))?;
        let window = window_of(&model);
        let wins = Windows::build(ds, test, window, n);
        if wins.is_empty() {
            return Err(EvalError::Empty.into());
        }
        let v = usize::from(model.dims().vocab);
        let end = model.dims().end_action().map(usize::from);
        let mut ant = Box::new(HostAnticipator::new(predictor_core::host::host_model(model)).map_err(EvalError::Core)?);
        let mut c =
            DecodingCounts { support: vec![0; n], hits: [vec![0; n], vec![0; n], vec![0; n]], ..Default::default() };
        for (i, w) in wins.items.iter().enumerate() {
            observe(&mut ant, ds, *w, window)?;
            let last = u8::try_from(ds.sequences[w.seq].observed_labels()[w.last]).ok();
            let g = ant.predict(n, 1, last).map_err(EvalError::Core)?;
            let b = ant.predict(n, params.beams, last).map_err(EvalError::Core)?;
            let ctx = ant.context().map_err(EvalError::Core)?;
            let first = predictor_core::host::first_input(&model, last).map_err(EvalError::Core)?;
            let (mut best, mut best_lp, mut mass, mut visited) = (Vec::new(), f32::NEG_INFINITY, 0.0f64, 0usize);
            predictor_core::host::exhaustive(&model, &ctx, first, n, &mut |seq: &[u8], lp: f32| {
                visited += 1;
                mass += f64::from(lp).exp();
                // Strictly greater: the first visited (lowest action ids) wins a tie, as in beam search.
                if lp > best_lp {
                    best_lp = lp;
                    best = seq.to_vec();
                }
            })
            .map_err(EvalError::Core)?;
            let (ga, ba) = (&g.beams[0].actions[..], &b.beams[0].actions[..]);
            c.windows += 1;
            c.visited += visited;
            c.greedy_exact += usize::from(ga == best.as_slice());
            c.beam_exact += usize::from(ba == best.as_slice());
            c.greedy_beam += usize::from(ga == ba);
            let opt = f64::from(best_lp).exp();
            c.greedy_ratio += f64::from(g.beams[0].prob) / opt;
            c.beam_ratio += f64::from(b.beams[0].prob) / opt;
            c.mass_error = c.mass_error.max((1.0 - mass).abs());
            for s in 0..n {
                let truth = usize::from(wins.targets[i * n + s]);
                if Some(truth) == end || truth >= v {
                    continue;
                }
                c.support[s] += 1;
                for (d, seq) in [ga, ba, best.as_slice()].into_iter().enumerate() {
                    c.hits[d][s] += usize::from(seq.get(s).map(|&a| usize::from(a)) == Some(truth));
                }
            }
        }
        Ok(c)
    })?;
    let stat = |f: &dyn Fn(&DecodingCounts) -> f64| mean_std(&counts.iter().map(f).collect::<Vec<_>>());
    let rate = |x: usize, c: &DecodingCounts| x as f64 / c.windows.max(1) as f64;
    let mut agree = Table::new(
        "agreement",
        &format!("Agreement of the decoders (N = {n}, K = {}; mean and std over folds)", params.beams),
        &["comparison", "same sequence (fraction of windows)", "std"],
    );
    type Measure<'a> = &'a dyn Fn(&DecodingCounts) -> f64;
    let rows: [(&str, Measure<'_>); 5] = [
        ("greedy = exhaustive optimum", &|c| rate(c.greedy_exact, c)),
        ("beam = exhaustive optimum", &|c| rate(c.beam_exact, c)),
        ("greedy = beam", &|c| rate(c.greedy_beam, c)),
        ("greedy probability / optimum", &|c| c.greedy_ratio / c.windows.max(1) as f64),
        ("beam probability / optimum", &|c| c.beam_ratio / c.windows.max(1) as f64),
    ];
    let mut findings = Vec::new();
    for (name, f) in rows {
        let (m, s) = stat(f);
        agree.push(vec![Cell::from(name), Cell::from(m), Cell::from(s)]);
        findings.push(format!("{name}: {m:.3} (std {s:.3})"));
    }
    let max_err = counts.iter().map(|c| c.mass_error).fold(0.0, f64::max);
    let windows: usize = counts.iter().map(|c| c.windows).sum();
    let visited: usize = counts.iter().map(|c| c.visited).sum();
    findings.push(format!(
        "exhaustive enumeration: {:.0} futures per window on average; their probabilities sum to 1 within {max_err:.1e}",
        visited as f64 / windows.max(1) as f64
    ));
    let mut f1 = Table::new(
        "f1-by-step",
        "Per-step micro F1 of each decoder (mean and std over folds)",
        &["step", "greedy", "greedy std", "beam", "beam std", "exhaustive", "exhaustive std"],
    );
    let decoders = ["greedy", "beam", "exhaustive"];
    let mut series: Vec<Series> = decoders.iter().map(|d| Series::with_band(*d, vec![], vec![])).collect();
    for s in 0..n {
        let mut row = vec![Cell::from(s + 1)];
        for (d, ser) in series.iter_mut().enumerate() {
            let (m, sd) = stat(&|c| c.hits[d][s] as f64 / c.support[s].max(1) as f64);
            row.push(Cell::from(m));
            row.push(Cell::from(sd));
            ser.points.push((s as f64, m));
            if let Some(b) = ser.band.as_mut() {
                b.push(sd);
            }
        }
        f1.push(row);
    }
    let chart = Chart::bars(
        "f1-by-step",
        format!("Greedy, beam (K = {}) and exhaustive decoding", params.beams),
        "prediction step",
        "micro F1 (± std over folds)",
        (1..=n).map(|s| format!("step {s}")).collect(),
        series,
    )
    .with_y_range(0.0, 1.0);
    let mut parameters = setup.params();
    parameters.retain(|p| p.name != "horizon N");
    parameters.push(param("horizon N (training and decoding)", n));
    parameters.push(param("beams K", params.beams));
    Ok(Experiment {
        id: "decoding".into(),
        title: "Greedy, beam and exhaustive decoding".into(),
        paper: "beam search against greedy decoding".into(),
        method: format!(
            "{}-fold cross-validation by subject; each fold's anticipation model is trained with N = {n} and decoded \
             through predictor-core on every held-out window three ways: greedy (K = 1), beam search (K = {}), and \
             exhaustive enumeration of every future (V^N paths, END absorbing), whose most probable sequence is the \
             exact optimum. N is kept small because enumeration costs V^N per window. Agreement counts identical \
             whole sequences; F1 at a step is over windows whose true action there is real.",
            folds.len(),
            params.beams
        ),
        data: describe(ds),
        parameters,
        findings,
        tables: vec![agree, f1],
        charts: vec![chart],
    })
}
