//! The fixed-point LSTM step and dense layers.
//!
//! Formats (see [`super`]): h and gate outputs Q15 (i16), cell state Q24 (i32), gate pre-activations Q24 with the
//! cell layer's `L` fewer fractional bits. For each gate row `r` the layer gives `z_r` over the cell's input
//! `[x ; h_x]` ([`super::model`]; the rows are in unit order: gates i, f, g, o of unit 0, then of unit 1, ...);
//! then per unit `i = σ(z_i 2^L)`, `f = σ(z_f 2^L)`, `g = tanh(z_g 2^L)`,
//! `o = σ(z_o 2^L)` by table (the pre-activations saturated to i32), `c' = sat32(rs(f * c, 15) + rs(i * g, 6))`,
//! `h' = sat16(rs(o * tanh(c'), 15))`, where `rs` is the rounding shift.

use super::arith::{Gate, Z_FRAC, round_shift, sat_i16, shl_sat32, tanh_q15};
use super::kernel::{HBuf, Quads, XBuf};
use super::model::{QLayer, QLstm, even};
use crate::capacity::MAX_HIDDEN;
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

/// One step of a cell whose input `x` holds the dense input in its first `w.inputs` entries (zero up to the
/// recurrent part): writes `h_x` behind it and runs the step.
pub(crate) fn step_dense(w: &QLstm<'_>, x: &mut XBuf, state: &mut QState) {
    let (hc, h) = (w.h_col(), w.hidden);
    if let Some(hx) = x.0.get_mut(hc..hc + h) {
        for (d, &s) in hx.iter_mut().zip(&state.h) {
            *d = round_shift(i64::from(s), w.h_shift) as i16;
        }
    }
    let x = x.0.get(..hc + even(h)).unwrap_or(&[]);
    units(w, 0, x, None, state);
}

/// One step of a cell with a one-hot input at `k`: the input part of the dot products is the column `k`.
pub(crate) fn step_onehot(w: &QLstm<'_>, k: usize, state: &mut QState) {
    let (hc, h) = (w.h_col(), w.hidden);
    // A copy: the units update h while later quads still read it.
    let x = HBuf::from_h(&state.h, h, w.h_shift);
    let k = (k < w.inputs).then_some(k);
    units(w, hc, x.0.get(..even(h)).unwrap_or(&[]), k, state);
}

/// The gate activations and the state update. The cell's rows are in unit order, so quad `j` holds the gate rows
/// i, f, g, o of unit `j`; the input was copied before, so h is updated in place.
// Not inlined: its buffers (the sums of a chunk of quads) then take stack only while it runs, not in the frame of
// the beam search that calls the decoder.
#[inline(never)]
fn units(w: &QLstm<'_>, c0: usize, x: &[i16], onehot: Option<usize>, state: &mut QState) {
    let l = w.layer.pre_shift();
    let (sig, tanh) = (Gate::for_sigmoid(l), Gate::for_tanh(l));
    let h = w.hidden.min(MAX_HIDDEN);
    let (hs, cs) = (&mut state.h, &mut state.c);
    Quads::new(&w.layer, c0, x, onehot).chunks(h, move |j0, zs| {
        let units = hs.iter_mut().zip(cs.iter_mut()).skip(j0);
        for ((hj, cj), &[zi, zf, zg, zo]) in units.zip(zs) {
            let (i, f, g, o) = (sig.sigmoid(zi), i64::from(sig.sigmoid(zf)), tanh.tanh(zg), sig.sigmoid(zo));
            // |f c| < 2^46: the rounded quotient fits i32; i g < 2^30.
            let fc = ((f * i64::from(*cj) + (1 << 14)) >> 15) as i32;
            let ig = (i * g + (1 << (29 - Z_FRAC))) >> (30 - Z_FRAC);
            let c = fc.saturating_add(ig);
            *cj = c;
            *hj = sat_i16(i64::from((o * i32::from(tanh_q15(c)) + (1 << 14)) >> 15));
        }
    });
}

/// The embedding layer: `out[r] = act(z_r 2^L)` in the embedding format `frac` (i16, saturated). tanh is taken of
/// the pre-activation moved to Q24 and its Q15 result rounded to `frac`.
#[inline(never)]
pub fn qembed(w: &QLayer<'_>, x: &[i16], act: Activation, frac: u32, out: &mut [i16]) {
    let l = w.pre_shift();
    let frac = frac.min(15);
    let quads = Quads::new(w, 0, x, None);
    let n = out.len().div_ceil(4);
    quads.chunks(n, |q0, zs| {
        let outs = out.chunks_mut(4).skip(q0).zip(zs);
        match act {
            Activation::Identity => {
                for (o4, z) in outs {
                    for (o, &zr) in o4.iter_mut().zip(z) {
                        *o = sat_i16(i64::from(shl_sat32(zr, l)));
                    }
                }
            }
            Activation::Relu if l == 0 => {
                for (o4, z) in outs {
                    for (o, &zr) in o4.iter_mut().zip(z) {
                        *o = zr.clamp(0, i32::from(i16::MAX)) as i16;
                    }
                }
            }
            Activation::Relu => {
                for (o4, z) in outs {
                    for (o, &zr) in o4.iter_mut().zip(z) {
                        *o = sat_i16(i64::from(shl_sat32(zr, l).max(0)));
                    }
                }
            }
            Activation::Tanh => {
                for (o4, z) in outs {
                    for (o, &zr) in o4.iter_mut().zip(z) {
                        let q24 = shl_sat32(zr, l + (Z_FRAC - frac));
                        *o = sat_i16(round_shift(i64::from(tanh_q15(q24)), 15 - frac));
                    }
                }
            }
        }
    });
}

/// The projection to logits: `out[r] = sat32(z_r 2^L)`, Q24, from `h` (Q15).
#[inline(never)]
pub fn qlogits(w: &QLayer<'_>, h: &[i16], out: &mut [i32]) {
    let n = h.len().min(MAX_HIDDEN);
    let x = HBuf::from_h(h, n, 0);
    let l = w.pre_shift();
    let quads = Quads::new(w, 0, x.0.get(..even(n)).unwrap_or(&[]), None);
    quads.chunks(out.len().div_ceil(4), |q0, zs| {
        for (o4, z) in out.chunks_mut(4).skip(q0).zip(zs) {
            for (o, &zr) in o4.iter_mut().zip(z) {
                *o = shl_sat32(zr, l);
            }
        }
    });
}
