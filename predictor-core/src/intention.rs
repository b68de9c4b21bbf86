//! Intention recognition: after every frame, a distribution over the intentions that sharpens as the movement is
//! observed (the paper's black box for feature importance).

use crate::capacity::MAX_VOCAB;
use crate::encoder::Encoder;
use crate::error::Error;
use crate::math::dense;
use crate::math::softmax;
use crate::model::{Activation, Model, ModelKind};

/// Streams frames through an intention model; `W` is the window capacity (used when the model encodes windows).
#[derive(Clone, Copy, Debug)]
pub struct IntentionTracker<'m, const W: usize> {
    encoder: Encoder<'m, W>,
    probs: [f32; MAX_VOCAB],
}

impl<'m, const W: usize> IntentionTracker<'m, W> {
    /// A tracker in its reset state. Fails for an anticipation model or a window longer than `W`.
    pub fn new(model: Model<'m>) -> Result<Self, Error> {
        if model.dims().kind != ModelKind::Intention {
            return Err(Error::WrongModelKind);
        }
        Ok(IntentionTracker { encoder: Encoder::new(model)?, probs: [0.0; MAX_VOCAB] })
    }

    /// Forgets every frame.
    pub fn reset(&mut self) {
        self.encoder.reset();
        self.probs = [0.0; MAX_VOCAB];
    }

    /// Takes one frame and returns the distribution over the V intentions after it:
    /// `softmax(proj.weight * h + proj.bias)` for the context h (the logits divided by the model's temperature, when
    /// it has one, as [`crate::temperature`] documents).
    pub fn step(&mut self, frame: &[f32]) -> Result<&[f32], Error> {
        self.encoder.step(frame)?;
        let ctx = self.encoder.context()?;
        let model = self.encoder.model();
        let v = usize::from(model.dims().vocab);
        let h = usize::from(model.dims().hidden);
        let out = self.probs.get_mut(..v).unwrap_or(&mut []);
        dense(model.proj_w, model.proj_b, &ctx.h, h, Activation::Identity, out);
        if let Some((_, inv)) = model.temperature {
            crate::temperature::scale_f32(out, inv);
        }
        softmax(out);
        if !crate::math::all_finite(out) {
            return Err(Error::NonFiniteState);
        }
        Ok(out)
    }

    /// The distribution after the last frame (zeros before the first).
    pub fn probabilities(&self) -> &[f32] {
        let v = usize::from(self.encoder.model().dims().vocab);
        self.probs.get(..v).unwrap_or(&[])
    }

    /// The most probable intention after the last frame (lowest id on ties), or `None` before the first frame.
    pub fn argmax(&self) -> Option<usize> {
        if self.encoder.frames_seen() == 0 {
            return None;
        }
        crate::prediction::argmax(self.probabilities())
    }

    /// The encoder.
    pub fn encoder(&self) -> &Encoder<'m, W> {
        &self.encoder
    }
}
