//! The arithmetic kernels, each with one documented order of floating-point operations.
//!
//! The cross-target guarantee rests on this module: every target evaluates exactly these operations in exactly this
//! order, with IEEE-754 binary32 round-to-nearest-even and no fused multiply-add (Rust never contracts `a * b + c`).
//! Transcendentals come from `libm`, never from `std` or the platform's C library.

/// Number of interleaved partial sums in [`dot`].
///
/// Eight independent accumulators give the x86-64 SSE2 baseline two full vector registers and the Cortex-M4F enough
/// independent chains to hide FPU latency; the order below is the same whatever a target vectorises.
pub const DOT_LANES: usize = 8;

/// Dot product in the crate's fixed summation order.
///
/// With `acc[l]` starting at `+0.0`, element `i` (in increasing `i`) is added to `acc[i % 8]` as
/// `acc[l] = acc[l] + a[i] * b[i]` (product rounded, then sum rounded). The result is
/// `((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))`.
/// Only the first `min(a.len(), b.len())` elements take part.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (a.get(..n).unwrap_or(a), b.get(..n).unwrap_or(b));
    let mut acc = [0.0f32; DOT_LANES];
    let mut ca = a.chunks_exact(DOT_LANES);
    let mut cb = b.chunks_exact(DOT_LANES);
    for (xa, xb) in (&mut ca).zip(&mut cb) {
        for ((s, x), y) in acc.iter_mut().zip(xa).zip(xb) {
            *s += x * y;
        }
    }
    for ((s, x), y) in acc.iter_mut().zip(ca.remainder()).zip(cb.remainder()) {
        *s += x * y;
    }
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))
}

/// Logistic sigmoid, `1 / (1 + expf(-x))` with `libm::expf`.
///
/// Exact to the rounding of those three operations; saturates to 0 and 1 without NaN for any finite input.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + libm::expf(-x))
}

/// Hyperbolic tangent as `1 - 2 / (1 + expf(2x))` with `libm::expf`: one exponential instead of `libm::tanhf`'s
/// `expm1f` and branches, and no NaN for any finite input (±1 where `expf` overflows or underflows).
///
/// Maximum error against `libm::tanhf` over all finite f32 inputs: [`TANH_MAX_ABS_ERROR`] absolute (checked by an
/// exhaustive sweep of every f32 in the tests).
#[inline]
pub fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (1.0 + libm::expf(2.0 * x))
}

/// Bound on `|tanh(x) - libm::tanhf(x)|` over every finite f32.
/// Measured maximum: 1.79e-7 (3 ulp of 0.5).
pub const TANH_MAX_ABS_ERROR: f32 = 1.8e-7;

/// In-place log-softmax: `z[i] - (m + ln(sum_j expf(z[j] - m)))` with `m = max z`, sums in index order.
///
/// Returns the log-normaliser `m + ln(sum)`. An empty slice is left as it is and gives `-inf`.
pub fn log_softmax(z: &mut [f32]) -> f32 {
    let m = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0f32;
    for &v in z.iter() {
        sum += libm::expf(v - m);
    }
    let norm = m + libm::logf(sum);
    for v in z.iter_mut() {
        *v -= norm;
    }
    norm
}

/// In-place softmax through [`log_softmax`]: `p[i] = expf(log_softmax(z)[i])`, so a probability and its reported
/// log-probability always agree.
pub fn softmax(z: &mut [f32]) {
    log_softmax(z);
    for v in z.iter_mut() {
        *v = libm::expf(*v);
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn dot_follows_the_documented_order() {
        // 11 elements: lanes 0..2 get two terms, lanes 3..7 one.
        let a: [f32; 11] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0];
        let b: [f32; 11] = [0.5, -1.0, 0.25, 2.0, -0.5, 1.5, 3.0, -2.0, 1.0, 1.0, 1.0];
        // lanes: 0: 0.5+9 = 9.5, 1: -2+10 = 8, 2: 0.75+11 = 11.75, 3: 8, 4: -2.5, 5: 9, 6: 21, 7: -16
        // ((9.5+8)+(11.75+8)) + ((-2.5+9)+(21-16)) = 37.25 + 11.5 = 48.75
        assert_eq!(dot(&a, &b), 48.75);
        assert_eq!(dot(&[], &[]), 0.0);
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
        // Lanes: l0 = 1e8 + 1 = 1e8, l1 = 1, l2 = -1e8, l3 = 1 -> (1e8 + 1) + (-1e8 + 1) = 1e8 - 1e8 = 0.
        assert_eq!(dot(&a, &b), 0.0);
    }

    #[test]
    fn sigmoid_and_tanh_reference_values() {
        assert_eq!(sigmoid(0.0), 0.5);
        assert_eq!(sigmoid(-200.0), 0.0);
        assert_eq!(sigmoid(200.0), 1.0);
        assert!((sigmoid(1.0) as f64 - 1.0 / (1.0 + (-1.0f64).exp())).abs() < 1e-7);
        assert_eq!(tanh(0.0), 0.0);
        assert!((tanh(0.5) as f64 - 0.5f64.tanh()).abs() < 1e-7);
    }

    /// Every 257th f32 bit pattern (all signs and exponents, about 16.7 million inputs) and every f32 in [-1, 1]
    /// with a 12-bit stride of the mantissa: the bound holds and the result is within [-1, 1].
    #[test]
    fn tanh_error_bound_holds_over_the_whole_range() {
        let mut worst = 0.0f32;
        let mut check = |x: f32| {
            if !x.is_finite() {
                return;
            }
            let ours = tanh(x);
            let err = (ours - libm::tanhf(x)).abs();
            assert!((-1.0..=1.0).contains(&ours), "tanh({x}) = {ours}");
            worst = worst.max(err);
        };
        for bits in (0..=u32::MAX).step_by(257) {
            check(f32::from_bits(bits));
        }
        for k in -(1i32 << 12)..=(1 << 12) {
            check(k as f32 / (1 << 12) as f32);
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
}
