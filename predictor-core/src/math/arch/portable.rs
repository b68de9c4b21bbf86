//! Four rows' dot products with `x`, each in exactly [`crate::math::dot()`]'s order over `x.len()` elements; all four are zero
//! when a row is shorter than `x` (callers pass rows of `x`'s length). Every implementation computes exactly these
//! operations, so the choice of implementation never changes a bit.
// On AVX2 builds the block kernel is `avx2`'s (chosen in `arch/mod.rs`): only the tail rows' `dot4` is used here.
#![cfg_attr(all(target_arch = "x86_64", target_feature = "avx2"), allow(dead_code))]

use crate::math::order::{DOT_LANES, mac, put, tail};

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
    dot4(crate::math::order::rows4(block, x.len()), x)
}

/// `out[r] = dot(w[r], x)` (or `out[r] + dot(w[r], x)` when `add`) for the rows in whole blocks of [`BLOCK`]
/// (`cols = x.len()` columns); returns the number of rows done (the caller does the rest).
#[inline(always)]
pub(super) fn matvec_blocks(w: &[f32], cols: usize, x: &[f32], out: &mut [f32], add: bool) -> usize {
    let mut done = 0;
    for (block, o) in w.chunks_exact((BLOCK * cols).max(1)).zip(out.chunks_exact_mut(BLOCK)) {
        for (o, v) in o.iter_mut().zip(dot_block(block, x)) {
            put(o, v, add);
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
    acc.map(crate::math::order::reduce)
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
    let (Some(r0), Some(r1), Some(r2), Some(r3)) = (r0.get(..len), r1.get(..len), r2.get(..len), r3.get(..len)) else {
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
