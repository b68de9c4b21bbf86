//! The float path of the loop ([`crate::path`]): f32 frames, models loaded into the caller's weight buffer, every
//! value traced as the raw bits of its f32 (tags `P`, `B`, `A`, `X`, `Y`, `I`; scenario kinds `a`, `i`).

use crate::input::Scenario;
use crate::path::{FwPrediction, Path};
use crate::{CoopBuffers, FRAME_CAP, FwAnticipator, FwTracker, calls};
use predictor_core::capacity::MAX_VOCAB;
use predictor_core::planner::{CoopDims, CoopLoadError, PlanError};
use predictor_core::{CoopModel, Dims, Error, LoadError, LstmState, Model, Plan};

/// The float path.
pub struct Float;

impl Path for Float {
    type Model<'m> = Model<'m>;
    type Anticipator<'m> = FwAnticipator<'m>;
    type Tracker<'m> = FwTracker<'m>;
    type Frame = f32;
    type FrameBuf = [f32; FRAME_CAP];
    type Score = f32;
    type State = LstmState;
    type Coop<'c> = CoopModel<'c>;
    type Plan = Plan;
    const KINDS: [&'static str; 2] = ["a", "i"];
    const TAGS: [&'static str; 6] = ["P", "B", "A", "X", "Y", "I"];
    const FRAME_BUF: [f32; FRAME_CAP] = [0.0; FRAME_CAP];

    fn load<'a>(blob: &'a [u8], params: &'a mut [f32]) -> Result<Model<'a>, LoadError> {
        calls::load(blob, params)
    }
    fn dims(model: &Model<'_>) -> Dims {
        *model.dims()
    }
    fn anticipator<'m>(model: Model<'m>) -> Result<FwAnticipator<'m>, Error>
    where
        'm: 'm, // early-bound, as the trait's lifetime (it appears only in a projection there)
    {
        FwAnticipator::new(model)
    }
    fn tracker<'m>(model: Model<'m>) -> Result<FwTracker<'m>, Error>
    where
        'm: 'm, // early-bound, as the trait's lifetime (it appears only in a projection there)
    {
        FwTracker::new(model)
    }
    fn frame<'b>(sc: &Scenario<'_>, tick: usize, buf: &'b mut [f32; FRAME_CAP]) -> Option<&'b [f32]> {
        sc.frame(tick, buf)
    }
    fn step(a: &mut FwAnticipator<'_>, frame: &[f32]) -> Result<(), Error> {
        calls::step(a, frame)
    }
    fn predict(
        a: &mut FwAnticipator<'_>,
        horizon: usize,
        width: usize,
        last: Option<u8>,
    ) -> Result<FwPrediction<f32>, Error> {
        calls::predict(a, horizon, width, last)
    }
    fn context(a: &FwAnticipator<'_>) -> Result<LstmState, Error> {
        calls::context(a)
    }
    fn intention_step(t: &mut FwTracker<'_>, frame: &[f32], out: &mut [f32; MAX_VOCAB]) -> Result<usize, Error> {
        calls::intention_step(t, frame, out)
    }
    fn intention_context(t: &FwTracker<'_>) -> Result<LstmState, Error> {
        calls::intention_context(t)
    }
    fn load_coop<'c>(blob: &[u8], coop: &'c mut CoopBuffers<'_>) -> Result<CoopModel<'c>, CoopLoadError> {
        calls::load_coop(blob, &mut *coop.next, &mut *coop.reward)
    }
    fn coop_dims(coop: &CoopModel<'_>) -> CoopDims {
        *coop.dims()
    }
    fn coop_step(coop: &CoopModel<'_>, state: u8, human: u8, robot: u8) -> Option<u8> {
        coop.step(state, human, robot).map(|(next, _)| next)
    }
    fn plan(
        coop: &CoopModel<'_>,
        state: u8,
        prediction: &FwPrediction<f32>,
        horizon: usize,
    ) -> Result<Plan, PlanError> {
        calls::plan(coop, state, prediction, horizon)
    }
    fn plan_fields(plan: &Plan) -> (u8, &[u8], u32, usize) {
        (plan.first(), plan.actions(), plan.value.to_bits(), plan.candidate)
    }
    fn bits(score: f32) -> u32 {
        score.to_bits()
    }
    fn state_bits(state: &LstmState, cell: bool, i: usize) -> Option<u32> {
        (if cell { state.c.get(i) } else { state.h.get(i) }).map(|v| v.to_bits())
    }
}
