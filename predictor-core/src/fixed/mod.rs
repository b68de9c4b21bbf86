//! The fixed-point path: integer-only inference for controllers without an FPU (and smaller, faster code on those
//! with one). Same models, same streaming API, same beam search and tie-break, same blob header (scalar kind 1 or 2),
//! and the expected-reward planner on integers ([`crate::plan`] over a [`QCoopModel`]).
//!
//! # Formats
//! | quantity | type | format | range |
//! |---|---|---|---|
//! | weights | i8 or i16 | per-row scale `s_r` (real = `s_r * q`), folded into a requantization mantissa per row (or per layer) | symmetric, `max |w_r| -> 127` (32767) |
//! | input frame | i16 | `frac_in` fractional bits, chosen per model at export | `+-2^(15 - frac_in)` |
//! | embedding | i16 | `frac_emb` fractional bits, calibrated on training data | `+-2^(15 - frac_emb)` |
//! | encoder cell input `[e ; h_x]` | i16 | `frac_emb` (`h_x = rs(h, 15 - frac_emb)`) | as the embedding |
//! | a layer's requantized sums `z` | i32 | its output format with `L` (per layer) fractional bits fewer | |
//! | gate pre-activations, logits | i32 | Q24 (`z 2^L`, saturated) | +-128 |
//! | cell state c | i32 | Q24 | +-128 |
//! | hidden state h, gate outputs | i16 | Q15 | [-1, 1) |
//! | log-probabilities, beam scores | i32 | Q16 nats | +-32768 |
//! | probabilities, beam mass | i32 | Q30 | [0, 2) |
//!
//! Each layer (embedding, each LSTM cell with its input and recurrent weights side by side, projection) computes
//! per row one exact integer dot product over its whole input and requantizes it once, with its bias
//! ([`model`]; on the Cortex-M4 with DSP instructions, assembly kernels); results saturate. Every right shift rounds to nearest, ties toward +infinity. sigmoid
//! and tanh come from one table of tanh on [0, 8] (steps of 1/64, linear interpolation, max error 5e-5); the
//! log-softmax from tables of `2^-x` and `log2(1 + x)` (max errors 2e-5 relative and 3.2e-5). No floating-point
//! operation is executed on this path, so the results are the same bits on every target by construction.

pub(crate) mod arith;
mod kernel;
pub(crate) mod layout;
mod lstm;
pub mod model;
mod plan;
pub(crate) mod quantize;
mod run;
mod tables;

pub use arith::{H_FRAC, LP_FRAC, P_FRAC, Z_FRAC};
pub use lstm::QState;
pub use model::{QLayer, QModel, WeightKind, load, payload_len, quantize_input};
pub use plan::{QCoopModel, QPlan, load_coop_q16};
pub use run::{QAnticipator, QEncoder, QIntentionTracker};
