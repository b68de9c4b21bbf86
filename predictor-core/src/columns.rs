//! Column-major copies of the decoder's weights, for the x86-64 build with AVX2: the beam search's products with
//! the rows across vector lanes.
//!
//! The model's matrices are row-major (PyTorch's layout, which the blob keeps and the controller's kernels read with
//! the input in registers). On x86-64 a row-major product of 20 columns spends as much on lane sums and on pairing
//! rows into vectors as on the multiplications (about 1 680 instructions for the decoder's 80 x 20 recurrent product);
//! with a column-major copy the rows lie across the lanes and the product is one broadcast, one multiply and one add
//! per column and eight rows. Each row's operations stay exactly those of [`crate::math::dot`] (four partial sums,
//! element `j` into sum `j % 4` in order, then `(s0 + s1) + (s2 + s3)`), so the beams are the same bits as every
//! other target's. The same holds for the one-hot input's column (contiguous, so a child's gates are one vector
//! addition per eight) and the projection.
//!
//! A host opts in with the [`ColumnModel`] backend (`AnticipatorOf<ColumnModel, W, K, N>`, or
//! [`crate::HostModel`] for the fastest backend of any build); the controllers' [`crate::Anticipator`] has the same
//! layout on every target. The copies live in that anticipator: [`Columns`] holds
//! `(MAX_HIDDEN + MAX_VOCAB + 2) * 4 * MAX_HIDDEN + (MAX_HIDDEN + 1) * PROJ_ROWS` f32 (27 712 bytes with the crate's
//! capacities), built once when the anticipator is made.

use crate::backend::Backend;
use crate::beam::{NO_SLOT, Schedule, Step, expand, input_of, last_of_group, search, take_free};
use crate::capacity::{MAX_EMBED, MAX_HIDDEN, MAX_VOCAB};
use crate::decoder::Decoder;
use crate::error::Error;
use crate::lstm::{LstmState, cell, cell_update};
use crate::math::{exp, gates_in_place, largest, matvec_columns, normalise};
use crate::model::{Dims, Model};
use crate::prediction::Prediction;

/// Largest gate row count, 4 H: a multiple of eight, so every column of a padded gate matrix fits.
const GATE_ROWS: usize = 4 * MAX_HIDDEN;
/// Rows of the projection's column-major copy: the vocabulary's capacity, a multiple of eight.
const PROJ_ROWS: usize = MAX_VOCAB;
const _: () = assert!(GATE_ROWS.is_multiple_of(8) && PROJ_ROWS.is_multiple_of(8));
/// The column of an input beyond the matrix (a static: a local array would be zeroed on every step).
static ZERO_COLUMN: [f32; GATE_ROWS] = [0.0; GATE_ROWS];

/// The decoder's weights in column-major order, each column padded with zero rows to a multiple of eight (what a
/// [`ColumnModel`]'s anticipator keeps).
#[derive(Clone)]
pub struct Columns {
    /// Padded gate rows, `(4 H).next_multiple_of(8)`: the stride of `w_hh` and `w_ih`.
    gates: usize,
    /// Padded projection rows, `V.next_multiple_of(8)`: the stride of `proj`.
    actions: usize,
    /// `w_hh[r][j]` at `j * gates + r`.
    w_hh: [f32; MAX_HIDDEN * GATE_ROWS],
    /// `w_ih[r][k]` at `k * gates + r` (the input `k`'s column: a one-hot step's gates are `r + this column`).
    w_ih: [f32; (MAX_VOCAB + 1) * GATE_ROWS],
    /// The gate bias, padded.
    bias: [f32; GATE_ROWS],
    /// `proj_w[a][j]` at `j * actions + a`.
    proj: [f32; MAX_HIDDEN * PROJ_ROWS],
    /// The projection's bias, padded.
    proj_b: [f32; PROJ_ROWS],
}

impl core::fmt::Debug for Columns {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Columns").field("gates", &self.gates).field("actions", &self.actions).finish_non_exhaustive()
    }
}

/// `dst[j * stride + r] = src[r * cols + j]` for the `rows` rows of the row-major `src` (`cols` columns); entries
/// out of either slice are skipped (the dimensions are validated: none are).
fn transpose_into(src: &[f32], rows: usize, cols: usize, stride: usize, dst: &mut [f32]) {
    for (r, row) in src.chunks_exact(cols.max(1)).take(rows).enumerate() {
        for (j, &w) in row.iter().enumerate() {
            if let Some(d) = dst.get_mut(j * stride + r) {
                *d = w;
            }
        }
    }
}

impl Columns {
    /// The copies of `model`'s decoder (an anticipation model, its dimensions within the capacities).
    pub fn new(model: &Model<'_>) -> Self {
        let w = model.decoder;
        let (rows, v) = (4 * w.hidden, usize::from(model.dims().vocab));
        let (gates, actions) = (rows.next_multiple_of(8).min(GATE_ROWS), v.next_multiple_of(8).min(PROJ_ROWS));
        let mut c = Columns {
            gates,
            actions,
            w_hh: [0.0; MAX_HIDDEN * GATE_ROWS],
            w_ih: [0.0; (MAX_VOCAB + 1) * GATE_ROWS],
            bias: [0.0; GATE_ROWS],
            proj: [0.0; MAX_HIDDEN * PROJ_ROWS],
            proj_b: [0.0; PROJ_ROWS],
        };
        transpose_into(w.w_hh, rows, w.hidden, gates, &mut c.w_hh);
        transpose_into(w.w_ih, rows, w.input, gates, &mut c.w_ih);
        c.bias.iter_mut().zip(w.bias).for_each(|(d, &b)| *d = b);
        transpose_into(model.proj_w, v, w.hidden, actions, &mut c.proj);
        c.proj_b.iter_mut().zip(model.proj_b).for_each(|(d, &b)| *d = b);
        c
    }
}

/// The float model as beam search's decoder through its [`Columns`]: the same steps, bit for bit, as the
/// [`Decoder`] of [`Model`] itself.
pub(crate) struct ColumnDecoder<'a, 'm> {
    /// The model.
    pub(crate) model: &'a Model<'m>,
    /// Its decoder's column-major copies.
    pub(crate) columns: &'a Columns,
}

impl Decoder for ColumnDecoder<'_, '_> {
    type State = LstmState;
    type Score = f32;
    type Shared = [f32; 4 * MAX_HIDDEN];
    const SHARED: [f32; 4 * MAX_HIDDEN] = [0.0; 4 * MAX_HIDDEN];
    fn vocab(&self) -> usize {
        self.model.vocab()
    }
    fn end_action(&self) -> Option<u8> {
        self.model.end_action()
    }
    /// `r = W_hh h + b` ([`crate::lstm::recurrent`]'s values), padded rows included.
    fn share(&self, state: &LstmState, shared: &mut [f32; 4 * MAX_HIDDEN]) {
        let c = self.columns;
        let h = state.h.get(..self.model.decoder.hidden).unwrap_or(&[]);
        matvec_columns(&c.w_hh, h, &c.bias, shared.get_mut(..c.gates).unwrap_or(&mut []));
    }
    /// [`crate::lstm::step_shared`] and the projection's log-softmax: the gates `r + column` (one vector addition
    /// per eight), the cell, then the logits `proj h + b` by columns and their log-softmax
    /// ([`crate::math::log_softmax`]'s operations).
    fn decode(
        &self,
        shared: &[f32; 4 * MAX_HIDDEN],
        input: usize,
        from: Option<&LstmState>,
        state: &mut LstmState,
        lp: &mut [f32; MAX_VOCAB],
    ) -> Result<(), Error> {
        let n = self.model.decoder.hidden;
        if let Some(parent) = from {
            state.c = parent.c;
        }
        let mut z = [0.0f32; 4 * MAX_HIDDEN];
        let zs = z.get_mut(..4 * n).unwrap_or(&mut []);
        self.gates_of(shared, input, zs);
        cell(zs, state, false);
        if self.head(state, lp) { Ok(()) } else { Err(Error::NonFiniteState) }
    }
}

impl ColumnDecoder<'_, '_> {
    /// The gates `r + column` of the one-hot input `input` (4H values of `z`).
    #[inline(always)]
    fn gates_of(&self, r: &[f32; 4 * MAX_HIDDEN], input: usize, z: &mut [f32]) {
        // An input beyond the matrix (there is none: the search checks it) reads as a zero column, as elsewhere.
        let c = self.columns;
        let column = c.w_ih.get(input * c.gates..).and_then(|col| col.get(..z.len())).unwrap_or(&ZERO_COLUMN);
        for ((zr, &rr), &w) in z.iter_mut().zip(r.iter()).zip(column) {
            *zr = rr + w;
        }
    }

    /// The next action's log-probabilities from `state.h` into `lp`: the logits `proj h + b` by columns, then
    /// [`crate::math::log_softmax`]'s operations on the first V. False when one is not finite.
    #[inline(always)]
    fn head(&self, state: &LstmState, lp: &mut [f32; MAX_VOCAB]) -> bool {
        let (c, n) = (self.columns, self.model.decoder.hidden);
        let mut logits = [0.0f32; PROJ_ROWS];
        let h = state.h.get(..n).unwrap_or(&[]);
        matvec_columns(&c.proj, h, &c.proj_b, logits.get_mut(..c.actions).unwrap_or(&mut []));
        if let Some((_, inv)) = self.model.temperature {
            crate::temperature::scale_f32(&mut logits, inv);
        }
        // log_softmax_checked's operations on the first V logits, its exps over whole vectors (the padding's exps
        // are computed and not used): the first largest by `>`, `e = exp(z - m)`, their sum in index order, then
        // `(z - m) - ln(sum)`.
        let v = self.model.vocab().min(PROJ_ROWS);
        let m = largest(logits.get(..v).unwrap_or(&[]));
        let mut e = logits;
        for x in e.iter_mut() {
            *x = exp(*x - m);
        }
        let mut sum = 0.0f32;
        for &x in e.get(..v).unwrap_or(&[]) {
            sum += x;
        }
        let out = lp.get_mut(..v).unwrap_or(&mut []);
        out.iter_mut().zip(logits).for_each(|(o, l)| *o = l);
        normalise(out, m, sum).1
    }
}

/// The column decoder's schedule of a search step: its decoder work in stages across all the live hypotheses. The
/// recurrent products and gate pre-activations of all, then the gate functions, the cell updates and the heads of
/// all, then the candidates. The stages' work for different hypotheses is independent, so the processor overlaps it,
/// where one hypothesis's step is a chain of dependent operations (gathers, the polynomial, the cell, the head's
/// sums, the logarithm) that left the processor waiting.
///
/// The same candidates, bit for bit, as [`crate::beam::OneByOne`]'s: each step's operations are the same, and a
/// hypothesis that schedule skips (its score below a full candidate list's last, so none of its children can enter)
/// is stepped here too, its results unused (an overflow in its step is no error, as it is not there); the slots of
/// the skipped steps hold no state a later step reads.
impl<'a, 'm, const K: usize> Schedule<ColumnDecoder<'a, 'm>, K> for Staged {
    type Work = StagedWork<K>;
    const WORK: StagedWork<K> = StagedWork {
        r: [0.0; 4 * MAX_HIDDEN],
        z: [[0.0; 4 * MAX_HIDDEN]; K],
        lp: [[0.0; MAX_VOCAB]; K],
        finite: [false; K],
    };

    #[inline(always)]
    fn step<const N: usize>(
        dec: &ColumnDecoder<'a, 'm>,
        step: Step<'_, K, N, f32>,
        slots: &mut [LstmState; K],
        work: &mut StagedWork<K>,
    ) -> Result<(), Error> {
        let Step { hyps, order, held, dst, cands, t, first, width, vocab: v } = step;
        let StagedWork { r, z, lp, finite } = work;
        let n = dec.model.decoder.hidden;
        // The pre-activations, group by group: a group's last member steps in the group's slot, the others in free
        // slots, into which the parent's cell is copied here, before any step writes a state.
        let mut prev = NO_SLOT;
        for ((i, &q), zi) in order.iter().enumerate().zip(z.iter_mut()) {
            let Some(hyp) = hyps.get(usize::from(q)) else { continue };
            let src = usize::from(hyp.slot);
            if hyp.slot != prev {
                let Some(state) = slots.get(src) else { continue };
                dec.share(state, r);
                prev = hyp.slot;
            }
            let slot = if last_of_group(hyps, order, i, hyp.slot) {
                src
            } else {
                let Some(free) = take_free(held) else { continue };
                let Some(parent_c) = slots.get(src).map(|s| s.c) else { continue };
                if let Some(s) = slots.get_mut(free) {
                    s.c = parent_c;
                }
                free
            };
            if let Some(d) = dst.get_mut(usize::from(q)) {
                *d = slot as u8; // slot < K <= 255
            }
            dec.gates_of(r, input_of(hyp, t, first), zi.get_mut(..4 * n).unwrap_or(&mut []));
        }
        for zi in z.iter_mut().take(order.len()) {
            gates_in_place(zi.get_mut(..4 * n).unwrap_or(&mut []), n);
        }
        for (&q, zi) in order.iter().zip(z.iter_mut()) {
            let Some(state) = dst.get(usize::from(q)).and_then(|&d| slots.get_mut(usize::from(d))) else { continue };
            cell_update(zi.get_mut(..4 * n).unwrap_or(&mut []), state);
        }
        for ((&q, lpi), ok) in order.iter().zip(lp.iter_mut()).zip(finite.iter_mut()) {
            let Some(state) = dst.get(usize::from(q)).and_then(|&d| slots.get(usize::from(d))) else { continue };
            *ok = dec.head(state, lpi);
        }
        for ((&q, lpi), &ok) in order.iter().zip(lp.iter()).zip(finite.iter()) {
            let Some(hyp) = hyps.get(usize::from(q)) else { continue };
            if hyp.score < cands.bar(width) {
                continue;
            }
            if !ok {
                return Err(Error::NonFiniteState);
            }
            expand(cands, q, hyp.score, lpi.get(..v).unwrap_or(&[]), width);
        }
        Ok(())
    }
}

/// The column decoder's schedule of a search step, in stages across the live hypotheses (its [`Schedule`]).
pub(crate) enum Staged {}

/// [`Staged`]'s workspace: one recurrent product, and every live hypothesis's pre-activations, log-probabilities and
/// whether they are finite.
pub(crate) struct StagedWork<const K: usize> {
    r: [f32; 4 * MAX_HIDDEN],
    z: [[f32; 4 * MAX_HIDDEN]; K],
    lp: [[f32; MAX_VOCAB]; K],
    finite: [bool; K],
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::model::Dims;
    use heapless::Vec;

    /// A deterministic spread of weights and states: some large enough to saturate the gate functions.
    fn values(n: usize, seed: u32, scale: f32) -> impl Iterator<Item = f32> {
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        (0..n).map(move |_| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * scale
        })
    }

    /// Every hidden size up to the capacity (each tail of the four partial sums, an odd block of eight rows) and
    /// vocabularies from 2 to the capacity: the recurrent product, the step and the log-probabilities equal the
    /// row-major model's bit for bit, for a step in place and one from a parent, with and without a temperature.
    #[test]
    fn column_decoder_equals_the_models_decoder_bit_for_bit() {
        let mut params = [0.0f32; 40_000];
        for hidden in 1..=MAX_HIDDEN as u16 {
            for vocab in [2u16, 7, 8, 9, 11, MAX_VOCAB as u16] {
                let dims = Dims { features: 3, embed: 4, hidden, vocab, ..Dims::paper_anticipation(3, vocab) };
                let p = &mut params[..dims.param_count()];
                let len = p.len();
                p.iter_mut().zip(values(len, u32::from(hidden * 31 + vocab), 3.0)).for_each(|(w, v)| *w = v);
                let t = [1.0, 0.6, 1.7][usize::from(hidden + vocab) % 3];
                let model = Model::new(dims, p).unwrap().with_temperature(t).unwrap();
                let columns = Columns::new(&model);
                let fast = ColumnDecoder { model: &model, columns: &columns };
                let mut parent = LstmState::ZERO;
                let n = usize::from(hidden);
                parent.h[..n].iter_mut().zip(values(n, 7, 2.0)).for_each(|(h, v)| *h = v);
                parent.c[..n].iter_mut().zip(values(n, 9, 6.0)).for_each(|(c, v)| *c = v);
                let (mut r_fast, mut r_model) = (<Model<'_> as Decoder>::SHARED, <Model<'_> as Decoder>::SHARED);
                fast.share(&parent, &mut r_fast);
                model.share(&parent, &mut r_model);
                assert_eq!(r_fast[..4 * n].map_bits(), r_model[..4 * n].map_bits(), "H {hidden}");
                for input in 0..=usize::from(vocab) {
                    let (mut a, mut b) = (LstmState::ZERO, LstmState::ZERO);
                    let (mut lp_a, mut lp_b) = ([0.0f32; MAX_VOCAB], [0.0f32; MAX_VOCAB]);
                    fast.decode(&r_fast, input, Some(&parent), &mut a, &mut lp_a).unwrap();
                    model.decode(&r_model, input, Some(&parent), &mut b, &mut lp_b).unwrap();
                    assert_eq!(a.h.map(f32::to_bits), b.h.map(f32::to_bits), "H {hidden} V {vocab} input {input}");
                    assert_eq!(a.c.map(f32::to_bits), b.c.map(f32::to_bits), "H {hidden} V {vocab} input {input}");
                    assert_eq!(lp_a.map(f32::to_bits), lp_b.map(f32::to_bits), "H {hidden} V {vocab} input {input}");
                    let (mut a, mut b) = (parent, parent);
                    fast.decode(&r_fast, input, None, &mut a, &mut lp_a).unwrap();
                    model.decode(&r_model, input, None, &mut b, &mut lp_b).unwrap();
                    assert_eq!(a.h.map(f32::to_bits), b.h.map(f32::to_bits), "in place, H {hidden} input {input}");
                    assert_eq!(lp_a.map(f32::to_bits), lp_b.map(f32::to_bits), "in place, H {hidden} input {input}");
                }
            }
        }
    }

    /// The staged search equals the search one hypothesis at a time (through the row-major model and through the
    /// column decoder) bit for bit: beams, log-probabilities, mass, and the error of an overflowing model, over
    /// hidden sizes, vocabularies with and without END, temperatures, every width, and weight scales from flat to
    /// peaked (where most hypotheses are skipped) to overflowing.
    #[test]
    fn staged_search_equals_the_search_one_hypothesis_at_a_time() {
        use crate::beam::search_from_slot0;
        let mut params = [0.0f32; 40_000];
        let mut cases = 0;
        for (case, (hidden, vocab)) in
            [(1u16, 2u16), (3, 5), (6, 9), (20, 11), (20, 16), (32, 16), (13, 4)].into_iter().enumerate()
        {
            for has_end in [false, true] {
                for scale in [0.5f32, 3.0, 12.0, 3.0e38] {
                    let dims =
                        Dims { features: 3, embed: 4, hidden, vocab, has_end, ..Dims::paper_anticipation(3, vocab) };
                    let p = &mut params[..dims.param_count()];
                    let len = p.len();
                    p.iter_mut()
                        .zip(values(len, case as u32 * 7 + u32::from(has_end), scale))
                        .for_each(|(w, v)| *w = v);
                    let t = [1.0, 2.3, 0.45][(case + usize::from(has_end)) % 3];
                    let model = Model::new(dims, p).unwrap().with_temperature(t).unwrap();
                    let columns = Columns::new(&model);
                    let fast = ColumnDecoder { model: &model, columns: &columns };
                    let mut context = LstmState::ZERO;
                    let n = usize::from(hidden);
                    context.h[..n].iter_mut().zip(values(n, 5, 1.5)).for_each(|(h, v)| *h = v);
                    context.c[..n].iter_mut().zip(values(n, 6, 3.0)).for_each(|(c, v)| *c = v);
                    for width in 1..=11usize {
                        let run = |which: u8| {
                            let mut slots = [context; 11];
                            let out: Result<Prediction<11, 8>, Error> = match which {
                                0 => search::<_, Staged, 11, 8>(&fast, usize::from(vocab), 8, width, &mut slots),
                                1 => search_from_slot0(&fast, usize::from(vocab), 8, width, &mut slots),
                                _ => search_from_slot0(&model, usize::from(vocab), 8, width, &mut slots),
                            };
                            out.map(|p| {
                                let beams: Vec<(Vec<u8, 8>, u32), 11> = p
                                    .beams
                                    .iter()
                                    .map(|b| (b.actions.iter().copied().collect(), b.log_prob.to_bits()))
                                    .collect();
                                (beams, p.mass.to_bits())
                            })
                        };
                        let staged = run(0);
                        assert_eq!(staged, run(1), "H {hidden} V {vocab} END {has_end} scale {scale} K {width}");
                        assert_eq!(staged, run(2), "H {hidden} V {vocab} END {has_end} scale {scale} K {width}");
                        cases += usize::from(staged.is_err());
                    }
                }
            }
        }
        // The overflowing scale reaches the error (so the comparison covers it).
        assert!(cases > 0);
    }

    trait Bits {
        fn map_bits(&self) -> [u32; 4 * MAX_HIDDEN];
    }
    impl Bits for [f32] {
        fn map_bits(&self) -> [u32; 4 * MAX_HIDDEN] {
            let mut out = [0u32; 4 * MAX_HIDDEN];
            out.iter_mut().zip(self).for_each(|(o, v)| *o = v.to_bits());
            out
        }
    }
}

/// The float model run with its decoder's column-major copy (x86-64 with AVX2): the same beams as [`Model`], bit for
/// bit, with the beam search's products across vector lanes. Everything but the search is [`Model`]'s.
#[derive(Clone, Copy, Debug)]
pub struct ColumnModel<'m>(pub Model<'m>);

impl<'m> From<Model<'m>> for ColumnModel<'m> {
    fn from(model: Model<'m>) -> Self {
        ColumnModel(model)
    }
}

impl<'m> core::ops::Deref for ColumnModel<'m> {
    type Target = Model<'m>;
    fn deref(&self) -> &Model<'m> {
        &self.0
    }
}

impl Decoder for ColumnModel<'_> {
    type State = LstmState;
    type Score = f32;
    type Shared = <Model<'static> as Decoder>::Shared;
    const SHARED: Self::Shared = <Model<'static> as Decoder>::SHARED;
    fn vocab(&self) -> usize {
        self.0.vocab()
    }
    fn end_action(&self) -> Option<u8> {
        self.0.end_action()
    }
    fn share(&self, state: &LstmState, shared: &mut Self::Shared) {
        self.0.share(state, shared);
    }
    fn decode(
        &self,
        shared: &Self::Shared,
        input: usize,
        from: Option<&LstmState>,
        state: &mut LstmState,
        lp: &mut [f32; MAX_VOCAB],
    ) -> Result<(), Error> {
        self.0.decode(shared, input, from, state, lp)
    }
}

impl crate::backend::Sealed for ColumnModel<'_> {}

impl Backend for ColumnModel<'_> {
    type Frame = f32;
    type Embedding = f32;
    type Search = Columns;
    const ZERO_STATE: LstmState = LstmState::ZERO;

    fn dims(&self) -> &Dims {
        self.0.dims()
    }

    #[inline(always)]
    fn take_frame<F: FnOnce(&[f32; MAX_EMBED], usize)>(
        &self,
        frame: &[f32],
        state: &mut LstmState,
        keep: F,
    ) -> Result<(), Error> {
        self.0.take_frame(frame, state, keep)
    }

    #[inline(always)]
    fn encode(&self, embedding: &[f32; MAX_EMBED], state: &mut LstmState) -> Result<(), Error> {
        self.0.encode(embedding, state)
    }

    fn search(&self) -> Columns {
        Columns::new(&self.0)
    }

    fn predict_from_slot0<const K: usize, const N: usize>(
        &self,
        columns: &Columns,
        first: usize,
        horizon: usize,
        width: usize,
        slots: &mut [LstmState; K],
    ) -> Result<Prediction<K, N>, Error> {
        search::<_, Staged, K, N>(&ColumnDecoder { model: &self.0, columns }, first, horizon, width, slots)
    }

    fn intention(&self, context: &LstmState, out: &mut [f32]) -> Result<(), Error> {
        self.0.intention(context, out)
    }

    fn argmax(probabilities: &[f32]) -> Option<usize> {
        <Model<'_> as Backend>::argmax(probabilities)
    }
}
