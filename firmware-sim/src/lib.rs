#![deny(missing_docs)]
//! `firmware-sim`: runs `predictor-core` the way controller firmware does, on the host and on emulated
//! microcontrollers, and proves they compute the same bits.
//!
//! - The loop itself is the no_std crate `fw-common` (`targets/fw-common`), shared by the host and both images:
//!   one encoder step per frame at a fixed tick rate, a beam-search prediction every M ticks, an intention
//!   distribution after every frame, every output traced with the raw bits of every float.
//! - [`stream`]: the input (a model blob and frames) and suites of streams as the firmware reads them.
//! - [`synth`]: seeded random models and streams, and the edge cases.
//! - [`target`]: the host run, and building and running the images under QEMU (Cortex-M4F on `mps2-an386`,
//!   RV32IMAC on `virt`).
//! - [`trace`]: reading and comparing traces, extracting costs.
//! - [`cross`]: host versus targets, bit for bit; [`cross::check_streams`] is the hook for any blob and frames.
//! - [`cost`]: instruction counts, deadline budgets and footprint.
//! - [`deadline`]: the per-tick deadline check of a run.
//! - [`symbols`]: the static call graph of an image (the fixed-point path calls no float routine on RV32).

pub mod cost;
pub mod cross;
pub mod deadline;
pub mod stream;
pub mod symbols;
pub mod synth;
pub mod target;
pub mod trace;

pub use cross::{CrossError, QemuPolicy, check_streams, qemu_policy};
pub use stream::{LoopSettings, Stream};
pub use target::{Target, run_host};
