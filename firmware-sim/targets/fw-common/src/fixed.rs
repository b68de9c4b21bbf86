//! The loop for fixed-point models (scalar kind int8 or int16): the same ticks, predictions and trace as the float
//! loop, on integers. The model is read in place from the blob (no weight buffer) and the frames of a fixed-point
//! scenario are i16 readings in the model's input format, stored in the suite as sign-extended i32
//! ([`crate::input`]).
//!
//! Trace lines (compared, every value as 8 hex digits of its two's-complement bits): `p <tick> <beams> <mass>`
//! (Q30), `b <tick> <i> <actions> <log_prob> <prob>` (Q16, Q30), `x <tick> <h>...` (Q15), `y <tick> <c>...` (Q24),
//! `i <tick> <p>...` (Q30), and with a cooperation model `a <tick> <state> <first> <actions> <value> <candidate>`
//! (the value Q16; `predictor_core::fixed::plan`, rewards loaded to Q16 by integer operations). The scenario line's
//! kind is `qa` or `qi`; the cooperation model's `C` line is the float loop's.
//!
//! Nothing here executes a float operation: with the `fixed-only` feature the image holds no float code at all,
//! which the cross-target tests check on the RV32 image's symbols.

use crate::input::Scenario;
use crate::run::{Clock, cost_line, error_line, load_failed, scenario_start};
use crate::trace::{Writer, plan_error_code};
use crate::{CoopBuffers, FRAME_CAP, Platform};
use predictor_core::capacity::MAX_VOCAB;
use predictor_core::fixed::{QCoopModel, QModel, QState};
use predictor_core::{Dims, Error, LoadError, ModelKind};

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

    /// `QEncoder::context` (which cannot fail on integers: the zero state is never returned).
    #[inline(never)]
    pub fn context(a: &FwQAnticipator<'_>) -> QState {
        a.encoder().context().unwrap_or(QState::ZERO)
    }

    /// `QIntentionTracker::step`, copying the distribution into `out`; returns V.
    #[inline(never)]
    pub fn intention_step(t: &mut FwQTracker<'_>, frame: &[i16], out: &mut [i32]) -> Result<usize, Error> {
        let p = t.step(frame)?;
        for (o, &x) in out.iter_mut().zip(p) {
            *o = x;
        }
        Ok(p.len())
    }

    /// The tracker's context (as [`context`]).
    #[inline(never)]
    pub fn intention_context(t: &FwQTracker<'_>) -> QState {
        t.encoder().context().unwrap_or(QState::ZERO)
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

    /// `predictor_core::fixed::plan::plan` over the beams of a prediction, every robot sequence of `horizon` actions.
    #[inline(never)]
    pub fn plan(
        coop: &predictor_core::fixed::QCoopModel<'_>,
        state: u8,
        prediction: &Prediction<{ crate::BEAMS_CAP }, { crate::HORIZON_CAP }, i32>,
        horizon: usize,
    ) -> Result<predictor_core::fixed::QPlan, predictor_core::planner::PlanError> {
        let all = predictor_core::planner::Candidates::All { horizon };
        predictor_core::fixed::plan::plan(coop, state, &prediction.beams, all)
    }
}

/// A frame buffer at word alignment, as a controller's DMA buffer would be: the core's word-load kernels read
/// aligned frames (others go through its portable kernels, with the same results).
#[repr(C, align(4))]
struct FrameBuf([i16; FRAME_CAP]);

/// The fixed-point planner of a scenario: its cooperation model (rewards in Q16) and plan horizon.
type QPlanner<'c> = Option<(QCoopModel<'c>, usize)>;

/// Loads the scenario's cooperation model for the fixed-point planner (traced as the float loop's `C` line).
fn planner<'c, P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    dims: &Dims,
    coop: &'c mut CoopBuffers<'_>,
    w: &mut Writer<'_, P>,
) -> QPlanner<'c> {
    crate::run::load_planner(
        idx,
        sc,
        dims,
        w,
        move || calls::load_coop(sc.coop, &mut *coop.next, &mut *coop.reward_q16),
        |m: &QCoopModel<'_>| *m.dims(),
    )
}

fn words<P: Platform>(w: &mut Writer<'_, P>, tag: &str, tick: u32, values: impl Iterator<Item = u32>) {
    w.start(tag, tick);
    for v in values {
        w.word(v);
    }
    w.end();
}

fn context_lines<P: Platform>(w: &mut Writer<'_, P>, tick: u32, hidden: usize, ctx: &QState) {
    words(w, "x", tick, ctx.h.iter().take(hidden).map(|&v| i32::from(v) as u32));
    words(w, "y", tick, ctx.c.iter().take(hidden).map(|&v| v as u32));
}

/// Runs one fixed-point scenario (the blob's header names a fixed-point scalar kind).
pub fn run_scenario<P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    coop: &mut CoopBuffers<'_>,
    w: &mut Writer<'_, P>,
    clock: Clock,
) {
    let t0 = w.platform().counter();
    let loaded: Result<QModel<'_>, LoadError> = calls::load(sc.blob);
    let t1 = w.platform().counter();
    let model = match loaded {
        Ok(m) => m,
        Err(e) => return load_failed(idx, sc, &e, w),
    };
    let d = *model.dims();
    let anticipation = d.kind == ModelKind::Anticipation;
    scenario_start(idx, sc, &d, if anticipation { "qa" } else { "qi" }, clock.instructions(t0, t1), w);
    if anticipation {
        let planner = planner(idx, sc, &d, coop, w);
        anticipate(sc, model, planner, w, clock);
    } else {
        intention(sc, model, w, clock);
    }
    w.start("Z", idx);
    w.end();
}

fn anticipate<P: Platform>(
    sc: &Scenario<'_>,
    model: QModel<'_>,
    planner: QPlanner<'_>,
    w: &mut Writer<'_, P>,
    clock: Clock,
) {
    let hidden = usize::from(model.dims().hidden);
    let mut a = match FwQAnticipator::new(model) {
        Ok(a) => a,
        Err(e) => return error_line(w, 0, "new", &e),
    };
    let mut buf = FrameBuf([0; FRAME_CAP]);
    let every = u32::from(sc.predict_every);
    let (horizon, width) = (usize::from(sc.horizon), usize::from(sc.width));
    // The world state the planner plans from.
    let mut state = planner.as_ref().map_or(0, |(c, _)| c.dims().initial);
    for tick in 0..sc.frames {
        let Some(frame) = sc.frame_i16(tick as usize, &mut buf.0) else { break };
        let due = (tick + 1) % every == 0;
        w.platform().paint_stack();
        let t0 = w.platform().counter();
        let stepped: Result<(), Error> = calls::step(&mut a, frame);
        let t1 = w.platform().counter();
        let predicted = if due { Some(calls::predict(&mut a, horizon, width, sc.last_action)) } else { None };
        let t2 = w.platform().counter();
        let planned = match (&predicted, &planner) {
            (Some(Ok(pred)), Some((coop, h))) => Some(calls::plan(coop, state, pred, *h)),
            _ => None,
        };
        let t2p = w.platform().counter();
        let stack = w.platform().stack_used();
        let t3 = w.platform().counter();
        let ctx = if due { Some(calls::context(&a)) } else { None };
        let t4 = w.platform().counter();
        if let Err(e) = stepped {
            error_line(w, tick, "step", &e);
        }
        match predicted {
            Some(Ok(pred)) => {
                w.start("p", tick);
                w.dec(pred.beams.len() as u32);
                w.word(pred.mass as u32);
                w.end();
                for (i, beam) in pred.beams.iter().enumerate() {
                    w.start("b", tick);
                    w.dec(i as u32);
                    w.hex_bytes(&beam.actions);
                    w.word(beam.log_prob as u32);
                    w.word(beam.prob as u32);
                    w.end();
                }
                match (&planned, &planner) {
                    (Some(Ok(plan)), Some((coop, _))) => {
                        w.start("a", tick);
                        w.dec(u32::from(state));
                        w.dec(u32::from(plan.first()));
                        w.hex_bytes(plan.actions());
                        w.word(plan.value as u32);
                        w.dec(plan.candidate as u32);
                        w.end();
                        // The world moves by the most probable human action and the robot's first action.
                        let human = pred.beams.first().and_then(|b| b.actions.first().copied());
                        if let Some((next, _)) = human.and_then(|h| coop.step(state, h, plan.first())) {
                            state = next;
                        }
                    }
                    (Some(Err(e)), _) => {
                        w.start("E", tick);
                        w.text(" plan");
                        w.dec(plan_error_code(e));
                        w.end();
                    }
                    _ => {}
                }
            }
            Some(Err(e)) => error_line(w, tick, "predict", &e),
            None => {}
        }
        if let Some(ctx) = ctx {
            context_lines(w, tick, hidden, &ctx);
        }
        let (p, c) = if due { (clock.instructions(t1, t2), clock.instructions(t3, t4)) } else { (0, 0) };
        let pl = if planned.is_some() { clock.instructions(t2, t2p) } else { 0 };
        cost_line(w, tick, [clock.instructions(t0, t1), p, c], stack, pl);
    }
}

fn intention<P: Platform>(sc: &Scenario<'_>, model: QModel<'_>, w: &mut Writer<'_, P>, clock: Clock) {
    let hidden = usize::from(model.dims().hidden);
    let mut t = match FwQTracker::new(model) {
        Ok(t) => t,
        Err(e) => return error_line(w, 0, "new", &e),
    };
    let mut buf = FrameBuf([0; FRAME_CAP]);
    let mut probs = [0i32; MAX_VOCAB];
    for tick in 0..sc.frames {
        let Some(frame) = sc.frame_i16(tick as usize, &mut buf.0) else { break };
        w.platform().paint_stack();
        let t0 = w.platform().counter();
        let stepped = calls::intention_step(&mut t, frame, &mut probs);
        let t1 = w.platform().counter();
        let stack = w.platform().stack_used();
        let t2 = w.platform().counter();
        let ctx = calls::intention_context(&t);
        let t3 = w.platform().counter();
        match stepped {
            Ok(v) => words(w, "i", tick, probs.iter().take(v).map(|&p| p as u32)),
            Err(e) => error_line(w, tick, "step", &e),
        }
        context_lines(w, tick, hidden, &ctx);
        cost_line(w, tick, [clock.instructions(t0, t1), 0, clock.instructions(t2, t3)], stack, 0);
    }
}
