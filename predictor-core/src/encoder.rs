//! The streaming encoder: frames in, one at a time; the context (the encoder's final state) out.
//!
//! Each frame is embedded once, when it arrives. A [`ContextMode::Streaming`] model then advances its LSTM state by
//! one step per frame and its context is that state. A [`ContextMode::Window`] model keeps the embeddings of its last
//! W frames in a ring and re-encodes them from the zero state whenever a context is asked for (the paper's W = 3):
//! its per-frame cost is the embedding only, and each context costs W LSTM steps.

use crate::backend::Backend;
use crate::capacity::MAX_EMBED;
use crate::error::{Error, Field};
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

/// The streaming encoder over a model of either number system ([`Backend`]); [`Encoder`] is the float one and
/// [`crate::fixed::QEncoder`] the fixed-point one. Its memory is this struct: the model's view, one state and a
/// window of `W` embeddings.
#[derive(Clone, Copy, Debug)]
pub struct EncoderOf<M: Backend, const W: usize> {
    model: M,
    state: M::State,
    window: Window<W, M::Embedding>,
    frames: u32,
}

/// The float encoder.
pub type Encoder<'m, const W: usize> = EncoderOf<Model<'m>, W>;

impl<M: Backend, const W: usize> EncoderOf<M, W> {
    /// An encoder in its reset state. Fails when the model's window is longer than `W`.
    pub fn new(model: M) -> Result<Self, Error> {
        if let ContextMode::Window(w) = model.dims().context
            && usize::from(w) > W
        {
            return Err(Error::OutOfRange { field: Field::Window, value: usize::from(w), max: W });
        }
        Ok(EncoderOf { model, state: M::ZERO_STATE, window: Window::new(), frames: 0 })
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Forgets every observed frame.
    pub fn reset(&mut self) {
        self.state = M::ZERO_STATE;
        self.window.clear();
        self.frames = 0;
    }

    /// Frames taken since the last reset (saturating).
    pub fn frames_seen(&self) -> u32 {
        self.frames
    }

    /// Takes one frame of F features: embeds it and, for a streaming model, advances the state (left as it was
    /// when the step fails); a window model keeps the embedding instead.
    pub fn step(&mut self, frame: &[M::Frame]) -> Result<(), Error> {
        let dims = self.model.dims();
        let f = usize::from(dims.features);
        if frame.len() != f {
            return Err(Error::FrameLength { expected: f, got: frame.len() });
        }
        let window = &mut self.window;
        self.model.take_frame(frame, &mut self.state, |e, w| window.push(e, w))?;
        self.frames = self.frames.saturating_add(1);
        Ok(())
    }

    /// The context over the frames observed so far.
    pub fn context(&self) -> Result<M::State, Error> {
        let mut s = M::ZERO_STATE;
        self.context_into(&mut s)?;
        Ok(s)
    }

    /// [`EncoderOf::context`] into `out`: the state itself (streaming), or the window's embeddings encoded from the
    /// zero state (window).
    pub fn context_into(&self, out: &mut M::State) -> Result<(), Error> {
        match self.model.dims().context {
            ContextMode::Streaming => *out = self.state,
            ContextMode::Window(w) => {
                *out = M::ZERO_STATE;
                for e in self.window.iter(usize::from(w)) {
                    self.model.encode(e, out)?;
                }
            }
        }
        Ok(())
    }

    /// `f` of the context, without a copy of a streaming state: the intention tracker reads the context once per
    /// frame, and a copy of the state (and of the `Result` around it) costs more than the projection's setup.
    #[inline(always)]
    pub(crate) fn with_context<R>(&self, f: impl FnOnce(&M::State) -> R) -> Result<R, Error> {
        let encoded;
        let context = if let ContextMode::Window(_) = self.model.dims().context {
            let mut s = M::ZERO_STATE;
            self.context_into(&mut s)?;
            encoded = s;
            &encoded
        } else {
            &self.state
        };
        // One call of `f` (one copy of its code) for both modes.
        Ok(f(context))
    }
}
