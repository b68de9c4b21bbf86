//! The layers' dot products and requantization: for every row `r`, `z_r = sat32(b_r 2^bs + rs(A_r m_r, S))` with
//! `A_r` the exact dot product of the row with the input (see [`super::model`]).
//!
//! Integer sums are exact, so the order of the products is free: the portable kernels and the Cortex-M4 ones
//! below add the same integers in different orders and return the same bits. Which one runs depends on the target
//! and on the alignment of the weights and the input, never on their values.
//!
//! - int8 (rows stored in pairs, one i16 `h = w_a + 256 w_b` per column): `A_a = sum lowbyte(h) x` and
//!   `sum h x = A_a + 256 A_b`, so `A_b = (sum h x - A_a) / 256`, exactly. On the M4 a word holds two columns of a
//!   pair: SMLALD adds `h x` of both into 64 bits, SXTB16 extracts both low bytes and SMLAD adds their products:
//!   three instructions for four multiply-accumulates.
//! - int16 (rows stored one after the other): SMLALD, two multiply-accumulates per instruction.
//! - requantization of a row of int8 weights with at most 511 terms: `A_r` fits i32 (each product is below 2^22),
//!   `rs(A_r m_r, S)` is the rounded high word of `A_r (m_r 2^(32 - S))` and lies within +-2^30 like the bias, so
//!   `z_r` is one SMMLAR and needs no saturation. Longer rows and int16 rows are requantized in i64.

use super::arith::{round_shift, sat_i32};
use super::model::{QLayer, WeightKind};
use crate::capacity::{MAX_EMBED, MAX_HIDDEN};

/// Capacity of a layer input buffer: a cell's `[input | h_x]` at the largest E and H.
pub(crate) const X_CAP: usize = MAX_EMBED + MAX_HIDDEN;

/// Longest int8 row segment whose exact dot product fits i32 (products below 2^22).
const I32_TERMS: usize = 511;

/// A layer input laid out for the kernels: word-aligned, zero beyond what is written.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(4))]
pub(crate) struct XBuf(pub(crate) [i16; X_CAP]);

impl XBuf {
    pub(crate) const ZERO: XBuf = XBuf([0; X_CAP]);
}

/// `acc + rs(a * mult, 32)`, the rounded high word of a 32 x 32-bit product added to `acc` (one SMMLAR on
/// ARMv7E-M). Exact when `acc * 2^32 + a * mult` stays within i64 and the sum within i32, which the callers
/// guarantee (`|acc| <= 2^30`, `|a * mult| < 2^62`).
#[inline(always)]
pub fn mul_hi_add(acc: i32, a: i32, mult: i32) -> i32 {
    ((i64::from(acc) << 32).wrapping_add(i64::from(a) * i64::from(mult)).wrapping_add(1 << 31) >> 32) as i32
}

/// `sat32(b 2^bs + rs(acc m, S))` for a row sum of any size (|acc| < 2^42 for the core's capacities, so the product
/// with `m < 2^16` fits i64).
#[inline]
fn requant_wide(layer: &QLayer<'_>, r: usize, acc: i64) -> i32 {
    let p = acc.wrapping_mul(i64::from(layer.m(r)));
    sat_i32(i64::from(layer.bias(r)) + round_shift(p, layer.shift()))
}

/// For every row `r < out.len()` of `layer`: `out[r] = sat32(b_r 2^bs + rs(A_r m_r, S))` where
/// `A_r = sum_{c < x.len()} w[r][c0 + c] x[c]`, plus `w[r][k] 2^15` for a one-hot input at column `k`.
pub(crate) fn requantize_rows(layer: &QLayer<'_>, c0: usize, x: &[i16], onehot: Option<usize>, out: &mut [i32]) {
    let rows = out.len().min(layer.rows());
    let n = x.len().min(layer.stride().saturating_sub(c0));
    let x = x.get(..n).unwrap_or(&[]);
    let gather = |r: usize| onehot.map_or(0, |k| layer.weight(r, k) << 15);
    match layer.kind() {
        WeightKind::I8 if n + usize::from(onehot.is_some()) <= I32_TERMS => {
            let out = out.get_mut(..rows).unwrap_or(&mut []);
            for (q, zs) in out.chunks_mut(4).enumerate() {
                let (pa, pb) = (layer.segment(2 * q, c0, n), layer.segment(2 * q + 1, c0, n));
                let dots = quad_i8(pa, pb, x);
                for (i, (z, a)) in zs.iter_mut().zip(dots).enumerate() {
                    let r = 4 * q + i;
                    *z = mul_hi_add(layer.bias(r), a + gather(r), layer.multiplier(r));
                }
            }
        }
        WeightKind::I8 => {
            for (p, zs) in out.get_mut(..rows).unwrap_or(&mut []).chunks_mut(2).enumerate() {
                let (mut a, mut b) = (0i64, 0i64);
                let seg = layer.segment(p, c0, n);
                for (w, xs) in seg.chunks(2 * I32_TERMS).zip(x.chunks(I32_TERMS)) {
                    let (da, db) = pair_i8(w, xs);
                    a += i64::from(da);
                    b += i64::from(db);
                }
                for (i, (z, acc)) in zs.iter_mut().zip([a, b]).enumerate() {
                    let r = 2 * p + i;
                    *z = requant_wide(layer, r, acc + i64::from(gather(r)));
                }
            }
        }
        WeightKind::I16 => {
            for (p, zs) in out.get_mut(..rows).unwrap_or(&mut []).chunks_mut(2).enumerate() {
                let (wa, wb) = (layer.segment(2 * p, c0, n), layer.segment(2 * p + 1, c0, n));
                let dots = pair_i16(wa, wb, x);
                for (i, (z, acc)) in zs.iter_mut().zip(dots).enumerate() {
                    let r = 2 * p + i;
                    *z = requant_wide(layer, r, acc + i64::from(gather(r)));
                }
            }
        }
    }
}

/// The exact dot products of the rows of int8 pairs `pa` and `pb` with `x` (at most 511 columns): rows
/// `[a of pa, b of pa, a of pb, b of pb]`. An empty pair gives zeros.
#[inline(always)]
fn quad_i8(pa: &[u8], pb: &[u8], x: &[i16]) -> [i32; 4] {
    #[cfg(all(target_arch = "arm", arm_dsp))]
    if let Some(d) = dsp::quad_i8(pa, pb, x) {
        return d;
    }
    let (a0, b0) = pair_i8(pa, x);
    let (a1, b1) = pair_i8(pb, x);
    [a0, b0, a1, b1]
}

/// The exact dot products of both rows of an int8 pair with `x` (at most 511 columns, so each fits i32).
#[inline]
fn pair_i8(w: &[u8], x: &[i16]) -> (i32, i32) {
    let (mut a, mut b) = (0i32, 0i32);
    for (h, &xc) in w.chunks_exact(2).zip(x) {
        if let &[lo, hi] = h {
            // h = wa + 256 wb: wa is the low byte; the high byte is wb less the borrow of a negative wa.
            let wa = i32::from(lo as i8);
            let wb = i32::from(hi as i8) - (wa >> 31);
            a += wa * i32::from(xc);
            b += wb * i32::from(xc);
        }
    }
    (a, b)
}

/// The exact dot products of two int16 rows with `x`. An empty row gives 0.
#[inline(always)]
fn pair_i16(wa: &[u8], wb: &[u8], x: &[i16]) -> [i64; 2] {
    #[cfg(all(target_arch = "arm", arm_dsp))]
    if let Some(d) = dsp::pair_i16(wa, wb, x) {
        return d;
    }
    [row_i16(wa, x), row_i16(wb, x)]
}

/// The exact dot product of an int16 row with `x`: each product fits i32, the sum is taken in i64.
#[inline]
fn row_i16(w: &[u8], x: &[i16]) -> i64 {
    let mut acc = 0i64;
    for (h, &xc) in w.chunks_exact(2).zip(x) {
        if let &[lo, hi] = h {
            acc += i64::from(i32::from(i16::from_le_bytes([lo, hi])) * i32::from(xc));
        }
    }
    acc
}

/// The Cortex-M4 kernels (ARMv7E-M DSP instructions: SXTB16, SMLAD, SMLALD), for word-aligned weights and input.
///
/// Why assembly: LLVM forms SMLAD/SMLALD from plain Rust only for i16 loads with 2-byte alignment, and the blob is
/// a byte slice (its i16 loads have alignment 1, and LLVM's ARMParallelDSP pass leaves them alone), and no stable
/// intrinsic or pattern gives SXTB16. Measured on the Cortex-M4F (QEMU `-icount`, the paper-size encoder step of
/// 7 200 multiply-accumulates): the portable kernels compiled for the M4 take about 3.5 instructions per
/// multiply-accumulate, these about 1.0. The assembly only reads the slices it is given (lengths and alignment
/// checked before it runs) and writes only its output registers; the portable kernels compute the same integers.
#[cfg(all(target_arch = "arm", arm_dsp))]
mod dsp {
    /// True when `p` is word-aligned.
    #[inline(always)]
    fn aligned<T>(p: *const T) -> bool {
        (p as usize) & 3 == 0
    }

    /// [`super::quad_i8`] on the M4, or `None` when the slices are not word-aligned, of odd length or of different
    /// lengths (the caller then runs the portable kernel).
    #[inline(always)]
    pub(super) fn quad_i8(pa: &[u8], pb: &[u8], x: &[i16]) -> Option<[i32; 4]> {
        let n = x.len();
        if !n.is_multiple_of(2) || pa.len() != 2 * n || pb.len() != 2 * n {
            return None;
        }
        if !(aligned(pa.as_ptr()) && aligned(pb.as_ptr()) && aligned(x.as_ptr())) {
            return None;
        }
        let (aa, la, ha, ab, lb, hb): (i32, u32, i32, i32, u32, i32);
        // SAFETY: the loop reads `n / 2` words from each of `pa`, `pb` and `x`, exactly their lengths (checked
        // above), with LDRD/LDR at word-aligned addresses (checked above). It needs 14 registers, one more than
        // operands can have: r7 (the frame pointer, which no operand may use) is saved on the stack and restored
        // before the block ends, and nothing in the block reads it as the frame pointer. No other memory is
        // written.
        unsafe {
            core::arch::asm!(
                "push {{r7}}",
                "movs {aa}, #0",
                "movs {la}, #0",
                "movs {ha}, #0",
                "movs {ab}, #0",
                "movs {lb}, #0",
                "movs {hb}, #0",
                // n counts words (two columns each); blocks of four words, then two, then one.
                "subs {n}, #4",
                "blt 3f",
                "2:",
                "ldrd {x0}, r7, [{px}], #8",
                "ldrd {w0}, {w1}, [{pa}], #8",
                "smlald {la}, {ha}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {aa}, {w0}, {x0}, {aa}",
                "smlald {la}, {ha}, {w1}, r7",
                "sxtb16 {w1}, {w1}",
                "smlad {aa}, {w1}, r7, {aa}",
                "ldrd {w0}, {w1}, [{pb}], #8",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {ab}, {w0}, {x0}, {ab}",
                "smlald {lb}, {hb}, {w1}, r7",
                "sxtb16 {w1}, {w1}",
                "smlad {ab}, {w1}, r7, {ab}",
                "ldrd {x0}, r7, [{px}], #8",
                "ldrd {w0}, {w1}, [{pa}], #8",
                "smlald {la}, {ha}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {aa}, {w0}, {x0}, {aa}",
                "smlald {la}, {ha}, {w1}, r7",
                "sxtb16 {w1}, {w1}",
                "smlad {aa}, {w1}, r7, {aa}",
                "ldrd {w0}, {w1}, [{pb}], #8",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {ab}, {w0}, {x0}, {ab}",
                "smlald {lb}, {hb}, {w1}, r7",
                "sxtb16 {w1}, {w1}",
                "smlad {ab}, {w1}, r7, {ab}",
                "subs {n}, #4",
                "bge 2b",
                "3:",
                // n is now (words mod 4) - 4: its low two bits are the words left.
                "tst {n}, #2",
                "beq 4f",
                "ldrd {x0}, r7, [{px}], #8",
                "ldrd {w0}, {w1}, [{pa}], #8",
                "smlald {la}, {ha}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {aa}, {w0}, {x0}, {aa}",
                "smlald {la}, {ha}, {w1}, r7",
                "sxtb16 {w1}, {w1}",
                "smlad {aa}, {w1}, r7, {aa}",
                "ldrd {w0}, {w1}, [{pb}], #8",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {ab}, {w0}, {x0}, {ab}",
                "smlald {lb}, {hb}, {w1}, r7",
                "sxtb16 {w1}, {w1}",
                "smlad {ab}, {w1}, r7, {ab}",
                "4:",
                "tst {n}, #1",
                "beq 5f",
                "ldr {x0}, [{px}]",
                "ldr {w0}, [{pa}]",
                "smlald {la}, {ha}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {aa}, {w0}, {x0}, {aa}",
                "ldr {w0}, [{pb}]",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "sxtb16 {w0}, {w0}",
                "smlad {ab}, {w0}, {x0}, {ab}",
                "5:",
                "pop {{r7}}",
                aa = out(reg) aa,
                la = out(reg) la,
                ha = out(reg) ha,
                ab = out(reg) ab,
                lb = out(reg) lb,
                hb = out(reg) hb,
                w0 = out(reg) _,
                w1 = out(reg) _,
                x0 = out(reg) _,
                pa = inout(reg) pa.as_ptr() => _,
                pb = inout(reg) pb.as_ptr() => _,
                px = inout(reg) x.as_ptr() => _,
                n = inout(reg) n / 2 => _,
                options(readonly),
            );
        }
        // sum h x = A_a + 256 A_b, exactly: the difference is a multiple of 256 and A_b fits i32.
        let b = |lo: u32, hi: i32, a: i32| (((i64::from(hi) << 32) | i64::from(lo)) - i64::from(a)) >> 8;
        Some([aa, b(la, ha, aa) as i32, ab, b(lb, hb, ab) as i32])
    }

    /// [`super::pair_i16`] on the M4, or `None` when the slices are not word-aligned, of odd length or of
    /// different lengths.
    #[inline(always)]
    pub(super) fn pair_i16(wa: &[u8], wb: &[u8], x: &[i16]) -> Option<[i64; 2]> {
        let n = x.len();
        if !n.is_multiple_of(2) || wa.len() != 2 * n || wb.len() != 2 * n {
            return None;
        }
        if !(aligned(wa.as_ptr()) && aligned(wb.as_ptr()) && aligned(x.as_ptr())) {
            return None;
        }
        let (la, ha, lb, hb): (u32, i32, u32, i32);
        // SAFETY: reads `n / 2` words from each of `wa`, `wb` and `x`, exactly their lengths, at word-aligned
        // addresses (both checked above); writes only its output registers.
        unsafe {
            core::arch::asm!(
                "movs {la}, #0",
                "movs {ha}, #0",
                "movs {lb}, #0",
                "movs {hb}, #0",
                "subs {n}, #4",
                "blt 3f",
                "2:",
                "ldrd {x0}, {x1}, [{px}], #8",
                "ldrd {w0}, {w1}, [{pa}], #8",
                "smlald {la}, {ha}, {w0}, {x0}",
                "smlald {la}, {ha}, {w1}, {x1}",
                "ldrd {w0}, {w1}, [{pb}], #8",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "smlald {lb}, {hb}, {w1}, {x1}",
                "ldrd {x0}, {x1}, [{px}], #8",
                "ldrd {w0}, {w1}, [{pa}], #8",
                "smlald {la}, {ha}, {w0}, {x0}",
                "smlald {la}, {ha}, {w1}, {x1}",
                "ldrd {w0}, {w1}, [{pb}], #8",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "smlald {lb}, {hb}, {w1}, {x1}",
                "subs {n}, #4",
                "bge 2b",
                "3:",
                "tst {n}, #2",
                "beq 4f",
                "ldrd {x0}, {x1}, [{px}], #8",
                "ldrd {w0}, {w1}, [{pa}], #8",
                "smlald {la}, {ha}, {w0}, {x0}",
                "smlald {la}, {ha}, {w1}, {x1}",
                "ldrd {w0}, {w1}, [{pb}], #8",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "smlald {lb}, {hb}, {w1}, {x1}",
                "4:",
                "tst {n}, #1",
                "beq 5f",
                "ldr {x0}, [{px}]",
                "ldr {w0}, [{pa}]",
                "smlald {la}, {ha}, {w0}, {x0}",
                "ldr {w0}, [{pb}]",
                "smlald {lb}, {hb}, {w0}, {x0}",
                "5:",
                la = out(reg) la,
                ha = out(reg) ha,
                lb = out(reg) lb,
                hb = out(reg) hb,
                x0 = out(reg) _,
                x1 = out(reg) _,
                w0 = out(reg) _,
                w1 = out(reg) _,
                pa = inout(reg) wa.as_ptr() => _,
                pb = inout(reg) wb.as_ptr() => _,
                px = inout(reg) x.as_ptr() => _,
                n = inout(reg) n / 2 => _,
                options(readonly, nostack),
            );
        }
        let v = |lo: u32, hi: i32| (i64::from(hi) << 32) | i64::from(lo);
        Some([v(la, ha), v(lb, hb)])
    }
}
