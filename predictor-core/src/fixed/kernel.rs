//! The layers' dot products and requantization: for every row `r`, `z_r = sat32(b_r 2^bs + rs(A_r m_r, S))` with
//! `A_r` the exact dot product of the row with the input (see [`super::model`]), four rows (a *quad*: one unit's
//! gates in a cell) at a time (`Quads`).
//!
//! Integer sums are exact, so the order of the products is free: the portable kernels and the Cortex-M4 ones
//! below add the same integers in different orders and return the same bits. Which one runs depends on the target
//! and on the alignment of the weights and the input, never on their values.
//!
//! - int8 (rows stored in pairs, one i16 `h = w_a + 256 w_b` per column): `A_a = sum lowbyte(h) x` and
//!   `sum h x = A_a + 256 A_b`, so `A_b = (sum h x - A_a) / 256`, exactly. On the M4 a word holds two columns of a
//!   pair: SMLALD adds `h x` of both into 64 bits, SXTB16 extracts both low bytes and SMLAD adds their products:
//!   three instructions for four multiply-accumulates, and a quad's two pairs share each load of the input.
//! - int16 (rows stored one after the other): SMLALD, two multiply-accumulates per instruction.
//! - requantization of a row of int8 weights with at most 511 terms: `A_r` fits i32 (each product is below 2^22),
//!   `rs(A_r m_r, S)` is the rounded high word of `A_r (m_r 2^(32 - S))` and lies within +-2^30 like the bias, so
//!   `z_r` is one SMMLAR and needs no saturation. Longer rows and int16 rows are requantized in i64.

use super::arith::{round_shift, sat_i32};
use super::model::{QLayer, WeightKind};
use crate::capacity::{MAX_EMBED, MAX_HIDDEN};

/// Capacity of a layer input buffer: a cell's `[input | h_x]` at the largest E and H.
pub(crate) const X_CAP: usize = MAX_EMBED + MAX_HIDDEN;

/// Quads per buffer of [`Quads::chunks`].
pub(crate) const CHUNK: usize = 8;

/// Longest int8 row segment whose exact dot product fits i32 (products below 2^22).
const I32_TERMS: usize = 511;

/// A layer input laid out for the kernels: word-aligned, zero beyond what is written.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(4))]
pub(crate) struct XBuf(pub(crate) [i16; X_CAP]);

impl XBuf {
    pub(crate) const ZERO: XBuf = XBuf([0; X_CAP]);
}

/// A hidden state laid out for the kernels (the decoder cell's and the projection's input): word-aligned, zero
/// beyond H. A third of an [`XBuf`], for the stack of the decoding loop.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(4))]
pub(crate) struct HBuf(pub(crate) [i16; MAX_HIDDEN]);

impl HBuf {
    /// The first `n` entries of `h` (zero beyond), rounded by `shift` bits.
    #[inline(always)]
    pub(crate) fn from_h(h: &[i16], n: usize, shift: u32) -> HBuf {
        let mut b = HBuf([0; MAX_HIDDEN]);
        for (d, &s) in b.0.iter_mut().zip(h).take(n) {
            *d = round_shift(i64::from(s), shift) as i16;
        }
        b
    }
}

/// `acc + rs(a * mult, 32)`, the rounded high word of a 32 x 32-bit product added to `acc` (one SMMLAR on
/// ARMv7E-M). Exact when `acc * 2^32 + a * mult` stays within i64 and the sum within i32, which the callers
/// guarantee (`|acc| <= 2^30`, `|a * mult| < 2^62`).
#[inline(always)]
pub fn mul_hi_add(acc: i32, a: i32, mult: i32) -> i32 {
    ((i64::from(acc) << 32).wrapping_add(i64::from(a) * i64::from(mult)).wrapping_add(1 << 31) >> 32) as i32
}

/// How a layer's rows are computed for one input (chosen once per layer and input).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Path {
    /// int8, at most 511 terms, word-aligned weights and input: the M4 kernel.
    #[cfg(all(target_arch = "arm", arm_dsp))]
    Dsp8,
    /// int8, at most 511 terms: i32 sums, SMMLAR-form requantization.
    Fast8,
    /// int8 rows of more terms: i64 sums.
    Wide8,
    /// int16: i64 sums.
    Wide16,
    /// int16, word-aligned weights and input: the M4 kernel.
    #[cfg(all(target_arch = "arm", arm_dsp))]
    Dsp16,
}

/// A layer applied to one input `x` over its stored columns `c0..c0 + x.len()` (and a one-hot input at column
/// `k`, which adds `w[r][k] 2^15`): the requantized sums `z_r = sat32(b_r 2^bs + rs(A_r m_r, S))` four rows
/// (`4q..4q + 4`) at a time, over the stored rows (a multiple of 4: the padding rows' values are of no use).
///
/// Invariant (the fields are private to this module): with `Path::Dsp8` or `Path::Dsp16`, the weights and `x` are
/// word-aligned and `lo` and `unit` are multiples of 4 bytes, so every row segment the M4 kernels read is
/// word-aligned.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Quads<'a, 'x> {
    path: Path,
    x: &'x [i16],
    onehot: Option<usize>,
    w: &'a [u8],
    bias: &'a [u8],
    m: &'a [u8],
    /// The mantissa of a layer with one.
    m_layer: Option<u32>,
    /// The weight bytes of one quad (two int8 row pairs, or four int16 rows).
    qbytes: usize,
    /// Bytes of one stored row (an int8 pair or an int16 row).
    unit: usize,
    /// The input's bytes within a stored row.
    lo: usize,
    hi: usize,
    /// `32 - S`, `bs`, `S`.
    sh: u32,
    bs: u32,
    s: u32,
}

impl<'a, 'x> Quads<'a, 'x> {
    /// The layer on input `x` at column `c0`, with an optional one-hot column (at most one stored column).
    pub(crate) fn new(layer: &QLayer<'a>, c0: usize, x: &'x [i16], onehot: Option<usize>) -> Self {
        let n = x.len().min(layer.stride().saturating_sub(c0));
        let x = x.get(..n).unwrap_or(&[]);
        let onehot = onehot.filter(|&k| k < layer.stride());
        let path = match layer.kind() {
            WeightKind::I8 if n + usize::from(onehot.is_some()) <= I32_TERMS => {
                #[cfg(all(target_arch = "arm", arm_dsp))]
                let path = if dsp::usable(layer.weight_bytes(), c0, x) { Path::Dsp8 } else { Path::Fast8 };
                #[cfg(not(all(target_arch = "arm", arm_dsp)))]
                let path = Path::Fast8;
                path
            }
            WeightKind::I8 => Path::Wide8,
            WeightKind::I16 => {
                #[cfg(all(target_arch = "arm", arm_dsp))]
                let path = if dsp::usable(layer.weight_bytes(), c0, x) { Path::Dsp16 } else { Path::Wide16 };
                #[cfg(not(all(target_arch = "arm", arm_dsp)))]
                let path = Path::Wide16;
                path
            }
        };
        let unit = 2 * layer.stride();
        let rows_per_quad = if layer.kind() == WeightKind::I8 { 2 } else { 4 };
        Quads {
            path,
            x,
            onehot,
            w: layer.weight_bytes(),
            bias: layer.bias_bytes(),
            m: layer.m_bytes(),
            m_layer: layer.per_matrix().then(|| layer.m(0)),
            qbytes: rows_per_quad * unit,
            unit,
            lo: 2 * c0,
            hi: 2 * (c0 + n),
            sh: 32 - layer.shift(),
            bs: layer.bias_shift(),
            s: layer.shift(),
        }
    }

    /// `z` of quads `q0..q0 + out.len()` into `out`.
    #[inline(always)]
    pub(crate) fn fill(&self, q0: usize, out: &mut [[i32; 4]]) {
        #[cfg(all(target_arch = "arm", arm_dsp))]
        #[allow(unsafe_code)]
        if self.path == Path::Dsp8 || self.path == Path::Dsp16 {
            if self.onehot.is_some() {
                // The one-hot column's terms go in first; the loop adds them to the sums.
                for (k, o) in out.iter_mut().enumerate() {
                    let at = (q0 + k) * self.qbytes;
                    *o = self.w.get(at..at + self.qbytes).map_or([0; 4], |wq| self.gather(wq));
                }
            }
            // SAFETY: the path is Dsp8 or Dsp16 (Quads::new's invariant gives the alignment the loops need).
            if self.path == Path::Dsp8 {
                unsafe { dsp::fill_z_i8(self, q0, out) };
            } else {
                unsafe { dsp::fill_z_i16(self, q0, out) };
            }
            return;
        }
        self.fill_each(q0, out);
    }

    /// [`Quads::fill`] quad by quad (the paths without a layer loop), kept out of line so its locals do not add to
    /// the callers' frames.
    #[inline(never)]
    fn fill_each(&self, q0: usize, out: &mut [[i32; 4]]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.z(q0 + k);
        }
    }

    /// Calls `f(q0, zs)` with the sums of the first `quads` quads, [`CHUNK`] quads at a time (one buffer of
    /// `16 CHUNK` bytes on the stack).
    #[inline(always)]
    pub(crate) fn chunks(&self, quads: usize, mut f: impl FnMut(usize, &[[i32; 4]])) {
        let mut buf = [[0i32; 4]; CHUNK];
        let mut q0 = 0;
        while q0 < quads {
            let k = (quads - q0).min(CHUNK);
            let zs = buf.get_mut(..k).unwrap_or(&mut []);
            self.fill(q0, zs);
            f(q0, zs);
            q0 += k;
        }
    }

    /// `z` of rows `4q..4q + 4` (zeros past the last quad).
    #[inline(always)]
    pub(crate) fn z(&self, q: usize) -> [i32; 4] {
        let at = q * self.qbytes;
        let (Some(wq), Some(bq)) = (self.w.get(at..at + self.qbytes), self.bias.get(8 * q..8 * q + 8)) else {
            return [0; 4];
        };
        let mq = self.m.get(8 * q..8 * q + 8);
        let m = match (self.m_layer, mq) {
            (Some(m), _) => [m; 4],
            (None, Some(mq)) => u16_quad(mq),
            (None, None) => [0; 4],
        };
        let b = bias_quad(bq, self.bs);
        let seg = |i: usize| wq.get(i * self.unit + self.lo..i * self.unit + self.hi).unwrap_or(&[]);
        let (pa, pb) = (seg(0), seg(1));
        match self.path {
            // Dsp8 layers go through Quads::fill's layer loop; the portable kernel gives the same sums.
            #[cfg(all(target_arch = "arm", arm_dsp))]
            Path::Dsp8 => self.fast(quad_i8(pa, pb, self.x), self.gather(wq), b, m),
            Path::Fast8 => self.fast(quad_i8(pa, pb, self.x), self.gather(wq), b, m),
            Path::Wide8 => {
                let (a0, b0) = pair_i8_wide(pa, self.x);
                let (a1, b1) = pair_i8_wide(pb, self.x);
                self.wide([a0, b0, a1, b1], self.gather(wq), b, m)
            }
            #[cfg(all(target_arch = "arm", arm_dsp))]
            Path::Dsp16 => {
                let [a0, a1] = pair_i16(pa, pb, self.x);
                let [a2, a3] = pair_i16(seg(2), seg(3), self.x);
                self.wide([a0, a1, a2, a3], self.gather(wq), b, m)
            }
            Path::Wide16 => {
                let [a0, a1] = pair_i16(pa, pb, self.x);
                let [a2, a3] = pair_i16(seg(2), seg(3), self.x);
                self.wide([a0, a1, a2, a3], self.gather(wq), b, m)
            }
        }
    }

    /// True for int16 weights.
    #[inline(always)]
    fn int16(&self) -> bool {
        #[cfg(all(target_arch = "arm", arm_dsp))]
        if self.path == Path::Dsp16 {
            return true;
        }
        self.path == Path::Wide16
    }

    /// The one-hot term `w[r][k] 2^15` of the quad's rows.
    #[inline(always)]
    fn gather(&self, wq: &[u8]) -> [i32; 4] {
        let Some(k) = self.onehot else { return [0; 4] };
        let h = |i: usize| match wq.get(i * self.unit + 2 * k..i * self.unit + 2 * k + 2) {
            Some(&[lo, hi]) => i32::from(i16::from_le_bytes([lo, hi])),
            _ => 0,
        };
        if self.int16() {
            return core::array::from_fn(|i| h(i) << 15);
        }
        let (h0, h1) = (h(0), h(1));
        let (a0, a1) = (i32::from(h0 as u8 as i8), i32::from(h1 as u8 as i8));
        [a0 << 15, ((h0 - a0) >> 8) << 15, a1 << 15, ((h1 - a1) >> 8) << 15]
    }

    #[inline(always)]
    fn fast(&self, a: [i32; 4], g: [i32; 4], b: [i32; 4], m: [u32; 4]) -> [i32; 4] {
        let mut z = [0; 4];
        for (((zi, bi), (ai, gi)), mi) in z.iter_mut().zip(b).zip(a.into_iter().zip(g)).zip(m) {
            *zi = mul_hi_add(bi, ai + gi, (mi << self.sh) as i32);
        }
        z
    }

    #[inline(always)]
    fn wide(&self, a: [i64; 4], g: [i32; 4], b: [i32; 4], m: [u32; 4]) -> [i32; 4] {
        let mut z = [0; 4];
        for (((zi, bi), (ai, gi)), mi) in z.iter_mut().zip(b).zip(a.into_iter().zip(g)).zip(m) {
            let p = (ai + i64::from(gi)).wrapping_mul(i64::from(mi));
            *zi = sat_i32(i64::from(bi) + round_shift(p, self.s));
        }
        z
    }
}

/// Four little-endian i16 biases, shifted by `bs` (0 past the end).
#[inline(always)]
fn bias_quad(b: &[u8], bs: u32) -> [i32; 4] {
    match *b {
        [b0, b1, b2, b3, b4, b5, b6, b7] => {
            let v = |lo: u8, hi: u8| i32::from(i16::from_le_bytes([lo, hi])) << bs;
            [v(b0, b1), v(b2, b3), v(b4, b5), v(b6, b7)]
        }
        _ => core::array::from_fn(|i| match b.get(2 * i..2 * i + 2) {
            Some(&[lo, hi]) => i32::from(i16::from_le_bytes([lo, hi])) << bs,
            _ => 0,
        }),
    }
}

/// Four little-endian u16 mantissas (0 past the end).
#[inline(always)]
fn u16_quad(m: &[u8]) -> [u32; 4] {
    match *m {
        [b0, b1, b2, b3, b4, b5, b6, b7] => {
            let v = |lo: u8, hi: u8| u32::from(u16::from_le_bytes([lo, hi]));
            [v(b0, b1), v(b2, b3), v(b4, b5), v(b6, b7)]
        }
        _ => core::array::from_fn(|i| match m.get(2 * i..2 * i + 2) {
            Some(&[lo, hi]) => u32::from(u16::from_le_bytes([lo, hi])),
            _ => 0,
        }),
    }
}

/// The exact dot products of the rows of int8 pairs `pa` and `pb` with `x` (at most 511 columns): rows
/// `[a of pa, b of pa, a of pb, b of pb]`. An empty pair gives zeros.
#[inline(always)]
fn quad_i8(pa: &[u8], pb: &[u8], x: &[i16]) -> [i32; 4] {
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

/// [`pair_i8`] for rows of any length: runs of 511 columns in i32, summed in i64.
#[inline]
fn pair_i8_wide(w: &[u8], x: &[i16]) -> (i64, i64) {
    let (mut a, mut b) = (0i64, 0i64);
    for (wc, xc) in w.chunks(2 * I32_TERMS).zip(x.chunks(I32_TERMS)) {
        let (da, db) = pair_i8(wc, xc);
        a += i64::from(da);
        b += i64::from(db);
    }
    (a, b)
}

/// The exact dot products of two int16 rows with `x`. An empty row gives 0.
#[inline(always)]
fn pair_i16(wa: &[u8], wb: &[u8], x: &[i16]) -> [i64; 2] {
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

/// The Cortex-M4 kernels (ARMv7E-M DSP instructions: SXTB16, SMLAD, SMLALD, SMMLAR), for word-aligned weights and
/// input: [`dsp::fill_z_i8`] and [`dsp::fill_z_i16`], a whole layer (all its quads, requantization included) in one
/// assembly loop each.
///
/// Why assembly: LLVM forms SMLAD/SMLALD from plain Rust only for i16 loads with 2-byte alignment (the blob is a
/// byte slice, so its i16 loads have alignment 1 and LLVM's ARMParallelDSP pass leaves them alone), no stable
/// intrinsic or pattern gives SXTB16, and the 13 registers of the int8 quad loop leave the compiler none for the loop
/// around it. Measured on the Cortex-M4F (QEMU `-icount`, the paper-size streaming encoder step, 7 200
/// multiply-accumulates), same layout and same Rust around the kernels: int8 41 344 instructions with the portable
/// kernels, 14 238 with these; int16 75 897 against 16 413; the int8 full prediction (W = 3, K = 11, N = 8)
/// 1 491 305 against about 845 000. The assembly reads only the memory it is given (lengths and alignment checked
/// before it runs) and writes only its output registers and buffer; the portable kernels compute the same integers
/// (the cross-target tests compare every output bit for bit).
#[cfg(all(target_arch = "arm", arm_dsp))]
#[allow(unsafe_code)]
mod dsp {
    /// True when `p` is word-aligned.
    #[inline(always)]
    fn aligned<T>(p: *const T) -> bool {
        (p as usize) & 3 == 0
    }

    /// True when every row segment of a layer's weights `w` from column `c0` over `x` is word-aligned, and so is
    /// `x` (the kernels read words): the weights start at a word, rows are an even number of columns, `c0` and the
    /// length of `x` are even.
    pub(super) fn usable(w: &[u8], c0: usize, x: &[i16]) -> bool {
        aligned(w.as_ptr()) && aligned(x.as_ptr()) && c0.is_multiple_of(2) && x.len().is_multiple_of(2)
    }

    /// One word (two int8 columns packed in each half) of a row pair against one word of the input `x`: the packed
    /// pair's dot product `sum h x` into the 64-bit `lo:hi`, then (the word `w` sign-extended in place, one byte of
    /// each half) the first row's dot product into `acc`.
    #[rustfmt::skip] // One instruction per line: rustfmt would put every token of `concat!` on a line of its own.
    macro_rules! i8_word {
        ($acc:literal, $lo:literal, $hi:literal, $w:literal, $x:literal) => {
            concat!(
                "smlald ", $lo, ", ", $hi, ", ", $w, ", ", $x, "\n",
                "sxtb16 ", $w, ", ", $w, "\n",
                "smlad ", $acc, ", ", $w, ", ", $x, ", ", $acc, "\n",
            )
        };
    }

    /// Two words of the input (loaded into `x0`, `x1` from `px`) against both row pairs (`pa`, `pb`, through `w0`,
    /// `w1`), every pointer advanced: one block of `quad_i8_mac!`'s loop.
    #[rustfmt::skip]
    macro_rules! i8_two_words {
        ($aa:literal, $la:literal, $ha:literal, $ab:literal, $lb:literal, $hb:literal, $w0:literal, $w1:literal, $x0:literal, $x1:literal, $pa:literal, $pb:literal, $px:literal) => {
            concat!(
                "ldrd ", $x0, ", ", $x1, ", [", $px, "], #8", "\n",
                "ldrd ", $w0, ", ", $w1, ", [", $pa, "], #8", "\n",
                i8_word!($aa, $la, $ha, $w0, $x0),
                i8_word!($aa, $la, $ha, $w1, $x1),
                "ldrd ", $w0, ", ", $w1, ", [", $pb, "], #8", "\n",
                i8_word!($ab, $lb, $hb, $w0, $x0),
                i8_word!($ab, $lb, $hb, $w1, $x1),
            )
        };
    }

    /// The second row of a pair from its sums: `sum h x = A_a + 256 A_b` exactly, so `A_b = (sum h x - A_a) / 256`
    /// (which fits i32) into `lo`.
    #[rustfmt::skip]
    macro_rules! i8_second_row {
        ($acc:literal, $lo:literal, $hi:literal) => {
            concat!(
                "subs ", $lo, ", ", $lo, ", ", $acc, "\n",
                "sbc ", $hi, ", ", $hi, ", ", $acc, ", asr #31", "\n",
                "lsrs ", $lo, ", ", $lo, ", #8", "\n",
                "orr ", $lo, ", ", $lo, ", ", $hi, ", lsl #24", "\n",
            )
        };
    }

    /// The int8 quad loop of [`fill_z_i8`], over the registers named by its arguments: zeroes the accumulators, runs
    /// `n` words (two columns each) of pairs `pa` and `pb` against `px` in blocks of four, two and one, and leaves the
    /// four exact dot products in `aa`, `la`, `ab`, `lb`. `x1` is r7, which the caller saves and restores.
    #[rustfmt::skip]
    macro_rules! quad_i8_mac {
        ($aa:literal, $la:literal, $ha:literal, $ab:literal, $lb:literal, $hb:literal, $w0:literal, $w1:literal, $x0:literal, $pa:literal, $pb:literal, $px:literal, $n:literal, $x1:literal) => {
            concat!(
                "movs ", $aa, ", #0", "\n",
                "movs ", $la, ", #0", "\n",
                "movs ", $ha, ", #0", "\n",
                "movs ", $ab, ", #0", "\n",
                "movs ", $lb, ", #0", "\n",
                "movs ", $hb, ", #0", "\n",
                // n counts words (two columns each); blocks of four words, then two, then one.
                "subs ", $n, ", #4", "\n",
                "blt 3f", "\n",
                "2:", "\n",
                i8_two_words!($aa, $la, $ha, $ab, $lb, $hb, $w0, $w1, $x0, $x1, $pa, $pb, $px),
                i8_two_words!($aa, $la, $ha, $ab, $lb, $hb, $w0, $w1, $x0, $x1, $pa, $pb, $px),
                "subs ", $n, ", #4", "\n",
                "bge 2b", "\n",
                "3:", "\n",
                // n is now (words mod 4) - 4: its low two bits are the words left.
                "tst ", $n, ", #2", "\n",
                "beq 4f", "\n",
                i8_two_words!($aa, $la, $ha, $ab, $lb, $hb, $w0, $w1, $x0, $x1, $pa, $pb, $px),
                "4:", "\n",
                "tst ", $n, ", #1", "\n",
                "beq 5f", "\n",
                "ldr ", $x0, ", [", $px, "]", "\n",
                "ldr ", $w0, ", [", $pa, "]", "\n",
                i8_word!($aa, $la, $ha, $w0, $x0),
                "ldr ", $w0, ", [", $pb, "]", "\n",
                i8_word!($ab, $lb, $hb, $w0, $x0),
                "5:", "\n",
                i8_second_row!($aa, $la, $ha),
                i8_second_row!($ab, $lb, $hb),
            )
        };
    }

    /// The state of [`fill_z_i8`]: pointers it advances quad by quad, and the layer's constants.
    #[repr(C)]
    struct Fill {
        /// The next quad's first row pair segment.
        pa: *const u8,
        /// The input.
        px: *const i16,
        /// Words (two columns) per segment.
        words: usize,
        /// Bytes from a quad's first row pair to its second.
        unit: usize,
        /// Bytes from one quad to the next.
        qbytes: usize,
        /// The next quad's four i16 biases.
        bias: *const u8,
        /// The next quad's four u16 mantissas.
        m: *const u8,
        /// 8, or 0 with one mantissa for the layer.
        mstep: usize,
        /// Where the next quad's four sums go.
        out: *mut [i32; 4],
        /// The end of the sums.
        out_end: *mut [i32; 4],
        /// `32 - S`.
        sh: u32,
        /// `bs`.
        bs: u32,
        /// 1 when `out` holds terms to add to the quads' sums before requantization (the one-hot column).
        gather: u32,
    }

    impl Fill {
        /// The record for quads `q0..q0 + out.len()` of `q`, everything the loops read checked: the quads' weights
        /// (each row segment is `lo..hi` within its stored row, `hi <= unit`), biases and mantissas (`m` left null
        /// with one mantissa for the layer: the caller points it at four copies), and the input. `None` when a
        /// check fails or `out` is empty.
        fn new(q: &super::Quads<'_, '_>, q0: usize, out: &mut [[i32; 4]]) -> Option<Fill> {
            let count = out.len();
            let w = q.w.get(q0 * q.qbytes..(q0 + count) * q.qbytes)?;
            if count == 0 || q.hi > q.unit || !q.x.len().is_multiple_of(2) {
                return None;
            }
            let (m, mstep) = match q.m_layer {
                Some(_) => (core::ptr::null(), 0),
                None => (q.m.get(8 * q0..8 * (q0 + count))?.as_ptr(), 8),
            };
            let bias = q.bias.get(8 * q0..8 * (q0 + count))?;
            Some(Fill {
                pa: w.as_ptr().wrapping_add(q.lo),
                px: q.x.as_ptr(),
                words: q.x.len() / 2,
                unit: q.unit,
                qbytes: q.qbytes,
                bias: bias.as_ptr(),
                m,
                mstep,
                out: out.as_mut_ptr(),
                out_end: out.as_mut_ptr_range().end,
                sh: q.sh,
                bs: q.bs,
                gather: u32::from(q.onehot.is_some()),
            })
        }
    }

    /// The requantized sums of quads `q0..q0 + out.len()` of an int8 layer on the M4 into `out` (with a one-hot
    /// column, `out` holds its terms on entry), in one assembly loop: the pointers and the layer's constants live in
    /// a [`Fill`] record, so the work per quad besides the multiply-accumulates is about 55 instructions (reloading
    /// them, the b-row extraction, four SMMLARs), where a Rust loop around a per-quad assembly block took about 200
    /// (measured on the paper-size cell: the quad loop's 13 registers leave the compiler none for the loop's state).
    ///
    /// # Safety
    /// `q` is on the Dsp8 path (word-aligned weights and input, even segment offsets).
    pub(super) unsafe fn fill_z_i8(q: &super::Quads<'_, '_>, q0: usize, out: &mut [[i32; 4]]) {
        let Some(mut job) = Fill::new(q, q0, out) else { return };
        let m4 = [q.m_layer.unwrap_or(0) as u16; 4];
        if q.m_layer.is_some() {
            job.m = m4.as_ptr().cast();
        }
        // SAFETY: the loop runs once per quad of `out` (it stops when `out` reaches its end; `out` is not empty);
        // with a one-hot column it first reads the quad's four i32 in `out`.
        // Per quad it reads `words` words at `pa` and at `pa + unit` (inside the quad's weights, checked above:
        // lo + 2 words = hi <= unit), `words` words of the input, four i16 at `bias` and four u16 at `m`
        // (checked above, or the local `m4` with a step of 0), and writes four i32 to `out` (a quad of `out`); LDRD
        // and LDR read at word-aligned addresses (the caller's contract). It uses every register an operand may use
        // (declared clobbered) and r6 and r7, which Rust keeps from operands (LLVM's base pointer and the frame
        // pointer): it saves them on the stack and restores them at the end, and nothing in the block reads them as
        // such. The job record's address stays on the stack for the
        // whole loop and is popped.
        unsafe {
            core::arch::asm!(
                "push {{r6, r7}}",
                "push {{r0}}",
                "6:",
                "ldr r0, [sp]",
                "ldm r0, {{r1, r2, r3, r4, r5}}",
                // The next quad's weights, and this quad's second row pair.
                "add r5, r1, r5",
                "str r5, [r0]",
                "add r4, r1, r4",
                quad_i8_mac!(
                    "r5", "r6", "r8", "r9", "r10", "r11", "r12", "lr", "r0", "r1", "r4", "r2", "r3", "r7"
                ),
                "ldr r0, [sp]",
                // A one-hot column's terms, waiting in `out`.
                "ldr r1, [r0, #48]",
                "cbz r1, 7f",
                "ldr r12, [r0, #32]",
                "ldm r12, {{r1, r2, r3, r4}}",
                "add r5, r1",
                "add r6, r2",
                "add r9, r3",
                "add r10, r4",
                "7:",
                // z = b 2^bs + rs(A (m 2^sh), 32), four rows.
                "ldrd r1, r2, [r0, #20]",
                "ldrd r3, r4, [r0, #40]",
                "ldrsh r8, [r1]",
                "lsl r8, r8, r4",
                "ldrh r11, [r2]",
                "lsl r11, r11, r3",
                "smmlar r5, r5, r11, r8",
                "ldrsh r8, [r1, #2]",
                "lsl r8, r8, r4",
                "ldrh r11, [r2, #2]",
                "lsl r11, r11, r3",
                "smmlar r6, r6, r11, r8",
                "ldrsh r8, [r1, #4]",
                "lsl r8, r8, r4",
                "ldrh r11, [r2, #4]",
                "lsl r11, r11, r3",
                "smmlar r9, r9, r11, r8",
                "ldrsh r8, [r1, #6]",
                "lsl r8, r8, r4",
                "ldrh r11, [r2, #6]",
                "lsl r11, r11, r3",
                "smmlar r10, r10, r11, r8",
                "ldrd r12, lr, [r0, #32]",
                "stm r12!, {{r5, r6, r9, r10}}",
                "str r12, [r0, #32]",
                "ldr r11, [r0, #28]",
                "adds r1, #8",
                "add r2, r11",
                "strd r1, r2, [r0, #20]",
                "cmp r12, lr",
                "bne 6b",
                "pop {{r0}}",
                "pop {{r6, r7}}",
                inout("r0") &mut job => _,
                out("r1") _,
                out("r2") _,
                out("r3") _,
                out("r4") _,
                out("r5") _,
                out("r8") _,
                out("r9") _,
                out("r10") _,
                out("r11") _,
                out("r12") _,
                out("lr") _,
            );
        }
    }

    /// One pass of [`fill_z_i16`] over the input: two rows (`r1` and `r4`) against the input `r2`, `r3` words, in
    /// blocks of four, two and one, into the 64-bit sums `r5:r6` and `r8:r9`.
    #[rustfmt::skip]
    macro_rules! i16_pass {
        () => {
            concat!(
                "movs r5, #0\n",
                "movs r6, #0\n",
                "movs r8, #0\n",
                "movs r9, #0\n",
                "subs r3, #4\n",
                "blt 3f\n",
                "2:\n",
                i16_two_words!(),
                i16_two_words!(),
                "subs r3, #4\n",
                "bge 2b\n",
                "3:\n",
                "tst r3, #2\n",
                "beq 4f\n",
                i16_two_words!(),
                "4:\n",
                "tst r3, #1\n",
                "beq 5f\n",
                "ldr r10, [r2]\n",
                "ldr r12, [r1]\n",
                "smlald r5, r6, r12, r10\n",
                "ldr r12, [r4]\n",
                "smlald r8, r9, r12, r10\n",
                "5:\n",
            )
        };
    }

    /// Two words of the input against both rows of `i16_pass!`, every pointer advanced.
    #[rustfmt::skip]
    macro_rules! i16_two_words {
        () => {
            concat!(
                "ldrd r10, r11, [r2], #8\n",
                "ldrd r12, lr, [r1], #8\n",
                "smlald r5, r6, r12, r10\n",
                "smlald r5, r6, lr, r11\n",
                "ldrd r12, lr, [r4], #8\n",
                "smlald r8, r9, r12, r10\n",
                "smlald r8, r9, lr, r11\n",
            )
        };
    }

    /// The requantization of `i16_pass!`'s two rows into `out`: the layer's constants and the quad's bias and
    /// mantissa pointers from the record, then for each row its one-hot term when there is one, and
    /// `sat32(b 2^bs + rs(A (m 2^sh), 32))` for `A` in 64 bits (`A_hi M` + the rounded high word of `A_lo M`).
    /// `h0`, `w0` (`h1`, `w1`): the first (second) row's offset in the i16 bias and mantissa arrays and in `out`.
    #[rustfmt::skip]
    macro_rules! i16_requant_pair {
        ($h0:literal, $w0:literal, $h1:literal, $w1:literal) => {
            concat!(
                "ldr r0, [sp]\n",
                "ldrd r1, r2, [r0, #20]\n",
                "ldrd r3, r4, [r0, #40]\n",
                "ldr r12, [r0, #32]\n",
                "ldr r0, [r0, #48]\n",
                i16_requant_row!("r5", "r6", $h0, $w0),
                i16_requant_row!("r8", "r9", $h1, $w1),
            )
        };
    }

    /// One row of `i16_requant_pair!`: the sum `lo:hi`, the row's bias and mantissa at byte `h`, its output at `w`.
    #[rustfmt::skip]
    macro_rules! i16_requant_row {
        ($lo:literal, $hi:literal, $h:literal, $w:literal) => {
            concat!(
                "cbz r0, 8f\n",
                "ldr r10, [r12, #", $w, "]\n",
                "adds ", $lo, ", ", $lo, ", r10\n",
                "adc ", $hi, ", ", $hi, ", r10, asr #31\n",
                "8:\n",
                "ldrh r10, [r2, #", $h, "]\n",
                "lsl r10, r10, r3\n",
                "umull r11, r7, ", $lo, ", r10\n",
                "adds r11, r11, #0x80000000\n",
                "adc r7, r7, #0\n",
                "movs r11, #0\n",
                "smlal r7, r11, ", $hi, ", r10\n",
                "ldrsh r10, [r1, #", $h, "]\n",
                "lsl r10, r10, r4\n",
                "adds r7, r7, r10\n",
                "adc r11, r11, r10, asr #31\n",
                "cmp r11, r7, asr #31\n",
                "ittt ne\n",
                "asrne r7, r11, #31\n",
                "eorne r7, r7, #0x80000000\n",
                "mvnne r7, r7\n",
                "str r7, [r12, #", $w, "]\n",
            )
        };
    }

    /// The requantized sums of quads `q0..q0 + out.len()` of an int16 layer on the M4 into `out` (with a one-hot
    /// column, `out` holds its terms on entry), in one assembly loop over the [`Fill`] record: per quad two passes of
    /// SMLALD over the input (rows 0 and 1, then 2 and 3: eight 64-bit sums need more registers than there are), each
    /// followed by the two rows' requantization in 64 bits with saturation.
    ///
    /// # Safety
    /// `q` is on the Dsp16 path (word-aligned weights and input, even segment offsets).
    pub(super) unsafe fn fill_z_i16(q: &super::Quads<'_, '_>, q0: usize, out: &mut [[i32; 4]]) {
        let Some(mut job) = Fill::new(q, q0, out) else { return };
        let m4 = [q.m_layer.unwrap_or(0) as u16; 4];
        if q.m_layer.is_some() {
            job.m = m4.as_ptr().cast();
        }
        // SAFETY: the loop runs once per quad of `out` (it stops when `out` reaches its end; `out` is not empty).
        // Per quad it reads `words` words at each of the four rows `pa + i unit` (inside the quad's weights, checked
        // by Fill::new: lo + 2 words = hi <= unit), `words` words of the input twice, four i16 at `bias` and four u16
        // at `m` (checked by Fill::new, or the local `m4` with a step of 0), with a one-hot column the quad's four
        // i32 in `out`, and writes four i32 to `out`; LDRD and LDR read at word-aligned addresses (the caller's
        // contract). It uses every register an operand may use (declared clobbered), r6 and r7, which it saves on
        // the stack and restores, and two words of stack (the record's address and the quad's first row), popped at
        // the end.
        unsafe {
            core::arch::asm!(
                "push {{r6, r7}}",
                "push {{r0, r1}}",
                "6:",
                // Rows 0 and 1 of the quad.
                "ldr r0, [sp]",
                "ldm r0, {{r1, r2, r3, r4, r5}}",
                "add r5, r1, r5",
                "str r5, [r0]",
                "str r1, [sp, #4]",
                "add r4, r1, r4",
                i16_pass!(),
                i16_requant_pair!("0", "0", "2", "4"),
                // Rows 2 and 3.
                "ldr r0, [sp]",
                "ldr r1, [sp, #4]",
                "ldrd r2, r3, [r0, #4]",
                "ldr r4, [r0, #12]",
                "add r1, r1, r4, lsl #1",
                "add r4, r1, r4",
                i16_pass!(),
                i16_requant_pair!("4", "8", "6", "12"),
                "ldr r0, [sp]",
                "ldrd r1, r2, [r0, #20]",
                "ldr r11, [r0, #28]",
                "adds r1, #8",
                "add r2, r11",
                "strd r1, r2, [r0, #20]",
                "ldrd r12, lr, [r0, #32]",
                "adds r12, #16",
                "str r12, [r0, #32]",
                "cmp r12, lr",
                "bne 6b",
                "add sp, #8",
                "pop {{r6, r7}}",
                inout("r0") &mut job => _,
                out("r1") _,
                out("r2") _,
                out("r3") _,
                out("r4") _,
                out("r5") _,
                out("r8") _,
                out("r9") _,
                out("r10") _,
                out("r11") _,
                out("r12") _,
                out("lr") _,
            );
        }
    }
}
