//! The fixed-point path of the loop ([`crate::path`]; scalar kind int8 or int16): the same ticks, predictions and
//! trace as the float path, on integers. The model is read in place from the blob (no weight buffer) and the frames of a fixed-point
//! scenario are i16 readings in the model's input format, stored in the suite as sign-extended i32
//! ([`crate::input`]).
//!
//! Trace lines (compared, every value as 8 hex digits of its two's-complement bits): `p <tick> <beams> <mass>`
//! (Q30), `b <tick> <i> <actions> <log_prob> <prob>` (Q16, Q30), `x <tick> <h>...` (Q15), `y <tick> <c>...` (Q24),
//! `i <tick> <p>...` (Q30), and with a cooperation model `a <tick> <state> <first> <actions> <value> <candidate>`
//! (the value Q16; `predictor_core::plan` over a `QCoopModel`, rewards loaded to Q16 by integer operations). The scenario line's
//! kind is `qa` or `qi`; the cooperation model's `C` line is the float loop's.
//!
//! Nothing on this path executes a float operation: the cross-target tests check on the RV32 image's symbols that
//! nothing [`calls`] reaches is a float routine.

use crate::input::Scenario;
use crate::path::{FwPrediction, Path};
use crate::{CoopBuffers, FRAME_CAP};
use predictor_core::capacity::MAX_VOCAB;
use predictor_core::fixed::{QCoopModel, QModel, QPlan, QState};
use predictor_core::planner::{CoopDims, CoopLoadError, PlanError};
use predictor_core::{Dims, Error, LoadError};

/// The fixed-point anticipator the firmware runs.
pub type FwQAnticipator<'m> =
    predictor_core::fixed::QAnticipator<'m, { crate::WINDOW_CAP }, { crate::BEAMS_CAP }, { crate::HORIZON_CAP }>;
/// The fixed-point intention tracker the firmware runs.
pub type FwQTracker<'m> = predictor_core::fixed::QIntentionTracker<'m, { crate::WINDOW_CAP }>;

/// The calls into the core's fixed-point path, each behind one non-inlined function (as [`crate::calls`]).
pub mod calls {
    use super::{FwQAnticipator, FwQTracker};
    use predictor_core::fixed::{QModel, QState};
    use predictor_core::{Error, LoadError, Prediction};

    /// `predictor_core::fixed::load`.
    #[inline(never)]
    pub fn load(blob: &[u8]) -> Result<QModel<'_>, LoadError> {
        predictor_core::fixed::load(blob)
    }

    /// `QAnticipator::step`.
    #[inline(never)]
    pub fn step(a: &mut FwQAnticipator<'_>, frame: &[i16]) -> Result<(), Error> {
        a.step(frame)
    }

    /// `QAnticipator::predict`.
    #[inline(never)]
    pub fn predict(
        a: &mut FwQAnticipator<'_>,
        horizon: usize,
        width: usize,
        last_action: Option<u8>,
    ) -> Result<Prediction<{ crate::BEAMS_CAP }, { crate::HORIZON_CAP }, i32>, Error> {
        a.predict(horizon, width, last_action)
    }

    /// `QAnticipator::context` (which cannot fail on integers).
    #[inline(never)]
    pub fn context(a: &FwQAnticipator<'_>) -> Result<QState, Error> {
        a.context()
    }

    /// `QIntentionTracker::step`, copying the distribution into `out`; returns the entries copied (V when `out`
    /// holds V).
    #[inline(never)]
    pub fn intention_step(t: &mut FwQTracker<'_>, frame: &[i16], out: &mut [i32]) -> Result<usize, Error> {
        let p = t.step(frame)?;
        let n = p.len().min(out.len());
        if let (Some(o), Some(p)) = (out.get_mut(..n), p.get(..n)) {
            o.copy_from_slice(p);
        }
        Ok(n)
    }

    /// The tracker's context (as [`context`]).
    #[inline(never)]
    pub fn intention_context(t: &FwQTracker<'_>) -> Result<QState, Error> {
        t.encoder().context()
    }

    /// `predictor_core::fixed::load_coop_q16`.
    #[inline(never)]
    pub fn load_coop<'a>(
        blob: &[u8],
        next: &'a mut [u8],
        reward: &'a mut [i32],
    ) -> Result<predictor_core::fixed::QCoopModel<'a>, predictor_core::planner::CoopLoadError> {
        predictor_core::fixed::load_coop_q16(blob, next, reward)
    }

    /// `predictor_core::plan` over a `QCoopModel` over the beams of a prediction, every robot sequence of `horizon` actions.
    #[inline(never)]
    pub fn plan(
        coop: &predictor_core::fixed::QCoopModel<'_>,
        state: u8,
        prediction: &Prediction<{ crate::BEAMS_CAP }, { crate::HORIZON_CAP }, i32>,
        horizon: usize,
    ) -> Result<predictor_core::fixed::QPlan, predictor_core::planner::PlanError> {
        let all = predictor_core::planner::Candidates::All { horizon };
        predictor_core::plan(coop, state, &prediction.beams, all)
    }
}

/// A frame buffer at word alignment, as a controller's DMA buffer would be: the core's word-load kernels read
/// aligned frames (others go through its portable kernels, with the same results).
#[repr(C, align(4))]
pub struct FrameBuf([i16; FRAME_CAP]);

/// The fixed-point path: i16 frames, models read in place from the blob, every value traced as the two's-complement
/// bits of its integer (tags `p`, `b`, `a`, `x`, `y`, `i`; scenario kinds `qa`, `qi`).
pub struct Fixed;

impl Path for Fixed {
    type Model<'m> = QModel<'m>;
    type Anticipator<'m> = FwQAnticipator<'m>;
    type Tracker<'m> = FwQTracker<'m>;
    type Frame = i16;
    type FrameBuf = FrameBuf;
    type Score = i32;
    type State = QState;
    type Coop<'c> = QCoopModel<'c>;
    type Plan = QPlan;
    const KINDS: [&'static str; 2] = ["qa", "qi"];
    const TAGS: [&'static str; 6] = ["p", "b", "a", "x", "y", "i"];
    const FRAME_BUF: FrameBuf = FrameBuf([0; FRAME_CAP]);

    fn load<'a>(blob: &'a [u8], _: &'a mut [f32]) -> Result<QModel<'a>, LoadError> {
        calls::load(blob)
    }
    fn dims(model: &QModel<'_>) -> Dims {
        *model.dims()
    }
    fn anticipator<'m>(model: QModel<'m>) -> Result<FwQAnticipator<'m>, Error>
    where
        'm: 'm, // early-bound, as the trait's lifetime (it appears only in a projection there)
    {
        FwQAnticipator::new(model)
    }
    fn tracker<'m>(model: QModel<'m>) -> Result<FwQTracker<'m>, Error>
    where
        'm: 'm, // early-bound, as the trait's lifetime (it appears only in a projection there)
    {
        FwQTracker::new(model)
    }
    fn frame<'b>(sc: &Scenario<'_>, tick: usize, buf: &'b mut FrameBuf) -> Option<&'b [i16]> {
        sc.frame_i16(tick, &mut buf.0)
    }
    fn step(a: &mut FwQAnticipator<'_>, frame: &[i16]) -> Result<(), Error> {
        calls::step(a, frame)
    }
    fn predict(
        a: &mut FwQAnticipator<'_>,
        horizon: usize,
        width: usize,
        last: Option<u8>,
    ) -> Result<FwPrediction<i32>, Error> {
        calls::predict(a, horizon, width, last)
    }
    fn context(a: &FwQAnticipator<'_>) -> Result<QState, Error> {
        calls::context(a)
    }
    fn intention_step(t: &mut FwQTracker<'_>, frame: &[i16], out: &mut [i32; MAX_VOCAB]) -> Result<usize, Error> {
        calls::intention_step(t, frame, out)
    }
    fn intention_context(t: &FwQTracker<'_>) -> Result<QState, Error> {
        calls::intention_context(t)
    }
    fn load_coop<'c>(blob: &[u8], coop: &'c mut CoopBuffers<'_>) -> Result<QCoopModel<'c>, CoopLoadError> {
        calls::load_coop(blob, &mut *coop.next, &mut *coop.reward_q16)
    }
    fn coop_dims(coop: &QCoopModel<'_>) -> CoopDims {
        *coop.dims()
    }
    fn coop_step(coop: &QCoopModel<'_>, state: u8, human: u8, robot: u8) -> Option<u8> {
        coop.step(state, human, robot).map(|(next, _)| next)
    }
    fn plan(
        coop: &QCoopModel<'_>,
        state: u8,
        prediction: &FwPrediction<i32>,
        horizon: usize,
    ) -> Result<QPlan, PlanError> {
        calls::plan(coop, state, prediction, horizon)
    }
    fn plan_fields(plan: &QPlan) -> (u8, &[u8], u32, usize) {
        (plan.first(), plan.actions(), plan.value as u32, plan.candidate)
    }
    fn bits(score: i32) -> u32 {
        score as u32
    }
    fn state_bits(state: &QState, cell: bool, i: usize) -> Option<u32> {
        if cell { state.c.get(i).map(|&v| v as u32) } else { state.h.get(i).map(|&v| i32::from(v) as u32) }
    }
}
