//! Fitting the probabilities' temperature ([`predictor_core::temperature`]) on held-out windows.
//!
//! The temperature `T` minimises the negative log-likelihood of the held-out targets under `softmax(z / T)`, over
//! the decoder steps the search uses: teacher-forced (each step's input is the previous target, the first the last
//! observed label or START) from the first step up to and including the first END target. The steps after END are
//! left out: END is absorbing, so the search never decodes them, and their near-certain END targets would pull `T`
//! down. The log-probabilities come from the core itself (the model as a controller runs it), in f64; a
//! log-softmax's shift does not change `softmax(lp / T)`, so they serve as logits.
//!
//! The likelihood is convex in `b = 1 / T` (its second derivative is the variance of the logits under the tempered
//! distribution), so its derivative is increasing and the optimum is found by bisection of the derivative over
//! `log b` in the temperature's range: 64 halvings, deterministic, no step size to tune.

use crate::data::Dataset;
use crate::eval::{EvalError, HOST_WINDOW};
use crate::train::Windows;
use predictor_core::temperature::{MAX_TEMPERATURE, MIN_TEMPERATURE};
use predictor_core::{ContextMode, Encoder, LstmState, Model};
use serde::Serialize;

/// Which temperature a trained model gets (`--temperature`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TemperatureMode {
    /// None (T = 1).
    None,
    /// Fitted on the training run's validation split.
    Fit,
    /// Fitted on out-of-subject predictions: the training sequences split into 3 parts by subject (by sequence with
    /// one subject), each part predicted by a model trained on the others ([`fit_temperature_cross`]).
    CrossFit,
    /// This one.
    Fixed(f32),
}

impl TemperatureMode {
    /// `none`, `fit`, or a temperature within the core's range (the flag parser).
    pub fn parse(s: &str) -> Result<TemperatureMode, String> {
        match s {
            "none" => Ok(TemperatureMode::None),
            "fit" => Ok(TemperatureMode::Fit),
            "cross-fit" => Ok(TemperatureMode::CrossFit),
            _ => match s.parse::<f32>() {
                Ok(t) if predictor_core::temperature::Temperature::new(t).is_some() => Ok(TemperatureMode::Fixed(t)),
                _ => Err(format!(
                    "`{s}` is not `none`, `fit`, `cross-fit` or a temperature in {MIN_TEMPERATURE}..={MAX_TEMPERATURE}"
                )),
            },
        }
    }
}

/// A fitted temperature and what it did to the held-out likelihood.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TemperatureFit {
    /// The temperature, within the core's range.
    pub temperature: f32,
    /// Decoder steps it was fitted on.
    pub steps: usize,
    /// Mean negative log-likelihood per step at T = 1.
    pub nll_before: f64,
    /// Mean negative log-likelihood per step at the fitted T.
    pub nll_after: f64,
}

/// One decoder step: its log-probabilities and target.
struct Step {
    lp: Vec<f64>,
    target: usize,
}

/// The teacher-forced steps of `model` (untempered) on the windows of `seqs`, up to and including each window's
/// first END target.
fn held_out_steps(model: &Model<'_>, ds: &Dataset, seqs: &[usize], horizon: usize) -> Result<Vec<Step>, EvalError> {
    let dims = *model.dims();
    let window = match dims.context {
        ContextMode::Window(w) => usize::from(w),
        ContextMode::Streaming => 1,
    };
    let wins = Windows::build(ds, seqs, window, horizon);
    let v = usize::from(dims.vocab);
    let end = dims.end_action().map(usize::from);
    let streaming = dims.context == ContextMode::Streaming;
    let f = ds.feature_names.len();
    let mut enc: Encoder<'_, HOST_WINDOW> = Encoder::new(*model).map_err(EvalError::Core)?;
    let mut steps = Vec::new();
    let mut lp = [0.0f32; predictor_core::capacity::MAX_VOCAB];
    for (k, w) in wins.items.iter().enumerate() {
        let seq = &ds.sequences[w.seq];
        enc.reset();
        let first = if streaming { 0 } else { w.last + 1 - window };
        for t in first..=w.last {
            enc.step(seq.frame(t, f)).map_err(EvalError::Core)?;
        }
        let mut state: LstmState = enc.context().map_err(EvalError::Core)?;
        let last = u8::try_from(seq.observed_labels()[w.last]).ok();
        let mut input = predictor_core::host::first_input(model, last).map_err(EvalError::Core)?;
        for &target in &wins.targets[k * horizon..(k + 1) * horizon] {
            // END's id in the windows is the label count, the model's END action when it has one.
            let target = usize::from(target);
            if target >= v {
                break;
            }
            predictor_core::host::decoder_step(model, input, &mut state, &mut lp);
            let row: Vec<f64> = lp[..v].iter().map(|&x| f64::from(x)).collect();
            if row.iter().any(|x| !x.is_finite()) {
                return Err(EvalError::Core(predictor_core::Error::NonFiniteState));
            }
            steps.push(Step { lp: row, target });
            if Some(target) == end {
                break;
            }
            input = target;
        }
    }
    Ok(steps)
}

/// Why [`fit_temperature`] on the validation split of a training run with `cfg` would find nothing to fit on:
/// the whole data's split (`folds` `None`, what `train` holds out) or each fold's training part's (a
/// cross-validation of `folds` folds, fold `f` seeded with `cfg.seed + f`), when one gives no window. `None` when
/// every split gives one.
pub fn fit_data_problem(
    ds: &Dataset,
    cfg: &crate::train::TrainConfig,
    folds: Option<usize>,
) -> Result<Option<String>, crate::error::AppError> {
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let parts: Vec<(Vec<usize>, u64)> = match folds {
        None => vec![(all, cfg.seed)],
        Some(k) => ds
            .folds(k, cfg.seed)?
            .iter()
            .enumerate()
            .map(|(f, test)| {
                (all.iter().copied().filter(|i| !test.contains(i)).collect(), cfg.seed.wrapping_add(f as u64))
            })
            .collect(),
    };
    for (train, seed) in parts {
        let (_, val) = crate::train::split_validation(&train, cfg.val_fraction, seed);
        if crate::train::count_windows(ds, &val, cfg.window) == 0 {
            return Ok(Some(format!(
                "is fitted on the validation split, and its {} sequence(s) give no window of {} steps (raise \
                 --val-fraction, or use cross-fit)",
                val.len(),
                cfg.window + 1
            )));
        }
    }
    Ok(None)
}

/// Mean NLL of the steps at inverse temperature `b`, and its derivative in `b`.
fn nll_and_slope(steps: &[Step], b: f64) -> (f64, f64) {
    let (mut nll, mut slope) = (0.0f64, 0.0f64);
    for s in steps {
        let m = s.lp.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(b * x));
        let (mut sum, mut mean) = (0.0f64, 0.0f64);
        for &x in &s.lp {
            let e = (b * x - m).exp();
            sum += e;
            mean += e * x;
        }
        nll += m + sum.ln() - b * s.lp[s.target];
        slope += mean / sum - s.lp[s.target];
    }
    let n = steps.len().max(1) as f64;
    (nll / n, slope / n)
}

/// Fits the temperature of `model` (whose own temperature is ignored) on the windows of `seqs` with `horizon`
/// targets. `None` when they give no step.
pub fn fit_temperature(
    model: &Model<'_>,
    ds: &Dataset,
    seqs: &[usize],
    horizon: usize,
) -> Result<Option<TemperatureFit>, EvalError> {
    let base = model.with_temperature(1.0).map_err(|e| EvalError::Core(e.into()))?;
    Ok(fit_steps(&held_out_steps(&base, ds, seqs, horizon)?))
}

/// Fits the temperature on out-of-subject predictions: `train` is split as [`crate::recognize::cross_parts`]
/// splits it (3 parts, by subject when every sequence names one), a model is trained with `cfg` on all parts but
/// one and predicts the held-out part's windows, and the temperature is fitted on the pooled steps. It suits a model
/// that will meet new people, whom a validation split of the training subjects' own sequences does not represent.
pub fn fit_temperature_cross(
    ds: &Dataset,
    train: &[usize],
    cfg: &crate::train::TrainConfig,
) -> Result<Option<TemperatureFit>, crate::error::AppError> {
    let mut steps = Vec::new();
    for (held, rest) in crate::recognize::cross_parts(ds, train, CROSS_FIT_PARTS, cfg.seed)? {
        let trained = crate::train::train_anticipation(ds, &rest, cfg, &mut |_| {})?;
        let model = Model::new(trained.dims, &trained.params)
            .map_err(|e| crate::error::AppError::Capacity(format!("trained model beyond capacity: {e}")))?;
        steps.extend(held_out_steps(&model, ds, &held, cfg.horizon)?);
    }
    Ok(fit_steps(&steps))
}

/// The temperature `mode` gives the model `plain` (without one) trained with `cfg` on the sequences `train` of `ds`,
/// and its fit when it is fitted: `fit` on the validation split the training run held out for early stopping,
/// `cross-fit` by [`fit_temperature_cross`], a given value as it is. A fit that finds no held-out window is an error
/// naming `what` (the data set, or the fold).
pub fn resolve_temperature(
    mode: TemperatureMode,
    plain: &Model<'_>,
    ds: &Dataset,
    train: &[usize],
    cfg: &crate::train::TrainConfig,
    what: &str,
) -> Result<(Option<f32>, Option<TemperatureFit>), crate::error::AppError> {
    let fit = match mode {
        TemperatureMode::None => return Ok((None, None)),
        TemperatureMode::Fixed(t) => return Ok((Some(t), None)),
        TemperatureMode::Fit => {
            let (_, val) = crate::train::split_validation(train, cfg.val_fraction, cfg.seed);
            fit_temperature(plain, ds, &val, cfg.horizon)?
        }
        TemperatureMode::CrossFit => fit_temperature_cross(ds, train, cfg)?,
    };
    match fit {
        Some(f) => Ok((Some(f.temperature), Some(f))),
        None => Err(crate::error::AppError::Input(format!("{what}: no held-out window to fit the temperature on"))),
    }
}

/// Parts of [`fit_temperature_cross`].
pub const CROSS_FIT_PARTS: usize = 3;

/// The temperature minimising the steps' NLL, `None` without steps.
fn fit_steps(steps: &[Step]) -> Option<TemperatureFit> {
    if steps.is_empty() {
        return None;
    }
    // Bisection of the increasing derivative over log b, b = 1 / T in [1 / MAX, 1 / MIN].
    let (mut lo, mut hi) = ((1.0 / f64::from(MAX_TEMPERATURE)).ln(), (1.0 / f64::from(MIN_TEMPERATURE)).ln());
    if nll_and_slope(steps, lo.exp()).1 >= 0.0 {
        hi = lo;
    } else if nll_and_slope(steps, hi.exp()).1 <= 0.0 {
        lo = hi;
    }
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if nll_and_slope(steps, mid.exp()).1 < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let b = (0.5 * (lo + hi)).exp();
    let temperature = ((1.0 / b) as f32).clamp(MIN_TEMPERATURE, MAX_TEMPERATURE);
    Some(TemperatureFit {
        temperature,
        steps: steps.len(),
        nll_before: nll_and_slope(steps, 1.0).0,
        nll_after: nll_and_slope(steps, 1.0 / f64::from(temperature)).0,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::data::{Sequence, Step as DataStep};

    /// Three labels in a cycle, two features (the label and a nuisance), sequences of 5 to 9 steps.
    fn dataset() -> Dataset {
        Dataset {
            name: "t".into(),
            step: DataStep::Segment,
            feature_names: vec!["a".into(), "b".into()],
            label_names: vec!["x".into(), "y".into(), "z".into()],
            sequences: (0..6)
                .map(|i| {
                    let n = 5 + i % 5;
                    Sequence {
                        id: format!("s{i}"),
                        group: None,
                        // The label itself and a nuisance column: the next label follows from the last.
                        features: (0..n)
                            .flat_map(|t| [((t + i) % 3) as f32 - 1.0, ((t * 7 + i) % 5) as f32 * 0.1])
                            .collect(),
                        labels: (0..n).map(|t| ((t + i) % 3) as u16).collect(),
                        observed: None,
                    }
                })
                .collect(),
        }
    }

    /// A validation split of short sequences gives nothing to fit on, and says so; a longer one does.
    #[test]
    fn a_validation_split_without_a_window_is_named() {
        let mut ds = dataset();
        for s in ds.sequences.iter_mut().skip(1) {
            s.labels.truncate(3);
            s.features.truncate(6);
        }
        // Every split of one sequence in six is short unless it draws sequence 0: some seed draws another.
        let cfg = crate::train::TrainConfig { window: 3, val_fraction: 0.15, ..Default::default() };
        let refused = (0..8u64).filter_map(|seed| {
            let cfg = crate::train::TrainConfig { seed, ..cfg.clone() };
            fit_data_problem(&ds, &cfg, None).unwrap()
        });
        let why = refused.clone().next().expect("a seed whose split holds a short sequence");
        assert!(why.contains("1 sequence(s) give no window of 4 steps"), "{why}");
        assert!(refused.count() < 8, "a split of sequence 0 has windows");
        assert_eq!(fit_data_problem(&dataset(), &cfg, None).unwrap(), None);
        assert_eq!(fit_data_problem(&dataset(), &cfg, Some(2)).unwrap(), None);
    }

    /// Scaling a model's logits by 2 (its projection's weights and bias) doubles the fitted temperature: the
    /// tempered distributions are the same. The fit ignores the model's own temperature and never raises the NLL.
    #[test]
    fn the_fit_scales_with_the_logits_and_ignores_the_models_temperature() {
        let ds = dataset();
        let cfg = crate::train::TrainConfig { embed: 4, hidden: 3, horizon: 4, ..Default::default() };
        let cfg = crate::train::TrainConfig { max_epochs: 40, patience: 0, val_fraction: 0.0, lr: 1e-2, ..cfg };
        // A briefly trained model: skilled enough for an optimum inside the temperature range.
        let all: Vec<usize> = (0..ds.sequences.len()).collect();
        let trained = crate::train::train_anticipation(&ds, &all[..4], &cfg, &mut |_| {}).unwrap();
        let (dims, params) = (trained.dims, trained.params);
        let seqs = &all[4..];
        let model = Model::new(dims, &params).unwrap();
        let fit = fit_temperature(&model, &ds, seqs, 4).unwrap().unwrap();
        assert!(fit.nll_after <= fit.nll_before);
        assert!(fit.temperature > MIN_TEMPERATURE && fit.temperature < MAX_TEMPERATURE / 2.0, "{fit:?}");
        assert!(fit.steps > 0);
        let tempered = model.with_temperature(3.0).unwrap();
        assert_eq!(fit_temperature(&tempered, &ds, seqs, 4).unwrap(), Some(fit));
        let l = dims.layout();
        let mut doubled = params.clone();
        doubled[l.proj_w.0..l.proj_b.1].iter_mut().for_each(|w| *w *= 2.0);
        let fit2 = fit_temperature(&Model::new(dims, &doubled).unwrap(), &ds, seqs, 4).unwrap().unwrap();
        assert!(
            (fit2.temperature / fit.temperature - 2.0).abs() < 1e-4,
            "{} against {}",
            fit2.temperature,
            fit.temperature
        );
        assert!((fit2.nll_after - fit.nll_after).abs() < 1e-5);
        assert_eq!(fit2.steps, fit.steps);
    }

    /// Two-class steps whose log-probabilities are `+-a` (before normalisation): with the target the larger one a
    /// fraction `q` of the time, the optimum satisfies `sigmoid(2 a b) = q`, so `b = logit(q) / (2 a)`.
    #[test]
    fn the_optimum_of_a_two_class_set_is_its_closed_form() {
        for (a, right, wrong) in [(2.0f64, 3usize, 1usize), (0.5, 9, 1), (1.0, 7, 3)] {
            let mut steps = Vec::new();
            for k in 0..right + wrong {
                steps.push(Step { lp: vec![a, -a], target: usize::from(k >= right) });
            }
            let q = right as f64 / (right + wrong) as f64;
            let b = (q / (1.0 - q)).ln() / (2.0 * a);
            let (_, slope) = nll_and_slope(&steps, b);
            assert!(slope.abs() < 1e-12, "a {a} q {q}: slope {slope}");
            // The derivative is increasing: negative below the optimum, positive above.
            assert!(nll_and_slope(&steps, 0.5 * b).1 < 0.0 && nll_and_slope(&steps, 2.0 * b).1 > 0.0);
            // Against a direct numerical derivative of the NLL.
            let h = 1e-6;
            let num = (nll_and_slope(&steps, b + h).0 - nll_and_slope(&steps, b - h).0) / (2.0 * h);
            assert!(num.abs() < 1e-6, "{num}");
        }
    }
}
