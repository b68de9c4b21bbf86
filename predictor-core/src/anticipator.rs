//! The [`Anticipator`] that firmware drives: frames stream in through the encoder, and after any frame a prediction
//! of the `K` most probable futures by the beam search of [`crate::beam`].

use crate::beam::check_request;
use crate::decoder::first_input;
use crate::encoder::Encoder;
use crate::error::{Error, Field};
use crate::lstm::LstmState;
use crate::model::{Model, ModelKind};
use crate::prediction::Prediction;

/// The anticipation model as firmware runs it: frames stream in, a prediction can be asked for after any frame.
///
/// Capacities: `W` frames of window, `K` beams, `N` steps of horizon. Memory is this struct, whose size depends on
/// the capacities only (see [`crate::capacity`]).
#[derive(Clone, Debug)]
pub struct Anticipator<'m, const W: usize, const K: usize, const N: usize> {
    encoder: Encoder<'m, W>,
    slots: [LstmState; K],
    /// x86-64 with AVX2: the decoder's weights in column-major order, for the beam search's products.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    columns: crate::columns::Columns,
}

impl<'m, const W: usize, const K: usize, const N: usize> Anticipator<'m, W, K, N> {
    /// An anticipator in its reset state. Fails for an intention model or a window longer than `W`.
    pub fn new(model: Model<'m>) -> Result<Self, Error> {
        if model.dims().kind != ModelKind::Anticipation {
            return Err(Error::WrongModelKind);
        }
        Ok(Anticipator {
            encoder: Encoder::new(model)?,
            slots: [LstmState::ZERO; K],
            #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
            columns: crate::columns::Columns::new(&model),
        })
    }

    /// Forgets every observed frame.
    pub fn reset(&mut self) {
        self.encoder.reset();
    }

    /// Takes one frame of F features.
    pub fn step(&mut self, frame: &[f32]) -> Result<(), Error> {
        self.encoder.step(frame)
    }

    /// The context over the frames observed so far.
    pub fn context(&self) -> Result<LstmState, Error> {
        self.encoder.context()
    }

    /// The `width` most probable futures of `horizon` steps (greedy when `width` is 1). `last_action` is the last
    /// observed action, required when the model decodes from it and ignored otherwise.
    pub fn predict(
        &mut self,
        horizon: usize,
        width: usize,
        last_action: Option<u8>,
    ) -> Result<Prediction<K, N>, Error> {
        // The model is borrowed, not copied: a copy would cost its size in stack on the controller.
        let model = self.encoder.model();
        let first = first_input(model, last_action)?;
        check_request::<K, N>(horizon, width)?;
        let Some(slot0) = self.slots.first_mut() else {
            return Err(Error::OutOfRange { field: Field::Beams, value: width, max: K });
        };
        self.encoder.context_into(slot0)?;
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        return crate::columns::search_batched(
            &crate::columns::ColumnDecoder { model, columns: &self.columns },
            first,
            horizon,
            width,
            &mut self.slots,
        );
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
        crate::beam::search_from_slot0(model, first, horizon, width, &mut self.slots)
    }

    /// The encoder.
    pub fn encoder(&self) -> &Encoder<'m, W> {
        &self.encoder
    }

    /// The model.
    pub fn model(&self) -> &Model<'m> {
        self.encoder.model()
    }
}
