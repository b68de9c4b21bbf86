//! The fixed-point LSTM step and dense layers.
//!
//! Formats (see [`super`]): h and gate outputs Q15 (i16), cell state Q24 (i32), gate pre-activations Q24 with the
//! cell layer's `L` fewer fractional bits. For each gate row `r` the layer gives `z_r` over the cell's input
//! `[x ; h_x]` ([`super::model`]); then per unit `i = σ(z_i 2^L)`, `f = σ(z_f 2^L)`, `g = tanh(z_g 2^L)`,
//! `o = σ(z_o 2^L)` by table (the pre-activations saturated to i32), `c' = sat32(rs(f * c, 15) + rs(i * g, 6))`,
//! `h' = sat16(rs(o * tanh(c'), 15))`, where `rs` is the rounding shift.

use super::arith::{Z_FRAC, round_shift, sat_i16, shl_sat32, sigmoid_pre, tanh_pre, tanh_q15};
use super::kernel::{XBuf, requantize_rows};
use super::model::{QLayer, QLstm, even};
use crate::capacity::{MAX_EMBED, MAX_HIDDEN};
use crate::model::Activation;

/// The hidden (Q15) and cell (Q24) state of one fixed-point LSTM; entries beyond H stay zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C)]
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
    /// A dense vector in the cell's input format (a shorter one reads as zero-padded, a longer one is cut).
    Dense(&'x [i16]),
    /// A one-hot vector (1.0 in Q15 at this index): a column gather.
    OneHot(usize),
}

/// Advances `state` by one step of the cell `w`. The gate rows go into one i32 buffer, so the step needs
/// `16 * MAX_HIDDEN` bytes of stack for its gates besides its input buffer.
pub fn qlstm_step(w: &QLstm<'_>, input: QInput<'_>, state: &mut QState) {
    let mut x = XBuf::ZERO;
    match input {
        QInput::Dense(v) => {
            let n = v.len().min(w.inputs);
            if let (Some(dst), Some(src)) = (x.0.get_mut(..n), v.get(..n)) {
                dst.copy_from_slice(src);
            }
            step_dense(w, &mut x, state);
        }
        QInput::OneHot(k) => step_onehot(w, k, state),
    }
}

/// One step of a cell whose input `x` holds the dense input in its first `w.inputs` entries (zero up to the
/// recurrent part): writes `h_x` behind it and runs the step.
pub(crate) fn step_dense(w: &QLstm<'_>, x: &mut XBuf, state: &mut QState) {
    let (hc, h) = (w.h_col(), w.hidden);
    if let Some(hx) = x.0.get_mut(hc..hc + h) {
        for (d, &s) in hx.iter_mut().zip(&state.h) {
            *d = round_shift(i64::from(s), w.h_shift) as i16;
        }
    }
    let mut z = [0i32; 4 * MAX_HIDDEN];
    let n = hc + even(h);
    requantize_rows(&w.layer, 0, x.0.get(..n).unwrap_or(&[]), None, z.get_mut(..4 * h).unwrap_or(&mut []));
    units(w, &z, state);
}

/// One step of a cell with a one-hot input at `k`: the input part of the dot products is the column `k`.
fn step_onehot(w: &QLstm<'_>, k: usize, state: &mut QState) {
    let (hc, h) = (w.h_col(), w.hidden);
    let mut x = XBuf::ZERO;
    if let Some(hx) = x.0.get_mut(..h) {
        for (d, &s) in hx.iter_mut().zip(&state.h) {
            *d = round_shift(i64::from(s), w.h_shift) as i16;
        }
    }
    let mut z = [0i32; 4 * MAX_HIDDEN];
    let k = (k < w.inputs).then_some(k);
    requantize_rows(&w.layer, hc, x.0.get(..even(h)).unwrap_or(&[]), k, z.get_mut(..4 * h).unwrap_or(&mut []));
    units(w, &z, state);
}

/// The gate activations and the state update from the gate rows `z` (i, f, g, o blocks of H).
#[inline(always)]
fn units(w: &QLstm<'_>, z: &[i32; 4 * MAX_HIDDEN], state: &mut QState) {
    let h = w.hidden;
    let l = w.layer.pre_shift();
    let mut gates = z.chunks_exact(h.max(1));
    let (Some(zi), Some(zf), Some(zg), Some(zo)) = (gates.next(), gates.next(), gates.next(), gates.next()) else {
        return;
    };
    let units = state.h.iter_mut().zip(state.c.iter_mut());
    for ((((hj, cj), &zi), &zf), (&zg, &zo)) in units.zip(zi).zip(zf).zip(zg.iter().zip(zo)) {
        let i = i32::from(sigmoid_pre(zi, l));
        let f = i64::from(sigmoid_pre(zf, l));
        let g = i32::from(tanh_pre(zg, l));
        let o = i32::from(sigmoid_pre(zo, l));
        // |f c| < 2^46: the rounded quotient fits i32; i g < 2^30.
        let fc = ((f * i64::from(*cj) + (1 << 14)) >> 15) as i32;
        let ig = (i * g + (1 << (29 - Z_FRAC))) >> (30 - Z_FRAC);
        let c = fc.saturating_add(ig);
        *cj = c;
        *hj = sat_i16(i64::from((o * i32::from(tanh_q15(c)) + (1 << 14)) >> 15));
    }
}

/// The embedding layer: `out[r] = act(z_r 2^L)` in the embedding format `frac` (i16, saturated). tanh is taken of
/// the pre-activation moved to Q24 and its Q15 result rounded to `frac`.
pub fn qembed(w: &QLayer<'_>, x: &[i16], act: Activation, frac: u32, out: &mut [i16]) {
    let mut z = [0i32; MAX_EMBED];
    let rows = out.len().min(MAX_EMBED);
    let z = z.get_mut(..rows).unwrap_or(&mut []);
    requantize_rows(w, 0, x, None, z);
    let l = w.pre_shift();
    let frac = frac.min(15);
    for (o, &zr) in out.iter_mut().zip(z.iter()) {
        *o = match act {
            Activation::Identity => sat_i16(i64::from(shl_sat32(zr, l))),
            Activation::Relu => sat_i16(i64::from(shl_sat32(zr, l).max(0))),
            Activation::Tanh => {
                let q24 = shl_sat32(zr, l + (Z_FRAC - frac));
                sat_i16(round_shift(i64::from(tanh_q15(q24)), 15 - frac))
            }
        };
    }
}

/// The projection to logits: `out[r] = sat32(z_r 2^L)`, Q24, from `h` (Q15).
pub fn qlogits(w: &QLayer<'_>, h: &[i16], out: &mut [i32]) {
    let mut x = XBuf::ZERO;
    let n = h.len().min(MAX_HIDDEN);
    if let (Some(d), Some(s)) = (x.0.get_mut(..n), h.get(..n)) {
        d.copy_from_slice(s);
    }
    requantize_rows(w, 0, x.0.get(..even(n)).unwrap_or(&[]), None, out);
    let l = w.pre_shift();
    for o in out.iter_mut() {
        *o = shl_sat32(*o, l);
    }
}
