//! Training knobs on the command line, mapped onto [`TrainConfig`].

use super::{DataArgs, check};
use crate::error::AppError;
use crate::train::{DecoderInput, TrainConfig};
use clap::{Args, ValueEnum};
use predictor_core::{Activation, DecoderStart};

/// Embedding activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ActivationArg {
    /// None.
    Identity,
    /// max(0, x).
    Relu,
    /// tanh.
    Tanh,
}

/// Decoder input while training.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DecoderInputArg {
    /// The previous target (teacher forcing).
    Teacher,
    /// The model's own previous argmax (the authors' mode).
    FreeRunning,
    /// Scheduled sampling, rising by --sampling-rate per epoch.
    Scheduled,
}

/// A fixed setting of inputs and architecture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// The paper's authors' setting: the `paper` feature set and the observed segments' labels as input, the
    /// decoder starting from the last observed label, H = 10, E = 20 (the controller's blob budgets); its training
    /// settings are a tune over all subjects (optimistic: `tune --preset paper` gives the nested figures).
    Paper,
}

/// Training options.
#[derive(Args, Clone, Debug)]
pub struct TrainArgs {
    /// Embedding size E.
    #[arg(long, default_value_t = 50)]
    pub embed: usize,
    /// LSTM hidden size H.
    #[arg(long, default_value_t = 20)]
    pub hidden: usize,
    /// Embedding activation.
    #[arg(long, value_enum, default_value_t = ActivationArg::Relu)]
    pub activation: ActivationArg,
    /// Dropout on the embedding.
    #[arg(long, default_value_t = 0.2, allow_negative_numbers = true)]
    pub dropout: f32,
    /// Observed steps (frames, or segments) per window, W.
    #[arg(long, default_value_t = 3)]
    pub window: usize,
    /// Predicted actions, N.
    #[arg(long, default_value_t = 8)]
    pub horizon: usize,
    /// Mini-batch size.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    pub lr: f32,
    /// L2 weight decay (the authors used 0.001).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub l2: f32,
    /// Gradient clipping by global norm (0 = off).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub clip: f32,
    /// Train each LSTM bias as PyTorch's pair b_ih + b_hh (twice the Adam step, counted twice in the clipping norm)
    #[arg(long)]
    pub pytorch_bias_pair: bool,
    /// Maximum epochs.
    #[arg(long, default_value_t = 200)]
    pub epochs: usize,
    /// Early-stopping patience in epochs (0 = off).
    #[arg(long, default_value_t = 20)]
    pub patience: usize,
    /// Fraction of training sequences held out for early stopping.
    #[arg(long, default_value_t = 0.15, allow_negative_numbers = true)]
    pub val_fraction: f32,
    /// Seed of initialisation, dropout, shuffles and the validation split.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Decoder input while training.
    #[arg(long, value_enum, default_value_t = DecoderInputArg::Teacher)]
    pub decoder_input: DecoderInputArg,
    /// Per-epoch rise of the scheduled-sampling probability.
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    pub sampling_rate: f32,
    /// Start decoding from the last observed action instead of START (the authors' code).
    #[arg(long)]
    pub start_from_last: bool,
    /// Take the learning rate, H, E, batch, dropout, L2 and patience from this file (a `tune --out` report's
    /// `selected` configuration, or one such configuration): its values replace those flags'.
    #[arg(long, value_name = "FILE")]
    pub config: Option<std::path::PathBuf>,
    /// Fix inputs and architecture as a known setting does (its values replace those flags'; `--config` still
    /// replaces the training settings).
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
}

impl TrainArgs {
    /// The training configuration, every option checked against its range (the message names the flag); the
    /// sizes are not checked against the controller's capacities ([`TrainArgs::controller_config`] is).
    pub fn config(&self) -> Result<TrainConfig, AppError> {
        let size = |flag: &str, v: usize| check::count(flag, v, 1, usize::from(u16::MAX), "");
        size("embed", self.embed)?;
        size("hidden", self.hidden)?;
        size("window", self.window)?;
        check::horizon("horizon", self.horizon)?;
        check::at_least("batch", self.batch, 1)?;
        check::fraction("dropout", self.dropout)?;
        check::positive("lr", self.lr)?;
        check::non_negative("l2", self.l2)?;
        check::non_negative("clip", self.clip)?;
        check::at_least("epochs", self.epochs, 1)?;
        check::fraction("val-fraction", self.val_fraction)?;
        check::non_negative("sampling-rate", self.sampling_rate)?;
        let mut cfg = self.unchecked();
        if self.preset == Some(PresetArg::Paper) {
            cfg = cfg.paper_preset();
        }
        if let Some(p) = &self.config {
            let fixed = (cfg.hidden, cfg.embed);
            cfg = super::tune::read_config(p)?.apply(&cfg);
            // With a preset, a configuration file replaces the training settings only, not the architecture.
            if self.preset.is_some() {
                (cfg.hidden, cfg.embed) = fixed;
            }
        }
        // The flags above are every knob TrainConfig checks; a refusal here would be a bug of this mapping.
        cfg.check().map_err(|e| AppError::Usage(e.to_string()))?;
        Ok(cfg)
    }

    /// [`TrainArgs::config`] for a model the controller runs: also E, H and W within the core's capacities.
    pub fn controller_config(&self) -> Result<TrainConfig, AppError> {
        let cfg = self.config()?;
        check::controller_config(&cfg)?;
        Ok(cfg)
    }

    /// The data options as the preset needs them: the paper preset reads the `paper` feature set with the observed
    /// labels' one-hot appended (refused beside `--features`, which would select other columns).
    pub fn preset_data(&self, data: &DataArgs) -> Result<DataArgs, AppError> {
        match self.preset {
            None => Ok(data.clone()),
            Some(PresetArg::Paper) => {
                if !data.features.is_empty() || data.feature_set.is_some() {
                    return Err(AppError::Usage(
                        "--preset paper chooses the columns itself: leave out --features and --feature-set".into(),
                    ));
                }
                let set = crate::data::FeatureSet::parse("paper").map_err(AppError::Internal)?;
                Ok(DataArgs { feature_set: Some(set), label_onehot: true, ..data.clone() })
            }
        }
    }

    /// The warning a preset's results carry, if any.
    pub fn preset_caveat(&self) -> Option<&'static str> {
        self.preset.map(|PresetArg::Paper| {
            "--preset paper feeds the ground-truth labels and segmentation of the observed segments, which a robot \
             has neither of; its training settings were chosen over all subjects (optimistic: tune --preset paper \
             gives the nested figures)"
        })
    }

    fn unchecked(&self) -> TrainConfig {
        TrainConfig {
            embed: self.embed,
            hidden: self.hidden,
            activation: match self.activation {
                ActivationArg::Identity => Activation::Identity,
                ActivationArg::Relu => Activation::Relu,
                ActivationArg::Tanh => Activation::Tanh,
            },
            dropout: self.dropout,
            window: self.window,
            horizon: self.horizon,
            batch: self.batch,
            lr: self.lr,
            l2: self.l2,
            clip: if self.clip > 0.0 { Some(self.clip) } else { None },
            pytorch_bias_pair: self.pytorch_bias_pair,
            max_epochs: self.epochs,
            patience: self.patience,
            val_fraction: self.val_fraction,
            seed: self.seed,
            decoder_input: match self.decoder_input {
                DecoderInputArg::Teacher => DecoderInput::TeacherForcing,
                DecoderInputArg::FreeRunning => DecoderInput::FreeRunning,
                DecoderInputArg::Scheduled => DecoderInput::ScheduledSampling { per_epoch: self.sampling_rate },
            },
            decoder_start: if self.start_from_last { DecoderStart::LastObserved } else { DecoderStart::StartToken },
            ..TrainConfig::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::{PAPER_BATCH, PAPER_DROPOUT, PAPER_LR};
    use clap::{FromArgMatches, Parser};

    #[derive(Parser)]
    struct Both {
        #[command(flatten)]
        data: DataArgs,
        #[command(flatten)]
        train: TrainArgs,
    }

    fn parse(args: &[&str]) -> Both {
        let cmd = <Both as clap::CommandFactory>::command();
        Both::from_arg_matches(&cmd.get_matches_from([&["t"], args].concat())).unwrap()
    }

    #[test]
    fn the_paper_preset_fixes_inputs_and_architecture() {
        let b = parse(&["--preset", "paper", "--hidden", "32"]);
        let cfg = b.train.controller_config().unwrap();
        // The preset's values replace the flags'.
        assert_eq!((cfg.hidden, cfg.embed, cfg.batch), (10, 20, PAPER_BATCH));
        assert_eq!((cfg.lr, cfg.dropout), (PAPER_LR, PAPER_DROPOUT));
        assert_eq!(cfg.decoder_start, DecoderStart::LastObserved);
        let data = b.train.preset_data(&b.data).unwrap();
        assert!(data.label_onehot);
        assert_eq!(data.feature_set.map(|s| s.to_string()).as_deref(), Some("skel+max(obj)+max(skelobj)+max(objobj)"));
        assert!(b.train.preset_caveat().unwrap().contains("ground-truth labels and segmentation"));
        // Without a preset nothing changes.
        let plain = parse(&["--hidden", "12"]);
        assert_eq!(plain.train.controller_config().unwrap().hidden, 12);
        assert!(plain.train.preset_caveat().is_none());
        // It chooses the columns: another selection beside it is refused.
        let both = parse(&["--preset", "paper", "--features", "skel_"]);
        assert!(matches!(both.train.preset_data(&both.data), Err(AppError::Usage(m)) if m.contains("--features")));
    }
}
