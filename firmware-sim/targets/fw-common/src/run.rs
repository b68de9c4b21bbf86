//! The float model's scenario: one encoder step per frame, a prediction every M ticks and a plan after it, everything
//! traced; and the trace lines the fixed-point loop ([`crate::fixed`]) shares.

use crate::calls;
use crate::input::Scenario;
use crate::trace::{Writer, coop_load_error_code, error_code, load_error_code, plan_error_code};
use crate::{COUNTER_UNITS_PER_INSTRUCTION, CoopBuffers, FRAME_CAP, FwAnticipator, FwTracker, Platform};
use predictor_core::{ContextMode, CoopModel, Dims, LstmState, Model, ModelKind};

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

fn window(d: &Dims) -> u32 {
    match d.context {
        ContextMode::Streaming => 0,
        ContextMode::Window(w) => u32::from(w),
    }
}

/// The planner of a scenario: its cooperation model and plan horizon.
type Planner<'c> = Option<(CoopModel<'c>, usize)>;

/// Loads the scenario's cooperation model (traced as a `C` line) and checks it against the anticipation model.
fn planner<'c, P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    dims: &Dims,
    coop: &'c mut CoopBuffers<'_>,
    w: &mut Writer<'_, P>,
) -> Planner<'c> {
    load_planner(idx, sc, dims, w, move || calls::load_coop(sc.coop, &mut *coop.next, &mut *coop.reward), |m| *m.dims())
}

/// The `C` line and the checks of a scenario's cooperation model, for either planner: `load` loads it (only when the
/// scenario has one), `dims` reads its dimensions.
pub(crate) fn load_planner<M, P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    dims: &Dims,
    w: &mut Writer<'_, P>,
    load: impl FnOnce() -> Result<M, predictor_core::planner::CoopLoadError>,
    coop_dims: impl Fn(&M) -> predictor_core::planner::CoopDims,
) -> Option<(M, usize)> {
    if sc.coop.is_empty() {
        return None;
    }
    w.start("C", idx);
    let m = match load() {
        Ok(m) => m,
        Err(e) => {
            w.text(" load");
            w.dec(coop_load_error_code(&e));
            w.end();
            return None;
        }
    };
    let d = coop_dims(&m);
    for v in [d.states, d.human, d.robot, d.initial, sc.plan_horizon] {
        w.dec(u32::from(v));
    }
    w.end();
    let (model, coop) = (usize::from(dims.vocab), usize::from(d.human));
    if model != coop {
        w.start("E", 0);
        w.text(" coop");
        w.dec(plan_error_code(&predictor_core::planner::PlanError::VocabularyMismatch { model, coop }));
        w.end();
        return None;
    }
    (sc.plan_horizon > 0).then_some((m, usize::from(sc.plan_horizon)))
}

/// Runs one scenario of a float model.
pub(crate) fn run_scenario<P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    params: &mut [f32],
    coop: &mut CoopBuffers<'_>,
    w: &mut Writer<'_, P>,
    clock: Clock,
) {
    let t0 = w.platform().counter();
    let loaded = calls::load(sc.blob, params);
    let t1 = w.platform().counter();
    let model = match loaded {
        Ok(m) => m,
        Err(e) => return load_failed(idx, sc, &e, w),
    };
    let d = *model.dims();
    let anticipation = d.kind == ModelKind::Anticipation;
    scenario_start(idx, sc, &d, if anticipation { "a" } else { "i" }, clock.instructions(t0, t1), w);
    if anticipation {
        let planner = planner(idx, sc, &d, coop, w);
        anticipate(sc, model, planner, w, clock);
    } else {
        intention(sc, model, w, clock);
    }
    w.start("Z", idx);
    w.end();
}

/// The `S ... load <code>` and `Z` lines of a scenario whose blob did not load.
pub(crate) fn load_failed<P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    e: &predictor_core::LoadError,
    w: &mut Writer<'_, P>,
) {
    w.start("S", idx);
    w.dec(sc.id);
    w.text(" load");
    w.dec(load_error_code(e));
    w.end();
    w.start("Z", idx);
    w.end();
}

/// The `S` line of a scenario whose model loaded (`kind`: `a`, `i`, or the fixed-point `qa`, `qi`) and its `L` line
/// (`load` instructions spent loading).
pub(crate) fn scenario_start<P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    d: &Dims,
    kind: &str,
    load: u32,
    w: &mut Writer<'_, P>,
) {
    w.start("S", idx);
    w.dec(sc.id);
    w.byte(b' ');
    w.text(kind);
    for v in [d.features, d.embed, d.hidden, d.vocab] {
        w.dec(u32::from(v));
    }
    w.dec(window(d));
    if d.kind == ModelKind::Anticipation {
        w.dec(u32::from(sc.width));
        w.dec(u32::from(sc.horizon));
        w.dec(u32::from(sc.predict_every));
    } else {
        w.text(" 0 0 1");
    }
    w.end();
    w.start("L", idx);
    w.dec(load);
    w.end();
}

/// An `E` line: a core call failed.
pub(crate) fn error_line<P: Platform>(w: &mut Writer<'_, P>, tick: u32, call: &str, e: &predictor_core::Error) {
    w.start("E", tick);
    w.byte(b' ');
    w.text(call);
    w.dec(error_code(e));
    w.end();
}

fn context_lines<P: Platform>(w: &mut Writer<'_, P>, tick: u32, hidden: usize, ctx: &LstmState) {
    w.floats("X", tick, ctx.h.get(..hidden).unwrap_or(&[]));
    w.floats("Y", tick, ctx.c.get(..hidden).unwrap_or(&[]));
}

/// A `K` line: the costs of one tick.
pub(crate) fn cost_line<P: Platform>(w: &mut Writer<'_, P>, tick: u32, costs: [u32; 3], stack: u32, plan: u32) {
    w.start("K", tick);
    for c in costs {
        w.dec(c);
    }
    w.dec(stack);
    w.dec(plan);
    w.end();
}

fn anticipate<P: Platform>(
    sc: &Scenario<'_>,
    model: Model<'_>,
    planner: Planner<'_>,
    w: &mut Writer<'_, P>,
    clock: Clock,
) {
    let hidden = usize::from(model.dims().hidden);
    let mut a = match FwAnticipator::new(model) {
        Ok(a) => a,
        Err(e) => return error_line(w, 0, "new", &e),
    };
    let mut buf = [0.0f32; FRAME_CAP];
    let every = u32::from(sc.predict_every);
    let (horizon, width) = (usize::from(sc.horizon), usize::from(sc.width));
    // The world state the planner plans from.
    let mut state = planner.as_ref().map_or(0, |(c, _)| c.dims().initial);
    for tick in 0..sc.frames {
        let Some(frame) = sc.frame(tick as usize, &mut buf) else { break };
        let due = (tick + 1) % every == 0;
        w.platform().paint_stack();
        let t0 = w.platform().counter();
        let stepped = calls::step(&mut a, frame);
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
                w.start("P", tick);
                w.dec(pred.beams.len() as u32);
                w.f32(pred.mass);
                w.end();
                for (i, beam) in pred.beams.iter().enumerate() {
                    w.start("B", tick);
                    w.dec(i as u32);
                    w.hex_bytes(&beam.actions);
                    w.f32(beam.log_prob);
                    w.f32(beam.prob);
                    w.end();
                }
                match (&planned, &planner) {
                    (Some(Ok(plan)), Some((coop, _))) => {
                        w.start("A", tick);
                        w.dec(u32::from(state));
                        w.dec(u32::from(plan.first()));
                        w.hex_bytes(plan.actions());
                        w.f32(plan.value);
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
        match ctx {
            Some(Ok(ctx)) => context_lines(w, tick, hidden, &ctx),
            Some(Err(e)) => error_line(w, tick, "context", &e),
            None => {}
        }
        let (p, c) = if due { (clock.instructions(t1, t2), clock.instructions(t3, t4)) } else { (0, 0) };
        let pl = if planned.is_some() { clock.instructions(t2, t2p) } else { 0 };
        cost_line(w, tick, [clock.instructions(t0, t1), p, c], stack, pl);
    }
}

fn intention<P: Platform>(sc: &Scenario<'_>, model: Model<'_>, w: &mut Writer<'_, P>, clock: Clock) {
    let hidden = usize::from(model.dims().hidden);
    let mut t = match FwTracker::new(model) {
        Ok(t) => t,
        Err(e) => return error_line(w, 0, "new", &e),
    };
    let mut buf = [0.0f32; FRAME_CAP];
    let mut probs = [0.0f32; predictor_core::capacity::MAX_VOCAB];
    for tick in 0..sc.frames {
        let Some(frame) = sc.frame(tick as usize, &mut buf) else { break };
        w.platform().paint_stack();
        let t0 = w.platform().counter();
        let stepped = calls::intention_step(&mut t, frame, &mut probs);
        let t1 = w.platform().counter();
        let stack = w.platform().stack_used();
        let t2 = w.platform().counter();
        let ctx = calls::intention_context(&t);
        let t3 = w.platform().counter();
        match stepped {
            Ok(v) => w.floats("I", tick, probs.get(..v).unwrap_or(&[])),
            Err(e) => error_line(w, tick, "step", &e),
        }
        match ctx {
            Ok(ctx) => context_lines(w, tick, hidden, &ctx),
            Err(e) => error_line(w, tick, "context", &e),
        }
        cost_line(w, tick, [clock.instructions(t0, t1), 0, clock.instructions(t2, t3)], stack, 0);
    }
}
