//! The one error type the CLI prints: every failure names its file (and line or field) when it has one.

use crate::data::DataError;
use crate::eval::EvalError;
use crate::train::TrainError;
use std::fmt;
use std::path::PathBuf;

/// Any failure of a host command.
#[derive(Debug)]
pub enum AppError {
    /// A data file or data set problem (carries its own file, line and field).
    Data(DataError),
    /// Training refused or failed.
    Train(TrainError),
    /// Evaluation refused.
    Eval(EvalError),
    /// A model blob that does not load.
    Model {
        /// The blob's file.
        path: PathBuf,
        /// Why.
        error: predictor_core::LoadError,
    },
    /// A model that the controller's capacities cannot hold (refused at export).
    Capacity(String),
    /// A file that cannot be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// A bad command-line request.
    Usage(String),
    /// A safetensors file or name map that does not import (carries its own file and tensor).
    Interop(crate::interop::InteropError),
    /// Input files that do not fit each other (data that a model cannot read, a label named like END).
    Input(String),
    /// A failure of this program rather than of its input (a worker thread that did not finish).
    Internal(String),
}

/// Exit status of a run that succeeded.
pub const EXIT_OK: u8 = 0;
/// Exit status of a run refused for its input: a data, model or other file that is wrong or cannot be read or
/// written, or a failure while working.
pub const EXIT_INPUT: u8 = 1;
/// Exit status of a run refused for its command line: an unknown flag, a value out of its range, options that
/// contradict each other or exceed a capacity (clap's own parse errors exit with the same status).
pub const EXIT_USAGE: u8 = 2;

impl AppError {
    /// The process exit status for this error: [`EXIT_USAGE`] for a command-line error, else [`EXIT_INPUT`].
    pub fn exit_code(&self) -> u8 {
        match self {
            AppError::Usage(_) => EXIT_USAGE,
            _ => EXIT_INPUT,
        }
    }
}

impl fmt::Display for AppError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AppError::Data(e) => write!(f, "{e}"),
            AppError::Train(e) => write!(f, "{e}"),
            AppError::Eval(e) => write!(f, "{e}"),
            AppError::Model { path, error: predictor_core::LoadError::UnsupportedVersion(1) } => write!(
                f,
                "{}: a model blob of format version 1, which this version no longer reads: convert it with \
                 `anticipate upgrade {} NEW --labels a,b,...` (the label names in id order)",
                path.display(),
                path.display()
            ),
            AppError::Model { path, error } => write!(f, "{}: not a usable model blob: {error}", path.display()),
            AppError::Capacity(m) => write!(f, "{m}"),
            AppError::Io { path, error } => write!(f, "{}: {error}", path.display()),
            AppError::Usage(m) => write!(f, "{m}"),
            AppError::Interop(e) => write!(f, "{e}"),
            AppError::Input(m) => write!(f, "{m}"),
            AppError::Internal(m) => write!(f, "internal error: {m}"),
        }
    }
}

impl std::error::Error for AppError {}

impl From<DataError> for AppError {
    fn from(e: DataError) -> Self {
        AppError::Data(e)
    }
}
impl From<TrainError> for AppError {
    fn from(e: TrainError) -> Self {
        AppError::Train(e)
    }
}
impl From<EvalError> for AppError {
    fn from(e: EvalError) -> Self {
        AppError::Eval(e)
    }
}
impl From<crate::interop::InteropError> for AppError {
    fn from(e: crate::interop::InteropError) -> Self {
        AppError::Interop(e)
    }
}
