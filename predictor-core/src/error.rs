//! Error values of the core. Every fallible call returns one of these; nothing in the core panics.

use crate::format::envelope::EnvelopeError;
use core::fmt;

/// A dimension or field named in an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Input features per frame, F.
    Features,
    /// Embedding size, E.
    Embed,
    /// LSTM hidden size, H.
    Hidden,
    /// Vocabulary size, V.
    Vocab,
    /// Encoding window, W.
    Window,
    /// Beam width, K.
    Beams,
    /// Prediction horizon, N.
    Horizon,
    /// Model kind byte.
    ModelKind,
    /// Scalar kind byte.
    ScalarKind,
    /// Embedding activation byte.
    Activation,
    /// Flags byte.
    Flags,
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Field::Features => "features",
            Field::Embed => "embed",
            Field::Hidden => "hidden",
            Field::Vocab => "vocab",
            Field::Window => "window",
            Field::Beams => "beams",
            Field::Horizon => "horizon",
            Field::ModelKind => "model kind",
            Field::ScalarKind => "scalar kind",
            Field::Activation => "activation",
            Field::Flags => "flags",
        };
        f.write_str(name)
    }
}

/// Why a model blob was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadError {
    /// The blob is shorter than its header, or than the payload the header announces.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes present.
        got: usize,
    },
    /// The first four bytes are not the format's magic.
    BadMagic,
    /// A format version this core does not read.
    UnsupportedVersion(u16),
    /// A header byte that names no known value.
    UnknownValue {
        /// Which header field.
        field: Field,
        /// Its value.
        value: u8,
    },
    /// A dimension that must be positive is zero.
    ZeroDimension(Field),
    /// A dimension beyond this build's capacity.
    DimensionTooLarge {
        /// Which dimension.
        field: Field,
        /// Its value.
        value: usize,
        /// The capacity.
        capacity: usize,
    },
    /// Dimensions that contradict each other (for example an END action in a one-action vocabulary).
    InconsistentDimensions(Field),
    /// The CRC-32 over header and payload does not match the stored one.
    Checksum {
        /// Stored in the header.
        stored: u32,
        /// Computed over the bytes.
        computed: u32,
    },
    /// A fixed-point weight area whose leading bytes (formats, layout) are invalid.
    Payload,
    /// The payload holds a different number of weights than the dimensions imply.
    ParamCount {
        /// Implied by the dimensions.
        expected: usize,
        /// Found in the payload.
        got: usize,
    },
    /// A weight is NaN or infinite.
    NonFinite {
        /// Index of the first such weight in the flat layout.
        index: usize,
    },
    /// The caller's weight buffer is too small for the model.
    BufferTooSmall {
        /// Weights needed.
        needed: usize,
        /// Buffer length.
        got: usize,
    },
    /// Bytes after the payload.
    TrailingBytes,
    /// The blob holds weights of another scalar kind than the loader reads (a fixed-point blob given to the float
    /// loader, or the reverse).
    ScalarKindMismatch {
        /// The blob's scalar kind.
        found: crate::format::kinds::ScalarKind,
    },
    /// Weights of another length in bytes than the dimensions and scalar kind imply.
    PayloadLength {
        /// Implied by the dimensions.
        expected: usize,
        /// Present.
        got: usize,
    },
    /// A fixed-point layer's bias shift beyond 15.
    BadBiasShift {
        /// The layer, in payload order (see `fixed::model::BIAS_NAMES`).
        block: u8,
    },
    /// A section record that is malformed, or a known section whose body breaks its rule ([`crate::format::sections`]).
    Section {
        /// The record's kind code.
        kind: u16,
        /// The record's offset from the blob's start.
        offset: usize,
        /// What is wrong.
        fault: crate::format::kinds::SectionFault,
    },
    /// The blob does not start on a 4-byte boundary, so its f32 weights cannot be read in place (load it by copying,
    /// [`crate::format::load`], or place it aligned).
    Misaligned,
    /// A temperature outside [`crate::temperature::MIN_TEMPERATURE`]`..=`[`crate::temperature::MAX_TEMPERATURE`]
    /// given to `with_temperature` (a blob's own is a [`LoadError::Section`] fault).
    Temperature,
    /// A fixed-point layer's requantization shifts out of their documented ranges (`L <= 18`, `17 <= S <= 32`).
    BadRequant {
        /// The layer, in payload order (see `fixed::model::MATRIX_NAMES`).
        block: u8,
        /// The row (0: the shifts are the layer's).
        row: usize,
    },
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LoadError::Truncated { needed, got } => write!(f, "blob truncated: needs {needed} bytes, has {got}"),
            LoadError::BadMagic => write!(f, "not a model blob (bad magic)"),
            LoadError::UnsupportedVersion(v) => {
                write!(f, "unsupported format version {v} (this core reads {})", crate::format::kinds::FORMAT_VERSION)
            }
            LoadError::UnknownValue { field, value } => write!(f, "unknown {field} value {value}"),
            LoadError::ZeroDimension(d) => write!(f, "dimension {d} is zero"),
            LoadError::DimensionTooLarge { field, value, capacity } => {
                write!(f, "dimension {field} = {value} exceeds the capacity {capacity}")
            }
            LoadError::InconsistentDimensions(d) => write!(f, "dimension {d} is inconsistent with the others"),
            LoadError::Checksum { stored, computed } => {
                write!(f, "checksum mismatch: stored {stored:08x}, computed {computed:08x}")
            }
            LoadError::Payload => write!(f, "the weights are not a valid fixed-point layout"),
            LoadError::ParamCount { expected, got } => {
                write!(f, "payload holds {got} weights, dimensions imply {expected}")
            }
            LoadError::NonFinite { index } => write!(f, "weight {index} is not finite"),
            LoadError::BufferTooSmall { needed, got } => {
                write!(f, "weight buffer holds {got} values, model needs {needed}")
            }
            LoadError::TrailingBytes => write!(f, "bytes after the payload"),
            LoadError::ScalarKindMismatch { found } => {
                write!(f, "the blob holds {found:?} weights, which this loader does not read")
            }
            LoadError::PayloadLength { expected, got } => {
                write!(f, "the weights take {got} bytes, the dimensions imply {expected}")
            }
            LoadError::BadBiasShift { block } => {
                let name = crate::fixed::layout::BIAS_NAMES.get(usize::from(block)).copied().unwrap_or("?");
                write!(f, "shift of {name} is beyond {}", crate::fixed::layout::MAX_BIAS_SHIFT)
            }
            LoadError::Section { kind, offset, fault } => {
                use crate::format::kinds::{SectionFault, SectionKind};
                match SectionKind::from_code(kind) {
                    Some(k) => write!(f, "{} section at byte {offset}: ", k.name())?,
                    None => write!(f, "section of kind {kind} at byte {offset}: ")?,
                }
                match fault {
                    SectionFault::Truncated => write!(f, "runs past the end of the blob"),
                    SectionFault::Checksum => write!(f, "checksum mismatch"),
                    SectionFault::Padding => write!(f, "a reserved or padding byte is not zero"),
                    SectionFault::ZeroKind => write!(f, "kind 0 is invalid"),
                    SectionFault::Duplicate => write!(f, "appears twice"),
                    SectionFault::Count { expected, got } => {
                        write!(f, "lists {got} names, the model has {expected}")
                    }
                    SectionFault::Body => write!(f, "malformed body"),
                }
            }
            LoadError::Misaligned => write!(f, "the blob is not 4-byte aligned; its weights cannot be read in place"),
            LoadError::Temperature => write!(
                f,
                "a temperature must lie in {}..={}",
                crate::temperature::MIN_TEMPERATURE,
                crate::temperature::MAX_TEMPERATURE
            ),
            LoadError::BadRequant { block, row } => {
                let name = crate::fixed::layout::MATRIX_NAMES.get(usize::from(block)).copied().unwrap_or("?");
                write!(f, "requantization of {name} row {row} is out of range")
            }
        }
    }
}

/// Why a call on a loaded model failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// A frame with the wrong number of features.
    FrameLength {
        /// The model's F.
        expected: usize,
        /// The frame's length.
        got: usize,
    },
    /// A frame holds NaN or an infinity.
    NonFiniteFrame {
        /// Index of the first such feature.
        index: usize,
    },
    /// A request beyond a capacity or out of range (beam width, horizon, window).
    OutOfRange {
        /// Which request.
        field: Field,
        /// The value asked for.
        value: usize,
        /// The largest value allowed.
        max: usize,
    },
    /// The call needs the other model kind (an intention model given to the anticipator, or the reverse).
    WrongModelKind,
    /// An action id outside the vocabulary (for example the last observed action).
    ActionOutOfRange {
        /// The id.
        action: usize,
        /// The vocabulary size.
        vocab: usize,
    },
    /// The model decodes from the last observed action and none was given.
    MissingFirstAction,
    /// The arithmetic overflowed to NaN or an infinity (weights or inputs of extreme magnitude). The encoder state
    /// is left as it was before the failing call.
    NonFiniteState,
    /// A model blob failed to load or to encode.
    Load(LoadError),
    /// An output buffer too small for the result.
    BufferTooSmall {
        /// Elements needed.
        needed: usize,
        /// Elements available.
        got: usize,
    },
}

impl From<EnvelopeError> for LoadError {
    fn from(e: EnvelopeError) -> Self {
        match e {
            EnvelopeError::Truncated { needed, got } => LoadError::Truncated { needed, got },
            EnvelopeError::BadMagic => LoadError::BadMagic,
            EnvelopeError::UnsupportedVersion(v) => LoadError::UnsupportedVersion(v),
            EnvelopeError::TrailingBytes => LoadError::TrailingBytes,
            EnvelopeError::Checksum { stored, computed } => LoadError::Checksum { stored, computed },
        }
    }
}

impl From<LoadError> for Error {
    fn from(e: LoadError) -> Self {
        Error::Load(e)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::FrameLength { expected, got } => write!(f, "frame has {got} features, model expects {expected}"),
            Error::NonFiniteFrame { index } => write!(f, "frame feature {index} is not finite"),
            Error::OutOfRange { field, value, max } => write!(f, "{field} = {value} is out of range (1..={max})"),
            Error::WrongModelKind => write!(f, "wrong model kind for this call"),
            Error::ActionOutOfRange { action, vocab } => {
                write!(f, "action {action} is outside the vocabulary of {vocab}")
            }
            Error::NonFiniteState => write!(f, "arithmetic overflow: a state or score is not finite"),
            Error::MissingFirstAction => write!(f, "model decodes from the last observed action; none given"),
            Error::Load(e) => write!(f, "{e}"),
            Error::BufferTooSmall { needed, got } => write!(f, "buffer holds {got}, needs {needed}"),
        }
    }
}

impl core::error::Error for Error {}
impl core::error::Error for LoadError {}
