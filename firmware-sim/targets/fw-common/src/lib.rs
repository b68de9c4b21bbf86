#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
//! `fw-common`: the controller loop that the host simulation and both firmware images run, the same source for all.
//!
//! A platform ([`Platform`]) supplies three things: a byte sink for the trace, an instruction counter and a painted
//! stack. The loop ([`run_suite`]) reads a suite of scenarios ([`input`]), loads each model blob with
//! `predictor_core::load` into the caller's weight buffer and feeds the frames one per tick:
//!
//! - anticipation model: one `Anticipator::step` per frame; every M ticks a `predict(N, K, last_action)` and the
//!   context (h, c) it decoded from;
//! - intention model: one `IntentionTracker::step` per frame, its distribution and the context after every frame;
//! - planner (when the scenario has a cooperation model): after every prediction, the robot plan of best
//!   beam-weighted expected reward (`predictor_core::plan`, every robot sequence of H actions) from the loop's world
//!   state, which then advances by the most probable beam's first human action and the plan's first robot action.
//!
//! Every output goes to the trace ([`trace`]) with the raw bits of every float, and every tick's cost (instructions of
//! the step and of the prediction, peak stack of those calls) as a separate, uncompared line.

pub mod bench;
pub mod calls;
pub mod fixed;
pub mod float;
pub mod input;
pub mod path;
pub mod platform;
pub mod suite;
pub mod trace;

pub use platform::{
    BEAMS_CAP, COUNTER_UNITS_PER_INSTRUCTION, CoopBuffers, FRAME_CAP, FwAnticipator, FwTracker, HORIZON_CAP, Platform,
    WINDOW_CAP,
};
pub use suite::{STATUS_BAD_INPUT, STATUS_OK, run_suite};
