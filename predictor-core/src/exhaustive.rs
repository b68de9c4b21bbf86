//! Every future, for tests and the host's exact expectations: the reference the beam search is checked against.

use crate::capacity::{MAX_EXHAUSTIVE_HORIZON, MAX_VOCAB};
use crate::decoder::decoder_step;
use crate::error::{Error, Field};
use crate::lstm::LstmState;
use crate::model::Model;

/// Visits every action sequence of `horizon` steps with its summed log-probability (computed in the same order as
/// beam search), depth first in increasing action order. With END, a sequence continues only with END after its first
/// END, so each variable-length future is visited once. For tests and the host's exact expectations: V^N visits.
pub fn exhaustive(
    model: &Model<'_>,
    context: &LstmState,
    first: usize,
    horizon: usize,
    visit: &mut dyn FnMut(&[u8], f32),
) -> Result<(), Error> {
    if horizon == 0 || horizon > MAX_EXHAUSTIVE_HORIZON {
        return Err(Error::OutOfRange { field: Field::Horizon, value: horizon, max: MAX_EXHAUSTIVE_HORIZON });
    }
    let v = usize::from(model.dims().vocab);
    if first > v {
        return Err(Error::ActionOutOfRange { action: first, vocab: v + 1 });
    }
    let end = model.dims().end_action();
    let mut actions = [0u8; MAX_EXHAUSTIVE_HORIZON];
    let mut states = [LstmState::ZERO; MAX_EXHAUSTIVE_HORIZON];
    let mut lps = [[0.0f32; MAX_VOCAB]; MAX_EXHAUSTIVE_HORIZON];
    let mut scores = [0.0f32; MAX_EXHAUSTIVE_HORIZON + 1];
    // next[t]: the next action to try at depth t.
    let mut next = [0usize; MAX_EXHAUSTIVE_HORIZON];
    let mut t = 0usize;
    // Enter depth 0.
    if let (Some(s), Some(lp)) = (states.get_mut(0), lps.get_mut(0)) {
        *s = *context;
        decoder_step(model, first, s, lp);
    }
    loop {
        let finished = t > 0 && end.is_some() && actions.get(t - 1).copied() == end;
        let a = next.get(t).copied().unwrap_or(v);
        let (limit, forced) = if finished { (1, end.unwrap_or(0)) } else { (v, 0) };
        if a >= limit {
            // Depth exhausted: back up.
            if t == 0 {
                return Ok(());
            }
            t -= 1;
            continue;
        }
        if let Some(n) = next.get_mut(t) {
            *n = a + 1;
        }
        let action = if finished { forced } else { a as u8 };
        let step = if finished { 0.0 } else { lps.get(t).and_then(|lp| lp.get(a)).copied().unwrap_or(0.0) };
        let score = scores.get(t).copied().unwrap_or(0.0) + step;
        if let Some(x) = actions.get_mut(t) {
            *x = action;
        }
        if let Some(s) = scores.get_mut(t + 1) {
            *s = score;
        }
        if t + 1 == horizon {
            visit(actions.get(..horizon).unwrap_or(&[]), score);
            continue;
        }
        // Descend: the state after consuming `action` (not needed once finished).
        if !finished && Some(action) != end {
            let parent = states.get(t).copied().unwrap_or(LstmState::ZERO);
            if let (Some(s), Some(lp)) = (states.get_mut(t + 1), lps.get_mut(t + 1)) {
                *s = parent;
                decoder_step(model, usize::from(action), s, lp);
            }
        }
        t += 1;
        if let Some(n) = next.get_mut(t) {
            *n = 0;
        }
    }
}
