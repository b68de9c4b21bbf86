//! Intention recognition: after every frame, a distribution over the intentions that sharpens as the movement is
//! observed (the paper's black box for feature importance). Written once over a [`Backend`]: [`IntentionTracker`] is
//! the float one and [`crate::fixed::QIntentionTracker`] the fixed-point one (probabilities in Q30).

use crate::backend::Backend;
use crate::capacity::MAX_VOCAB;
use crate::encoder::EncoderOf;
use crate::error::Error;
use crate::model::{Model, ModelKind};
use crate::prediction::Score;

/// Streams frames through an intention model; `W` is the window capacity (used when the model encodes windows).
#[derive(Clone, Copy, Debug)]
pub struct IntentionTrackerOf<M: Backend, const W: usize> {
    encoder: EncoderOf<M, W>,
    probs: [M::Score; MAX_VOCAB],
}

/// The float intention tracker.
pub type IntentionTracker<'m, const W: usize> = IntentionTrackerOf<Model<'m>, W>;

impl<M: Backend, const W: usize> IntentionTrackerOf<M, W> {
    /// A tracker in its reset state. Fails for an anticipation model or a window longer than `W`.
    pub fn new(model: M) -> Result<Self, Error> {
        if model.dims().kind != ModelKind::Intention {
            return Err(Error::WrongModelKind);
        }
        Ok(IntentionTrackerOf { encoder: EncoderOf::new(model)?, probs: [M::Score::ZERO; MAX_VOCAB] })
    }

    /// Forgets every observed frame and the distribution.
    pub fn reset(&mut self) {
        self.encoder.reset();
        self.probs = [M::Score::ZERO; MAX_VOCAB];
    }

    /// Takes one frame and returns the distribution over the V intentions after it: `softmax(proj.weight * h +
    /// proj.bias)` for the context h (the logits divided by the model's temperature, when it has one, as
    /// [`crate::temperature`] documents).
    pub fn step(&mut self, frame: &[M::Frame]) -> Result<&[M::Score], Error> {
        self.encoder.step(frame)?;
        let (encoder, probs) = (&self.encoder, &mut self.probs);
        let model = encoder.model();
        let v = usize::from(model.dims().vocab);
        let out = probs.get_mut(..v).unwrap_or(&mut []);
        encoder.with_context(|ctx| model.intention(ctx, &mut *out))??;
        Ok(out)
    }

    /// The distribution after the last frame (zeros before the first).
    pub fn probabilities(&self) -> &[M::Score] {
        let v = usize::from(self.encoder.model().dims().vocab);
        self.probs.get(..v).unwrap_or(&[])
    }

    /// The most probable intention after the last frame (lowest id on ties), or `None` before the first frame.
    pub fn argmax(&self) -> Option<usize> {
        if self.encoder.frames_seen() == 0 {
            return None;
        }
        M::argmax(self.probabilities())
    }

    /// The encoder.
    pub fn encoder(&self) -> &EncoderOf<M, W> {
        &self.encoder
    }
}
