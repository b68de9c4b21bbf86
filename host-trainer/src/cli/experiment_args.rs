//! `anticipate experiment <name>` and `anticipate report`: the paper's experiments on the command line.

use super::{Builtin, DataArgs, TrainArgs};
use crate::data;
use crate::error::AppError;
use crate::experiments::{
    self, BeamMassParams, ContextSizeParams, DecodingParams, Experiment, FeatureImportanceParams, INTENTION_BATCH,
    INTENTION_EPOCHS, INTENTION_LR, INTENTION_PATIENCE, IntentionBudget, IntentionOverTimeParams,
    PredictionLengthParams, Setup,
};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options every experiment shares.
#[derive(Args, Clone, Debug)]
pub struct ExpCommon {
    /// Data source (default: built-in ACTICIPATE-like for the intention experiments, CAD-120-like for the others).
    #[command(flatten)]
    pub data: DataArgs,
    /// Training options.
    #[command(flatten)]
    pub train: TrainArgs,
    /// Cross-validation folds (by subject when the data names subjects).
    #[arg(long, default_value_t = 4)]
    pub folds: usize,
    /// Trainings run at once; the results do not depend on it.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Output folder; each experiment writes into a subfolder named after it.
    #[arg(long, default_value = "out/experiments")]
    pub out: PathBuf,
}

impl ExpCommon {
    fn setup(&self) -> Setup {
        Setup { train: self.train.config(), folds: self.folds, threads: self.threads.max(1) }
    }
}

/// The intention model's training budget in the intention experiments (in place of `--batch`, `--lr`, `--epochs`
/// and `--patience`, which are the anticipation model's).
#[derive(Args, Clone, Debug)]
pub struct IntentionArgs {
    /// Mini-batch of the intention model, in sequences.
    #[arg(long, default_value_t = INTENTION_BATCH)]
    pub intention_batch: usize,
    /// Adam learning rate of the intention model.
    #[arg(long, default_value_t = INTENTION_LR)]
    pub intention_lr: f32,
    /// Epochs of the intention model (all of them with patience 0; the best-validation epoch is kept).
    #[arg(long, default_value_t = INTENTION_EPOCHS)]
    pub intention_epochs: usize,
    /// Early-stopping patience of the intention model (0: off, the best-validation epoch is kept).
    #[arg(long, default_value_t = INTENTION_PATIENCE)]
    pub intention_patience: usize,
}

impl IntentionArgs {
    fn budget(&self) -> IntentionBudget {
        IntentionBudget {
            batch: self.intention_batch,
            lr: self.intention_lr,
            epochs: self.intention_epochs,
            patience: self.intention_patience,
        }
    }
}

/// The experiments.
#[derive(Subcommand, Debug)]
pub enum ExperimentCommand {
    /// Intention over time: one trial's per-frame action distribution and the accuracy against observed time.
    IntentionOverTime {
        /// Shared options.
        #[command(flatten)]
        common: ExpCommon,
        /// Sequence id of the trial whose distribution is shown (default: the first test trial of fold 0).
        #[arg(long)]
        trial: Option<String>,
        /// The intention model's training budget.
        #[command(flatten)]
        intention: IntentionArgs,
    },
    /// Feature importance by the wrapper method, and the anticipation lead of each feature subset over the others
    /// (planted against measured on the built-in ACTICIPATE-like data).
    FeatureImportance {
        /// Shared options.
        #[command(flatten)]
        common: ExpCommon,
        /// Seeds of the built-in ACTICIPATE-like data, in place of --data-seed (used when no other data is named).
        #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
        data_seeds: Vec<u64>,
        /// The intention model's training budget.
        #[command(flatten)]
        intention: IntentionArgs,
    },
    /// Per-step F1 against the training prediction length N.
    PredictionLength {
        /// Shared options.
        #[command(flatten)]
        common: ExpCommon,
        /// Training prediction lengths N.
        #[arg(long, value_delimiter = ',', default_value = "1,2,4,6,8")]
        horizons: Vec<usize>,
        /// Beam width K of the evaluation.
        #[arg(long, default_value_t = 11)]
        beams: usize,
    },
    /// Beam cumulative probability against the number of beams K and the horizon N.
    BeamMass {
        /// Shared options.
        #[command(flatten)]
        common: ExpCommon,
        /// Beam widths K (at most 32).
        #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,6,8,11,16,24,32")]
        beam_widths: Vec<usize>,
        /// Decoding horizons N (the models are trained with the largest).
        #[arg(long, value_delimiter = ',', default_value = "1,2,4,6,8")]
        horizons: Vec<usize>,
    },
    /// Validation loss against training iteration for several context sizes H.
    ContextSize {
        /// Shared options.
        #[command(flatten)]
        common: ExpCommon,
        /// Context sizes H (any size: computed by the trainer, not the controller).
        #[arg(long, value_delimiter = ',', default_value = "5,10,20,50,100")]
        hidden_sizes: Vec<usize>,
        /// Epochs per curve (no early stopping).
        #[arg(long, default_value_t = 40)]
        curve_epochs: usize,
    },
    /// Greedy, beam and exhaustive decoding side by side (exhaustive costs V^N per window: N at most 4).
    Decoding {
        /// Shared options.
        #[command(flatten)]
        common: ExpCommon,
        /// Horizon N of training and decoding.
        #[arg(long, default_value_t = 3)]
        decode_horizon: usize,
        /// Beam width K.
        #[arg(long, default_value_t = 11)]
        beams: usize,
    },
}

/// Prints an experiment and writes its files under `out`.
fn finish(exp: &Experiment, out: &Path, start: Instant) -> Result<(), AppError> {
    print!("{}", exp.to_text());
    let files = experiments::write_outputs(exp, out)?;
    println!(
        "wrote {} files into {} ({:.1} s)\n",
        files.len(),
        out.join(&exp.id).display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The feature-importance run: the generator with its planted truth over `seeds` when the data is the plain
/// built-in ACTICIPATE-like set, else the named data.
fn feature_importance(common: &ExpCommon, seeds: &[u64], budget: IntentionBudget) -> Result<Experiment, AppError> {
    let params = FeatureImportanceParams { data_seeds: seeds.to_vec(), budget, ..Default::default() };
    if common.data.is_plain_builtin(Builtin::ActicipateLike, Builtin::ActicipateLike) {
        experiments::feature_importance(None, &common.setup(), &params)
    } else {
        let ds = common.data.load_or(Builtin::ActicipateLike)?;
        experiments::feature_importance(Some(&ds), &common.setup(), &params)
    }
}

/// Runs one experiment command.
pub fn run_experiment(cmd: ExperimentCommand) -> Result<(), AppError> {
    let start = Instant::now();
    let (exp, out) = match cmd {
        ExperimentCommand::IntentionOverTime { common, trial, intention } => {
            let ds = common.data.load_or(Builtin::ActicipateLike)?;
            let p = IntentionOverTimeParams { trial, budget: intention.budget() };
            (experiments::intention_over_time(&ds, &common.setup(), &p)?, common.out)
        }
        ExperimentCommand::FeatureImportance { common, data_seeds, intention } => {
            (feature_importance(&common, &data_seeds, intention.budget())?, common.out)
        }
        ExperimentCommand::PredictionLength { common, horizons, beams } => {
            let ds = common.data.load_or(Builtin::Cad120Like)?;
            (
                experiments::prediction_length(&ds, &common.setup(), &PredictionLengthParams { horizons, beams })?,
                common.out,
            )
        }
        ExperimentCommand::BeamMass { common, beam_widths, horizons } => {
            let ds = common.data.load_or(Builtin::Cad120Like)?;
            let p = BeamMassParams { beams: beam_widths, horizons };
            (experiments::beam_mass(&ds, &common.setup(), &p)?, common.out)
        }
        ExperimentCommand::ContextSize { common, hidden_sizes, curve_epochs } => {
            let ds = common.data.load_or(Builtin::Cad120Like)?;
            let p = ContextSizeParams { hidden: hidden_sizes, epochs: curve_epochs };
            (experiments::context_size(&ds, &common.setup(), &p)?, common.out)
        }
        ExperimentCommand::Decoding { common, decode_horizon, beams } => {
            let ds = common.data.load_or(Builtin::Cad120Like)?;
            let p = DecodingParams { horizon: decode_horizon, beams };
            (experiments::decoding(&ds, &common.setup(), &p)?, common.out)
        }
    };
    finish(&exp, &out, start)
}

/// Runs every experiment with its default parameters and writes `report.html` beside their folders.
pub fn run_report(common: ExpCommon) -> Result<(), AppError> {
    let start = Instant::now();
    let setup = common.setup();
    let intention_ds = common.data.load_or(Builtin::ActicipateLike)?;
    let ds = common.data.load_or(Builtin::Cad120Like)?;
    let mut done = Vec::new();
    let mut step = |exp: Result<Experiment, AppError>| -> Result<(), AppError> {
        let exp = exp?;
        finish(&exp, &common.out, start)?;
        done.push(exp);
        Ok(())
    };
    step(experiments::intention_over_time(&intention_ds, &setup, &IntentionOverTimeParams::default()))?;
    step(feature_importance(&common, &FeatureImportanceParams::default().data_seeds, IntentionBudget::default()))?;
    step(experiments::prediction_length(&ds, &setup, &PredictionLengthParams::default()))?;
    step(experiments::beam_mass(&ds, &setup, &BeamMassParams::default()))?;
    step(experiments::context_size(&ds, &setup, &ContextSizeParams::default()))?;
    step(experiments::decoding(&ds, &setup, &DecodingParams::default()))?;
    let args: Vec<String> = std::env::args().collect();
    let intro = format!(
        "Made by `{}` in {:.0} s; every number below is reproduced bit for bit by the same command (the same seeds \
         and data). Each section says how it was made.",
        args.join(" "),
        start.elapsed().as_secs_f64()
    );
    let html = experiments::report::html("Anticipation in human-robot cooperation: experiments", &intro, &done)
        .map_err(|e| AppError::Usage(e.to_string()))?;
    std::fs::create_dir_all(&common.out).map_err(|error| AppError::Io { path: common.out.clone(), error })?;
    let path = common.out.join("report.html");
    data::write_atomic(&path, html.as_bytes())?;
    println!("wrote {} ({:.1} s in all)", path.display(), start.elapsed().as_secs_f64());
    Ok(())
}
