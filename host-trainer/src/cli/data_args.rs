//! Where a command's data comes from: a built-in generator or files in one of the supported formats.

use crate::data::{self, DEFAULT_MAX_INPUT_BYTES, Dataset, FeatureSet};
use crate::error::AppError;
use crate::meta::ModelMeta;
use clap::{Args, ValueEnum};
use predictor_core::Dims;
use std::path::{Path, PathBuf};

/// The built-in synthetic data sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Builtin {
    /// CAD-120-like: 4 subjects x 10 activities x 3, 15-40 steps at 5 Hz, 10 sub-activities, 32 features.
    Cad120Like,
    /// ACTICIPATE-like: 120 trials of about 220 frames at 120 Hz, 6 actions, joint and gaze features.
    ActicipateLike,
}

/// Data selection shared by every command that reads data.
#[derive(Args, Clone, Debug)]
pub struct DataArgs {
    /// A CSV file in the interchange format (`sequence,frame,label[,group],<features...>`).
    #[arg(long, value_name = "FILE", group = "source")]
    pub data: Option<PathBuf>,
    /// A built-in synthetic data set (the default source: cad120-like).
    #[arg(long, value_enum, group = "source")]
    pub builtin: Option<Builtin>,
    /// A CAD-120 annotation/skeleton directory (`labeling.txt`, `activityLabel.txt`, `<video>.txt`).
    #[arg(long, value_name = "DIR", group = "source")]
    pub cad120_skeleton: Option<PathBuf>,
    /// A CAD-120 segment-feature directory (`features_binary_svm_format`, `<video>_<segment>.txt`).
    #[arg(long, value_name = "DIR", group = "source")]
    pub cad120_segments: Option<PathBuf>,
    /// The CAD-120 annotation folder (of `Subject<N>_annotations/<activity>/activityLabel.txt` and `labeling.txt`):
    /// with --cad120-segments, each video's subject is its fold group (found beside the segment folder, in it, its
    /// parent or grandparent, when not given); with `check-data`, the files the data is cross-checked against.
    #[arg(long, value_name = "DIR")]
    pub cad120_annotations: Option<PathBuf>,
    /// ACTICIPATE-style trials: one CSV with a trial column, or a directory of per-trial CSVs.
    #[arg(long, value_name = "PATH", group = "source")]
    pub acticipate: Option<PathBuf>,
    /// Frame rate in Hz of a CSV file of frames without a `# rate_hz:` line (5 for CAD-120-like data); segment data
    /// (index column `segment`) has none.
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    pub rate_hz: Option<f32>,
    /// Seed of the built-in generator.
    #[arg(long, default_value_t = 0)]
    pub data_seed: u64,
    /// Keep only feature columns whose names start with one of these prefixes (comma-separated, e.g. `gaze_,joint_`).
    #[arg(long, value_delimiter = ',', value_name = "PREFIX,...")]
    pub features: Vec<String>,
    /// Build the columns from the data's blocks: a named set (`skeleton`, `skeleton+objects`, `paper`) or a spec such
    /// as `skel+max(obj)` (`max(family)`/`mean(family)` pool a family over its slots); see the README's table.
    #[arg(long, value_name = "SET", conflicts_with = "features", value_parser = parse_feature_set)]
    pub feature_set: Option<FeatureSet>,
    /// Append the one-hot of each frame's label to its features (the authors' code feeds the past label).
    #[arg(long)]
    pub label_onehot: bool,
    /// The data's label names in id order, comma-separated (a name holding a comma in double quotes), for a CSV
    /// file (`--data`) or ACTICIPATE trials: label cells may then be these names or integer ids below their count,
    /// and the list overrides the file's `# labels:` line.
    #[arg(long, value_name = "NAME,...")]
    pub labels: Option<String>,
    /// The largest data file read, in MiB (each file; a longer one is refused before it is read whole).
    #[arg(long, value_name = "MIB", default_value_t = DEFAULT_MAX_INPUT_BYTES >> 20)]
    pub max_input_mib: u64,
}

impl Default for DataArgs {
    /// The options of a command line that names no data: the built-in default source, no selection.
    fn default() -> Self {
        DataArgs {
            data: None,
            builtin: None,
            cad120_skeleton: None,
            cad120_segments: None,
            cad120_annotations: None,
            acticipate: None,
            rate_hz: None,
            data_seed: 0,
            features: Vec::new(),
            feature_set: None,
            label_onehot: false,
            labels: None,
            max_input_mib: DEFAULT_MAX_INPUT_BYTES >> 20,
        }
    }
}

impl DataArgs {
    /// The options that read the CSV file `path` with nothing else: no column selection, labels or rate, the input
    /// limit of `self` (for a second data set beside the main one, such as `report --real-cad120`).
    pub fn only_file(&self, path: &std::path::Path) -> DataArgs {
        DataArgs { data: Some(path.to_path_buf()), max_input_mib: self.max_input_mib, ..DataArgs::default() }
    }

    /// True when no data source is named (no file, directory or `--builtin`).
    pub fn names_no_source(&self) -> bool {
        self.data.is_none()
            && self.builtin.is_none()
            && self.cad120_skeleton.is_none()
            && self.cad120_segments.is_none()
            && self.acticipate.is_none()
    }

    /// True when the data is the unmodified built-in `which` (named or by default when `default` is `which`): no
    /// feature selection, no label one-hot.
    pub fn is_plain_builtin(&self, which: Builtin, default: Builtin) -> bool {
        let source = if self.names_no_source() { Some(default) } else { self.builtin };
        source == Some(which) && self.features.is_empty() && self.feature_set.is_none() && !self.label_onehot
    }

    /// [`DataArgs::load`], with the built-in `default` when no source is named.
    pub fn load_or(&self, default: Builtin) -> Result<Dataset, AppError> {
        if self.names_no_source() { DataArgs { builtin: Some(default), ..self.clone() }.load() } else { self.load() }
    }

    /// The `--labels` list, parsed and checked (refused for a source whose labels are not cells of a file, and for
    /// an empty list, an empty name or a name given twice); `None` when the flag is not given. Every command that
    /// reads data checks it before loading ([`DataArgs::load`] does).
    pub fn label_list(&self) -> Result<Option<Vec<String>>, AppError> {
        let Some(text) = &self.labels else { return Ok(None) };
        let usage = |m: String| Err(AppError::Usage(format!("--labels: {m}")));
        if self.data.is_none() && self.acticipate.is_none() {
            return usage(format!(
                "names the labels of a CSV file (--data) or of ACTICIPATE trials (--acticipate); {} names its own",
                self.source_name()
            ));
        }
        let names: Vec<String> = match data::csv::split_record(text) {
            Ok(cells) => cells.into_iter().map(|c| c.into_owned()).collect(),
            Err(e) => return usage(e),
        };
        if names.len() > usize::from(u16::MAX) + 1 {
            return usage(format!("{} names do not fit 16-bit label ids", names.len()));
        }
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return usage(format!("name {} is empty (give the names in id order: a,b,c)", i + 1));
            }
            if names[..i].contains(n) {
                return usage(format!("`{n}` is listed twice"));
            }
        }
        Ok(Some(names))
    }

    /// The data source as messages name it: the file or directory, the `--builtin` flag, or the default built-in
    /// data set.
    pub fn source_name(&self) -> String {
        let name = |b: Builtin| b.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default();
        let path =
            [&self.data, &self.cad120_skeleton, &self.cad120_segments, &self.acticipate].into_iter().flatten().next();
        match (path, self.builtin) {
            (Some(p), _) => data::shown_path(p).display().to_string(),
            (None, Some(b)) => format!("--builtin {}", name(b)),
            (None, None) => format!("the built-in {} data (no data source named)", name(Builtin::Cad120Like)),
        }
    }

    /// Loads the data and conforms it to the model at `model` (metadata `meta`, dimensions `dims`) by name:
    /// [`ModelMeta::conform`], so every later step sees the model's label ids and feature columns.
    pub fn load_for_model(&self, meta: &ModelMeta, dims: &Dims, model: &Path) -> Result<Dataset, AppError> {
        let ds = self.load()?;
        meta.conform(&ds, dims, &self.source_name(), &model.display().to_string())
    }

    /// The files and folders this selection reads, with their flags (for the check that no output overwrites one).
    pub fn input_paths(&self) -> Vec<(&'static str, &Path)> {
        let named = [
            ("data", &self.data),
            ("cad120-skeleton", &self.cad120_skeleton),
            ("cad120-segments", &self.cad120_segments),
            ("acticipate", &self.acticipate),
        ];
        named.into_iter().filter_map(|(flag, p)| p.as_deref().map(|p| (flag, p))).collect()
    }

    /// Checks the options that need no data: the `--labels` list, `--rate-hz`, the `--features` prefixes. [`load`]
    /// calls it first.
    ///
    /// [`load`]: DataArgs::load
    pub fn check(&self) -> Result<(), AppError> {
        self.label_list()?;
        if let Some(r) = self.rate_hz {
            super::check::positive("rate-hz", r)?;
            // The other sources fix their own rate (CAD-120 skeletons resampled to 5 Hz) or have none (segments).
            if self.data.is_none() && self.acticipate.is_none() {
                return Err(AppError::Usage(
                    "--rate-hz applies to a CSV of frames (--data) or ACTICIPATE trials (--acticipate) only".into(),
                ));
            }
        }
        if let Some(i) = self.features.iter().position(String::is_empty) {
            return Err(AppError::Usage(format!("--features: prefix {} is empty", i + 1)));
        }
        self.max_input_bytes()?;
        Ok(())
    }

    /// `--max-input-mib` in bytes (at least 1 MiB, at most what a 64-bit length holds).
    pub(crate) fn max_input_bytes(&self) -> Result<u64, AppError> {
        self.max_input_mib.checked_mul(1 << 20).filter(|&b| b > 0).ok_or_else(|| {
            super::check::bad_flag("max-input-mib", self.max_input_mib, "must be at least 1 (and below 2^44)")
        })
    }

    /// Loads, selects and validates the data set.
    pub fn load(&self) -> Result<Dataset, AppError> {
        self.check()?;
        let labels = self.label_list()?;
        let max = self.max_input_bytes()?;
        let ds = if let Some(p) = &self.data {
            let opts = data::CsvOptions { rate_hz: self.rate_hz, labels, max_input_bytes: max, ..Default::default() };
            data::read_csv(p, &opts)?
        } else if let Some(d) = &self.cad120_skeleton {
            let opts = data::cad120::Cad120Options { max_input_bytes: max, ..Default::default() };
            data::load_cad120_skeleton(d, &opts)?
        } else if let Some(d) = &self.cad120_segments {
            // The skeleton and the object slots, and the subjects as groups so that folds are by subject.
            let activity_labels = self.cad120_annotations.clone().or_else(|| data::cad120::find_activity_labels(d));
            if activity_labels.is_none() {
                eprintln!(
                    "warning: no activityLabel.txt in or beside {} (give --cad120-annotations DIR): without subjects, \
                     folds are by video",
                    d.display()
                );
            }
            let opts = data::cad120::Cad120SegmentOptions {
                features: data::SegmentFeatures::SkeletonAndObjects,
                activity_labels,
                max_input_bytes: max,
                ..Default::default()
            };
            data::load_cad120_segments(d, &opts)?
        } else if let Some(p) = &self.acticipate {
            let mut opts = data::ActicipateOptions { max_input_bytes: max, ..Default::default() };
            if let Some(r) = self.rate_hz {
                opts.rate_hz = r;
            }
            if labels.is_some() {
                opts.labels = labels;
            }
            data::load_acticipate(p, &opts)?
        } else {
            builtin(self.builtin.unwrap_or(Builtin::Cad120Like), self.data_seed)
        };
        let ds = if self.features.is_empty() {
            ds
        } else {
            let joined = self.features.join(",");
            ds.select_features(&self.features).map_err(|e| {
                AppError::Usage(format!("--features {joined}: in {}, {}", self.source_name(), e.message))
            })?
        };
        let ds = match &self.feature_set {
            Some(set) => set.apply(&ds).map_err(|e| {
                AppError::Usage(format!("--feature-set {set}: in {}, {}", self.source_name(), e.message))
            })?,
            None => ds,
        };
        let ds = if self.label_onehot { ds.with_label_onehot() } else { ds };
        ds.validate()?;
        Ok(ds)
    }
}

impl DataArgs {
    /// The recipe of the feature columns this selection builds from `ds` (written into a trained model's blob).
    pub fn recipe(&self, ds: &Dataset) -> crate::meta::Recipe {
        let source = if let Some(p) = &self.data {
            format!("csv:{}", p.display())
        } else if let Some(d) = &self.cad120_skeleton {
            format!("cad120-skeleton:{}", d.display())
        } else if let Some(d) = &self.cad120_segments {
            format!("cad120-segments:{}", d.display())
        } else if let Some(p) = &self.acticipate {
            format!("acticipate:{}", p.display())
        } else {
            let which = self.builtin.unwrap_or(Builtin::Cad120Like);
            let name = which.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default();
            format!("builtin:{name}:seed={}", self.data_seed)
        };
        crate::meta::Recipe {
            source,
            rate_hz: ds.step.rate_hz(),
            select_prefixes: self.features.clone(),
            label_onehot: self.label_onehot,
            feature_set: self.feature_set.as_ref().map(FeatureSet::to_string),
            extra: Default::default(),
        }
    }
}

/// `anticipate check-data`: the annotation tree's summary and quirks, then the cross-check of the data against it
/// (every video that differs, named); with `strict`, a difference is an error.
pub fn check_data(data: &DataArgs, strict: bool) -> Result<(), AppError> {
    if data.names_no_source() {
        return Err(AppError::Usage(
            "check-data: name the segment data (--data segments.csv or --cad120-segments DIR)".into(),
        ));
    }
    let root = data
        .cad120_annotations
        .clone()
        .or_else(|| data.cad120_segments.as_deref().and_then(data::cad120::find_activity_labels))
        .ok_or_else(|| {
            AppError::Usage(
                "check-data: give --cad120-annotations DIR (the folder of the Subject<N>_annotations folders)".into(),
            )
        })?;
    let ann = data::cad120::read_cad120_annotations(&root, data.max_input_bytes()?)?;
    let ds = data.load()?;
    let check = data::cad120::cross_check_segments(&ds, &ann);
    print!("{ann}{check}");
    if strict && !check.is_consistent() {
        return Err(AppError::Input(format!(
            "{} videos differ between {} and {}",
            check.differences.len(),
            data.source_name(),
            root.display()
        )));
    }
    Ok(())
}

/// Clap's parser of `--feature-set`: a named set or a spec, refused with the reason before anything runs.
fn parse_feature_set(text: &str) -> Result<FeatureSet, String> {
    FeatureSet::parse(text)
}

/// A built-in data set.
pub fn builtin(which: Builtin, seed: u64) -> Dataset {
    match which {
        Builtin::Cad120Like => data::cad120_like(&data::Cad120LikeConfig { seed, ..Default::default() }),
        Builtin::ActicipateLike => data::acticipate_like(&data::ActicipateLikeConfig { seed, ..Default::default() }),
    }
}
