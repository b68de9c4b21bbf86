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
pub mod input;
pub mod run;
pub mod trace;

pub use run::run_suite;

/// Window capacity W of the firmware's anticipator and tracker (the paper's W = 3).
pub const WINDOW_CAP: usize = 3;
/// Beam capacity K (the paper's 11 beams).
pub const BEAMS_CAP: usize = 11;
/// Horizon capacity N.
pub const HORIZON_CAP: usize = 8;
/// Largest number of features per frame the loop's frame buffer holds.
pub const FRAME_CAP: usize = 64;
/// Units of [`Platform::counter`] per executed instruction.
pub const COUNTER_UNITS_PER_INSTRUCTION: u64 = 1024;

/// The caller-owned buffers a scenario's cooperation model loads into (each at least the suite's largest
/// S x V x R table).
pub struct CoopBuffers<'a> {
    /// The transition table.
    pub next: &'a mut [u8],
    /// The reward table.
    pub reward: &'a mut [f32],
    /// The reward table in Q16, for the fixed-point planner (`predictor_core::planner::load_coop_q16`).
    pub reward_q16: &'a mut [i32],
}

/// What the loop needs from the machine it runs on.
pub trait Platform {
    /// Takes a chunk of trace bytes.
    fn write(&mut self, bytes: &[u8]);
    /// A free-running count of executed instructions, in units of 1/[`COUNTER_UNITS_PER_INSTRUCTION`] instruction
    /// (0 where the platform cannot count).
    fn counter(&mut self) -> u64;
    /// Paints the stack below the current stack pointer, ahead of the calls to measure.
    fn paint_stack(&mut self);
    /// Bytes of stack used below the painting point since the last [`Platform::paint_stack`] (0 where not measured).
    fn stack_used(&mut self) -> u32;
}

/// The anticipator the firmware runs.
pub type FwAnticipator<'m> = predictor_core::Anticipator<'m, WINDOW_CAP, BEAMS_CAP, HORIZON_CAP>;
/// The intention tracker the firmware runs.
pub type FwTracker<'m> = predictor_core::IntentionTracker<'m, WINDOW_CAP>;
