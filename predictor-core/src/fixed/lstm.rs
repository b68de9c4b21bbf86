//! The fixed-point LSTM step and dense layers.
//!
//! Formats (see [`super`]): h and gate outputs Q15 (i16), cell state and gate pre-activations Q24 (i32).
//! For each gate row `r`: `z[r] = sat32(requant_hh_r(w_hh[r] . h) + requant_ih_r(w_ih[r] . x) + b[r])` (the sum in
//! i64); then per unit `i = σ(z_i)`, `f = σ(z_f)`, `g = tanh(z_g)`, `o = σ(z_o)` by table,
//! `c' = sat32(rs(f * c, 15) + rs(i * g, 6))`, `h' = sat16(rs(o * tanh(c'), 15))`, where `rs` is the rounding shift.

use super::arith::{Z_FRAC, round_shift, sat_i16, sat_i32, sigmoid_q15, tanh_q15};
use super::model::{QBias, QLstm, QMatrix};
use crate::capacity::MAX_HIDDEN;
use crate::model::Activation;

/// The hidden (Q15) and cell (Q24) state of one fixed-point LSTM; entries beyond H stay zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QState {
    /// Hidden state h, Q15.
    pub h: [i16; MAX_HIDDEN],
    /// Cell state c, Q24.
    pub c: [i32; MAX_HIDDEN],
}

impl QState {
    /// The zero state.
    pub const ZERO: QState = QState { h: [0; MAX_HIDDEN], c: [0; MAX_HIDDEN] };
}

impl Default for QState {
    fn default() -> Self {
        QState::ZERO
    }
}

/// The input of one fixed-point step.
#[derive(Clone, Copy, Debug)]
pub enum QInput<'x> {
    /// A dense vector in the format `w_ih` was requantized for.
    Dense(&'x [i16]),
    /// A one-hot vector (1.0 in Q15 at this index): a column gather.
    OneHot(usize),
}

/// Advances `state` by one step of the cell `w`. Gate rows are computed one at a time into one i32 buffer, so the
/// step needs `16 * MAX_HIDDEN` bytes of stack for its gates.
pub fn qlstm_step(w: &QLstm<'_>, input: QInput<'_>, state: &mut QState) {
    let h = w.hidden;
    let mut g = [0i32; 4 * MAX_HIDDEN];
    let mut hh = w.w_hh.cursor();
    let mut ih = w.w_ih.cursor();
    for (r, gr) in g.iter_mut().enumerate().take(4 * h) {
        let x = match input {
            QInput::Dense(v) => ih.next_row(v),
            QInput::OneHot(k) => w.w_ih.column_entry(r, k),
        };
        *gr = sat_i32(hh.next_row(&state.h) + x + w.bias.get(r));
    }
    let mut gates = g.chunks_exact(h.max(1));
    let (Some(zi), Some(zf), Some(zg), Some(zo)) = (gates.next(), gates.next(), gates.next(), gates.next()) else {
        return;
    };
    let units = state.h.iter_mut().zip(state.c.iter_mut());
    for ((((hj, cj), &zi), &zf), (&zg, &zo)) in units.zip(zi).zip(zf).zip(zg.iter().zip(zo)) {
        let i = i64::from(sigmoid_q15(zi));
        let f = i64::from(sigmoid_q15(zf));
        let g = i64::from(tanh_q15(zg));
        let o = i64::from(sigmoid_q15(zo));
        let c = sat_i32(round_shift(f * i64::from(*cj), 15) + round_shift(i * g, 30 - Z_FRAC));
        *cj = c;
        *hj = sat_i16(round_shift(o * i64::from(tanh_q15(c)), 15));
    }
}

/// The embedding layer: `out[r] = act(requant_r(w[r] . x) + b[r])` in the embedding format `frac` (i16, saturated).
/// tanh is taken of the pre-activation moved to Q24 and its Q15 result rounded to `frac`.
pub fn qembed(w: &QMatrix<'_>, b: &QBias<'_>, x: &[i16], act: Activation, frac: u32, out: &mut [i16]) {
    let mut rows = w.cursor();
    for (r, o) in out.iter_mut().enumerate() {
        let pre = rows.next_row(x) + b.get(r);
        *o = match act {
            Activation::Identity => sat_i16(pre),
            Activation::Relu => sat_i16(pre.max(0)),
            Activation::Tanh => {
                let q24 = sat_i32(pre.saturating_mul(1 << (Z_FRAC - frac.min(Z_FRAC))));
                sat_i16(round_shift(i64::from(tanh_q15(q24)), 15 - frac.min(15)))
            }
        };
    }
}

/// The projection to logits: `out[r] = sat32(requant_r(w[r] . h) + b[r])`, Q24.
pub fn qlogits(w: &QMatrix<'_>, b: &QBias<'_>, h: &[i16], out: &mut [i32]) {
    let mut rows = w.cursor();
    for (r, o) in out.iter_mut().enumerate() {
        *o = sat_i32(rows.next_row(h) + b.get(r));
    }
}
