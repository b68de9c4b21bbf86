//! The scalar functions: [`exp`], [`sigmoid`] and [`tanh`], their tables and their error bounds (a leaf: the
//! target kernels in [`super::arch`] read the same tables and constants).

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
