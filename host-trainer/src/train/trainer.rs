//! The training loop: data checks, validation split, epochs of shuffled mini-batches, Adam, clipping, early
//! stopping, evaluation and resumable checkpoints.
//!
//! Training is single-threaded and [`TrainConfig::threads`] is ignored: at the paper's sizes one epoch of the
//! anticipation model takes a few milliseconds, less than a thread hand-off per batch would save on a shared
//! two-core machine, and one thread makes the same seed give bit-identical parameters with no condition on the
//! reduction order.
//!
//! Random draws, all from one [`Rng`] per purpose derived from [`TrainConfig::seed`]: the validation split
//! (`fork(1)`), the initialisation (`fork(2)`), and, in the training stream (`fork(3)`), for each epoch one
//! Fisher-Yates shuffle of the examples, then for each batch its dropout mask (one `next_f32` per embedding output,
//! row by row) and, with scheduled sampling, N x B uniforms. The training stream's state is in the checkpoints.

use std::path::Path;
use std::time::Instant;

use predictor_core::{ContextMode, Dims, ModelKind};

use super::checkpoint::Checkpoint;
use super::net::{AnticipationWork, Feed, IntentionWork, Net};
use super::optim::{Adam, clip_grad_norm_paired, init_params};
use super::windows::Windows;
use super::{DecoderInput, EpochStats, TrainConfig, TrainError, TrainedModel};
use crate::data::Dataset;
use crate::rng::Rng;

const SPLIT_STREAM: u64 = 1;
const INIT_STREAM: u64 = 2;
const TRAIN_STREAM: u64 = 3;

/// Splits `train_seqs` into (training, validation) sequences: `round(val_fraction * n)` sequences, at least one
/// and at most n - 1 when `val_fraction > 0` and n >= 2, drawn by a shuffle seeded with `seed`; both parts keep
/// the order of `train_seqs`.
pub fn split_validation(train_seqs: &[usize], val_fraction: f32, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let n = train_seqs.len();
    let n_val = if val_fraction > 0.0 && n >= 2 {
        ((f64::from(val_fraction) * n as f64).round() as usize).clamp(1, n - 1)
    } else {
        0
    };
    let mut pos: Vec<usize> = (0..n).collect();
    Rng::new(seed).fork(SPLIT_STREAM).shuffle(&mut pos);
    let mut is_val = vec![false; n];
    for &p in &pos[..n_val] {
        is_val[p] = true;
    }
    let (mut train, mut val) = (Vec::with_capacity(n - n_val), Vec::with_capacity(n_val));
    for (&s, &v) in train_seqs.iter().zip(&is_val) {
        if v { val.push(s) } else { train.push(s) }
    }
    (train, val)
}

/// Checks that the sequences exist and match the data set's shape, and that the labels fit the model.
fn check_data(ds: &Dataset, seqs: &[usize]) -> Result<(), TrainError> {
    let bad = |m: String| Err(TrainError::InvalidData(m));
    let f = ds.feature_names.len();
    if f == 0 || f > usize::from(u16::MAX) {
        return bad(format!("{f} features; 1..=65535 are supported"));
    }
    let labels = ds.label_names.len();
    if labels == 0 || labels >= usize::from(u16::MAX) {
        return bad(format!("{labels} labels; 1..65535 are supported"));
    }
    for &s in seqs {
        let Some(seq) = ds.sequences.get(s) else {
            return bad(format!("sequence index {s} out of range ({} sequences)", ds.sequences.len()));
        };
        if seq.features.len() != seq.len() * f {
            return bad(format!(
                "sequence `{}`: {} feature values for {} frames of {f}",
                seq.id,
                seq.features.len(),
                seq.len()
            ));
        }
        if let Some(&y) = seq.labels.iter().find(|&&y| usize::from(y) >= labels) {
            return bad(format!("sequence `{}`: label id {y} but {labels} labels", seq.id));
        }
        if seq.features.iter().any(|x| !x.is_finite()) {
            return bad(format!("sequence `{}`: non-finite feature value", seq.id));
        }
    }
    Ok(())
}

/// FNV-1a (64-bit), for checkpoint fingerprints and checksums.
pub(super) struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 = (self.0 ^ u64::from(x)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }
}

/// The 64-bit FNV-1a hash of `bytes` (a checkpoint's checksum).
pub(super) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = Fnv::new();
    h.bytes(bytes);
    h.0
}

/// Identifies a run: model kind, every knob that changes the trajectory, and the training data.
fn fingerprint(kind: ModelKind, cfg: &TrainConfig, ds: &Dataset, seqs: &[usize]) -> u64 {
    // max_epochs and patience only decide when to stop, threads is ignored: a resumed run may change them.
    let norm = TrainConfig { max_epochs: 0, patience: 0, threads: 1, ..cfg.clone() };
    let mut h = Fnv::new();
    h.bytes(format!("{kind:?}|{norm:?}").as_bytes());
    h.u64(ds.feature_names.len() as u64);
    h.u64(ds.label_names.len() as u64);
    for &s in seqs {
        let seq = &ds.sequences[s];
        h.u64(s as u64);
        h.u64(seq.len() as u64);
        for &y in &seq.labels {
            h.bytes(&y.to_le_bytes());
        }
        // Observed labels change the decoder's first input; data without them hashes as before.
        if let Some(observed) = &seq.observed {
            h.bytes(b"observed");
            for &y in observed {
                h.bytes(&y.to_le_bytes());
            }
        }
        for &x in &seq.features {
            h.bytes(&x.to_bits().to_le_bytes());
        }
    }
    h.0
}

/// Loss and accuracy of a model on a set of examples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalStats {
    /// Mean loss per example (window: summed step cross-entropies; sequence: mean frame cross-entropy).
    pub loss: f64,
    /// Fraction of decoder steps (anticipation) or frames (intention) whose argmax is the target.
    pub accuracy: f64,
    /// Number of examples (windows or sequences).
    pub examples: usize,
}

/// The examples of one set.
#[derive(Debug)]
enum Examples {
    Windows(Windows),
    Sequences(Vec<usize>),
}

impl Examples {
    fn build(kind: ModelKind, ds: &Dataset, seqs: &[usize], window: usize, horizon: usize) -> Examples {
        match kind {
            ModelKind::Anticipation => Examples::Windows(Windows::build(ds, seqs, window, horizon)),
            ModelKind::Intention => {
                Examples::Sequences(seqs.iter().copied().filter(|&s| !ds.sequences[s].is_empty()).collect())
            }
        }
    }

    fn len(&self) -> usize {
        match self {
            Examples::Windows(w) => w.len(),
            Examples::Sequences(s) => s.len(),
        }
    }
}

/// The workspace of either model.
#[derive(Debug)]
enum Work {
    Anticipation(Box<AnticipationWork<f32>>),
    Intention(Box<IntentionWork<f32>>),
}

impl Work {
    fn new(dims: &Dims, window: usize, horizon: usize) -> Work {
        let net = Net::new(dims);
        match dims.kind {
            ModelKind::Anticipation => Work::Anticipation(Box::new(AnticipationWork::new(net, window, horizon))),
            ModelKind::Intention => Work::Intention(Box::new(IntentionWork::new(net))),
        }
    }

    /// Loads the examples `ids` (positions in `set`) and runs the forward pass; draws the dropout mask and the
    /// scheduled-sampling uniforms from `rng` when given. Returns the batch's mean loss.
    fn forward(
        &mut self,
        ds: &Dataset,
        set: &Examples,
        ids: &[usize],
        params: &[f32],
        feed: Feed,
        dropout: Option<(f32, &mut Rng)>,
    ) -> f64 {
        match (self, set) {
            (Work::Anticipation(w), Examples::Windows(win)) => {
                w.load(ds, win, ids);
                let len = w.mask_len();
                let rng = draw_dropout(&mut w.emb, len, dropout);
                if let (Feed::Scheduled(_), Some(rng)) = (feed, rng) {
                    let n = w.batch() * win.horizon;
                    for u in &mut w.uniforms[..n] {
                        *u = rng.next_f32();
                    }
                }
                w.forward(params, feed)
            }
            (Work::Intention(w), Examples::Sequences(seqs)) => {
                w.load(ds, ids.iter().map(|&i| seqs[i]));
                let len = w.rows() * w.net.e;
                draw_dropout(&mut w.emb, len, dropout);
                w.forward(params)
            }
            _ => unreachable!("workspace and examples of different models"),
        }
    }

    fn backward(&mut self, params: &[f32], grad: &mut [f32]) {
        match self {
            Work::Anticipation(w) => w.backward(params, grad),
            Work::Intention(w) => w.backward(params, grad),
        }
    }

    fn correct(&self) -> (usize, usize) {
        match self {
            Work::Anticipation(w) => w.correct(),
            Work::Intention(w) => w.correct(),
        }
    }
}

/// Sets the embedding's dropout for the batch: with `Some((p, rng))` and `p > 0`, an inverted-dropout mask of
/// `len` multipliers (0 with probability p, else 1/(1-p)). Hands the generator back.
fn draw_dropout<'r>(
    emb: &mut super::net::Embed<f32>,
    len: usize,
    dropout: Option<(f32, &'r mut Rng)>,
) -> Option<&'r mut Rng> {
    match dropout {
        Some((p, rng)) if p > 0.0 => {
            emb.dropout = true;
            let keep = 1.0 / (1.0 - p);
            for m in &mut emb.mask[..len] {
                *m = if rng.next_f32() < p { 0.0 } else { keep };
            }
            Some(rng)
        }
        Some((_, rng)) => {
            emb.dropout = false;
            Some(rng)
        }
        None => {
            emb.dropout = false;
            None
        }
    }
}

/// Forward-only loss and accuracy over a whole set, in batches of `batch`, no dropout.
fn eval_set(
    work: &mut Work,
    ds: &Dataset,
    set: &Examples,
    params: &[f32],
    batch: usize,
    feed: Feed,
) -> Option<EvalStats> {
    let n = set.len();
    if n == 0 {
        return None;
    }
    let ids: Vec<usize> = (0..n).collect();
    let (mut loss, mut right, mut total) = (0.0f64, 0usize, 0usize);
    for chunk in ids.chunks(batch.max(1)) {
        loss += work.forward(ds, set, chunk, params, feed, None) * chunk.len() as f64;
        let (r, t) = work.correct();
        right += r;
        total += t;
    }
    Some(EvalStats { loss: loss / n as f64, accuracy: right as f64 / total.max(1) as f64, examples: n })
}

/// Loss and accuracy of `params` on the sequences `seqs` of `ds`: windows of `dims.context`'s W and
/// `cfg.horizon` targets for the anticipation model (decoder fed the targets, or its own argmax with
/// `cfg.val_free_running`), whole sequences for the intention model; batches of `cfg.batch`, no dropout. Sizes are
/// not checked against the controller's capacities.
pub fn evaluate(
    dims: &Dims,
    params: &[f32],
    ds: &Dataset,
    seqs: &[usize],
    cfg: &TrainConfig,
) -> Result<EvalStats, TrainError> {
    check_data(ds, seqs)?;
    if params.len() != dims.param_count() {
        return Err(TrainError::InvalidConfig(format!(
            "{} parameters for dims that need {}",
            params.len(),
            dims.param_count()
        )));
    }
    if usize::from(dims.features) != ds.feature_names.len() {
        return Err(TrainError::InvalidData(format!(
            "the model reads {} features, the data set has {}",
            dims.features,
            ds.feature_names.len()
        )));
    }
    let window = match (dims.kind, dims.context) {
        (ModelKind::Anticipation, ContextMode::Window(w)) if w > 0 => usize::from(w),
        (ModelKind::Anticipation, _) => {
            return Err(TrainError::InvalidConfig("only window-context anticipation models are supported".into()));
        }
        (ModelKind::Intention, _) => 1,
    };
    let labels_ok = match dims.kind {
        ModelKind::Anticipation => usize::from(dims.vocab) == ds.label_names.len() + 1,
        ModelKind::Intention => usize::from(dims.vocab) == ds.label_names.len(),
    };
    if !labels_ok {
        return Err(TrainError::InvalidData(format!(
            "model vocabulary {} does not match the data set's {} labels",
            dims.vocab,
            ds.label_names.len()
        )));
    }
    let set = Examples::build(dims.kind, ds, seqs, window, cfg.horizon.max(1));
    let mut work = Work::new(dims, window, cfg.horizon.max(1));
    let feed = if cfg.val_free_running { Feed::Free } else { Feed::Teacher };
    eval_set(&mut work, ds, &set, params, cfg.batch, feed)
        .ok_or_else(|| TrainError::InvalidData("the sequences give no example to evaluate".into()))
}

/// The loss part of [`evaluate`]: the forward-only loss of `params` on `seqs`, for validation curves.
pub fn validation_loss(
    dims: &Dims,
    params: &[f32],
    ds: &Dataset,
    seqs: &[usize],
    cfg: &TrainConfig,
) -> Result<f64, TrainError> {
    evaluate(dims, params, ds, seqs, cfg).map(|s| s.loss)
}

/// A training run that advances one epoch at a time and can be checkpointed and resumed.
#[derive(Debug)]
pub struct Trainer<'a> {
    ds: &'a Dataset,
    cfg: TrainConfig,
    kind: ModelKind,
    dims: Dims,
    train: Examples,
    val: Examples,
    work: Work,
    params: Vec<f32>,
    grad: Vec<f32>,
    adam: Adam,
    rng: Rng,
    epoch: usize,
    best_params: Vec<f32>,
    best_val: Option<f64>,
    best_epoch: usize,
    history: Vec<EpochStats>,
    fingerprint: u64,
    order: Vec<usize>,
    ids: Vec<usize>,
    /// The LSTM bias blocks trained as PyTorch's pairs (empty unless `cfg.pytorch_bias_pair`).
    paired: Vec<(usize, usize)>,
    /// The epoch resumed from ([`Trainer::resume`]), `None` for a fresh run.
    resumed_from: Option<usize>,
}

impl<'a> Trainer<'a> {
    /// A fresh run of the `kind` model on the sequences `train_seqs` of `ds` (the validation split is drawn from
    /// them), initialised from `cfg.seed`.
    pub fn new(kind: ModelKind, ds: &'a Dataset, train_seqs: &[usize], cfg: &TrainConfig) -> Result<Self, TrainError> {
        cfg.check()?;
        check_data(ds, train_seqs)?;
        let (f, labels) = (ds.feature_names.len(), ds.label_names.len());
        let dims = match kind {
            ModelKind::Anticipation => cfg.anticipation_dims(f, labels),
            ModelKind::Intention => cfg.intention_dims(f, labels),
        };
        let (tr, va) = split_validation(train_seqs, cfg.val_fraction, cfg.seed);
        let train = Examples::build(kind, ds, &tr, cfg.window, cfg.horizon);
        let val = Examples::build(kind, ds, &va, cfg.window, cfg.horizon);
        if train.len() == 0 {
            return Err(TrainError::NoTrainingExamples);
        }
        let params = init_params(&dims, &mut Rng::new(cfg.seed).fork(INIT_STREAM));
        let n = params.len();
        let l = dims.layout();
        let paired = if cfg.pytorch_bias_pair {
            [l.enc_b, l.dec_b].into_iter().filter(|&(a, b)| b > a).collect()
        } else {
            Vec::new()
        };
        Ok(Trainer {
            ds,
            cfg: cfg.clone(),
            kind,
            dims,
            work: Work::new(&dims, cfg.window, cfg.horizon),
            train,
            val,
            best_params: params.clone(),
            params,
            grad: vec![0.0; n],
            adam: Adam::new(n, cfg.lr, cfg.beta1, cfg.beta2, cfg.adam_eps, cfg.l2),
            rng: Rng::new(cfg.seed).fork(TRAIN_STREAM),
            epoch: 0,
            best_val: None,
            best_epoch: 0,
            history: Vec::new(),
            fingerprint: fingerprint(kind, cfg, ds, train_seqs),
            order: Vec::new(),
            ids: Vec::new(),
            paired,
            resumed_from: None,
        })
    }

    /// Resumes the run saved in `ckpt`, which must come from the same model kind, data and configuration
    /// (`max_epochs`, `patience` and `threads` may differ). The continued run is bit-identical to an uninterrupted
    /// one.
    pub fn resume(
        ds: &'a Dataset,
        train_seqs: &[usize],
        cfg: &TrainConfig,
        ckpt: &Checkpoint,
    ) -> Result<Self, TrainError> {
        let mut t = Trainer::new(ckpt.kind(), ds, train_seqs, cfg)?;
        if ckpt.fingerprint != t.fingerprint {
            return Err(TrainError::checkpoint("the checkpoint belongs to another run (configuration or data differ)"));
        }
        let n = t.params.len();
        if [ckpt.params.len(), ckpt.best_params.len(), ckpt.adam.m.len(), ckpt.adam.v.len()].iter().any(|&l| l != n) {
            return Err(TrainError::checkpoint("parameter count does not match the model"));
        }
        t.params.clone_from(&ckpt.params);
        t.best_params.clone_from(&ckpt.best_params);
        t.adam = ckpt.adam.clone();
        t.rng = Rng::from_state(ckpt.rng);
        t.epoch = ckpt.epoch;
        t.best_val = ckpt.best_val;
        t.best_epoch = ckpt.best_epoch;
        t.history.clone_from(&ckpt.history);
        t.resumed_from = Some(ckpt.epoch);
        Ok(t)
    }

    /// The model's dims.
    pub fn dims(&self) -> &Dims {
        &self.dims
    }

    /// The current parameters (those of the last epoch run).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// Epochs run so far.
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// The statistics of every epoch run so far.
    pub fn history(&self) -> &[EpochStats] {
        &self.history
    }

    /// Number of training and validation examples (windows or sequences).
    pub fn example_counts(&self) -> (usize, usize) {
        (self.train.len(), self.val.len())
    }

    /// True when `max_epochs` are done or early stopping has triggered.
    pub fn is_finished(&self) -> bool {
        self.epoch >= self.cfg.max_epochs
            || (self.cfg.patience > 0 && self.val.len() > 0 && self.epoch - self.best_epoch >= self.cfg.patience)
    }

    fn feed(&self, epoch: usize) -> Feed {
        match self.cfg.decoder_input {
            DecoderInput::TeacherForcing => Feed::Teacher,
            DecoderInput::FreeRunning => Feed::Free,
            DecoderInput::ScheduledSampling { per_epoch } => {
                Feed::Scheduled((per_epoch * (epoch.saturating_sub(1)) as f32).min(1.0))
            }
        }
    }

    /// Runs one epoch, unless the run is finished (then `None`).
    pub fn run_epoch(&mut self) -> Option<EpochStats> {
        if self.is_finished() {
            return None;
        }
        let start = Instant::now();
        let epoch = self.epoch + 1;
        let feed = self.feed(epoch);
        let n = self.train.len();
        self.order.clear();
        self.order.extend(0..n);
        self.rng.shuffle(&mut self.order);
        let mut loss_sum = 0.0f64;
        for b0 in (0..n).step_by(self.cfg.batch) {
            self.ids.clear();
            self.ids.extend_from_slice(&self.order[b0..(b0 + self.cfg.batch).min(n)]);
            let loss = self.work.forward(
                self.ds,
                &self.train,
                &self.ids,
                &self.params,
                feed,
                Some((self.cfg.dropout, &mut self.rng)),
            );
            loss_sum += loss * self.ids.len() as f64;
            self.grad.fill(0.0);
            self.work.backward(&self.params, &mut self.grad);
            if let Some(c) = self.cfg.clip {
                clip_grad_norm_paired(&mut self.grad, c, &self.paired);
            }
            self.adam.step_paired(&mut self.params, &self.grad, &self.paired);
        }
        let val_feed = if self.cfg.val_free_running { Feed::Free } else { Feed::Teacher };
        let val = eval_set(&mut self.work, self.ds, &self.val, &self.params, self.cfg.batch, val_feed);
        let val_loss = val.map(|v| v.loss);
        match val_loss {
            Some(v) => {
                if self.best_val.is_none_or(|b| v < b) {
                    self.best_val = Some(v);
                    self.best_epoch = epoch;
                    self.best_params.copy_from_slice(&self.params);
                }
            }
            None => {
                self.best_epoch = epoch;
                self.best_params.copy_from_slice(&self.params);
            }
        }
        self.epoch = epoch;
        let stats = EpochStats {
            epoch,
            train_loss: loss_sum / n as f64,
            val_loss,
            seconds: start.elapsed().as_secs_f64(),
            iterations: self.adam.t,
        };
        self.history.push(stats.clone());
        Some(stats)
    }

    /// The run's full state, from which [`Trainer::resume`] continues.
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            format: Checkpoint::FORMAT,
            intention: self.kind == ModelKind::Intention,
            fingerprint: self.fingerprint,
            epoch: self.epoch,
            params: self.params.clone(),
            adam: self.adam.clone(),
            rng: self.rng.state(),
            best_params: self.best_params.clone(),
            best_val: self.best_val,
            best_epoch: self.best_epoch,
            history: self.history.clone(),
        }
    }

    /// The trained model: the best-validation parameters (the last epoch's without validation).
    pub fn into_model(self) -> TrainedModel {
        TrainedModel {
            dims: self.dims,
            params: self.best_params,
            history: self.history,
            best_epoch: self.best_epoch,
            resumed_from: self.resumed_from,
        }
    }

    /// Runs epochs until the run is finished, calling `progress` after each.
    pub fn run(&mut self, progress: &mut dyn FnMut(&EpochStats)) {
        while let Some(s) = self.run_epoch() {
            progress(&s);
        }
    }
}

/// Trains the anticipation model on the sequences `train_seqs` of `ds` (validation split drawn from them),
/// calling `progress` after every epoch. `dims.context = ContextMode::Window(cfg.window)`, `has_end = true`,
/// V = labels + 1.
pub fn train_anticipation(
    ds: &Dataset,
    train_seqs: &[usize],
    cfg: &TrainConfig,
    progress: &mut dyn FnMut(&EpochStats),
) -> Result<TrainedModel, TrainError> {
    let mut t = Trainer::new(ModelKind::Anticipation, ds, train_seqs, cfg)?;
    t.run(progress);
    Ok(t.into_model())
}

/// Trains the intention model (V = labels, `ContextMode::Streaming`) like [`train_anticipation`].
pub fn train_intention(
    ds: &Dataset,
    train_seqs: &[usize],
    cfg: &TrainConfig,
    progress: &mut dyn FnMut(&EpochStats),
) -> Result<TrainedModel, TrainError> {
    let mut t = Trainer::new(ModelKind::Intention, ds, train_seqs, cfg)?;
    t.run(progress);
    Ok(t.into_model())
}

/// Trains like [`train_anticipation`] / [`train_intention`], saving a checkpoint to `path` (atomically) after
/// every epoch and resuming from it when it exists, so that an interrupted run continues to the same result. The
/// model's [`TrainedModel::resumed_from`] says whether it resumed, and from which epoch.
///
/// The checkpoint is read bounded ([`Checkpoint::max_len`] of this model) and checked (magic, checksum, format, then
/// that it is this run's); its errors name `path`. Only `path` is read: a temporary `<path>.tmp` that a killed run
/// left is never taken for the checkpoint (the next save overwrites it).
pub fn train_resumable(
    kind: ModelKind,
    ds: &Dataset,
    train_seqs: &[usize],
    cfg: &TrainConfig,
    path: &Path,
    progress: &mut dyn FnMut(&EpochStats),
) -> Result<TrainedModel, TrainError> {
    if crate::data::is_stdio(path) {
        return Err(TrainError::InvalidConfig(
            "a checkpoint must be a file (it is read back and replaced), not `-`".into(),
        ));
    }
    let mut t = if path.exists() {
        let (f, labels) = (ds.feature_names.len(), ds.label_names.len());
        let dims = match kind {
            ModelKind::Anticipation => cfg.anticipation_dims(f, labels),
            ModelKind::Intention => cfg.intention_dims(f, labels),
        };
        let ckpt = Checkpoint::load_limited(path, Checkpoint::max_len(dims.param_count()))?;
        if ckpt.kind() != kind {
            return Err(TrainError::checkpoint(format!(
                "the checkpoint is of the {:?} model, this run trains the {kind:?} model",
                ckpt.kind()
            ))
            .at_checkpoint(path));
        }
        Trainer::resume(ds, train_seqs, cfg, &ckpt).map_err(|e| e.at_checkpoint(path))?
    } else {
        Trainer::new(kind, ds, train_seqs, cfg)?
    };
    while let Some(s) = t.run_epoch() {
        t.checkpoint().save(path)?;
        progress(&s);
    }
    Ok(t.into_model())
}
