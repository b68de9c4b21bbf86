//! The anticipator that firmware drives: frames stream in through the encoder, and after any frame a prediction of
//! the `K` most probable futures by the beam search of [`crate::beam`]. Written once over a [`Backend`]:
//! [`Anticipator`] is the float one and [`crate::fixed::QAnticipator`] the fixed-point one.

use crate::backend::Backend;
use crate::beam::check_request;
use crate::decoder::first_input_for;
use crate::encoder::EncoderOf;
use crate::error::{Error, Field};
use crate::model::{Model, ModelKind};
use crate::prediction::Prediction;

/// The anticipation model as firmware runs it: frames stream in, a prediction can be asked for after any frame.
///
/// Capacities: `W` frames of window, `K` beams, `N` steps of horizon. Memory is this struct, whose size depends on
/// the capacities only (see [`crate::capacity`]).
#[derive(Clone, Debug)]
pub struct AnticipatorOf<M: Backend, const W: usize, const K: usize, const N: usize> {
    encoder: EncoderOf<M, W>,
    slots: [M::State; K],
    /// What the backend's search keeps beside the model (see [`Backend::Search`]).
    search: M::Search,
}

/// The float anticipator.
pub type Anticipator<'m, const W: usize, const K: usize, const N: usize> = AnticipatorOf<Model<'m>, W, K, N>;

impl<M: Backend, const W: usize, const K: usize, const N: usize> AnticipatorOf<M, W, K, N> {
    /// An anticipator in its reset state. Fails for an intention model or a window longer than `W`.
    pub fn new(model: M) -> Result<Self, Error> {
        if model.dims().kind != ModelKind::Anticipation {
            return Err(Error::WrongModelKind);
        }
        Ok(AnticipatorOf { encoder: EncoderOf::new(model)?, slots: [M::ZERO_STATE; K], search: model.search() })
    }

    /// Forgets every observed frame.
    pub fn reset(&mut self) {
        self.encoder.reset();
    }

    /// Takes one frame of F features.
    pub fn step(&mut self, frame: &[M::Frame]) -> Result<(), Error> {
        self.encoder.step(frame)
    }

    /// The context over the frames observed so far.
    pub fn context(&self) -> Result<M::State, Error> {
        self.encoder.context()
    }

    /// The `width` most probable futures of `horizon` steps (greedy when `width` is 1). `last_action` is the last
    /// observed action, required when the model decodes from it and ignored otherwise.
    pub fn predict(
        &mut self,
        horizon: usize,
        width: usize,
        last_action: Option<u8>,
    ) -> Result<Prediction<K, N, M::Score>, Error> {
        // The model is borrowed, not copied: a copy would cost its size in stack on the controller.
        let model = self.encoder.model();
        let first = first_input_for(model.dims(), last_action)?;
        check_request::<K, N>(horizon, width)?;
        let Some(slot0) = self.slots.first_mut() else {
            return Err(Error::OutOfRange { field: Field::Beams, value: width, max: K });
        };
        self.encoder.context_into(slot0)?;
        model.predict_from_slot0(&self.search, first, horizon, width, &mut self.slots)
    }

    /// The encoder.
    pub fn encoder(&self) -> &EncoderOf<M, W> {
        &self.encoder
    }

    /// The model.
    pub fn model(&self) -> &M {
        self.encoder.model()
    }
}
