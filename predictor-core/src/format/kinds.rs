//! The format's shared names: the magic, the version, the scalar kinds and the section kinds, and what can be wrong
//! with a section. A leaf: the error types name these, and every reader of a blob uses them.

/// The first four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"ANTM";

/// The format version this core writes and reads.
pub const FORMAT_VERSION: u16 = 2;

/// The kind of scalar the weights are stored as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarKind {
    /// IEEE-754 binary32.
    F32,
    /// Fixed point with int8 weights (see [`crate::fixed`]).
    I8,
    /// Fixed point with int16 weights (see [`crate::fixed`]).
    I16,
}

impl ScalarKind {
    /// The header byte.
    pub const fn byte(self) -> u8 {
        match self {
            ScalarKind::F32 => 0,
            ScalarKind::I8 => 1,
            ScalarKind::I16 => 2,
        }
    }
}

/// The section kinds this core knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SectionKind {
    /// The label names in id order.
    Labels,
    /// The feature columns: count, hash and optionally names.
    Features,
    /// How the feature columns are built from the data.
    Recipe,
    /// The training configuration and data fingerprint.
    Training,
    /// The probabilities' temperature.
    Temperature,
}

impl SectionKind {
    /// Every known kind, in code order.
    pub const ALL: [SectionKind; 5] = [
        SectionKind::Labels,
        SectionKind::Features,
        SectionKind::Recipe,
        SectionKind::Training,
        SectionKind::Temperature,
    ];

    /// The kind's code in a record.
    pub const fn code(self) -> u16 {
        match self {
            SectionKind::Labels => 1,
            SectionKind::Features => 2,
            SectionKind::Recipe => 3,
            SectionKind::Training => 4,
            SectionKind::Temperature => 5,
        }
    }

    /// The known kind of a code, if any.
    pub const fn from_code(code: u16) -> Option<SectionKind> {
        match code {
            1 => Some(SectionKind::Labels),
            2 => Some(SectionKind::Features),
            3 => Some(SectionKind::Recipe),
            4 => Some(SectionKind::Training),
            5 => Some(SectionKind::Temperature),
            _ => None,
        }
    }

    /// A short name for messages.
    pub const fn name(self) -> &'static str {
        match self {
            SectionKind::Labels => "labels",
            SectionKind::Features => "features",
            SectionKind::Recipe => "recipe",
            SectionKind::Training => "training",
            SectionKind::Temperature => "temperature",
        }
    }
}

/// What is wrong with a section record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SectionFault {
    /// The record or its body runs past the section area.
    Truncated,
    /// The record's CRC-32 does not match.
    Checksum,
    /// A reserved field or a padding byte is not zero.
    Padding,
    /// Kind 0.
    ZeroKind,
    /// A known kind that appeared before.
    Duplicate,
    /// A list of another length than the model's dimension (labels against V, features against F).
    Count {
        /// The model's dimension.
        expected: usize,
        /// The list's length.
        got: usize,
    },
    /// A known kind's body that breaks its rule (length, UTF-8, an empty or repeated name, a hash, a value).
    Body,
}
