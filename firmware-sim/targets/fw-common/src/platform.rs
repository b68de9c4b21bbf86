//! What the loop asks of the machine it runs on ([`Platform`]) and the capacities every image is built with.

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
    /// The reward table in Q16, for the fixed-point planner (`predictor_core::fixed::load_coop_q16`).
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

/// Turns counter readings into instructions.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    /// Counter units of one pair of back-to-back readings: what every measured interval includes besides the work.
    pub overhead: u64,
}

impl Clock {
    /// Instructions between readings `t0` and `t1` (overhead removed, rounded; saturates at `u32::MAX`).
    pub fn instructions(self, t0: u64, t1: u64) -> u32 {
        let units = t1.wrapping_sub(t0).saturating_sub(self.overhead);
        let n = (units + COUNTER_UNITS_PER_INSTRUCTION / 2) / COUNTER_UNITS_PER_INSTRUCTION;
        u32::try_from(n).unwrap_or(u32::MAX)
    }
}
