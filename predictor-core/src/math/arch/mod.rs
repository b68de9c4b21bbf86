//! The one place where a target's kernels are chosen: VFP assembly on ARM hard-float targets (`vfp.rs`), AVX2
//! intrinsics on x86-64 builds with AVX2 (`avx2.rs`), and portable blocks of rows everywhere else (`portable.rs`).
//!
//! Each function here is a kernel entry that the portable code in [`crate::math`] asks first. It returns what the
//! target's kernel computed, or that there is none (`false`, `None`, 0 rows): the caller then computes the same
//! operations itself. Every kernel computes exactly the portable code's operations in the documented order, so the
//! choice never changes a bit; a target is added in one file and here.

#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[path = "vfp.rs"]
#[allow(unsafe_code)] // VFP assembly: the measured reason is in the module's documentation.
mod vfp;

#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[path = "avx2.rs"]
#[allow(unsafe_code)] // AVX2 intrinsics: the measured reason is in the module's documentation.
mod avx2;

#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[path = "portable.rs"]
mod portable;

/// `out[r] = dot(w[r], x)` (or `out[r] + dot(w[r], x)` when `add`) for the rows in whole blocks of the target's
/// block size (`cols = x.len()` columns); returns the number of rows done (the caller does the rest).
#[inline(always)]
pub(super) fn matvec_blocks(w: &[f32], cols: usize, x: &[f32], out: &mut [f32], add: bool) -> usize {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        vfp::matvec_blocks(w, cols, x, out, add)
    }
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        avx2::matvec_blocks(w, cols, x, out, add)
    }
    #[cfg(not(any(
        all(target_arch = "arm", target_abi = "eabihf"),
        all(target_arch = "x86_64", target_feature = "avx2")
    )))]
    {
        portable::matvec_blocks(w, cols, x, out, add)
    }
}

/// Four rows' dot products with `x` (a block after the last whole one, its last row repeated as needed), each in
/// [`crate::math::dot`]'s order over `x.len()` elements; all four zero when a row is shorter than `x`. On ARM
/// hard-float targets row by row through one out-of-line VFP `dot` (these tails are off the predictor's paths and do
/// not need a block kernel of their own).
#[inline(always)]
pub(super) fn tail4(rows: [&[f32]; 4], x: &[f32]) -> [f32; 4] {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        let mut v = [0.0f32; 4];
        if rows.iter().all(|r| r.len() >= x.len()) {
            for (vi, r) in v.iter_mut().zip(rows) {
                *vi = vfp::dot(r, x);
            }
        }
        v
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        portable::dot4(rows, x)
    }
}

/// [`crate::math::dot`] by the target's kernel, where it has one (ARM hard float: one small VFP loop).
#[inline(always)]
pub(super) fn dot(a: &[f32], b: &[f32]) -> Option<f32> {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        Some(vfp::dot(a, b))
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (a, b);
        None
    }
}

/// A dense layer's rows by a target's kernel, where it has one: `out[r] = dot(w[r], x) + b[r]` (then
/// [`crate::model::Activation::apply`]'s ReLU when `relu`) in [`crate::math::dot`]'s order over `cols` elements, for the rows in
/// whole blocks of four. Returns the number of rows done (0 where there is no kernel, or `x` is shorter than `cols`):
/// the caller computes the rest with [`crate::math::matvec()`], the same operations.
#[inline]
pub(crate) fn dense(w: &[f32], b: &[f32], x: &[f32], cols: usize, relu: bool, out: &mut [f32]) -> usize {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        x.get(..cols).map_or(0, |x| vfp::matvec_bias(w, x, b, relu, out))
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (w, b, x, cols, relu, out);
        0
    }
}

/// [`crate::lstm::recurrent`] by the target's kernel: `r[row] = dot(w_hh[row], h) + bias[row]` for every row of
/// `r`, each product in [`crate::math::dot`]'s order. False, with nothing written, where there is no kernel or a length does not
/// fit (the caller then computes the same with [`crate::math::matvec()`] and the bias).
#[inline]
pub(crate) fn recurrent(w_hh: &[f32], h: &[f32], bias: &[f32], r: &mut [f32]) -> bool {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        vfp::rows20_bias(w_hh, h, bias, r)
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
pub(crate) fn lstm_child(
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
        vfp::child(r, w_ih, cols, k, c_in, h, c)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (r, w_ih, cols, k, c_in, h, c);
        false
    }
}

/// An LSTM's gate pre-activations by a target's kernel, where it has one: `z[r] = (dot(w_hh[r], h) +
/// dot(w_ih[r], x)) + bias[r]` for every row of `z`, each product in [`crate::math::dot`]'s order over `h.len()` and `cols`
/// elements. On ARM hard-float targets one assembly kernel computes both products and the bias block by block (the
/// same operations as [`crate::math::matvec()`], [`crate::math::matvec_add`] and the bias in turn, so the same bits). Returns false, with `z`
/// untouched, where there is no kernel or its conditions do not hold (`z.len()` a multiple of four, `x` at least
/// `cols` long): the caller then computes the same values with [`crate::math::matvec()`] and [`crate::math::matvec_add`].
#[inline]
pub(crate) fn lstm_gates(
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
        x.get(..cols).is_some_and(|x| vfp::gates(w_hh, h, w_ih, x, bias, z))
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (w_hh, h, w_ih, cols, x, bias, z);
        false
    }
}

/// `out[r] = dot(w[r], x) + b[r]` for every row of `out` (a multiple of eight) from the column-major `wt` (column
/// `j` at `j * out.len()`): on x86-64 with AVX2, the rows across vector lanes, in [`crate::math::dot`]'s order for every row, so
/// the same bits as [`crate::math::matvec()`] and the bias on the row-major matrix (nothing is written when a length does not fit).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline]
pub(crate) fn matvec_columns(wt: &[f32], x: &[f32], b: &[f32], out: &mut [f32]) {
    avx2::matvec_columns(wt, x, b, out);
}

/// The gate function over `v` ([`crate::math::sigmoid`], or [`crate::math::tanh`] when `TANH`) by the target's
/// kernel; false where there is none.
#[inline(always)]
pub(super) fn cubics<const TANH: bool>(v: &mut [f32]) -> bool {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    vfp::cubics::<TANH>(v);
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    avx2::cubics::<TANH>(v);
    let _ = &v;
    cfg!(any(all(target_arch = "arm", target_abi = "eabihf"), all(target_arch = "x86_64", target_feature = "avx2")))
}

/// An LSTM's gate functions in one pass over its pre-activations `z` (blocks i, f, g, o of `h` elements), where the
/// target has such a kernel (AVX2); false elsewhere.
#[inline(always)]
pub(super) fn gates(z: &mut [f32], h: usize) -> bool {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    avx2::gates(z, h);
    let _ = (&z, h);
    cfg!(all(target_arch = "x86_64", target_feature = "avx2"))
}

/// `v[i] = exp(v[i] - m)` by the target's kernel; false where there is none.
#[inline(always)]
pub(super) fn exp_shifted(v: &mut [f32], m: f32) -> bool {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    vfp::exp_shifted(v, m);
    let _ = (&v, m);
    cfg!(all(target_arch = "arm", target_abi = "eabihf"))
}

/// Whether every element is finite, by the target's kernel where it has one.
#[inline(always)]
pub(super) fn all_finite(v: &[f32]) -> Option<bool> {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        Some(vfp::all_finite(v))
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = v;
        None
    }
}

/// `sum_i exp(z[i] - m)` in index order by the target's kernel, where it has one.
#[inline(always)]
pub(super) fn exp_sum(z: &[f32], m: f32) -> Option<f32> {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        Some(vfp::exp_sum(z, m))
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (z, m);
        None
    }
}

/// The decoder's head by the target's kernel, where it has one: the logits into `out`, their largest and the exps'
/// sum ([`crate::math::dense_log_softmax`]'s first part); `None` where there is none or the shapes do not fit.
#[inline(always)]
pub(super) fn head20(w: &[f32], b: &[f32], x: &[f32], cols: usize, out: &mut [f32]) -> Option<(f32, f32)> {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        vfp::head20(w, b, x, cols, out)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        let _ = (w, b, x, cols, out);
        None
    }
}
