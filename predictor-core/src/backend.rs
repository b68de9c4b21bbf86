//! What differs between the number systems, in one trait: the streaming types ([`crate::EncoderOf`],
//! [`crate::AnticipatorOf`], [`crate::IntentionTrackerOf`]) are written once over a [`Backend`], and the float and
//! fixed-point types are aliases of them on its instances (`Anticipator` of `AnticipatorOf<Model, ..>`,
//! `QAnticipator` of `AnticipatorOf<QModel, ..>`).
//!
//! A backend is a validated model: the float [`Model`] (f32 frames and states) or the fixed-point
//! [`crate::fixed::QModel`] (i16 frames in the model's input format, Q15/Q24 states). It embeds a frame, steps the
//! encoder, decodes (as a [`Decoder`]), runs the beam search on its own decoder, and turns a context into an
//! intention distribution. A third backend, `ColumnModel` (x86-64 hosts with AVX2), is the float model with a
//! column-major copy of its decoder for the search, with the same bits. The trait is sealed: the guarantee of one
//! documented order of operations is made for these backends only.

use crate::beam::search_from_slot0;
use crate::capacity::MAX_EMBED;
use crate::decoder::Decoder;
use crate::error::Error;
use crate::lstm::{CellInput, LstmState, lstm_step};
use crate::math::{Activation, all_finite, dense, softmax};
use crate::model::{ContextMode, Dims, Model};
use crate::prediction::Prediction;

mod sealed {
    /// Only this crate's models are backends.
    pub trait Sealed {}
}
pub(crate) use sealed::Sealed;

/// A model the streaming types run (see the module documentation).
pub trait Backend: Decoder<State: core::fmt::Debug> + Copy + Sealed {
    /// A frame's element: f32, or i16 in the model's input format.
    type Frame: Copy;
    /// An embedding's element, as a window keeps it.
    type Embedding: Copy + Default + core::fmt::Debug;
    /// What the beam search keeps beside the model: nothing for the controllers' backends, the decoder's
    /// column-major copy for the x86-64 host's `ColumnModel`.
    type Search: Clone + core::fmt::Debug;
    /// The zero (reset) state.
    const ZERO_STATE: Self::State;

    /// The model's dimensions.
    fn dims(&self) -> &Dims;
    /// Embeds `frame` (F elements: the caller checks the length) and, for a streaming model, advances the encoder
    /// `state` by one step (left as it was on failure); a window model hands the embedding and the window length W to `keep` instead.
    fn take_frame<F: FnOnce(&[Self::Embedding; MAX_EMBED], usize)>(
        &self,
        frame: &[Self::Frame],
        state: &mut Self::State,
        keep: F,
    ) -> Result<(), Error>;
    /// Advances the encoder `state` by one step with an embedding.
    fn encode(&self, embedding: &[Self::Embedding; MAX_EMBED], state: &mut Self::State) -> Result<(), Error>;
    /// What [`Backend::predict_from_slot0`] keeps beside the model, made once with the anticipator.
    fn search(&self) -> Self::Search;
    /// The beam search from the context in `slots[0]` (the caller checked the request and the first input).
    fn predict_from_slot0<const K: usize, const N: usize>(
        &self,
        search: &Self::Search,
        first: usize,
        horizon: usize,
        width: usize,
        slots: &mut [Self::State; K],
    ) -> Result<Prediction<K, N, Self::Score>, Error>;
    /// The intention distribution of a context into `out` (V entries): probabilities in [0, 1] or in Q30.
    fn intention(&self, context: &Self::State, out: &mut [Self::Score]) -> Result<(), Error>;
    /// The index of the largest probability (lowest index on ties), `None` for an empty slice.
    fn argmax(probabilities: &[Self::Score]) -> Option<usize>;
}

impl Sealed for Model<'_> {}

impl Backend for Model<'_> {
    type Frame = f32;
    type Embedding = f32;
    type Search = ();
    const ZERO_STATE: LstmState = LstmState::ZERO;

    fn dims(&self) -> &Dims {
        Model::dims(self)
    }

    // Inlined: this is the encoder's step, written here once for the float path.
    #[inline(always)]
    fn take_frame<F: FnOnce(&[f32; MAX_EMBED], usize)>(
        &self,
        frame: &[f32],
        state: &mut LstmState,
        keep: F,
    ) -> Result<(), Error> {
        let dims = Model::dims(self);
        if !all_finite(frame) {
            let index = frame.iter().position(|x| !x.is_finite()).unwrap_or(0);
            return Err(Error::NonFiniteFrame { index });
        }
        let mut e = [0.0f32; MAX_EMBED];
        let out = e.get_mut(..usize::from(dims.embed)).unwrap_or(&mut []);
        dense(self.embed_w, self.embed_b, frame, usize::from(dims.features), dims.activation, out);
        if !all_finite(out) {
            return Err(Error::NonFiniteState);
        }
        match dims.context {
            // Untouched on failure (see `lstm_step`): the state stays as it was.
            ContextMode::Streaming => {
                if !lstm_step(&self.encoder, CellInput::Dense(&e), state) {
                    return Err(Error::NonFiniteState);
                }
            }
            ContextMode::Window(w) => keep(&e, usize::from(w)),
        }
        Ok(())
    }

    #[inline(always)]
    fn encode(&self, embedding: &[f32; MAX_EMBED], state: &mut LstmState) -> Result<(), Error> {
        if lstm_step(&self.encoder, CellInput::Dense(embedding), state) { Ok(()) } else { Err(Error::NonFiniteState) }
    }

    fn search(&self) {}

    #[inline]
    fn predict_from_slot0<const K: usize, const N: usize>(
        &self,
        _: &(),
        first: usize,
        horizon: usize,
        width: usize,
        slots: &mut [LstmState; K],
    ) -> Result<Prediction<K, N>, Error> {
        search_from_slot0(self, first, horizon, width, slots)
    }

    #[inline(always)]
    fn intention(&self, context: &LstmState, out: &mut [f32]) -> Result<(), Error> {
        let h = usize::from(Model::dims(self).hidden);
        dense(self.proj_w, self.proj_b, &context.h, h, Activation::Identity, out);
        if let Some((_, inv)) = self.temperature {
            crate::temperature::scale_f32(out, inv);
        }
        softmax(out);
        if all_finite(out) { Ok(()) } else { Err(Error::NonFiniteState) }
    }

    fn argmax(probabilities: &[f32]) -> Option<usize> {
        crate::prediction::argmax(probabilities)
    }
}
