//! The decoder as beam search sees it ([`Decoder`]: one step from a state and an input to the next action's
//! log-probabilities), the float model's implementation, and the decoder's first input.

use crate::capacity::{MAX_HIDDEN, MAX_VOCAB};
use crate::error::Error;
use crate::lstm::{LstmState, recurrent, step_shared};
use crate::math::dense_log_softmax;
use crate::model::{DecoderStart, Model, ModelKind};
use crate::prediction::Score;

/// What beam search needs of a decoder: one step from a state and an input to the next action's log-probabilities.
/// The float [`Model`] and the fixed-point [`crate::fixed::QModel`] implement it.
///
/// The steps from one state with different inputs may share work ([`Decoder::share`]): beam search expands a
/// hypothesis into up to `K` children, so the float model's recurrent product `W_hh h` is computed once per
/// hypothesis instead of once per child.
pub trait Decoder {
    /// The decoder state of one hypothesis.
    type State: Copy;
    /// The log-probability scalar.
    type Score: Score;
    /// What the steps from one state share (`()` when nothing is).
    type Shared;
    /// An initial `Shared` value (its contents do not matter: [`Decoder::share`] overwrites them).
    const SHARED: Self::Shared;
    /// Number of actions V (END included).
    fn vocab(&self) -> usize;
    /// The END action, when the model has one.
    fn end_action(&self) -> Option<u8>;
    /// Prepares the steps from `state` into `shared`: called before [`Decoder::decode`] from this state.
    fn share(&self, state: &Self::State, shared: &mut Self::Shared);
    /// Advances a state with the input index `input` (an action, or V for START) into `state` and writes the
    /// log-probabilities of the next action into the first V entries of `lp`. The step starts from the state
    /// `shared` was prepared from by [`Decoder::share`]: `from` when given (`state`'s contents then do not matter: a
    /// free slot), else the value `state` holds (a step in place). Fails when the state or the log-probabilities
    /// overflow. The log-probabilities are at most zero: beam search relies on it to skip, without a step, a
    /// hypothesis whose score is already below a full candidate list's last (none of its children could enter).
    fn decode(
        &self,
        shared: &Self::Shared,
        input: usize,
        from: Option<&Self::State>,
        state: &mut Self::State,
        lp: &mut [Self::Score; MAX_VOCAB],
    ) -> Result<(), Error>;
}

impl Decoder for Model<'_> {
    type State = LstmState;
    type Score = f32;
    type Shared = [f32; 4 * MAX_HIDDEN];
    const SHARED: [f32; 4 * MAX_HIDDEN] = [0.0; 4 * MAX_HIDDEN];
    fn vocab(&self) -> usize {
        usize::from(self.dims().vocab)
    }
    fn end_action(&self) -> Option<u8> {
        self.dims().end_action()
    }
    fn share(&self, state: &LstmState, shared: &mut [f32; 4 * MAX_HIDDEN]) {
        recurrent(&self.decoder, &state.h, shared);
    }
    fn decode(
        &self,
        shared: &[f32; 4 * MAX_HIDDEN],
        input: usize,
        from: Option<&LstmState>,
        state: &mut LstmState,
        lp: &mut [f32; MAX_VOCAB],
    ) -> Result<(), Error> {
        if decoder_step_shared(self, shared, input, from, state, lp) { Ok(()) } else { Err(Error::NonFiniteState) }
    }
}

/// The decoder's first input index for a model and an optional last observed action.
pub fn first_input(model: &Model<'_>, last_action: Option<u8>) -> Result<usize, Error> {
    first_input_for(model.dims(), last_action)
}

/// [`first_input`] from the dimensions.
pub(crate) fn first_input_for(dims: &crate::model::Dims, last_action: Option<u8>) -> Result<usize, Error> {
    if dims.kind != ModelKind::Anticipation {
        return Err(Error::WrongModelKind);
    }
    let v = usize::from(dims.vocab);
    match dims.decoder_start {
        DecoderStart::StartToken => Ok(v),
        DecoderStart::LastObserved => {
            let a = usize::from(last_action.ok_or(Error::MissingFirstAction)?);
            if a >= v {
                return Err(Error::ActionOutOfRange { action: a, vocab: v });
            }
            Ok(a)
        }
    }
}

/// One decoder step: advances `state` with `input` and writes the log-probabilities of the next action into `lp`
/// (the first V entries). A non-finite gate (an overflow) makes the log-probabilities NaN, which the callers
/// check.
pub fn decoder_step(model: &Model<'_>, input: usize, state: &mut LstmState, lp: &mut [f32; MAX_VOCAB]) {
    let mut r = [0.0f32; 4 * MAX_HIDDEN];
    recurrent(&model.decoder, &state.h, &mut r);
    let _finite = decoder_step_shared(model, &r, input, None, state, lp);
}

/// [`decoder_step`] given the recurrent product `r` of the parent's `h` (beam search's children of one hypothesis
/// share it), from `from` into `state` (in place when `from` is `None`). False when a log-probability is not finite.
fn decoder_step_shared(
    model: &Model<'_>,
    r: &[f32; 4 * MAX_HIDDEN],
    input: usize,
    from: Option<&LstmState>,
    state: &mut LstmState,
    lp: &mut [f32; MAX_VOCAB],
) -> bool {
    let dims = model.dims();
    let v = usize::from(dims.vocab);
    step_shared(&model.decoder, r, input, from, state);
    let out = lp.get_mut(..v).unwrap_or(&mut []);
    let inv = model.temperature.map(|(_, inv)| inv);
    dense_log_softmax(model.proj_w, model.proj_b, &state.h, usize::from(dims.hidden), inv, out).is_some()
}
