//! The fixed-point payload's layout constants and the names its load errors give the layers. A leaf: the error
//! types name these, and the loader ([`super::model`]) checks a payload against them.

/// The payload layout this core reads (the fourth payload byte).
pub const LAYOUT: u8 = 1;

/// Largest pre-activation shift `L`.
pub const MAX_PRE_SHIFT: u8 = 18;

/// Largest bias shift: `b 2^bs` stays within +-2^30, so a bias and a requantized sum of a short row add in i32.
pub const MAX_BIAS_SHIFT: u8 = 15;

/// Smallest requantization shift: `m 2^(32 - S)` stays below 2^31.
pub const MIN_SHIFT: u8 = 17;

/// Largest requantization shift.
pub const MAX_SHIFT: u8 = 32;

/// The layers' weight matrices in payload order, as fixed-point load errors number them.
pub const MATRIX_NAMES: [&str; 4] =
    ["embed.weight", "encoder.weight_ih|weight_hh", "decoder.weight_ih|weight_hh", "proj.weight"];

/// The layers' bias vectors in payload order, as fixed-point load errors number them.
pub const BIAS_NAMES: [&str; 4] = ["embed.bias", "encoder.bias", "decoder.bias", "proj.bias"];
