//! The gate functions over slices ([`sigmoid_in_place`], [`tanh_in_place`], an LSTM's gates in one pass), the
//! shifted exps and the finiteness check, each by the target's kernel where it has one.

use super::arch;
use super::order::{DOT_LANES, reduce};

/// `v[i] = sigmoid(v[i])` for every element: [`sigmoid`](crate::math::sigmoid) in one loop of its own, so the code exists once and a
/// vector unit runs several elements at a time. On ARM hard-float targets an assembly loop computes the same
/// operations (the same bits) in fewer instructions.
#[inline(never)]
pub fn sigmoid_in_place(v: &mut [f32]) {
    gate_in_place::<false>(v);
}

/// `v[i] = tanh(v[i])` for every element, as [`sigmoid_in_place`] does for [`sigmoid`](crate::math::sigmoid).
#[inline(never)]
pub fn tanh_in_place(v: &mut [f32]) {
    gate_in_place::<true>(v);
}

/// The two gate loops: [`sigmoid`](crate::math::sigmoid) over `v`, or [`tanh`](crate::math::tanh) when `TANH`, by the target's kernel where it has one.
#[inline(always)]
fn gate_in_place<const TANH: bool>(v: &mut [f32]) {
    if !arch::cubics::<TANH>(v) {
        for x in v.iter_mut() {
            *x = if TANH { super::scalar::tanh(*x) } else { super::scalar::sigmoid(*x) };
        }
    }
}

/// An LSTM's gate functions in place over its pre-activations `z` (blocks i, f, g, o of `h` elements): tanh on the
/// g block, the sigmoid on the others, element by element the same values as [`sigmoid_in_place`] and
/// [`tanh_in_place`] block by block. On x86-64 with AVX2 one pass of eight elements at a time across the blocks
/// (each lane with its function's scale and table), so a block's length need not be a multiple of eight.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "avx2"), inline(never))]
#[cfg_attr(not(all(target_arch = "x86_64", target_feature = "avx2")), inline(always))]
pub fn gates_in_place(z: &mut [f32], h: usize) {
    if !arch::gates(z, h) {
        let (if_, rest) = z.split_at_mut((2 * h).min(z.len()));
        let (g_, o_) = rest.split_at_mut(h.min(rest.len()));
        sigmoid_in_place(if_);
        tanh_in_place(g_);
        sigmoid_in_place(o_);
    }
}

/// `v[i] = exp(v[i] - m)` for every element, as [`sigmoid_in_place`] does for [`sigmoid`](crate::math::sigmoid) (on ARM hard-float
/// targets an assembly loop of the same operations: a fifth of the compiled loop's flash).
#[inline(never)]
pub fn exp_shifted_in_place(v: &mut [f32], m: f32) {
    if !arch::exp_shifted(v, m) {
        for x in v.iter_mut() {
            *x = super::scalar::exp(*x - m);
        }
    }
}

/// Whether every element is finite (neither infinite nor NaN), with one multiply-accumulate per element:
/// `x * 0.0` is `±0` for a finite `x` and NaN for an infinite or NaN one, and a NaN term makes the sum NaN.
/// On ARM hard-float targets an assembly loop does the same (1.75 instructions per element whatever the
/// optimisation level).
#[inline]
pub fn all_finite(v: &[f32]) -> bool {
    if let Some(finite) = arch::all_finite(v) {
        return finite;
    }
    let (chunks, rest) = v.as_chunks::<DOT_LANES>();
    let mut acc = [0.0f32; DOT_LANES];
    for c in chunks {
        for (s, x) in acc.iter_mut().zip(c) {
            *s += x * 0.0;
        }
    }
    for (s, x) in acc.iter_mut().zip(rest) {
        *s += x * 0.0;
    }
    reduce(acc) == 0.0
}
