//! Compile-time capacities of the core.
//!
//! Every buffer the core owns is sized by these constants or by the const generic parameters of
//! [`crate::Anticipator`] (`W` frames of window, `K` beams, `N` horizon), so memory use is known when the firmware is
//! linked. A model or a request beyond a capacity is rejected with an error value, never a panic.
//!
//! Memory (f32 path), with `S = 2 * MAX_HIDDEN * 4` bytes per LSTM state (h and c):
//! - encoder: one state `S` plus gate scratch `4 * MAX_HIDDEN * 4` and an embedding `MAX_EMBED * 4`;
//! - window: `W * MAX_EMBED * 4` (the window keeps each frame's embedding, so a frame is embedded once);
//! - beam search: `K` decoder states `K * S`, two prefix tables `2 * K * N` bytes, `K` scores and, on its stack, the
//!   recurrent product its children share, `4 * MAX_HIDDEN * 4` bytes;
//! - the weights live in a caller-provided `&[f32]` of exactly [`crate::Dims::param_count`] values;
//! - x86-64 builds with AVX2 only (the host): the [`crate::Anticipator`] also holds column-major copies of the
//!   decoder's weights, `(MAX_HIDDEN + MAX_VOCAB + 2) * 4 * MAX_HIDDEN + (MAX_HIDDEN + 1) * MAX_VOCAB` f32
//!   (27 712 bytes), and its search keeps every live hypothesis's gates and log-probabilities on its stack,
//!   `K * (4 * MAX_HIDDEN + MAX_VOCAB) * 4` bytes; the controller targets hold neither;
//! - planner: a [`crate::Plan`] (`MAX_PLAN_HORIZON` bytes, a value, an index) and `MAX_PLAN_HORIZON` bytes of
//!   enumeration; the cooperation model's tables live in caller-provided buffers of S x V x R bytes and S x V x R
//!   f32 ([`crate::CoopDims::table_len`]).
//!
//! The figures for a given build are printed by `firmware-sim` (`footprint`).

/// Largest number of input features per frame. No buffer is sized by it (frames are read in place); it bounds
/// the weight count a model blob may claim.
pub const MAX_FEATURES: usize = 4096;
/// Largest embedding size E (the paper uses 50).
pub const MAX_EMBED: usize = 64;
/// Largest LSTM hidden size H (the paper uses 20).
pub const MAX_HIDDEN: usize = 32;
/// Largest action (or intention) vocabulary V, END included when the model has one. The decoder's input has one
/// more entry, START.
pub const MAX_VOCAB: usize = 16;
/// Largest encoding window W, in frames (the paper uses 3).
pub const MAX_WINDOW: usize = 64;
/// Largest exhaustive-enumeration horizon (the enumeration keeps one decoder state per step on the stack).
pub const MAX_EXHAUSTIVE_HORIZON: usize = 8;
/// Largest number of world states of a cooperation model ([`crate::planner`]).
pub const MAX_COOP_STATES: usize = 64;
/// Largest number of robot actions of a cooperation model.
pub const MAX_ROBOT_ACTIONS: usize = 8;
/// Largest plan horizon H (robot actions per candidate sequence).
pub const MAX_PLAN_HORIZON: usize = 8;
/// Largest number of candidate robot sequences one plan evaluates (R^H when enumerating every sequence): bounds
/// the planner's time, K x H x this many table lookups.
pub const MAX_PLAN_CANDIDATES: usize = 256;
