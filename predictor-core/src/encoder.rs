//! The streaming encoder: frames in, one at a time; the context (the encoder's final state) out.
//!
//! Each frame is embedded once, when it arrives. A [`ContextMode::Streaming`] model then advances its LSTM state by
//! one step per frame and its context is that state. A [`ContextMode::Window`] model keeps the embeddings of its last
//! W frames in a ring and re-encodes them from the zero state whenever a context is asked for (the paper's W = 3):
//! its per-frame cost is the embedding only, and each context costs W LSTM steps.

use crate::capacity::MAX_EMBED;
use crate::error::{Error, Field};
use crate::lstm::{CellInput, LstmState, lstm_step};
use crate::math::all_finite;
use crate::math::dense;
use crate::model::{ContextMode, Model};

/// The last `W` embedded frames, oldest first (`T` is `f32` on the float path, `i16` on the fixed-point path).
#[derive(Clone, Copy, Debug)]
pub struct Window<const W: usize, T = f32> {
    frames: [[T; MAX_EMBED]; W],
    /// Number of frames held (at most W).
    len: usize,
    /// Index of the slot the next frame goes into.
    next: usize,
}

impl<const W: usize, T: Copy + Default> Window<W, T> {
    /// An empty window.
    pub fn new() -> Self {
        Window { frames: [[T::default(); MAX_EMBED]; W], len: 0, next: 0 }
    }

    /// Forgets every frame.
    pub fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
    }

    /// Number of frames held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no frame is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds a frame, dropping the oldest when `limit` (at most W) frames are already held.
    pub(crate) fn push(&mut self, frame: &[T; MAX_EMBED], limit: usize) {
        let limit = limit.min(W);
        if limit == 0 {
            return;
        }
        if let Some(slot) = self.frames.get_mut(self.next) {
            *slot = *frame;
        }
        self.next = (self.next + 1) % limit;
        self.len = (self.len + 1).min(limit);
    }

    /// The frames held, oldest first, for a window of `limit` slots.
    pub(crate) fn iter(&self, limit: usize) -> impl Iterator<Item = &[T; MAX_EMBED]> {
        let limit = limit.min(W).max(1);
        let start = if self.len < limit { 0 } else { self.next };
        (0..self.len).filter_map(move |k| self.frames.get((start + k) % limit))
    }
}

impl<const W: usize, T: Copy + Default> Default for Window<W, T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The encoder of a model, with room for a window of up to `W` frames.
#[derive(Clone, Copy, Debug)]
pub struct Encoder<'m, const W: usize> {
    model: Model<'m>,
    state: LstmState,
    window: Window<W>,
    frames: u32,
}

impl<'m, const W: usize> Encoder<'m, W> {
    /// An encoder in its reset state. Fails when the model's window is longer than `W`.
    pub fn new(model: Model<'m>) -> Result<Self, Error> {
        if let ContextMode::Window(w) = model.dims().context
            && usize::from(w) > W
        {
            return Err(Error::OutOfRange { field: Field::Window, value: usize::from(w), max: W });
        }
        Ok(Encoder { model, state: LstmState::ZERO, window: Window::new(), frames: 0 })
    }

    /// The model.
    pub fn model(&self) -> &Model<'m> {
        &self.model
    }

    /// Forgets every observed frame: zero state, empty window.
    pub fn reset(&mut self) {
        self.state = LstmState::ZERO;
        self.window.clear();
        self.frames = 0;
    }

    /// Frames observed since the last reset (saturating).
    pub fn frames_seen(&self) -> u32 {
        self.frames
    }

    /// Takes one frame of F features. A frame of the wrong length or holding NaN or an infinity is rejected and
    /// leaves the encoder as it was.
    pub fn step(&mut self, frame: &[f32]) -> Result<(), Error> {
        let dims = self.model.dims();
        let f = usize::from(dims.features);
        if frame.len() != f {
            return Err(Error::FrameLength { expected: f, got: frame.len() });
        }
        if !all_finite(frame) {
            let index = frame.iter().position(|x| !x.is_finite()).unwrap_or(0);
            return Err(Error::NonFiniteFrame { index });
        }
        let mut e = [0.0f32; MAX_EMBED];
        let out = e.get_mut(..usize::from(dims.embed)).unwrap_or(&mut []);
        dense(self.model.embed_w, self.model.embed_b, frame, f, dims.activation, out);
        if !all_finite(out) {
            return Err(Error::NonFiniteState);
        }
        match dims.context {
            ContextMode::Streaming => {
                // Untouched on failure (see `lstm_step`): the state stays as it was.
                if !lstm_step(&self.model.encoder, CellInput::Dense(&e), &mut self.state) {
                    return Err(Error::NonFiniteState);
                }
            }
            ContextMode::Window(w) => self.window.push(&e, usize::from(w)),
        }
        self.frames = self.frames.saturating_add(1);
        Ok(())
    }

    /// The context: the encoder's final state over what has been observed (see the module docs for the two modes).
    /// Before any frame it is the zero state. Fails only when re-encoding a window overflows.
    pub fn context(&self) -> Result<LstmState, Error> {
        let mut s = LstmState::ZERO;
        self.context_into(&mut s)?;
        Ok(s)
    }

    /// [`Encoder::context`] written into `out` (the beam search's first state slot), saving a copy on the stack.
    pub fn context_into(&self, out: &mut LstmState) -> Result<(), Error> {
        match self.model.dims().context {
            ContextMode::Streaming => *out = self.state,
            ContextMode::Window(w) => {
                *out = LstmState::ZERO;
                for e in self.window.iter(usize::from(w)) {
                    if !lstm_step(&self.model.encoder, CellInput::Dense(e), out) {
                        return Err(Error::NonFiniteState);
                    }
                }
            }
        }
        Ok(())
    }
}
