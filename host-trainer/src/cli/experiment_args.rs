//! `anticipate experiment <name>` and `anticipate report`: the paper's experiments on the command line.

use super::{Builtin, DataArgs, Reporting, TrainArgs, check};
use crate::data::{self, Dataset};
use crate::error::AppError;
use crate::experiments::{
    self, BeamMassParams, ContextSizeParams, DecodingParams, Experiment, FeatureImportanceParams, INTENTION_BATCH,
    INTENTION_EPOCHS, INTENTION_LR, INTENTION_PATIENCE, IntentionBudget, IntentionOverTimeParams,
    PredictionLengthParams, Setup,
};
use crate::progress::Progress;
use clap::{Args, Subcommand};
use predictor_core::ModelKind;
use std::path::{Path, PathBuf};
use std::sync::Arc;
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
    /// The shared options checked (ranges, the controller's capacities, the output folder) as an experiment setup.
    fn setup(&self, progress: Option<Arc<Progress>>) -> Result<Setup, AppError> {
        if self.train.preset.is_some() {
            return Err(AppError::Usage(
                "--preset applies to train, cross-validate, run and tune; the experiments vary the inputs themselves"
                    .into(),
            ));
        }
        let train = self.train.controller_config()?;
        check::at_least("folds", self.folds, 2)?;
        check::at_least("threads", self.threads, 1)?;
        check::output_folder("out", &self.out)?;
        Ok(Setup { train, folds: self.folds, threads: self.threads, progress })
    }

    /// Loads the data (`default` when no source is named) and checks it against the experiment's trainings of
    /// `kind` (`window` frames for the anticipation model) before any of them starts.
    fn load(&self, default: Builtin, setup: &Setup, kind: ModelKind) -> Result<Dataset, AppError> {
        let ds = self.data.load_or(default)?;
        self.check(&ds, setup, kind)?;
        Ok(ds)
    }

    /// Checks a data set against the trainings of `kind`.
    fn check(&self, ds: &Dataset, setup: &Setup, kind: ModelKind) -> Result<(), AppError> {
        let source = if self.data.names_no_source() {
            format!("the built-in {} data", ds.name)
        } else {
            self.data.source_name()
        };
        crate::meta::check_trainable(ds, kind, &source)?;
        if kind == ModelKind::Intention && ds.step.rate_hz().is_none() {
            return Err(AppError::Input(format!(
                "{source}: the intention experiments measure time in ms and need frame data with a rate, not segments"
            )));
        }
        let notes = check::training_data(ds, &setup.train, kind, Some(setup.folds), &source)?;
        if kind == ModelKind::Anticipation {
            notes.warn(setup.train.window);
        }
        Ok(())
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
    #[arg(long, default_value_t = INTENTION_LR, allow_negative_numbers = true)]
    pub intention_lr: f32,
    /// Epochs of the intention model (all of them with patience 0; the best-validation epoch is kept).
    #[arg(long, default_value_t = INTENTION_EPOCHS)]
    pub intention_epochs: usize,
    /// Early-stopping patience of the intention model (0: off, the best-validation epoch is kept).
    #[arg(long, default_value_t = INTENTION_PATIENCE)]
    pub intention_patience: usize,
}

impl IntentionArgs {
    fn budget(&self) -> Result<IntentionBudget, AppError> {
        Ok(IntentionBudget {
            batch: check::at_least("intention-batch", self.intention_batch, 1)?,
            lr: check::positive("intention-lr", self.intention_lr)?,
            epochs: check::at_least("intention-epochs", self.intention_epochs, 1)?,
            patience: self.intention_patience,
        })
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
    /// The real CAD-120 segment data (`--data segments.csv`) under the settings docs/results-cad120.md reports,
    /// over several training seeds, beside the paper's Table I.
    RealCad120 {
        /// Shared options (`--data` names the segment data, with every block of features).
        #[command(flatten)]
        common: ExpCommon,
        /// The real-data options.
        #[command(flatten)]
        real: RealArgs,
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

/// The options of the real CAD-120 experiment (their defaults are clap's).
#[derive(Args, Clone, Debug)]
pub struct RealArgs {
    /// Training seeds of the real-data experiment; each gives one cross-validation per setting.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2,3,4,5,6,7,8,9")]
    pub seeds: Vec<u64>,
    /// Beam width K of the real-data experiment.
    #[arg(long = "real-beams", default_value_t = 11)]
    pub beams: usize,
}

impl Default for RealArgs {
    fn default() -> Self {
        RealArgs { seeds: (0..10).collect(), beams: 11 }
    }
}

/// The real CAD-120 experiment's data and settings, loaded from `data` and checked against every setting's
/// trainings before the first one.
fn prepare_real(
    data: &DataArgs,
    real: &RealArgs,
    setup: &Setup,
) -> Result<(Dataset, Vec<experiments::Prepared>, experiments::RealCad120Params), AppError> {
    if data.data.is_none() {
        return Err(AppError::Usage(
            "the real CAD-120 experiment reads the segment data with every block: give --data segments.csv \
             (../shared/data/cad120-real/segments.csv)"
                .into(),
        ));
    }
    if !data.features.is_empty() || data.feature_set.is_some() || data.label_onehot {
        return Err(AppError::Usage(
            "the real CAD-120 experiment's settings choose their inputs: leave out --features, --feature-set and \
             --label-onehot"
                .into(),
        ));
    }
    check::beams("real-beams", real.beams)?;
    let params = experiments::RealCad120Params { seeds: real.seeds.clone(), beams: real.beams, ..Default::default() };
    let ds = data.load()?;
    let source = data.source_name();
    let prepared = experiments::prepare(&ds, &source, setup, &params)?;
    for (i, p) in prepared.iter().enumerate() {
        crate::meta::check_trainable(&p.data, ModelKind::Anticipation, &source)?;
        check::controller_config(&p.config)?;
        let notes = check::training_data(&p.data, &p.config, ModelKind::Anticipation, Some(setup.folds), &source)?;
        if i == 0 {
            notes.warn(p.config.window);
        }
    }
    Ok((ds, prepared, params))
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
/// built-in ACTICIPATE-like set, else the named data (`loaded` when the caller has read and checked it already).
fn feature_importance(
    common: &ExpCommon,
    setup: &Setup,
    seeds: &[u64],
    budget: IntentionBudget,
    loaded: Option<&Dataset>,
) -> Result<Experiment, AppError> {
    let Some(&first) = seeds.first() else {
        return Err(AppError::Usage("--data-seeds: give at least one seed".into()));
    };
    let params = FeatureImportanceParams { data_seeds: seeds.to_vec(), budget, ..Default::default() };
    if common.data.is_plain_builtin(Builtin::ActicipateLike, Builtin::ActicipateLike) {
        // Every seed's data has the generator's shape: checking the first checks the folds and trials of all.
        common.data.check()?;
        common.check(&super::builtin(Builtin::ActicipateLike, first), setup, ModelKind::Intention)?;
        experiments::feature_importance(None, setup, &params)
    } else if let Some(ds) = loaded {
        experiments::feature_importance(Some(ds), setup, &params)
    } else {
        let ds = common.load(Builtin::ActicipateLike, setup, ModelKind::Intention)?;
        experiments::feature_importance(Some(&ds), setup, &params)
    }
}

/// Runs one experiment command: every option is checked, and the data against the trainings, before the first one.
pub fn run_experiment(cmd: ExperimentCommand, report: &Reporting) -> Result<(), AppError> {
    let start = Instant::now();
    let name = match &cmd {
        ExperimentCommand::IntentionOverTime { .. } => "intention-over-time",
        ExperimentCommand::FeatureImportance { .. } => "feature-importance",
        ExperimentCommand::PredictionLength { .. } => "prediction-length",
        ExperimentCommand::BeamMass { .. } => "beam-mass",
        ExperimentCommand::ContextSize { .. } => "context-size",
        ExperimentCommand::Decoding { .. } => "decoding",
        ExperimentCommand::RealCad120 { .. } => "real-cad120",
    };
    let progress = Arc::new(report.progress(&format!("experiment {name}")));
    let p = || Some(Arc::clone(&progress));
    let (exp, out) = match cmd {
        ExperimentCommand::IntentionOverTime { common, trial, intention } => {
            let setup = common.setup(p())?;
            let budget = intention.budget()?;
            let ds = common.load(Builtin::ActicipateLike, &setup, ModelKind::Intention)?;
            if let Some(id) = &trial
                && !ds.sequences.iter().any(|s| &s.id == id)
            {
                let ids: Vec<String> = ds.sequences.iter().map(|s| s.id.clone()).collect();
                return Err(check::bad_flag(
                    "trial",
                    id,
                    format!("no such sequence in {} (its ids: {})", ds.name, crate::meta::ellipsis(&ids, 8)),
                ));
            }
            let p = IntentionOverTimeParams { trial, budget };
            (experiments::intention_over_time(&ds, &setup, &p)?, common.out)
        }
        ExperimentCommand::FeatureImportance { common, data_seeds, intention } => {
            let setup = common.setup(p())?;
            let budget = intention.budget()?;
            (feature_importance(&common, &setup, &data_seeds, budget, None)?, common.out)
        }
        ExperimentCommand::PredictionLength { common, horizons, beams } => {
            let setup = common.setup(p())?;
            check::each("horizons", &horizons, check::horizon)?;
            check::beams("beams", beams)?;
            let ds = common.load(Builtin::Cad120Like, &setup, ModelKind::Anticipation)?;
            (experiments::prediction_length(&ds, &setup, &PredictionLengthParams { horizons, beams })?, common.out)
        }
        ExperimentCommand::BeamMass { common, beam_widths, horizons } => {
            let setup = common.setup(p())?;
            check::each("beam-widths", &beam_widths, check::beams)?;
            check::each("horizons", &horizons, check::horizon)?;
            let ds = common.load(Builtin::Cad120Like, &setup, ModelKind::Anticipation)?;
            let p = BeamMassParams { beams: beam_widths, horizons };
            (experiments::beam_mass(&ds, &setup, &p)?, common.out)
        }
        ExperimentCommand::ContextSize { common, hidden_sizes, curve_epochs } => {
            let setup = common.setup(p())?;
            check::each("hidden-sizes", &hidden_sizes, |f, h| check::count(f, h, 1, usize::from(u16::MAX), ""))?;
            check::at_least("curve-epochs", curve_epochs, 1)?;
            let ds = common.load(Builtin::Cad120Like, &setup, ModelKind::Anticipation)?;
            let p = ContextSizeParams { hidden: hidden_sizes, epochs: curve_epochs };
            (experiments::context_size(&ds, &setup, &p)?, common.out)
        }
        ExperimentCommand::Decoding { common, decode_horizon, beams } => {
            let setup = common.setup(p())?;
            check::count(
                "decode-horizon",
                decode_horizon,
                1,
                experiments::MAX_DECODING_HORIZON,
                "exhaustive decoding enumerates V^N futures per window",
            )?;
            check::beams("beams", beams)?;
            let ds = common.load(Builtin::Cad120Like, &setup, ModelKind::Anticipation)?;
            let p = DecodingParams { horizon: decode_horizon, beams };
            (experiments::decoding(&ds, &setup, &p)?, common.out)
        }
        ExperimentCommand::RealCad120 { common, real } => {
            let setup = common.setup(p())?;
            let (ds, prepared, params) = prepare_real(&common.data, &real, &setup)?;
            (experiments::real_cad120(&ds, &prepared, &setup, &params)?, common.out)
        }
    };
    finish(&exp, &out, start)
}

/// Runs every experiment with its default parameters and writes `report.html` beside their folders.
pub fn run_report(
    common: ExpCommon,
    real_cad120: Option<PathBuf>,
    real_args: RealArgs,
    report: &Reporting,
) -> Result<(), AppError> {
    // The real-data options mean nothing without the real data: refused rather than ignored.
    let defaults = RealArgs::default();
    if real_cad120.is_none() && (real_args.seeds != defaults.seeds || real_args.beams != defaults.beams) {
        return Err(AppError::Usage("--seeds and --real-beams apply to the real data: give --real-cad120 FILE".into()));
    }
    let real = real_cad120.map(|p| (p, real_args));
    let start = Instant::now();
    let progress = Arc::new(report.progress("report"));
    let setup = common.setup(Some(Arc::clone(&progress)))?;
    // The real data is read and checked first, so that a bad file fails before the first experiment trains.
    let real = match &real {
        Some((path, args)) => Some(prepare_real(&common.data.only_file(path), args, &setup)?),
        None => None,
    };
    // A named source is read once (standard input can be read only once) and checked for both models; without
    // one, each model has its own built-in data.
    let (intention_ds, ds) = if common.data.names_no_source() {
        let intention = common.load(Builtin::ActicipateLike, &setup, ModelKind::Intention)?;
        (intention, common.load(Builtin::Cad120Like, &setup, ModelKind::Anticipation)?)
    } else {
        let ds = common.load(Builtin::Cad120Like, &setup, ModelKind::Anticipation)?;
        common.check(&ds, &setup, ModelKind::Intention)?;
        (ds.clone(), ds)
    };
    let named = (!common.data.names_no_source()).then_some(&intention_ds);
    let mut done = Vec::new();
    let total = 6 + usize::from(real.is_some());
    let mut step = |name: &str, run: &dyn Fn() -> Result<Experiment, AppError>| -> Result<(), AppError> {
        progress.stage(format!("experiment {} of {total}: {name}", done.len() + 1));
        let exp = run()?;
        finish(&exp, &common.out, start)?;
        done.push(exp);
        Ok(())
    };
    step("intention-over-time", &|| {
        experiments::intention_over_time(&intention_ds, &setup, &IntentionOverTimeParams::default())
    })?;
    step("feature-importance", &|| {
        let seeds = FeatureImportanceParams::default().data_seeds;
        feature_importance(&common, &setup, &seeds, IntentionBudget::default(), named)
    })?;
    step("prediction-length", &|| experiments::prediction_length(&ds, &setup, &PredictionLengthParams::default()))?;
    step("beam-mass", &|| experiments::beam_mass(&ds, &setup, &BeamMassParams::default()))?;
    step("context-size", &|| experiments::context_size(&ds, &setup, &ContextSizeParams::default()))?;
    step("decoding", &|| experiments::decoding(&ds, &setup, &DecodingParams::default()))?;
    if let Some((real_ds, prepared, params)) = &real {
        step("real-cad120", &|| experiments::real_cad120(real_ds, prepared, &setup, params))?;
    }
    let args: Vec<String> = std::env::args().collect();
    let intro = format!(
        "Made by `{}` in {:.0} s; every number below is reproduced bit for bit by the same command (the same seeds \
         and data). Each section says how it was made.",
        args.join(" "),
        start.elapsed().as_secs_f64()
    );
    let html = experiments::report::html("Anticipation in human-robot cooperation: experiments", &intro, &done)
        .map_err(|e| AppError::Internal(e.to_string()))?;
    std::fs::create_dir_all(&common.out).map_err(|error| AppError::Io { path: common.out.clone(), error })?;
    let path = common.out.join("report.html");
    data::write_atomic(&path, html.as_bytes())?;
    println!("wrote {} ({:.1} s in all)", path.display(), start.elapsed().as_secs_f64());
    Ok(())
}
