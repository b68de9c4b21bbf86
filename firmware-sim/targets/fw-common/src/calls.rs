//! The calls into `predictor-core`, each behind one non-inlined function so that the core's code lands in these
//! symbols (the footprint report attributes `fw_common::calls::*` to the core) and the cost measurements have sharp
//! edges. Every function only forwards its arguments.

use crate::{FwAnticipator, FwTracker};
use predictor_core::planner::load_coop as core_load_coop;
use predictor_core::{
    Candidates, CoopLoadError, CoopModel, Error, LoadError, LstmState, Model, Plan, PlanError, Prediction,
};

/// `predictor_core::load`.
#[inline(never)]
pub fn load<'a>(blob: &[u8], params: &'a mut [f32]) -> Result<Model<'a>, LoadError> {
    predictor_core::load(blob, params)
}

/// `Anticipator::step`.
#[inline(never)]
pub fn step(a: &mut FwAnticipator<'_>, frame: &[f32]) -> Result<(), Error> {
    a.step(frame)
}

/// `Anticipator::predict`.
#[inline(never)]
pub fn predict(
    a: &mut FwAnticipator<'_>,
    horizon: usize,
    width: usize,
    last_action: Option<u8>,
) -> Result<Prediction<{ crate::BEAMS_CAP }, { crate::HORIZON_CAP }>, Error> {
    a.predict(horizon, width, last_action)
}

/// `Anticipator::context`.
#[inline(never)]
pub fn context(a: &FwAnticipator<'_>) -> Result<LstmState, Error> {
    a.context()
}

/// `IntentionTracker::step`, copying the distribution into `out`; returns the entries copied (V when `out` holds V).
#[inline(never)]
pub fn intention_step(t: &mut FwTracker<'_>, frame: &[f32], out: &mut [f32]) -> Result<usize, Error> {
    let p = t.step(frame)?;
    let n = p.len().min(out.len());
    if let (Some(o), Some(p)) = (out.get_mut(..n), p.get(..n)) {
        o.copy_from_slice(p);
    }
    Ok(n)
}

/// The tracker's context (`Encoder::context`).
#[inline(never)]
pub fn intention_context(t: &FwTracker<'_>) -> Result<LstmState, Error> {
    t.encoder().context()
}

/// `predictor_core::planner::load_coop`.
#[inline(never)]
pub fn load_coop<'a>(blob: &[u8], next: &'a mut [u8], reward: &'a mut [f32]) -> Result<CoopModel<'a>, CoopLoadError> {
    core_load_coop(blob, next, reward)
}

/// `predictor_core::plan` over the beams of a prediction, every robot sequence of `horizon` actions.
#[inline(never)]
pub fn plan(
    coop: &CoopModel<'_>,
    state: u8,
    prediction: &Prediction<{ crate::BEAMS_CAP }, { crate::HORIZON_CAP }>,
    horizon: usize,
) -> Result<Plan, PlanError> {
    predictor_core::plan(coop, state, &prediction.beams, Candidates::All { horizon })
}
