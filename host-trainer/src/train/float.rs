//! The scalar type of the numeric code: `f32` for training, `f64` for the gradient checks.
//!
//! Everything numeric in [`super::net`] is generic over [`Float`], so the finite-difference checks run the very code
//! that trains, in double precision with tight tolerances.
//!
//! # Why `matrixmultiply` rather than hand-written loops
//!
//! The crate is compiled for the x86-64 baseline (SSE2, no FMA), so a hand-written `[B x in] x [in x out]` loop
//! vectorises to 4-wide multiply-then-add. `matrixmultiply` detects AVX2+FMA (and AVX-512) at run time and uses
//! packed 8x8 (16x16) FMA micro-kernels. On the default model's shapes (B = 32 or stacked 96-256 rows, in/out
//! between 11 and 80) the GEMMs of one batch
//! were measured at 115 us with it against 600 us with a hand-written `i-p-j` loop over a contiguous `B` (about 5x;
//! GEMMs are then about a third of the epoch time), and it
//! handles arbitrary strides, so transposed weights need no copies. Its internal packing buffer is one small
//! allocation per call, which costs far less than the product itself. It is used without its `threading` feature.
//!
//! With FMA the last bits of a product depend on the CPU features found at run time; results are bit-identical run
//! to run on one machine (the determinism the trainer promises), not across machines.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point scalar the networks compute in.
pub trait Float:
    Copy
    + Default
    + Debug
    + PartialOrd
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Conversion from `f64` (rounding).
    fn from_f64(x: f64) -> Self;
    /// Conversion from `f32` (exact).
    fn from_f32(x: f32) -> Self;
    /// Conversion to `f64` (exact).
    fn to_f64(self) -> f64;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// `e^x`.
    fn exp(self) -> Self;
    /// In place: `x <- tanh(x)`.
    fn tanh_in_place(xs: &mut [Self]);
    /// `C <- alpha A B + beta C` on raw strided matrices (A m x k, B k x n, C m x n). With `beta == 0` C is
    /// written without being read.
    ///
    /// # Safety
    /// Every element addressed through the pointers and strides must lie in live allocations, and C must not
    /// overlap A or B.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    );
}

/// `e^x` in `f32` by range reduction and a degree-5 polynomial (Cephes `expf`), written without branches so that
/// loops over slices vectorise. Relative error below 2e-7 on [-87, 88]; inputs are clamped to that range.
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 * 2^23: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let t = x * LOG2E + MAGIC;
    let k = t - MAGIC;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.987_569_1e-4f32;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5;
    let y = p * (r * r) + (r + 1.0);
    let ki = (t.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    let scale = f32::from_bits(((ki + 127) as u32) << 23);
    y * scale
}

impl Float for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn from_f32(x: f32) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::logf(self)
    }
    #[inline]
    fn exp(self) -> Self {
        fast_exp(self)
    }
    fn tanh_in_place(xs: &mut [Self]) {
        // tanh x = 1 - 2 / (1 + e^{2x}): exact limits +-1, absolute error ~1e-7 near 0.
        for x in xs {
            *x = 1.0 - 2.0 / (1.0 + fast_exp(2.0 * *x));
        }
    }
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe { matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
    }
}

impl Float for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn from_f32(x: f32) -> Self {
        f64::from(x)
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn ln(self) -> Self {
        libm::log(self)
    }
    #[inline]
    fn exp(self) -> Self {
        libm::exp(self)
    }
    fn tanh_in_place(xs: &mut [Self]) {
        for x in xs {
            *x = libm::tanh(*x);
        }
    }
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded from the caller's contract.
        unsafe { matrixmultiply::dgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
    }
}

/// A read-only strided matrix view.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a, T> {
    data: &'a [T],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

impl<'a, T: Float> MatRef<'a, T> {
    /// The first `rows * cols` elements of `data` as a row-major `rows x cols` matrix.
    ///
    /// # Panics
    /// If `data` is too short.
    #[inline]
    pub fn new(data: &'a [T], rows: usize, cols: usize) -> Self {
        assert!(data.len() >= rows * cols, "matrix {rows}x{cols} over {} elements", data.len());
        MatRef { data, rows, cols, rs: cols, cs: 1 }
    }

    /// The transpose (a view: only the strides change).
    #[inline]
    pub fn t(self) -> Self {
        MatRef { data: self.data, rows: self.cols, cols: self.rows, rs: self.cs, cs: self.rs }
    }
}

/// `C <- alpha A B + beta C` with `C` the row-major `m x n` matrix at the start of `c`; with `beta == 0` the old
/// contents of C are ignored.
///
/// # Panics
/// On mismatched shapes or a too short `c`.
#[inline]
pub fn gemm<T: Float>(alpha: T, a: MatRef<'_, T>, b: MatRef<'_, T>, beta: T, c: &mut [T]) {
    assert_eq!(a.cols, b.rows, "inner dimensions");
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert!(c.len() >= m * n, "output {m}x{n} over {} elements", c.len());
    if m == 0 || n == 0 {
        return;
    }
    // MatRef::new checked that every addressed element of A and B is in bounds (transposition keeps the set), and
    // `c` is a distinct `&mut` so it cannot overlap them.
    // SAFETY: see above.
    unsafe {
        T::gemm_raw(
            m,
            k,
            n,
            alpha,
            a.data.as_ptr(),
            a.rs as isize,
            a.cs as isize,
            b.data.as_ptr(),
            b.rs as isize,
            b.cs as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -80.0f32;
        while x < 80.0 {
            let exact = f64::from(x).exp();
            let rel = ((f64::from(fast_exp(x)) - exact) / exact).abs();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(fast_exp(0.0), 1.0);
        assert!(fast_exp(-200.0) >= 0.0 && fast_exp(-200.0) < 1e-37);
        assert!(fast_exp(200.0).is_finite());
    }

    #[test]
    fn fast_sigmoid_and_tanh_match_libm() {
        let xs: Vec<f32> = (0..4001).map(|i| (i as f32 - 2000.0) * 0.01).collect();
        let mut t = xs.clone();
        f32::tanh_in_place(&mut t);
        for (&x, &t) in xs.iter().zip(&t) {
            // The LSTM gates' forms: sigma(x) and tanh(x) = 2 sigma(2x) - 1.
            let s = 1.0 / (1.0 + fast_exp(-x));
            let g = 2.0 / (1.0 + fast_exp(-2.0 * x)) - 1.0;
            assert!((s - predictor_core::math::sigmoid(x)).abs() < 2e-7, "sigmoid({x})");
            assert!((g - predictor_core::math::tanh(x)).abs() < 3e-7, "gate tanh({x})");
            assert!((t - predictor_core::math::tanh(x)).abs() < 3e-7, "tanh({x})");
        }
        let mut big = [100.0f32, -100.0];
        f32::tanh_in_place(&mut big);
        assert_eq!(big, [1.0, -1.0]);
    }

    #[test]
    fn gemm_with_transposed_views() {
        // A 2x3, B^T stored as 2x3 (so B is 3x2).
        let a = [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0];
        let bt = [1.0f64, 0.0, -1.0, 2.0, 1.0, 0.5];
        let mut c = [0.0f64; 4];
        gemm(1.0, MatRef::new(&a, 2, 3), MatRef::new(&bt, 2, 3).t(), 0.0, &mut c);
        assert_eq!(c, [-2.0, 5.5, -2.0, 16.0]);
        gemm(1.0, MatRef::new(&a, 2, 3), MatRef::new(&bt, 2, 3).t(), 1.0, &mut c);
        assert_eq!(c, [-4.0, 11.0, -4.0, 32.0]);
    }
}
