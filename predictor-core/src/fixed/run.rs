//! The fixed-point encoder, anticipator and intention tracker: the float path's streaming API on integer inputs.

use super::arith::{log_softmax_q16, prob_q30};
use super::kernel::XBuf;
use super::lstm::{QState, qembed, qlogits, step_dense, step_onehot};
use super::model::QModel;
use crate::anticipator::AnticipatorOf;
use crate::backend::Backend;
use crate::beam::search_from_slot0;
use crate::capacity::{MAX_EMBED, MAX_VOCAB};
use crate::decoder::Decoder;
use crate::encoder::EncoderOf;
use crate::error::Error;
use crate::intention::IntentionTrackerOf;
use crate::model::{ContextMode, Dims};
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
        step_onehot(&self.decoder, input, state);
        let v = self.vocab();
        let mut logits = [0i32; MAX_VOCAB];
        let z = logits.get_mut(..v).unwrap_or(&mut []);
        qlogits(&self.proj, &state.h, z);
        self.temper(z);
        log_softmax_q16(z, lp.get_mut(..v).unwrap_or(&mut []));
        Ok(())
    }
}

impl crate::backend::Sealed for QModel<'_> {}

impl Backend for QModel<'_> {
    type Frame = i16;
    type Embedding = i16;
    type Search = ();
    const ZERO_STATE: QState = QState::ZERO;

    fn dims(&self) -> &Dims {
        QModel::dims(self)
    }

    // Inlined: this is the encoder's step, written here once for the fixed-point path.
    #[inline(always)]
    fn take_frame<F: FnOnce(&[i16; MAX_EMBED], usize)>(
        &self,
        frame: &[i16],
        state: &mut QState,
        keep: F,
    ) -> Result<(), Error> {
        // The fields it needs read before the embedding: they then stay in registers across it.
        let dims = QModel::dims(self);
        let (e, context) = (usize::from(dims.embed), dims.context);
        // The embedding goes straight into the encoder cell's input buffer (streaming) or into the window.
        let mut x = XBuf::ZERO;
        let out = x.0.get_mut(..e).unwrap_or(&mut []);
        qembed(&self.embed, frame, dims.activation, self.frac_emb(), out);
        if let ContextMode::Window(w) = context {
            let mut slot = [0i16; MAX_EMBED];
            if let (Some(d), Some(s)) = (slot.get_mut(..e), x.0.get(..e)) {
                d.copy_from_slice(s);
            }
            keep(&slot, usize::from(w));
        } else {
            step_dense(&self.encoder, &mut x, state);
        }
        Ok(())
    }

    #[inline(always)]
    fn encode(&self, embedding: &[i16; MAX_EMBED], state: &mut QState) -> Result<(), Error> {
        let mut x = XBuf::ZERO;
        let n = usize::from(QModel::dims(self).embed);
        if let Some((d, s)) = x.0.get_mut(..n).zip(embedding.get(..n)) {
            d.copy_from_slice(s);
        }
        step_dense(&self.encoder, &mut x, state);
        Ok(())
    }

    fn search(&self) {}

    #[inline]
    fn predict_from_slot0<const K: usize, const N: usize>(
        &self,
        _: &(),
        first: usize,
        horizon: usize,
        width: usize,
        slots: &mut [QState; K],
    ) -> Result<Prediction<K, N, i32>, Error> {
        search_from_slot0(self, first, horizon, width, slots)
    }

    #[inline(always)]
    fn intention(&self, context: &QState, out: &mut [i32]) -> Result<(), Error> {
        let v = out.len().min(MAX_VOCAB);
        let mut logits = [0i32; MAX_VOCAB];
        let z = logits.get_mut(..v).unwrap_or(&mut []);
        qlogits(&self.proj, &context.h, z);
        self.temper(z);
        log_softmax_q16(z, out);
        for p in out.iter_mut() {
            *p = prob_q30(*p);
        }
        Ok(())
    }

    fn argmax(probabilities: &[i32]) -> Option<usize> {
        let mut best: Option<(usize, i32)> = None;
        for (i, &p) in probabilities.iter().enumerate() {
            if best.is_none_or(|(_, b)| p > b) {
                best = Some((i, p));
            }
        }
        best.map(|(i, _)| i)
    }
}

/// The fixed-point streaming encoder: frames in the model's input format (see [`super::quantize_input`]).
pub type QEncoder<'m, const W: usize> = EncoderOf<QModel<'m>, W>;
/// The fixed-point anticipator: log-probabilities in Q16 nats, probabilities and mass in Q30.
pub type QAnticipator<'m, const W: usize, const K: usize, const N: usize> = AnticipatorOf<QModel<'m>, W, K, N>;
/// The fixed-point intention tracker: probabilities in Q30.
pub type QIntentionTracker<'m, const W: usize> = IntentionTrackerOf<QModel<'m>, W>;
