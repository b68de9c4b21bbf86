//! Matrix-vector products in [`dot`]'s order, and the entry points of the targets' fused kernels (dense layer,
//! recurrent product, LSTM gates), which fall back to the portable products where a target has none.

use super::arch;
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
    let done = arch::matvec_blocks(w, cols, x, out, add);
    let w = w.get(done * cols..).unwrap_or(&[]);
    let out = out.get_mut(done..).unwrap_or(&mut []);
    // The rows after the last whole block: groups of four, the last one padded by repeating its last row (the extra
    // results are dropped). A row that `w` does not hold reads as empty, and the kernel gives zeros for its group.
    for (g, group) in out.chunks_mut(4).enumerate() {
        let row = |k: usize| w.get((4 * g + k) * cols..(4 * g + k + 1) * cols).unwrap_or(&[]);
        let last = group.len().saturating_sub(1);
        let rows = [row(0), row(1.min(last)), row(2.min(last)), row(last)];
        let v = arch::tail4(rows, x);
        for (o, v) in group.iter_mut().zip(v) {
            put(o, v, add);
        }
    }
}

/// [`dot`] where it is matvec's fallback (short inputs and, on ARM, the tail rows): on ARM hard-float targets one
/// small VFP loop with the same operations.
#[inline]
fn dot_rows_fn(a: &[f32], b: &[f32]) -> f32 {
    arch::dot(a, b).unwrap_or_else(|| dot(a, b))
}
