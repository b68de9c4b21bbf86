//! The observed labels as a robot has them: its own recognition of the observed steps, in place of the ground truth.
//!
//! The paper's setting feeds the anticipation model the true labels of the observed segments (as the one-hot input
//! columns and as the decoder's last observed label). A robot has no ground truth: it recognizes each segment as it
//! ends. [`recognize`] trains the project's intention model (the streaming per-step classifier the controller runs)
//! on the training sequences' feature columns without the label columns, runs it over the test sequences, and gives
//! back the data with each test sequence's [`Sequence::observed`] set to the recognized labels and its label
//! one-hot columns rebuilt from them. The anticipation model is trained as before, on the truth; only what it
//! observes at test time changes, so the gap between the two evaluations is the price of recognition.
//!
//! [`Sequence::observed`]: crate::data::Sequence::observed

use crate::data::Dataset;
use crate::error::AppError;
use crate::eval::{HOST_WINDOW, fixed as num};
use crate::export::OwnedModel;
use crate::train::{TrainConfig, train_intention};
use predictor_core::IntentionTracker;
use serde::Serialize;

/// Which labels the anticipation model observes at test time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ObservedLabels {
    /// The ground-truth labels of the observed steps (the paper's setting).
    #[default]
    Truth,
    /// The labels the intention model, trained on the training sequences, recognizes; the anticipation model is
    /// trained on the truth.
    Recognized,
    /// As `recognized`, and the anticipation model is trained on recognized labels too: each part of the training
    /// sequences observes the labels of a recognizer trained on the other parts ([`cross_fit`]), so the model learns
    /// how far to trust a recognized label.
    RecognizedInTraining,
}

/// The parts [`cross_fit`] splits the training sequences into (by subject when they name subjects).
pub const CROSS_FIT_FOLDS: usize = 3;

/// How well the recognizer did on one fold's test sequences.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Recognition {
    /// Test steps recognized.
    pub steps: usize,
    /// Fraction of them whose recognized label is the true one.
    pub accuracy: f64,
    /// The recognizer's training epochs.
    pub epochs: usize,
}

/// The range of `ds`'s label one-hot columns: the last L columns named `label_<name>` in id order, as
/// [`Dataset::with_label_onehot`] appends them; `None` when the data has no such columns.
pub fn label_columns(ds: &Dataset) -> Option<std::ops::Range<usize>> {
    let (f, l) = (ds.feature_names.len(), ds.label_names.len());
    let start = f.checked_sub(l)?;
    let named = ds.label_names.iter().zip(&ds.feature_names[start..]).all(|(n, c)| *c == Dataset::label_column(n));
    (named && l > 0).then_some(start..f)
}

/// Trains the intention model on the sequences `train` of `ds` (its columns without the label one-hot, `cfg`'s
/// sizes and training settings, seeded with `cfg.seed`), recognizes every step of the sequences `test`, and returns
/// `ds` with those sequences' observed labels and label columns replaced by the recognized ones.
pub fn recognize(
    ds: &Dataset,
    train: &[usize],
    test: &[usize],
    cfg: &TrainConfig,
) -> Result<(Dataset, Recognition), AppError> {
    let f = ds.feature_names.len();
    let labels = label_columns(ds);
    let keep = labels.clone().map_or(f, |r| r.start);
    // The recognizer reads the features alone: the label columns are what it guesses.
    let mut base = ds.clone();
    base.feature_names.truncate(keep);
    for seq in &mut base.sequences {
        seq.features = (0..seq.len()).flat_map(|t| seq.frame(t, f)[..keep].to_vec()).collect();
    }
    let trained = train_intention(&base, train, cfg, &mut |_| {})?;
    let owned = OwnedModel { dims: trained.dims, params: trained.params, meta: Default::default() };
    let model = owned.model().map_err(|e| AppError::Capacity(format!("recognizer beyond capacity: {e}")))?;
    let mut tracker = IntentionTracker::<HOST_WINDOW>::new(model)
        .map_err(|e| AppError::Internal(format!("recognizer does not run: {e}")))?;
    let (mut right, mut steps) = (0usize, 0usize);
    for &s in test {
        let seq = &mut base.sequences[s];
        tracker.reset();
        let mut guesses = Vec::with_capacity(seq.len());
        for t in 0..seq.len() {
            let probs = tracker
                .step(seq.frame(t, keep))
                .map_err(|e| AppError::Internal(format!("recognizer step failed: {e}")))?;
            // Lowest id on ties; a degenerate distribution (no argmax) counts as the first label.
            let g = predictor_core::host::argmax(probs).unwrap_or(0) as u16;
            right += usize::from(g == seq.labels[t]);
            guesses.push(g);
        }
        steps += guesses.len();
        seq.observed = Some(guesses);
    }
    // The label columns, rebuilt from every sequence's observed labels (the truth where none is set), are the
    // original columns but on the sequences just recognized.
    let out = if labels.is_some() { base.with_label_onehot() } else { base };
    let accuracy = if steps == 0 { 0.0 } else { right as f64 / steps as f64 };
    Ok((out, Recognition { steps, accuracy, epochs: trained.history.len() }))
}

/// `ds` with every sequence of `train` observing the labels of a recognizer that never saw it: `train` is split into
/// `folds` parts ([`Dataset::folds`] of those sequences, by subject when they all name one, seeded with
/// `cfg.seed`; fewer parts when there are fewer subjects), and each part is recognized by the intention model
/// trained on the others ([`recognize`]). The recognition returned is pooled over the parts.
pub fn cross_fit(
    ds: &Dataset,
    train: &[usize],
    folds: usize,
    cfg: &TrainConfig,
) -> Result<(Dataset, Recognition), AppError> {
    if train.len() < 2 {
        return Err(AppError::Input(format!(
            "cross-fitting the recognized labels needs at least 2 training sequences, not {}",
            train.len()
        )));
    }
    let parts = cross_parts(ds, train, folds, cfg.seed)?;
    let mut out = ds.clone();
    let (mut right, mut steps, mut epochs) = (0.0, 0usize, 0usize);
    for (held, rest) in &parts {
        let (d, r) = recognize(&out, rest, held, cfg)?;
        out = d;
        right += r.accuracy * r.steps as f64;
        steps += r.steps;
        epochs += r.epochs;
    }
    let accuracy = if steps == 0 { 0.0 } else { right / steps as f64 };
    Ok((out, Recognition { steps, accuracy, epochs }))
}

/// One part of a cross-fit: the held-out sequences and the others.
pub type Part = (Vec<usize>, Vec<usize>);

/// The parts of a cross-fit of the sequences `train` of `ds`, each as (held-out sequences, the others): `train`
/// split into `folds` parts ([`Dataset::folds`] of those sequences, by subject when they all name one, seeded with
/// `seed`; fewer parts when there are fewer subjects, by sequence when there is one).
pub fn cross_parts(ds: &Dataset, train: &[usize], folds: usize, seed: u64) -> Result<Vec<Part>, AppError> {
    let mut sub = ds.subset(train);
    let groups = sub.groups().len();
    let by_group = groups >= 2 && sub.sequences.iter().all(|s| s.group.is_some());
    if !by_group {
        // One subject (or none named): the parts are drawn by sequence instead.
        sub.sequences.iter_mut().for_each(|s| s.group = None);
    }
    let parts = if by_group { folds.min(groups) } else { folds.min(train.len()) };
    Ok(sub
        .folds(parts.max(2), seed)?
        .iter()
        .map(|part| {
            let held: Vec<usize> = part.iter().map(|&i| train[i]).collect();
            let rest: Vec<usize> = train.iter().copied().filter(|s| !held.contains(s)).collect();
            (held, rest)
        })
        .collect())
}

/// One line on the recognizer: the mean and standard deviation of its accuracy over folds.
pub fn summary(per_fold: &[Recognition]) -> String {
    let acc: Vec<f64> = per_fold.iter().map(|r| r.accuracy).collect();
    let (m, s) = crate::eval::mean_std(&acc);
    format!(
        "observed labels recognized by the intention model: accuracy {} ± {} over {} test steps",
        num(m, 3, false),
        num(s, 3, false),
        per_fold.iter().map(|r| r.steps).sum::<usize>()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Sequence, Step};

    /// Two features that name the label exactly (feature j is 1 on label j), two labels, six sequences.
    fn separable() -> Dataset {
        let seq = |i: usize| {
            let labels: Vec<u16> = (0..6).map(|t| ((t + i) % 2) as u16).collect();
            let features = labels.iter().flat_map(|&l| [f32::from(l == 0), f32::from(l == 1)]).collect();
            Sequence { id: format!("s{i}"), group: Some(format!("g{}", i % 3)), features, labels, observed: None }
        };
        Dataset {
            name: "separable".into(),
            step: Step::Segment,
            feature_names: vec!["a".into(), "b".into()],
            label_names: vec!["x".into(), "y".into()],
            sequences: (0..6).map(seq).collect(),
        }
        .with_label_onehot()
    }

    #[test]
    fn label_columns_are_the_trailing_onehot() {
        let ds = separable();
        assert_eq!(label_columns(&ds), Some(2..4));
        let mut plain = ds.clone();
        plain.feature_names[3] = "other".into();
        assert_eq!(label_columns(&plain), None);
    }

    #[test]
    fn recognized_labels_replace_the_observed_ones_and_only_on_test_sequences() {
        let ds = separable();
        let cfg = TrainConfig { lr: 0.05, max_epochs: 200, patience: 200, val_fraction: 0.0, ..TrainConfig::default() };
        let (out, rec) = recognize(&ds, &[0, 1, 2, 3], &[4, 5], &cfg).unwrap();
        // Separable features: the recognizer learns them, so every test step is right.
        assert_eq!((rec.steps, rec.accuracy), (12, 1.0));
        for s in [4, 5] {
            let seq = &out.sequences[s];
            assert_eq!(seq.observed.as_deref(), Some(&seq.labels[..]));
            // The rebuilt one-hot is the recognized label's, here the truth's again.
            assert_eq!(seq.features, ds.sequences[s].features);
        }
        assert!(out.sequences[..4].iter().all(|s| s.observed.is_none()));
        assert_eq!(out.sequences[..4], ds.sequences[..4]);
    }

    #[test]
    fn the_observed_labels_reach_the_decoder_and_the_onehot_and_the_targets_stay_true() {
        // Alternating labels and a feature that says nothing: the next action is known only from the observed
        // label. A model trained on the truth is right on every window; fed the opposite label, wrong on every one.
        let seq = |i: usize, flip: bool| {
            let labels: Vec<u16> = (0..8).map(|t| ((t + i) % 2) as u16).collect();
            let observed = flip.then(|| labels.iter().map(|&l| 1 - l).collect());
            Sequence { id: format!("s{i}"), group: None, features: vec![0.5; 8], labels, observed }
        };
        let data = |flip: bool| {
            Dataset {
                name: "alternating".into(),
                step: Step::Segment,
                feature_names: vec!["a".into()],
                label_names: vec!["x".into(), "y".into()],
                sequences: (0..4).map(|i| seq(i, flip)).collect(),
            }
            .with_label_onehot()
        };
        let cfg = TrainConfig {
            horizon: 1,
            lr: 0.05,
            max_epochs: 150,
            patience: 150,
            val_fraction: 0.0,
            decoder_start: predictor_core::DecoderStart::LastObserved,
            ..TrainConfig::default()
        };
        let all = [0, 1, 2, 3];
        let trained = crate::train::train_anticipation(&data(false), &all, &cfg, &mut |_| {}).unwrap();
        let owned = OwnedModel { dims: trained.dims, params: trained.params, meta: Default::default() };
        let model = owned.model().unwrap();
        let f1 = |ds: &Dataset| crate::eval::evaluate_anticipation(&model, ds, &all, 2, 1).unwrap().steps[0].greedy_f1;
        assert_eq!(f1(&data(false)), 1.0);
        assert_eq!(f1(&data(true)), 0.0);
        // Observed labels equal to the truth change nothing.
        let mut same = data(false);
        for s in &mut same.sequences {
            s.observed = Some(s.labels.clone());
        }
        assert_eq!(f1(&same), 1.0);
    }

    #[test]
    fn cross_fitting_recognizes_every_training_sequence_and_nothing_else() {
        let ds = separable();
        let cfg = TrainConfig { lr: 0.05, max_epochs: 200, patience: 200, val_fraction: 0.0, ..TrainConfig::default() };
        let train = [0, 1, 2, 4];
        let (out, rec) = cross_fit(&ds, &train, CROSS_FIT_FOLDS, &cfg).unwrap();
        // Every step of the training sequences is recognized once, by a model that never saw its sequence.
        assert_eq!((rec.steps, rec.accuracy), (4 * 6, 1.0));
        for (i, seq) in out.sequences.iter().enumerate() {
            assert_eq!(seq.observed.is_some(), train.contains(&i), "sequence {i}");
        }
        // Deterministic: the same seed gives the same labels.
        assert_eq!(cross_fit(&ds, &train, CROSS_FIT_FOLDS, &cfg).unwrap().0, out);
    }

    /// Sequences of random labels whose features are random too, distinct per step: a recognizer can learn them
    /// only by heart, so it is right on a sequence it saw and at chance on one it did not. The true labels' one-hot
    /// is among the columns, as in the paper setting's data.
    fn memorisable() -> Dataset {
        let mut rng = crate::rng::Rng::new(7);
        let seq = |i: usize, rng: &mut crate::rng::Rng| {
            let labels: Vec<u16> = (0..24).map(|_| u16::from(rng.next_f32() < 0.5)).collect();
            let features = (0..24 * 6).map(|_| rng.next_f32()).collect();
            Sequence { id: format!("s{i}"), group: Some(format!("g{}", i % 3)), features, labels, observed: None }
        };
        Dataset {
            name: "memorisable".into(),
            step: Step::Segment,
            feature_names: (0..6).map(|i| format!("f{i}")).collect(),
            label_names: vec!["x".into(), "y".into()],
            sequences: (0..6).map(|i| seq(i, &mut rng)).collect(),
        }
        .with_label_onehot()
    }

    #[test]
    fn the_recognizer_reads_neither_the_label_columns_nor_the_sequences_it_labels() {
        let ds = memorisable();
        let cfg = TrainConfig {
            embed: 32,
            hidden: 32,
            lr: 0.01,
            max_epochs: 300,
            patience: 300,
            val_fraction: 0.0,
            dropout: 0.0,
            ..TrainConfig::default()
        };
        let all: Vec<usize> = (0..6).collect();
        // Trained on the sequences it labels, the recognizer learns them by heart: the check below can fail.
        let (_, seen) = recognize(&ds, &all, &all, &cfg).unwrap();
        assert!(seen.accuracy > 0.9, "{seen:?}");
        // Held-out sequences: chance, although their true labels' one-hot is in the data.
        let (_, unseen) = recognize(&ds, &[0, 1, 2, 3], &[4, 5], &cfg).unwrap();
        assert!(unseen.accuracy < 0.75, "{unseen:?}");
        // Cross-fitting labels each training sequence with a recognizer that did not see it: chance again.
        let (_, fitted) = cross_fit(&ds, &all, CROSS_FIT_FOLDS, &cfg).unwrap();
        assert!(fitted.accuracy < 0.75, "{fitted:?}");
    }

    #[test]
    fn cross_fitting_one_subject_draws_its_parts_by_sequence() {
        let mut ds = separable();
        ds.sequences.iter_mut().for_each(|s| s.group = Some("only".into()));
        let cfg = TrainConfig { max_epochs: 3, val_fraction: 0.0, ..TrainConfig::default() };
        let (out, rec) = cross_fit(&ds, &[0, 1, 2, 3, 4], CROSS_FIT_FOLDS, &cfg).unwrap();
        assert_eq!(rec.steps, 5 * 6);
        assert_eq!(out.sequences.iter().filter(|s| s.observed.is_some()).count(), 5);
        // The groups are the data's still.
        assert!(out.sequences.iter().all(|s| s.group.as_deref() == Some("only")));
        assert!(cross_fit(&ds, &[0], CROSS_FIT_FOLDS, &cfg).is_err());
    }

    #[test]
    fn a_wrong_recognition_rewrites_the_label_columns() {
        // Features that say nothing: the recognizer cannot beat guessing, so some step must be wrong, and where it
        // is, the label columns hold the guess, not the truth.
        let mut ds = separable();
        for seq in &mut ds.sequences {
            for t in 0..seq.len() {
                seq.features[t * 4] = 0.5;
                seq.features[t * 4 + 1] = 0.5;
            }
        }
        let cfg = TrainConfig { max_epochs: 5, val_fraction: 0.0, ..TrainConfig::default() };
        let (out, rec) = recognize(&ds, &[0, 1, 2, 3], &[4, 5], &cfg).unwrap();
        assert!(rec.accuracy < 1.0, "{rec:?}");
        for s in [4, 5] {
            let seq = &out.sequences[s];
            let observed = seq.observed.as_ref().unwrap();
            for (t, &g) in observed.iter().enumerate() {
                let row = &seq.features[t * 4 + 2..t * 4 + 4];
                assert_eq!(row, if g == 0 { [1.0, 0.0] } else { [0.0, 1.0] });
            }
        }
    }
}
