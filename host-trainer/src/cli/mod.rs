//! The `anticipate` command line: one binary for the whole host workflow.

mod check;
mod data_args;
mod evaluate;
mod experiment_args;
mod inspect;
mod interop;
mod plan;
mod quantize;
mod train_args;
mod tune;
mod upgrade;

pub use data_args::{Builtin, DataArgs, builtin};
pub use experiment_args::{ExpCommon, ExperimentCommand, run_experiment, run_report};
pub use interop::{ExportArgs, ImportArgs, KindFlag};
pub use plan::{CoopArgs, PlanArgs, PlanBeamsArgs};
pub use train_args::TrainArgs;
pub use tune::TuneArgs;
pub use upgrade::UpgradeArgs;

use crate::calibrate::TemperatureMode;
use crate::crossval::{CvConfig, CvReport, cross_validate};
use crate::data::{self, Dataset};
use crate::error::AppError;
use crate::eval::HostRunner;
use crate::export::{AnyModel, OwnedModel};
use crate::meta::ModelMeta;
use crate::progress::{Mode, Progress};
use crate::recognize::ObservedLabels;
use crate::train::{self, EpochStats, TrainConfig};
use clap::{Parser, Subcommand, ValueEnum};
use predictor_core::ModelKind;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Anticipate human actions: train the encoder-decoder LSTM on recordings, see how well it predicts, and export a
/// model blob for the robot's controller. With no subcommand, runs the main job (`run`) on the built-in data.
#[derive(Parser, Debug)]
#[command(name = "anticipate", version, about, long_about = None)]
pub struct Cli {
    /// No progress on standard error (warnings and errors still go there); wins over --verbose.
    #[arg(short, long, global = true)]
    pub quiet: bool,
    /// A line on standard error for every epoch of every training and every stage.
    #[arg(short, long, global = true)]
    pub verbose: bool,
    /// Seconds between the status lines printed when standard error is not a terminal (a log file, CI).
    #[arg(long, global = true, default_value_t = 10.0, value_name = "SECONDS")]
    pub progress_every: f64,
    /// The command (default: run).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Which model to train.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum KindArg {
    /// The encoder-decoder anticipation model.
    Anticipation,
    /// The per-frame intention-recognition model.
    Intention,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// The main job: 4-fold cross-validation on the data, the per-step F1 table, then the final model on all data.
    Run {
        /// Data source (default: built-in CAD-120-like).
        #[command(flatten)]
        data: DataArgs,
        /// Training options.
        #[command(flatten)]
        train: TrainArgs,
        /// Folds.
        #[arg(long, default_value_t = 4)]
        folds: usize,
        /// Beam width K of the evaluation.
        #[arg(long, default_value_t = 11)]
        beams: usize,
        /// Output folder for the model blob and the report.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// The probabilities' temperature of the cross-validation's models and of the final model (stored in its
        /// blobs): `none`, `fit`, `cross-fit` or a value, as `train --temperature`.
        #[arg(long, default_value = "none", value_parser = TemperatureMode::parse)]
        temperature: TemperatureMode,
    },
    /// Write a built-in synthetic data set to a CSV file in the interchange format.
    Generate {
        /// Which data set.
        #[arg(long, value_enum, default_value_t = Builtin::Cad120Like)]
        dataset: Builtin,
        /// Generator seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output CSV file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Train a model on all of the data and export its blob.
    Train {
        /// Data source.
        #[command(flatten)]
        data: DataArgs,
        /// Training options.
        #[command(flatten)]
        train: TrainArgs,
        /// Which model.
        #[arg(long, value_enum, default_value_t = KindArg::Anticipation)]
        kind: KindArg,
        /// Output model blob.
        #[arg(long)]
        out: PathBuf,
        /// Checkpoint file: saved after every epoch, resumed from when it exists.
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
        /// The probabilities' temperature, stored in the model blob and applied by the core: `none`; `fit`, fitted
        /// on the training run's validation split (the decoder's held-out likelihood, up to each window's first END);
        /// `cross-fit`, on out-of-subject predictions (3 parts of the training sequences by subject, each predicted
        /// by a model trained on the others); or a value in 0.015625..=64.
        #[arg(long, default_value = "none", value_parser = TemperatureMode::parse)]
        temperature: TemperatureMode,
    },
    /// k-fold cross-validation of the anticipation model.
    CrossValidate {
        /// Data source.
        #[command(flatten)]
        data: DataArgs,
        /// Training options.
        #[command(flatten)]
        train: TrainArgs,
        /// Folds.
        #[arg(long, default_value_t = 4)]
        folds: usize,
        /// Beam width K.
        #[arg(long, default_value_t = 11)]
        beams: usize,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Also draw the per-action F1 and the reliability diagrams of the next-step distribution and the beams,
        /// pooled over the folds, into this folder (`per-action-f1`, `reliability-next-step`, `reliability-beams`;
        /// `.svg` and `.png`).
        #[arg(long, value_name = "DIR")]
        plot: Option<PathBuf>,
        /// The labels the windows observe (the label one-hot input and the decoder's last observed label): `truth`;
        /// `recognized`, each test step's label as the intention model trained on the fold's training sequences
        /// recognizes it, as a robot without ground truth would have them; `recognized-in-training`, the training
        /// windows' too (cross-fitted over 3 parts of the training subjects).
        #[arg(long, value_enum, default_value_t = ObservedLabels::Truth)]
        observed_labels: ObservedLabels,
        /// The probabilities' temperature, each fold's model gets (the report then also shows
        /// the figures it changed without it): `none`; `fit`, fitted
        /// on the fold's training run's validation split (the decoder's held-out likelihood, up to each window's first END);
        /// `cross-fit`, on out-of-subject predictions (3 parts of the fold's training sequences by subject, each
        /// predicted by a model trained on the others); or a value in 0.015625..=64.
        #[arg(long, default_value = "none", value_parser = TemperatureMode::parse)]
        temperature: TemperatureMode,
    },
    /// Evaluate a saved model on data (every sequence).
    Evaluate {
        /// The model blob.
        #[arg(long)]
        model: PathBuf,
        /// Data source.
        #[command(flatten)]
        data: DataArgs,
        /// Beam width K.
        #[arg(long, default_value_t = 11)]
        beams: usize,
        /// Horizon N.
        #[arg(long, default_value_t = 8)]
        horizon: usize,
        /// Also quantize a float model to these fixed-point widths (`int8`, `int16`; calibrated on the data) and
        /// report their F1 (or accuracy) beside the float model's.
        #[arg(long, value_delimiter = ',', value_parser = ["int8", "int16", "i8", "i16"])]
        fixed: Vec<String>,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Also draw the per-action F1 and the reliability diagrams of an anticipation model into this folder
        /// (`per-action-f1`, `reliability-next-step`, `reliability-beams`; `.svg` and `.png`).
        #[arg(long, value_name = "DIR")]
        plot: Option<PathBuf>,
    },
    /// Predict the K most probable futures after one frame of a recorded sequence.
    Predict {
        /// The model blob.
        #[arg(long)]
        model: PathBuf,
        /// Data source.
        #[command(flatten)]
        data: DataArgs,
        /// Sequence id (default: the first).
        #[arg(long)]
        sequence: Option<String>,
        /// The last observed frame, 0-based (default: the middle of the sequence).
        #[arg(long)]
        frame: Option<usize>,
        /// Beam width K.
        #[arg(long, default_value_t = 5)]
        beams: usize,
        /// Horizon N.
        #[arg(long, default_value_t = 8)]
        horizon: usize,
        /// Print the prediction as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Quantize a float model blob to fixed point (int8 or int16 weights), calibrated on the data.
    Quantize {
        /// The float model blob.
        #[arg(long)]
        model: PathBuf,
        /// Calibration data (the training data; default: built-in CAD-120-like).
        #[command(flatten)]
        data: DataArgs,
        /// Weight width: int8 or int16.
        #[arg(long, default_value = "int8", value_parser = ["int8", "int16", "i8", "i16"])]
        weights: String,
        /// Output fixed-point blob (`-`: standard output).
        #[arg(long)]
        out: PathBuf,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Show a model blob's dimensions, parameter counts, sizes, checksum and every section (labels, feature
    /// columns, recipe, training record, temperature, unknown kinds), or a safetensors file's tensors.
    Inspect {
        /// The model blob or safetensors file.
        #[arg(long)]
        model: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Choose the robot's plan by expected reward over the predicted futures after one frame.
    Plan(PlanArgs),
    /// The planner's beam estimate against the exact expectation over all human sequences, K = 1..=V.
    PlanBeams(PlanBeamsArgs),
    /// Validate a cooperation-model file and write the controller's blob.
    Coop(CoopArgs),
    /// One of the paper's experiments: prints its table, writes CSV, JSON, and SVG and PNG plots into --out.
    Experiment {
        /// Which experiment.
        #[command(subcommand)]
        which: ExperimentCommand,
    },
    /// Runs every experiment and writes their files and one self-contained HTML page (`report.html`) into --out.
    Report {
        /// Shared options (data, training, folds, output folder).
        #[command(flatten)]
        common: ExpCommon,
        /// Also run the real CAD-120 experiment on this segment data (`segments.csv`, every block of features).
        #[arg(long, value_name = "FILE")]
        real_cad120: Option<PathBuf>,
        /// The real-data experiment's options.
        #[command(flatten)]
        real: experiment_args::RealArgs,
    },
    /// Import a PyTorch model from a safetensors file (nn.Linear / nn.LSTMCell / nn.LSTM names) into a model blob.
    Import(ImportArgs),
    /// Export a model blob as a safetensors file with PyTorch's tensor names and layouts.
    Export(ExportArgs),
    /// Convert a blob of format version 1 (or 2) to version 2 with the same weights bit for bit, adding or replacing
    /// the label names (`--labels`) and feature column names (`--features-names`).
    Upgrade(UpgradeArgs),
    /// Search the training settings by nested cross-validation: per outer fold, the grid scored by inner folds of
    /// its training subjects, the chosen configuration's outer F1, and the configuration to train with.
    Tune(TuneArgs),
    /// Cross-check segment data against the CAD-120 annotation files (labeling.txt, activityLabel.txt): prints the
    /// annotations' quirks and names every video that differs.
    CheckData {
        /// Data source (e.g. --data segments.csv --cad120-annotations DIR).
        #[command(flatten)]
        data: DataArgs,
        /// Exit with status 1 when a video differs.
        #[arg(long)]
        strict: bool,
    },
    /// Measure the core on this machine (encoder step, full predict) and the training speed.
    Bench {
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Epochs to time.
        #[arg(long, default_value_t = 5)]
        epochs: usize,
    },
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), AppError> {
    if !(cli.progress_every.is_finite() && (0.05..=86_400.0).contains(&cli.progress_every)) {
        return Err(check::bad_flag(
            "progress-every",
            cli.progress_every,
            "must be a number of seconds in 0.05..=86400",
        ));
    }
    let report = Reporting {
        mode: Mode::from_flags(cli.quiet, cli.verbose),
        every: Duration::from_secs_f64(cli.progress_every),
    };
    let quiet = &report;
    match cli.command {
        None => {
            main_job(&DataArgs::default(), &default_train(), (4, 11, TemperatureMode::None), Path::new("out"), quiet)
        }
        Some(Command::Run { data, train, folds, beams, out, temperature }) => {
            let data = train.preset_data(&data)?;
            main_job(&data, &train, (folds, beams, temperature), &out, quiet)
        }
        Some(Command::Generate { dataset, seed, out }) => {
            check::output_file("out", &out, &[])?;
            let ds = builtin(dataset, seed);
            data::write_csv(&ds, &out)?;
            let line = format!(
                "wrote {} ({} sequences, {} frames, {} features, {} labels)",
                out.display(),
                ds.sequences.len(),
                ds.num_frames(),
                ds.num_features(),
                ds.label_names.len()
            );
            if is_stdout(&out) {
                eprintln!("{line}")
            } else {
                println!("{line}")
            }
            Ok(())
        }
        Some(Command::Train { data, train, kind, out, checkpoint, json, temperature }) => {
            let cfg = train.controller_config()?;
            check_temperature(temperature, &cfg)?;
            if let (TemperatureMode::Fit | TemperatureMode::CrossFit, KindArg::Intention) = (temperature, kind) {
                let value = if temperature == TemperatureMode::Fit { "fit" } else { "cross-fit" };
                return Err(check::bad_flag("temperature", value, "is fitted for anticipation models"));
            }
            let data = train.preset_data(&data)?;
            let inputs = data.input_paths();
            check::output_file("out", &out, &inputs)?;
            if let Some(c) = &checkpoint {
                if is_stdout(c) {
                    return Err(check::bad_flag("checkpoint", "-", "a checkpoint is read back: name a file"));
                }
                let mut taken = inputs.clone();
                taken.push(("out", &out));
                check::output_file("checkpoint", c, &taken)?;
            }
            let kind = match kind {
                KindArg::Anticipation => ModelKind::Anticipation,
                KindArg::Intention => ModelKind::Intention,
            };
            let ds = data.load()?;
            crate::meta::check_trainable(&ds, kind, &data.source_name())?;
            let notes = check::training_data(&ds, &cfg, kind, None, &data.source_name())?;
            check_temperature_data(temperature, &ds, &cfg, None)?;
            notes.warn(cfg.window);
            let short = notes.short;
            let trained = train_all(&ds, &cfg, kind, checkpoint.as_deref(), quiet)?;
            if let (Some(epoch), Some(c)) = (trained.resumed_from, &checkpoint) {
                eprintln!("resumed from {} after epoch {epoch}", c.display());
            }
            let meta = ModelMeta::for_training(&ds, &trained.dims, data.recipe(&ds), &cfg);
            let mut owned = OwnedModel { dims: trained.dims, params: trained.params, meta };
            let fit = apply_temperature(&mut owned, &ds, &cfg, temperature)?;
            let bytes = owned.save(&out)?;
            let kind_name = match kind {
                ModelKind::Anticipation => "anticipation",
                ModelKind::Intention => "intention",
            };
            let value = serde_json::json!({
                "model": out.display().to_string(),
                "kind": kind_name,
                "bytes": bytes,
                "sequences": ds.sequences.len(),
                "epochs": trained.history.len(),
                "kept_epoch": trained.best_epoch,
                "resumed_from": trained.resumed_from,
                "short_sequences": short,
                "history": trained.history,
                "temperature": owned.meta.temperature,
                "temperature_fit": fit,
            });
            emit(json, is_stdout(&out), &value, || {
                format!(
                    "trained the {kind_name} model on {} sequences: {} epochs (kept epoch {}), wrote {} ({bytes} bytes)",
                    ds.sequences.len(),
                    trained.history.len(),
                    trained.best_epoch,
                    out.display()
                )
            });
            Ok(())
        }
        Some(Command::CrossValidate { data, train, folds, beams, json, plot, observed_labels, temperature }) => {
            let cfg = train.controller_config()?;
            check_temperature(temperature, &cfg)?;
            let data = train.preset_data(&data)?;
            check::beams("beams", beams)?;
            check::at_least("folds", folds, 2)?;
            if observed_labels != ObservedLabels::Truth
                && !data.label_onehot
                && cfg.decoder_start != predictor_core::DecoderStart::LastObserved
            {
                return Err(AppError::Usage(
                    "--observed-labels recognized: the model reads no observed label; add --label-onehot or \
                     --start-from-last (or --preset paper)"
                        .into(),
                ));
            }
            if let Some(dir) = &plot {
                check::output_folder("plot", dir)?;
            }
            let ds = data.load()?;
            crate::meta::check_trainable(&ds, ModelKind::Anticipation, &data.source_name())?;
            check::training_data(&ds, &cfg, ModelKind::Anticipation, Some(folds), &data.source_name())?
                .warn(cfg.window);
            check_temperature_data(temperature, &ds, &cfg, Some(folds))?;
            let report = run_cv(&ds, &cfg, (folds, beams, observed_labels, temperature), quiet)?;
            if let (Some(dir), Some(classes)) = (&plot, &report.classes) {
                let title = format!(
                    "Per-action F1 of {folds}-fold cross-validation on {} (N = {}, K = {beams})",
                    ds.name, cfg.horizon
                );
                crate::plot::save(&classes.chart(&title), dir)?;
            }
            if let Some(dir) = &plot {
                for chart in report.reliability_charts() {
                    crate::plot::save(&chart, dir)?;
                }
            }
            if json {
                print_json(&report)
            } else {
                print!("{}", report.table())
            }
            match train.preset_caveat() {
                Some(c) if observed_labels == ObservedLabels::Truth => eprintln!("note: {c}"),
                Some(_) => eprintln!(
                    "note: --preset paper with recognized labels still feeds the ground-truth segmentation, and its \
                     training settings were chosen over all subjects (optimistic: tune --preset paper gives the nested \
                     figures)"
                ),
                None => {}
            }
            Ok(())
        }
        Some(Command::Evaluate { model, data, beams, horizon, fixed, json, plot }) => {
            evaluate::run(&model, &data, beams, horizon, &fixed, json, plot.as_deref())
        }
        Some(Command::Predict { model, data, sequence, frame, beams, horizon, json }) => {
            predict(&model, &data, &Request { sequence: sequence.as_deref(), frame, beams, horizon, json })
        }
        Some(Command::Quantize { model, data, weights, out, json }) => {
            quantize::run(&model, &data, &weights, &out, json)
        }
        Some(Command::Inspect { model, json }) => inspect::run(&model, json),
        Some(Command::Bench { json, epochs }) => crate::bench::run(json, check::at_least("epochs", epochs, 1)?),
        Some(Command::Plan(a)) => plan::plan(&a),
        Some(Command::PlanBeams(a)) => plan::plan_beams(&a),
        Some(Command::Coop(a)) => plan::coop(&a),
        Some(Command::Experiment { which }) => run_experiment(which, quiet),
        Some(Command::Report { common, real_cad120, real }) => run_report(common, real_cad120, real, quiet),
        Some(Command::Import(args)) => interop::import(&args),
        Some(Command::Export(args)) => interop::export(&args),
        Some(Command::Upgrade(args)) => upgrade::run(&args),
        Some(Command::CheckData { data, strict }) => data_args::check_data(&data, strict),
        Some(Command::Tune(args)) => tune::run(&args, quiet),
    }
}

fn default_train() -> TrainArgs {
    use clap::FromArgMatches;
    let cmd = <TrainArgs as clap::Args>::augment_args(clap::Command::new("defaults"));
    // Parsing no arguments yields every default; it cannot fail.
    TrainArgs::from_arg_matches(&cmd.get_matches_from(["defaults"])).unwrap_or_else(|_| unreachable!())
}

/// True when `path` is `-`, standard output.
pub(crate) fn is_stdout(path: &Path) -> bool {
    path == Path::new("-")
}

/// Prints a command's result: `value` as JSON with `json`, else the text `text` gives; on standard error when
/// standard output carries the command's own output file (`--out -`), so the two never mix.
pub(crate) fn emit<T: Serialize>(json: bool, to_stderr: bool, value: &T, text: impl FnOnce() -> String) {
    let out = if json {
        match serde_json::to_string_pretty(value) {
            Ok(s) => s,
            Err(e) => format!("cannot serialise the result: {e}"),
        }
    } else {
        text()
    };
    if to_stderr { eprintln!("{out}") } else { println!("{out}") }
}

fn print_json<T: Serialize>(v: &T) {
    match serde_json::to_string_pretty(v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("cannot serialise the report: {e}"),
    }
}

/// How the command reports progress: the mode from `-q`/`-v` and the terminal, the status-line interval.
#[derive(Clone, Copy, Debug)]
pub struct Reporting {
    /// Bars, lines, every epoch or nothing.
    pub mode: Mode,
    /// Interval of the status lines without a terminal.
    pub every: Duration,
}

impl Reporting {
    /// A tracker for the command `label`.
    pub fn progress(&self, label: &str) -> Progress {
        Progress::new(self.mode, label, self.every)
    }
}

/// `--temperature fit` needs the validation split it is fitted on.
fn check_temperature(mode: TemperatureMode, cfg: &TrainConfig) -> Result<(), AppError> {
    if mode == TemperatureMode::Fit && cfg.val_fraction == 0.0 {
        return Err(check::bad_flag(
            "temperature",
            "fit",
            "is fitted on the validation split, and --val-fraction 0 holds none out",
        ));
    }
    Ok(())
}

/// `--temperature fit` on data: every validation split it is fitted on must give a window
/// ([`crate::calibrate::fit_data_problem`]), checked before any training.
fn check_temperature_data(
    mode: TemperatureMode,
    ds: &Dataset,
    cfg: &TrainConfig,
    folds: Option<usize>,
) -> Result<(), AppError> {
    if mode != TemperatureMode::Fit {
        return Ok(());
    }
    match crate::calibrate::fit_data_problem(ds, cfg, folds)? {
        Some(why) => Err(check::bad_flag("temperature", "fit", why)),
        None => Ok(()),
    }
}

/// Gives an anticipation model trained on all of `ds` its temperature ([`crate::calibrate::resolve_temperature`])
/// and returns the fit.
fn apply_temperature(
    owned: &mut OwnedModel,
    ds: &Dataset,
    cfg: &TrainConfig,
    mode: TemperatureMode,
) -> Result<Option<crate::calibrate::TemperatureFit>, AppError> {
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let plain = predictor_core::Model::new(owned.dims, &owned.params)
        .map_err(|e| AppError::Capacity(format!("trained model beyond capacity: {e}")))?;
    let (temperature, fit) = crate::calibrate::resolve_temperature(mode, &plain, ds, &all, cfg, &ds.name)?;
    owned.meta.temperature = temperature;
    Ok(fit)
}

/// Cross-validates with `(folds, beams, observed labels, temperature)`.
fn run_cv(
    ds: &Dataset,
    cfg: &TrainConfig,
    (folds, beams, observed, temperature): (usize, usize, ObservedLabels, TemperatureMode),
    report: &Reporting,
) -> Result<CvReport, AppError> {
    let cv = CvConfig { folds, beams, train: cfg.clone(), threads: 2, observed, temperature, ..CvConfig::default() };
    let progress = report.progress("cross-validation");
    cross_validate(ds, &cv, &|f, s| progress.epoch(&format!("fold {f}"), cfg, s))
}

fn train_all(
    ds: &Dataset,
    cfg: &TrainConfig,
    kind: ModelKind,
    checkpoint: Option<&Path>,
    report: &Reporting,
) -> Result<train::TrainedModel, AppError> {
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let progress = report.progress("training");
    let mut cb = |s: &EpochStats| progress.epoch("train", cfg, s);
    let trained = match (checkpoint, kind) {
        (Some(p), _) => train::train_resumable(kind, ds, &all, cfg, p, &mut cb),
        (None, ModelKind::Anticipation) => train::train_anticipation(ds, &all, cfg, &mut cb),
        (None, ModelKind::Intention) => train::train_intention(ds, &all, cfg, &mut cb),
    };
    Ok(trained?)
}

fn main_job(
    data: &DataArgs,
    train: &TrainArgs,
    (folds, beams, temperature): (usize, usize, TemperatureMode),
    out: &Path,
    quiet: &Reporting,
) -> Result<(), AppError> {
    let start = Instant::now();
    let cfg = train.controller_config()?;
    check_temperature(temperature, &cfg)?;
    check::beams("beams", beams)?;
    check::at_least("folds", folds, 2)?;
    check::output_folder("out", out)?;
    let ds = data.load()?;
    crate::meta::check_trainable(&ds, ModelKind::Anticipation, &data.source_name())?;
    check::training_data(&ds, &cfg, ModelKind::Anticipation, Some(folds), &data.source_name())?.warn(cfg.window);
    check_temperature_data(temperature, &ds, &cfg, Some(folds))?;
    check_temperature_data(temperature, &ds, &cfg, None)?;
    // The files are named after the data set: a name that is not a plain file name would write elsewhere.
    if ds.name.is_empty() || ds.name.contains(['/', '\\']) || ds.name.starts_with('.') {
        return Err(AppError::Input(format!(
            "{}: the data set's name `{}` cannot name the output files (a plain name without `/` is needed: set it \
             with a `# name:` line)",
            data.source_name(),
            ds.name
        )));
    }
    for suffix in [".model", ".int8.model", "-cv.json"] {
        let p = out.join(format!("{}{suffix}", ds.name));
        if p.is_dir() {
            return Err(check::bad_flag("out", out.display(), format!("{} is a folder", p.display())));
        }
    }
    println!(
        "data: {} ({} sequences, {} frames, {} features, {} labels)",
        ds.name,
        ds.sequences.len(),
        ds.num_frames(),
        ds.num_features(),
        ds.label_names.len()
    );
    let report = run_cv(&ds, &cfg, (folds, beams, ObservedLabels::Truth, temperature), quiet)?;
    print!("\n{}", report.table());
    let trained = train_all(&ds, &cfg, ModelKind::Anticipation, None, quiet)?;
    std::fs::create_dir_all(out).map_err(|error| AppError::Io { path: out.to_path_buf(), error })?;
    let meta = ModelMeta::for_training(&ds, &trained.dims, data.recipe(&ds), &cfg);
    let mut owned = OwnedModel { dims: trained.dims, params: trained.params, meta };
    apply_temperature(&mut owned, &ds, &cfg, temperature)?;
    let model_path = out.join(format!("{}.model", ds.name));
    let bytes = owned.save(&model_path)?;
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let int8 = crate::quant::quantize(&owned, &ds, &all, predictor_core::fixed::WeightKind::I8)?;
    let int8_path = out.join(format!("{}.int8.model", ds.name));
    let int8_bytes = int8.save(&int8_path)?;
    let json = serde_json::to_vec_pretty(&report).map_err(|e| AppError::Internal(format!("report: {e}")))?;
    let report_path = out.join(format!("{}-cv.json", ds.name));
    data::write_atomic(&report_path, &json)?;
    println!(
        "\nfinal model on all {} sequences: {} epochs (kept {}), wrote {} ({bytes} bytes), its int8 fixed-point \
         version {} ({int8_bytes} bytes) and {}",
        ds.sequences.len(),
        trained.history.len(),
        trained.best_epoch,
        model_path.display(),
        int8_path.display(),
        report_path.display()
    );
    if let Some(t) = owned.meta.temperature {
        println!("both blobs carry the temperature {t}");
    }
    println!("done in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// What `predict` is asked for.
struct Request<'a> {
    sequence: Option<&'a str>,
    frame: Option<usize>,
    beams: usize,
    horizon: usize,
    json: bool,
}

fn predict(model_path: &Path, data: &DataArgs, req: &Request<'_>) -> Result<(), AppError> {
    let Request { sequence, frame, beams, horizon, json } = *req;
    check::beams("beams", beams)?;
    check::horizon("horizon", horizon)?;
    let any = AnyModel::read(model_path)?;
    let model = any.core(model_path)?;
    let dims = *model.dims();
    if dims.kind != ModelKind::Anticipation {
        return Err(AppError::Input(format!("{}: predict needs an anticipation model", model_path.display())));
    }
    // The data as the model reads it (its label ids, its feature columns); every name printed is the model's.
    let meta = any.meta(model_path)?;
    let ds = data.load_for_model(&meta, &dims, model_path)?;
    let seq = match sequence {
        Some(id) => ds.sequences.iter().find(|s| s.id == id).ok_or_else(|| {
            let ids: Vec<String> = ds.sequences.iter().map(|s| s.id.clone()).collect();
            check::bad_flag(
                "sequence",
                id,
                format!("{} has no such sequence (its ids: {})", data.source_name(), crate::meta::ellipsis(&ids, 8)),
            )
        })?,
        None => {
            ds.sequences.first().ok_or_else(|| AppError::Input(format!("{} has no sequence", data.source_name())))?
        }
    };
    let t = frame.unwrap_or(seq.len() / 2);
    if t >= seq.len() {
        return Err(check::bad_flag(
            "frame",
            t,
            format!("sequence `{}` has {} frames (0..={})", seq.id, seq.len(), seq.len().saturating_sub(1)),
        ));
    }
    // `conform` gave the data exactly the model's F columns.
    let f = ds.feature_names.len();
    let mut ant = HostRunner::new(model).map_err(crate::eval::EvalError::Core)?;
    let first = match dims.context {
        predictor_core::ContextMode::Window(w) => (t + 1).saturating_sub(usize::from(w)),
        predictor_core::ContextMode::Streaming => 0,
    };
    for k in first..=t {
        ant.step(seq.frame(k, f)).map_err(crate::eval::EvalError::Core)?;
    }
    let last = u8::try_from(seq.observed_labels()[t]).ok();
    let p = ant.predict(horizon, beams, last).map_err(crate::eval::EvalError::Core)?;
    let name = |a: usize| meta.label_name(a);
    let truth: Vec<String> = (1..=horizon)
        .map(|k| seq.labels.get(t + k).map_or_else(|| crate::meta::END_NAME.to_string(), |&l| name(usize::from(l))))
        .collect();
    let beams_out: Vec<serde_json::Value> = p
        .beams
        .iter()
        .zip(&p.probs)
        .map(|(b, prob)| {
            let acts: Vec<String> = b.iter().map(|&a| name(usize::from(a))).collect();
            serde_json::json!({ "actions": acts, "probability": prob })
        })
        .collect();
    if json {
        let observed = name(usize::from(seq.labels[t]));
        print_json(&serde_json::json!({
            "sequence": seq.id, "frame": t, "observed": observed, "truth": truth, "beams": beams_out, "mass": p.mass,
        }));
        return Ok(());
    }
    println!("sequence {} after frame {t} (observed: {}):", seq.id, name(usize::from(seq.labels[t])));
    println!("  truth            {}", truth.join(" "));
    for (i, (b, prob)) in p.beams.iter().zip(&p.probs).enumerate() {
        let acts: Vec<String> = b.iter().map(|&a| name(usize::from(a))).collect();
        println!("  beam {:>2}  p={prob:.4}  {}", i + 1, acts.join(" "));
    }
    println!("  mass of the {} beams: {:.4}", p.beams.len(), p.mass);
    Ok(())
}
