//! Error values of the planner and of the cooperation-model blob. Nothing in the planner panics.

use crate::format::envelope::EnvelopeError;
use core::fmt;

/// A dimension of the cooperation model named in an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CoopField {
    /// World states S.
    States,
    /// Human actions (the anticipation model's vocabulary V).
    HumanActions,
    /// Robot actions.
    RobotActions,
}

impl fmt::Display for CoopField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CoopField::States => "states",
            CoopField::HumanActions => "human actions",
            CoopField::RobotActions => "robot actions",
        })
    }
}

/// Why a cooperation model (its blob, or its tables) was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CoopLoadError {
    /// The blob is shorter than its header, or than the payload the header announces.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes present.
        got: usize,
    },
    /// The first four bytes are not the cooperation blob's magic.
    BadMagic,
    /// A format version this core does not read.
    UnsupportedVersion(u16),
    /// The reserved header bytes are not zero.
    Reserved(u16),
    /// A dimension is zero.
    ZeroDimension(CoopField),
    /// A dimension beyond this build's capacity.
    DimensionTooLarge {
        /// Which dimension.
        field: CoopField,
        /// Its value.
        value: usize,
        /// The capacity.
        capacity: usize,
    },
    /// The initial state is not a state of the model.
    InitialState {
        /// The initial state.
        state: u8,
        /// Number of states.
        states: u8,
    },
    /// The CRC-32 over header and payload does not match the stored one.
    Checksum {
        /// Stored in the header.
        stored: u32,
        /// Computed over the bytes.
        computed: u32,
    },
    /// The payload is not a valid postcard pair of tables.
    Payload,
    /// A table holds a different number of entries than the dimensions imply.
    TableLength {
        /// Implied by the dimensions, S x V x R.
        expected: usize,
        /// Found.
        got: usize,
    },
    /// A transition leads to a state that does not exist.
    NextState {
        /// Flat index of the entry ([`crate::planner::CoopModel`] documents the layout).
        index: usize,
        /// The state it names.
        state: u8,
    },
    /// A reward is NaN or infinite.
    NonFiniteReward {
        /// Flat index of the entry.
        index: usize,
    },
    /// A caller's table buffer is too small for the model.
    BufferTooSmall {
        /// Entries needed.
        needed: usize,
        /// Buffer length.
        got: usize,
    },
    /// Bytes after the payload.
    TrailingBytes,
}

impl From<EnvelopeError> for CoopLoadError {
    fn from(e: EnvelopeError) -> Self {
        match e {
            EnvelopeError::Truncated { needed, got } => CoopLoadError::Truncated { needed, got },
            EnvelopeError::BadMagic => CoopLoadError::BadMagic,
            EnvelopeError::UnsupportedVersion(v) => CoopLoadError::UnsupportedVersion(v),
            EnvelopeError::TrailingBytes => CoopLoadError::TrailingBytes,
            EnvelopeError::Checksum { stored, computed } => CoopLoadError::Checksum { stored, computed },
        }
    }
}

impl fmt::Display for CoopLoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            CoopLoadError::Truncated { needed, got } => {
                write!(f, "cooperation blob truncated: needs {needed} bytes, has {got}")
            }
            CoopLoadError::BadMagic => write!(f, "not a cooperation-model blob (bad magic)"),
            CoopLoadError::UnsupportedVersion(v) => write!(f, "unsupported cooperation format version {v}"),
            CoopLoadError::Reserved(v) => write!(f, "reserved header bytes are {v:#06x}, not zero"),
            CoopLoadError::ZeroDimension(d) => write!(f, "{d} is zero"),
            CoopLoadError::DimensionTooLarge { field, value, capacity } => {
                write!(f, "{field} = {value} exceeds the capacity {capacity}")
            }
            CoopLoadError::InitialState { state, states } => {
                write!(f, "initial state {state} is not one of the {states} states")
            }
            CoopLoadError::Checksum { stored, computed } => {
                write!(f, "checksum mismatch: stored {stored:08x}, computed {computed:08x}")
            }
            CoopLoadError::Payload => write!(f, "payload is not a valid pair of tables"),
            CoopLoadError::TableLength { expected, got } => {
                write!(f, "a table holds {got} entries, dimensions imply {expected}")
            }
            CoopLoadError::NextState { index, state } => {
                write!(f, "transition {index} leads to state {state}, which does not exist")
            }
            CoopLoadError::NonFiniteReward { index } => write!(f, "reward {index} is not finite"),
            CoopLoadError::BufferTooSmall { needed, got } => {
                write!(f, "table buffer holds {got} entries, model needs {needed}")
            }
            CoopLoadError::TrailingBytes => write!(f, "bytes after the payload"),
        }
    }
}

/// Why a plan could not be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanError {
    /// The start state is not a state of the cooperation model.
    StateOutOfRange {
        /// The state.
        state: u8,
        /// Number of states.
        states: u8,
    },
    /// A plan horizon of zero or beyond [`crate::capacity::MAX_PLAN_HORIZON`].
    HorizonOutOfRange {
        /// The horizon asked for.
        horizon: usize,
        /// The largest allowed.
        max: usize,
    },
    /// No predicted futures were given.
    NoFutures,
    /// A future has fewer actions than the plan horizon.
    FutureTooShort {
        /// Index of the future.
        index: usize,
        /// Its length.
        len: usize,
        /// The plan horizon.
        horizon: usize,
    },
    /// A human action id outside the cooperation model's human actions.
    HumanActionOutOfRange {
        /// Index of the future.
        index: usize,
        /// The action.
        action: u8,
        /// Number of human actions.
        actions: u8,
    },
    /// A robot action id outside the cooperation model's robot actions (in a candidate list).
    RobotActionOutOfRange {
        /// Index of the candidate.
        candidate: usize,
        /// The action.
        action: u8,
        /// Number of robot actions.
        actions: u8,
    },
    /// A future's probability is negative, NaN or infinite.
    BadProbability {
        /// Index of the future.
        index: usize,
    },
    /// The futures' probabilities sum to zero: there is nothing to weight by.
    ZeroTotalProbability,
    /// More candidates than [`crate::capacity::MAX_PLAN_CANDIDATES`].
    TooManyCandidates {
        /// The count (saturated at `usize::MAX`).
        count: usize,
        /// The capacity.
        max: usize,
    },
    /// A candidate list that is empty or not a whole number of sequences of the horizon.
    CandidateList {
        /// Its length in actions.
        len: usize,
        /// The plan horizon.
        horizon: usize,
    },
    /// A candidate's expected reward overflowed to an infinity or NaN.
    NonFiniteValue {
        /// Index of the candidate.
        candidate: usize,
    },
    /// The cooperation model's human actions are not the anticipation model's vocabulary.
    VocabularyMismatch {
        /// The anticipation model's V.
        model: usize,
        /// The cooperation model's human actions.
        coop: usize,
    },
    /// An output buffer too small (encoding a blob).
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PlanError::StateOutOfRange { state, states } => {
                write!(f, "state {state} is not one of the {states} states")
            }
            PlanError::HorizonOutOfRange { horizon, max } => {
                write!(f, "plan horizon {horizon} is out of range (1..={max})")
            }
            PlanError::NoFutures => write!(f, "no predicted futures to plan over"),
            PlanError::FutureTooShort { index, len, horizon } => {
                write!(f, "future {index} has {len} actions, the plan horizon is {horizon}")
            }
            PlanError::HumanActionOutOfRange { index, action, actions } => {
                write!(f, "future {index}: human action {action} is outside the {actions} actions")
            }
            PlanError::RobotActionOutOfRange { candidate, action, actions } => {
                write!(f, "candidate {candidate}: robot action {action} is outside the {actions} actions")
            }
            PlanError::BadProbability { index } => write!(f, "future {index} has a negative or non-finite probability"),
            PlanError::ZeroTotalProbability => write!(f, "the futures' probabilities sum to zero"),
            PlanError::TooManyCandidates { count, max } => {
                write!(f, "{count} candidate plans exceed the capacity {max}")
            }
            PlanError::CandidateList { len, horizon } => {
                write!(f, "candidate list of {len} actions is not a non-empty whole number of {horizon}-step plans")
            }
            PlanError::NonFiniteValue { candidate } => {
                write!(f, "candidate {candidate}: the expected reward overflowed")
            }
            PlanError::VocabularyMismatch { model, coop } => {
                write!(f, "the cooperation model has {coop} human actions, the anticipation model {model}")
            }
            PlanError::BufferTooSmall { needed, got } => write!(f, "buffer holds {got}, needs {needed}"),
        }
    }
}

impl core::error::Error for PlanError {}
impl core::error::Error for CoopLoadError {}
