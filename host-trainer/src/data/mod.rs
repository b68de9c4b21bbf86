//! Data sets: the in-memory shape every loader produces and every consumer reads.
//!
//! A [`Dataset`] is a list of labelled [`Sequence`]s of frames with named features. Loaders for the CSV interchange
//! format, CAD-120 and ACTICIPATE-style trials, and the built-in synthetic generators all produce this shape.
//!
//! * [`csv`]: the CSV interchange format ([`read_csv`], [`parse_csv`], [`write_csv`]).
//! * [`cad120`]: CAD-120 skeleton annotations and segment features ([`load_cad120_skeleton`],
//!   [`load_cad120_segments`]), and a writer of the skeleton layout.
//! * [`acticipate`]: ACTICIPATE-style gaze and body trials ([`load_acticipate`]).
//! * [`synth`]: seeded synthetic data sets ([`cad120_like`], [`acticipate_like`], [`synth::cad120_pose_like`]).
//! * Methods on [`Dataset`]: [`Dataset::validate`], [`Dataset::select_features`], [`Dataset::feature_groups`],
//!   [`Dataset::with_label_onehot`], [`Dataset::groups`], [`Dataset::folds`].
//!
//! Every loader reads a file whole and refuses one over its options' `max_input_bytes` (default
//! [`DEFAULT_MAX_INPUT_BYTES`], 64 MiB): a regular file by its length, before reading it; a device, a pipe or
//! standard input as soon as more than the limit has arrived. So `/dev/zero` or a wrong file fails fast instead of
//! filling the memory. The path `-` is standard input for a file (CSV, ACTICIPATE trials), and
//! standard output for the writers.

use std::fmt;
use std::path::PathBuf;

pub mod acticipate;
pub mod cad120;
pub mod csv;
pub mod feature_set;
pub mod synth;

mod fsutil;
pub use fsutil::DEFAULT_MAX_INPUT_BYTES;
#[cfg(test)]
pub(crate) use fsutil::format_size;
pub(crate) use fsutil::{RAISE_INPUT_LIMIT, is_stdio, read_bounded, shown_path, text_from_bytes, write_atomic};
mod ops;

pub use acticipate::{ACTIONS, ActicipateOptions, load_acticipate};
pub use cad120::{
    Cad120Options, Cad120SegmentOptions, SUB_ACTIVITIES, SegmentFeatures, load_cad120_segments, load_cad120_skeleton,
};
pub use csv::{CsvOptions, parse_csv, read_csv, write_csv};
pub use feature_set::FeatureSet;
pub use synth::{ActicipateLikeConfig, Cad120LikeConfig, acticipate_like, cad120_like};

/// One recorded sequence (a CAD-120 video, an ACTICIPATE trial): frames of features, each with a label.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    /// Identifier from the source (video id, trial id, or the CSV `sequence` column).
    pub id: String,
    /// Group used to form cross-validation folds (the subject), when the source names one.
    pub group: Option<String>,
    /// Frames x features, row-major: frame `t` is `features[t * F .. (t + 1) * F]`.
    pub features: Vec<f32>,
    /// The label id of each frame (an index into [`Dataset::label_names`]).
    pub labels: Vec<u16>,
    /// The labels as the robot observed them, when they are not the truth: a recognizer's guess of each frame's
    /// label (`None`: the observed labels are `labels`). The decoder's last observed label reads these, and the label
    /// one-hot columns are built from them ([`Dataset::with_label_onehot`], [`crate::recognize`]); the targets and
    /// every score read `labels`.
    pub observed: Option<Vec<u16>>,
}

impl Sequence {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True when the sequence has no frames.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The labels as observed: [`Sequence::observed`] when set, else the true labels.
    pub fn observed_labels(&self) -> &[u16] {
        self.observed.as_deref().unwrap_or(&self.labels)
    }

    /// The features of frame `t`, given the data set's feature count.
    pub fn frame(&self, t: usize, num_features: usize) -> &[f32] {
        &self.features[t * num_features..(t + 1) * num_features]
    }
}

/// What one time step of a sequence is. Windows and horizons count steps either way; only what a step lasts differs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// A frame sampled at a fixed rate in Hz (5 for CAD-120 resampled, 120 for ACTICIPATE).
    Frame {
        /// The frame rate in Hz.
        rate_hz: f32,
    },
    /// A segment: one sub-activity of its own duration (CAD-120's segment features). A horizon counts segments, and
    /// a step has no duration in seconds.
    Segment,
}

impl Step {
    /// Frames at `rate_hz`.
    pub fn frames(rate_hz: f32) -> Step {
        Step::Frame { rate_hz }
    }

    /// The frame rate, when steps are frames.
    pub fn rate_hz(self) -> Option<f32> {
        match self {
            Step::Frame { rate_hz } => Some(rate_hz),
            Step::Segment => None,
        }
    }

    /// The unit's name in messages and reports (`frame` or `segment`).
    pub fn unit(self) -> &'static str {
        match self {
            Step::Frame { .. } => "frame",
            Step::Segment => "segment",
        }
    }
}

impl std::fmt::Display for Step {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Step::Frame { rate_hz } => write!(f, "frames at {rate_hz} Hz"),
            Step::Segment => f.write_str("segments"),
        }
    }
}

/// A labelled data set.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// A short name for reports ("cad120-like", a file name, ...).
    pub name: String,
    /// What a step of a sequence is: a frame at a rate, or a segment.
    pub step: Step,
    /// Feature column names; their prefixes (`gaze_`, `joint_`, ...) define feature groups.
    pub feature_names: Vec<String>,
    /// Label names; a label id is an index into this list.
    pub label_names: Vec<String>,
    /// The sequences.
    pub sequences: Vec<Sequence>,
}

/// A data error that names where it happened: file, line and field when known. A path of `-` (standard input) is
/// shown as `<stdin>`.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    /// The file being read, if any.
    pub path: Option<PathBuf>,
    /// 1-based line number, if any.
    pub line: Option<usize>,
    /// The field or column, if any.
    pub field: Option<String>,
    /// What was wrong.
    pub message: String,
}

impl DataError {
    /// An error with only a message.
    pub fn new(message: impl Into<String>) -> Self {
        DataError { path: None, line: None, field: None, message: message.into() }
    }
    /// Attach the file.
    pub fn at_path(mut self, path: impl Into<PathBuf>) -> Self {
        self.path = Some(path.into());
        self
    }
    /// Attach the 1-based line.
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }
    /// Attach the field or column name.
    pub fn at_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.path.as_deref().map(fsutil::shown_path);
        match (&path, self.line) {
            (Some(p), Some(l)) => write!(f, "{}:{}: ", p.display(), l)?,
            (Some(p), None) => write!(f, "{}: ", p.display())?,
            (None, Some(l)) => write!(f, "line {}: ", l)?,
            (None, None) => {}
        }
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for DataError {}
