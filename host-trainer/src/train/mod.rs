//! Training of both models by hand-written backpropagation through time: the encoder-decoder anticipation LSTM of
//! Schydlo et al. (ICRA 2018) and the intention-recognition LSTM.
//!
//! The trained parameters are a `Vec<f32>` in exactly the flat layout of [`predictor_core::Dims::layout`], so
//! `predictor_core::Model::new(dims, &params)` runs them on the controller. The forward pass computes what
//! predictor-core's inference computes (up to float rounding; the trainer uses its own fast vectorisable
//! `exp`/`tanh`, within 3e-7 of libm's):
//!
//! * embedding `e = act(W_e x + b_e)`, inverted dropout on `e` while training;
//! * LSTM cells as PyTorch's `nn.LSTMCell` (gate rows i, f, g, o; one bias vector);
//! * anticipation: the encoder runs over the W frames of a window from the zero state
//!   ([`ContextMode::Window`]); its final `(h, c)` starts the decoder, whose input is one-hot over V + 1 entries
//!   (index V = START) and whose N steps each predict `softmax(W_p h + b_p)`; the loss is the sum over the steps
//!   of the cross-entropy, averaged over the batch ([`windows`] describes the examples);
//! * intention: embedding, LSTM over the whole sequence from the zero state (full BPTT, no truncation), projection
//!   and softmax after every frame; the loss of a sequence is its mean per-frame cross-entropy, averaged over the
//!   batch's sequences. The exported dims use [`ContextMode::Streaming`].
//!
//! Training: Adam, optional L2 weight decay, gradient clipping by global norm, optionally PyTorch's pair of LSTM biases
//! ([`TrainConfig::pytorch_bias_pair`]), mini-batches reshuffled every epoch,
//! early stopping on a validation split of the training sequences (the best-validation parameters are kept),
//! checkpoints that resume bit-identically. Every random draw (split, initialisation, shuffles, dropout masks,
//! scheduled sampling) comes from [`crate::rng::Rng`] seeded with [`TrainConfig::seed`].
//!
//! Streaming-context training of the anticipation model is not supported (`ContextMode::Window` only).

pub mod checkpoint;
pub(crate) mod float;
pub(crate) mod net;
pub mod optim;
pub mod trainer;
pub mod windows;

#[cfg(test)]
mod tests;

use std::fmt;
use std::path::{Path, PathBuf};

use predictor_core::{Activation, ContextMode, DecoderStart, Dims};
use serde::{Deserialize, Serialize};

pub use checkpoint::Checkpoint;
pub use trainer::{
    EvalStats, Trainer, evaluate, split_validation, train_anticipation, train_intention, train_resumable,
    validation_loss,
};
pub use windows::{WindowRef, Windows, count_windows, window_count, windowless_sequences};

/// What the decoder reads after its first step during training.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DecoderInput {
    /// The previous target action (teacher forcing).
    TeacherForcing,
    /// The model's own previous argmax (free-running, the authors' mode). The argmax is piecewise constant, so no
    /// gradient flows through the choice of input.
    FreeRunning,
    /// Scheduled sampling: at each step and for each window, the model's own argmax with probability
    /// `min(1, per_epoch * (epoch - 1))` (epoch 1 is pure teacher forcing), else the target.
    ScheduledSampling {
        /// Increase of the probability per epoch.
        per_epoch: f32,
    },
}

/// Every training knob. [`TrainConfig::default`] gives the paper's model and the defaults listed per field.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainConfig {
    /// Embedding size E (50). Any size: the controller's capacities are checked at export, not here.
    pub embed: usize,
    /// LSTM hidden size H (20); up to 100 and more is supported for experiments.
    pub hidden: usize,
    /// Embedding activation (ReLU).
    pub activation: Activation,
    /// Dropout probability on the embedding output while training (0.2).
    pub dropout: f32,
    /// Observed frames per window W (3). Anticipation only.
    pub window: usize,
    /// Predicted actions per window N (8). Anticipation only.
    pub horizon: usize,
    /// Mini-batch size (32): windows for anticipation, sequences for intention.
    pub batch: usize,
    /// Adam learning rate (1e-3).
    pub lr: f32,
    /// Adam beta1 (0.9).
    pub beta1: f32,
    /// Adam beta2 (0.999).
    pub beta2: f32,
    /// Adam epsilon (1e-8).
    pub adam_eps: f32,
    /// L2 weight decay added to the gradient, as PyTorch's Adam `weight_decay` (0; the authors used 0.001).
    pub l2: f32,
    /// Clip the gradient to this global L2 norm (`Some(5.0)`); `None` disables clipping.
    pub clip: Option<f32>,
    /// Train each LSTM's bias as PyTorch trains `nn.LSTMCell`'s two, `b_ih + b_hh` (false). The core has one bias
    /// vector, the sum; PyTorch's Adam updates both halves with the same gradient, which moves the sum twice as far
    /// per step as Adam on one vector. With this set, the bias takes twice the Adam step and counts twice in the
    /// clipping norm ([`optim::Adam::step_paired`]), so a run follows PyTorch's (exactly without weight decay). Off by
    /// default, the paper's single bias; on 10 seeds of the outside reference data it changed no per-step F1 beyond
    /// seed noise.
    pub pytorch_bias_pair: bool,
    /// Maximum number of epochs (200).
    pub max_epochs: usize,
    /// Stop after this many epochs without a new best validation loss (20); 0 disables early stopping.
    pub patience: usize,
    /// Fraction of the training sequences held out for validation (0.15); 0 disables validation, and then the
    /// final parameters are kept.
    pub val_fraction: f32,
    /// Seed of every random draw (0).
    pub seed: u64,
    /// Decoder input during training (teacher forcing).
    pub decoder_input: DecoderInput,
    /// The decoder's first input (START token).
    pub decoder_start: DecoderStart,
    /// Validation loss with the decoder fed its own argmax rather than the targets (false).
    pub val_free_running: bool,
    /// Worker threads (1). Ignored: training is single-threaded (see [`trainer`]), so results never depend on it.
    pub threads: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            embed: 50,
            hidden: 20,
            activation: Activation::Relu,
            dropout: 0.2,
            window: 3,
            horizon: 8,
            batch: 32,
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            adam_eps: 1e-8,
            l2: 0.0,
            clip: Some(5.0),
            pytorch_bias_pair: false,
            max_epochs: 200,
            patience: 20,
            val_fraction: 0.15,
            seed: 0,
            decoder_input: DecoderInput::TeacherForcing,
            decoder_start: DecoderStart::StartToken,
            val_free_running: false,
            threads: 1,
        }
    }
}

/// The paper preset's training settings, chosen by `tune --preset paper` over all four CAD-120 subjects: a
/// cross-validation with them is optimistic (every subject helped choose them).
pub const PAPER_LR: f32 = 0.003;
/// See [`PAPER_LR`].
pub const PAPER_DROPOUT: f32 = 0.2;
/// See [`PAPER_LR`].
pub const PAPER_BATCH: usize = 16;

impl TrainConfig {
    /// `self` as the paper preset trains (`--preset paper`): the authors' architecture within the controller's
    /// blob budgets (H = 10, E = 20), the decoder starting from the last observed label, and [`PAPER_LR`],
    /// [`PAPER_DROPOUT`] and [`PAPER_BATCH`]. Its inputs are the `paper` feature set with the label one-hot.
    pub fn paper_preset(self) -> TrainConfig {
        TrainConfig {
            hidden: 10,
            embed: 20,
            decoder_start: DecoderStart::LastObserved,
            lr: PAPER_LR,
            dropout: PAPER_DROPOUT,
            batch: PAPER_BATCH,
            ..self
        }
    }

    /// Checks the knobs' ranges.
    pub fn check(&self) -> Result<(), TrainError> {
        let bad = |m: &str| Err(TrainError::InvalidConfig(m.to_string()));
        let fits = |x: usize| x > 0 && x <= usize::from(u16::MAX);
        if !fits(self.embed) || !fits(self.hidden) || !fits(self.window) {
            return bad("embed, hidden and window must be in 1..=65535");
        }
        if self.horizon == 0 || self.batch == 0 {
            return bad("horizon and batch must be positive");
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad("dropout must be in [0, 1)");
        }
        if !(0.0..1.0).contains(&self.val_fraction) {
            return bad("val_fraction must be in [0, 1)");
        }
        let positive = |x: f32| x.is_finite() && x > 0.0;
        if !positive(self.lr) || !positive(self.adam_eps) {
            return bad("lr and adam_eps must be positive");
        }
        if !(0.0..1.0).contains(&self.beta1) || !(0.0..1.0).contains(&self.beta2) {
            return bad("beta1 and beta2 must be in [0, 1)");
        }
        if !self.l2.is_finite() || self.l2 < 0.0 {
            return bad("l2 must be a non-negative number");
        }
        if self.clip.is_some_and(|c| !positive(c)) {
            return bad("clip must be positive");
        }
        if let DecoderInput::ScheduledSampling { per_epoch } = self.decoder_input
            && (!per_epoch.is_finite() || per_epoch < 0.0)
        {
            return bad("scheduled sampling per_epoch must be a non-negative number");
        }
        Ok(())
    }

    /// The anticipation model's dims for `features` inputs and `labels` data labels (V = labels + 1 with END).
    pub fn anticipation_dims(&self, features: usize, labels: usize) -> Dims {
        Dims {
            kind: predictor_core::ModelKind::Anticipation,
            features: features as u16,
            embed: self.embed as u16,
            hidden: self.hidden as u16,
            vocab: (labels + 1) as u16,
            activation: self.activation,
            has_end: true,
            decoder_start: self.decoder_start,
            context: ContextMode::Window(self.window as u16),
        }
    }

    /// The intention model's dims for `features` inputs and `labels` intentions (V = labels).
    pub fn intention_dims(&self, features: usize, labels: usize) -> Dims {
        Dims {
            kind: predictor_core::ModelKind::Intention,
            features: features as u16,
            embed: self.embed as u16,
            hidden: self.hidden as u16,
            vocab: labels as u16,
            activation: self.activation,
            has_end: false,
            decoder_start: DecoderStart::StartToken,
            context: ContextMode::Streaming,
        }
    }
}

/// What one epoch did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochStats {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Mean training loss over the epoch's examples (as computed by the batches, dropout on).
    pub train_loss: f64,
    /// Validation loss after the epoch (no dropout), when there is a validation set.
    pub val_loss: Option<f64>,
    /// Wall-clock seconds of the epoch (training and validation).
    pub seconds: f64,
    /// Optimiser steps taken so far (for loss-versus-iteration curves).
    pub iterations: u64,
}

/// A trained model: the controller's dims and the flat parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainedModel {
    /// Dims for `predictor_core::Model::new` (not validated against the controller's capacities).
    pub dims: Dims,
    /// Parameters in `dims.layout()` order: the best-validation epoch's (the last epoch's without validation).
    pub params: Vec<f32>,
    /// One entry per epoch run.
    pub history: Vec<EpochStats>,
    /// The 1-based epoch whose parameters were kept.
    pub best_epoch: usize,
    /// The epoch the run resumed from (the epochs a checkpoint had completed), `None` for a fresh run: set by
    /// [`Trainer::resume`] and so by [`train_resumable`] when its checkpoint exists.
    pub resumed_from: Option<usize>,
}

/// Why training could not run.
#[derive(Debug)]
pub enum TrainError {
    /// A knob is out of range.
    InvalidConfig(String),
    /// The data set or the sequence list is inconsistent.
    InvalidData(String),
    /// The training sequences give no example (window or non-empty sequence).
    NoTrainingExamples,
    /// A checkpoint's I/O failure where its file is not known ([`TrainError::at_checkpoint`] makes it a
    /// [`TrainError::Checkpoint`] naming the file, as [`train_resumable`] reports every checkpoint error).
    Io(std::io::Error),
    /// A checkpoint cannot be written or read, is damaged, or belongs to another run (configuration, data or model
    /// kind).
    Checkpoint {
        /// The checkpoint file, when known (shown first: `<path>: checkpoint: ...`).
        path: Option<PathBuf>,
        /// What is wrong.
        message: String,
    },
}

impl TrainError {
    /// A checkpoint error of no file yet ([`TrainError::at_checkpoint`] names it).
    pub fn checkpoint(message: impl Into<String>) -> Self {
        TrainError::Checkpoint { path: None, message: message.into() }
    }

    /// This error as one of the checkpoint file `path`: a checkpoint error without a file gets `path`, an I/O error
    /// becomes a checkpoint error of `path`; every other error is returned as it is.
    pub fn at_checkpoint(self, path: &Path) -> Self {
        match self {
            TrainError::Checkpoint { path: None, message } => {
                TrainError::Checkpoint { path: Some(path.to_path_buf()), message }
            }
            TrainError::Io(e) => TrainError::Checkpoint { path: Some(path.to_path_buf()), message: e.to_string() },
            other => other,
        }
    }
}

impl fmt::Display for TrainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrainError::InvalidConfig(m) => write!(f, "invalid training configuration: {m}"),
            TrainError::InvalidData(m) => write!(f, "invalid training data: {m}"),
            TrainError::NoTrainingExamples => f.write_str("the training sequences give no training example"),
            TrainError::Io(e) => write!(f, "checkpoint I/O: {e}"),
            TrainError::Checkpoint { path: Some(p), message } => write!(f, "{}: checkpoint: {message}", p.display()),
            TrainError::Checkpoint { path: None, message } => write!(f, "checkpoint: {message}"),
        }
    }
}

impl std::error::Error for TrainError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            TrainError::Io(e) => Some(e),
            _ => None,
        }
    }
}

impl From<std::io::Error> for TrainError {
    fn from(e: std::io::Error) -> Self {
        TrainError::Io(e)
    }
}
