//! The fixed-point encoder, anticipator and intention tracker: the float path's streaming API on integer inputs.

use super::arith::{log_softmax_q16, prob_q30};
use super::kernel::XBuf;
use super::lstm::{QInput, QState, qembed, qlogits, qlstm_step, step_dense};
use super::model::QModel;
use crate::beam::{check_request, search_from_slot0};
use crate::capacity::{MAX_EMBED, MAX_VOCAB};
use crate::decoder::{Decoder, first_input_for};
use crate::encoder::Window;
use crate::error::{Error, Field};
use crate::model::{ContextMode, ModelKind};
use crate::prediction::{Prediction, Score};

/// Fixed-point scores: log-probabilities in Q16 nats (saturating sums), probabilities in Q30.
impl Score for i32 {
    const ZERO: i32 = 0;
    const MIN: i32 = i32::MIN;
    #[inline]
    fn extend(self, step: i32) -> i32 {
        self.saturating_add(step)
    }
    #[inline]
    fn prob(self) -> i32 {
        prob_q30(self)
    }
    #[inline]
    fn add_prob(self, other: i32) -> i32 {
        self.saturating_add(other)
    }
}

impl Decoder for QModel<'_> {
    type State = QState;
    type Score = i32;
    type Shared = ();
    const SHARED: () = ();
    fn vocab(&self) -> usize {
        usize::from(self.dims().vocab)
    }
    fn end_action(&self) -> Option<u8> {
        self.dims().end_action()
    }
    fn share(&self, _: &QState, _: &mut ()) {}
    fn decode(
        &self,
        _: &(),
        input: usize,
        from: Option<&QState>,
        state: &mut QState,
        lp: &mut [i32; MAX_VOCAB],
    ) -> Result<(), Error> {
        if let Some(parent) = from {
            *state = *parent;
        }
        qlstm_step(&self.decoder, QInput::OneHot(input), state);
        let v = self.vocab();
        let mut logits = [0i32; MAX_VOCAB];
        let z = logits.get_mut(..v).unwrap_or(&mut []);
        qlogits(&self.proj, &state.h, z);
        self.temper(z);
        log_softmax_q16(z, lp.get_mut(..v).unwrap_or(&mut []));
        Ok(())
    }
}

/// The fixed-point encoder, with room for a window of up to `W` frames. Frames are i16 in the model's input format
/// (`round(x * 2^frac_in)`, see [`QModel::frac_in`]).
#[derive(Clone, Copy, Debug)]
pub struct QEncoder<'m, const W: usize> {
    model: QModel<'m>,
    state: QState,
    window: Window<W, i16>,
    frames: u32,
}

impl<'m, const W: usize> QEncoder<'m, W> {
    /// An encoder in its reset state. Fails when the model's window is longer than `W`.
    pub fn new(model: QModel<'m>) -> Result<Self, Error> {
        if let ContextMode::Window(w) = model.dims().context
            && usize::from(w) > W
        {
            return Err(Error::OutOfRange { field: Field::Window, value: usize::from(w), max: W });
        }
        Ok(QEncoder { model, state: QState::ZERO, window: Window::new(), frames: 0 })
    }

    /// The model.
    pub fn model(&self) -> &QModel<'m> {
        &self.model
    }

    /// Forgets every observed frame.
    pub fn reset(&mut self) {
        self.state = QState::ZERO;
        self.window.clear();
        self.frames = 0;
    }

    /// Frames observed since the last reset (saturating).
    pub fn frames_seen(&self) -> u32 {
        self.frames
    }

    /// Takes one frame of F features. A frame of the wrong length is rejected and leaves the encoder as it was.
    pub fn step(&mut self, frame: &[i16]) -> Result<(), Error> {
        let dims = *self.model.dims();
        let f = usize::from(dims.features);
        if frame.len() != f {
            return Err(Error::FrameLength { expected: f, got: frame.len() });
        }
        // The embedding goes straight into the encoder cell's input buffer (streaming) or into the window.
        let mut x = XBuf::ZERO;
        let e = usize::from(dims.embed);
        let out = x.0.get_mut(..e).unwrap_or(&mut []);
        qembed(&self.model.embed, frame, dims.activation, self.model.frac_emb(), out);
        match dims.context {
            ContextMode::Streaming => step_dense(&self.model.encoder, &mut x, &mut self.state),
            ContextMode::Window(w) => {
                let mut slot = [0i16; MAX_EMBED];
                if let (Some(d), Some(s)) = (slot.get_mut(..e), x.0.get(..e)) {
                    d.copy_from_slice(s);
                }
                self.window.push(&slot, usize::from(w));
            }
        }
        self.frames = self.frames.saturating_add(1);
        Ok(())
    }

    /// The context written into `out`: the streaming state, or the window re-encoded from the zero state.
    pub fn context_into(&self, out: &mut QState) {
        match self.model.dims().context {
            ContextMode::Streaming => *out = self.state,
            ContextMode::Window(w) => {
                *out = QState::ZERO;
                let n = usize::from(self.model.dims().embed);
                for e in self.window.iter(usize::from(w)) {
                    let mut x = XBuf::ZERO;
                    if let (Some(d), Some(s)) = (x.0.get_mut(..n), e.get(..n)) {
                        d.copy_from_slice(s);
                    }
                    step_dense(&self.model.encoder, &mut x, out);
                }
            }
        }
    }

    /// The context over what has been observed.
    pub fn context(&self) -> QState {
        let mut s = QState::ZERO;
        self.context_into(&mut s);
        s
    }
}

/// The fixed-point anticipation model as firmware runs it; capacities as [`crate::Anticipator`]. Beams carry Q16
/// log-probabilities and Q30 probabilities.
#[derive(Clone, Debug)]
pub struct QAnticipator<'m, const W: usize, const K: usize, const N: usize> {
    encoder: QEncoder<'m, W>,
    slots: [QState; K],
}

impl<'m, const W: usize, const K: usize, const N: usize> QAnticipator<'m, W, K, N> {
    /// An anticipator in its reset state. Fails for an intention model or a window longer than `W`.
    pub fn new(model: QModel<'m>) -> Result<Self, Error> {
        if model.dims().kind != ModelKind::Anticipation {
            return Err(Error::WrongModelKind);
        }
        Ok(QAnticipator { encoder: QEncoder::new(model)?, slots: [QState::ZERO; K] })
    }

    /// Forgets every observed frame.
    pub fn reset(&mut self) {
        self.encoder.reset();
    }

    /// Takes one frame of F features in the model's input format.
    pub fn step(&mut self, frame: &[i16]) -> Result<(), Error> {
        self.encoder.step(frame)
    }

    /// The `width` most probable futures of `horizon` steps, as [`crate::Anticipator::predict`].
    pub fn predict(
        &mut self,
        horizon: usize,
        width: usize,
        last_action: Option<u8>,
    ) -> Result<Prediction<K, N, i32>, Error> {
        // The model is borrowed, not copied: a copy would cost its size in stack on the controller.
        let model = self.encoder.model();
        let first = first_input_for(model.dims(), last_action)?;
        check_request::<K, N>(horizon, width)?;
        let Some(slot0) = self.slots.first_mut() else {
            return Err(Error::OutOfRange { field: Field::Beams, value: width, max: K });
        };
        self.encoder.context_into(slot0);
        search_from_slot0(model, first, horizon, width, &mut self.slots)
    }

    /// The encoder.
    pub fn encoder(&self) -> &QEncoder<'m, W> {
        &self.encoder
    }
}

/// The fixed-point intention tracker: after every frame, the distribution over the V intentions in Q30.
#[derive(Clone, Copy, Debug)]
pub struct QIntentionTracker<'m, const W: usize> {
    encoder: QEncoder<'m, W>,
    probs: [i32; MAX_VOCAB],
}

impl<'m, const W: usize> QIntentionTracker<'m, W> {
    /// A tracker in its reset state. Fails for an anticipation model or a window longer than `W`.
    pub fn new(model: QModel<'m>) -> Result<Self, Error> {
        if model.dims().kind != ModelKind::Intention {
            return Err(Error::WrongModelKind);
        }
        Ok(QIntentionTracker { encoder: QEncoder::new(model)?, probs: [0; MAX_VOCAB] })
    }

    /// Forgets every frame.
    pub fn reset(&mut self) {
        self.encoder.reset();
        self.probs = [0; MAX_VOCAB];
    }

    /// Takes one frame and returns the distribution after it: `exp(log_softmax(proj.weight * h + proj.bias))`, Q30
    /// (the logits scaled by the model's temperature, when it has one).
    pub fn step(&mut self, frame: &[i16]) -> Result<&[i32], Error> {
        self.encoder.step(frame)?;
        let ctx = self.encoder.context();
        let model = self.encoder.model();
        let v = usize::from(model.dims().vocab);
        let mut logits = [0i32; MAX_VOCAB];
        let z = logits.get_mut(..v).unwrap_or(&mut []);
        qlogits(&model.proj, &ctx.h, z);
        model.temper(z);
        let out = self.probs.get_mut(..v).unwrap_or(&mut []);
        log_softmax_q16(z, out);
        for p in out.iter_mut() {
            *p = prob_q30(*p);
        }
        Ok(out)
    }

    /// The distribution after the last frame (zeros before the first).
    pub fn probabilities(&self) -> &[i32] {
        let v = usize::from(self.encoder.model().dims().vocab);
        self.probs.get(..v).unwrap_or(&[])
    }

    /// The encoder.
    pub fn encoder(&self) -> &QEncoder<'m, W> {
        &self.encoder
    }

    /// The most probable intention after the last frame (lowest id on ties), or `None` before the first frame.
    pub fn argmax(&self) -> Option<usize> {
        if self.encoder.frames_seen() == 0 {
            return None;
        }
        let mut best: Option<(usize, i32)> = None;
        for (i, &p) in self.probabilities().iter().enumerate() {
            if best.is_none_or(|(_, b)| p > b) {
                best = Some((i, p));
            }
        }
        best.map(|(i, _)| i)
    }
}
