//! The arithmetic kernels, each with one documented order of floating-point operations.
//!
//! The cross-target guarantee rests on this module: every target evaluates exactly these operations in exactly this
//! order, with IEEE-754 binary32 round-to-nearest-even and no fused multiply-add (Rust never contracts `a * b + c`).
//! Transcendentals are the crate's own ([`exp`], the gate functions' cubic pieces) or `libm`'s (`logf`), never
//! `std`'s or the platform's C library's.

/// Number of interleaved partial sums in [`dot`].
///
/// Four independent accumulators fill one x86-64 SSE2 vector register and give the Cortex-M4F independent chains to
/// hide FPU latency; [`matvec`] runs four rows at once, so sixteen chains are in flight. The order below is the same
/// whatever a target vectorises.
pub const DOT_LANES: usize = 4;

/// Dot product in the crate's fixed summation order.
///
/// With `acc[l]` starting at `+0.0`, element `i` (in increasing `i`) is added to `acc[i % 4]` as
/// `acc[l] = acc[l] + a[i] * b[i]` (product rounded, then sum rounded). The result is
/// `(acc[0] + acc[1]) + (acc[2] + acc[3])`.
/// Only the first `min(a.len(), b.len())` elements take part.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (a.get(..n).unwrap_or(a), b.get(..n).unwrap_or(b));
    let ((ca, ta), (cb, tb)) = (a.as_chunks::<DOT_LANES>(), b.as_chunks::<DOT_LANES>());
    let mut acc = [0.0f32; DOT_LANES];
    for (w, x) in ca.iter().zip(cb) {
        mac(&mut acc, w, x);
    }
    tail(&mut acc, ta, tb);
    reduce(acc)
}

/// `out[r] = dot(w[r], x)` for the rows of the row-major `w` (`cols` columns, `out.len()` rows), each row in exactly
/// [`dot`]'s order. Rows go four at a time so that each chunk of `x` is loaded once for four rows; the last one to
/// three rows go as a block of four with the last row repeated.
#[inline]
pub fn matvec(w: &[f32], cols: usize, x: &[f32], out: &mut [f32]) {
    matvec_impl(w, cols, x, out, false);
}

/// `out[r] = out[r] + dot(w[r], x)`: [`matvec`] added onto what `out` holds (one rounding per row), so a second
/// product needs no second buffer.
#[inline]
pub fn matvec_add(w: &[f32], cols: usize, x: &[f32], out: &mut [f32]) {
    matvec_impl(w, cols, x, out, true);
}

#[inline(always)]
fn put(o: &mut f32, v: f32, add: bool) {
    *o = if add { *o + v } else { v };
}

/// One chunk of a row: `acc[l] = acc[l] + w[l] * x[l]`.
#[inline(always)]
fn mac(acc: &mut [f32; DOT_LANES], w: &[f32; DOT_LANES], x: &[f32; DOT_LANES]) {
    for ((s, w), x) in acc.iter_mut().zip(w).zip(x) {
        *s += w * x;
    }
}

/// The elements after the last whole chunk, added to lanes `0..` in order (the end of [`dot`]'s order).
#[inline(always)]
fn tail(acc: &mut [f32; DOT_LANES], w: &[f32], x: &[f32]) {
    for ((s, w), x) in acc.iter_mut().zip(w).zip(x) {
        *s += w * x;
    }
}

/// The first four rows of `cols` columns in `block` (shorter, down to empty, where `block` ends first): the block of
/// the four-row kernels (x86-64 takes eight rows at a time).
#[cfg(not(any(target_arch = "x86_64", all(target_arch = "arm", target_abi = "eabihf"))))]
#[inline(always)]
fn rows4(block: &[f32], cols: usize) -> [&[f32]; 4] {
    let (r0, rest) = block.split_at(cols.min(block.len()));
    let (r1, rest) = rest.split_at(cols.min(rest.len()));
    let (r2, r3) = rest.split_at(cols.min(rest.len()));
    [r0, r1, r2, r3]
}

// One copy on the Cortex-M4F, `add` a run-time flag (the block loop is in the assembly kernel, so a call costs
// little next to it, and the two products of every matrix share 1.7 KB of flash); inlined elsewhere, where `add`
// folds to a constant (on RV32 a call of its own raised the peak stack of a
// prediction from 2 016 to 2 096 bytes).
#[cfg_attr(all(target_arch = "arm", target_abi = "eabihf"), inline(never))]
#[cfg_attr(not(all(target_arch = "arm", target_abi = "eabihf")), inline(always))]
fn matvec_impl(w: &[f32], cols: usize, x: &[f32], out: &mut [f32], add: bool) {
    let cols = cols.max(1);
    if x.len() < cols {
        // A short input reads as zero-padded: dot over the common prefix, row by row.
        for (o, row) in out.iter_mut().zip(w.chunks(cols)) {
            put(o, dot_rows_fn(row, x), add);
        }
        return;
    }
    let x = x.get(..cols).unwrap_or(x);
    let done = kernel::matvec_blocks(w, cols, x, out, add);
    let w = w.get(done * cols..).unwrap_or(&[]);
    let out = out.get_mut(done..).unwrap_or(&mut []);
    // The rows after the last whole block: groups of four, the last one padded by repeating its last row (the extra
    // results are dropped). A row that `w` does not hold reads as empty, and the kernel gives zeros for its group.
    for (g, group) in out.chunks_mut(4).enumerate() {
        let row = |k: usize| w.get((4 * g + k) * cols..(4 * g + k + 1) * cols).unwrap_or(&[]);
        let last = group.len().saturating_sub(1);
        let rows = [row(0), row(1.min(last)), row(2.min(last)), row(last)];
        // On ARM hard-float targets row by row through one out-of-line `dot` (the block kernel's operations, so the
        // same bits; these tails are off the predictor's paths and do not need assembly), a group with a row shorter
        // than `x` giving zeros as `dot4` does on the other targets.
        #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
        let v = {
            let mut v = [0.0f32; 4];
            if rows.iter().all(|r| r.len() >= x.len()) {
                for (vi, r) in v.iter_mut().zip(rows) {
                    *vi = dot_rows_fn(r, x);
                }
            }
            v
        };
        #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
        let v = kernel::dot4(rows, x);
        for (o, v) in group.iter_mut().zip(v) {
            put(o, v, add);
        }
    }
}

/// [`dot`] where it is matvec's fallback (short inputs and, on ARM, the tail rows): on ARM hard-float targets one
/// small VFP loop with the same operations.
#[inline]
fn dot_rows_fn(a: &[f32], b: &[f32]) -> f32 {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    return kernel::dot(a, b);
    #[allow(unreachable_code)]
    dot(a, b)
}

/// A dense layer's rows by a target's kernel, where it has one: `out[r] = dot(w[r], x) + b[r]` (then
/// [`crate::model::Activation::apply`]'s ReLU when `relu`) in [`dot`]'s order over `cols` elements, for the rows in
/// whole blocks of four. Returns the number of rows done (0 where there is no kernel, or `x` is shorter than `cols`):
/// the caller computes the rest with [`matvec`], the same operations.
#[inline]
pub(crate) fn dense_kernel(w: &[f32], b: &[f32], x: &[f32], cols: usize, relu: bool, out: &mut [f32]) -> usize {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        x.get(..cols).map_or(0, |x| kernel::matvec_bias(w, x, b, relu, out))
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (w, b, x, cols, relu, out);
        0
    }
}

/// [`crate::lstm::recurrent`] by the target's kernel: `r[row] = dot(w_hh[row], h) + bias[row]` for every row of
/// `r`, each product in [`dot`]'s order. False, with nothing written, where there is no kernel or a length does not
/// fit (the caller then computes the same with [`matvec`] and the bias).
#[inline]
pub(crate) fn recurrent_kernel(w_hh: &[f32], h: &[f32], bias: &[f32], r: &mut [f32]) -> bool {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        kernel::rows20_bias(w_hh, h, bias, r)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (w_hh, h, bias, r);
        false
    }
}

/// [`crate::lstm::step_shared`] by the target's kernel: the one-hot step with input `k` (rows of `w_ih` of `cols`
/// elements) from the recurrent product with the bias `r` and the cell `c_in` (`c` itself when `None`), into the
/// units of `h` and `c` (the same length); an index beyond the matrix reads as a zero column. False, with nothing
/// written, where there is no kernel or a length does not fit.
#[inline]
pub(crate) fn lstm_child_kernel(
    r: &[f32],
    w_ih: &[f32],
    cols: usize,
    k: usize,
    c_in: Option<&[f32]>,
    h: &mut [f32],
    c: &mut [f32],
) -> bool {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        kernel::child(r, w_ih, cols, k, c_in, h, c)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (r, w_ih, cols, k, c_in, h, c);
        false
    }
}

/// An LSTM's gate pre-activations by a target's kernel, where it has one: `z[r] = (dot(w_hh[r], h) +
/// dot(w_ih[r], x)) + bias[r]` for every row of `z`, each product in [`dot`]'s order over `h.len()` and `cols`
/// elements. On ARM hard-float targets one assembly kernel computes both products and the bias block by block (the
/// same operations as [`matvec`], [`matvec_add`] and the bias in turn, so the same bits). Returns false, with `z`
/// untouched, where there is no kernel or its conditions do not hold (`z.len()` a multiple of four, `x` at least
/// `cols` long): the caller then computes the same values with [`matvec`] and [`matvec_add`].
#[inline]
pub(crate) fn lstm_gates_kernel(
    w_hh: &[f32],
    h: &[f32],
    w_ih: &[f32],
    cols: usize,
    x: &[f32],
    bias: &[f32],
    z: &mut [f32],
) -> bool {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        x.get(..cols).is_some_and(|x| kernel::gates(w_hh, h, w_ih, x, bias, z))
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (w_hh, h, w_ih, cols, x, bias, z);
        false
    }
}

/// Four rows' dot products with `x`, each in exactly [`dot`]'s order over `x.len()` elements; all four are zero
/// when a row is shorter than `x` (callers pass rows of `x`'s length). Every implementation computes exactly these
/// operations, so the choice of implementation never changes a bit.
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
mod kernel {
    use super::{DOT_LANES, mac, tail};

    type Chunk = [f32; DOT_LANES];

    /// Rows per block of [`dot_block`]: on x86-64 eight accumulator vectors and the input chunk fill ten of its sixteen
    /// vector registers; elsewhere (RV32, with no vector unit) four, which keeps the stack of a decoder step within the
    /// controller's budget (eight took the RV32 image's peak stack from 1 920 to 2 592 bytes).
    #[cfg(target_arch = "x86_64")]
    pub(super) const BLOCK: usize = 8;
    /// Rows per block of [`dot_block`] (see the x86-64 definition).
    #[cfg(not(target_arch = "x86_64"))]
    pub(super) const BLOCK: usize = 4;

    /// The dot products with `x` of the four rows of `x.len()` columns that `block` holds, by [`dot4`].
    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    pub(super) fn dot_block(block: &[f32], x: &[f32]) -> [f32; 4] {
        dot4(super::rows4(block, x.len()), x)
    }

    /// `out[r] = dot(w[r], x)` (or `out[r] + dot(w[r], x)` when `add`) for the rows in whole blocks of [`BLOCK`]
    /// (`cols = x.len()` columns); returns the number of rows done (the caller does the rest).
    #[inline(always)]
    pub(super) fn matvec_blocks(w: &[f32], cols: usize, x: &[f32], out: &mut [f32], add: bool) -> usize {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        return super::avx::matvec_blocks(w, cols, x, out, add);
        #[allow(unreachable_code)]
        let mut done = 0;
        for (block, o) in w.chunks_exact((BLOCK * cols).max(1)).zip(out.chunks_exact_mut(BLOCK)) {
            for (o, v) in o.iter_mut().zip(dot_block(block, x)) {
                super::put(o, v, add);
            }
            done += BLOCK;
        }
        done
    }

    /// The dot products with `x` of the eight rows of `x.len()` columns that `block` holds, as [`dot4`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(super) fn dot_block(block: &[f32], x: &[f32]) -> [f32; 8] {
        let len = x.len();
        let mut rows = block.chunks_exact(len.max(1));
        let rows: [&[f32]; 8] = core::array::from_fn(|_| rows.next().unwrap_or(&[]));
        if rows.iter().any(|r| r.len() < len) {
            return [0.0; 8];
        }
        let (xc, xt) = x.as_chunks::<DOT_LANES>();
        let parts = rows.map(|r| r.get(..len).unwrap_or(&[]).as_chunks::<DOT_LANES>());
        let mut acc = chunks8(parts.map(|(c, _)| c), xc);
        for (a, (_, t)) in acc.iter_mut().zip(parts) {
            tail(a, t, xt);
        }
        acc.map(super::reduce)
    }

    /// The lanes of eight rows over the whole chunks (not inlined, as [`chunks4`]).
    #[cfg(target_arch = "x86_64")]
    #[inline(never)]
    fn chunks8(rows: [&[Chunk]; 8], x: &[Chunk]) -> [Chunk; 8] {
        let [r0, r1, r2, r3, r4, r5, r6, r7] = rows;
        let mut acc = [[0.0f32; DOT_LANES]; 8];
        let it = x.iter().zip(r0).zip(r1).zip(r2).zip(r3).zip(r4).zip(r5).zip(r6).zip(r7);
        for ((((((((x, w0), w1), w2), w3), w4), w5), w6), w7) in it {
            let [a0, a1, a2, a3, a4, a5, a6, a7] = &mut acc;
            mac(a0, w0, x);
            mac(a1, w1, x);
            mac(a2, w2, x);
            mac(a3, w3, x);
            mac(a4, w4, x);
            mac(a5, w5, x);
            mac(a6, w6, x);
            mac(a7, w7, x);
        }
        acc
    }

    #[inline(always)]
    pub(super) fn dot4(rows: [&[f32]; 4], x: &[f32]) -> [f32; 4] {
        let len = x.len();
        let [r0, r1, r2, r3] = rows;
        let (Some(r0), Some(r1), Some(r2), Some(r3)) = (r0.get(..len), r1.get(..len), r2.get(..len), r3.get(..len))
        else {
            return [0.0; 4];
        };
        let (xc, xt) = x.as_chunks::<DOT_LANES>();
        let ((c0, t0), (c1, t1), (c2, t2), (c3, t3)) = (r0.as_chunks(), r1.as_chunks(), r2.as_chunks(), r3.as_chunks());
        let mut acc = chunks4([c0, c1, c2, c3], xc);
        for (a, t) in acc.iter_mut().zip([t0, t1, t2, t3]) {
            tail(a, t, xt);
        }
        // `reduce` of each row, written across the rows so that a vector unit adds the four rows at once.
        let [a, b, c, d] = acc;
        let lo = [a[0] + a[1], b[0] + b[1], c[0] + c[1], d[0] + d[1]];
        let hi = [a[2] + a[3], b[2] + b[3], c[2] + c[3], d[2] + d[3]];
        [lo[0] + hi[0], lo[1] + hi[1], lo[2] + hi[2], lo[3] + hi[3]]
    }

    /// The lanes of four rows over the whole chunks.
    ///
    /// Not inlined: on its own, x86-64 compiles it to one vector multiply and one vector add per row and chunk (the
    /// accumulators in four registers); inlined with the tail and the lane sums, the vectoriser transposed the loop
    /// across rows into shuffles and ran at a third of the speed.
    #[inline(never)]
    fn chunks4(rows: [&[Chunk]; 4], x: &[Chunk]) -> [Chunk; 4] {
        let [r0, r1, r2, r3] = rows;
        let mut acc = [[0.0f32; DOT_LANES]; 4];
        for ((((x, w0), w1), w2), w3) in x.iter().zip(r0).zip(r1).zip(r2).zip(r3) {
            let [a0, a1, a2, a3] = &mut acc;
            mac(a0, w0, x);
            mac(a1, w1, x);
            mac(a2, w2, x);
            mac(a3, w3, x);
        }
        acc
    }
}

/// `out[r] = dot(w[r], x) + b[r]` for every row of `out` (a multiple of eight) from the column-major `wt` (column
/// `j` at `j * out.len()`): on x86-64 with AVX2, the rows across vector lanes, in [`dot`]'s order for every row, so
/// the same bits as [`matvec`] and the bias on the row-major matrix (nothing is written when a length does not fit).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline]
pub(crate) fn matvec_columns(wt: &[f32], x: &[f32], b: &[f32], out: &mut [f32]) {
    avx::matvec_columns(wt, x, b, out);
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[path = "math_avx.rs"]
#[allow(unsafe_code)] // AVX2 intrinsics: the measured reason is in the module's documentation.
mod avx;

#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[path = "math_vfp.rs"]
#[allow(unsafe_code)] // VFP assembly: the measured reason is in the module's documentation.
mod kernel;

#[inline(always)]
fn reduce(acc: [f32; DOT_LANES]) -> f32 {
    let [a0, a1, a2, a3] = acc;
    (a0 + a1) + (a2 + a3)
}

/// Natural exponential in f32 from `+ - *` and bit operations only, so every target computes the same bits and
/// x86-64 vectorises it over a slice of gates.
///
/// `x` is clamped to [`EXP_MIN_ARG`, `EXP_MAX_ARG`] (the result stays a normal, finite f32), split as
/// `x = n ln 2 + r` with `n = round(x log2 e)` (round-half-even by the 1.5 * 2^23 shift) and
/// `r = (x - n * LN2_HI) - n * LN2_LO` (Cody-Waite: `n * LN2_HI` is exact), `e^r` is the degree-6 Taylor polynomial
/// in Horner form, and the result is `p * 2^n` with `2^n` built in the exponent bits.
///
/// Maximum error against `libm::expf` over [`EXP_MIN_ARG`, `EXP_MAX_ARG`]: [`EXP_MAX_ULP`] units in the last place
/// (checked by a sweep of every 64th f32 in that range in the tests).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let [lo, hi, log2e, shift, ln2_hi, ln2_lo, c720, c120, c24, c6, half, one] = EXP_CONSTANTS;
    let x = x.clamp(lo, hi);
    let t = x * log2e + shift;
    let n = t - shift;
    let r = (x - n * ln2_hi) - n * ln2_lo;
    let p = one + r * (one + r * (half + r * (c6 + r * (c24 + r * (c120 + r * c720)))));
    // n is an integer in [-126, 127], held in the low mantissa bits of t = 1.5 * 2^23 + n: the difference of the bit
    // patterns is n itself (an integer operation, where a float-to-int conversion would not vectorise), and the
    // biased exponent n + 127 is in [1, 254].
    let n_int = t.to_bits().wrapping_sub(shift.to_bits()) as i32;
    let scale = f32::from_bits((n_int.wrapping_add(127) as u32) << 23);
    p * scale
}

/// [`exp`]'s constants, in the order its assembly twin on ARM hard-float targets reads them: the clamp's ends,
/// log2 e, 1.5 * 2^23 (adding and subtracting it rounds to an integer), ln 2 split so that `n * LN2_HI` is exact for
/// |n| < 2^9, and the Taylor coefficients 1/720, 1/120, 1/24, 1/6, 1/2, 1.
pub(crate) const EXP_CONSTANTS: [f32; 12] = [
    EXP_MIN_ARG,
    EXP_MAX_ARG,
    core::f32::consts::LOG2_E,
    12_582_912.0,
    0.693_359_4,
    -2.121_944_4e-4,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
];

/// Smallest argument [`exp`] distinguishes (its result there is about 1.6e-38, the smallest normal range).
pub const EXP_MIN_ARG: f32 = -87.0;
/// Largest argument [`exp`] distinguishes (about 1.65e38).
pub const EXP_MAX_ARG: f32 = 88.0;
/// Bound on the error of [`exp`] against `libm::expf` inside its argument range, in units in the last place.
pub const EXP_MAX_ULP: u32 = 3;

/// Logistic sigmoid by piecewise cubics: `y = 8 x` (exact), `i = round(y)` (half to even, by adding and subtracting
/// 1.5 * 2^23 as in [`exp`]), `f = y - i` (exact, in `[-1/2, 1/2]`), and the cubic of `i` (clamped to
/// `-128..=127`) in Horner form `c0 + f (c1 + f (c2 + f c3))`.
///
/// The pieces ([`SIGMOID_CUBICS`]) interpolate the logistic function at the four Chebyshev points of each interval
/// of width 1/8 centred on `i / 8`; at and below -15.9375 the result is 0, at and above 15.8125 it is 1. No exp, no
/// branch, no float-to-integer conversion (the index comes from the bits of `y + 1.5 * 2^23`, so x86-64 vectorises
/// it): about half the instructions of an exp-based sigmoid on the Cortex-M4F and a few float operations on
/// soft-float targets.
///
/// Maximum absolute error against `1 / (1 + libm::expf(-x))` over every finite f32: [`SIGMOID_MAX_ABS_ERROR`]
/// (swept in the tests). NaN gives NaN, and so does `|x| >= 2^125` (where `8 x` overflows: `inf - inf` in the
/// fraction); the callers report a non-finite state as arithmetic overflow.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    cubic_piece(x * 8.0, SIGMOID_CUBICS)
}

/// Bound on the absolute error of [`sigmoid`] against the `libm::expf` formula.
pub const SIGMOID_MAX_ABS_ERROR: f32 = 1.2e-7;

/// Hyperbolic tangent by piecewise cubics as [`sigmoid`], with `y = 16 x` and pieces of its own ([`TANH_CUBICS`],
/// intervals of width 1/16): no exp, no branch; -1 below -7.90625 and 1 above 7.90625 (`|16 x| > 126.5`), and odd
/// exactly: `tanh(-x) = -tanh(x)` bit for bit (but for the sign of a zero result). (Its own table,
/// rather than `2 sigmoid(2x) - 1` through the sigmoid's, saves that final addition and subtraction: two instructions
/// per element on the Cortex-M4F, where the LSTM steps evaluate 40 tanh per step at H = 20, for 4 KiB of flash.)
///
/// Maximum absolute error against `libm::tanhf` over all finite f32 inputs: [`TANH_MAX_ABS_ERROR`] (checked by a
/// sweep in the tests). NaN and `|x| >= 2^124` give NaN, as for [`sigmoid`].
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    cubic_piece(x * 16.0, TANH_CUBICS)
}

/// Bound on `|tanh(x) - libm::tanhf(x)|` over every finite f32.
pub const TANH_MAX_ABS_ERROR: f32 = 3.0e-7;

/// The function of `table` at its piece of `y` (see [`sigmoid`]).
#[inline(always)]
fn cubic_piece(y: f32, table: &[[f32; 4]; 256]) -> f32 {
    const SHIFT: f32 = 12_582_912.0; // 1.5 * 2^23
    let t = y + SHIFT;
    // For |y| < 2^22, t holds round(y) in its low mantissa bits and the difference of the bit patterns is round(y);
    // beyond, the (saturating) difference is far below -128 (t below 2^23, or negative: a negative i32) or above 127
    // (the clamp's ends are the flat pieces, whose zero coefficients make the fraction, then finite, irrelevant).
    let i = (t.to_bits() as i32).saturating_sub(SHIFT.to_bits() as i32);
    let f = y - (t - SHIFT);
    // The clamp keeps the index in the table: the fallback is never taken and the compiler emits no check.
    let k = (i.clamp(-128, 127) + 128) as usize;
    let [c0, c1, c2, c3] = table.get(k).copied().unwrap_or([0.0; 4]);
    c0 + f * (c1 + f * (c2 + f * c3))
}

/// The cubic pieces of the logistic function `s(x) = 1 / (1 + e^-x)`, entry `i + 128` for `i = round(8 x)`:
/// coefficients `[c0, c1, c2, c3]` of the polynomial in `f = 8 x - i`. The entry of -128 (`x <= -15.9375`) is the
/// constant 0, that of 127 (`x >= 15.8125`) the constant 1; the others interpolate `s` at the four Chebyshev points
/// of `f` in `[-1/2, 1/2]`, computed in f64 at compile time (the same table on every target) and rounded to f32.
/// 4 KiB of flash.
pub static SIGMOID_CUBICS: &[[f32; 4]; 256] = &GATE_CUBICS[0];

/// The cubic pieces of `tanh`, entry `i + 128` for `i = round(16 x)`, as [`SIGMOID_CUBICS`] (interpolating
/// `tanh((i + f) / 16) = 1 - 2 / (1 + e^((i + f) / 8))` at the same four points of `f`); the entry of -128 is the
/// constant -1, as is that of -127, and that of 127 the constant 1; the negative pieces mirror the positive ones.
/// 4 KiB of flash.
pub static TANH_CUBICS: &[[f32; 4]; 256] = &GATE_CUBICS[1];

/// The two tables in one array, [`SIGMOID_CUBICS`] then [`TANH_CUBICS`] (tanh's entry `k` is entry `256 + k` from
/// the sigmoid's start), so that a vector unit reads a mix of both with one base: the LSTM's gate functions in one
/// pass over the gate block.
// The indices are constants, evaluated at compile time: an index out of range would not compile.
#[allow(clippy::indexing_slicing)]
pub static GATE_CUBICS: [[[f32; 4]; 256]; 2] = [cubics(false), cubics(true)];

/// `e^x` in f64 for `|x| <= 20`, for the table: `(e^(x/64))^64` with the Taylor series of `e^(x/64)` to degree 16
/// (relative error below 1e-14).
const fn exp_f64(x: f64) -> f64 {
    let r = x / 64.0;
    let (mut term, mut sum, mut n) = (1.0f64, 1.0f64, 1);
    while n <= 16 {
        term = term * r / n as f64;
        sum += term;
        n += 1;
    }
    let mut k = 0;
    while k < 6 {
        sum *= sum;
        k += 1;
    }
    sum
}

// Evaluated at compile time only: an index out of range would be a compile error, never a panic at run time.
#[allow(clippy::indexing_slicing)]
const fn cubics(tanh: bool) -> [[f32; 4]; 256] {
    // cos(pi/8) and cos(3 pi/8): the Chebyshev points of [-1, 1] are +-C1, +-C3.
    const C1: f64 = 0.923_879_532_511_286_7;
    const C3: f64 = 0.382_683_432_365_089_8;
    let mut t = [[0.0f32; 4]; 256];
    t[255] = [1.0, 0.0, 0.0, 0.0];
    // tanh's table is odd to its ends: its pieces -128 and -127 are flat (-1) as 127 is (1).
    if tanh {
        t[0] = [-1.0, 0.0, 0.0, 0.0];
        t[1] = [-1.0, 0.0, 0.0, 0.0];
    }
    let mut i = if tanh { -126i32 } else { -127 };
    while i < 127 {
        // tanh is odd: a negative piece is its mirror's with the even coefficients negated, and the middle piece is
        // odd (c0 = c2 = 0), so tanh(-x) = -tanh(x) exactly and tanh(0) = 0 (computed, c0 would be rounding noise).
        let mirror = tanh && i < 0;
        let piece = if mirror { -i } else { i };
        let n = [0.5 * C1, 0.5 * C3, -0.5 * C3, -0.5 * C1];
        let mut v = [0.0f64; 4];
        let mut j = 0;
        while j < 4 {
            let u = (piece as f64 + n[j]) / 8.0;
            v[j] = if tanh { 1.0 - 2.0 / (1.0 + exp_f64(u)) } else { 1.0 / (1.0 + exp_f64(-u)) };
            j += 1;
        }
        // Newton's divided differences, then the Newton form expanded to monomials in f.
        let d01 = (v[1] - v[0]) / (n[1] - n[0]);
        let d12 = (v[2] - v[1]) / (n[2] - n[1]);
        let d23 = (v[3] - v[2]) / (n[3] - n[2]);
        let d012 = (d12 - d01) / (n[2] - n[0]);
        let d123 = (d23 - d12) / (n[3] - n[1]);
        let d0123 = (d123 - d012) / (n[3] - n[0]);
        let mut c = [d0123, 0.0, 0.0, 0.0];
        let adds = [d012, d01, v[0]];
        let roots = [n[2], n[1], n[0]];
        let mut s = 0;
        while s < 3 {
            // c = c * (f - roots[s]) + adds[s]
            let mut next = [0.0f64; 4];
            let mut j = 0;
            while j < 4 {
                let shifted = if j > 0 { c[j - 1] } else { 0.0 };
                next[j] = shifted - roots[s] * c[j];
                j += 1;
            }
            next[0] += adds[s];
            c = next;
            s += 1;
        }
        if tanh && i == 0 {
            (c[0], c[2]) = (0.0, 0.0);
        }
        if mirror {
            (c[0], c[2]) = (-c[0], -c[2]);
        }
        t[(i + 128) as usize] = [c[0] as f32, c[1] as f32, c[2] as f32, c[3] as f32];
        i += 1;
    }
    t
}

/// `v[i] = sigmoid(v[i])` for every element: [`sigmoid`] in one loop of its own, so the code exists once and a
/// vector unit runs several elements at a time. On ARM hard-float targets an assembly loop computes the same
/// operations (the same bits) in fewer instructions.
#[inline(never)]
pub fn sigmoid_in_place(v: &mut [f32]) {
    gate_in_place::<false>(v);
}

/// `v[i] = tanh(v[i])` for every element, as [`sigmoid_in_place`] does for [`sigmoid`].
#[inline(never)]
pub fn tanh_in_place(v: &mut [f32]) {
    gate_in_place::<true>(v);
}

/// The two gate loops: [`sigmoid`] over `v`, or [`tanh`] when `TANH`, by the target's kernel where it has one.
#[inline(always)]
fn gate_in_place<const TANH: bool>(v: &mut [f32]) {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    kernel::cubics::<TANH>(v);
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    avx::cubics::<TANH>(v);
    #[cfg(not(any(
        all(target_arch = "arm", target_abi = "eabihf"),
        all(target_arch = "x86_64", target_feature = "avx2")
    )))]
    for x in v.iter_mut() {
        *x = if TANH { tanh(*x) } else { sigmoid(*x) };
    }
}

/// An LSTM's gate functions in place over its pre-activations `z` (blocks i, f, g, o of `h` elements): tanh on the
/// g block, the sigmoid on the others, element by element the same values as [`sigmoid_in_place`] and
/// [`tanh_in_place`] block by block. On x86-64 with AVX2 one pass of eight elements at a time across the blocks
/// (each lane with its function's scale and table), so a block's length need not be a multiple of eight.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "avx2"), inline(never))]
#[cfg_attr(not(all(target_arch = "x86_64", target_feature = "avx2")), inline(always))]
pub fn gates_in_place(z: &mut [f32], h: usize) {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    avx::gates(z, h);
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        let (if_, rest) = z.split_at_mut((2 * h).min(z.len()));
        let (g_, o_) = rest.split_at_mut(h.min(rest.len()));
        sigmoid_in_place(if_);
        tanh_in_place(g_);
        sigmoid_in_place(o_);
    }
}

/// `v[i] = exp(v[i] - m)` for every element, as [`sigmoid_in_place`] does for [`sigmoid`] (on ARM hard-float
/// targets an assembly loop of the same operations: a fifth of the compiled loop's flash).
#[inline(never)]
pub fn exp_shifted_in_place(v: &mut [f32], m: f32) {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    kernel::exp_shifted(v, m);
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    for x in v.iter_mut() {
        *x = exp(*x - m);
    }
}

/// Whether every element is finite (neither infinite nor NaN), with one multiply-accumulate per element:
/// `x * 0.0` is `±0` for a finite `x` and NaN for an infinite or NaN one, and a NaN term makes the sum NaN.
/// On ARM hard-float targets an assembly loop does the same (1.75 instructions per element whatever the
/// optimisation level).
#[inline]
pub fn all_finite(v: &[f32]) -> bool {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    return kernel::all_finite(v);
    #[allow(unreachable_code)]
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

/// In-place log-softmax: `(z[i] - m) - ln(sum_j exp(z[j] - m))` with `m = max z` (the first of the largest by `>`,
/// NaN ignored), the crate's [`exp`], sums in index order, and `libm::logf`.
///
/// `m` is subtracted before `ln(sum)` (which lies in `[0, ln n]`): folded into one normaliser `m + ln(sum)`, it would
/// vanish into a large `m` (beyond 2^24 or so), and two tied maxima would each get log-probability 0, a probability
/// mass of 2.
///
/// Returns the log-normaliser `m + ln(sum)`. An empty slice is left as it is and gives `-inf`. At most
/// [`crate::capacity::MAX_VOCAB`] elements take part (the vocabulary's capacity); the rest are left as they are.
pub fn log_softmax(z: &mut [f32]) -> f32 {
    log_softmax_checked(z).0
}

/// The first of the largest elements of `z` by `>` (NaN never wins; `-inf` when none is larger): the same on every
/// target, where `f32::max` is a library call on the Cortex-M4F (fmaxf, about 25 instructions) and leaves the choice
/// between -0 and +0 open. [`log_softmax`]'s shift.
#[inline(always)]
pub(crate) fn largest(z: &[f32]) -> f32 {
    let mut m = f32::NEG_INFINITY;
    for &v in z {
        if v > m {
            m = v;
        }
    }
    m
}

/// [`log_softmax`], and whether every log-probability it wrote is finite (from its normalising loop).
fn log_softmax_checked(z: &mut [f32]) -> (f32, bool) {
    let n = z.len().min(crate::capacity::MAX_VOCAB);
    let z = z.get_mut(..n).unwrap_or(&mut []);
    let m = largest(z);
    // The exps' sum in index order: on ARM hard-float targets one assembly loop (the exps are not kept).
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    let sum = kernel::exp_sum(z, m);
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    let sum = {
        let mut e = [0.0f32; crate::capacity::MAX_VOCAB];
        let e = e.get_mut(..n).unwrap_or(&mut []);
        e.copy_from_slice(z);
        exp_shifted_in_place(e, m);
        let mut sum = 0.0f32;
        for &v in e.iter() {
            sum += v;
        }
        sum
    };
    normalise(z, m, sum)
}

/// The end of [`log_softmax`]: `z[i] = (z[i] - m) - ln(sum)` with `libm::logf`; returns `m + ln(sum)` and whether
/// every new `z[i]` is finite (by [`all_finite`]'s sum of `z[i] * 0`, in the same loop). Out of line: one copy of
/// `logf` for both of its callers.
#[inline(never)]
pub(crate) fn normalise(z: &mut [f32], m: f32, sum: f32) -> (f32, bool) {
    let log_sum = libm::logf(sum);
    let mut probe = 0.0f32;
    for v in z.iter_mut() {
        *v = (*v - m) - log_sum;
        probe += *v * 0.0;
    }
    (m + log_sum, probe == 0.0)
}

/// The log-probabilities of a dense layer's outputs: `out = log_softmax(dot(w[r], x) + b[r])` over the rows of `out`
/// (`cols` columns), exactly [`crate::lstm::dense`] (identity activation) and then [`log_softmax`], so the same bits;
/// with a temperature's reciprocal `inv_temperature` ([`crate::temperature`]), each logit is multiplied by it in
/// between. Returns the log-normaliser, or `None` when a log-probability is not finite (an overflow; the outputs are
/// written all the same). On ARM hard-float targets with twenty columns (the paper's hidden size: every
/// decoder step's projection) and no temperature, one assembly kernel computes the logits, their largest and the
/// exps' sum, with `x` in registers throughout (the dense layer's block kernel, its tail rows and the log-softmax's
/// loops took 1 430 instructions per step with 11 actions, this 800; measured with
/// `cargo run -p firmware-sim --release -- cost`).
pub fn dense_log_softmax(
    w: &[f32],
    b: &[f32],
    x: &[f32],
    cols: usize,
    inv_temperature: Option<f32>,
    out: &mut [f32],
) -> Option<f32> {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    if inv_temperature.is_none()
        && let Some((m, sum)) = kernel::head20(w, b, x, cols, out)
    {
        let (norm, finite) = normalise(out, m, sum);
        return finite.then_some(norm);
    }
    crate::lstm::dense(w, b, x, cols, crate::model::Activation::Identity, out);
    if let Some(inv) = inv_temperature {
        crate::temperature::scale_f32(out, inv);
    }
    let (norm, finite) = log_softmax_checked(out);
    finite.then_some(norm)
}

/// In-place softmax through [`log_softmax`]: `p[i] = exp(log_softmax(z)[i])`, so a probability and its reported
/// log-probability always agree. At most [`crate::capacity::MAX_VOCAB`] elements take part, as in [`log_softmax`].
pub fn softmax(z: &mut [f32]) {
    log_softmax(z);
    let n = z.len().min(crate::capacity::MAX_VOCAB);
    exp_shifted_in_place(z.get_mut(..n).unwrap_or(&mut []), 0.0);
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn dot_follows_the_documented_order() {
        // 11 elements: lanes 0..2 get three terms, lane 3 two.
        let a: [f32; 11] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0];
        let b: [f32; 11] = [0.5, -1.0, 0.25, 2.0, -0.5, 1.5, 3.0, -2.0, 1.0, 1.0, 1.0];
        // products 0.5 -2 0.75 8 -2.5 9 21 -16 9 10 11; lanes: 0: 0.5-2.5+9 = 7, 1: -2+9+10 = 17,
        // 2: 0.75+21+11 = 32.75, 3: 8-16 = -8; (7+17) + (32.75-8) = 48.75
        assert_eq!(dot(&a, &b), 48.75);
        let mut out = [0.0f32; 5];
        // matvec keeps the order: five rows (a block of four and one left over), each equal to dot bit for bit.
        let w: [f32; 55] = core::array::from_fn(|k| (k as f32 * 0.37).sin() * 1e3);
        matvec(&w, 11, &a, &mut out);
        for (r, o) in out.iter().enumerate() {
            assert_eq!(o.to_bits(), dot(&w[r * 11..(r + 1) * 11], &a).to_bits());
        }
        assert_eq!(dot(&[], &[]), 0.0);
    }

    /// Every target kernel (eight-row AVX blocks on x86-64, VFP blocks on the Cortex-M4F, the portable ones
    /// elsewhere) against [`dot`] row by row, for every shape up to 40 x 40 (tails, partial blocks), plain and added.
    #[test]
    fn matvec_kernels_equal_dot_for_every_shape() {
        let mut s = 7u32;
        let mut next = || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 4.0
        };
        let w: [f32; 1600] = core::array::from_fn(|_| next());
        let x: [f32; 40] = core::array::from_fn(|_| next());
        for rows in 1..=40 {
            for cols in 1..=40 {
                let (w, x) = (&w[..rows * cols], &x[..cols]);
                let mut out = [0.0f32; 40];
                matvec(w, cols, x, &mut out[..rows]);
                let mut added = [1.5f32; 40];
                matvec_add(w, cols, x, &mut added[..rows]);
                for r in 0..rows {
                    let d = dot(&w[r * cols..(r + 1) * cols], x);
                    assert_eq!(out[r].to_bits(), d.to_bits(), "{rows} x {cols}, row {r}");
                    assert_eq!(added[r].to_bits(), (1.5 + d).to_bits(), "{rows} x {cols}, row {r} (add)");
                }
            }
        }
    }

    /// The slice loops (vectorised or assembly) against the scalar functions, element by element, over a sweep and
    /// the special values, for lengths that leave every remainder.
    #[test]
    fn gate_loops_equal_the_scalar_functions() {
        let mut xs = [0.0f32; 1000];
        for (k, x) in xs.iter_mut().enumerate() {
            *x = (k as f32 - 500.0) * 0.037;
        }
        let special = [0.0, -0.0, 1e-40, -1e-40, 15.9, -15.9, 1e30, -1e30, 3e38, -3e38, f32::INFINITY, f32::NAN];
        xs[..special.len()].copy_from_slice(&special);
        for len in [1usize, 7, 8, 9, 17, 1000] {
            let (mut s, mut t) = (xs, xs);
            sigmoid_in_place(&mut s[..len]);
            tanh_in_place(&mut t[..len]);
            for k in 0..len {
                assert_eq!(s[k].to_bits(), sigmoid(xs[k]).to_bits(), "sigmoid({})", xs[k]);
                assert_eq!(t[k].to_bits(), tanh(xs[k]).to_bits(), "tanh({})", xs[k]);
            }
        }
    }

    /// The gate block's pass against the scalar functions (tanh on the third quarter, the sigmoid elsewhere), for
    /// every hidden size up to the capacity: blocks that do and do not end on a vector boundary.
    #[test]
    fn gate_block_equals_the_scalar_functions() {
        let special = [0.0, -0.0, 1e-40, -1e-40, 15.9, -15.9, 1e30, -1e30, 3e38, -3e38, f32::INFINITY, f32::NAN];
        for h in 1..=crate::capacity::MAX_HIDDEN {
            let z: [f32; 4 * crate::capacity::MAX_HIDDEN] = core::array::from_fn(|k| match k % 29 {
                j if j < special.len() => special[j],
                j => (j as f32 - 20.0) * (0.7 + k as f32 * 0.01),
            });
            let mut g = z;
            gates_in_place(&mut g[..4 * h], h);
            for k in 0..4 * h {
                let want = if (2 * h..3 * h).contains(&k) { tanh(z[k]) } else { sigmoid(z[k]) };
                assert_eq!(g[k].to_bits(), want.to_bits(), "h {h}, element {k} ({})", z[k]);
            }
            assert!(g[4 * h..].iter().zip(&z[4 * h..]).all(|(a, b)| a.to_bits() == b.to_bits()), "beyond, h {h}");
        }
    }

    #[test]
    fn dot_order_is_observable_and_kept() {
        // Terms chosen so that the naive left-to-right sum differs from the lane order.
        let big = 1.0e8f32;
        let a = [big, 1.0, -big, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let b = [1.0f32; 9];
        // Left-to-right: ((1e8 + 1) - 1e8) + 1 + 1 = 0 + 2 = 2 (1e8 + 1 rounds to 1e8).
        let naive: f32 = a.iter().zip(&b).fold(0.0, |s, (x, y)| s + x * y);
        assert_eq!(naive, 2.0);
        // Lanes: l0 = (1e8 + 0) + 1 = 1e8, l1 = 1, l2 = -1e8, l3 = 1 -> (1e8 + 1) + (-1e8 + 1) = 1e8 - 1e8 = 0.
        assert_eq!(dot(&a, &b), 0.0);
    }

    #[test]
    fn sigmoid_and_tanh_reference_values() {
        assert_eq!(sigmoid(0.0), 0.5);
        assert_eq!(sigmoid(-200.0), 0.0);
        assert_eq!(sigmoid(-16.0), 0.0);
        // Around -1.5 * 2^23, where y + 1.5 * 2^23 changes sign.
        assert_eq!(sigmoid(-12_582_913.0 / 8.0), 0.0);
        assert_eq!(sigmoid(-1e30), 0.0);
        assert_eq!(sigmoid(200.0), 1.0);
        assert_eq!(tanh(-9.0), -1.0);
        assert_eq!(tanh(1e30), 1.0);
        assert!(sigmoid(f32::NAN).is_nan() && tanh(f32::INFINITY).is_nan());
        assert!((sigmoid(1.0) as f64 - 1.0 / (1.0 + (-1.0f64).exp())).abs() < 1e-7);
        assert_eq!(tanh(0.0), 0.0);
        assert!((tanh(0.5) as f64 - 0.5f64.tanh()).abs() < 1e-7);
    }

    /// Every 257th f32 bit pattern (all signs and exponents, about 16.7 million inputs) and every f32 in [-1, 1]
    /// with a 12-bit stride of the mantissa: the bound holds and the result is within [-1, 1].
    #[test]
    fn exp_and_sigmoid_error_bounds_hold() {
        let ulps = |a: f32, b: f32| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32;
        let (lo, hi) = (EXP_MIN_ARG.to_bits(), EXP_MAX_ARG.to_bits());
        let mut worst = 0u32;
        // Positive arguments up to EXP_MAX_ARG, negative ones down to EXP_MIN_ARG (sign bit set: larger bits).
        for bits in (0..=hi).step_by(64).chain((0x8000_0000u32..=lo).step_by(64)) {
            let x = f32::from_bits(bits);
            worst = worst.max(ulps(exp(x), libm::expf(x)));
        }
        assert!(worst <= EXP_MAX_ULP, "exp: {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(1000.0), exp(EXP_MAX_ARG));
        assert!(exp(-1000.0) > 0.0 && exp(-1000.0).is_normal());
        let mut worst = 0.0f32;
        let mut check = |x: f32| {
            if x.is_nan() || x.abs() >= 2f32.powi(125) {
                assert!(sigmoid(x).is_nan(), "sigmoid({x})");
            } else if x.is_finite() {
                let ours = sigmoid(x);
                assert!((0.0..=1.0).contains(&ours), "sigmoid({x}) = {ours}");
                worst = worst.max((ours - 1.0 / (1.0 + libm::expf(-x))).abs());
            }
        };
        for bits in (0..=u32::MAX).step_by(257) {
            check(f32::from_bits(bits));
        }
        // Densely over the pieces: every 2^-16 in [-17, 17].
        for k in -(17i32 << 16)..=(17 << 16) {
            check(k as f32 / (1 << 16) as f32);
        }
        assert!(worst <= SIGMOID_MAX_ABS_ERROR, "sigmoid: {worst:e}");
        assert!(worst > 0.0);
    }

    #[test]
    fn tanh_error_bound_holds_over_the_whole_range() {
        let mut worst = 0.0f32;
        let mut check = |x: f32| {
            if x.is_nan() || x.abs() >= 2f32.powi(124) {
                assert!(tanh(x).is_nan(), "tanh({x})");
                return;
            }
            let ours = tanh(x);
            // Odd, exactly: the table's negative pieces mirror the positive ones.
            assert_eq!(tanh(-x).to_bits(), (-ours).to_bits() & !(u32::from(ours == 0.0) << 31), "tanh(-{x})");
            let err = (ours - libm::tanhf(x)).abs();
            assert!((-1.0..=1.0).contains(&ours), "tanh({x}) = {ours}");
            worst = worst.max(err);
        };
        for bits in (0..=u32::MAX).step_by(257) {
            check(f32::from_bits(bits));
        }
        for k in -(9i32 << 16)..=(9 << 16) {
            check(k as f32 / (1 << 16) as f32);
        }
        assert!(worst <= TANH_MAX_ABS_ERROR, "max error {worst:e}");
        assert!(worst > 0.0);
    }

    #[test]
    fn log_softmax_normalises() {
        let mut z = [1.0f32, 2.0, 3.0];
        log_softmax(&mut z);
        let s: f64 = z.iter().map(|&v| (v as f64).exp()).sum();
        assert!((s - 1.0).abs() < 1e-6);
        // log(e^1 + e^2 + e^3) = 3.40760596
        assert!((z[2] as f64 - (3.0 - 3.407_605_964_4)).abs() < 1e-6);
        let mut p = [0.0f32, 0.0];
        softmax(&mut p);
        assert_eq!(p, [0.5, 0.5]);
    }

    #[test]
    fn log_softmax_of_large_tied_logits_keeps_the_normaliser() {
        // Found by fuzzing the model loader: with m = 1e26, m + ln 2 rounds to m, so both tied maxima got
        // log-probability 0 and two beams probability 1 each.
        let mut z = [1e26f32, 1e26, -3.0];
        log_softmax(&mut z);
        assert_eq!(z[0], -core::f32::consts::LN_2);
        assert_eq!(z[1], -core::f32::consts::LN_2);
        assert_eq!(z[2], -1e26);
        let mut p = [-5e30f32, 2e9, 2e9];
        softmax(&mut p);
        assert_eq!(p[1..], [0.5, 0.5]);
        assert!(p[0] < 1e-37, "exp's floor, not a probability: {}", p[0]);
    }
}
