//! Matrix-vector products in [`dot`]'s order, and the entry points of the targets' fused kernels (dense layer,
//! recurrent product, LSTM gates), which fall back to the portable products where a target has none.

use super::arch as kernel;
use super::order::{dot, put};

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

/// `out[r] = dot(w[r], x) + b[r]` for every row of `out` (a multiple of eight) from the column-major `wt` (column
/// `j` at `j * out.len()`): on x86-64 with AVX2, the rows across vector lanes, in [`dot`]'s order for every row, so
/// the same bits as [`matvec`] and the bias on the row-major matrix (nothing is written when a length does not fit).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline]
pub(crate) fn matvec_columns(wt: &[f32], x: &[f32], b: &[f32], out: &mut [f32]) {
    super::avx2::matvec_columns(wt, x, b, out);
}
