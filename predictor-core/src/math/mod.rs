//! The arithmetic kernels, each with one documented order of floating-point operations.
//!
//! The cross-target guarantee rests on this module: every target evaluates exactly these operations in exactly this
//! order, with IEEE-754 binary32 round-to-nearest-even and no fused multiply-add (Rust never contracts `a * b + c`).
//! Transcendentals are the crate's own ([`exp`], the gate functions' cubic pieces) or `libm`'s (`logf`), never
//! `std`'s or the platform's C library's.

//!
//! One file per concern: [`dot()`]'s order and its primitives (`order.rs`), the matrix products and the fused kernels'
//! entry points (`matrix.rs`), the scalar functions and their tables (`scalar.rs`), the gate loops (`gates.rs`),
//! the log-softmax and the decoder's head (`softmax.rs`), and the dense layer (`dense.rs`). The target-specific
//! kernels live in `arch/`, one file per target family, and are chosen in `arch/mod.rs` and nowhere else: every kernel
//! computes exactly the portable code's operations, so the choice never changes a bit.

mod dense;
mod gates;
mod matrix;
mod order;
mod scalar;
mod softmax;

mod arch;

#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
pub(crate) use arch::matvec_columns;
pub(crate) use arch::{
    lstm_child as lstm_child_kernel, lstm_gates as lstm_gates_kernel, recurrent as recurrent_kernel,
};
pub use dense::Activation;
pub(crate) use dense::dense;
pub(crate) use gates::{all_finite, gates_in_place};
pub use gates::{sigmoid_in_place, tanh_in_place};
pub use matrix::matvec;
pub(crate) use matrix::matvec_add;
pub use order::{DOT_LANES, dot};
pub use scalar::{
    EXP_MAX_ARG, EXP_MAX_ULP, EXP_MIN_ARG, GATE_CUBICS, SIGMOID_CUBICS, SIGMOID_MAX_ABS_ERROR, TANH_CUBICS,
    TANH_MAX_ABS_ERROR, exp, sigmoid, tanh,
};
pub use softmax::log_softmax;
pub(crate) use softmax::{dense_log_softmax, softmax};
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
pub(crate) use softmax::{largest, normalise};

#[cfg(test)]
mod tests;
