//! The scenario loop, written once for both number systems: a [`Path`] says how its models load, step, predict and
//! plan (through the non-inlined calls of [`crate::calls`] and [`crate::fixed::calls`], which the cost and footprint
//! reports measure) and how its values go into the trace. [`crate::float::Float`] and [`crate::fixed::Fixed`] are
//! the two paths.
//!
//! Per tick: one encoder step per frame, a prediction every M ticks with its context and a plan after it
//! (anticipation), or the distribution and the context after every frame (intention). Every value is traced as its
//! raw bits, and each tick's costs as a separate, uncompared `K` line.

use crate::input::Scenario;
use crate::platform::Clock;
use crate::trace::{Writer, coop_load_error_code, error_code, load_error_code, plan_error_code};
use crate::{BEAMS_CAP, CoopBuffers, HORIZON_CAP, Platform};
use predictor_core::capacity::MAX_VOCAB;
use predictor_core::planner::{CoopDims, CoopLoadError, PlanError};
use predictor_core::{ContextMode, Dims, Error, LoadError, ModelKind, Prediction};

/// The prediction the firmware's anticipator returns, on a path with scores `S`.
pub type FwPrediction<S> = Prediction<BEAMS_CAP, HORIZON_CAP, S>;

/// A number system as the loop runs it.
pub trait Path {
    /// The loaded model.
    type Model<'m>: Copy;
    /// The firmware's anticipator.
    type Anticipator<'m>;
    /// The firmware's intention tracker.
    type Tracker<'m>;
    /// A frame's element.
    type Frame: Copy;
    /// The buffer a frame is read into.
    type FrameBuf;
    /// A log-probability or probability.
    type Score: Copy + Default;
    /// An encoder state (a context).
    type State;
    /// The cooperation model.
    type Coop<'c>;
    /// A plan.
    type Plan;
    /// The scenario line's model kinds: anticipation, intention.
    const KINDS: [&'static str; 2];
    /// The trace tags of the prediction, beam, plan, hidden state, cell state and intention lines.
    const TAGS: [&'static str; 6];
    /// An empty frame buffer.
    const FRAME_BUF: Self::FrameBuf;

    /// Loads a model (the float path into `params`, the fixed-point path in place).
    fn load<'a>(blob: &'a [u8], params: &'a mut [f32]) -> Result<Self::Model<'a>, LoadError>;
    /// The model's dimensions.
    fn dims(model: &Self::Model<'_>) -> Dims;
    /// A fresh anticipator.
    fn anticipator<'m>(model: Self::Model<'m>) -> Result<Self::Anticipator<'m>, Error>;
    /// A fresh tracker.
    fn tracker<'m>(model: Self::Model<'m>) -> Result<Self::Tracker<'m>, Error>;
    /// Frame `tick` of the scenario in the path's format.
    fn frame<'b>(sc: &Scenario<'_>, tick: usize, buf: &'b mut Self::FrameBuf) -> Option<&'b [Self::Frame]>;
    /// One encoder step.
    fn step(a: &mut Self::Anticipator<'_>, frame: &[Self::Frame]) -> Result<(), Error>;
    /// A prediction.
    fn predict(
        a: &mut Self::Anticipator<'_>,
        horizon: usize,
        width: usize,
        last: Option<u8>,
    ) -> Result<FwPrediction<Self::Score>, Error>;
    /// The anticipator's context.
    fn context(a: &Self::Anticipator<'_>) -> Result<Self::State, Error>;
    /// One tracker step, the distribution copied into `out`; returns V.
    fn intention_step(
        t: &mut Self::Tracker<'_>,
        frame: &[Self::Frame],
        out: &mut [Self::Score; MAX_VOCAB],
    ) -> Result<usize, Error>;
    /// The tracker's context.
    fn intention_context(t: &Self::Tracker<'_>) -> Result<Self::State, Error>;
    /// Loads the cooperation model into the buffers the path's planner reads.
    fn load_coop<'c>(blob: &[u8], coop: &'c mut CoopBuffers<'_>) -> Result<Self::Coop<'c>, CoopLoadError>;
    /// The cooperation model's dimensions.
    fn coop_dims(coop: &Self::Coop<'_>) -> CoopDims;
    /// The world state after a human and a robot action, if the model has the transition.
    fn coop_step(coop: &Self::Coop<'_>, state: u8, human: u8, robot: u8) -> Option<u8>;
    /// The plan of best expected reward over the prediction's beams, every robot sequence of `horizon` actions.
    fn plan(
        coop: &Self::Coop<'_>,
        state: u8,
        prediction: &FwPrediction<Self::Score>,
        horizon: usize,
    ) -> Result<Self::Plan, PlanError>;
    /// A plan's first action, its actions, the bits of its value and its candidate index.
    fn plan_fields(plan: &Self::Plan) -> (u8, &[u8], u32, usize);
    /// The trace's bits of a score.
    fn bits(score: Self::Score) -> u32;
    /// The bits of entry `i` of a state's hidden vector (or its cell vector, when `cell`), if it has one.
    fn state_bits(state: &Self::State, cell: bool, i: usize) -> Option<u32>;
}

/// Runs one scenario on path `S`.
pub(crate) fn run_scenario<S: Path, P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    params: &mut [f32],
    coop: &mut CoopBuffers<'_>,
    w: &mut Writer<'_, P>,
    clock: Clock,
) {
    let t0 = w.platform().counter();
    let loaded = S::load(sc.blob, params);
    let t1 = w.platform().counter();
    let model = match loaded {
        Ok(m) => m,
        Err(e) => return load_failed(idx, sc, &e, w),
    };
    let d = S::dims(&model);
    let anticipation = d.kind == ModelKind::Anticipation;
    let [kind_a, kind_i] = S::KINDS;
    scenario_start(idx, sc, &d, if anticipation { kind_a } else { kind_i }, clock.instructions(t0, t1), w);
    if anticipation {
        let planner = planner::<S, P>(idx, sc, &d, coop, w);
        anticipate::<S, P>(sc, model, planner, w, clock);
    } else {
        intention::<S, P>(sc, model, w, clock);
    }
    w.start("Z", idx);
    w.end();
}

fn window(d: &Dims) -> u32 {
    match d.context {
        ContextMode::Streaming => 0,
        ContextMode::Window(w) => u32::from(w),
    }
}

/// The `C` line and the checks of a scenario's cooperation model, loaded only when the scenario has one; with it
/// the plan horizon.
fn planner<'c, S: Path, P: Platform>(
    idx: u32,
    sc: &Scenario<'_>,
    dims: &Dims,
    coop: &'c mut CoopBuffers<'_>,
    w: &mut Writer<'_, P>,
) -> Option<(S::Coop<'c>, usize)> {
    if sc.coop.is_empty() {
        return None;
    }
    w.start("C", idx);
    let m = match S::load_coop(sc.coop, coop) {
        Ok(m) => m,
        Err(e) => {
            w.text(" load");
            w.dec(coop_load_error_code(&e));
            w.end();
            return None;
        }
    };
    let d = S::coop_dims(&m);
    for v in [d.states, d.human, d.robot, d.initial, sc.plan_horizon] {
        w.dec(u32::from(v));
    }
    w.end();
    let (model, coop) = (usize::from(dims.vocab), usize::from(d.human));
    if model != coop {
        w.start("E", 0);
        w.text(" coop");
        w.dec(plan_error_code(&PlanError::VocabularyMismatch { model, coop }));
        w.end();
        return None;
    }
    (sc.plan_horizon > 0).then_some((m, usize::from(sc.plan_horizon)))
}

/// The `S ... load <code>` and `Z` lines of a scenario whose blob did not load.
fn load_failed<P: Platform>(idx: u32, sc: &Scenario<'_>, e: &LoadError, w: &mut Writer<'_, P>) {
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
fn scenario_start<P: Platform>(idx: u32, sc: &Scenario<'_>, d: &Dims, kind: &str, load: u32, w: &mut Writer<'_, P>) {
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
fn error_line<P: Platform>(w: &mut Writer<'_, P>, tick: u32, call: &str, e: &Error) {
    w.start("E", tick);
    w.byte(b' ');
    w.text(call);
    w.dec(error_code(e));
    w.end();
}

/// The hidden and cell state lines of a context.
fn context_lines<S: Path, P: Platform>(w: &mut Writer<'_, P>, tick: u32, hidden: usize, ctx: &S::State) {
    let [.., h_tag, c_tag, _] = S::TAGS;
    for (tag, cell) in [(h_tag, false), (c_tag, true)] {
        w.start(tag, tick);
        for bits in (0..hidden).map_while(|i| S::state_bits(ctx, cell, i)) {
            w.word(bits);
        }
        w.end();
    }
}

/// A `K` line: the costs of one tick.
fn cost_line<P: Platform>(w: &mut Writer<'_, P>, tick: u32, costs: [u32; 3], stack: u32, plan: u32) {
    w.start("K", tick);
    for c in costs {
        w.dec(c);
    }
    w.dec(stack);
    w.dec(plan);
    w.end();
}

/// The prediction's line and one line per beam.
fn prediction_lines<S: Path, P: Platform>(w: &mut Writer<'_, P>, tick: u32, pred: &FwPrediction<S::Score>) {
    let [p_tag, b_tag, ..] = S::TAGS;
    w.start(p_tag, tick);
    w.dec(pred.beams.len() as u32);
    w.word(S::bits(pred.mass));
    w.end();
    for (i, beam) in pred.beams.iter().enumerate() {
        w.start(b_tag, tick);
        w.dec(i as u32);
        w.hex_bytes(&beam.actions);
        w.word(S::bits(beam.log_prob));
        w.word(S::bits(beam.prob));
        w.end();
    }
}

fn anticipate<S: Path, P: Platform>(
    sc: &Scenario<'_>,
    model: S::Model<'_>,
    planner: Option<(S::Coop<'_>, usize)>,
    w: &mut Writer<'_, P>,
    clock: Clock,
) {
    let hidden = usize::from(S::dims(&model).hidden);
    let mut a = match S::anticipator(model) {
        Ok(a) => a,
        Err(e) => return error_line(w, 0, "new", &e),
    };
    let mut buf = S::FRAME_BUF;
    let every = u32::from(sc.predict_every);
    let (horizon, width) = (usize::from(sc.horizon), usize::from(sc.width));
    // The world state the planner plans from.
    let mut state = planner.as_ref().map_or(0, |(c, _)| S::coop_dims(c).initial);
    for tick in 0..sc.frames {
        let Some(frame) = S::frame(sc, tick as usize, &mut buf) else { break };
        let due = (tick + 1) % every == 0;
        w.platform().paint_stack();
        let t0 = w.platform().counter();
        let stepped = S::step(&mut a, frame);
        let t1 = w.platform().counter();
        let predicted = if due { Some(S::predict(&mut a, horizon, width, sc.last_action)) } else { None };
        let t2 = w.platform().counter();
        let planned = match (&predicted, &planner) {
            (Some(Ok(pred)), Some((coop, h))) => Some(S::plan(coop, state, pred, *h)),
            _ => None,
        };
        let t2p = w.platform().counter();
        let stack = w.platform().stack_used();
        let t3 = w.platform().counter();
        let ctx = if due { Some(S::context(&a)) } else { None };
        let t4 = w.platform().counter();
        if let Err(e) = stepped {
            error_line(w, tick, "step", &e);
        }
        match predicted {
            Some(Ok(pred)) => {
                prediction_lines::<S, P>(w, tick, &pred);
                match (&planned, &planner) {
                    (Some(Ok(plan)), Some((coop, _))) => {
                        let (first, actions, value, candidate) = S::plan_fields(plan);
                        w.start(S::TAGS[2], tick);
                        w.dec(u32::from(state));
                        w.dec(u32::from(first));
                        w.hex_bytes(actions);
                        w.word(value);
                        w.dec(candidate as u32);
                        w.end();
                        // The world moves by the most probable human action and the robot's first action.
                        let human = pred.beams.first().and_then(|b| b.actions.first().copied());
                        if let Some(next) = human.and_then(|h| S::coop_step(coop, state, h, first)) {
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
            Some(Ok(ctx)) => context_lines::<S, P>(w, tick, hidden, &ctx),
            Some(Err(e)) => error_line(w, tick, "context", &e),
            None => {}
        }
        let (p, c) = if due { (clock.instructions(t1, t2), clock.instructions(t3, t4)) } else { (0, 0) };
        let pl = if planned.is_some() { clock.instructions(t2, t2p) } else { 0 };
        cost_line(w, tick, [clock.instructions(t0, t1), p, c], stack, pl);
    }
}

fn intention<S: Path, P: Platform>(sc: &Scenario<'_>, model: S::Model<'_>, w: &mut Writer<'_, P>, clock: Clock) {
    let hidden = usize::from(S::dims(&model).hidden);
    let mut t = match S::tracker(model) {
        Ok(t) => t,
        Err(e) => return error_line(w, 0, "new", &e),
    };
    let mut buf = S::FRAME_BUF;
    let mut probs = [S::Score::default(); MAX_VOCAB];
    for tick in 0..sc.frames {
        let Some(frame) = S::frame(sc, tick as usize, &mut buf) else { break };
        w.platform().paint_stack();
        let t0 = w.platform().counter();
        let stepped = S::intention_step(&mut t, frame, &mut probs);
        let t1 = w.platform().counter();
        let stack = w.platform().stack_used();
        let t2 = w.platform().counter();
        let ctx = S::intention_context(&t);
        let t3 = w.platform().counter();
        match stepped {
            Ok(v) => {
                w.start(S::TAGS[5], tick);
                for &p in probs.iter().take(v) {
                    w.word(S::bits(p));
                }
                w.end();
            }
            Err(e) => error_line(w, tick, "step", &e),
        }
        match ctx {
            Ok(ctx) => context_lines::<S, P>(w, tick, hidden, &ctx),
            Err(e) => error_line(w, tick, "context", &e),
        }
        cost_line(w, tick, [clock.instructions(t0, t1), 0, clock.instructions(t2, t3)], stack, 0);
    }
}
